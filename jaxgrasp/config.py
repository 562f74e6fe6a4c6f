"""YAML configs as data at the edges: typed dataclasses, unknown keys rejected, dotted overrides.

Library functions take explicit keyword arguments; only experiments turn a config file into
arguments. ``load(path, Schema, overrides=["train.epochs=100"])`` parses YAML, applies the
overrides (values parsed as YAML), and builds the (nested) dataclass, raising ValueError with
the dotted path of any unknown or mistyped key.
"""

from __future__ import annotations

import dataclasses
import typing
from pathlib import Path
from typing import Any

import yaml


def _build(cls, data: Any, where: str):
    hints = typing.get_type_hints(cls)
    if not isinstance(data, dict):
        raise ValueError(f"{where or 'config'} must be a mapping, got {type(data).__name__}")
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - names)
    if unknown:
        raise ValueError(
            f"unknown key {', '.join(repr(_join(where, k)) for k in unknown)} in config; "
            f"valid keys{' of ' + repr(where) if where else ''}: {sorted(names)}"
        )
    kwargs = {k: _convert(hints[k], v, _join(where, k)) for k, v in data.items()}
    try:
        return cls(**kwargs)
    except TypeError as err:  # a required key is missing
        raise ValueError(f"config {where or '(top level)'}: {err}") from None


def _join(where: str, key) -> str:
    return f"{where}.{key}" if where else str(key)


def _convert(tp, value, where: str):
    origin = typing.get_origin(tp)
    if dataclasses.is_dataclass(tp):
        return _build(tp, value, where)
    if origin in (list, tuple):
        (item_tp, *_) = typing.get_args(tp) or (Any,)
        if not isinstance(value, list | tuple):
            raise ValueError(f"{where} must be a list, got {value!r}")
        items = [_convert(item_tp, v, f"{where}[{i}]") for i, v in enumerate(value)]
        return tuple(items) if origin is tuple else items
    if origin is dict:
        if not isinstance(value, dict):
            raise ValueError(f"{where} must be a mapping, got {value!r}")
        return dict(value)
    if origin is typing.Union or str(origin) == "<class 'types.UnionType'>":
        args = typing.get_args(tp)
        if value is None and type(None) in args:
            return None
        tp = next(a for a in args if a is not type(None))
    if tp is float and isinstance(value, int | float) and not isinstance(value, bool):
        return float(value)
    if tp is float and isinstance(value, str):
        # YAML 1.1 (PyYAML) reads 1e-3 as a string (its floats need a dot: 1.0e-3)
        try:
            return float(value)
        except ValueError:
            raise ValueError(f"{where} must be float, got {value!r}") from None
    if tp is float:
        raise ValueError(f"{where} must be float, got {value!r}")
    if (
        tp in (int, bool, str)
        and not isinstance(value, tp)
        or (tp is int and isinstance(value, bool))
    ):
        raise ValueError(f"{where} must be {tp.__name__}, got {value!r}")
    return value


def _apply_override(data: dict, assignment: str) -> None:
    if "=" not in assignment:
        raise ValueError(f"override must look like key.sub=value, got {assignment!r}")
    key, raw = assignment.split("=", 1)
    parts = key.strip().split(".")
    node = data
    for p in parts[:-1]:
        node = node.setdefault(p, {})
        if not isinstance(node, dict):
            raise ValueError(f"override {assignment!r}: {p!r} is not a mapping")
    node[parts[-1]] = yaml.safe_load(raw)


def load(path: str | Path, schema, overrides: list[str] | tuple[str, ...] = ()):
    """Read a YAML file into ``schema`` (a dataclass), after dotted ``overrides``."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"config file {str(path)!r} does not exist")
    data = yaml.safe_load(path.read_text()) or {}
    for o in overrides:
        _apply_override(data, o)
    return _build(schema, data, "")


def with_overrides(cfg, overrides: list[str]):
    """A copy of a config dataclass with dotted overrides applied (validated like ``load``)."""
    data = dataclasses.asdict(cfg)
    for o in overrides:
        _apply_override(data, o)
    return _build(type(cfg), data, "")


def to_dict(cfg) -> dict:
    """The resolved config as plain data (for results.json)."""
    return dataclasses.asdict(cfg)
