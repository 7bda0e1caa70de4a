"""Type checks for numeric config values, run before range checks.

A command-line override such as ``planner.tree.beta=abc`` reaches a config dataclass as the string
``"abc"``; a range check ``self.beta > 1.0`` would then fail with ``TypeError: '>' not supported
between 'str' and 'float'``, which names neither the key nor the value. Call
:func:`check_numeric_fields` first in ``__post_init__`` (it reads the field annotations), or
:func:`check_number` for one value, so the error names the key::

    def __post_init__(self) -> None:
        check_numeric_fields(self, "tree")       # tree.beta: must be a number, got 'abc' (str)
        if self.beta <= 1.0: ...

Accepted values: for ``int`` fields any integral number except ``bool`` (``numpy`` integers
included); for ``float`` fields any real number except ``bool``; ``None`` only where the
annotation allows it (``float | None``); for ``tuple[float, ...]`` / ``tuple[int, int]`` fields
a sequence (tuple, list, OmegaConf ``ListConfig``) whose items pass the item check. Fields of
other types are not looked at.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import numbers
import operator
import sys
import types
import typing
from collections.abc import Sequence
from typing import Any

__all__ = ["check_number", "check_numeric_fields", "numeric_fields"]


def check_number(
    key: str,
    value: object,
    *,
    integer: bool = False,
    optional: bool = False,
    finite: bool = False,
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    le: float | None = None,
) -> None:
    """Raise ``ValueError("<key>: must be ...")`` unless ``value`` is a number within the bounds.

    The type is checked before any comparison, so a string or ``None`` gives this message
    instead of a ``TypeError`` from ``<``.

    Args:
        key: dotted config key named in the message (``tree.beta``).
        value: the value to check.
        integer: require an integral number (``int`` or a numpy integer; ``3.0`` is refused).
        optional: ``None`` is accepted (and no bound applies).
        finite: refuse NaN and infinities.
        gt, ge, lt, le: bounds (``>``, ``>=``, ``<``, ``<=``), in the unit of the key.
    """
    if value is None and optional:
        return
    kind = "an integer" if integer else "a number"
    wanted = numbers.Integral if integer else numbers.Real
    if isinstance(value, bool) or not isinstance(value, wanted):
        raise ValueError(f"{key}: must be {kind}{' or null' if optional else ''}, got {value!r} ({type(value).__name__})")
    number = float(value)  # type: ignore[arg-type]
    if finite and not math.isfinite(number):
        raise ValueError(f"{key}: must be finite, got {value!r}")
    for bound, holds, sign in ((gt, operator.gt, ">"), (ge, operator.ge, ">="), (lt, operator.lt, "<"), (le, operator.le, "<=")):
        if bound is not None and not holds(number, bound):
            raise ValueError(f"{key}: must be {sign} {bound}, got {value!r}")


@dataclasses.dataclass(frozen=True)
class _NumericField:
    """What :func:`numeric_fields` found for one field: its name and the accepted value shape."""

    name: str
    integer: bool
    optional: bool
    sequence: bool  # a tuple (or list) of numbers


def check_numeric_fields(obj: Any, owner: str) -> None:
    """Type-check every numeric field of the dataclass instance ``obj`` (no range checks).

    Args:
        obj: a dataclass instance (typically ``self`` at the top of ``__post_init__``).
        owner: prefix of the keys in messages (``tree`` -> ``tree.beta: must be a number ...``).
    Raises:
        ValueError: naming ``<owner>.<field>``, the value and its type.
    """
    for f in numeric_fields(type(obj)):
        value = getattr(obj, f.name)
        key = f"{owner}.{f.name}" if owner else f.name
        if not f.sequence:
            check_number(key, value, integer=f.integer, optional=f.optional)
            continue
        if value is None and f.optional:
            continue
        if isinstance(value, str | bytes) or not isinstance(value, Sequence):
            raise ValueError(f"{key}: must be a list of numbers, got {value!r} ({type(value).__name__})")
        for i, item in enumerate(value):
            check_number(f"{key}[{i}]", item, integer=f.integer)


@functools.cache
def numeric_fields(cls: type) -> tuple[_NumericField, ...]:
    """The fields of dataclass ``cls`` annotated ``int`` / ``float`` (optionally ``| None``) or a tuple of them."""
    if not dataclasses.is_dataclass(cls):
        raise TypeError(f"{cls.__name__} is not a dataclass")
    hints = _type_hints(cls)
    out = []
    for f in dataclasses.fields(cls):
        hint = hints.get(f.name)
        if hint is None:
            continue
        args = set(typing.get_args(hint)) if _is_union(hint) else {hint}
        optional = type(None) in args
        args.discard(type(None))
        if len(args) != 1:
            continue
        (inner,) = args
        sequence = typing.get_origin(inner) is tuple
        if sequence:
            items = {a for a in typing.get_args(inner) if a is not Ellipsis}
            if len(items) != 1:
                continue
            (inner,) = items
        if inner in (int, float):
            out.append(_NumericField(f.name, integer=inner is int, optional=optional, sequence=sequence))
    return tuple(out)


def _is_union(hint: Any) -> bool:
    return typing.get_origin(hint) in (typing.Union, types.UnionType)


def _type_hints(cls: type) -> dict[str, Any]:
    """Resolved annotations of ``cls``; fields whose annotation cannot be resolved are left out."""
    try:
        return typing.get_type_hints(cls)
    except (NameError, TypeError):
        pass
    module = sys.modules.get(cls.__module__)
    namespace = dict(vars(module)) if module is not None else {}
    hints: dict[str, Any] = {}
    for f in dataclasses.fields(cls):
        annotation = f.type
        if isinstance(annotation, str):
            try:
                annotation = eval(annotation, namespace)  # noqa: S307 - annotation text of our own dataclass
            except Exception:  # noqa: BLE001 - an unresolvable annotation is simply not numeric here
                continue
        hints[f.name] = annotation
    return hints
