"""The estimators on analytic light fields: fractional-disparity planes, an occlusion edge, every view, subsampling.

The planes come from ``tests.conftest.plane_lightfield`` (exact Fourier
shifts of a band-limited texture, made independently of lfbench.estimate),
so a sign or scale error of an estimator cannot hide behind its own test
data.  The occlusion scene is :func:`lfbench.estimate.synthetic.two_planes`,
whose sign convention the first test checks against the planes.

Bounds: measured on this machine, then given a margin; the numbers are in
each test.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.ndimage as ndi

from lfbench.estimate import estimate_disparity, estimate_with_confidence
from lfbench.estimate.synthetic import two_planes
from tests.conftest import plane_lightfield

BUILTINS = ("flow", "plane_sweep")
BORDER = 12  # px: views shifted by up to 2 * 1.23 px and filter windows of radius 4 reach past the frame there
BADPIX = 0.07


def _inner(a: np.ndarray) -> np.ndarray:
    return a[..., BORDER:-BORDER, BORDER:-BORDER]


def test_two_planes_follows_the_convention_of_the_fourier_planes():
    """The synthetic scene's background is the conftest plane's texture law: view (i, j) = centre moved by -(o) d."""
    lf = two_planes(3, 64, d_near=1.0, d_far=-0.5)
    centre, right = lf.views[1, 1], lf.views[1, 2]
    # far background at d = -0.5 moves by +0.5 px to the right view; compare a background row
    row = 4
    shifted = np.interp(np.arange(64) - 0.5, np.arange(64), centre[row, :, 0])
    assert np.abs(shifted[8:-8] - right[row, 8:-8, 0]).max() < 0.02
    assert lf.centre_disparity[32, 32] == 1.0 and lf.centre_disparity[2, 2] == -0.5


@pytest.mark.parametrize("estimator", BUILTINS)
@pytest.mark.parametrize("grid", [5, 4, 3])
@pytest.mark.parametrize("d", [0.37, -1.23])
def test_a_plane_at_a_fractional_disparity(estimator, grid, d):
    """Measured (96^2 px; 4x4 has its centre above-left of the middle): the 99th percentile of |error| is
    0.006-0.021 px and the median error within 0.014 px of the truth; the bounds are 0.05 and 0.025."""
    lf = plane_lightfield(grid, grid, 96, 96, d=d)
    est = estimate_disparity(lf, estimator)
    assert est.dtype == np.float32 and est.shape == (96, 96)
    err = _inner(est) - d
    assert np.percentile(np.abs(err), 99) < 0.05
    assert abs(float(np.median(err))) < 0.025
    if d > 0:  # nearer than the focal plane comes out nearer, everywhere
        assert (_inner(est) > 0).all()


@pytest.mark.parametrize("estimator", BUILTINS)
def test_a_subsampled_grid_has_alpha_times_larger_disparity(estimator):
    lf = plane_lightfield(5, 5, 96, 96, d=0.3).subsample(2)  # views 0, 2, 4: one step spans two
    est = estimate_disparity(lf, estimator)
    assert np.median(_inner(est)) == pytest.approx(0.6, abs=0.02)


def _edge_bands(gt: np.ndarray, near: float, width: int = 5) -> tuple[np.ndarray, np.ndarray]:
    """Pixels within ``width`` px of the square's edge: all of them, and those on the background side."""
    fg = gt == near
    band = ndi.binary_dilation(fg, iterations=width) & ~ndi.binary_erosion(fg, iterations=width)
    inner = np.zeros_like(band)
    inner[BORDER:-BORDER, BORDER:-BORDER] = True
    return band & inner, band & inner & ~fg


@pytest.mark.parametrize("estimator, bound", [("flow", 0.05), ("plane_sweep", 0.02)])
@pytest.mark.parametrize("grid, near, far", [(5, 1.0, -0.5), (3, 2.0, 0.0), (5, 0.6, -1.4)])
def test_two_planes_with_an_occlusion_edge(estimator, bound, grid, near, far):
    """BadPix(0.07) measured (128^2 px): flow 0.021-0.029, plane_sweep 0.004-0.008, nearly all at the edge."""
    lf = two_planes(grid, 128, d_near=near, d_far=far)
    est = estimate_disparity(lf, estimator)
    assert np.mean(np.abs(_inner(est - lf.centre_disparity)) > BADPIX) < bound


@pytest.mark.parametrize("grid, near, far", [(5, 1.0, -0.5), (3, 2.0, -1.0)])
def test_occlusion_handling_helps_where_the_background_is_hidden(grid, near, far):
    """Background next to the square is hidden from the views on the square's side.

    Measured BadPix(0.07) on that side of the edge, with / without the
    half-grid selection: 0.013 / 0.055 (5x5) and 0.008 / 0.039 (3x3); the
    test asks for at most half.  Over the whole edge band the mean error
    drops too (0.034 / 0.057, 0.056 / 0.090).  (On the square's own side of
    the edge the selection costs a little: 0.025 / 0.013 and 0.027 / 0.016.)
    """
    lf = two_planes(grid, 128, d_near=near, d_far=far)
    gt = lf.centre_disparity
    band, hidden = _edge_bands(gt, near)
    err_on = np.abs(estimate_disparity(lf, "plane_sweep") - gt)
    err_off = np.abs(estimate_disparity(lf, "plane_sweep", occlusion=False) - gt)
    assert np.mean(err_on[hidden] > BADPIX) < 0.5 * np.mean(err_off[hidden] > BADPIX)
    assert err_on[band].mean() < err_off[band].mean()


@pytest.mark.parametrize("estimator, bound", [("flow", 0.07), ("plane_sweep", 0.02)])
def test_every_view_from_the_centre_estimate(estimator, bound):
    """views="all": the centre's map forward-warped; measured BadPix(0.07) over all views 0.041 / 0.005."""
    lf = two_planes(5, 128, d_near=1.0, d_far=-0.5)
    centre, c_centre = estimate_with_confidence(lf, estimator)
    every, conf = estimate_with_confidence(lf, estimator, views="all")
    assert every.shape == (5, 5, 128, 128) and every.dtype == np.float32 and np.isfinite(every).all()
    assert np.array_equal(every[2, 2], centre)
    assert np.mean(np.abs(_inner(every - lf.disparity)) > BADPIX) < bound
    assert conf.shape == every.shape and conf.min() >= 0 and conf.max() <= 1
    assert np.array_equal(conf[2, 2], c_centre)
    # disoccluded background left of the square in the leftmost views: filled, not seen by the centre
    # (a background point at view pixel p came from centre pixel p + o d = p + 1 px, where the square is)
    hole = (lf.disparity[2, 0] == -0.5) & (np.roll(lf.centre_disparity, -1, axis=1) == 1.0)
    seen = np.zeros_like(hole)
    seen[BORDER:-BORDER, BORDER:-BORDER] = ~ndi.binary_dilation(hole, iterations=3)[BORDER:-BORDER, BORDER:-BORDER]
    assert hole.sum() == 3 * 64  # a 3 px strip: 2 view steps times the planes' 1.5 px/view
    assert conf[2, 0][hole].mean() < 0.3 * conf[2, 0][seen].mean()  # measured: 0.027 and 0.015 vs 0.86 and 0.78
