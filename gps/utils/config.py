"""Typed configs: frozen dataclasses filled from YAML, where an unknown key is an error.

A run config is a tree of frozen dataclasses. :func:`from_dict` builds one from plain data
(as read by ``yaml.safe_load``), recursing into nested dataclass fields, converting lists to
tuples, and raising :class:`ConfigError` naming the key path and the source file for any
unknown key or a value of the wrong type. A dataclass with a ``PRESETS`` class attribute (a
mapping of names to instances) may be given by one of those names instead of a mapping. A
dataclass whose field's type depends on another field's value (a stage's ``settings`` on its
``algorithm``) names it in a classmethod ``config_field_types(data) -> {field: type}``.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from pathlib import Path
from typing import Any, TypeVar

import yaml

from gps.utils.errors import InputError

__all__ = ["ConfigError", "apply_overrides", "from_dict", "load_yaml", "read_yaml_mapping",
           "to_dict"]

T = TypeVar("T")


class ConfigError(InputError):
    """A config value or key is invalid; the message names the key and the file."""


def _where(path: str, source: str | None) -> str:
    return f"'{path}'" + (f" in {source}" if source else "")


def _convert(tp: Any, value: Any, path: str, source: str | None) -> Any:
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if tp is Any:
        return value
    if dataclasses.is_dataclass(tp) and isinstance(tp, type):
        presets = getattr(tp, "PRESETS", None)
        if isinstance(value, str) and presets is not None:
            if value not in presets:
                raise ConfigError(f"{_where(path, source)}: unknown preset {value!r}; presets: "
                                  f"{sorted(presets)}")
            return presets[value]
        if not isinstance(value, dict):
            raise ConfigError(f"{_where(path, source)} must be a mapping, got {value!r}")
        return from_dict(tp, value, source=source, prefix=path)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        errors = []
        for arg in args:
            if arg is type(None):
                continue
            try:
                return _convert(arg, value, path, source)
            except ConfigError as err:
                errors.append(str(err))
        raise ConfigError(errors[0] if errors else f"{_where(path, source)}: bad value {value!r}")
    if origin is typing.Literal:
        if value not in args:
            raise ConfigError(f"{_where(path, source)} must be one of {list(args)}, got {value!r}")
        return value
    if origin in (tuple, list):
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{_where(path, source)} must be a list, got {value!r}")
        if origin is tuple and len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(args[0], v, f"{path}[{i}]", source) for i, v in enumerate(value))
        if origin is tuple and args:
            if len(args) != len(value):
                raise ConfigError(f"{_where(path, source)} needs {len(args)} items, got {value!r}")
            return tuple(_convert(a, v, f"{path}[{i}]", source) for i, (a, v) in
                         enumerate(zip(args, value, strict=True)))
        inner = args[0] if args else Any
        return tuple(_convert(inner, v, f"{path}[{i}]", source) for i, v in enumerate(value))
    if origin is dict:
        if not isinstance(value, dict):
            raise ConfigError(f"{_where(path, source)} must be a mapping, got {value!r}")
        return dict(value)
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{_where(path, source)} must be a number, got {value!r}")
        if not math.isfinite(value):
            raise ConfigError(f"{_where(path, source)} must be a finite number, got {value!r}")
        return float(value)
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{_where(path, source)} must be an integer, got {value!r}")
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{_where(path, source)} must be true or false, got {value!r}")
        return value
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{_where(path, source)} must be a string, got {value!r}")
        return value
    return value


def from_dict(cls: type[T], data: dict[str, Any], *, source: str | None = None,
              prefix: str = "") -> T:
    """Build the frozen dataclass ``cls`` from ``data``; missing keys take the field defaults.

    Args:
        cls: A dataclass type (nested dataclass fields are built recursively).
        data: Plain data, e.g. from ``yaml.safe_load``.
        source: The file the data came from, named in errors.
        prefix: Key path of ``data`` inside the whole config, named in errors.

    Raises:
        ConfigError: An unknown key, or a value of the wrong type; the message names both the
            dotted key path and ``source``.
    """
    if not dataclasses.is_dataclass(cls):
        raise TypeError(f"{cls!r} is not a dataclass")
    hints = typing.get_type_hints(cls)
    field_types = getattr(cls, "config_field_types", None)
    if field_types is not None:
        try:
            hints.update(field_types(data))
        except (TypeError, ValueError, ConfigError) as err:
            raise ConfigError(f"invalid config{' in ' + source if source else ''}"
                              f"{' at ' + repr(prefix) if prefix else ''}: {err}") from err
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        key = f"{prefix}.{unknown[0]}" if prefix else unknown[0]
        raise ConfigError(f"unknown config key {_where(key, source)}; "
                          f"valid keys here: {sorted(fields)}")
    kwargs = {}
    for name, value in data.items():
        path = f"{prefix}.{name}" if prefix else name
        kwargs[name] = _convert(hints[name], value, path, source)
    try:
        return cls(**kwargs)
    except (TypeError, ValueError) as err:
        if isinstance(err, ConfigError):
            raise
        raise ConfigError(f"invalid config{' in ' + source if source else ''}"
                          f"{' at ' + repr(prefix) if prefix else ''}: {err}") from err


def load_yaml(cls: type[T], path: str | Path) -> T:
    """Read a YAML file with ``safe_load`` and build ``cls`` from it (see :func:`from_dict`).

    Raises:
        ConfigError: The file is missing, is not a YAML mapping, or holds a bad key or value.
    """
    path = Path(path)
    return from_dict(cls, read_yaml_mapping(path), source=str(path))


def read_yaml_mapping(path: str | Path) -> dict[str, Any]:
    """The YAML mapping in ``path``, read with ``safe_load`` (an empty file is ``{}``).

    Raises:
        ConfigError: The file cannot be read, is not valid YAML, or does not hold a mapping.
    """
    path = Path(path)
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as err:
        reason = err.strerror if isinstance(err, OSError) else "not a text file"
        raise ConfigError(f"cannot read config file {path}: {reason}") from err
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(err, "problem", None) or "syntax error"
        raise ConfigError(f"{path} is not valid YAML{where}: {problem}") from err
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path} must hold a YAML mapping at the top level")
    return data


def apply_overrides(data: dict[str, Any], overrides: list[str],
                    flag: str = "--set") -> dict[str, Any]:
    """Apply ``key.sub=value`` overrides (values parsed as YAML) to plain config data, in place.

    ``flag`` names the command-line option in the error messages.

    Raises:
        ConfigError: An override without ``=``, a value that is not YAML, or a key whose
            parent is not a section.
    """
    for item in overrides:
        key, sep, text = item.partition("=")
        if not sep or not key:
            raise ConfigError(f"{flag} needs KEY=VALUE, got {item!r}")
        node = data
        *parents, leaf = key.split(".")
        for part in parents:
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise ConfigError(f"{flag} {key}: '{part}' is not a section")
        try:
            node[leaf] = yaml.safe_load(text)
        except yaml.YAMLError as err:
            raise ConfigError(f"{flag} {key}: {text!r} is not a YAML value ({err})") from err
    return data


def to_dict(config: Any) -> Any:
    """Turn a config dataclass tree into plain YAML-safe data (tuples become lists)."""
    if dataclasses.is_dataclass(config) and not isinstance(config, type):
        return {f.name: to_dict(getattr(config, f.name)) for f in dataclasses.fields(config)}
    if isinstance(config, (list, tuple)):
        return [to_dict(v) for v in config]
    if isinstance(config, dict):
        return {k: to_dict(v) for k, v in config.items()}
    return config
