"""The estimator registry: disparity estimators as named plugins.

The paper (Alain & Smolic 2021) reports every disparity-based method twice:
with ground-truth disparity ("- GT") and with disparity estimated from the
input light field (its ref. [5]).  Estimators are plugins, so that the
runner, the CLI and third parties look them up by name, like the methods of
:mod:`lfbench.refocusing.registry`: a duplicate name is an error, a name
with a space or a ``/`` is refused, an unknown name says "did you mean", and
so does an unknown parameter.

Where estimators come from, loaded once on first use
(:class:`lfbench.core.plugins.PluginRegistry`):

1. the modules of ``lfbench.estimate.estimators`` (``flow``, ``plane_sweep``);
2. third-party packages through the entry-point group ``lfbench.estimators``
   (``[project.entry-points."lfbench.estimators"] name = "module"``);
3. ``*.py`` files in the folders listed in ``LFBENCH_ESTIMATORS_PATH``.

An estimator is a function ``fn(lf, params) -> EstimateResult`` (or a bare
``(H, W)`` array): the disparity of the centre view ``lf.centre_index``, in
px per view step of the light field it is given, ``d > 0`` nearer than the
focal plane (README "Conventions").  It receives a read-only light field
whose views :func:`lfbench.estimate.estimate_disparity` has already checked
(finite, at least two views along some axis, at least ``MIN_SIZE`` px).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from lfbench.core.plugins import (HasParams, NoParams, ParameterError, PluginKind, PluginNameError, PluginRegistry,
                                  UnknownNameError, plugin_summary)

ENTRY_POINT_GROUP = "lfbench.estimators"
PATH_VARIABLE = "LFBENCH_ESTIMATORS_PATH"
BUILTIN_PACKAGE = "lfbench.estimate.estimators"
DEFAULT_ESTIMATOR = "flow"

__all__ = [
    "DEFAULT_ESTIMATOR",
    "ESTIMATORS",
    "EstimateResult",
    "EstimateWarning",
    "EstimatorSpec",
    "NoParams",
    "ParameterError",
    "PluginNameError",
    "UnknownEstimatorError",
    "ViewsNeeded",
    "register_estimator",
]


class EstimateWarning(UserWarning):
    """An estimate that is finite but unreliable (little texture, a candidate range that misses the scene)."""


class UnknownEstimatorError(UnknownNameError):
    """No estimator of that name is registered (a KeyError and a ValueError)."""


class ViewsNeeded(str, enum.Enum):
    """Which views an estimator reads (what ``lfbench estimators`` prints as its needs)."""

    CROSS = "cross"  # the centre row and column (the flow of Chen et al. 2017)
    ALL = "all"  # every view of the grid


@dataclass(frozen=True)
class EstimateResult:
    """The centre view's disparity ``(H, W)`` and, where the estimator has one, its confidence in [0, 1]."""

    disparity: np.ndarray
    confidence: np.ndarray | None = None


@dataclass(frozen=True)
class EstimatorSpec(HasParams):
    """A registered estimator."""

    kind = "estimator"  # class attribute (no annotation): not a field

    name: str
    fn: Callable[[Any, Any], Any]
    params: type  # a dataclass; its defaults are the estimator's defaults, its __post_init__ the bounds
    needs_views: ViewsNeeded
    summary: str
    source: str  # "builtin:<module>", an entry point or a file


class EstimatorRegistry(PluginRegistry):
    """Named disparity estimators."""

    plugins = PluginKind("estimator", BUILTIN_PACKAGE, ENTRY_POINT_GROUP, PATH_VARIABLE, UnknownEstimatorError)

    def register(self, name: str, *, params: type = NoParams, needs_views: ViewsNeeded | str = ViewsNeeded.ALL,
                 summary: str | None = None) -> Callable:
        """Decorator registering ``fn(lf, params)`` under ``name``
        (a name as :data:`lfbench.core.plugins.NAME_PATTERN` says)."""
        self.check_registration(name, params)
        needs_views = ViewsNeeded(needs_views)

        def check(fn):
            if not callable(fn):
                raise TypeError(f"estimator {name!r} must be a function fn(lf, params), got {fn!r}")

        return self.decorator(name, check, lambda fn, source: EstimatorSpec(
            name, fn, params, needs_views, plugin_summary(summary, fn), source))


ESTIMATORS = EstimatorRegistry()
register_estimator = ESTIMATORS.register
