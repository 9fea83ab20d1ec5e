"""``did you mean 'duration'?`` for an unknown key, at every level of the problem schema.

A pydantic ``extra_forbidden`` error gives the location of the unknown key
(``('task', 'obstacles', 0, 'circle', 'radus')``); :func:`known_keys` walks the schema
classes along that location (through ``Optional``, unions, lists and ``dict[str, Model]``)
to the model(s) that hold the key and returns their field names; :func:`did_you_mean` picks
the close ones with :func:`difflib.get_close_matches` (cutoff 0.6; unknown tip frames and
collision links are answered the same way, at cutoff 0.5).
"""
from __future__ import annotations

import difflib
import typing
from typing import Any, Iterable

from pydantic import BaseModel

#: fields typed ``Any`` (a number or a mapping) whose mapping form is a model
_MAPPING_FORMS: dict[tuple[type, str], str] = {}


def _register_forms() -> None:
    from .schema import FreeDuration, Task
    _MAPPING_FORMS[(Task, "duration")] = FreeDuration  # type: ignore[assignment]


def _models_in(annotation) -> list[type]:
    """The BaseModel classes an annotation can hold, through Optional, Union, Annotated,
    list[...] and dict[str, ...] (values)."""
    out: list[type] = []
    stack = [annotation]
    while stack:
        a = stack.pop()
        if isinstance(a, type) and issubclass(a, BaseModel):
            out.append(a)
            continue
        origin = typing.get_origin(a)
        if origin is None:
            continue
        args = typing.get_args(a)
        if origin is dict and len(args) == 2:
            stack.append(args[1])
        elif origin is typing.Annotated:
            stack.append(args[0])
        else:
            stack.extend(args)
    return out


def known_keys(root: type, loc: Iterable) -> list[str]:
    """The keys the mapping at ``loc`` (a pydantic location, without the unknown key) may
    hold, in schema order; [] when the location is not a model."""
    if not _MAPPING_FORMS:
        _register_forms()
    current: list[type] = [root]
    for part in loc:
        if isinstance(part, int):
            continue            # a list index: the item is the same class
        nxt: list[type] = []
        matched = False
        for cls in current:
            field = cls.model_fields.get(str(part))
            if field is None:
                continue
            matched = True
            form = _MAPPING_FORMS.get((cls, str(part)))
            nxt += [form] if form is not None else _models_in(field.annotation)
        if matched:
            current = nxt
        elif not any(isinstance(p, type) for p in current):
            return []
        # else: a validator or union-member entry of the location (not a key): skip it
        if not current:
            return []
    keys: list[str] = []
    for cls in current:
        keys += [k for k in cls.model_fields if k not in keys]
    return keys


def did_you_mean(key: Any, known: list[str]) -> str:
    """``"did you mean 'duration'?"`` ('' when nothing is close)."""
    close = difflib.get_close_matches(str(key), known, n=3, cutoff=0.6)
    return f"did you mean {', '.join(repr(c) for c in close)}?" if close else ""


def unknown_key_hints(exc, root: type) -> list[str]:
    """One hint per error of a pydantic ValidationError ('' where none): for an unknown key,
    the close known keys and, when few, all of them."""
    hints = []
    for err in exc.errors(include_url=False):
        hint = ""
        loc = tuple(err.get("loc", ()))
        if err.get("type") == "extra_forbidden" and loc:
            known = known_keys(root, loc[:-1])
            hint = did_you_mean(loc[-1], known)
            if known and not hint and len(known) <= 12:
                hint = f"(expected one of {', '.join(known)})"
        hints.append(hint)
    return hints
