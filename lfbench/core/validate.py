"""Argument checks written once: "did you mean", choices, bounded integers and numbers, finite arrays.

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


def first_nonfinite(a) -> tuple[int, ...] | None:
    """The index (row-major) of the first NaN or Inf of `a`, None when every value is finite.

    One pass for the usual answer: the sum, which a NaN or an Inf makes NaN or Inf; only then (or
    when finite values overflow it) is every value tested and the first bad one looked for.
    """
    a = np.asarray(a)
    if a.size == 0 or not np.issubdtype(a.dtype, np.inexact):
        return None
    with np.errstate(over="ignore", invalid="ignore"):
        if np.isfinite(np.add.reduce(a, axis=None)):
            return None
    bad = np.flatnonzero(~np.isfinite(a.reshape(-1)))
    if bad.size == 0:  # finite values whose sum overflowed
        return None
    return tuple(int(i) for i in np.unravel_index(int(bad[0]), a.shape))


def value_text(v) -> str:
    """A number as an error message shows it: NaN, +Inf, -Inf, or its value."""
    v = float(v)
    if math.isnan(v):
        return "NaN"
    if math.isinf(v):
        return "+Inf" if v > 0 else "-Inf"
    return f"{v:g}"


def position_text(index, ndim: int, single: str = "the map") -> tuple[str, str]:
    """``("view (i, j)", "pixel (row, col)[, channel c]")`` of an index into an array of `ndim` dimensions.

    Arrays of 4 or 5 dimensions are a grid's, ``(S, T, H, W[, C])``: the first two axes name the view;
    a single image or map, ``(H, W[, C])``, is called `single`.
    """
    index = tuple(int(i) for i in index)
    grid = 2 if ndim >= 4 else 0
    owner = f"view {index[:2]}" if grid else single
    rest = index[grid:]
    pixel = f"pixel {rest[:2]}" + (f", channel {rest[2]}" if len(rest) > 2 else "")
    return owner, pixel


def nonfinite_problem(field: str, a, *, single: str = "the map") -> str | None:
    """Why `a` is not finite, naming `field`, the view, the pixel and the value of its first NaN or Inf;
    None when every value is finite (:func:`first_nonfinite`).

    ``"views: view (2, 3) has NaN at pixel (17, 40), channel 1; 1 of 27648 values are NaN or Inf ..."``;
    `single` names a single image or map (:func:`position_text`).
    """
    index = first_nonfinite(a)
    if index is None:
        return None
    a = np.asarray(a)
    owner, pixel = position_text(index, a.ndim, single)
    bad = int(np.count_nonzero(~np.isfinite(a)))
    return (f"{field}: {owner} has {value_text(a[index])} at {pixel}; {bad} of {a.size} values are NaN or Inf "
            "(every value must be finite)")
