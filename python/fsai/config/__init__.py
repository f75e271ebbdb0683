"""Typed configuration: YAML files applied onto the C++ core's config structs.

The defaults live once, in the C++ structs; a YAML file names the values to set. Unknown keys,
wrong types and non-finite numbers are errors that name the key, so a typo never passes silently.
"""

from __future__ import annotations

import math
from importlib import resources
from pathlib import Path
from typing import Any

import yaml


class ConfigError(ValueError):
    """A configuration file or mapping that cannot be applied."""


def default_path(name: str) -> Path:
    """The path of a default configuration file shipped with the package, e.g. "lidar.yaml"."""
    return Path(str(resources.files("fsai.config").joinpath(name)))


def load_yaml(path: str | Path) -> dict[str, Any]:
    """Reads a YAML mapping; a missing file, bad YAML or a non-mapping is a ConfigError."""
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except OSError as e:
        raise ConfigError(f"{path}: cannot read: {e}") from e
    except yaml.YAMLError as e:
        raise ConfigError(f"{path}: not valid YAML: {e}") from e
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: the top level must be a mapping, got {type(data).__name__}")
    return data


def _is_enum(value: object) -> bool:
    return hasattr(type(value), "__members__")


def _convert(current: object, value: object, where: str) -> object:
    if _is_enum(current):
        members = type(current).__members__
        if not isinstance(value, str) or value.upper() not in members:
            names = ", ".join(m.lower() for m in members)
            raise ConfigError(f"{where}: expected one of {names}, got {value!r}")
        return members[value.upper()]
    if isinstance(current, str):
        if not isinstance(value, str):
            raise ConfigError(f"{where}: expected a string, got {value!r}")
        return value
    if isinstance(current, tuple):
        ok = isinstance(value, list | tuple) and all(
            not isinstance(v, bool) and isinstance(v, int | float) and math.isfinite(v)
            for v in value
        )
        if not ok:
            raise ConfigError(f"{where}: expected a list of finite numbers, got {value!r}")
        return tuple(float(v) for v in value)
    if isinstance(current, bool):
        if not isinstance(value, bool):
            raise ConfigError(f"{where}: expected true or false, got {value!r}")
        return value
    if isinstance(current, int):
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where}: expected an integer, got {value!r}")
        return value
    if isinstance(current, float):
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"{where}: expected a number, got {value!r}")
        if not math.isfinite(value):
            raise ConfigError(f"{where}: must be finite, got {value!r}")
        return float(value)
    raise ConfigError(f"{where}: is a section, expected a mapping, got {value!r}")


def apply_mapping(target: Any, mapping: dict[str, Any], where: str = "config") -> Any:
    """Sets the attributes of `target` (a bound C++ config struct or a mutable dataclass) from a
    nested mapping: sections recurse, enums take their names, numbers, strings and lists of
    numbers are checked."""
    if not isinstance(mapping, dict):
        raise ConfigError(f"{where}: expected a mapping, got {mapping!r}")
    for key, value in mapping.items():
        name = f"{where}.{key}"
        if key.startswith("_") or not hasattr(target, key):
            raise ConfigError(f"{name}: unknown parameter")
        current = getattr(target, key)
        if isinstance(value, dict):
            if isinstance(current, bool | int | float | str | tuple) or _is_enum(current):
                raise ConfigError(f"{name}: expected a value, got a mapping")
            apply_mapping(current, value, name)
        else:
            setattr(target, key, _convert(current, value, name))
    return target
