"""The stack's watchdog: it stops the car when the stack cannot go on.

Faults, each latched with its reason: a sensor stale for longer than its limit (no message for
that long), the IMU frozen (``imu_frozen_samples`` samples in a row each bit-identical to the
one before, all six values, while the wheels turn), the estimator not started by
``estimator_start_s`` (no good GNSS fix) or giving non-finite values, no fresh path for longer
than ``no_path_s`` while driving, the car at rest for ``stuck_s`` while it is meant to drive (a
target speed above ``wants_to_move_mps``, or drive torque asked for). The stack then aborts the
mission: brake to rest.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from fsai.config.checks import non_negative, positive
from fsai.mission.base import Phase
from fsai.msgs import ImuSample, Pose2D

SENSORS = ("imu", "lidar", "wheels", "gnss", "camera")


@dataclass(frozen=True)
class WatchdogConfig:
    """The limits (s)."""

    imu_stale_s: float = 0.5
    lidar_stale_s: float = 0.5
    wheels_stale_s: float = 0.5
    gnss_stale_s: float = 1.0
    camera_stale_s: float = 0.5
    # A MEMS IMU's noise (some LSBs on every axis, more while the car moves) never gives the
    # same accelerations and rates twice in a row for long: this many samples in a row, each
    # bit-identical to the one before, while the wheels turn (faster than moving_mps), mean the
    # IMU is frozen (its samples still arrive, so it is not stale). 10: 0.1 s at 100 Hz.
    imu_frozen_samples: int = 10
    no_path_s: float = 0.5  # driving without a fresh path for longer stops the car
    estimator_start_s: float = 2.0  # the EKF must have started by then
    stuck_s: float = 5.0  # wanting to move but at rest this long: the car is stuck
    moving_mps: float = 0.3  # below this the car is at rest
    wants_to_move_mps: float = 1.0  # a target speed above this means the car should move
    # The steering actuator follows its request at 60 deg/s (vehicle.yaml), and pure pursuit asks
    # for no faster: a measured angle this far from the request for this long is a fault.
    steering_error_rad: float = 0.087  # 5 deg
    steering_error_s: float = 0.5
    # The pose (odom -> base_link) must move continuously: a step beyond what the car's speed
    # covers in a cycle, by this much and by pose_jump_sigmas of the estimate's own position
    # sigma before the step, means the estimator jumped (e.g. it took the GNSS again after
    # rejecting a jump of its fixes), and every cone tracked in odom is then wrong. (While the
    # estimate converges its sigma is large: a standard GNSS's first fixes move it by a metre.)
    pose_jump_m: float = 1.0
    pose_jump_sigmas: float = 5.0

    def __post_init__(self) -> None:
        positive(self, *(f"{s}_stale_s" for s in SENSORS), "no_path_s", "estimator_start_s",
                 "stuck_s", "imu_frozen_samples")  # fmt: skip
        non_negative(self, "moving_mps", "wants_to_move_mps")
        positive(self, "steering_error_rad", "steering_error_s", "pose_jump_m",
                 "pose_jump_sigmas")  # fmt: skip


@dataclass(frozen=True)
class WatchdogInput:
    """The stack's state in one cycle, as the watchdog checks it."""

    stamp: float
    pose: Pose2D | None
    phase: Phase
    plan_stamp: float  # when the stack last had a fresh path (-1 before the first)
    target_speed_mps: float  # the last cycle's
    speed_mps: float
    drive_torque_nm: float = 0.0  # the last cycle's command
    steering_request_rad: float = 0.0  # the last cycle's command
    steering_measured_rad: float = math.nan  # the VCU's latest report (NaN: none yet)
    wheel_speed_mps: float = math.nan  # the latest wheel speeds' mean (NaN: none yet)


class Watchdog:
    """Checks the stack once per cycle; :attr:`fault` is the first reason it found, or None."""

    def __init__(self, config: WatchdogConfig, sensors: Sequence[str]) -> None:
        unknown = set(sensors) - set(SENSORS)
        if unknown:
            raise ValueError(f"the watchdog knows no sensor {sorted(unknown)[0]!r}")
        self.config = config
        self.fault: str | None = None
        self._limits = {s: getattr(config, f"{s}_stale_s") for s in SENSORS if s in sensors}
        self._last: dict[str, float] = {}
        self._start: float | None = None  # the first check: the stack's start, on its clock
        self._still_since: float | None = None
        self._steer_off_since: float | None = None
        self._last_pose = None
        self._imu_values: tuple[float, ...] | None = None  # the last IMU sample's six values
        self._imu_repeats = 0  # samples in a row bit-identical to the one before

    def saw(self, sensor: str, stamp: float) -> None:
        """A message of `sensor` stamped `stamp` arrived."""
        if sensor in self._limits:
            self._last[sensor] = stamp

    def saw_imu(self, samples: Sequence[ImuSample]) -> None:
        """The IMU's samples, in order: counts those bit-identical to the one before (a NaN,
        never equal, counts as a change)."""
        for s in samples:
            values = (*np.asarray(s.linear_acceleration, dtype=float).tolist(),
                      *np.asarray(s.angular_velocity, dtype=float).tolist())  # fmt: skip
            self._imu_repeats = self._imu_repeats + 1 if values == self._imu_values else 0
            self._imu_values = values

    def check(self, inp: WatchdogInput) -> str | None:
        """The fault, if the stack cannot go on (it stays once found). The limits count from
        the first check (the stack's start, on whatever clock it runs: simulated or wall)."""
        if self._start is None:
            self._start = inp.stamp
        if self.fault is None:
            self.fault = self._find(inp)
        return self.fault

    def _find(self, inp: WatchdogInput) -> str | None:
        cfg, t = self.config, inp.stamp
        assert self._start is not None
        for name, limit in self._limits.items():
            last = self._last.get(name, self._start)
            if t - last > limit:
                return f"{name} stale: nothing for {t - last:.2f} s"
        if self._imu_repeats >= cfg.imu_frozen_samples and inp.wheel_speed_mps > cfg.moving_mps:
            return (f"imu frozen: {self._imu_repeats} samples in a row alike while the wheels "
                    f"turn at {inp.wheel_speed_mps:.1f} m/s")  # fmt: skip
        p = inp.pose
        if p is None:
            if t - self._start > cfg.estimator_start_s:
                return "the state estimator has not started (no good GNSS fix)"
            return None
        if not all(math.isfinite(v) for v in (p.x, p.y, p.yaw, p.vx, p.vy)):
            return "the state estimator gave non-finite values"
        jump = self._jump(p)
        if jump is not None:
            return jump
        if inp.phase in (Phase.DRIVE, Phase.STOP) and t - inp.plan_stamp > cfg.no_path_s:
            return f"no path for {t - max(inp.plan_stamp, 0.0):.2f} s"
        steering = self._steering(inp)
        if steering is not None:
            return steering
        asks = inp.target_speed_mps > cfg.wants_to_move_mps or inp.drive_torque_nm > 0.0
        wants = inp.phase is Phase.DRIVE and asks
        if wants and inp.speed_mps < cfg.moving_mps:
            self._still_since = t if self._still_since is None else self._still_since
            if t - self._still_since > cfg.stuck_s:
                return f"the car is stuck: at rest for {cfg.stuck_s:g} s while driving"
        else:
            self._still_since = None
        return None

    def _steering(self, inp: WatchdogInput) -> str | None:
        """The steering actuator not following its request while the car moves."""
        cfg, t = self.config, inp.stamp
        error = abs(inp.steering_request_rad - inp.steering_measured_rad)
        if inp.speed_mps < cfg.moving_mps or not error > cfg.steering_error_rad:
            self._steer_off_since = None
            return None
        self._steer_off_since = t if self._steer_off_since is None else self._steer_off_since
        if t - self._steer_off_since > cfg.steering_error_s:
            asked, measured = (
                math.degrees(v) for v in (inp.steering_request_rad, inp.steering_measured_rad)
            )
            return (f"the steering does not follow: asked {asked:.1f} deg, measured "
                    f"{measured:.1f} deg for {cfg.steering_error_s:g} s")  # fmt: skip
        return None

    def _jump(self, p: Pose2D) -> str | None:
        """A step of the pose beyond what its speed covers since the last one."""
        last, self._last_pose = self._last_pose, p
        if last is None or p.stamp <= last.stamp:
            return None
        covered = max(math.hypot(last.vx, last.vy), math.hypot(p.vx, p.vy)) * (p.stamp - last.stamp)
        step = math.hypot(p.x - last.x, p.y - last.y)
        sigma = 0.0
        if last.covariance is not None:
            sigma = math.sqrt(max(float(last.covariance[0, 0] + last.covariance[1, 1]), 0.0))
        cfg = self.config
        if step - covered > max(cfg.pose_jump_m, cfg.pose_jump_sigmas * sigma):
            return f"the state estimator jumped {step:.2f} m in {p.stamp - last.stamp:.2f} s"
        return None
