"""Inputs the estimators must refuse or warn about - and never answer with a NaN map."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import lfbench
from lfbench.estimate import ESTIMATORS, EstimateWarning, estimate_disparity, estimate_with_confidence
from tests.conftest import plane_lightfield

BUILTINS = ("flow", "plane_sweep")


def _finite_map(d, shape):
    assert d.dtype == np.float32 and d.shape == shape and np.isfinite(d).all()


@pytest.mark.parametrize("estimator", BUILTINS)
def test_textureless_views_warn_and_stay_finite(estimator):
    views = np.full((3, 3, 48, 48, 3), 0.3, np.float32)
    lf = lfbench.LightField.from_arrays(views)
    with pytest.warns(EstimateWarning, match="texture"):
        d, c = estimate_with_confidence(lf, estimator)
    _finite_map(d, (48, 48))
    if c is not None:
        assert np.isfinite(c).all() and c.min() >= 0 and c.max() <= 1


@pytest.mark.parametrize("estimator", BUILTINS)
def test_nan_in_a_view_is_refused_naming_the_view(estimator):
    lf = plane_lightfield(3, 3, 32, 32, d=0.5)
    lf.views[1, 2, 5, 7, 0] = np.nan  # written after construction, which refuses NaN itself
    lf.views[2, 0, 0, 0, 1] = np.inf
    with pytest.raises(ValueError, match=r"views \[\(1, 2\), \(2, 0\)\] contain NaN or Inf"):
        estimate_disparity(lf, estimator)


def test_a_range_that_excludes_the_truth_warns_and_stays_finite():
    lf = plane_lightfield(3, 3, 48, 48, d=0.37)
    with pytest.warns(EstimateWarning, match=r"end of the candidate range \(1, 2\)"):
        d = estimate_disparity(lf, "plane_sweep", d_range=(1.0, 2.0))
    _finite_map(d, (48, 48))
    assert np.median(d) == pytest.approx(1.0, abs=0.05)  # pinned at the nearest candidate, not extrapolated


def test_a_range_that_holds_the_truth_does_not_warn():
    lf = plane_lightfield(3, 3, 48, 48, d=0.37)
    with warnings.catch_warnings():
        warnings.simplefilter("error", EstimateWarning)
        d = estimate_disparity(lf, "plane_sweep", d_range=(-1.0, 2.0))
    assert np.median(d[8:-8, 8:-8]) == pytest.approx(0.37, abs=0.02)


@pytest.mark.parametrize("d_range, match", [
    ((1.0, 1.0), "ordered"),
    ((2.0, -1.0), "ordered"),
    ((0.0, np.inf), "two finite numbers"),
    ((np.nan, 1.0), "two finite numbers"),
    ((True, 2.0), "two finite numbers"),
    ((0, 1, 2), "pair"),
    ("0,1", "pair"),
    ((-1e4, 1e4), "more than the image size"),
    ((-30.0, 30.0), "narrow d_range or raise step_px"),
])
def test_bad_candidate_ranges_are_refused(d_range, match):
    lf = plane_lightfield(3, 3, 32, 32, d=0.5)
    with pytest.raises(ValueError, match=match):
        estimate_disparity(lf, "plane_sweep", d_range=d_range, step_px=0.05)


@pytest.mark.parametrize("estimator, params, name", [
    ("flow", {"patch_size": 10_000}, "patch_size"),
    ("flow", {"patch_stride": 8, "patch_size": 8}, "patch_stride"),
    ("flow", {"levels": 1}, "levels"),
    ("flow", {"eps": 0.0}, "eps"),
    ("flow", {"radius": -1}, "radius"),
    ("flow", {"descent_iterations": 10**9}, "descent_iterations"),
    ("plane_sweep", {"step_px": 1e-6}, "step_px"),
    ("plane_sweep", {"radius": 1000}, "radius"),
    ("plane_sweep", {"eps": float("nan")}, "eps"),
    ("plane_sweep", {"occlusion": "no"}, "occlusion"),
])
def test_parameters_are_bounded(estimator, params, name):
    lf = plane_lightfield(3, 3, 32, 32, d=0.5)
    with pytest.raises(ValueError, match=name):
        estimate_disparity(lf, estimator, **params)


@pytest.mark.parametrize("estimator", BUILTINS)
def test_a_1xn_and_an_nx1_grid_use_the_axis_they_have(estimator):
    row = plane_lightfield(1, 5, 64, 64, d=0.6)
    col = plane_lightfield(5, 1, 64, 64, d=-0.8)
    d_row = estimate_disparity(row, estimator)
    d_col = estimate_disparity(col, estimator)
    _finite_map(d_row, (64, 64))
    assert np.median(d_row[8:-8, 8:-8]) == pytest.approx(0.6, abs=0.03)
    assert np.median(d_col[8:-8, 8:-8]) == pytest.approx(-0.8, abs=0.03)


def test_a_single_view_or_tiny_views_are_refused():
    with pytest.raises(ValueError, match="at least 2 views along some axis, got a 1x1 grid"):
        estimate_disparity(plane_lightfield(1, 1, 32, 32, d=0.0))
    with pytest.raises(ValueError, match="at least 16x16 px, got 8x32"):
        estimate_disparity(lfbench.LightField.from_arrays(np.zeros((3, 3, 8, 32, 3), np.float32)))


def test_other_bad_arguments():
    lf = plane_lightfield(3, 3, 32, 32, d=0.5)
    with pytest.raises(ValueError, match="views must be one of"):
        estimate_disparity(lf, views="every")
    with pytest.raises(TypeError, match="LightField"):
        estimate_disparity(lf.views)


def test_an_estimator_that_returns_nan_is_an_error_naming_it():
    lf = plane_lightfield(3, 3, 32, 32, d=0.5)

    @ESTIMATORS.register("nan_test")
    def nan_test(lf, p):
        return np.full(lf.image_shape, np.nan)

    try:
        with pytest.raises(RuntimeError, match="estimator 'nan_test'.*non-finite"):
            estimate_disparity(lf, "nan_test")
    finally:
        ESTIMATORS.unregister("nan_test")


def test_an_estimator_gets_read_only_views():
    lf = plane_lightfield(3, 3, 32, 32, d=0.5)

    @ESTIMATORS.register("writes_test")
    def writes_test(lf, p):
        lf.views[0, 0] = 0
        return np.zeros(lf.image_shape)

    try:
        with pytest.raises(ValueError, match="read-only"):
            estimate_disparity(lf, "writes_test")
    finally:
        ESTIMATORS.unregister("writes_test")
