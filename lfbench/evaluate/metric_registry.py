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
calls a row regressed (None: not checked).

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
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from lfbench.core.plugins import PluginKind, PluginNameError, PluginRegistry, UnknownNameError
from lfbench.core.regions import REGIONS

ENTRY_POINT_GROUP = "lfbench.metrics"
PATH_VARIABLE = "LFBENCH_METRICS_PATH"
BUILTIN_PACKAGE = "lfbench.evaluate.metric_plugins"
_ID = re.compile(r"[a-z][a-z0-9_]*")  # a metric id (see module docstring); ``fullmatch`` it

__all__ = ["METRICS", "MetricContext", "MetricSpec", "MetricValue", "UnknownMetricError", "register_metric"]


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
                 display: str | None = None):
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

        def check(fn):
            if not callable(fn):
                raise ValueError(f"metric {name!r}: register_metric decorates a function fn(image, reference, context)")

        return self.decorator(name, check, lambda fn, source: MetricSpec(
            name, fn, higher_is_better, str(summary), None if tolerance is None else float(tolerance), display or name,
            source))


#: The registry of metrics (``METRICS.get("psnr")``, ``METRICS.names()``).
METRICS = MetricRegistry()


def register_metric(metric_id: str, *, higher_is_better: bool, summary: str, tolerance: float | None = None,
                    display: str | None = None):
    """Register ``fn(image, reference, context)`` as the metric ``metric_id`` (see module docstring)."""
    return METRICS.register(metric_id, higher_is_better=higher_is_better, summary=summary, tolerance=tolerance,
                            display=display)


def ordered_names() -> list[str]:
    """Metric ids in the order tables and results list them: the built-ins as registered, then the rest by name."""
    specs = METRICS.specs()
    builtin = [s.name for s in sorted((s for s in specs if s.source.startswith("builtin:")), key=_builtin_rank)]
    return builtin + sorted(s.name for s in specs if not s.source.startswith("builtin:"))


def _builtin_rank(spec: MetricSpec):
    return (_ORDER.index(spec.name) if spec.name in _ORDER else len(_ORDER), spec.name)


_ORDER = ["psnr", "ssim", "max_error", "flip"] + [f"{m}_{r}" for m in ("psnr", "ssim") for r in REGIONS]
