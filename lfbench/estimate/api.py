"""``estimate_disparity`` / ``estimate_with_confidence``: disparity from a light field's views.

Contract of every result, whatever the estimator:

* px per view step of the light field *given* (a grid subsampled by
  ``alpha_s`` has ``alpha_s``-times larger disparities: the estimator sees
  only what it is given), ``d > 0`` nearer than the focal plane (README
  "Conventions");
* float32, finite everywhere; ``(H, W)`` for the centre view
  (``views="centre"``) or ``(S, T, H, W)`` (``views="all"``).

Inputs are checked before any work: a LightField with at least two views
along some axis and views of at least ``MIN_SIZE`` px, finite views (a NaN
or Inf is refused with a ValueError naming the view; the LightField
constructor refuses them too, this catches views written afterwards), the
estimator's name and its parameters (each numeric one bounded in its
dataclass).  A centre view with little texture gives a
:class:`EstimateWarning`: the estimate there is interpolation, not
measurement.

``views="all"`` forward-warps the centre estimate into every view with a
z-buffer (:func:`lfbench.ops.forward_warp.warp_disparity`: the nearest
surface wins, disocclusions take the farther neighbour), rather than
estimating per view: one estimate, consistent across views, at the cost of
one warp per view.  A view's confidence is the centre's
at the pixel it came from, and 0 where the warp filled a hole.
"""

from __future__ import annotations

import warnings

import numpy as np

from lfbench.core.lightfield import LightField
from lfbench.core.validate import choice
from lfbench.estimate._images import encoded_luma, textured_fraction
from lfbench.estimate.registry import DEFAULT_ESTIMATOR, ESTIMATORS, EstimateResult, EstimateWarning, EstimatorSpec
from lfbench.ops.forward_warp import warp_disparity

VIEWS = ("centre", "all")
MIN_SIZE = 16  # px per side: the smallest view a DIS patch pyramid and a guided-filter window fit in
MIN_TEXTURED = 0.5  # below this textured fraction of the centre view, warn
_HOLE_TOLERANCE = 0.5  # px per view step: a warped value this far from the centre's at its source is a hole fill


def estimate_disparity(lf: LightField, estimator: str | None = None, *, views: str = "centre", **params) -> np.ndarray:
    """The disparity of ``lf`` estimated by ``estimator`` (default ``flow``) with its ``params``.

    Parameters
    ----------
    lf : LightField
    estimator : str or None
        A name in :data:`lfbench.estimate.ESTIMATORS`; None is ``flow``.
    views : {"centre", "all"}
        The centre view's ``(H, W)`` map, or every view's ``(S, T, H, W)``.
    **params
        The estimator's parameters (``lfbench estimators`` lists them).

    Returns
    -------
    numpy.ndarray
        float32, finite, px per view step of ``lf``, ``d > 0`` nearer.
    """
    return estimate_with_confidence(lf, estimator, views=views, **params)[0]


def estimate_with_confidence(
    lf: LightField, estimator: str | None = None, *, views: str = "centre", **params
) -> tuple[np.ndarray, np.ndarray | None]:
    """``(disparity, confidence)`` as :func:`estimate_disparity`; confidence in [0, 1] of the same shape, or None."""
    spec, p = _prepare(lf, estimator, views, params)
    result = _run(spec, lf, p)
    if views == "centre":
        return result.disparity, result.confidence
    return _all_views(lf, result)


def _prepare(lf, estimator, views: str, params: dict) -> tuple[EstimatorSpec, object]:
    """Every check that comes before the work; returns the spec and its parameter dataclass."""
    if not isinstance(lf, LightField):
        raise TypeError(f"lf must be a LightField, got {type(lf).__name__}")
    choice("views", views, VIEWS)
    spec = ESTIMATORS.get(DEFAULT_ESTIMATOR if estimator is None else estimator)
    p = spec.make_params(**params)
    _check_grid(lf)
    _check_finite(lf)
    _warn_if_textureless(lf)
    return spec, p


def _check_grid(lf: LightField) -> None:
    S, T = lf.grid_shape
    H, W = lf.image_shape
    if S < 2 and T < 2:
        raise ValueError(f"disparity estimation needs at least 2 views along some axis, got a {S}x{T} grid")
    if min(H, W) < MIN_SIZE:
        raise ValueError(f"disparity estimation needs views of at least {MIN_SIZE}x{MIN_SIZE} px, got {H}x{W}")


def _check_finite(lf: LightField) -> None:
    S, T = lf.grid_shape
    where = [(i, j) for i in range(S) for j in range(T) if not np.isfinite(lf.views[i, j]).all()]
    if where:
        raise ValueError(f"views {where} contain NaN or Inf values; disparity estimation needs finite views")


def _warn_if_textureless(lf: LightField) -> None:
    frac = textured_fraction(encoded_luma(lf.centre))
    if frac < MIN_TEXTURED:
        warnings.warn(
            f"only {frac:.0%} of the centre view has texture; the disparity estimate elsewhere is "
            "interpolated, not measured",
            EstimateWarning,
            stacklevel=4,
        )


def _run(spec: EstimatorSpec, lf: LightField, p) -> EstimateResult:
    """Call the estimator on a read-only light field; check and normalise what it returns."""
    out = spec.fn(lf.read_only(), p)
    result = out if isinstance(out, EstimateResult) else EstimateResult(out)
    shape = lf.image_shape
    d = np.asarray(result.disparity, dtype=np.float32)
    if d.shape != shape or not np.isfinite(d).all():
        bad = "shape " + str(d.shape) if d.shape != shape else f"{int((~np.isfinite(d)).sum())} non-finite values"
        raise RuntimeError(f"estimator {spec.name!r} ({spec.source}) returned {bad}; expected a finite {shape} map")
    c = result.confidence
    if c is not None:
        c = np.asarray(c, dtype=np.float32)
        if c.shape != shape or not np.isfinite(c).all():
            raise RuntimeError(f"estimator {spec.name!r} ({spec.source}) returned a confidence that is not a finite {shape} map")
        c = np.clip(c, 0.0, 1.0)
    return EstimateResult(d, c)


def _all_views(lf: LightField, result: EstimateResult) -> tuple[np.ndarray, np.ndarray | None]:
    """Every view's map: the centre's forward-warped with a z-buffer (module docstring)."""
    S, T = lf.grid_shape
    H, W = lf.image_shape
    offsets = lf.view_offsets()
    D = np.empty((S, T, H, W), np.float32)
    C = None if result.confidence is None else np.empty((S, T, H, W), np.float32)
    for i in range(S):
        for j in range(T):
            D[i, j] = warp_disparity(result.disparity, offsets[i, j], (0, 0))
            if C is not None:
                C[i, j] = _warped_confidence(result, D[i, j], offsets[i, j])
    return D, C


def _warped_confidence(result: EstimateResult, d_view: np.ndarray, offset: np.ndarray) -> np.ndarray:
    """The centre's confidence at the pixel ``p + o d`` each view pixel ``p`` came from; 0 on hole fills."""
    H, W = d_view.shape
    ky = np.rint(np.arange(H)[:, None] + offset[0] * d_view).astype(np.int64)
    kx = np.rint(np.arange(W)[None, :] + offset[1] * d_view).astype(np.int64)
    inside = (ky >= 0) & (ky < H) & (kx >= 0) & (kx < W)
    ky, kx = np.clip(ky, 0, H - 1), np.clip(kx, 0, W - 1)
    same = np.abs(result.disparity[ky, kx] - d_view) <= _HOLE_TOLERANCE
    return np.where(inside & same, result.confidence[ky, kx], 0.0).astype(np.float32)
