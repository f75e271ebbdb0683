"""What the AI side knows: the VCU as heard, the measurements read off the bus for the stack, and
the values of the last AI2VCU cycle."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from fsai.can.protocol import AsState
from fsai.msgs import GnssFix, ImuSample, WheelSpeeds


@dataclass
class VcuView:
    """The VCU as the AI acts on it.

    ``as_state`` and ``go`` are the confirmed ones (``ai.confirm_frames`` frames in a row, by a
    legal change); ``heard_as_state`` and ``heard_go`` those of the last VCU2AI_Status frame.
    ``angle_max_deg`` is the last plausible ANGLE_MAX.
    """

    heard: bool = False
    last_status_s: float = -math.inf
    handshake: int = 0
    as_state: int = int(AsState.AS_OFF)
    ami_state: int = 0
    go: bool = False
    heard_as_state: int | None = None
    heard_go: bool = False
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
