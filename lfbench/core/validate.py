"""Argument checks written once: "did you mean", choices, bounded integers and numbers.

Every message names the field (or argument) and says what was expected, so
that the CLI can print it as one line.  Used by the registry, the scene and
suite loaders and the methods' parameter dataclasses.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Iterable

import numpy as np


def did_you_mean(name: str, known: Iterable[str]) -> str:
    """``" (did you mean 'x'?)"`` for the closest known name, else ``""``."""
    close = difflib.get_close_matches(str(name), list(known), n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


def choice(field: str, value, options: Iterable) -> None:
    """Raise ValueError unless ``value`` is one of ``options``."""
    options = tuple(options)
    if value not in options:
        hint = did_you_mean(value, [str(o) for o in options]) if isinstance(value, str) else ""
        raise ValueError(f"{field} must be one of {options}, got {value!r}{hint}")


def integer(field: str, value, lo: int, hi: int) -> None:
    """Raise ValueError unless ``value`` is an integer (not a bool) in ``[lo, hi]``."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not lo <= value <= hi:
        raise ValueError(f"{field} must be an integer in [{lo}, {hi}], got {value!r}")


def number(field: str, value, lo: float, hi: float, *, low_open: bool = True) -> None:
    """Raise ValueError unless ``value`` is a finite real number in ``(lo, hi]`` (``[lo, hi]`` with ``low_open=False``)."""
    ok = not isinstance(value, bool) and isinstance(value, (int, float, np.integer, np.floating))
    if ok:
        v = float(value)
        ok = math.isfinite(v) and (lo < v if low_open else lo <= v) and v <= hi
    if not ok:
        bracket = "(" if low_open else "["
        raise ValueError(f"{field} must be a number in {bracket}{lo}, {hi}], got {value!r}")
