"""What a run is asked to do: the run section of ``python -m fsai.run``'s configuration.

A run folder's config.yaml holds it beside the stack's sections, so that
``python -m fsai.run --config runs/X/config.yaml`` repeats run X.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from fsai.events import GNSS_PRESETS, LIGHTINGS, MISSION_NAMES

SENSOR_NAMES = ("lidar", "camera")


@dataclass(frozen=True)
class RunOptions:
    """The run: which event, where, with which sensors, for how long."""

    mission: str = "trackdrive"
    track: str | None = None  # a built-in name or a CSV path; None: the mission's default
    laps: int | None = None  # None: the mission's default (trackdrive 10)
    seed: int = 0
    sensors: tuple[str, ...] = ("lidar", "camera")
    gnss: str = "rtk"  # a preset of sensors.yaml's gnss section
    lighting: str = "noon"  # a lighting preset of sensors.yaml (the camera's images)
    max_time_s: float | None = None  # sim time limit; None: from the event
    max_speed_mps: float | None = None  # a cap on the mission's speed; None: the mission's
    dt_s: float = 0.01  # the control cycle
    can: str | None = None  # drive through the CAN bus on this channel ("virtual", vcan0)
    faults: tuple[str, ...] = ()  # injected faults, KIND@START[:DURATION][=VALUE] (fsai.sim.faults)

    def __post_init__(self) -> None:
        def bad(name: str, why: str) -> ValueError:
            return ValueError(f"{name}: {why}, got {getattr(self, name)!r}")

        if self.mission not in MISSION_NAMES:
            raise bad("mission", f"expected one of {', '.join(MISSION_NAMES)}")
        if self.track is not None and not self.track.strip():
            raise bad("track", "expected a built-in name or a CSV path")
        if self.laps is not None and self.laps < 1:
            raise bad("laps", "must be at least 1")
        if self.seed < 0:
            raise bad("seed", "must not be negative")
        if not self.sensors or set(self.sensors) - set(SENSOR_NAMES):
            raise bad("sensors", "expected lidar, camera or both")
        if self.gnss not in GNSS_PRESETS:
            raise bad("gnss", f"expected one of {', '.join(GNSS_PRESETS)}")
        if self.lighting not in LIGHTINGS:
            raise bad("lighting", f"expected one of {', '.join(LIGHTINGS)}")
        for name in ("max_time_s", "max_speed_mps"):
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and value > 0.0):
                raise bad(name, "must be a positive number")
        if not (math.isfinite(self.dt_s) and 0.0 < self.dt_s <= 0.1):
            raise bad("dt_s", "must be in (0, 0.1] s")
        if self.can is not None and not self.can.strip():
            raise bad("can", "expected a CAN channel (virtual, vcan0, can0)")


def prepare_out(out: Path) -> Path:
    """The run folder, made (and checked writable) before the run: a clear error if not."""
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".fsai-write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as err:
        why = err.strerror or str(err)
        raise ValueError(f"--out {out}: cannot write the run folder there ({why})") from None
    return out
