"""The ADS-DV interface's enumerations, as the raw values on the bus."""

from __future__ import annotations

from enum import IntEnum


class AsState(IntEnum):
    """VCU2AI_Status.AS_STATE (AS_INIT in the 2026 layout only)."""

    AS_INIT = 0
    AS_OFF = 1
    AS_READY = 2
    AS_DRIVING = 3
    EMERGENCY_BRAKE = 4
    AS_FINISHED = 5


class Mission(IntEnum):
    """VCU2AI_Status.AMI_STATE: the mission chosen on the car."""

    NOT_SELECTED = 0
    ACCELERATION = 1
    SKIDPAD = 2
    AUTOCROSS = 3
    TRACK_DRIVE = 4
    STATIC_INSPECTION_A = 5
    STATIC_INSPECTION_B = 6
    AUTONOMOUS_DEMO = 7


class MissionStatus(IntEnum):
    """AI2VCU_Status.MISSION_STATUS."""

    NOT_SELECTED = 0
    SELECTED = 1
    RUNNING = 2
    FINISHED = 3


class Direction(IntEnum):
    """AI2VCU_Status.DIRECTION_REQUEST (REVERSE is in the DBC, not in the spec)."""

    NEUTRAL = 0
    FORWARD = 1
    REVERSE = 2


class ShutdownCause(IntEnum):
    """VCU2AI_Status.SHUTDOWN_CAUSE."""

    NONE = 0
    AI_COMPUTER_REQUEST = 1
    HVIL_OPEN = 2
    HVIL_SHORT = 3
    EBS = 4
    OFFBOARD_CHARGER = 5
    AI_COMMS_LOST = 6
    AUTONOMOUS_BRAKING = 7
    MISSION_STATUS = 8
    CHARGE_PROCEDURE = 9
    BMS = 10
    BRAKE_PLAUSIBILITY = 11


# VCU2AI_Status fault flags, by the shutdown cause each one gives.
FAULT_SIGNALS: dict[ShutdownCause, str] = {
    ShutdownCause.AI_COMPUTER_REQUEST: "AI_ESTOP_REQUEST_FAULT",
    ShutdownCause.HVIL_OPEN: "HVIL_OPEN_FAULT",
    ShutdownCause.HVIL_SHORT: "HVIL_SHORT_FAULT",
    ShutdownCause.EBS: "EBS_FAULT",
    ShutdownCause.OFFBOARD_CHARGER: "OFFBOARD_CHARGER_FAULT",
    ShutdownCause.AI_COMMS_LOST: "AI_COMMS_LOST_FAULT",
    ShutdownCause.AUTONOMOUS_BRAKING: "AUTONOMOUS_BRAKING_FAULT",
    ShutdownCause.MISSION_STATUS: "MISSION_STATUS_FAULT",
    ShutdownCause.CHARGE_PROCEDURE: "CHARGE_PROCEDURE_FAULT",
    ShutdownCause.BMS: "BMS_FAULT",
    ShutdownCause.BRAKE_PLAUSIBILITY: "BRAKE_PLAUSIBILITY_FAULT",
}

STATUS_EBS_UNAVAILABLE, STATUS_EBS_ARMED, STATUS_EBS_TRIGGERED = 1, 2, 3
STATUS_BRK_READY = 1
MG_TO_M_S2 = 9.80665e-3  # PCAN-GPS acceleration: milli-g
KMH_TO_M_S = 1.0 / 3.6
