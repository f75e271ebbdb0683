"""The estimation stage: one control cycle's IMU samples, GNSS fixes and wheel speeds into the
EKF (fsai.estimation.ekf), the car's pose odom -> base_link out."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import replace

from fsai.estimation.ekf import EkfSettings, StateEstimator
from fsai.msgs import GnssFix, ImuSample, Pose2D, WheelSpeeds


class EstimationStage:
    """The EKF stepped once per cycle: every IMU sample predicts (in order), then the GNSS fixes
    and wheel speeds update (each at its own stamp, late ones replayed by the filter)."""

    def __init__(self, settings: EkfSettings) -> None:
        self.estimator = StateEstimator(settings)
        self._pose: Pose2D | None = None

    @property
    def pose(self) -> Pose2D | None:
        """The latest pose, None until the filter has started (a good GNSS fix)."""
        return self._pose

    def step(
        self,
        imu: Sequence[ImuSample],
        gnss: Sequence[GnssFix],
        wheels: Sequence[WheelSpeeds],
    ) -> Pose2D | None:
        """The cycle's measurements in; the pose after the last IMU sample (or the latest)."""
        for sample in imu:
            pose = self.estimator.add_imu(sample)
            if pose is not None:
                self._pose = pose
        for fix in gnss:
            self.estimator.add_gnss(fix)
        for w in wheels:
            self.estimator.add_wheels(w)
        return self._pose

    def problems(self) -> list[str]:
        """Bad input seen so far, one line per kind."""
        return self.estimator.problems()


SAME_TIME_S = 1e-6  # stamps this close are one time (their sums' rounding, not a motion)


def pose_at(pose: Pose2D, stamp: float) -> Pose2D:
    """The pose moved to `stamp` at its own velocity (constant twist: the body's vx, vy and yaw
    rate), for a measurement a little older or newer than the estimate (a LiDAR scan completes
    a turn, 100 ms, after its middle); the same object when the stamps agree to SAME_TIME_S."""
    dt = stamp - pose.stamp
    if abs(dt) < SAME_TIME_S:
        return pose
    heading = pose.yaw + 0.5 * pose.yaw_rate * dt  # the arc's mean heading
    c, s = math.cos(heading), math.sin(heading)
    return replace(pose, stamp=stamp, x=pose.x + (c * pose.vx - s * pose.vy) * dt,
                   y=pose.y + (s * pose.vx + c * pose.vy) * dt,
                   yaw=pose.yaw + pose.yaw_rate * dt)  # fmt: skip
