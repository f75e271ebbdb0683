"""The names a run is made of, stated once for the stack, the simulator and the commands: the
FS-AI missions, each one's default laps and the event its referee judges (FS rules,
../shared/fs-rules.md), the mission chosen on the car for each (the ADS-DV's AMI_STATE), and the
simulator's presets a run names (its lighting and GNSS presets, sensors.yaml's; a test keeps
them equal)."""

from __future__ import annotations

from fsai.can.protocol import Mission

MISSION_NAMES: tuple[str, ...] = ("acceleration", "skidpad", "autocross", "trackdrive",
                                  "inspection", "inspection-b", "ebs-test")  # fmt: skip
DEFAULT_LAPS = {"trackdrive": 10, "autocross": 1, "skidpad": 4, "acceleration": 1}
# The referee's event for each mission (inspections are judged as a trackdrive that never ends).
REFEREE_EVENT = {
    "acceleration": "acceleration", "skidpad": "skidpad", "autocross": "autocross",
    "trackdrive": "trackdrive", "inspection": "trackdrive", "inspection-b": "trackdrive",
    "ebs-test": "trackdrive",
}  # fmt: skip
# The mission chosen on the car (AMI_STATE) for each of the stack's missions.
AMI_MISSION = {
    "acceleration": Mission.ACCELERATION, "skidpad": Mission.SKIDPAD,
    "autocross": Mission.AUTOCROSS, "trackdrive": Mission.TRACK_DRIVE,
    "inspection": Mission.STATIC_INSPECTION_A, "inspection-b": Mission.STATIC_INSPECTION_B,
    "ebs-test": Mission.TRACK_DRIVE,
}  # fmt: skip
# The stack's mission for the one chosen on the car (the EBS test is driven as a trackdrive).
MISSION_OF_AMI = {int(v): k for k, v in AMI_MISSION.items() if k != "ebs-test"}
LIGHTINGS: tuple[str, ...] = ("noon", "low_sun", "dusk", "overcast")
GNSS_PRESETS: tuple[str, ...] = ("rtk", "standard")
DEFAULT_TRACK = "eufs_small_track"
DEFAULT_TRACKS = {"acceleration": "eufs_acceleration", "skidpad": "eufs_skidpad"}


def default_track(mission: str) -> str:
    """The built-in track a mission runs on when none is named."""
    return DEFAULT_TRACKS.get(mission, DEFAULT_TRACK)
