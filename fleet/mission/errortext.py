"""Pydantic validation errors rewritten as 'path: what must hold, got what was found' for mission files."""

from __future__ import annotations

import difflib
import math
import types
import typing
from collections.abc import Sequence
from typing import Any

from pydantic import BaseModel
from pydantic_core import ErrorDetails

from .yamlmap import Loc, format_loc

NAME_PATTERN = r"^[a-z][a-z0-9_-]*$"


class FieldErrors(ValueError):
    """Raised by a model validator to report one or more problems at paths below the model being validated.

    Pydantic reports a validator's error at the model's own path; the loader appends each ``loc`` given here,
    so the message names the field (``vehicles[1].id``) rather than the section."""

    def __init__(self, items: Sequence[tuple[Loc, str]]) -> None:
        self.items = list(items)
        super().__init__("; ".join(f"{format_loc(loc) or '(here)'}: {text}" for loc, text in self.items))


def show(value: Any, limit: int = 60) -> str:
    """A found value as the user wrote it in YAML: null, true, 1.5, 'text', [1, 2], a mapping."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return "nan" if math.isnan(value) else repr(value)
    if isinstance(value, int):
        s = str(value) if abs(value) < 10**limit else f"an integer of {len(str(abs(value)))} digits"
        return s
    if isinstance(value, dict):
        keys = ", ".join(show(k, 20) for k in list(value)[:6])
        return f"a mapping with keys {keys}{', ...' if len(value) > 6 else ''}" if value else "an empty mapping"
    try:
        s = repr(value)
    except RecursionError:  # pragma: no cover - repr guards against cycles itself
        s = f"a {type(value).__name__}"
    s = " ".join(s.split())
    if len(s) > limit:
        s = s[: limit - 4] + " ..." + (s[-1] if s[-1] in "]')" else "")
    return s


def _kind(value: Any) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, int):
        return "an integer"
    if isinstance(value, float):
        return "a decimal number"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, list | tuple):
        return "a list"
    if isinstance(value, dict):
        return "a mapping"
    return f"a {type(value).__name__}"


def _got(value: Any, with_kind: bool = False) -> str:
    if with_kind and not isinstance(value, dict | type(None)):
        return f"got {show(value)} ({_kind(value)})"
    return f"got {show(value)}"


# ---- the declared type at a path, for allowed keys and tuple lengths ------------------------------------------

def _strip(tp: Any) -> Any:
    """Remove Annotated and Optional wrappers."""
    while True:
        origin = typing.get_origin(tp)
        if origin is typing.Annotated:
            tp = typing.get_args(tp)[0]
        elif origin in (typing.Union, types.UnionType):
            args = [a for a in typing.get_args(tp) if a is not type(None)]
            if len(args) != 1:
                return tp
            tp = args[0]
        else:
            return tp


def annotation_at(root: type[BaseModel], loc: Loc) -> Any:
    """The declared type of the value at ``loc`` under ``root`` (Annotated and Optional removed), or None."""
    tp: Any = root
    for item in loc:
        tp = _strip(tp)
        if isinstance(tp, type) and issubclass(tp, BaseModel):
            field = tp.model_fields.get(str(item))
            if field is None:
                return None
            tp = field.annotation
        elif typing.get_origin(tp) in (tuple, list) and isinstance(item, int):
            args = typing.get_args(tp)
            if not args:
                return None
            if typing.get_origin(tp) is tuple and not (len(args) == 2 and args[1] is Ellipsis):
                if not 0 <= item < len(args):
                    return None
                tp = args[item]
            else:
                tp = args[0]
        else:
            return None
    return _strip(tp)


def bounds_at(root: type[BaseModel], loc: Loc) -> dict[str, float]:
    """The comparison bounds (ge, gt, le, lt) declared for the number at ``loc`` under ``root`` (on the field or
    on the item type of a tuple or list), or {}."""
    tp: Any = root
    meta: list[Any] = []
    for item in loc:
        tp = _strip(tp)
        meta = []
        if isinstance(tp, type) and issubclass(tp, BaseModel):
            field = tp.model_fields.get(str(item))
            if field is None:
                return {}
            meta, tp = list(field.metadata), field.annotation
        elif typing.get_origin(tp) in (tuple, list) and isinstance(item, int):
            args = typing.get_args(tp)
            if not args:
                return {}
            fixed = typing.get_origin(tp) is tuple and not (len(args) == 2 and args[1] is Ellipsis)
            tp = args[item] if fixed and 0 <= item < len(args) else args[0]
        else:
            return {}
    while True:  # the bounds of Annotated wrappers (inside an Optional too)
        origin = typing.get_origin(tp)
        if origin is typing.Annotated:
            tp, *more = typing.get_args(tp)
            meta += more
        elif origin in (typing.Union, types.UnionType):
            kept = [a for a in typing.get_args(tp) if a is not type(None)]
            if len(kept) != 1:
                break
            tp = kept[0]
        else:
            break
    out: dict[str, float] = {}
    for m in meta:
        for part in [m, *getattr(m, "metadata", [])]:
            for key in ("ge", "gt", "le", "lt"):
                v = getattr(part, key, None)
                if isinstance(v, int | float) and not isinstance(v, bool):
                    out[key] = v
    return out


def _shown(bound: Any) -> Any:
    if isinstance(bound, float) and bound.is_integer() and abs(bound) < 1e15:
        return int(bound)  # declared as 0, reported as 0 rather than 0.0
    return bound


def _range_text(bounds: dict[str, float]) -> str | None:
    """'[0.1, 30]', '(0, 10]': a range with both ends, as a mathematician writes it; None for a one-sided one."""
    lo = ("[", bounds["ge"]) if "ge" in bounds else ("(", bounds["gt"]) if "gt" in bounds else None
    hi = ("]", bounds["le"]) if "le" in bounds else (")", bounds["lt"]) if "lt" in bounds else None
    if lo is None or hi is None:
        return None
    return f"{lo[0]}{number(lo[1])}, {number(hi[1])}{hi[0]}"


def number(v: float) -> str:
    """A bound as a person writes it: 0, 30, 0.1, 1e-05, 1e+10."""
    if float(v).is_integer() and abs(v) < 1e6:
        return str(int(v))
    return f"{v:g}"


def _fixed_length(tp: Any) -> int | None:
    if typing.get_origin(tp) is tuple:
        args = typing.get_args(tp)
        if args and not (len(args) == 2 and args[1] is Ellipsis):
            return len(args)
    return None


def _items(n: int) -> str:
    return f"{n} item" if n == 1 else f"{n} items"


# ---- one pydantic error -> (loc, text) ----------------------------------------------------------------------

_COMPARE = {"greater_than": (">", "gt"), "greater_than_equal": (">=", "ge"), "less_than": ("<", "lt"),
            "less_than_equal": ("<=", "le"), "multiple_of": ("a multiple of", "multiple_of")}
_TYPE = {"float_type": "a number", "float_parsing": "a number", "int_type": "an integer",
         "int_parsing": "an integer", "int_from_float": "an integer", "bool_type": "true or false",
         "bool_parsing": "true or false", "string_type": "a string", "list_type": "a list",
         "tuple_type": "a list", "model_type": "a mapping", "dict_type": "a mapping",
         "model_attributes_type": "a mapping", "dataclass_type": "a mapping"}


def describe(err: ErrorDetails, root: type[BaseModel]) -> list[tuple[Loc, str]]:
    """Rewrite one pydantic error into (loc, text) pairs; text says what must hold and what was found."""
    loc: Loc = tuple(err["loc"])
    kind, ctx, found = err["type"], err.get("ctx") or {}, err.get("input")

    if kind in ("value_error", "assertion_error"):
        exc = ctx.get("error")
        if isinstance(exc, FieldErrors):
            return [(loc + sub, text) for sub, text in exc.items]
        text = str(exc) if exc is not None else err["msg"]
        return [(loc, text)]
    if kind == "missing":
        if loc and isinstance(loc[-1], int):  # a fixed-length tuple given too few items
            n = _fixed_length(annotation_at(root, loc[:-1]))
            need = f"exactly {_items(n)}" if n is not None else f"more than {loc[-1]} items"
            have = len(found) if isinstance(found, list | tuple) else "fewer"
            return [(loc[:-1], f"must have {need}, got {have}: {show(found)}")]
        return [(loc, "required field missing")]
    if kind == "extra_forbidden":
        return [(loc, _unknown_key(root, loc))]
    if kind == "invalid_key":
        return [(loc[:-1], f"keys must be strings, {_got(found, with_kind=True)}")]
    if kind in _COMPARE:
        op, key = _COMPARE[kind]
        span = _range_text(bounds_at(root, loc))
        if span is not None and key != "multiple_of":  # the field's whole range: both ends
            return [(loc, f"must be in {span}, {_got(found)}")]
        return [(loc, f"must be {op} {show(_shown(ctx.get(key)))}, {_got(found)}")]
    if kind == "finite_number":
        return [(loc, f"must be a finite number, {_got(found)}")]
    if kind in _TYPE:
        what = _TYPE[kind]
        if kind in ("tuple_type", "list_type"):
            n = _fixed_length(annotation_at(root, loc))
            if n is not None:
                what = f"a list of {n}"
        return [(loc, f"must be {what}, {_got(found, with_kind=True)}{_number_hint(kind, found)}")]
    if kind in ("too_short", "too_long"):
        return [(loc, _length_text(kind, ctx, found, _fixed_length(annotation_at(root, loc))))]
    if kind in ("string_too_short", "string_too_long", "string_pattern_mismatch"):
        return [(loc, _string_text(kind, ctx, found))]
    if kind in ("literal_error", "enum"):
        return [(loc, f"must be one of {ctx.get('expected')}, {_got(found)}")]
    if kind == "recursion_loop":
        return [(loc, "must not refer to itself (a recursive YAML alias)")]
    msg = err["msg"]
    return [(loc, f"{msg[:1].lower()}{msg[1:]}, {_got(found)}")]


def _length_text(kind: str, ctx: dict[str, Any], found: Any, n: int | None) -> str:
    """A list of the wrong length: exactly n items (a fixed-length tuple), or the bound it breaks."""
    actual = ctx.get("actual_length")
    if n is not None:
        need = f"exactly {_items(n)}"
    elif kind == "too_short":
        need = f"at least {_items(int(ctx.get('min_length', 0)))}"
    else:
        need = f"at most {_items(int(ctx.get('max_length', 0)))}"
    return f"must have {need}, got {actual if actual is not None else show(found)}"


def _string_text(kind: str, ctx: dict[str, Any], found: Any) -> str:
    """A string too short, too long or not of the pattern (names: the name rule in words)."""
    if kind == "string_too_short":
        return "must not be empty" if ctx.get("min_length") == 1 else \
            f"must have at least {ctx.get('min_length')} characters, {_got(found)}"
    if kind == "string_too_long":
        return f"must have at most {ctx.get('max_length')} characters, got {len(str(found))}"
    pattern = str(ctx.get("pattern"))  # string_pattern_mismatch
    if pattern == NAME_PATTERN:
        return f"must be a lower-case name (a letter, then letters, digits, '_' or '-'; {pattern}), {_got(found)}"
    return f"must match {pattern}, {_got(found)}"


def _number_hint(kind: str, found: Any) -> str:
    """A number that YAML read as a string: quoted, or an exponent without a decimal point (YAML 1.1)."""
    if kind not in ("float_type", "int_type") or not isinstance(found, str):
        return ""
    try:
        float(found)
    except ValueError:
        return ""
    if "e" in found.lower() and "." not in found:
        return "; YAML 1.1 reads an exponent without a decimal point as text: write e.g. 1.0e-3"
    return "; write it without quotes"


def _unknown_key(root: type[BaseModel], loc: Loc) -> str:
    model = annotation_at(root, loc[:-1])
    if not (isinstance(model, type) and issubclass(model, BaseModel)):
        return "unknown key"
    allowed = list(model.model_fields)
    close = difflib.get_close_matches(str(loc[-1]), allowed, n=1, cutoff=0.6)
    hint = f", did you mean {close[0]!r}?" if close else ""
    return f"unknown key{hint} (allowed: {', '.join(allowed)})"
