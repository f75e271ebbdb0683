"""The Stereolabs ZED2 / ZED2i video modes: each eye's size and the frame rates it offers.

Stereolabs' ZED SDK documentation (sl::RESOLUTION, the camera's datasheet): the side-by-side
frame is twice as wide as one eye. One table for the camera driver (fsai.drivers.zed) and the
simulated camera (fsai.sim.sensor_config, `camera.mode`).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class ZedMode:
    """One of the ZED's video modes: each eye's size and the frame rates it offers."""

    name: str
    width_px: int
    height_px: int
    fps: tuple[int, ...]


ZED_MODES = {m.name: m for m in (
    ZedMode("2K", 2208, 1242, (15,)), ZedMode("FHD", 1920, 1080, (15, 30)),
    ZedMode("HD", 1280, 720, (15, 30, 60)), ZedMode("VGA", 672, 376, (15, 30, 60, 100)),
)}  # fmt: skip
