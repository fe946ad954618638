"""Typed, layered configuration: dataclass defaults → TOML file → ``--set key=value``.

Every field of a (nested) config dataclass is reachable by its dotted path, e.g.
``terrain.max_height=0.05`` or ``planner.step_duration=0.35``. Values are parsed by the
field's declared type; an unknown key or a value of the wrong type raises
:class:`rollwalk.errors.ConfigError` with a message saying what is allowed.
"""

from __future__ import annotations

import dataclasses
import enum
import math
import sys
import typing
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from rollwalk.errors import ConfigError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


def _field_types(obj: Any) -> dict[str, Any]:
    return typing.get_type_hints(type(obj))


def _parse(value: Any, annotation: Any, key: str) -> Any:
    """Convert ``value`` (a string from the CLI, or a TOML value) to ``annotation``."""
    origin = typing.get_origin(annotation)
    args = typing.get_args(annotation)
    if origin in (typing.Union, getattr(__import__("types"), "UnionType", None)):
        non_none = [a for a in args if a is not type(None)]
        if isinstance(value, str) and value.lower() in ("none", "null") and len(non_none) < len(args):
            return None
        errors = []
        for a in non_none:
            try:
                return _parse(value, a, key)
            except ConfigError as exc:
                errors.append(str(exc))
        raise ConfigError(errors[0] if errors else f"{key}: cannot parse {value!r}")
    if origin is typing.Literal:
        allowed = [str(a) for a in args]
        if str(value) not in allowed:
            raise ConfigError(f"{key}={value!r} is not allowed; choose one of {', '.join(allowed)}")
        return type(args[0])(value)
    if origin in (tuple, list):
        items = value
        if isinstance(value, str):
            items = [v for v in value.strip("()[] ").split(",") if v.strip()]
        if not isinstance(items, (list, tuple)):
            raise ConfigError(f"{key}: expected a list, got {value!r}")
        inner = args[0] if args else str
        if dataclasses.is_dataclass(inner):  # a list of sections: [[pushes]] in TOML
            return _parse_sections(value, inner, key)
        parsed = [_parse(v.strip() if isinstance(v, str) else v, inner, key) for v in items]
        if origin is tuple and args and args[-1] is not Ellipsis and len(args) != len(parsed):
            raise ConfigError(f"{key}: expected {len(args)} values, got {len(parsed)}")
        return tuple(parsed) if origin is tuple else parsed
    if annotation is bool:
        if isinstance(value, bool):
            return value
        text = str(value).strip().lower()
        if text in ("1", "true", "yes", "on"):
            return True
        if text in ("0", "false", "no", "off"):
            return False
        raise ConfigError(f"{key}={value!r}: expected true or false")
    if annotation in (int, float):
        if isinstance(value, bool):  # TOML true/false is not a number
            raise ConfigError(f"{key}={value!r}: expected a{'n integer' if annotation is int else ' number'}")
        try:
            number = annotation(value) if not (annotation is int and isinstance(value, float)) else None
        except (TypeError, ValueError):
            number = None
        if number is None:
            raise ConfigError(f"{key}={value!r}: expected a{'n integer' if annotation is int else ' number'}")
        if annotation is float and not math.isfinite(number):
            raise ConfigError(f"{key}={value!r}: expected a finite number")
        return number
    if annotation is str:
        return str(value)
    if isinstance(annotation, type) and issubclass(annotation, enum.Enum):
        for member in annotation:
            if str(value).lower() in (member.name.lower(), str(member.value).lower()):
                return member
        allowed = ", ".join(str(m.value) for m in annotation)
        raise ConfigError(f"{key}={value!r} is not allowed; choose one of {allowed}")
    if isinstance(annotation, type) and issubclass(annotation, Path):
        return Path(value)
    return value


def _parse_sections(value: Any, section: type, key: str) -> list[Any]:
    """A list of config sections (``list[SomeConfig]``) from a list of TOML tables: each table
    is applied onto the section's defaults (unknown keys rejected like anywhere else, named
    ``key[i].name``); "none" or an empty list: no entries."""
    if isinstance(value, str):
        if value.strip().lower() in ("none", "null", "[]", ""):
            return []
        raise ConfigError(
            f"{key}: a list of tables; give it in a TOML file as [[{key}]] entries (or {key}=none)"
        )
    if not isinstance(value, (list, tuple)):
        raise ConfigError(f"{key}: expected a list of tables ([[{key}]] in TOML), got {value!r}")
    out = []
    for i, item in enumerate(value):
        if not isinstance(item, Mapping):
            raise ConfigError(f"{key}[{i}]: expected a table of fields, got {item!r}")
        entry = section()
        apply_mapping(entry, item, prefix=f"{key}[{i}].")
        out.append(entry)
    return out


def field_paths(obj: Any, prefix: str = "") -> list[str]:
    """All dotted keys reachable in a nested config dataclass."""
    keys = []
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        path = f"{prefix}{f.name}"
        if dataclasses.is_dataclass(value) and not isinstance(value, type):
            keys.extend(field_paths(value, path + "."))
        elif isinstance(value, dict):
            keys.extend(f"{path}.{k}" for k in value)
        else:
            keys.append(path)
    return keys


def get_value(obj: Any, key: str) -> Any:
    """The value of the dotted ``key`` in the nested dataclass ``obj`` (the keys of
    :func:`set_value`, dict entries included); raises ConfigError for an unknown key."""
    target = obj
    for part in key.split("."):
        if isinstance(target, dict) and part in target:
            target = target[part]
        elif dataclasses.is_dataclass(target) and part in {f.name for f in dataclasses.fields(target)}:
            target = getattr(target, part)
        else:
            raise ConfigError(f"unknown config key {key!r}")
    return target


def set_value(obj: Any, key: str, value: Any) -> None:
    """Set the dotted ``key`` of the nested dataclass ``obj`` to ``value`` (parsed by type).

    The last part of the key may also name an existing entry of a ``dict`` field
    (e.g. ``wbc.weights.com``); its value is parsed by the type of the current value.
    """
    parts = key.split(".")
    target = obj
    for depth, part in enumerate(parts):
        if isinstance(target, dict) and depth == len(parts) - 1:
            # A dict field (e.g. wbc.levels): set an entry, add a new one, or remove it with "none";
            # the owning config validates the names (``ScenarioConfig.validate``).
            if isinstance(value, str) and value.strip().lower() in ("none", "null"):
                target.pop(part, None)
                return
            current = target.get(part)
            if current is None:
                kinds = {type(v) for v in target.values()} or {float}
                current_type = int if kinds == {int} else float
            else:
                current_type = type(current)
            target[part] = _parse(value, current_type, key)
            return
        if not dataclasses.is_dataclass(target):
            raise ConfigError(f"unknown config key {key!r}")
        names = {f.name for f in dataclasses.fields(target)}
        if part not in names:
            here = ".".join(parts[:depth])
            choices = sorted(f.name for f in dataclasses.fields(target))
            where = f" in {here!r}" if here else ""
            raise ConfigError(
                f"unknown config key {key!r}: no {part!r}{where}; choose from {', '.join(choices)}"
            )
        if depth == len(parts) - 1:
            current = getattr(target, part)
            if dataclasses.is_dataclass(current) and not isinstance(value, Mapping):
                raise ConfigError(
                    f"{key!r} is a section; set one of its fields, e.g. {key}.{field_paths(current)[0]}"
                )
            if dataclasses.is_dataclass(current):
                apply_mapping(current, value, prefix=key + ".")
            elif isinstance(current, dict):
                if not isinstance(value, Mapping):
                    example = f"{key}.{next(iter(current))}" if current else f"{key}.NAME"
                    raise ConfigError(f"{key}={value!r}: a map of named entries; set one, e.g. {example}=1")
                for sub_key, sub_value in value.items():
                    set_value(current, str(sub_key), sub_value)
            else:
                # Frozen config dataclasses are set in place too; ``validate`` re-checks them.
                object.__setattr__(target, part, _parse(value, _field_types(target)[part], key))
        else:
            target = getattr(target, part)


def apply_mapping(obj: Any, mapping: Mapping[str, Any], prefix: str = "") -> None:
    """Apply a nested mapping (e.g. a parsed TOML file) onto the dataclass ``obj``.

    ``prefix`` is the dotted path of ``obj`` inside the root config, used in error messages.
    """
    for name, value in mapping.items():
        sub = getattr(obj, name, None) if dataclasses.is_dataclass(obj) else None
        if isinstance(value, Mapping) and dataclasses.is_dataclass(sub):
            apply_mapping(sub, value, prefix + name + ".")
        elif isinstance(value, Mapping) and isinstance(sub, dict):
            for sub_key, sub_value in value.items():
                _set_with_prefix(sub, str(sub_key), sub_value, prefix + name + ".")
        else:
            _set_with_prefix(obj, name, value, prefix)


def _set_with_prefix(obj: Any, key: str, value: Any, prefix: str) -> None:
    try:
        set_value(obj, key, value)
    except ConfigError as exc:
        if not prefix:
            raise
        raise ConfigError(
            str(exc)
            .replace(f"{key}=", f"{prefix}{key}=", 1)
            .replace(f"key {key!r}", f"key {prefix + key!r}", 1)
        ) from None


def parse_override(text: str) -> tuple[str, str]:
    """Split ``key=value``; raise ConfigError when malformed."""
    if "=" not in text:
        raise ConfigError(f"--set expects key=value, got {text!r}")
    key, value = text.split("=", 1)
    key = key.strip()
    if not key:
        raise ConfigError(f"--set expects key=value, got {text!r}")
    return key, value.strip()


def apply_overrides(obj: Any, overrides: Iterable[str]) -> None:
    """Apply ``key=value`` strings (the CLI's ``--set``) onto ``obj``."""
    for text in overrides:
        key, value = parse_override(text)
        set_value(obj, key, value)


def load_toml(obj: Any, path: str | Path) -> None:
    """Apply a TOML file onto ``obj``."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"config file not found: {path}")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"malformed TOML in {path}: {exc}") from None
    except OSError as exc:
        raise ConfigError(f"cannot read config file {path}: {exc.strerror or exc}") from None
    apply_mapping(obj, data)


def to_dict(obj: Any) -> dict[str, Any]:
    """A JSON-friendly nested dict of a config dataclass (enums by value, paths as str)."""

    def convert(value: Any) -> Any:
        if dataclasses.is_dataclass(value) and not isinstance(value, type):
            return {f.name: convert(getattr(value, f.name)) for f in dataclasses.fields(value)}
        if isinstance(value, enum.Enum):
            return value.value
        if isinstance(value, Path):
            return str(value)
        if isinstance(value, (list, tuple)):
            return [convert(v) for v in value]
        if hasattr(value, "tolist"):
            return value.tolist()
        return value

    return convert(obj)
