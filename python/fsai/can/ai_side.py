"""The AI computer's side of the ADS-DV interface, clock-driven: frames and time in, frames out.

Each :meth:`AiSide.step` takes the time and the frames received since the last step, and
returns the five AI2VCU frames to send now (every 10 ms). It

- echoes the VCU's handshake bit;
- follows the VCU's AS state: MISSION_STATUS SELECTED in AS_READY (drive and steer 0,
  NEUTRAL), FORWARD and RUNNING once AS_DRIVING with GO_SIGNAL; after :meth:`finish`, brakes to
  rest and only then sends FINISHED;
- never requests torque and brake together, clamps steer and torque to the limits the VCU
  reports (0 until a VCU2AI_Status has been heard, and again when it falls silent) and to the
  torque cap by the fastest wheel, and refuses to send on a forbidden identifier;
- turns VCU2AI wheel speeds, steering angle and PCAN-GPS frames into the stack's
  :class:`~fsai.msgs.WheelSpeeds`, :class:`~fsai.msgs.ImuSample` and :class:`~fsai.msgs.GnssFix`;
- brakes and sends ESTOP_REQUEST when its :class:`~fsai.can.watchdog.Watchdog` trips.

Nothing here sleeps or reads a clock, so tests run it in simulated time; the real-time runner
(:mod:`fsai.can.runner`) calls it every 10 ms on a live bus.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Iterable
from dataclasses import dataclass, field

import can
import numpy as np

from fsai.can.codec import Codec, Decoded, check_tx
from fsai.can.config import CanConfig, torque_cap_nm
from fsai.can.pcan_gps import PcanGpsAssembler
from fsai.can.protocol import AsState, Direction, MissionStatus, ShutdownCause
from fsai.can.watchdog import Watchdog
from fsai.msgs import GnssFix, ImuSample, WheelSpeeds

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class DriveRequest:
    """What the stack's controller asks of the car (SI; steering positive left).

    Attributes
    ----------
    axle_torque_nm
        Total drive torque request (Nm), split between the axles by ``front_torque_share``.
    steering_rad
        Front wheel angle request (rad).
    brake_pct
        Hydraulic brake request (% of full pressure), front and rear alike.
    axle_speed_max_rpm
        Axle speed limit (rpm), sent as motor rpm (x belt ratio, within 0..4000); None for the
        configured motor speed limit.
    speed_actual_mps, speed_demand_mps, lap_counter, cones_count_actual, cones_count_all
        Reported in AI2VCU_Status for the VCU's log.
    """

    axle_torque_nm: float = 0.0
    steering_rad: float = 0.0
    brake_pct: float = 0.0
    axle_speed_max_rpm: float | None = None
    speed_actual_mps: float = 0.0
    speed_demand_mps: float = 0.0
    lap_counter: int = 0
    cones_count_actual: int = 0
    cones_count_all: int = 0


@dataclass
class VcuView:
    """The VCU as last heard on the bus."""

    heard: bool = False
    last_status_s: float = -math.inf
    handshake: int = 0
    as_state: int = int(AsState.AS_OFF)
    ami_state: int = 0
    go: bool = False
    shutdown_cause: int = 0
    faults: dict[str, int] = field(default_factory=dict)
    angle_max_deg: float = 0.0
    front_trq_max_nm: float = 0.0
    rear_trq_max_nm: float = 0.0
    steer_angle_deg: float = 0.0
    wheel_rpm: np.ndarray = field(default_factory=lambda: np.zeros(4))
    pulse_counts: np.ndarray = field(default_factory=lambda: np.zeros(4, dtype=np.uint16))
    brake_pct: tuple[float, float] = (0.0, 0.0)


@dataclass
class Measurements:
    """The stack's messages read from the bus since the last :meth:`AiSide.take_measurements`."""

    imu: list[ImuSample] = field(default_factory=list)
    gnss: list[GnssFix] = field(default_factory=list)
    wheels: list[WheelSpeeds] = field(default_factory=list)


@dataclass(frozen=True)
class Sent:
    """The values of the last AI2VCU cycle (for tests, logs and the run report)."""

    mission_status: int
    direction: int
    estop: bool
    front_torque_nm: float
    rear_torque_nm: float
    steer_deg: float
    brake_pct: float


class AiSide:
    """The AI computer's protocol logic (see the module docstring).

    Parameters
    ----------
    config
        The CAN configuration (the AI section, the watchdog's and the layout variant).
    codec
        A codec of the same variant; by default a new one.
    """

    def __init__(self, config: CanConfig | None = None, codec: Codec | None = None) -> None:
        self.config = config or CanConfig()
        self.codec = codec or Codec(self.config.variant)
        self.vcu = VcuView()
        self.watchdog = Watchdog(self.config.watchdog)
        self.request = DriveRequest()
        self.finishing = False
        self.sent: Sent | None = None
        self.steps = 0
        self._measurements = Measurements()
        self._gps = PcanGpsAssembler(
            self.config.gnss.horizontal_sigma_m, latency_s=self.config.gnss.latency_s
        )
        self._rest_since: float | None = None
        self._finished_sent = False
        self._logged_state: int | None = None

    # --- the stack's side ---------------------------------------------------------------------

    def set_request(self, request: DriveRequest) -> None:
        """The controller's latest request (replaced atomically: safe from another thread)."""
        self.request = request

    def finish(self) -> None:
        """The mission is done: brake to rest, then send MISSION_STATUS = FINISHED."""
        self.finishing = True

    def take_measurements(self) -> Measurements:
        """The IMU samples, GNSS fixes and wheel speeds read since the last call."""
        out, self._measurements = self._measurements, Measurements()
        return out

    @property
    def as_state(self) -> AsState:
        """The VCU's AS state as last heard."""
        return AsState(self.vcu.as_state)

    # --- one cycle ----------------------------------------------------------------------------

    def step(self, now_s: float, frames: Iterable[can.Message]) -> list[can.Message]:
        """Reads `frames` (received since the last step) and returns the five AI2VCU frames."""
        for msg in frames:
            decoded = self.codec.decode_checked(msg)
            if decoded is not None:
                self._read(decoded, now_s)
        if self.vcu.heard and now_s - self.vcu.last_status_s > self.config.ai.vcu_timeout_s:
            self.vcu.heard = False
            log.warning("VCU silent for %.3f s: limits set to 0", now_s - self.vcu.last_status_s)
        self.steps += 1
        return self._frames(now_s)

    def _read(self, d: Decoded, now_s: float) -> None:
        s, vcu = d.signals, self.vcu
        if d.name == "VCU2AI_Status":
            vcu.heard, vcu.last_status_s = True, now_s
            vcu.handshake = int(s["HANDSHAKE"])
            vcu.as_state, vcu.ami_state = int(s["AS_STATE"]), int(s["AMI_STATE"])
            vcu.go = bool(s["GO_SIGNAL"])
            vcu.shutdown_cause = int(s["SHUTDOWN_CAUSE"])
            vcu.faults = {k: int(v) for k, v in s.items() if k.endswith("_FAULT")}
            self._log_state()
        elif d.name == "VCU2AI_Steer":
            vcu.angle_max_deg = float(s["ANGLE_MAX"])
            vcu.steer_angle_deg = float(s["ANGLE"])
        elif d.name == "VCU2AI_Drive_F":
            vcu.front_trq_max_nm = float(s["FRONT_AXLE_TRQ_MAX"])
        elif d.name == "VCU2AI_Drive_R":
            vcu.rear_trq_max_nm = float(s["REAR_AXLE_TRQ_MAX"])
        elif d.name == "VCU2AI_Brake":
            vcu.brake_pct = (float(s["HYD_PRESS_F_pct"]), float(s["HYD_PRESS_R_pct"]))
        elif d.name == "VCU2AI_Wheel_counts":
            vcu.pulse_counts = np.array([s[f"{w}_PULSE_COUNT"] for w in ("FL", "FR", "RL", "RR")],
                                        dtype=np.uint16)  # fmt: skip
        elif d.name == "VCU2AI_Speeds":
            vcu.wheel_rpm = np.array([s[f"{w}_WHEEL_SPEED"] for w in ("FL", "FR", "RL", "RR")],
                                     dtype=float)  # fmt: skip
            self._measurements.wheels.append(WheelSpeeds(
                now_s, "base_link", vcu.wheel_rpm.copy(), vcu.pulse_counts.copy(),
                math.radians(vcu.steer_angle_deg)))  # fmt: skip
        elif d.name.startswith("PCAN_GPS_"):
            out = self._gps.add(d, now_s)
            if isinstance(out, ImuSample):
                self._measurements.imu.append(out)
            elif isinstance(out, GnssFix):
                self._measurements.gnss.append(out)

    def _log_state(self) -> None:
        vcu = self.vcu
        if vcu.as_state == self._logged_state:
            return
        self._logged_state = vcu.as_state
        name = AsState(vcu.as_state).name if vcu.as_state in AsState._value2member_map_ else "?"
        if vcu.as_state == AsState.EMERGENCY_BRAKE:
            cause = ShutdownCause(vcu.shutdown_cause).name if vcu.shutdown_cause <= 11 else "?"
            faults = [k for k, v in vcu.faults.items() if v]
            log.error("VCU in EMERGENCY_BRAKE: shutdown cause %s, faults %s", cause, faults)
        else:
            log.info("VCU AS state %s", name)

    # --- what to send -------------------------------------------------------------------------

    def _frames(self, now_s: float) -> list[can.Message]:
        cfg, vcu, req = self.config.ai, self.vcu, self.request
        mission, direction, estop = MissionStatus.NOT_SELECTED, Direction.NEUTRAL, False
        torque = steer_deg = brake = 0.0
        state = vcu.as_state if vcu.heard else int(AsState.AS_OFF)
        if state == AsState.AS_READY and vcu.ami_state != 0:
            mission = MissionStatus.SELECTED
        elif state == AsState.AS_DRIVING and vcu.go:
            self.watchdog.arm(now_s)
            mission, direction = MissionStatus.RUNNING, Direction.FORWARD
            steer_deg, torque, brake = (
                math.degrees(req.steering_rad),
                req.axle_torque_nm,
                req.brake_pct,
            )
            why = self.watchdog.check(now_s)
            if why is not None:
                estop, torque, brake = True, 0.0, cfg.estop_brake_pct
            elif self.finishing:
                torque, brake = 0.0, cfg.finish_brake_pct
                mission = MissionStatus.FINISHED if self._at_rest(now_s) else MissionStatus.RUNNING
        elif state == AsState.AS_FINISHED:
            mission = MissionStatus.FINISHED
        front, rear, steer_deg, brake = self._limit(torque, steer_deg, brake)
        speed_max = cfg.motor_speed_max_rpm
        if req.axle_speed_max_rpm is not None:
            speed_max = _finite(req.axle_speed_max_rpm) * cfg.belt_ratio
        speed_max = min(max(speed_max, 0.0), 4000.0)
        self.sent = Sent(int(mission), int(direction), estop, front, rear, steer_deg, brake)
        if mission == MissionStatus.FINISHED and not self._finished_sent:
            self._finished_sent = True
            log.info("car at rest: MISSION_STATUS FINISHED")
        c = self.codec
        frames = [
            c.encode("AI2VCU_Status", {
                "HANDSHAKE": vcu.handshake if vcu.heard else 0, "ESTOP_REQUEST": int(estop),
                "MISSION_STATUS": int(mission), "DIRECTION_REQUEST": int(direction),
                "LAP_COUNTER": min(max(req.lap_counter, 0), 15),
                "CONES_COUNT_ACTUAL": min(max(req.cones_count_actual, 0), 255),
                "CONES_COUNT_ALL": min(max(req.cones_count_all, 0), 65535),
                "VEH_SPEED_ACTUAL": _kmh(req.speed_actual_mps),
                "VEH_SPEED_DEMAND": _kmh(req.speed_demand_mps)}, now_s),
            c.encode("AI2VCU_Drive_F", {"FRONT_AXLE_TRQ_REQUEST": front,
                                        "FRONT_MOTOR_SPEED_MAX": round(speed_max)}, now_s),
            c.encode("AI2VCU_Drive_R", {"REAR_AXLE_TRQ_REQUEST": rear,
                                        "REAR_MOTOR_SPEED_MAX": round(speed_max)}, now_s),
            c.encode("AI2VCU_Steer", {"STEER_REQUEST": steer_deg}, now_s),
            c.encode("AI2VCU_Brake", {"HYD_PRESS_F_REQ_pct": brake, "HYD_PRESS_R_REQ_pct": brake},
                     now_s),
        ]  # fmt: skip
        return [check_tx(f) for f in frames]

    def _limit(
        self, torque: float, steer_deg: float, brake: float
    ) -> tuple[float, float, float, float]:
        """(front Nm, rear Nm, steer deg, brake %) within the VCU's limits, on the bus's grid."""
        cfg, vcu = self.config.ai, self.vcu
        brake = _grid(min(max(_finite(brake), 0.0), 100.0), 0.5)
        torque = max(_finite(torque), 0.0) if brake == 0.0 else 0.0
        front_max = vcu.front_trq_max_nm if vcu.heard else 0.0
        rear_max = vcu.rear_trq_max_nm if vcu.heard else 0.0
        angle_max = vcu.angle_max_deg if vcu.heard else 0.0
        cap = torque_cap_nm(
            float(np.max(vcu.wheel_rpm)), cfg.torque_cap_rpm, cfg.torque_cap_nm, 195.0
        )
        front = min(torque * cfg.front_torque_share, front_max, cap)
        rear = min(torque * (1.0 - cfg.front_torque_share), rear_max, cap)
        steer = min(max(_finite(steer_deg), -angle_max), angle_max)
        return _grid_down(front, 0.1), _grid_down(rear, 0.1), _grid_toward0(steer, 0.1), brake

    def _at_rest(self, now_s: float) -> bool:
        if float(np.max(self.vcu.wheel_rpm)) >= self.config.ai.standstill_rpm:
            self._rest_since = None
            return False
        if self._rest_since is None:
            self._rest_since = now_s
        return now_s - self._rest_since >= self.config.ai.standstill_hold_s - 1e-9


def _finite(x: float) -> float:
    return float(x) if math.isfinite(x) else 0.0


def _kmh(speed_mps: float) -> int:
    return int(min(max(round(_finite(speed_mps) * 3.6), 0), 255))


def _grid(x: float, step: float) -> float:
    return round(round(x / step) * step, 6)


def _grid_down(x: float, step: float) -> float:
    return max(round(math.floor(x / step + 1e-9) * step, 6), 0.0)


def _grid_toward0(x: float, step: float) -> float:
    return math.copysign(round(math.floor(abs(x) / step + 1e-9) * step, 6), x)
