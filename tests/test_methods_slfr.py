"""Tests of ``slfr`` / ``slfr_gt`` (selective light field refocusing, Wang et al. 2019) on synthetic light fields."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import lfbench
from lfbench_methods.slfr.bokeh import bokeh
from lfbench_methods.slfr.disparity import estimate_disparity
from lfbench_methods.slfr.resample import downsample2, upsample2, warp
from tests.conftest import plane_lightfield
from tests.test_methods_paper import two_planes

SLFR = ("slfr", "slfr_gt")


def refocus_quiet(lf, method, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", lfbench.FocusOutsideRangeWarning)
        return lfbench.refocus(lf, method, **kw)


def psnr(a, b, mask):
    return 10 * np.log10(1.0 / np.mean((np.asarray(a, np.float64)[mask] - np.asarray(b, np.float64)[mask]) ** 2))


# ------------------------------------------------------------ in focus: sharper than shift-and-sum
@pytest.mark.parametrize("method", SLFR)
@pytest.mark.parametrize("S,focus", [(3, 0.5), (3, 0.3), (5, 0.5)])
def test_sharper_than_sas_in_focus(method, S, focus):
    """A textured square in focus (d = d_F, rows/cols 24..72) over a textured background at d = -1.5.

    Reference, known exactly: an in-focus plane images to its own texture, which nothing occludes (the background
    is behind it), so inside the square the refocused image of any aperture is the centre view.  SAS reads the side
    views at fractional shifts (bilinear: a blur); SLFR's super-resolution fits every view.  Measured (96 px, the
    square less 6 px): SAS 51.9 / 54.7 dB, slfr 68.2 / 63.3 dB at d_F = 0.5 / 0.3 on 3x3.
    """
    lf = two_planes(S=S, H=96, d_near=focus, d_far=-1.5, lo=24, hi=72)
    inside = np.zeros((96, 96), bool)
    inside[30:66, 30:66] = True
    rho = 1.0
    sas = psnr(refocus_quiet(lf, "sas", focus=focus, aperture=rho), lf.centre, inside)
    got = psnr(refocus_quiet(lf, method, focus=focus, aperture=rho, grid="any"), lf.centre, inside)
    assert got > sas + 5.0


# ------------------------------------------------------------ constants, finiteness, grids
@pytest.mark.parametrize("method", SLFR)
def test_constant_field_refocuses_to_itself(method):
    S, H = 5, 64
    disp = np.where(np.random.default_rng(3).random((H, H)) < 0.3, 2.6, -3.1).astype(np.float32)
    colour = np.array([0.2, 0.5, 0.9], np.float32)
    lf = lfbench.LightField.from_arrays(np.broadcast_to(colour, (S, S, H, H, 3)).copy(), disparity=disp)
    for focus in (0.0, 1.3):
        out = refocus_quiet(lf, method, focus=focus, aperture=1.5, grid="any")
        assert np.abs(out / colour - 1).max() < 1e-5


@pytest.mark.parametrize("method", SLFR)
def test_random_light_field_gives_a_finite_image(method):
    rng = np.random.default_rng(0)
    lf = lfbench.LightField.from_arrays(rng.random((3, 3, 40, 52, 3)).astype(np.float32),
                                        disparity=rng.normal(size=(3, 3, 40, 52)).astype(np.float32))
    out = refocus_quiet(lf, method, focus=0.3, aperture=1.0)
    assert out.shape == (40, 52, 3) and np.isfinite(out).all()


@pytest.mark.parametrize("method", SLFR)
@pytest.mark.parametrize("grid,centre", [((2, 2), None), ((2, 5), None), ((3, 3), (0.0, 1.0))])
def test_no_3x3_around_the_refocus_view_is_not_implemented(method, grid, centre):
    S, T = grid
    lf = lfbench.LightField.from_arrays(np.full((S, T, 32, 32, 3), 0.5, np.float32),
                                        disparity=np.zeros((S, T, 32, 32), np.float32))
    with pytest.raises(NotImplementedError, match="3x3"):
        refocus_quiet(lf, method, focus=0.0, aperture=0.5, centre=centre)


def test_own_estimate_searches_the_range_the_views_give():
    """No disparity_range: the range of a coarse plane sweep of the 3x3 views (lfbench.ops.view_range), the
    same with or without the light field's ground truth, which slfr never reads; an explicit range replaces it."""
    from lfbench.ops.view_range import range_from_views

    lf = two_planes(S=3, H=48, d_near=0.5, d_far=-1.5, lo=12, hi=36)
    bare = lfbench.LightField.from_arrays(lf.views)
    lo, hi = range_from_views(lf.views, lf.view_offsets(), lf.centre_index)
    assert lo <= -1.5 and hi >= 0.5
    a = refocus_quiet(bare, "slfr", focus=0.5, aperture=1.0)
    assert np.array_equal(a, refocus_quiet(lf, "slfr", focus=0.5, aperture=1.0))
    assert np.array_equal(a, refocus_quiet(bare, "slfr", focus=0.5, aperture=1.0, disparity_range=(lo, hi)))
    assert not np.array_equal(a, refocus_quiet(bare, "slfr", focus=0.5, aperture=1.0, disparity_range=(-1.5, 0.5)))
    for bad in ((1.0, 0.0), (0.0,), ("a", 1.0), (0.0, float("inf"))):
        with pytest.raises(ValueError, match="d_min < d_max"):
            refocus_quiet(lf, "slfr", focus=0.5, aperture=1.0, disparity_range=bad)


# ------------------------------------------------------------ the steps
def test_own_estimate_finds_the_two_planes():
    """Local estimate + RGDP on the 3x3 views: nearly every pixel within one layer (0.105 px) of its plane."""
    lf = two_planes(S=3, H=96, d_near=0.5, d_far=-1.5, lo=24, hi=72)
    offsets = np.array([(a, b) for a in (-1, 0, 1) for b in (-1, 0, 1)], np.float64)
    D = estimate_disparity(lf.views.reshape(9, 96, 96, 3) * 255, offsets, np.linspace(-1.5, 0.5, 20))
    err = np.abs(D - lf.centre_disparity)
    assert np.mean(err <= 0.11) > 0.9


@pytest.mark.parametrize("rho,delta", [(1.0, 4.0), (2.0, 3.0), (1.5, -5.0)])
def test_bokeh_radius_is_the_coc_of_the_aperture(rho, delta):
    """A bright pixel at d - d_F = delta spreads over the disk of radius rho_A |delta| (Eq. 6), +-1 px."""
    H, k0 = 64, 32
    img = np.zeros((H, H, 3), np.float32)
    img[k0, k0] = 255.0
    out = bokeh(img, np.full((H, H), delta), 0.0, rho)[..., 0]
    r = np.hypot(*(np.mgrid[:H, :H] - k0))
    lit = out > 1e-3
    rho_c = rho * abs(delta)
    assert rho_c - 1 <= r[lit].max() <= rho_c + 1
    assert lit[r <= rho_c - 1].all()


def test_resampling_matches_matlab_conventions():
    """imresize(., 2) then imresize(., 1/2) keeps constants and ramps' means; ImWarp moves content by whole pixels."""
    ramp = np.add.outer(np.arange(16.0), 2 * np.arange(12.0)).astype(np.float32)
    up = upsample2(ramp)
    assert up.shape == (32, 24)
    # output pixel 2n + 1/2 of the 2x grid is centred on input n: away from the border a ramp is exact
    assert np.allclose(up[4:-4:2, 4:-4:2], ramp[2:-2, 2:-2] - 0.25 - 0.5, atol=1e-4)
    assert np.allclose(downsample2(up)[3:-3, 3:-3], ramp[3:-3, 3:-3], atol=1e-3)
    assert np.allclose(upsample2(np.full((5, 7, 3), 3.0)), 3.0, rtol=1e-6)
    assert np.array_equal(warp(ramp, 2, -1)[:10, 1:], ramp[2:12, :-1])


@pytest.mark.parametrize("method", SLFR)
def test_runs_only_on_a_3x3_grid_by_default_as_in_the_paper(method):
    """Alain & Smolic ran SLFR at the maximum subsampling only (a 3x3 grid): elsewhere its cell is "x"."""
    lf = plane_lightfield(5, 5, 24, 24, d=0.3)
    with pytest.raises(NotImplementedError, match="3x3 grid"):
        refocus_quiet(lf, method, focus=0.3, aperture=1.0)
    assert np.isfinite(refocus_quiet(lf.subsample(2), method, focus=0.6, aperture=0.5, disparity_range=(0.0, 1.0))
                       if method == "slfr" else refocus_quiet(lf.subsample(2), method, focus=0.6, aperture=0.5)).all()
