"""Frozen dataclasses to and from JSON: one codec driven by the fields and their type hints.

A record's field names are its JSON keys, so a file's keys are spelled once: in the dataclass.
:func:`to_json` turns a record into JSON-able values, :func:`from_json` reads them back and says,
for anything that does not fit, where and what (an :class:`RecordError`, one line, e.g.
``summary 'runs/x/summary.json': flights[3].status: expected str, got 5``).

What the codec understands (in the type hints of a record's fields):

- ``float``, ``int``, ``str``, ``bool`` (an int is accepted for a float; a bool is never a number);
  ``X | None`` (JSON null is None); ``Any`` (taken as it is);
- ``tuple[X, ...]`` and ``tuple[X, Y, Z]`` (JSON lists), ``Mapping[str, X]`` / ``dict[str, X]``
  (JSON objects, order kept);
- nested dataclasses (records of their own).

Numbers: JSON has no NaN or infinity, so a non-finite float is written as null (as the summary
always did); null read into a plain ``float`` field is NaN again.

What a record may declare, all optional and few:

- ``field(metadata=OMIT_NONE)`` (or :func:`omitted`): the key is left out when the value is None
  and a missing key reads as None (a part that a command does not produce); any other field's key
  must be present (null where the value is None).
- ``field(metadata=NOT_WRITTEN)``: a field that is not part of the file (e.g. per-row arrays of a
  figure); it must have a default, which a record read back gets.
- ``JSON_DERIVED: ClassVar[tuple[str, ...]]``: read-only properties written after the fields and
  ignored on reading (they are recomputed from the fields), e.g. ``SegmentEnergy.gap_J``.
- ``_json_out(self, data) -> dict`` and classmethod ``_json_in(cls, data, where) -> dict``: where
  the JSON shape is not the field layout (a tuple of records written as a ``{name: record}`` map),
  the written dict is reshaped after encoding and the read one before decoding.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from collections.abc import Mapping
from typing import Any, TypeVar

import numpy as np

from .errors import InputError

__all__ = ["RecordError", "OMIT_NONE", "NOT_WRITTEN", "omitted", "to_json", "from_json"]

T = TypeVar("T")

_OMIT = "records.omit_none"
_NOT_WRITTEN = "records.not_written"
#: Field metadata: leave the key out when the value is None; a missing key reads as None.
OMIT_NONE: Mapping[str, bool] = types.MappingProxyType({_OMIT: True})
#: Field metadata: the field is not part of the JSON form (it must have a default).
NOT_WRITTEN: Mapping[str, bool] = types.MappingProxyType({_NOT_WRITTEN: True})


class RecordError(InputError):
    """A JSON document does not fit its record type (the message names the file, the path and the rule)."""


def omitted(default: Any = None) -> Any:
    """A dataclass field whose key is left out of the JSON when it is None (:data:`OMIT_NONE`)."""
    return dataclasses.field(default=default, metadata=OMIT_NONE)


# --------------------------------------------------------------------------------------------
# Writing
def to_json(obj: Any) -> Any:
    """``obj`` as JSON-able values: a record as a dict of its fields (then its ``JSON_DERIVED``
    properties), mappings as dicts, tuples and lists as lists, non-finite floats as None, numpy
    scalars as Python numbers."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        data: dict[str, Any] = {}
        for f in dataclasses.fields(obj):
            if f.metadata.get(_NOT_WRITTEN):
                continue
            value = getattr(obj, f.name)
            if value is None and f.metadata.get(_OMIT):
                continue
            data[f.name] = to_json(value)
        for name in getattr(type(obj), "JSON_DERIVED", ()):
            data[name] = to_json(getattr(obj, name))
        out = getattr(obj, "_json_out", None)
        return out(data) if out is not None else data
    if isinstance(obj, bool) or obj is None or isinstance(obj, str):
        return obj
    if isinstance(obj, (float, np.floating)):
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, Mapping):
        return {str(k): to_json(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple, np.ndarray)):
        return [to_json(v) for v in obj]
    raise TypeError(f"to_json: cannot write a {type(obj).__name__} ({obj!r})")


# --------------------------------------------------------------------------------------------
# Reading
def from_json(cls: type[T], data: Any, where: str) -> T:
    """The record of type ``cls`` that ``data`` (parsed JSON) holds; ``where`` names the document
    for the error message (e.g. ``"summary 'runs/x/summary.json'"``). Unknown keys, missing keys
    and values of the wrong type are a :class:`RecordError` naming the path in the document."""
    return _read(cls, data, where, "")


def _fail(where: str, path: str, message: str) -> RecordError:
    return RecordError(f"{where}: {path or '(top level)'}: {message}")


def _shown(value: Any) -> str:
    text = repr(value) if not isinstance(value, (dict, list)) else f"a JSON {'object' if isinstance(value, dict) else 'list'}"
    return text if len(text) <= 60 else text[:57] + "..."


_HINTS: dict[type, dict[str, Any]] = {}


def _hints(cls: type) -> dict[str, Any]:
    if cls not in _HINTS:
        _HINTS[cls] = typing.get_type_hints(cls)
    return _HINTS[cls]


def _read_record(cls: type, data: Any, where: str, path: str) -> Any:
    if not isinstance(data, Mapping):
        raise _fail(where, path, f"expected a JSON object ({cls.__name__}), got {_shown(data)}")
    hook = getattr(cls, "_json_in", None)
    if hook is not None:
        data = hook(dict(data), f"{where}: {path or '(top level)'}")
    hints = _hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if not f.metadata.get(_NOT_WRITTEN)}
    derived = set(getattr(cls, "JSON_DERIVED", ()))
    unknown = [k for k in data if k not in fields and k not in derived]
    if unknown:
        raise _fail(where, _join(path, str(unknown[0])), f"unknown key (not a field of {cls.__name__})")
    values: dict[str, Any] = {}
    for name, f in fields.items():
        if name not in data:
            if f.metadata.get(_OMIT):
                values[name] = None
                continue
            raise _fail(where, _join(path, name), f"missing (a {cls.__name__} needs it)")
        values[name] = _read(hints[name], data[name], where, _join(path, name))
    return cls(**values)


def _join(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key


def _read(hint: Any, data: Any, where: str, path: str) -> Any:
    if hint is Any:
        return data
    if dataclasses.is_dataclass(hint):
        return _read_record(hint, data, where, path)
    origin = typing.get_origin(hint)
    if origin in (types.UnionType, typing.Union):
        args = typing.get_args(hint)
        if data is None:
            if type(None) in args:
                return None
            raise _fail(where, path, f"expected {_name(hint)}, got null")
        errors = []
        for arg in (a for a in args if a is not type(None)):
            try:
                return _read(arg, data, where, path)
            except RecordError as exc:
                errors.append(exc)
        if len(errors) == 1:
            raise errors[0]
        raise _fail(where, path, f"expected {_name(hint)}, got {_shown(data)}")
    if hint is float:
        if data is None:
            return math.nan  # written for a non-finite number
        if isinstance(data, (int, float)) and not isinstance(data, bool):
            return float(data)
        raise _fail(where, path, f"expected a number, got {_shown(data)}")
    if hint is int:
        if isinstance(data, int) and not isinstance(data, bool):
            return data
        raise _fail(where, path, f"expected an integer, got {_shown(data)}")
    if hint in (str, bool):
        if isinstance(data, hint):
            return data
        raise _fail(where, path, f"expected {hint.__name__}, got {_shown(data)}")
    if origin is tuple:
        args = typing.get_args(hint)
        if not isinstance(data, list):
            raise _fail(where, path, f"expected a list, got {_shown(data)}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_read(args[0], v, where, f"{path}[{i}]") for i, v in enumerate(data))
        if len(data) != len(args):
            raise _fail(where, path, f"expected a list of {len(args)}, got {len(data)} items")
        return tuple(_read(a, v, where, f"{path}[{i}]") for i, (a, v) in enumerate(zip(args, data)))
    if origin in (dict, Mapping, typing.Mapping) or hint in (dict, Mapping):
        args = typing.get_args(hint) or (str, Any)
        if not isinstance(data, Mapping):
            raise _fail(where, path, f"expected a JSON object, got {_shown(data)}")
        return {str(k): _read(args[1], v, where, f"{path}[{k!r}]" if not str(k).isidentifier() else _join(path, str(k)))
                for k, v in data.items()}
    raise TypeError(f"from_json: no reader for the type hint {hint!r} at {path}")


def _name(hint: Any) -> str:
    if typing.get_origin(hint) in (types.UnionType, typing.Union):
        return " or ".join(_name(a) for a in typing.get_args(hint))
    if hint is type(None):
        return "null"
    return getattr(hint, "__name__", str(hint))

