"""Records checked by pydantic against the bounds declared on their fields.

A record is a frozen dataclass whose fields carry their bounds as annotated-types metadata
(``Annotated[float, Interval(gt=0.0, le=5.0)]``), declared once; ``controller.config``'s
``declared_bounds`` reads the same metadata for the core. :func:`check` validates a TOML table
or a record built in code with a strict pydantic model generated (once) from the record's
fields (``"3"``, ``true`` and ``2.0`` are not an integer; NaN, inf and unknown keys are
refused); the first problem comes back as a :class:`Problem` that each file (the rig file, the
scenario) words as one line naming the key.
"""

from __future__ import annotations

import dataclasses
import functools
import re
import types
import typing
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, create_model

from controller.config import Bound, bound_of_hint

_STRICT = ConfigDict(strict=True, extra="forbid", allow_inf_nan=False, from_attributes=True)
_SHOWN_CHARS = 40
_BARE_KEY = re.compile(r"[A-Za-z0-9_-]{1,64}")

Kind = Literal["table", "unknown", "missing", "type", "finite", "range", "choice"]
_TYPES = {
    "float_type": "number",
    "int_type": "integer",
    "bool_type": "boolean",
    "string_type": "string",
    "string_too_short": "string",
    "tuple_type": "vector",
    "too_short": "vector",
    "too_long": "vector",
}
_RANGE = ("greater_than", "greater_than_equal", "less_than", "less_than_equal")


def shown(value: object) -> str:
    """``repr(value)`` cut to a few dozen characters, for one-line messages (a file can hold a
    100 kB string where a number belongs)."""
    text = repr(value)
    return text if len(text) <= _SHOWN_CHARS else text[: _SHOWN_CHARS - 3] + "..."


def key_name(key: object) -> str:
    """A key as a message shows it: bare when it is a short plain name, else quoted and cut (a
    TOML key may hold a line break or 100 kB)."""
    return key if isinstance(key, str) and _BARE_KEY.fullmatch(key) else shown(key)


@dataclass(frozen=True, slots=True)
class Problem:
    """The first thing wrong with a table, for its file to word."""

    key: str  # dotted, e.g. "usv.waves.seed"
    kind: Kind
    value: object = None  # what the table holds there
    expected: str = ""  # number, integer, boolean, string, vector; or the choices ("'a' or 'b'")
    index: int | None = None  # the element of a vector
    bound: Bound | None = None  # the field's declared bound (numbers)
    allowed: tuple[str, ...] = ()  # the table's keys (unknown)
    record: type[Any] | None = None
    table: str = ""  # the prefix of the key: the table's name, "" at the top level


class RecordError(ValueError):
    """A table or a record that breaks its declared rules; ``problem`` says which and how."""

    def __init__(self, problem: Problem) -> None:
        super().__init__(f"{problem.key}: {problem.kind}")
        self.problem = problem


def _without_none(hint: Any) -> Any:
    """``X`` of an optional ``X | None``, else ``hint``."""
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        rest = [a for a in typing.get_args(hint) if a is not type(None)]
        if len(rest) == 1:
            return rest[0]
    return hint


def _holds_records(hint: Any) -> bool:
    """Whether a field holds records (a dataclass, optional, in a tuple or a union): those are
    not the record's own values."""
    if typing.get_origin(hint) is Annotated:
        hint = typing.get_args(hint)[0]
    if dataclasses.is_dataclass(hint):
        return True
    return any(_holds_records(a) for a in typing.get_args(hint) if a is not Ellipsis)


@functools.cache
def _hints(cls: Any) -> dict[str, Any]:
    return typing.get_type_hints(cls, include_extras=True)


def _value_fields(cls: Any) -> list[dataclasses.Field[Any]]:
    return [f for f in dataclasses.fields(cls) if not _holds_records(_hints(cls)[f.name])]


@functools.cache
def _model(cls: Any) -> type[BaseModel]:
    """The strict pydantic model of the dataclass ``cls``'s own values (its fields of records
    left out); each field keeps its annotation, so its declared bounds are pydantic's."""
    fields: dict[str, Any] = {}
    for f in _value_fields(cls):
        if f.default is not dataclasses.MISSING:
            default: Any = f.default
        elif f.default_factory is not dataclasses.MISSING:
            default = Field(default_factory=f.default_factory)
        else:
            default = ...  # required
        fields[f.name] = (_hints(cls)[f.name], default)
    model: type[BaseModel] = create_model(cls.__name__, __config__=_STRICT, **fields)
    return model


def value_bounds(cls: type[Any]) -> dict[str, Bound]:
    """Field name -> declared :class:`Bound` of each number of ``cls`` (optional ones too)."""
    key: Any = cls  # a class is hashable; typeshed's type[Any] does not say so
    out: dict[str, Bound] = {}
    for f in _value_fields(key):
        hint = _without_none(_hints(key)[f.name])
        base = typing.get_args(hint)[0] if typing.get_origin(hint) is Annotated else hint
        if base in (int, float):
            out[f.name] = bound_of_hint(hint)
    return out


def check(cls: type[Any], data: object, prefix: str) -> dict[str, Any]:
    """The values that ``data`` (a TOML table, or a record built in code) gives the fields of
    ``cls``, checked (arrays as tuples); else :class:`RecordError` whose problem's key is
    ``prefix.name``."""
    if isinstance(data, Mapping):
        data = {k: tuple(v) if isinstance(v, list) else v for k, v in data.items()}
    elif not dataclasses.is_dataclass(data) or isinstance(data, type):
        raise RecordError(Problem(prefix, "table", data, "table", record=cls, table=prefix))
    key: Any = cls  # a class is hashable; typeshed's type[Any] does not say so
    model = _model(key)
    try:
        doc = model.model_validate(data)
    except ValidationError as exc:
        error = exc.errors(include_url=False)[0]
        problem = dataclasses.replace(_problem(key, model, error, prefix), table=prefix)
        raise RecordError(problem) from None
    return doc.model_dump(exclude_unset=True)


def _problem(cls: Any, model: type[BaseModel], error: Any, prefix: str) -> Problem:
    loc, kind, value = error["loc"], error["type"], error["input"]
    name = loc[0] if loc else ""
    key = f"{prefix}.{key_name(name)}" if prefix else key_name(name)
    index = loc[1] if len(loc) > 1 and isinstance(loc[1], int) else None
    if kind == "extra_forbidden":
        return Problem(key, "unknown", value, allowed=tuple(sorted(model.model_fields)))
    if kind == "missing" and index is None:
        return Problem(key, "missing", record=cls)
    bound = value_bounds(cls).get(name) if index is None else None
    expected = _TYPES.get(kind, "vector" if kind == "missing" else "value")
    if kind == "missing":  # an element of a vector: the vector is too short
        return Problem(key, "type", value, expected, record=cls)
    if kind == "literal_error":
        choices = typing.get_args(_without_none(_hints(cls)[name]))
        if isinstance(value, str) or not all(isinstance(c, str) for c in choices):
            return Problem(key, "choice", value, error["ctx"]["expected"], record=cls)
        return Problem(key, "type", value, "string", record=cls)
    if kind == "finite_number" or (kind == "float_type" and type(value) is int):  # 1e400
        return Problem(key, "finite", value, "number", index, bound, record=cls)
    if kind in _RANGE and bound is not None:
        expected = "integer" if bound.kind is int else "number"
        return Problem(key, "range", value, expected, index, bound, record=cls)
    return Problem(key, "type", value, expected, index, bound, record=cls)
