"""Pydantic validation errors -> located messages, ``key.path: message`` (the one converter).

Each message names the key path in the *raw* data the user wrote (``disturbances[1].value``,
the discriminated-union tags pydantic inserts dropped) and says what was expected and what
was given; an unknown key lists the keys allowed at that place with a "did you mean", a missing
union tag the tags of that union. Nothing here knows a particular model: scenarios, system files,
sweep files, the FMU env config and the policy format all go through :func:`message`.
"""

from __future__ import annotations

import reprlib
import types
import typing
from collections.abc import Mapping
from typing import Annotated, Union

from pydantic import BaseModel, ConfigDict, Field, ValidationError
from pydantic_core import PydanticCustomError

from .keypath import fmt

_UNION_ORIGINS = (Union, types.UnionType)
_COMPARISONS = {"greater_than": ">", "greater_than_equal": ">=", "less_than": "<", "less_than_equal": "<="}
#: pydantic error type -> message (", got <input>" appended)
_SIMPLE = {
    **dict.fromkeys(("float_type", "float_parsing", "int_type", "int_parsing"), "expected a number"),
    "finite_number": "must be a finite number",
    "string_type": "expected a string",
    "string_too_short": "must not be empty",
    "string_pattern_mismatch": "expected a name of letters, digits and _ . + - (starting with a letter or digit)",
    "bool_type": "expected true or false",
    "list_type": "expected a list",
    **dict.fromkeys(("dict_type", "model_type", "model_attributes_type"), "expected a mapping"),
}
_REPR = reprlib.Repr()
_REPR.maxstring = _REPR.maxother = 60
_REPR.maxlist = _REPR.maxdict = _REPR.maxtuple = 6
_REPR.maxlevel = 3


def short_repr(value) -> str:
    """``repr`` cut to a readable length (a 3 MB string or a list of 10^5 items in a message is no help)."""
    return _REPR.repr(value)


def did_you_mean(name, candidates) -> str:
    """``"; did you mean 'kp_x'?"`` when ``name`` is close to one of ``candidates`` (else "")."""
    import difflib

    close = difflib.get_close_matches(str(name), [str(c) for c in candidates], n=1, cutoff=0.6)
    return f"; did you mean {close[0]!r}?" if close else ""


def _unwrap(tp):
    """Strip Annotated/Optional; return the bare type (a model class, list, dict, Union...)."""
    while True:
        origin = typing.get_origin(tp)
        if origin is Annotated:
            tp = typing.get_args(tp)[0]
            continue
        if origin in _UNION_ORIGINS:
            args = [a for a in typing.get_args(tp) if a is not type(None)]
            if len(args) == 1:
                tp = args[0]
                continue
        return tp


def _tagged_member(union, tag):
    """The member of a discriminated union whose ``type`` literal is ``tag`` (or None)."""
    for member in typing.get_args(union):
        member = _unwrap(member)
        f = getattr(member, "model_fields", {}).get("type")
        if f is not None and tag in typing.get_args(f.annotation):
            return member
    return None


def _child_type(tp, el):
    """The type one step ``el`` below ``tp`` (a model field, list item, dict value, union member) or None."""
    tp = _unwrap(tp)
    if isinstance(tp, type) and issubclass(tp, BaseModel):
        field = tp.model_fields.get(el) if isinstance(el, str) else None
        return None if field is None else field.annotation
    origin = typing.get_origin(tp)
    if origin is list and isinstance(el, int):
        return typing.get_args(tp)[0]
    if origin is dict:
        return typing.get_args(tp)[1]
    if origin in _UNION_ORIGINS:
        return _tagged_member(tp, el)
    return None


def _type_at(root: type[BaseModel], loc):
    """The bare type at pydantic location ``loc`` below ``root`` (or None)."""
    tp = root
    for el in loc:
        tp = _child_type(tp, el)
        if tp is None:
            return None
    return _unwrap(tp)


def union_tags(root: type[BaseModel], loc) -> list[str] | None:
    """The ``type`` tags of the discriminated union at pydantic location ``loc`` below ``root`` (or None)."""
    tp = _type_at(root, loc)
    if typing.get_origin(tp) not in _UNION_ORIGINS:
        return None
    tags = []
    for member in typing.get_args(tp):
        field = getattr(_unwrap(member), "model_fields", {}).get("type")
        if field is None:
            return None
        tags += [str(a) for a in typing.get_args(field.annotation)]
    return tags


def allowed_keys(root: type[BaseModel], loc) -> list[str] | None:
    """Field names of the model at pydantic location ``loc`` below ``root`` (tags included), or None."""
    tp = _type_at(root, loc)
    if isinstance(tp, type) and issubclass(tp, BaseModel):
        return list(tp.model_fields)
    return None


def path_from_loc(loc, raw) -> list:
    """Turn a pydantic location into a key path of the raw data (dropping union tags)."""
    parts, node = [], raw
    for i, el in enumerate(loc):
        last = i == len(loc) - 1
        if el == "[key]":
            continue
        if isinstance(node, Mapping) and el in node:
            parts.append(el)
            node = node[el]
        elif isinstance(node, list) and isinstance(el, int) and 0 <= el < len(node):
            parts.append(el)
            node = node[el]
        elif last:
            parts.append(el)
        # else: a discriminated-union tag pydantic inserted into the location
    return parts


def _text(err, root) -> str:
    """The message of one pydantic error (without its key path)."""
    typ, ctx = err["type"], err.get("ctx") or {}
    if typ == INVALID:
        return err["msg"]
    got = f", got {short_repr(err.get('input'))}"
    if typ in _SIMPLE:
        return _SIMPLE[typ] + got
    if typ == "missing":
        return "required key missing"
    if typ == "extra_forbidden":
        allowed = allowed_keys(root, err["loc"][:-1])
        return "unknown key" + (f" (allowed: {', '.join(allowed)})" if allowed else "") + \
            did_you_mean(err["loc"][-1] if err["loc"] else "", allowed or ())
    if typ in _COMPARISONS:
        bound = next(iter(ctx.values()), "?")
        return f"must be {_COMPARISONS[typ]} {bound:g}{got}" if isinstance(bound, (int, float)) else err["msg"] + got
    if typ == "literal_error":
        if err["loc"] and err["loc"][-1] == "[key]":
            return f"unknown key (expected one of {ctx.get('expected', '?')})"
        return f"expected one of {ctx.get('expected', '?')}{got}"
    if typ == "too_short":
        return "must not be empty"
    if typ == "union_tag_not_found":
        tags = union_tags(root, err["loc"])
        return f"required key missing (one of {', '.join(tags)})" if tags else err["msg"]
    if typ == "union_tag_invalid":
        return f"expected one of {ctx.get('expected_tags', '?')}, got {ctx.get('tag')!r}"
    return err["msg"] + got


def message(err, raw, root: type[BaseModel]) -> str:
    """``key.path: message`` for one pydantic error of validating ``raw`` as ``root``."""
    parts = path_from_loc(err["loc"], raw)
    if err["type"] in ("union_tag_not_found", "union_tag_invalid"):
        parts = parts + ["type"]
    return f"{fmt(parts)}: {_text(err, root)}"


# ------------------------------------------------ the one idiom of every file format
#: the error type of a model validator's cross-key problems (:func:`cross_key`), unpacked by :func:`problems_of`
CROSS_KEY = "cross_key"

Num = Annotated[float, Field(strict=True, allow_inf_nan=False)]
Pos = Annotated[float, Field(strict=True, allow_inf_nan=False, gt=0.0)]
NonNeg = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=0.0)]
Text = Annotated[str, Field(strict=True)]
Flag = Annotated[bool, Field(strict=True)]


class StrictModel(BaseModel):
    """The base of every file format's model: unknown keys refused (with the keys allowed and a "did you
    mean"), frozen; numbers strict (:data:`Num`: a bool or a string is not a number) and finite."""

    model_config = ConfigDict(extra="forbid", frozen=True)


def cross_key(problems) -> PydanticCustomError:
    """The error a model validator raises with every cross-key problem it found (each ``key.path: message``);
    ``raise cross_key([...])``."""
    return PydanticCustomError(CROSS_KEY, "{problems}", {"problems": list(problems)})


def problems_of(error: ValidationError, raw, root: type[BaseModel]) -> list[str]:
    """Every problem of a failed validation of ``raw`` as ``root``: the located :func:`message` of each
    structural error, the cross-key problems of the model validators as they were written."""
    out = []
    for err in error.errors():
        found = err["ctx"]["problems"] if err["type"] == CROSS_KEY else [message(err, raw, root)]
        out += [p for p in found if p not in out]
    return out


def check(root: type[BaseModel], raw, context=None):
    """(the validated model, []) or (None, every problem of ``raw`` as ``root``, each ``key.path: message``)."""
    try:
        return root.model_validate(raw, context=context), []
    except ValidationError as e:
        return None, problems_of(e, raw, root)

#: the error type of a check that writes its whole message itself (:func:`invalid`)
INVALID = "invalid_text"


def invalid(text: str) -> PydanticCustomError:
    """The error a validator raises with a message of its own (``raise invalid("low 2 is above high 1")``):
    it is located like any other error and shown as written."""
    return PydanticCustomError(INVALID, "{text}", {"text": text})


def within(where: str, problems) -> list[str]:
    """``problems`` of a part validated on its own, located below ``where`` (``actions[1]``, ``reward``)."""
    out = []
    for p in problems:
        if p.startswith("(top level):"):
            out.append(where + p[len("(top level)"):])
        elif p.startswith("["):
            out.append(where + p)
        else:
            out.append(f"{where}.{p}" if where else p)
    return out
