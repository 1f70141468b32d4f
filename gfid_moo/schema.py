"""Typed schemas of the JSON files the package writes (model files, study run files): one frozen dataclass per
object of the file, each field's key, type, bounds and meaning written once. `read` checks a parsed JSON value
against a schema and names the file and key of what is wrong; `write` gives the JSON value of an instance.

Field types: str, int, float, bool, Any, dict (any object), a schema dataclass, list[T], dict[str, T],
tuple[T, ...] of fixed length, and T | None.
"""
from __future__ import annotations

import dataclasses
import math
import types
import typing
from functools import lru_cache
from typing import Any

from gfid_moo.errors import GfidMooError


class SchemaError(GfidMooError, ValueError):
    """A JSON file whose contents do not fit its schema, naming the file and the key."""


def entry(doc: str = "", *, default=dataclasses.MISSING, key: str | None = None, low: float | None = None,
          high: float | None = None, nonempty: bool = False, omit_none: bool = False):
    """A schema field: `key` its JSON key (default: the field's name), numbers within [low, high], lists and
    objects nonempty if asked, omitted from the file when None if omit_none (else written as null)."""
    metadata = {"doc": doc, "key": key, "low": low, "high": high, "nonempty": nonempty, "omit_none": omit_none}
    if isinstance(default, (list, dict)):
        value = default
        return dataclasses.field(default_factory=lambda: type(value)(value), metadata=metadata)
    return dataclasses.field(default=default, metadata=metadata)


def json_key(field: dataclasses.Field) -> str:
    return field.metadata.get("key") or field.name


@lru_cache(maxsize=None)
def _hints(cls) -> dict:
    return typing.get_type_hints(cls)


def read(cls, value, source: str, where: str = "", finite: bool = True, error: type = SchemaError):
    """`value` (parsed JSON) as an instance of schema `cls`; `error` (a SchemaError or another error class)
    naming `source` and the key otherwise. finite: every float must be finite (json reads NaN, Infinity and
    1e999 without complaint)."""
    return _read(cls, value, _Context(source, finite, error), where)


class _Context(typing.NamedTuple):
    source: str
    finite: bool
    error: type

    def fail(self, where: str, message: str):
        gap = "" if message.startswith(":") else " "
        raise self.error(f"{self.source}: key {where!r}{gap}{message}" if where else f"{self.source}: {message}")


def _read(kind, value, context: _Context, where: str, meta=None):
    meta = meta or {}
    origin, args = typing.get_origin(kind), typing.get_args(kind)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        (inner,) = [a for a in args if a is not type(None)]
        return _read(inner, value, context, where, meta)
    if kind is Any:
        return value
    if dataclasses.is_dataclass(kind):
        return _read_object(kind, value, context, where)
    if kind is bool:
        if not isinstance(value, bool):
            context.fail(where, f"must be true or false, got {_preview(value)}")
        return value
    if kind is str:
        if not isinstance(value, str):
            context.fail(where, f"must be a string, got {_preview(value)}")
        if meta.get("nonempty") and not value:
            context.fail(where, "must not be empty")
        return value
    if kind in (int, float):
        return _read_number(kind, value, context, where, meta)
    if kind is dict or origin is dict:
        if not isinstance(value, dict):
            context.fail(where, f"must be an object, got {_preview(value)}")
        if meta.get("nonempty") and not value:
            context.fail(where, "must not be empty")
        if kind is dict:
            return value
        return {k: _read(args[1], v, context, f"{where}.{k}" if where else str(k)) for k, v in value.items()}
    if origin is list:
        if not isinstance(value, list):
            context.fail(where, f"must be a list, got {_preview(value)}")
        if meta.get("nonempty") and not value:
            context.fail(where, f"must be a non-empty list, got {_preview(value)}")
        bounds = {"low": meta.get("low"), "high": meta.get("high")}
        return [_read(args[0], v, context, f"{where}[{i}]", bounds) for i, v in enumerate(value)]
    if origin is tuple:
        if not isinstance(value, list) or len(value) != len(args):
            context.fail(where, f"must be a list of {len(args)} items, got {_preview(value)}")
        return tuple(_read(a, v, context, f"{where}[{i}]") for i, (a, v) in enumerate(zip(args, value)))
    raise TypeError(f"schema type {kind!r} of {where!r} is not supported")


def _read_number(kind, value, context: _Context, where: str, meta) -> float | int:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or (kind is int and not isinstance(value, int)):
        context.fail(where, f"must be {'an integer' if kind is int else 'a number'}, got {_preview(value)}")
    if isinstance(value, float) and context.finite and not math.isfinite(value):
        context.fail(where, f": {value} is not a finite number")
    low, high = meta.get("low"), meta.get("high")
    if (low is not None and not value >= low) or (high is not None and not value <= high):
        bounds = f"in [{low}, {high}]" if low is not None and high is not None else \
            f">= {low}" if low is not None else f"<= {high}"
        context.fail(where, f"must be {bounds}, got {_preview(value)}")
    return kind(value) if kind is float else value


def _read_object(cls, value, context: _Context, where: str):
    if not isinstance(value, dict):
        context.fail(where, f"must be an object, got {_preview(value)}")
    hints, values = _hints(cls), {}
    for field in dataclasses.fields(cls):
        key = json_key(field)
        path = f"{where}.{key}" if where else key
        if key not in value:
            if field.default is dataclasses.MISSING and field.default_factory is dataclasses.MISSING:
                raise context.error(f"{context.source}: missing key {path!r}")
            continue
        values[field.name] = _read(hints[field.name], value[key], context, path, field.metadata)
    return cls(**values)


def write(obj):
    """The JSON value of a schema instance (objects in field order; omit_none fields left out when None)."""
    if dataclasses.is_dataclass(obj):
        out = {}
        for field in dataclasses.fields(obj):
            item = getattr(obj, field.name)
            if item is None and field.metadata.get("omit_none"):
                continue
            out[json_key(field)] = write(item)
        return out
    if isinstance(obj, dict):
        return {k: write(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [write(v) for v in obj]
    return obj


def _preview(value) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."
