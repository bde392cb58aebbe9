"""Strict dataclass configs from plain dicts: unknown fields, wrong types, values outside their choices
(``Literal``) or ranges (``Annotated[float, Range(...)]``) are errors that name the field path and what is allowed,
with a "did you mean" for misspelt fields. No code is ever executed from a config file.

Why a coercer of our own rather than pydantic: the configs stay plain dataclasses beside the code they configure
(``control/`` and ``planner/`` need no validation library), a partial nested override keeps the outer default's
values (``from_dict``'s ``base``), and the messages name the YAML path the way a user wrote it. ``json_schema``
turns the same type hints into a JSON Schema for editors.
"""

from __future__ import annotations

import copy
import dataclasses
import difflib
import math
import typing
from typing import Any, Annotated, Literal

import yaml

__all__ = ["Annotated", "ConfigError", "Literal", "Ordered", "Range", "Span", "apply_overrides", "from_dict",
           "json_schema", "to_dict"]


class ConfigError(ValueError):
    """A configuration value is missing, unknown or of the wrong type."""


@dataclasses.dataclass(frozen=True)
class Range:
    """Allowed interval of a number, as ``Annotated[float, Range(lo=0)]``; ``lo_open``/``hi_open`` exclude the bound;
    ``zero``: what 0 means where 0 switches something off (said in the error)."""

    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    zero: str = ""

    def check(self, v: float, path: str) -> None:
        ok = math.isfinite(v)
        if ok and self.lo is not None:
            ok = v > self.lo if self.lo_open else v >= self.lo
        if ok and self.hi is not None:
            ok = v < self.hi if self.hi_open else v <= self.hi
        if not ok:
            raise ConfigError(f"{path}: must be {self.describe()}, got {v!r}")

    def describe(self) -> str:
        if self.lo is not None and self.hi is not None:
            text = f"in {'(' if self.lo_open else '['}{self.lo:g}, {self.hi:g}{')' if self.hi_open else ']'}"
        elif self.lo is not None:
            text = f"{'>' if self.lo_open else '>='} {self.lo:g}"
        elif self.hi is not None:
            text = f"{'<' if self.hi_open else '<='} {self.hi:g}"
        else:
            text = "a number"
        return f"{text} (0: {self.zero})" if self.zero else text


@dataclasses.dataclass(frozen=True)
class Ordered:
    """A [min, max] pair, as ``Span``: min <= max."""


Span = Annotated[tuple[float, float], Ordered()]  # a [min, max] range, e.g. of a scene parameter drawn per seed
IntSpan = Annotated[tuple[int, int], Ordered()]
NonNegative = Annotated[float, Range(lo=0.0)]
Positive = Annotated[float, Range(lo=0.0, lo_open=True)]
Fraction = Annotated[float, Range(0.0, 1.0)]


def _type_name(tp) -> str:
    return getattr(tp, "__name__", str(tp)).replace("typing.", "")


def _coerce(value: Any, tp, path: str, base=None):
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin is Annotated:
        out = _coerce(value, args[0], path, base)
        for meta in tp.__metadata__:
            if isinstance(meta, Range):
                meta.check(out, path)
            elif isinstance(meta, Ordered) and out[0] > out[1]:
                raise ConfigError(f"{path}: a [min, max] range needs min <= max, got {list(value)}")
        return out
    if origin is Literal:
        if value in args and not (isinstance(value, bool) and not any(isinstance(a, bool) for a in args)):
            return value
        raise ConfigError(f"{path}: {value!r} is not allowed; allowed: {', '.join(str(a) for a in args)}")
    if dataclasses.is_dataclass(tp):
        return from_dict(tp, value, path, base if isinstance(base, tp) else None)
    if origin is typing.Union or origin is getattr(__import__("types"), "UnionType", None):
        if value is None and type(None) in args:
            return None
        for a in args:
            if a is type(None):
                continue
            try:
                return _coerce(value, a, path)
            except ConfigError:
                continue
        raise ConfigError(f"{path}: expected {' or '.join(_type_name(a) for a in args)}, got {value!r}")
    if tp is bool:
        if isinstance(value, bool):
            return value
        raise ConfigError(f"{path}: expected true or false, got {value!r}")
    if tp is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
        raise ConfigError(f"{path}: expected an integer, got {value!r}")
    if tp is float:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return float(value)
        raise ConfigError(f"{path}: expected a number, got {value!r}")
    if tp is str:
        if isinstance(value, str):
            return value
        raise ConfigError(f"{path}: expected a string, got {value!r}")
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{path}: expected a list, got {value!r}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_coerce(v, args[0], f"{path}[{i}]") for i, v in enumerate(value))
        if len(value) != len(args):
            raise ConfigError(f"{path}: expected a list of {len(args)} values, got {value!r}")
        return tuple(_coerce(v, a, f"{path}[{i}]") for i, (v, a) in enumerate(zip(value, args)))
    if origin is list:
        if not isinstance(value, list):
            raise ConfigError(f"{path}: expected a list, got {value!r}")
        return [_coerce(v, args[0], f"{path}[{i}]") for i, v in enumerate(value)]
    if origin is dict or tp is dict:
        if not isinstance(value, dict):
            raise ConfigError(f"{path}: expected a mapping, got {value!r}")
        return dict(value)
    return value


def _field_default(f: dataclasses.Field):
    """A field's default value (a fresh one from its factory), or None where it has none."""
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    if f.default is not dataclasses.MISSING:
        return f.default
    return None


def from_dict(cls, data: Any, path: str, base=None):
    """Build dataclass ``cls`` from ``data`` (a mapping), checking every field.

    Fields that ``data`` leaves out keep ``base``'s values (an instance of ``cls``), or else the class defaults. A
    nested dataclass given in part starts from its field's own default, so ``{"safety": {"max_kp": 300}}`` keeps
    what the outer class's factory set in ``safety`` (e.g. ``gain_ramp_s=0``) instead of the inner class's
    defaults."""
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping of fields, got {data!r}")
    hints = typing.get_type_hints(cls, include_extras=True)
    names = [f.name for f in dataclasses.fields(cls) if f.init]
    unknown = [k for k in data if k not in names]
    if unknown:
        moved = getattr(cls, "RENAMED", {}).get(unknown[0])  # a field that moved into a section keeps a pointer
        close = difflib.get_close_matches(str(unknown[0]), names, n=1)
        hint = f"; it is now {path}.{moved}" if moved else (f"; did you mean {close[0]!r}?" if close else "")
        raise ConfigError(f"{path}: unknown field {unknown[0]!r}{hint}; allowed fields: {', '.join(names)}")
    kwargs = {}
    for f in dataclasses.fields(cls):
        if not f.init:
            continue
        if f.name in data:
            tp = hints[f.name]
            sub_base = None
            if dataclasses.is_dataclass(tp) and isinstance(data[f.name], dict):
                sub_base = getattr(base, f.name) if base is not None else _field_default(f)
            kwargs[f.name] = _coerce(data[f.name], tp, f"{path}.{f.name}" if path else f.name, sub_base)
        elif base is not None:
            kwargs[f.name] = copy.deepcopy(getattr(base, f.name))
        elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            raise ConfigError(f"{path}: missing required field {f.name!r}")
    obj = cls(**kwargs)
    check = getattr(obj, "validate", None)
    if callable(check):
        check(path)
    return obj


def _type_schema(tp) -> dict:
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin is Annotated:
        out = dict(_type_schema(args[0]))
        for meta in tp.__metadata__:
            if isinstance(meta, Range):
                if meta.lo is not None:
                    out["exclusiveMinimum" if meta.lo_open else "minimum"] = meta.lo
                if meta.hi is not None:
                    out["exclusiveMaximum" if meta.hi_open else "maximum"] = meta.hi
                if meta.zero:
                    out["description"] = f"0: {meta.zero}"
        return out
    if origin is Literal:
        return {"enum": list(args)}
    if dataclasses.is_dataclass(tp):
        return json_schema(tp)
    if origin is typing.Union or origin is getattr(__import__("types"), "UnionType", None):
        return {"anyOf": [_type_schema(a) for a in args]}
    if tp is type(None):
        return {"type": "null"}
    if tp is bool:
        return {"type": "boolean"}
    if tp is int:
        return {"type": "integer"}
    if tp is float:
        return {"type": "number"}
    if tp is str:
        return {"type": "string"}
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            return {"type": "array", "items": _type_schema(args[0])}
        return {"type": "array", "prefixItems": [_type_schema(a) for a in args], "minItems": len(args),
                "maxItems": len(args)} if args else {"type": "array"}
    if origin is list:
        return {"type": "array", "items": _type_schema(args[0])} if args else {"type": "array"}
    if origin is dict or tp is dict:
        return {"type": "object"}
    return {}


def _json_default(v):
    if dataclasses.is_dataclass(v):
        return None
    if isinstance(v, (list, tuple)):
        return [_json_default(x) for x in v]
    return v if isinstance(v, (str, int, float, bool, type(None))) else None


def json_schema(cls) -> dict:
    """JSON Schema (draft 2020-12) of dataclass ``cls``: its fields' types, choices, ranges and defaults, no other
    fields allowed, each field's comment-free description from the class docstring's field lines where present."""
    hints = typing.get_type_hints(cls, include_extras=True)
    props, required = {}, []
    for f in dataclasses.fields(cls):
        if not f.init:
            continue
        sch = _type_schema(hints[f.name])
        default = _field_default(f) if f.default_factory is dataclasses.MISSING else None
        if default is not None and _json_default(default) is not None:
            sch = {**sch, "default": _json_default(default)}
        props[f.name] = sch
        if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            required.append(f.name)
    out = {"type": "object", "properties": props, "additionalProperties": False}
    if cls.__doc__ and not cls.__doc__.startswith(cls.__name__ + "("):
        out["description"] = " ".join(cls.__doc__.split())
    if required:
        out["required"] = required
    return out


def to_dict(obj) -> dict:
    """Dataclass -> plain dict (tuples become lists), for JSON/YAML."""
    def conv(v):
        if dataclasses.is_dataclass(v):
            return {f.name: conv(getattr(v, f.name)) for f in dataclasses.fields(v)}
        if isinstance(v, (list, tuple)):
            return [conv(x) for x in v]
        if isinstance(v, dict):
            return {k: conv(x) for k, x in v.items()}
        return v
    return conv(obj)


def apply_overrides(raw: dict, overrides: list[str]) -> dict:
    """Apply ``key.sub=value`` overrides (value parsed as a YAML scalar or list)."""
    for item in overrides or []:
        if "=" not in item:
            raise ConfigError(f"--set {item!r}: expected key=value, e.g. ik.hand_position_cost=5")
        key, text = item.split("=", 1)
        value = yaml.safe_load(text)
        node = raw
        parts = key.strip().split(".")
        for p in parts[:-1]:
            nxt = node.get(p)
            if nxt is None:
                nxt = node[p] = {}
            if not isinstance(nxt, dict):
                raise ConfigError(f"--set {key}: {p!r} is not a section")
            node = nxt
        node[parts[-1]] = value
    return raw
