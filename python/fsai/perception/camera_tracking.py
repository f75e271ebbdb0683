"""The camera's cones tracked in odom, for driving with the camera alone.

Each frame's cones (base_link, each with its covariance: stereo depth error grows with the
square of the range, fsai.perception.cone_depth) are moved into odom by the frame's pose and
associated with the tracks by the Mahalanobis distance of the two covariances together, nearest
first. A track is a static landmark: its position is the covariance-weighted mean of what
matched it (a Kalman update with a small process noise, since cones get pushed), its colour the
class its detections voted for most (confidence-weighted). A track is confirmed once seen in
``confirm_hits`` of the last ``window`` frames and dropped after ``max_misses`` frames in a row
unseen where the camera should have seen it: inside the image's field of view (less a margin at
its sides, where a cone's box is cut) and nearer than ``max_range_m``; a cone out of view
(behind the car, beside it in a bend) is kept, as the LiDAR's tracker keeps cones between its
rings, until ``max_unseen_frames``.

The output has the LiDAR tracker's fields (fsai._core TRACK_DTYPE), so the cone SLAM and the
planners take it as they take the LiDAR's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from fsai._core import perception as _perception
from fsai.cones import CLASS_IDS, LARGE_ORANGE, UNKNOWN
from fsai.msgs import CameraModel, ConeArray, Pose2D, TrackedConeArray
from fsai.perception.cone_depth import CameraCone
from fsai.perception.lidar import SIZE_LARGE, SIZE_SMALL

if TYPE_CHECKING:  # camera.py imports this module for its configuration
    from fsai.perception.camera import CameraFrame

TRACK_DTYPE = np.dtype(_perception.TRACK_DTYPE)
CONE_DTYPE = np.dtype(_perception.CONE_DTYPE)
NEAR_M = 4.0  # beyond this a detection and a track are never one cone: no gate is computed
CONFIDENCE_WEIGHT = 0.3  # of each new detection's confidence in the track's


@dataclass
class CameraTrackerConfig:
    """camera.yaml's ``tracking``: how the camera's cones are tracked (camera-only driving)."""

    gate_sigma: float = 3.0  # association: Mahalanobis distance of the joint covariance
    min_gate_m: float = 0.3  # and never tighter than this (a near cone's covariance is tiny)
    window: int = 6  # n: the last n frames
    confirm_hits: int = 3  # k: seen in k of the last n frames to confirm
    max_misses: int = 4  # dropped after this many frames in a row unseen while in view
    max_unseen_frames: int = 300  # dropped after this many frames unseen for any reason
    max_range_m: float = 20.0  # the camera's reliable range: beyond it an unseen cone is no miss
    view_margin_rad: float = 0.05  # the field of view's sides where a box is cut: no miss
    process_sigma_m: float = 0.02  # per frame: cones get pushed

    def __post_init__(self) -> None:
        for name in ("gate_sigma", "min_gate_m", "max_range_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"tracking.{name}: must be positive, got {value!r}")
        for name in ("view_margin_rad", "process_sigma_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"tracking.{name}: must not be negative, got {value!r}")
        if not 1 <= self.confirm_hits <= self.window <= 32:
            raise ValueError(
                f"tracking: expected 1 <= confirm_hits <= window <= 32, got "
                f"{self.confirm_hits} and {self.window}"
            )
        for name in ("max_misses", "max_unseen_frames"):
            if getattr(self, name) < 1:
                raise ValueError(f"tracking.{name}: must be at least 1, got {getattr(self, name)}")


@dataclass
class _Track:
    id: int
    xy: np.ndarray  # odom
    cov: np.ndarray  # (2, 2) odom
    votes: np.ndarray = field(default_factory=lambda: np.zeros(len(CLASS_IDS)))
    confidence: float = 0.0
    hits: int = 0
    age: int = 0
    misses: int = 0
    unseen: int = 0
    history: int = 0  # bit 0: the last frame
    confirmed: bool = False

    @property
    def class_id(self) -> int:
        known = self.votes[:UNKNOWN]
        return int(np.argmax(known)) if known.max() > 0.0 else UNKNOWN


class CameraConeTracker:
    """The camera's cones tracked over frames in odom."""

    def __init__(self, camera: CameraModel, config: CameraTrackerConfig | None = None) -> None:
        self.config = config or CameraTrackerConfig()
        self._half_fov = math.atan2(0.5 * camera.width_px, camera.focal_px)
        optical = np.asarray(camera.base_T_optical, float)
        self._origin = optical[:2, 3]  # the camera in base_link
        axis = optical[:3, 2]  # the optical axis in base_link
        self._heading = math.atan2(axis[1], axis[0])
        self._tracks: list[_Track] = []
        self._next_id = 0

    def update(self, cones: list[CameraCone], pose: Pose2D) -> TrackedConeArray:
        """One frame's cones (base_link) seen from ``pose`` (odom); the confirmed tracks."""
        cfg = self.config
        c, s = math.cos(pose.yaw), math.sin(pose.yaw)
        rot = np.array([[c, -s], [s, c]])
        xy = np.array([[k.x, k.y] for k in cones], dtype=float).reshape(-1, 2)
        odom = xy @ rot.T + (pose.x, pose.y)
        covs = [rot @ np.asarray(k.covariance, float) @ rot.T for k in cones]
        matched = self._associate(odom, covs)
        seen = set()
        for i, t in enumerate(matched):
            track = self._tracks[t] if t >= 0 else self._new(odom[i], covs[i])
            if t >= 0:
                self._correct(track, odom[i], covs[i])
            cone = cones[i]
            track.votes[cone.class_id] += cone.confidence
            smoothed = (
                1.0 - CONFIDENCE_WEIGHT
            ) * track.confidence + CONFIDENCE_WEIGHT * cone.confidence
            track.confidence = smoothed if track.hits else cone.confidence
            track.hits += 1
            track.misses = track.unseen = 0
            track.history |= 1
            seen.add(track.id)
        for track in self._tracks:
            if track.id not in seen:
                track.unseen += 1
                if self._in_view(track.xy, pose):
                    track.misses += 1
            ones = bin(track.history & ((1 << cfg.window) - 1)).count("1")
            track.confirmed = track.confirmed or ones >= cfg.confirm_hits
            track.age += 1
            track.history = (track.history << 1) & ((1 << 32) - 1)
        self._tracks = [t for t in self._tracks if not self._expired(t)]
        return self._array(pose)

    def detections(self, cones: list[CameraCone], stamp: float) -> ConeArray:
        """One frame's cones as the LiDAR's detections (base_link, CONE_DTYPE), for the map."""
        out = np.zeros(len(cones), CONE_DTYPE)
        for i, k in enumerate(cones):
            large = k.class_id == LARGE_ORANGE
            out[i] = (k.x, k.y, 0.0, 0.0, 0.0, k.range_m, k.confidence, 0,
                      SIZE_LARGE if large else SIZE_SMALL)  # fmt: skip
        return ConeArray(stamp, "base_link", out)

    def colours(self) -> dict[int, int]:
        """Every track's colour seen so far (track id -> class id, unknown left out)."""
        return {t.id: t.class_id for t in self._tracks if t.class_id != UNKNOWN}

    def reset(self) -> None:
        self._tracks, self._next_id = [], 0

    # --- the steps --------------------------------------------------------------------------

    def _associate(self, odom: np.ndarray, covs: list[np.ndarray]) -> list[int]:
        """Each detection's track index (-1: new), nearest pairs first, one to one."""
        cfg = self.config
        if not self._tracks or len(odom) == 0:
            return [-1] * len(odom)
        centres = np.array([t.xy for t in self._tracks])
        near = np.hypot(*(odom[:, None, :] - centres[None, :, :]).transpose(2, 0, 1)) <= NEAR_M
        pairs = []
        for i, j in zip(*np.nonzero(near), strict=True):
            d = odom[i] - centres[j]
            m2 = float(d @ np.linalg.solve(covs[i] + self._tracks[j].cov, d))
            if m2 <= cfg.gate_sigma**2 or float(np.hypot(*d)) <= cfg.min_gate_m:
                pairs.append((m2, int(i), int(j)))
        out, taken = [-1] * len(odom), set()
        for _, i, j in sorted(pairs):
            if out[i] < 0 and j not in taken:
                out[i] = j
                taken.add(j)
        return out

    def _new(self, xy: np.ndarray, cov: np.ndarray) -> _Track:
        track = _Track(self._next_id, xy.copy(), cov.copy())
        self._next_id += 1
        self._tracks.append(track)
        return track

    def _correct(self, track: _Track, xy: np.ndarray, cov: np.ndarray) -> None:
        """A static landmark's Kalman update."""
        prior = track.cov + np.eye(2) * self.config.process_sigma_m**2
        gain = prior @ np.linalg.inv(prior + cov)
        track.xy = track.xy + gain @ (xy - track.xy)
        track.cov = (np.eye(2) - gain) @ prior

    def _in_view(self, xy: np.ndarray, pose: Pose2D) -> bool:
        """Whether the camera should have seen a cone at ``xy`` (odom) from ``pose``."""
        c, s = math.cos(pose.yaw), math.sin(pose.yaw)
        dx, dy = xy[0] - pose.x, xy[1] - pose.y
        base = np.array([c * dx + s * dy, -s * dx + c * dy]) - self._origin
        rng = float(np.hypot(*base))
        bearing = math.atan2(base[1], base[0]) - self._heading
        bearing = math.atan2(math.sin(bearing), math.cos(bearing))
        return rng <= self.config.max_range_m and abs(bearing) <= (
            self._half_fov - self.config.view_margin_rad)  # fmt: skip

    def _expired(self, track: _Track) -> bool:
        cfg = self.config
        if track.unseen >= cfg.max_unseen_frames:
            return True
        if not track.confirmed:  # a tentative track had its window to be confirmed in
            return track.age >= cfg.window
        return track.misses >= cfg.max_misses

    def _array(self, pose: Pose2D) -> TrackedConeArray:
        confirmed = [t for t in self._tracks if t.confirmed]
        out = np.zeros(len(confirmed), TRACK_DTYPE)
        c, s = math.cos(pose.yaw), math.sin(pose.yaw)
        for i, t in enumerate(confirmed):
            dx, dy = t.xy[0] - pose.x, t.xy[1] - pose.y
            size = SIZE_LARGE if t.class_id == LARGE_ORANGE else SIZE_SMALL
            out[i] = (t.id, t.xy[0], t.xy[1], c * dx + s * dy, -s * dx + c * dy, t.cov[0, 0],
                      t.cov[1, 1], t.cov[0, 1], t.confidence, size, t.hits, t.age, t.misses,
                      True)  # fmt: skip
        return TrackedConeArray(pose.stamp, "odom", out)


class CameraAloneStage:
    """The camera alone: each frame's cones tracked in odom, and as detections for the map."""

    def __init__(self, camera: CameraModel, config: CameraTrackerConfig | None = None) -> None:
        self.tracker = CameraConeTracker(camera, config)

    def step(self, frame: CameraFrame, pose: Pose2D) -> tuple[TrackedConeArray, ConeArray]:
        """One frame seen from ``pose``: the confirmed tracks (odom) and its cones (base_link)."""
        tracks = self.tracker.update(frame.cones, pose)
        return tracks, self.tracker.detections(frame.cones, frame.stamp)

    def colours(self) -> dict[int, int]:
        return self.tracker.colours()
