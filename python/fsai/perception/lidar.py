"""LiDAR cone detection and tracking: the Python face of fsai._core.perception.

The C++ core does the work (crop, ground, cone-height band, clustering, validation, confidence,
tracking); this module maps the YAML configuration onto it and speaks the stack's messages.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from fsai._core import perception as _core
from fsai.config import ConfigError, apply_mapping, default_path, load_yaml
from fsai.msgs import ConeArray, PointCloud, TrackedConeArray

CONE_DTYPE = _core.CONE_DTYPE
TRACK_DTYPE = _core.TRACK_DTYPE
SIZE_SMALL, SIZE_LARGE, SIZE_UNKNOWN = 0, 1, 2


def mount_transform(
    xyz_m: tuple[float, float, float], rpy_deg: tuple[float, float, float]
) -> np.ndarray:
    """A 4 x 4 transform from a translation and roll, pitch, yaw (fixed axes, as in ROS)."""
    t = np.eye(4)
    t[:3, :3] = Rotation.from_euler("xyz", rpy_deg, degrees=True).as_matrix()
    t[:3, 3] = xyz_m
    return t


@dataclass
class LidarSettings:
    """Everything the LiDAR stage is configured with."""

    detector: _core.LidarDetectorConfig
    tracker: _core.TrackerConfig
    base_T_lidar: np.ndarray  # lidar_link -> base_link


def _mount_from(mapping: dict, where: str) -> np.ndarray:
    unknown = set(mapping) - {"xyz_m", "rpy_deg"}
    if unknown:
        raise ConfigError(f"{where}.{sorted(unknown)[0]}: unknown parameter")
    xyz = mapping.get("xyz_m", [0.0, 0.0, 0.0])
    rpy = mapping.get("rpy_deg", [0.0, 0.0, 0.0])
    for key, value in (("xyz_m", xyz), ("rpy_deg", rpy)):
        ok = isinstance(value, list) and len(value) == 3
        if not ok or not all(isinstance(v, int | float) and np.isfinite(v) for v in value):
            raise ConfigError(f"{where}.{key}: expected three finite numbers, got {value!r}")
    return mount_transform(tuple(xyz), tuple(rpy))


def load_lidar_settings(path: str | Path | None = None) -> LidarSettings:
    """Reads a LiDAR configuration file (the packaged lidar.yaml when `path` is None)."""
    path = default_path("lidar.yaml") if path is None else Path(path)
    data = load_yaml(path)
    unknown = set(data) - {"mount", "detector", "tracker"}
    if unknown:
        raise ConfigError(f"{path}: unknown section {sorted(unknown)[0]!r}")
    detector = apply_mapping(_core.LidarDetectorConfig(), data.get("detector", {}), "detector")
    tracker = apply_mapping(_core.TrackerConfig(), data.get("tracker", {}), "tracker")
    mount = _mount_from(data.get("mount", {}), "mount")
    return LidarSettings(detector=detector, tracker=tracker, base_T_lidar=mount)


class LidarConeDetector:
    """Cones in base_link from single LiDAR scans in lidar_link."""

    def __init__(self, settings: LidarSettings | None = None) -> None:
        self.settings = load_lidar_settings() if settings is None else settings
        self._detector = _core.LidarConeDetector(self.settings.detector)

    def detect(self, cloud: PointCloud) -> ConeArray:
        """Detects the cones of one scan; an empty or all-NaN scan gives an empty array."""
        if cloud.frame_id != "lidar_link":
            raise ValueError(f"the scan must be in lidar_link, got {cloud.frame_id!r}")
        cones = self._detector.detect(cloud.points, self.settings.base_T_lidar)
        return ConeArray(stamp=cloud.stamp, frame_id="base_link", cones=cones)

    def detect_points(self, points: np.ndarray) -> np.ndarray:
        """The raw call: (N, 4) float32 points in, a CONE_DTYPE array out."""
        return self._detector.detect(points, self.settings.base_T_lidar)

    @property
    def stats(self) -> dict:
        """What the last scan went through: point counts, ground plane, outcomes, stage times."""
        return self._detector.stats

    def candidate_points(self) -> np.ndarray:
        """The last scan's cone-height band in base_link, (M, 4) float32."""
        return self._detector.candidate_points()


class ConeTracker:
    """Confirms cones over scans (k of the last n) and smooths their positions in odom."""

    def __init__(self, settings: LidarSettings | None = None) -> None:
        self.settings = load_lidar_settings() if settings is None else settings
        self._tracker = _core.ConeTracker(self.settings.tracker, self.settings.detector)

    def update(
        self, cones: ConeArray, odom_T_base: np.ndarray, confirmed_only: bool = True
    ) -> TrackedConeArray:
        """Updates with one scan's cones seen at the ego pose `odom_T_base` (4 x 4)."""
        if cones.frame_id != "base_link":
            raise ValueError(f"cones must be in base_link, got {cones.frame_id!r}")
        tracks = self._tracker.update(
            cones.cones, odom_T_base, self.settings.base_T_lidar, confirmed_only
        )
        return TrackedConeArray(stamp=cones.stamp, frame_id="odom", tracks=tracks)

    def reset(self) -> None:
        self._tracker.reset()
