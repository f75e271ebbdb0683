"""LiDAR cone detection and tracking: the Python face of fsai._core.perception.

The C++ core does the work (crop, ground, cone-height band, clustering, validation, confidence,
tracking); this module maps the YAML configuration onto it and speaks the stack's messages.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fsai._core import perception as _core
from fsai.frames import planar_to_parent, planar_transform
from fsai.msgs import ConeArray, LidarCones, PointCloud, Pose2D, TrackedConeArray

CONE_DTYPE = _core.CONE_DTYPE
TRACK_DTYPE = _core.TRACK_DTYPE
SIZE_SMALL, SIZE_LARGE, SIZE_UNKNOWN = 0, 1, 2


@dataclass
class LidarSettings:
    """Everything the LiDAR stage is configured with."""

    detector: _core.LidarDetectorConfig
    tracker: _core.TrackerConfig
    base_T_lidar: np.ndarray  # lidar_link -> base_link (frames.yaml)


def load_lidar_settings(path: str | Path | None = None) -> LidarSettings:
    """The LiDAR stage's settings: a LiDAR configuration file (the packaged lidar.yaml when
    `path` is None) and the packaged frames.yaml's lidar_link mount."""
    from fsai.config.stack import load_section

    config = load_section("lidar", path)
    base_T_lidar = load_section("frames").base_T("lidar_link")
    return LidarSettings(config.detector, config.tracker, base_T_lidar)


class LidarConeDetector:
    """Cones in base_link from single LiDAR scans in lidar_link."""

    def __init__(self, settings: LidarSettings | None = None) -> None:
        self.settings = load_lidar_settings() if settings is None else settings
        self._detector = _core.LidarConeDetector(self.settings.detector)
        keys = ("scans", "negative_intensity", "non_finite_intensity", "intensity_above_one")
        self.input_stats = dict.fromkeys(keys, 0)

    def detect(self, cloud: PointCloud) -> ConeArray:
        """Detects the cones of one scan; an empty or all-NaN scan gives an empty array.

        Intensity is taken in 0..1: the simulator's, and what a driver makes of a sensor's raw
        8-bit reflectivity (0-255 from Velodyne, Ouster, Hesai and RoboSense) by scaling it by
        1/255. No sensor sends a negative one (a driver's sign or offset error), and the core's
        confidence would take it as a negative intensity score, dropping every cone under
        ``min_confidence``: a negative intensity is clipped to 0 here (the scan's array is left
        as it is). A NaN or infinite intensity is taken as 0 by the core. Both are counted in
        ``self.input_stats``, over every scan since the first: ``scans``,
        ``negative_intensity``, ``non_finite_intensity`` (points with a finite position only)
        and ``intensity_above_one`` (left as they are: a driver passing raw 0-255 values; the
        intensity score then saturates). :meth:`detect_points`, the raw call, does none of this.
        """
        if cloud.frame_id != "lidar_link":
            raise ValueError(f"the scan must be in lidar_link, got {cloud.frame_id!r}")
        counts = self.input_stats
        points = cloud.points
        intensity = points[:, 3].copy()  # contiguous: the checks below are several times faster
        finite = np.isfinite(intensity)
        counts["scans"] += 1
        if not finite.all():
            placed = np.isfinite(points[~finite, :3]).all(axis=1)
            counts["non_finite_intensity"] += int(np.count_nonzero(placed))
            intensity[~finite] = 0.0  # as the core takes them
        negative = intensity < 0.0
        counts["intensity_above_one"] += int(np.count_nonzero(intensity > 1.0))
        if negative.any():
            counts["negative_intensity"] += int(np.count_nonzero(negative))
            points = points.copy()
            points[negative, 3] = 0.0
        cones = self._detector.detect(points, self.settings.base_T_lidar)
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


class LidarStage:
    """The LiDAR stage: each scan's cones detected (base_link) and tracked into odom at the
    car's pose; with ``keep_band``, the scan's cone-height band in odom too (the fusion's)."""

    def __init__(self, settings: LidarSettings, keep_band: bool = False) -> None:
        self.detector = LidarConeDetector(settings)
        self.tracker = ConeTracker(settings)
        self.keep_band = keep_band

    def step(self, cloud: PointCloud, pose: Pose2D | None) -> LidarCones:
        """One scan; without a pose (the estimator not started) only its detections."""
        cones = self.detector.detect(cloud)
        if pose is None:
            return LidarCones(cloud.stamp, cones)
        band = None
        if self.keep_band:
            band = planar_to_parent(self.detector.candidate_points()[:, :3], pose.x, pose.y,
                                    pose.yaw)  # fmt: skip
        tracks = self.tracker.update(cones, planar_transform(pose.x, pose.y, pose.yaw))
        return LidarCones(cloud.stamp, cones, tracks, band)
