"""Typed configuration: YAML mappings applied onto config objects, and back.

A config object is a bound C++ config struct (its defaults live once, in C++) or a dataclass
(frozen or not: a frozen one is rebuilt with :func:`dataclasses.replace`, so its
``__post_init__`` checks run on the new values). :func:`apply_mapping` sets a nested mapping onto
one: unknown keys, wrong types and non-finite numbers are errors that name the key's path, so a
typo never passes silently; range checks raise ``ValueError("field: why")``, reported with the
path too. :func:`to_mapping` turns a config object back into plain YAML data, so every run can
write the configuration it ran with. :func:`merge` and :func:`parse_override` build the
mapping from files and ``--set section.key=value`` options (fsai.config.stack does it for the
whole stack).
"""

from __future__ import annotations

import dataclasses
import math
import typing
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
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
    except (OSError, UnicodeDecodeError) as e:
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


def _is_value(value: object) -> bool:
    return isinstance(value, bool | int | float | str | tuple) or _is_enum(value)


def _finite_number(value: object) -> bool:
    return not isinstance(value, bool) and isinstance(value, int | float) and math.isfinite(value)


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
        return _convert_list(current, value, where)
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


def _convert_list(current: tuple, value: object, where: str) -> tuple:
    """A list of names where the current value is one (non-empty), else of finite numbers."""
    if current and all(isinstance(v, str) for v in current):
        names = isinstance(value, list | tuple) and value
        if not (names and all(isinstance(v, str) and v for v in value)):
            raise ConfigError(f"{where}: expected a list of names, got {value!r}")
        return tuple(value)
    if not (isinstance(value, list | tuple) and all(_finite_number(v) for v in value)):
        raise ConfigError(f"{where}: expected a list of finite numbers, got {value!r}")
    return tuple(float(v) for v in value)


_ZERO = {float: 0.0, int: 0, str: "", bool: False}


def _hints(target: object) -> dict[str, Any]:
    if not dataclasses.is_dataclass(target):
        return {}
    try:
        return typing.get_type_hints(type(target))
    except (NameError, TypeError):  # an annotation only a type checker can resolve
        return {}


def _convert_field(current: object, value: object, where: str, hint: Any) -> object:
    """`value` for a field holding `current`; an optional field (``X | None``) takes null, and
    when it holds None, a value of X."""
    args = typing.get_args(hint) if hint is not None else ()
    optional = type(None) in args
    if value is None:
        if optional:
            return None
        raise ConfigError(f"{where}: expected a value, got null")
    if current is None:
        kinds = [a for a in args if a is not type(None)]
        current = _ZERO.get(kinds[0]) if len(kinds) == 1 else None
        if current is None:
            raise ConfigError(f"{where}: cannot be set from {value!r}")
    if typing.get_origin(hint) is tuple and args and args[0] is str and not current:
        if not (isinstance(value, list | tuple) and all(isinstance(v, str) for v in value)):
            raise ConfigError(f"{where}: expected a list of names, got {value!r}")
        return tuple(value)  # a list of names that may be empty
    converted = _convert(current, value, where)
    fixed = typing.get_origin(hint) is tuple and args and Ellipsis not in args
    if fixed and len(converted) != len(args):
        raise ConfigError(f"{where}: expected a list of {len(args)}, got {value!r}")
    return converted


def _field_names(target: object) -> set[str]:
    if dataclasses.is_dataclass(target):
        return {f.name for f in dataclasses.fields(target)}
    return {k for k in dir(target) if not k.startswith("_") and not callable(getattr(target, k))}


def apply_mapping(target: Any, mapping: dict[str, Any], where: str = "config") -> Any:
    """`target` (a bound C++ config struct or a dataclass) with the values of a nested mapping:
    sections recurse, enums take their names, numbers, strings and lists are checked. A C++
    struct is changed in place; a dataclass is rebuilt. Returns the result: always use it."""
    if not isinstance(mapping, dict):
        raise ConfigError(f"{where}: expected a mapping, got {mapping!r}")
    fields, hints = _field_names(target), _hints(target)
    changes: dict[str, Any] = {}
    for key, value in mapping.items():
        name = f"{where}.{key}"
        if not isinstance(key, str) or key.startswith("_") or key not in fields:
            raise ConfigError(f"{name}: unknown parameter")
        current = getattr(target, key)
        if isinstance(current, dict):
            changes[key] = _named_entries(current, value, name)
        elif isinstance(value, dict):
            if _is_value(current) or current is None:
                raise ConfigError(f"{name}: expected a value, got a mapping")
            changes[key] = apply_mapping(current, value, name)
        else:
            changes[key] = _convert_field(current, value, name, hints.get(key))
    if dataclasses.is_dataclass(target):
        return _rebuilt(target, changes, where)
    for key, value in changes.items():
        setattr(target, key, value)
    return target


def _named_entries(current: dict[str, Any], value: object, where: str) -> dict[str, Any]:
    """A mapping of named entries of one kind (e.g. the lighting presets): a named entry
    updates the one there is, a new name starts from the kind's defaults."""
    if not isinstance(value, dict):
        raise ConfigError(f"{where}: expected a mapping of named entries, got {value!r}")
    if not current:
        raise ConfigError(f"{where}: cannot take entries (it holds none to take the kind from)")
    kind = type(next(iter(current.values())))
    out = dict(current)
    for name, sub in value.items():
        out[str(name)] = apply_mapping(out.get(str(name), kind()), sub, f"{where}.{name}")
    return out


def _rebuilt(target: Any, changes: dict[str, Any], where: str) -> Any:
    if not changes:
        return target
    try:
        return dataclasses.replace(target, **changes)
    except ValueError as e:  # a range check of __post_init__: "field: why"
        raise ConfigError(f"{where}.{e}") from None


def checked(validate: Any, config: Any, where: str) -> Any:
    """`config` after ``validate(config)`` (a C++ core's range check, raising ValueError
    "field: why"), the error reported with the key's path."""
    try:
        validate(config)
    except ValueError as e:
        raise ConfigError(f"{where}.{e}") from None
    return config


def _plain_float(value: float) -> float:
    """A float as YAML should show it: a C++ float32 field's value by its shortest decimal."""
    single = np.float32(value)
    if math.isfinite(value) and float(single) == value:
        return float(str(single))
    return value


def to_mapping(obj: Any) -> Any:
    """A config object as plain YAML data (mappings, lists, numbers, strings, booleans)."""
    if _is_enum(obj):
        return obj.name.lower()
    if isinstance(obj, bool | int | str) or obj is None:
        return obj
    if isinstance(obj, float):
        return _plain_float(obj)
    if isinstance(obj, tuple | list):
        return [to_mapping(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return [to_mapping(v) for v in obj.tolist()]
    if isinstance(obj, dict):
        return {str(k): to_mapping(v) for k, v in obj.items()}
    return {name: to_mapping(getattr(obj, name)) for name in sorted(_field_names(obj))}


def merge(base: dict[str, Any], override: dict[str, Any]) -> dict[str, Any]:
    """`base` with `override` laid over it, mapping by mapping (neither is changed)."""
    out = dict(base)
    for key, value in override.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = merge(out[key], value)
        else:
            out[key] = value
    return out


def parse_override(text: str) -> dict[str, Any]:
    """``section.key=value`` (a ``--set`` option) as a nested mapping; the value is read as
    YAML (``3``, ``0.5``, ``true``, ``[1, 2]``, ``bm``)."""
    path, sep, raw = text.partition("=")
    keys = path.strip().split(".")
    if not sep or not all(k.strip() for k in keys):
        raise ConfigError(f"--set {text!r}: expected section.key=value")
    try:
        value = yaml.safe_load(raw) if raw.strip() else ""
    except yaml.YAMLError as e:
        raise ConfigError(f"--set {text!r}: the value is not valid YAML: {e}") from e
    out: dict[str, Any] = {keys[-1].strip(): value}
    for key in reversed(keys[:-1]):
        out = {key.strip(): out}
    return out
