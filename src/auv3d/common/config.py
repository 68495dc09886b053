"""Typed configuration: frozen dataclasses filled from nested dicts or TOML files.

Each concept owns its dataclass and validates its own ranges in ``__post_init__``; `from_dict`
fills any tree of them and turns every problem into one `ConfigError` line naming the file and
the dotted key. The converter itself refuses, for every field, NaN and infinite floats (no
field gives them a meaning) and integers beyond 64 bits, so no range check can be fooled by a
NaN that compares false with everything. `read_toml` / `dump_toml` are the package's only
TOML reader and writer.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import types
import typing
from pathlib import Path
from typing import Any

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = [
    "ConfigError",
    "dump_toml",
    "from_dict",
    "load_toml",
    "merge_dicts",
    "parse_override",
    "read_toml",
    "set_nested",
]


class ConfigError(ValueError):
    """A configuration value, key or file is invalid; the message names where."""


def merge_dicts(base: dict, changes: dict) -> dict:
    """A new dict: `base` with `changes` applied, nested tables merged key by key."""
    out = dict(base)
    for key, value in changes.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = merge_dicts(out[key], value)
        elif dataclasses.is_dataclass(value):
            out[key] = dataclasses.asdict(value)
        else:
            out[key] = value
    return out


def _convert(tp, value, where: str):
    origin = typing.get_origin(tp)
    if dataclasses.is_dataclass(tp):
        if dataclasses.is_dataclass(value):
            return value
        if not isinstance(value, dict):
            raise ConfigError(f"{where}: expected a table, got {type(value).__name__}")
        return from_dict(tp, value, where)
    if origin in (typing.Union, types.UnionType):
        args = typing.get_args(tp)
        if value is None and type(None) in args:
            return None
        return _convert(next(a for a in args if a is not type(None)), value, where)
    if origin is tuple:
        args = typing.get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis:  # tuple[T, ...]: any length
            if not isinstance(value, (list, tuple)):
                raise ConfigError(f"{where}: expected a list, got {value!r}")
            return tuple(_convert(args[0], v, f"{where}[{i}]") for i, v in enumerate(value))
        if not isinstance(value, (list, tuple)) or len(value) != len(args):
            raise ConfigError(f"{where}: expected a list of {len(args)} values, got {value!r}")
        return tuple(
            _convert(a, v, f"{where}[{i}]")
            for i, (a, v) in enumerate(zip(args, value, strict=True))
        )
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{where}: expected true or false, got {value!r}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where}: expected an integer, got {value!r}")
        if not -(2**63) <= value < 2**63:  # what TOML and the compiled kernels can hold
            raise ConfigError(f"{where}: {value} does not fit in a 64-bit integer")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{where}: expected a number, got {value!r}")
        try:
            value = float(value)
        except OverflowError:
            raise ConfigError(f"{where}: {value} is too large for a float") from None
        if not math.isfinite(value):  # no field of the package means anything by nan or inf
            raise ConfigError(f"{where}: expected a finite number, got {value}")
        return value
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{where}: expected a string, got {value!r}")
        return value
    return value


def from_dict(cls, data: dict, where: str = ""):
    """Build dataclass `cls` from a (nested) dict; unknown and missing keys and bad values
    raise `ConfigError` naming the dotted key (a ``__post_init__`` message that starts with a
    field's name is taken to be about that field)."""
    if not isinstance(data, dict):
        raise ConfigError(f"{where or cls.__name__}: expected a table, got {type(data).__name__}")
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls) if f.init}
    prefix = f"{where}." if where else ""
    unknown = sorted(set(data) - names)
    if unknown:
        raise ConfigError(
            f"unknown key {prefix}{unknown[0]!s} (valid keys of {cls.__name__}: "
            f"{', '.join(sorted(names))})"
        )
    required = [f.name for f in dataclasses.fields(cls) if f.init and f.name not in data
                and f.default is dataclasses.MISSING
                and f.default_factory is dataclasses.MISSING]  # fmt: skip
    if required:
        raise ConfigError(f"missing key {prefix}{required[0]}")
    kwargs = {k: _convert(hints[k], v, f"{prefix}{k}") for k, v in data.items()}
    try:
        return cls(**kwargs)
    except ConfigError:
        raise
    except (ValueError, TypeError) as exc:
        # A range check that starts with its field's name ("radius must be > 0") names the
        # dotted key; other messages are prefixed with the table.
        msg = str(exc)
        if msg.split(" ", 1)[0] in names:
            raise ConfigError(f"{prefix}{msg}") from None
        raise ConfigError(f"{where or cls.__name__}: {msg}") from None


def read_toml(path: str | Path) -> dict:
    """The tables of a TOML file; a missing or malformed file is a `ConfigError` naming it."""
    path = Path(path)
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError(f"{path}: file not found") from None
    except IsADirectoryError:
        raise ConfigError(f"{path}: is a folder, not a TOML file") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path}: not a TOML file (not UTF-8 text: byte {exc.start})") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: invalid TOML: {exc}") from None


def load_toml(cls, path: str | Path):
    """Read a TOML file into dataclass `cls`; errors name the file."""
    data = read_toml(path)
    try:
        return from_dict(cls, data)
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from None


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        if isinstance(v, float) and not math.isfinite(v):
            return ("inf" if v > 0 else "-inf") if not math.isnan(v) else "nan"
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if v is None:
        raise ConfigError("TOML has no null: leave the key out instead")
    raise ConfigError(f"cannot write {type(v).__name__} to TOML")


def _is_table_array(v) -> bool:
    return isinstance(v, list) and bool(v) and all(isinstance(x, dict) for x in v)


def dump_toml(data: dict) -> str:
    """TOML text for a nested dict of scalars, lists and lists of dicts (arrays of tables,
    ``[[name]]``), e.g. what `dataclasses.asdict` gives; `tomllib.loads(dump_toml(d)) == d`
    for such dicts."""
    lines: list[str] = []

    def table(d: dict, prefix: str, array: bool = False) -> None:
        scalars = {
            k: v
            for k, v in d.items()
            if v is not None and not isinstance(v, dict) and not _is_table_array(v)
        }
        if array:
            lines.append(f"\n[[{prefix}]]")
        elif prefix and scalars:
            lines.append(f"\n[{prefix}]")
        lines.extend(f"{k} = {_toml_value(v)}" for k, v in scalars.items())
        for k, v in d.items():
            name = f"{prefix}.{k}" if prefix else k
            if isinstance(v, dict):
                table(v, name)
            elif _is_table_array(v):
                for item in v:  # a [name.sub] table after [[name]] belongs to that element
                    table(item, name, array=True)

    table(data, "")
    return "\n".join(lines).lstrip("\n") + "\n"


def parse_override(item: str) -> tuple[list[str], Any]:
    """A command line's ``KEY=VALUE`` (``--set``) as (dotted key split, value): the value is
    read as a TOML value (numbers, booleans, arrays, quoted strings), else kept as text."""
    if "=" not in item:
        raise ConfigError(f"--set expects KEY=VALUE, got {item!r}")
    key, raw = item.split("=", 1)
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw  # a bare string
    return key.strip().split("."), value


def set_nested(d: dict, keys: list[str], value: Any, full: str) -> None:
    """`d[keys[0]][keys[1]]... = value`, creating tables on the way; `full` names the override
    in errors."""
    for k in keys[:-1]:
        if not isinstance(d.setdefault(k, {}), dict):
            raise ConfigError(f"--set {full}: {k} is not a table")
        d = d[k]
    d[keys[-1]] = value
