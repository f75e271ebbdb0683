"""A scripted, physically consistent drive: the true planar state of the car at any time.

The car follows the single-track kinematic model at its rear axle (base_link): no lateral slip
there (vy = 0), yaw rate r = v * kappa, steering atan(wheelbase * kappa). A script is a list of
segments, each with a duration, a longitudinal acceleration and a curvature it ramps to; the
speed never goes below zero (braking ends in standstill). The state is integrated finely once
and interpolated, so that every sensor model sees one consistent truth.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Segment:
    """Part of a drive: `duration_s` long at `accel_mps2`, the curvature ramping linearly from
    the previous segment's to `curvature_1pm` over `ramp_s` (at most the duration)."""

    duration_s: float
    accel_mps2: float = 0.0
    curvature_1pm: float = 0.0
    ramp_s: float = 1.0


@dataclass(frozen=True)
class TrueState:
    """The true state at `t` (scalars or arrays): base_link pose in the world (ENU at the datum),
    body velocities, yaw rate, body accelerations of base_link, yaw acceleration and steering."""

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    yaw: np.ndarray
    vx: np.ndarray
    vy: np.ndarray
    yaw_rate: np.ndarray
    ax: np.ndarray  # d vx/dt - r vy: base_link's acceleration along body x (m/s^2)
    ay: np.ndarray  # d vy/dt + r vx
    yaw_accel: np.ndarray
    steering_rad: np.ndarray


def default_script() -> list[Segment]:
    """About 60 s: standstill, launch, straights, left and right curves, braking to a stop,
    a second lap of curves at 10 m/s and a final stop."""
    return [
        Segment(3.0),  # standstill: the filter learns the gyro bias
        Segment(5.0, accel_mps2=2.0),  # 0 -> 10 m/s
        Segment(3.0),
        Segment(6.0, curvature_1pm=1 / 20.0),  # left, R = 20 m (5 m/s^2)
        Segment(4.0, curvature_1pm=0.0),
        Segment(5.0, curvature_1pm=-1 / 15.0, accel_mps2=-0.6),  # right, slowing
        Segment(3.0, curvature_1pm=0.0, accel_mps2=0.6),
        Segment(4.0, accel_mps2=-2.5),  # brake to a stop
        Segment(3.0),  # standstill
        Segment(5.0, accel_mps2=2.0),
        Segment(8.0, curvature_1pm=1 / 30.0, ramp_s=2.0),
        Segment(6.0, curvature_1pm=-1 / 25.0, ramp_s=2.0),
        Segment(3.0, curvature_1pm=0.0),
        Segment(4.0, accel_mps2=-2.5),
        Segment(2.0),
    ]


class ScriptedDrive:
    """The true state of a scripted drive, from `x0, y0, yaw0` at rest at t = 0."""

    def __init__(
        self,
        script: list[Segment] | None = None,
        x0: float = 0.0,
        y0: float = 0.0,
        yaw0: float = 0.0,
        wheelbase_m: float = 1.53,
        step_s: float = 1e-3,
    ) -> None:
        self.script = default_script() if script is None else script
        if not self.script or any(s.duration_s <= 0 or s.ramp_s < 0 for s in self.script):
            raise ValueError("a script needs segments of positive duration and ramp >= 0")
        self.wheelbase_m = wheelbase_m
        self.duration_s = float(sum(s.duration_s for s in self.script))
        t = np.arange(0.0, self.duration_s + step_s / 2, step_s)
        accel, kappa, kappa_dot = self._profiles(t)
        v = np.zeros_like(t)
        for i in range(1, len(t)):
            v[i] = max(0.0, v[i - 1] + accel[i - 1] * step_s)
        accel = np.where((v <= 0.0) & (accel < 0.0), 0.0, accel)
        accel = np.r_[np.diff(v) / step_s, 0.0]
        r = v * kappa
        yaw = yaw0 + np.r_[0.0, np.cumsum(0.5 * (r[1:] + r[:-1]) * step_s)]
        heading_mid = 0.5 * (yaw[1:] + yaw[:-1])
        v_mid = 0.5 * (v[1:] + v[:-1])
        x = x0 + np.r_[0.0, np.cumsum(v_mid * np.cos(heading_mid) * step_s)]
        y = y0 + np.r_[0.0, np.cumsum(v_mid * np.sin(heading_mid) * step_s)]
        self._t = t
        self._cols = {
            "x": x, "y": y, "yaw": yaw, "vx": v, "yaw_rate": r, "ax": accel,
            "ay": v * r, "yaw_accel": accel * kappa + v * kappa_dot,
            "steering_rad": np.arctan(wheelbase_m * kappa),
        }  # fmt: skip

    def _profiles(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        accel = np.zeros_like(t)
        kappa = np.zeros_like(t)
        kappa_dot = np.zeros_like(t)
        start, k_prev = 0.0, 0.0
        for seg in self.script:
            inside = (t >= start) & (t < start + seg.duration_s)
            accel[inside] = seg.accel_mps2
            ramp = min(seg.ramp_s, seg.duration_s)
            tau = t[inside] - start
            if ramp > 0:
                a = np.clip(tau / ramp, 0.0, 1.0)
                kappa[inside] = k_prev + (seg.curvature_1pm - k_prev) * a
                kappa_dot[inside] = np.where(tau < ramp, (seg.curvature_1pm - k_prev) / ramp, 0.0)
            else:
                kappa[inside] = seg.curvature_1pm
            start += seg.duration_s
            k_prev = seg.curvature_1pm
        kappa[t >= start] = k_prev
        return accel, kappa, kappa_dot

    def state(self, t: float | np.ndarray) -> TrueState:
        """The true state at time(s) t, in [0, duration_s]."""
        t = np.asarray(t, dtype=np.float64)
        if np.any(t < 0) or np.any(t > self.duration_s + 1e-9):
            raise ValueError(f"t must lie in [0, {self.duration_s}] s")
        col = {k: np.interp(t, self._t, v) for k, v in self._cols.items()}
        return TrueState(t=t, vy=np.zeros_like(t), **col)
