"""Typed reports: frozen dataclasses that write and read back their own JSON.

A report is built by the stage that measured it and read by attribute everywhere else
(CLI, HTML report, tests), so a misspelt field fails at once instead of at the end of a
run. ``to_json`` gives plain JSON values (numpy arrays and scalars become lists and
numbers); ``from_json`` rebuilds the report from what a user's file holds, refusing
unknown and missing keys.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from typing import Any, TypeVar, get_args, get_origin, get_type_hints

import numpy as np

from .errors import InputError

__all__ = ["Record", "jsonable"]

R = TypeVar("R", bound="Record")


def jsonable(obj: Any) -> Any:
    """``obj`` with records, numpy values, tuples and non-string keys turned into JSON values."""
    if isinstance(obj, Record) and dataclasses.is_dataclass(obj):
        return {f.name: jsonable(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, dict):
        return {str(k) if not isinstance(k, str) else k: jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    return obj


class Record:
    """Mix-in for frozen dataclasses that are reports."""

    def to_json(self) -> dict[str, Any]:
        return jsonable(self)

    @classmethod
    def from_json(cls: type[R], data: Any, source: str = "report") -> R:
        if not isinstance(data, dict):
            raise InputError(f"expected an object for {cls.__name__}", source=source)
        hints = get_type_hints(cls)
        fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
        unknown = sorted(set(data) - set(fields))
        if unknown:
            raise InputError(f"unknown key(s) {', '.join(unknown)} in {cls.__name__}", source=source)
        kwargs = {}
        for name, f in fields.items():
            if name in data:
                kwargs[name] = _build(hints[name], data[name], f"{source}: {name}")
            elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                raise InputError(f"missing key {name!r} in {cls.__name__}", source=source)
        return cls(**kwargs)


def _build(tp: Any, value: Any, where: str) -> Any:
    origin, args = get_origin(tp), get_args(tp)
    if tp is Any or value is None:
        return value
    if isinstance(tp, type) and issubclass(tp, Record):
        return tp.from_json(value, where)
    if origin in (typing.Union, types.UnionType):
        options = [a for a in args if a is not type(None)]
        for a in options:  # a record where the value is an object, else the first type that takes it
            if isinstance(a, type) and issubclass(a, Record) and isinstance(value, dict):
                return a.from_json(value, where)
        return _build(options[0], value, where)
    if origin in (list, tuple):
        inner = args[0] if args else Any
        items = [_build(inner, v, where) for v in value]
        return items if origin is list else tuple(items)
    if origin is dict:
        kt, vt = args if args else (Any, Any)
        return {(_build(kt, k, where) if kt is not str else k): _build(vt, v, where) for k, v in value.items()}
    if tp is float and isinstance(value, (int, float)) and not isinstance(value, bool):
        return float(value)
    if tp is int and isinstance(value, str):
        return int(value)  # dict keys come back from JSON as text
    return value
