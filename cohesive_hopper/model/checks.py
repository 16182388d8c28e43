"""Validation of user input: one helper per kind of value, one message format.

Every check raises :class:`ValueError` (or :class:`TypeError` for a value of the wrong type) with
one line that names the parameter, the value given and what is allowed, e.g.
``phi_c must be a real number in [0, 0.1], got '1e-4' (str)``. The parameter dataclasses
(:mod:`cohesive_hopper.model.params`), the Gymnasium layer and the command line all use these, so a
bad value reads the same wherever it enters.

Types are strict: a bool is not a number (``dt=True`` is refused), a string is not a number,
numpy scalars are accepted and normalised to Python ``int`` / ``float``, and a seed is an integer
in [0, 2^63).
"""

from __future__ import annotations

import math
import numbers
import os
from collections.abc import Sequence
from typing import Any

#: seeds are non-negative integers below 2^63 (they are stored as SQLite INTEGERs)
SEED_MAX = 2**63


class InvalidTypeError(TypeError):
    """A user-supplied value of the wrong type (a :class:`TypeError`, so ``except TypeError``
    still catches it). The command line answers it with one line, as it does a ValueError,
    while any other TypeError stays a bug with its traceback."""


def _interval(
    lo: float | None, hi: float | None, lo_open: bool = False, hi_open: bool = False
) -> str:
    return (
        f"{'(' if lo_open else '['}{'-inf' if lo is None else lo}, "
        f"{'inf' if hi is None else hi}{')' if hi_open else ']'}"
    )


def _shown(value: Any) -> str:
    """The value as it appears in a message: one line, at most ~80 characters, with its type
    unless it is a plain int or float."""
    text = " ".join(repr(value).split())
    if len(text) > 80:
        text = text[:77] + "..."
    return text if type(value) in (int, float) else f"{text} ({type(value).__name__})"


def check_real(
    name: str,
    value: Any,
    lo: float | None = None,
    hi: float | None = None,
    *,
    lo_open: bool = False,
    hi_open: bool = False,
) -> float:
    """``value`` as a finite Python float in the interval, else an error naming ``name``.

    Accepts ints, floats and numpy real scalars; refuses bools, strings and complex numbers
    (TypeError) and non-finite or out-of-range values (ValueError).
    """
    rng = _interval(lo, hi, lo_open, hi_open)
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise InvalidTypeError(f"{name} must be a real number in {rng}, got {_shown(value)}")
    try:
        v = float(value)
    except OverflowError:  # an int beyond the float range
        raise ValueError(f"{name} must lie in {rng}, got {_shown(value)}") from None
    if not math.isfinite(v):
        raise ValueError(f"{name} must be a finite number in {rng}, got {_shown(value)}")
    if (lo is not None and (v < lo or (lo_open and v == lo))) or (
        hi is not None and (v > hi or (hi_open and v == hi))
    ):
        raise ValueError(f"{name} must lie in {rng}, got {_shown(value)}")
    return v


def check_int(name: str, value: Any, lo: int | None = None, hi: int | None = None) -> int:
    """``value`` as a Python int in [lo, hi], else an error naming ``name``.

    Accepts ints and numpy integer scalars; refuses bools and floats, even integral ones
    (a seed of 1.5 must not become 1).
    """
    rng = _interval(lo, hi)
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise InvalidTypeError(f"{name} must be an integer in {rng}, got {_shown(value)}")
    v = int(value)
    if (lo is not None and v < lo) or (hi is not None and v > hi):
        raise ValueError(f"{name} must be an integer in {rng}, got {_shown(value)}")
    return v


def check_bool(name: str, value: Any) -> bool:
    """``value`` as a Python bool (``True``/``False`` or a numpy bool), else a TypeError."""
    if isinstance(value, bool):
        return value
    # numpy.bool_ (named numpy.bool in numpy 2) without importing numpy here
    if type(value).__module__ == "numpy" and type(value).__name__ in ("bool_", "bool"):
        return bool(value)
    raise InvalidTypeError(f"{name} must be True or False, got {_shown(value)}")


def check_choice(name: str, value: Any, choices: Sequence[str]) -> str:
    """``value`` if it is one of ``choices``, else a ValueError listing them."""
    if not isinstance(value, str) or value not in choices:
        raise ValueError(f"{name} must be one of {', '.join(choices)}; got {_shown(value)}")
    return value


def check_seed(name: str, value: Any) -> int:
    """A seed: an integer in [0, 2^63)."""
    return check_int(name, value, 0, SEED_MAX - 1)


def check_path(name: str, value: Any) -> str | os.PathLike[str]:
    """A file system path: a ``str`` or an :class:`os.PathLike` (a :class:`pathlib.Path`).

    ``None``, a number or an open file would otherwise fail deep inside :class:`pathlib.Path`
    with a TypeError that does not name the argument.
    """
    if isinstance(value, (str, os.PathLike)):
        return value
    raise InvalidTypeError(f"{name} must be a path (str or os.PathLike), got {_shown(value)}")
