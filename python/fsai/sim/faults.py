"""Faults injected into a simulated run: sensors lost, blinded, frozen or wrong, the CAN bus
lossy or late, the VCU faulting, the steering actuator stuck.

A fault is named ``KIND@START[:DURATION][=VALUE]`` (times in s of simulated time; no duration:
to the end), e.g. ``lidar_drop@12:2``, ``gnss_jump@10=5`` (5 m), ``can_loss@8:3=0.3``. The
runner passes every step's readings, commands and CAN frames through a :class:`FaultPlan`.
docs/reliability.md says what the stack is expected to do about each.
"""

from __future__ import annotations

import math
import re
from collections.abc import Collection
from dataclasses import dataclass, replace

import numpy as np

from fsai.msgs import GnssFix, ImuSample, SensorReadings, StereoImages, VehicleCommand

KINDS = {
    "lidar_drop": "no LiDAR scans",
    "camera_drop": "no stereo pairs",
    "camera_black": "the stereo pairs all black",
    "camera_freeze": "the stereo pairs frozen on the last one (stamps go on)",
    "gnss_outage": "no GNSS fixes",
    "gnss_jump": "the GNSS fixes moved VALUE m north",
    "imu_drop": "no IMU samples",
    "imu_bias": "VALUE rad/s added to the gyro's yaw rate",
    "imu_freeze": "the IMU samples frozen on the last one (stamps go on)",
    "wheels_drop": "no wheel speeds",
    "can_loss": "each CAN frame lost with probability VALUE (both ways)",
    "can_delay": "every CAN frame delivered VALUE s late (both ways)",
    "vcu_fault": "the VCU's emergency brake (a shutdown-circuit fault)",
    "steering_stuck": "the steering actuator stuck at its angle",
}
_FORM = "KIND@START[:DURATION][=VALUE], e.g. lidar_drop@12:2 or gnss_jump@10=5"
# The fields split apart first, each then checked on its own (so that an error can name it).
_SPEC = re.compile(r"^(?P<kind>[^@]+)@(?P<start>[^:=]*)(:(?P<duration>[^=]*))?(=(?P<value>.*))?$")
_TIME = re.compile(r"[0-9]+(\.[0-9]*)?|\.[0-9]+")  # s: 12, 12.5, .5
_VALUE = re.compile(r"[+-]?([0-9]+(\.[0-9]*)?|\.[0-9]+)([eE][+-]?[0-9]+)?")  # -0.03, 1e-3
_EARTH_RADIUS_M = 6_378_137.0


@dataclass(frozen=True)
class Fault:
    """One fault: its kind, when it starts and for how long (s), and its value."""

    kind: str
    start_s: float
    duration_s: float = math.inf
    value: float = math.nan

    def active(self, t: float) -> bool:
        return self.start_s <= t < self.start_s + self.duration_s


def parse_fault(text: str) -> Fault:
    """A fault from ``KIND@START[:DURATION][=VALUE]``; ValueError naming what is wrong."""
    m = _SPEC.match(text.strip())
    if m is None:
        raise ValueError(f"--fault {text!r}: expected {_FORM}")
    kind = m["kind"]
    if kind not in KINDS:
        raise ValueError(f"--fault {text!r}: unknown kind {kind!r}; known: {', '.join(KINDS)}")

    def number(field: str, raw: str, form: re.Pattern[str], what: str) -> float:
        if form.fullmatch(raw) is None:
            raise ValueError(f"--fault {text!r}: {field} {raw!r} is not {what}; "
                             f"expected {_FORM}")  # fmt: skip
        return float(raw)

    start = number("START", m["start"], _TIME, "a time in s (e.g. 12 or 12.5)")
    duration = math.inf
    if m["duration"] is not None:
        duration = number("DURATION", m["duration"], _TIME, "a time in s (e.g. 2 or 0.5)")
    value = math.nan
    if m["value"] is not None:
        value = number("VALUE", m["value"], _VALUE, "a number (e.g. 5, -0.03 or 1e-3)")
    needs_value = kind in ("gnss_jump", "imu_bias", "can_loss", "can_delay")
    if needs_value and not math.isfinite(value):
        raise ValueError(f"--fault {text!r}: {kind} needs =VALUE ({KINDS[kind]})")
    if kind == "can_loss" and not 0.0 <= value <= 1.0:
        raise ValueError(f"--fault {text!r}: can_loss's VALUE is a probability in [0, 1]")
    if kind == "can_delay" and not 0.0 <= value <= 1.0:
        raise ValueError(f"--fault {text!r}: can_delay's VALUE is a delay in [0, 1] s")
    if duration <= 0.0:
        raise ValueError(f"--fault {text!r}: the duration must be positive")
    return Fault(kind, start, duration, value)


class FaultPlan:
    """The run's faults, applied to each step's readings, command and CAN frames."""

    def __init__(self, faults: list[Fault], seed: int = 0) -> None:
        self.faults = list(faults)
        self.rng = np.random.default_rng(seed + 99)
        self._last_stereo: StereoImages | None = None
        self._last_imu: ImuSample | None = None
        self._stuck_deg: float | None = None
        self._delayed: dict[str, list[tuple[float, object]]] = {}
        self.vcu_fault_due = False
        self.applied: dict[str, int] = {}

    def _on(self, kind: str, t: float) -> Fault | None:
        for f in self.faults:
            if f.kind == kind and f.active(t):
                self.applied[kind] = self.applied.get(kind, 0) + 1
                return f
        return None

    def readings(self, t: float, r: SensorReadings) -> SensorReadings:
        """The readings as the faulty sensors deliver them at `t`."""
        if not self.faults:
            return r
        lidar = [] if self._on("lidar_drop", t) else r.lidar
        stereo = self._stereo(t, r.stereo)
        gnss = [] if self._on("gnss_outage", t) else self._gnss(t, r.gnss)
        imu = [] if self._on("imu_drop", t) else self._imu(t, r.imu)
        wheels = [] if self._on("wheels_drop", t) else r.wheels
        return SensorReadings(lidar, stereo, imu, gnss, wheels)

    def _stereo(self, t: float, pairs: list[StereoImages]) -> list[StereoImages]:
        if self._on("camera_drop", t):
            return []
        out = []
        for p in pairs:
            if self._on("camera_black", t):
                p = replace(p, left=np.zeros_like(p.left), right=np.zeros_like(p.right))
            elif self._on("camera_freeze", t) and self._last_stereo is not None:
                p = replace(self._last_stereo, stamp=p.stamp)
            else:
                self._last_stereo = p
            out.append(p)
        return out

    def _gnss(self, t: float, fixes: list[GnssFix]) -> list[GnssFix]:
        f = self._on("gnss_jump", t)
        if f is None:
            return fixes
        dlat = math.degrees(f.value / _EARTH_RADIUS_M)
        return [replace(x, latitude_deg=x.latitude_deg + dlat) for x in fixes]

    def _imu(self, t: float, samples: list[ImuSample]) -> list[ImuSample]:
        out = []
        for s in samples:
            bias = self._on("imu_bias", t)
            if bias is not None:
                gyro = np.array(s.angular_velocity, dtype=float)
                gyro[2] += bias.value
                s = replace(s, angular_velocity=gyro)
            if self._on("imu_freeze", t) and self._last_imu is not None:
                s = replace(self._last_imu, stamp=s.stamp)
            else:
                self._last_imu = s
            out.append(s)
        return out

    def command(self, t: float, command: VehicleCommand, steering_deg: float) -> VehicleCommand:
        """The command the plant gets (a stuck actuator holds the steering it had)."""
        if self._on("vcu_fault", t):  # each fault on its own: both may be active at once
            self.vcu_fault_due = True
        if self._on("steering_stuck", t):
            if self._stuck_deg is None:
                self._stuck_deg = steering_deg
            return replace(command, steering_deg=self._stuck_deg)
        self._stuck_deg = None
        return command

    def vcu_frames(self, t: float, frames: list, wheel_ids: Collection[int]) -> list:
        """The VCU's frames (over ``--can``) as its sensors leave them at `t`: without the
        frames in `wheel_ids` (VCU2AI_Speeds, VCU2AI_Wheel_counts) while the wheel-speed
        sensors are lost, as the VCU then has no wheel speeds to send."""
        if self.faults and self._on("wheels_drop", t):
            return [f for f in frames if f.arbitration_id not in wheel_ids]
        return frames

    def frames(self, t: float, frames: list, way: str) -> list:
        """CAN frames going one `way` ("to_vcu", "to_ai") as a lossy or late bus delivers
        them at `t`."""
        if not self.faults:
            return frames
        loss = self._on("can_loss", t)
        if loss is not None:
            frames = [f for f in frames if self.rng.random() >= loss.value]
        waiting = self._delayed.setdefault(way, [])
        delay = self._on("can_delay", t)
        if delay is not None:
            waiting += [(t + delay.value, f) for f in frames]
            frames = []
        due = [f for when, f in waiting if when <= t]
        self._delayed[way] = [(when, f) for when, f in waiting if when > t]
        return due + frames
