"""Missions: the state machines of the FS-AI events and inspections, by name."""

from __future__ import annotations

from fsai.events import DEFAULT_LAPS, REFEREE_EVENT
from fsai.mission.base import (
    AccelerationConfig,
    EbsTestConfig,
    InspectionConfig,
    Mission,
    MissionConfig,
    MissionDecision,
    MissionInput,
    Phase,
    SkidpadConfig,
)
from fsai.mission.dynamic import Acceleration, Autocross, Skidpad, Trackdrive
from fsai.mission.laps import LapCounter, StartLine, line_from_cones, line_through_pose
from fsai.mission.static import EbsTest, InspectionA, InspectionB

MISSIONS: dict[str, type[Mission]] = {
    "acceleration": Acceleration,
    "skidpad": Skidpad,
    "autocross": Autocross,
    "trackdrive": Trackdrive,
    "inspection": InspectionA,
    "inspection-b": InspectionB,
    "ebs-test": EbsTest,
}


def make_mission(name: str, config: MissionConfig | None = None) -> Mission:
    """The mission called `name` (one of :data:`MISSIONS`)."""
    if name not in MISSIONS:
        raise ValueError(f"unknown mission {name!r}; expected one of {', '.join(MISSIONS)}")
    return MISSIONS[name](config)


__all__ = [
    "DEFAULT_LAPS",
    "MISSIONS",
    "REFEREE_EVENT",
    "Acceleration",
    "AccelerationConfig",
    "Autocross",
    "EbsTest",
    "EbsTestConfig",
    "InspectionA",
    "InspectionB",
    "InspectionConfig",
    "LapCounter",
    "Mission",
    "MissionConfig",
    "MissionDecision",
    "MissionInput",
    "Phase",
    "Skidpad",
    "SkidpadConfig",
    "StartLine",
    "Trackdrive",
    "line_from_cones",
    "line_through_pose",
    "make_mission",
]  # fmt: skip
