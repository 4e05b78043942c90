"""Argument checks written once: "did you mean", choices, bounded integers and numbers, real numbers, finite
arrays and the maps of a request.

Every message names the field (or argument) and says what was expected, so
that the CLI can print it as one line.  Used by the registry, the scene and
suite loaders and the methods' parameter dataclasses.
"""

from __future__ import annotations

import difflib
import math
import numbers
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


def is_real_number(value) -> bool:
    """Whether `value` is a real number: an int, a float, a numpy integer or floating scalar, or a 0-d array of one.

    Not a bool (``True`` would be 1, ``numbers.Real`` counts it), a str (``float("0.5")`` parses text), a
    complex or None: each of these passes ``float()`` or fails later with a message about something else.
    """
    if isinstance(value, np.ndarray) and value.ndim == 0:
        return value.dtype.kind in "iuf"
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def is_integer_number(value) -> bool:
    """Whether `value` is an integer (Python's or numpy's), not a bool: :func:`is_real_number` for ``int`` fields."""
    return isinstance(value, numbers.Integral) and not isinstance(value, (bool, np.bool_))


def real_number(field: str, value, *, finite: bool = True) -> float:
    """`value` as a float when it is a real number (:func:`is_real_number`), finite unless ``finite=False``;
    else ValueError naming `field` and showing the value: ``focus must be a number (a real int or float), got
    '0.5' (a str)``, ``focus must be finite, got nan``."""
    if not is_real_number(value):
        raise ValueError(f"{field} must be a number (a real int or float), got {value!r} (a {type(value).__name__})")
    f = float(value)
    if finite and not math.isfinite(f):
        raise ValueError(f"{field} must be finite, got {value!r}")
    return f


def float_map_problem(field: str, a, shapes, *, single: str = "the map") -> str | None:
    """Why `a` is not a finite real floating-point map of one of `shapes` (tuples), naming `field`; None when it is.

    The array's kind (an ndarray, or a list or tuple of numbers), its dtype (float16/32/64: not bool, integer,
    complex or object), its shape and its values (:func:`nonfinite_problem`) are checked, in that order.
    """
    shapes = [tuple(s) for s in shapes]
    wanted = " or ".join(str(s) for s in shapes)
    if not isinstance(a, (np.ndarray, list, tuple)):
        return f"{field} must be an array of shape {wanted}, got {type(a).__name__}"
    try:
        arr = np.asarray(a)
    except (TypeError, ValueError) as e:  # a ragged list
        return f"{field} must be an array of shape {wanted}: {e}"
    if arr.dtype.kind != "f":
        return f"{field} must hold real floating-point values (float16, float32 or float64), got dtype {arr.dtype}"
    if arr.shape not in shapes:
        return f"{field} must have shape {wanted}, got {arr.shape}"
    return nonfinite_problem(field, arr, single=single)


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
