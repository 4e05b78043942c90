"""Both estimators on a real stereo pair with ground truth: Middlebury 2014 "Motorcycle" (scikit-image's copy).

``skimage.data.stereo_motorcycle()`` returns the left and right views
(8-bit sRGB, 741x500, a quarter of Middlebury's full resolution) and the
left view's disparity in px (positive; NaN/inf where unknown): the right view
sees a left-view point at ``x - disp``.  As a 1x2 light field with the left
view in column 0, the left view is the centre view (``centre_index`` of a
1x2 grid is (0, 0)) and the right view sits at offset (0, +1); by the README's
convention a point at ``l0`` appears in it at ``l0 - d``, so ``d = disp``
(positive: everything is nearer than the focal plane at infinity).

The pair is downsampled by 4 more (185x125, disparities 1.9-15 px) for
speed; the ground truth is area-averaged and divided by 4, and kept only
where every pixel it averages is known.  The same pair transposed is a 2x1
light field (the vertical axis: the flow's y component, the half-grids
above and below).

Measured (median abs error px / BadPix at 1 px, over the 73 % of pixels
with ground truth): flow 0.150 / 0.118 (transposed 0.147 / 0.117),
plane_sweep 0.126 / 0.102 (the same transposed).  The bounds, 0.25 and 0.16,
leave about 40 % margin; a map of the scene's median disparity scores
3.0 / 0.85 and a sign error 20 / 1.0.
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest

import lfbench
from lfbench.core.imaging import srgb_decode
from lfbench.estimate import estimate_disparity

FACTOR = 4
MEDIAN_BOUND = 0.25  # px
BADPIX_1PX_BOUND = 0.16


@pytest.fixture(scope="module")
def motorcycle():
    data = pytest.importorskip("skimage.data")
    try:
        left, right, disp = data.stereo_motorcycle()
    except Exception as e:  # the data set is fetched on first use by some scikit-image installs
        pytest.skip(f"Middlebury motorcycle pair unavailable: {e}")
    size = (round(left.shape[1] / FACTOR), round(left.shape[0] / FACTOR))
    views = [srgb_decode(cv2.resize(v, size, interpolation=cv2.INTER_AREA) / 255.0) for v in (left, right)]
    known = np.isfinite(disp)
    coverage = cv2.resize(known.astype(np.float32), size, interpolation=cv2.INTER_AREA)
    gt = cv2.resize(np.where(known, disp, 0).astype(np.float32), size, interpolation=cv2.INTER_AREA) / FACTOR
    gt = np.where(coverage > 0.999, gt / np.maximum(coverage, 1e-6), np.nan)
    return np.stack(views).astype(np.float32), gt


def _scores(est: np.ndarray, gt: np.ndarray) -> tuple[float, float]:
    valid = np.isfinite(gt)
    err = np.abs(est - gt)[valid]
    return float(np.median(err)), float(np.mean(err > 1.0))


@pytest.mark.parametrize("estimator", ["flow", "plane_sweep"])
def test_middlebury_pair_as_a_1x2_light_field(motorcycle, estimator):
    views, gt = motorcycle
    lf = lfbench.LightField.from_arrays(views[None])  # (1, 2, H, W, 3): left view in column 0
    assert lf.centre_index == (0, 0)
    med, bad = _scores(estimate_disparity(lf, estimator), gt)
    assert med < MEDIAN_BOUND and bad < BADPIX_1PX_BOUND, (med, bad)


@pytest.mark.parametrize("estimator", ["flow", "plane_sweep"])
def test_middlebury_pair_transposed_as_a_2x1_light_field(motorcycle, estimator):
    views, gt = motorcycle
    lf = lfbench.LightField.from_arrays(np.ascontiguousarray(views.transpose(0, 2, 1, 3))[:, None])  # top: left^T
    med, bad = _scores(estimate_disparity(lf, estimator), gt.T)
    assert med < MEDIAN_BOUND and bad < BADPIX_1PX_BOUND, (med, bad)


def test_the_bounds_reject_a_constant_map_and_a_sign_error(motorcycle):
    """The bounds discriminate: what a useless or sign-flipped estimator scores fails them."""
    views, gt = motorcycle
    constant = np.full(gt.shape, np.nanmedian(gt), np.float32)
    med, bad = _scores(constant, gt)
    assert med > MEDIAN_BOUND and bad > BADPIX_1PX_BOUND
    lf = lfbench.LightField.from_arrays(views[None])
    med, bad = _scores(-estimate_disparity(lf, "flow"), gt)
    assert med > MEDIAN_BOUND and bad > BADPIX_1PX_BOUND
