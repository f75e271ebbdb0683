"""Message types that flow between the stack's stages: stamped, framed, numpy inside."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class PointCloud:
    """One LiDAR scan: (N, 4) float32 rows of x, y, z (m) and intensity, in `frame_id`."""

    stamp: float
    frame_id: str
    points: np.ndarray

    def __post_init__(self) -> None:
        if self.points.ndim != 2 or self.points.shape[1] != 4:
            raise ValueError(f"points must have shape (N, 4), got {self.points.shape}")


@dataclass(frozen=True)
class ConeArray:
    """Cones seen in one scan, as a structured array (fields of fsai._core CONE_DTYPE)."""

    stamp: float
    frame_id: str
    cones: np.ndarray

    def __len__(self) -> int:
        return len(self.cones)

    def xy(self) -> np.ndarray:
        """Positions as an (N, 2) float64 array."""
        return np.column_stack([self.cones["x"], self.cones["y"]]).astype(np.float64)


@dataclass(frozen=True)
class TrackedConeArray:
    """Tracked cones (fields of fsai._core TRACK_DTYPE): smoothed in odom, also in base_link."""

    stamp: float
    frame_id: str
    tracks: np.ndarray

    def __len__(self) -> int:
        return len(self.tracks)


@dataclass(frozen=True)
class ImuSample:
    """One IMU sample in `frame_id` (imu_link): specific force (gravity included, m/s^2) and
    angular rate (rad/s), as a real IMU measures them."""

    stamp: float
    frame_id: str
    linear_acceleration: np.ndarray  # (3,)
    angular_velocity: np.ndarray  # (3,)


@dataclass(frozen=True)
class GnssFix:
    """One GNSS fix of the antenna (gnss_link): WGS84 latitude and longitude (deg), altitude
    (m, ellipsoidal), fix status and the receiver's own 1-sigma horizontal accuracy (m)."""

    stamp: float
    frame_id: str
    latitude_deg: float
    longitude_deg: float
    altitude_m: float
    fix: bool
    horizontal_sigma_m: float
    course_rad: float = float("nan")  # over ground, ENU: 0 east, counter-clockwise
    speed_mps: float = float("nan")


@dataclass(frozen=True)
class WheelSpeeds:
    """What the VCU reports of the wheels and steering (VCU2AI_Speeds, _Wheel_counts, _Steer)."""

    stamp: float
    frame_id: str
    rpm: np.ndarray  # (4,) FL, FR, RL, RR
    pulse_counts: np.ndarray  # (4,) uint16, wrapping
    steering_angle_rad: float  # positive left (ISO 8855)


@dataclass(frozen=True)
class StereoImages:
    """A rectified stereo pair (H, W, 3) uint8 RGB from camera_left and camera_right."""

    stamp: float
    frame_id: str  # camera_left's optical frame
    left: np.ndarray
    right: np.ndarray


@dataclass(frozen=True)
class Pose2D:
    """A planar pose with its velocity in the body frame, e.g. odom -> base_link."""

    stamp: float
    frame_id: str  # the parent frame
    child_frame_id: str
    x: float
    y: float
    yaw: float
    vx: float = 0.0
    vy: float = 0.0
    yaw_rate: float = 0.0
    covariance: np.ndarray | None = None  # (6, 6) over x, y, yaw, vx, vy, yaw_rate, if known
