"""Control: pure pursuit (lateral) and the speed PID (longitudinal), in C++ (fsai._core.control)."""

from fsai.control.controllers import (
    ControlStatus,
    LongitudinalCommand,
    LongitudinalMode,
    PurePursuit,
    SpeedController,
    SteeringCommand,
)
from fsai.control.path import path_to_base_link
from fsai.control.settings import ControlSettings, load_control_settings

__all__ = [
    "ControlSettings", "ControlStatus", "LongitudinalCommand", "LongitudinalMode", "PurePursuit",
    "SpeedController", "SteeringCommand", "load_control_settings", "path_to_base_link",
]  # fmt: skip
