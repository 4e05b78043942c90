"""Shift-and-sum: view selection, shapes, exactness on planes, border policy."""

from __future__ import annotations

import numpy as np
import pytest

import lfbench
from tests.conftest import plane_lightfield


def test_sas_is_the_mean_of_the_views_inside_the_aperture():
    rng = np.random.default_rng(1)
    views = rng.random((5, 5, 12, 12, 3), dtype=np.float32)
    lf = lfbench.LightField.from_arrays(views)
    img = lfbench.refocus(lf, "sas", focus=0.0, aperture=1.0)  # no shift: the 5 views of the plus sign
    want = views[[2, 1, 3, 2, 2], [2, 2, 2, 1, 3]].mean(axis=0)
    assert np.allclose(img, want, atol=1e-6)
    sq = lfbench.refocus(lf, "sas", focus=0.0, aperture=1.0, aperture_shape="square")  # the 3x3 block
    assert np.allclose(sq, views[1:4, 1:4].mean(axis=(0, 1)), atol=1e-6)


@pytest.mark.parametrize("interpolation", ["nearest", "bilinear", "bicubic", "fourier"])
def test_sas_plane_integer_disparity_exact(interpolation):
    lf = plane_lightfield(3, 3, 32, 32, d=3.0)
    img = lfbench.refocus(lf, "sas", focus=3.0, aperture=1.0, interpolation=interpolation)
    assert np.abs(img[4:-4, 4:-4] - lf.centre[4:-4, 4:-4]).max() < 1e-5


def test_sas_fourier_exact_for_fractional_plane():
    lf = plane_lightfield(3, 3, 48, 48, d=1.5)
    f = lfbench.refocus(lf, "sas", focus=1.5, aperture=1.0, interpolation="fourier")
    b = lfbench.refocus(lf, "sas", focus=1.5, aperture=1.0, interpolation="bilinear")
    c = slice(6, -6)
    err_f = np.abs(f[c, c] - lf.centre[c, c]).max()
    err_b = np.abs(b[c, c] - lf.centre[c, c]).max()
    # Measured: 1.3e-3 (Fourier; not 0 because the padding of a non-periodic crop
    # leaks in) vs 8.4e-3 (bilinear's half-pixel smoothing).
    assert err_f < err_b / 4
    assert err_b > 2e-3


def test_sas_border_policy():
    lf = lfbench.LightField.from_arrays(np.ones((3, 3, 16, 16, 3), np.float32))
    edge = lfbench.refocus(lf, "sas", focus=2.0, aperture=1.0, border="edge")
    zero = lfbench.refocus(lf, "sas", focus=2.0, aperture=1.0, border="zero")
    assert np.allclose(edge, 1.0)  # no dark frame
    assert zero[0, 8, 0] == pytest.approx(4 / 5)  # one of the five views shifted its zeros in
    assert np.allclose(zero[4:-4, 4:-4], 1.0)
