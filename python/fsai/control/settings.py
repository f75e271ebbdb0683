"""control.yaml applied onto the C++ controllers' configs."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from fsai._core import control as _core
from fsai.config import ConfigError, apply_mapping, default_path, load_yaml

SECTIONS = ("pure_pursuit", "speed")


@dataclass
class ControlSettings:
    """Everything the controllers are configured with (the bound C++ structs, read-write)."""

    pure_pursuit: _core.PurePursuitConfig
    speed: _core.SpeedControllerConfig


def load_control_settings(path: str | Path | None = None) -> ControlSettings:
    """Reads control.yaml (the packaged one when `path` is None) onto the C++ defaults.

    Raises
    ------
    ConfigError
        A missing or malformed file, an unknown section or key, a wrong type, naming it.
    """
    path = default_path("control.yaml") if path is None else Path(path)
    data = load_yaml(path)
    unknown = set(data) - set(SECTIONS)
    if unknown:
        raise ConfigError(f"{path}: unknown section {sorted(unknown)[0]!r}")
    return ControlSettings(
        pure_pursuit=apply_mapping(
            _core.PurePursuitConfig(), data.get("pure_pursuit", {}), "pure_pursuit"
        ),
        speed=apply_mapping(_core.SpeedControllerConfig(), data.get("speed", {}), "speed"),
    )
