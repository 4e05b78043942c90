"""The metric registry: image scores as named plugins, like the methods and the estimators.

A metric is a function ``fn(image, reference, context) -> float`` (or a
:class:`MetricValue` carrying the number of pixels it scored), registered
with :func:`register_metric`.  ``image`` and ``reference`` have been through
the one colour pipeline and border crop of :mod:`lfbench.evaluate.metrics`
(clipped, sRGB-encoded float64 in [0, 1], ``(h, w, 3)``); ``context`` is a
:class:`MetricContext`.  NaN (or a ``MetricValue`` with NaN) means "not
scored here" (a region too small, no ground truth): the row keeps its
pixel count and no value.

Metric ids are stable, lower-case and HCI-style (``psnr``, ``ssim``,
``psnr_background``): a name of every registry
(:data:`lfbench.core.plugins.NAME_PATTERN`) of lower-case letters, digits
and ``_`` only, starting with a letter, since it names the columns of the
results; what tables print is ``display``.  ``tolerance`` is
how far ``lfbench check`` lets the metric move the wrong way before it
calls a row regressed (None: not checked).  ``valid_range`` is the closed
interval ``(lo, hi)`` of the scores the metric can give, an infinite bound
admitting that infinity (PSNR's ``(0, inf)`` admits identical images'
+inf); the default, :data:`FINITE`, is any finite value.  A score outside
it is no measurement but a bug: the runner fails the case
(:func:`range_problem`), ``lfbench check`` fails and ``lfbench report``
refuses the results (:func:`out_of_range_rows`).  NaN, a score missing on
purpose, is never out of range.

Where metrics come from, loaded once on first use
(:class:`lfbench.core.plugins.PluginRegistry`):

1. the modules of ``lfbench.evaluate.metric_plugins`` (the built-ins: PSNR,
   SSIM, worst-pixel error, FLIP, and PSNR/SSIM per region);
2. third-party packages through the entry-point group ``lfbench.metrics``;
3. ``*.py`` files in the folders listed in ``LFBENCH_METRICS_PATH``.
"""

from __future__ import annotations

import math
import re
import sys
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from lfbench.core.plugins import PluginKind, PluginNameError, PluginRegistry, UnknownNameError
from lfbench.core.regions import REGIONS

ENTRY_POINT_GROUP = "lfbench.metrics"
PATH_VARIABLE = "LFBENCH_METRICS_PATH"
BUILTIN_PACKAGE = "lfbench.evaluate.metric_plugins"
_ID = re.compile(r"[a-z][a-z0-9_]*")  # a metric id (see module docstring); ``fullmatch`` it

__all__ = ["FINITE", "METRICS", "MetricContext", "MetricSpec", "MetricValue", "UnknownMetricError", "out_of_range_rows",
           "range_problem", "register_metric", "require_in_range"]

#: The valid range of a metric that declares none: any finite value (the largest float's both signs, inclusive).
FINITE = (-sys.float_info.max, sys.float_info.max)


class UnknownMetricError(UnknownNameError):
    """No metric of that id is registered (a KeyError and a ValueError)."""


@dataclass(frozen=True)
class MetricValue:
    """A score and the number of pixels it was computed over (a region's size)."""

    value: float
    pixels: int


@dataclass
class MetricContext:
    """What a metric may read besides the two images (all cropped like them).

    ``disparity``: the centre view's ground-truth disparity (None without one);
    ``focus``, ``aperture``: the request (d_F, rho_A) in the full grid's units;
    ``regions``: :func:`lfbench.core.regions.regions` of ``disparity`` (None without it);
    ``scene``: the scene's name; ``cache``: shared by the metrics of one (image, reference) pair,
    for intermediate maps (the SSIM map) that several metrics read.
    """

    disparity: np.ndarray | None = None
    focus: float = math.nan
    aperture: float = math.nan
    regions: dict | None = None
    scene: str = ""
    cache: dict = field(default_factory=dict)


@dataclass(frozen=True)
class MetricSpec:
    name: str
    fn: Callable[..., Any]
    higher_is_better: bool
    summary: str
    tolerance: float | None
    display: str
    source: str
    valid_range: tuple[float, float] = FINITE

    def admits(self, value) -> bool:
        """Whether `value` is a score this metric can give: NaN (not scored), or inside :attr:`valid_range`."""
        v = float(value)
        lo, hi = self.valid_range
        return math.isnan(v) or _widened(lo, -1) <= v <= _widened(hi, 1)

    def range_text(self) -> str:
        """The valid range as messages show it: ``[-1, 1]``, ``[0, +Inf]``, ``any finite value``."""
        if self.valid_range == FINITE:
            return "any finite value"
        return "[" + ", ".join(_bound_text(b) for b in self.valid_range) + "]"

    def __call__(self, image, reference, context: MetricContext) -> MetricValue:
        """The metric's value and pixel count; a float result counts every pixel of the image."""
        v = self.fn(image, reference, context)
        if isinstance(v, MetricValue):
            return MetricValue(float(v.value), int(v.pixels))
        return MetricValue(float(v), int(image.shape[0] * image.shape[1]))


class MetricRegistry(PluginRegistry):
    """Named image metrics; a metric's name is its id (see module docstring)."""

    plugins = PluginKind("metric", BUILTIN_PACKAGE, ENTRY_POINT_GROUP, PATH_VARIABLE, UnknownMetricError, name_word="id")

    def register(self, name: str, *, higher_is_better: bool, summary: str, tolerance: float | None = None,
                 display: str | None = None, valid_range: tuple[float, float] = FINITE):
        """Decorator registering ``fn(image, reference, context)`` as the metric `name`."""
        self.check_registration(name)
        if not _ID.fullmatch(name):
            raise PluginNameError(f"metric id must be lower-case letters, digits and '_' (starting with a letter), "
                                  f"got {name!r}")
        if not isinstance(higher_is_better, bool):
            raise ValueError(f"metric {name!r}: higher_is_better must be True or False, got {higher_is_better!r}")
        if tolerance is not None and (isinstance(tolerance, bool) or not isinstance(tolerance, (int, float))
                                      or not math.isfinite(tolerance) or tolerance < 0):
            raise ValueError(f"metric {name!r}: tolerance must be None or a finite number >= 0, got {tolerance!r}")
        valid = _checked_range(name, valid_range)

        def check(fn):
            if not callable(fn):
                raise ValueError(f"metric {name!r}: register_metric decorates a function fn(image, reference, context)")

        return self.decorator(name, check, lambda fn, source: MetricSpec(
            name, fn, higher_is_better, str(summary), None if tolerance is None else float(tolerance), display or name,
            source, valid))


#: The registry of metrics (``METRICS.get("psnr")``, ``METRICS.names()``).
METRICS = MetricRegistry()


def register_metric(metric_id: str, *, higher_is_better: bool, summary: str, tolerance: float | None = None,
                    display: str | None = None, valid_range: tuple[float, float] = FINITE):
    """Register ``fn(image, reference, context)`` as the metric ``metric_id`` (see module docstring)."""
    return METRICS.register(metric_id, higher_is_better=higher_is_better, summary=summary, tolerance=tolerance,
                            display=display, valid_range=valid_range)


#: How far past a finite bound of a valid range a score may round (relative, at least 1e-9 absolute): an SSIM of
#: identical images computed as 1 + 2e-16 is still a score.
ROUNDING = 1e-9


def _widened(b: float, sign: int) -> float:
    """The bound `b` moved outwards (`sign` -1 for a lower bound, +1 for an upper) by :data:`ROUNDING`, never
    past the largest finite float (so :data:`FINITE` admits no infinity)."""
    if not math.isfinite(b):
        return b
    w = b + sign * ROUNDING * max(1.0, abs(b))
    return max(-sys.float_info.max, min(sys.float_info.max, w))


def _bound_text(b: float) -> str:
    return "+Inf" if b == math.inf else "-Inf" if b == -math.inf else f"{b:g}"


def _checked_range(name: str, valid_range) -> tuple[float, float]:
    """`valid_range` as (lo, hi) floats with lo <= hi, neither NaN; else a ValueError naming the metric."""
    try:
        lo, hi = valid_range
        ok = all(isinstance(b, (int, float)) and not isinstance(b, bool) for b in (lo, hi)) and lo <= hi
    except (TypeError, ValueError):
        ok = False
    if not ok:  # NaN fails lo <= hi
        raise ValueError(f"metric {name!r}: valid_range must be (lo, hi), two numbers with lo <= hi, got {valid_range!r}")
    return float(lo), float(hi)


def range_problem(metric: str, value, where: str = "") -> str | None:
    """Why `value` is no score of the registered metric `metric` (outside its valid range), naming `where`
    (the row: ``"scene=a method=sas alpha_s=2"``); None when it is one, NaN included, or the metric is not
    registered here (nothing is known of its range)."""
    if metric not in METRICS:
        return None
    spec = METRICS.get(metric)
    prefix = f"{where}: " if where else ""
    if value is None:
        return None
    try:
        v = float(value)
    except (TypeError, ValueError):
        return f"{prefix}{metric}={value!r} is not a number"
    if spec.admits(v):
        return None
    return f"{prefix}{metric}={_bound_text(v)} is outside the valid range {spec.range_text()} of metric {metric!r}"


#: The columns that name a results row in :func:`out_of_range_rows`' messages.
ROW_FIELDS = ("preset", "scene", "method", "alpha_s", "disparity", "reference", "focus")


def out_of_range_rows(df) -> list[str]:
    """One message per score of the wide results frame `df` outside its metric's valid range
    (:func:`range_problem`), naming the row (:data:`ROW_FIELDS`), the metric and the value; [] when every
    score is admitted.  NaN (a skipped or failed case, a region not scored) always is."""
    import pandas as pd

    from lfbench.evaluate.results import metric_columns

    problems = []
    for metric in metric_columns(df):
        if metric not in METRICS:
            continue
        lo, hi = METRICS.get(metric).valid_range
        values = pd.to_numeric(df[metric], errors="coerce").astype(float).to_numpy()
        outside = (values < _widened(lo, -1)) | (values > _widened(hi, 1))  # False for NaN
        not_numbers = np.isnan(values) & df[metric].notna().to_numpy()
        for i in df.index[outside | not_numbers]:
            row = df.loc[i]
            where = " ".join(f"{k}={row[k]}" for k in ROW_FIELDS if k in df.columns and not _missing(row[k]))
            problems.append(range_problem(metric, row[metric], where) or f"{where}: {metric}={row[metric]!r}")
    return problems


def require_in_range(df, what: str = "results") -> None:
    """Raise ValueError, one line naming `what` and the first row, when a score of the wide frame `df` lies outside
    its metric's valid range (:func:`out_of_range_rows`): a report of such numbers would publish a bug."""
    bad = out_of_range_rows(df)
    if bad:
        more = f" (and {len(bad) - 1} more scores out of range)" if len(bad) > 1 else ""
        raise ValueError(f"{what}: {bad[0]}{more}")


def _missing(v) -> bool:
    return isinstance(v, float) and math.isnan(v)


def ordered_names() -> list[str]:
    """Metric ids in the order tables and results list them: the built-ins as registered, then the rest by name."""
    specs = METRICS.specs()
    builtin = [s.name for s in sorted((s for s in specs if s.source.startswith("builtin:")), key=_builtin_rank)]
    return builtin + sorted(s.name for s in specs if not s.source.startswith("builtin:"))


def _builtin_rank(spec: MetricSpec):
    return (_ORDER.index(spec.name) if spec.name in _ORDER else len(_ORDER), spec.name)


_ORDER = ["psnr", "ssim", "max_error", "flip"] + [f"{m}_{r}" for m in ("psnr", "ssim") for r in REGIONS]
