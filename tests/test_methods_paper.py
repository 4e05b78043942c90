"""Analytic tests of ``spatio_angular_paper`` / ``spatio_angular_paper_ms``: the filter as printed (Eq. 9-12, Algorithm 1)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import lfbench
from lfbench_methods.spatio_angular.paper import loop_bins, paper_level
from tests.conftest import plane_lightfield

PAPER = ("spatio_angular_paper", "spatio_angular_paper_ms")


def refocus_quiet(lf, method, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", lfbench.FocusOutsideRangeWarning)
        return lfbench.refocus(lf, method, **kw)


def psnr(a, b, margin=8):
    s = slice(margin, -margin)
    return 10 * np.log10(1.0 / np.mean((np.asarray(a, np.float64)[s, s] - np.asarray(b, np.float64)[s, s]) ** 2))


def point_lightfield(S, H=96, k0=48, value=1.0):
    """A black plane at d = 0 with one bright pixel at (k0, k0): identical views, so d_F = -Delta puts it at Delta."""
    v = np.zeros((S, S, H, H, 3), np.float32)
    v[:, :, k0, k0] = value
    return lfbench.LightField.from_arrays(v, disparity=np.zeros((S, S, H, H), np.float32))


def two_planes(S=9, H=96, d_near=0.8, d_far=-0.6, lo=28, hi=68, seed=0):
    """A near textured square (rows/cols lo..hi of the centre view) over a far textured plane, both exact shifts."""
    near = plane_lightfield(S, S, H, H, d_near, seed=seed).views
    far = plane_lightfield(S, S, H, H, d_far, seed=seed + 1).views
    c = (S - 1) // 2
    yy, xx = np.mgrid[:H, :H].astype(np.float64)

    def cov(t, a, b):
        return np.clip(np.minimum(t + 0.5 - a, b - (t - 0.5)), 0, 1)

    views = np.empty_like(near)
    disp = np.empty((S, S, H, H), np.float32)
    for i in range(S):
        for j in range(S):
            m = cov(yy + (i - c) * d_near, lo, hi) * cov(xx + (j - c) * d_near, lo, hi)
            views[i, j] = near[i, j] * m[..., None] + far[i, j] * (1 - m[..., None])
            disp[i, j] = np.where(m >= 0.5, d_near, d_far)
    return lfbench.LightField.from_arrays(views, disparity=disp)


# ------------------------------------------------------------ point-source bokeh
# Loop values of DISPBLUR are 1/(2 rho_A) + n: 0.125 + n at rho_A = 4, 0.5 + n at rho_A = 1.
@pytest.mark.parametrize("S,rho,delta", [(9, 4.0, 2.125), (9, 4.0, -2.125), (9, 4.0, 3.125), (9, 4.0, -3.125),
                                         (3, 1.0, 3.5), (3, 1.0, -3.5), (3, 1.0, 4.5), (3, 1.0, -4.5)],
                         ids=lambda v: str(v))
def test_point_source_disc_radius_and_energy(S, rho, delta):
    """Behind (Delta < 0) and in front: a filled disc of radius rho_A |Delta| (+-1 px) holding the point's energy (2 %)."""
    lf = point_lightfield(S)
    img = refocus_quiet(lf, "spatio_angular_paper", focus=-delta, aperture=rho)[..., 0]
    rho_c = rho * abs(delta)  # Eq. 6
    r = np.hypot(*(np.mgrid[:96, :96] - 48))
    lit = img > 1e-6 * img.max()
    assert abs(img.sum() - 1.0) < 0.02
    assert rho_c - 1 <= r[lit].max() <= rho_c + 1
    assert lit[r <= rho_c - 1].all()  # the windows leave no gap between the copies


@pytest.mark.parametrize("S,rho,delta", [(9, 4.0, 3.125), (9, 4.0, -3.125), (3, 1.0, 4.5), (3, 1.0, -4.5)])
def test_point_source_multiscale_energy_and_extent(S, rho, delta):
    """Multi-scale: energy kept (2 %); the disc is smeared by the level's 2^l px (box pyramid + linear upsampling)."""
    lf = point_lightfield(S)
    img = refocus_quiet(lf, "spatio_angular_paper_ms", focus=-delta, aperture=rho)[..., 0]
    rho_c, step = rho * abs(delta), 2 ** paper_level(delta)
    r = np.hypot(*(np.mgrid[:96, :96] - 48))
    lit = img > 1e-6 * img.max()
    assert step > 1  # the case is at a coarse level
    assert abs(img.sum() - 1.0) < 0.02
    assert rho_c - 1 <= r[lit].max() <= rho_c + 2 * step + 1
    assert lit[r <= rho_c - 1].all()


@pytest.mark.parametrize("S,rho,delta", [(3, 1.0, 1.4), (3, 1.0, -1.4), (9, 4.0, 1.1), (9, 4.0, -0.6)])
def test_first_loop_step_is_shift_and_sum(S, rho, delta):
    """The printed unit step: the first bin (|Delta| < 1/(2 rho_A) + 1) has loop value 1/(2 rho_A), a window of one
    pixel, so its copies stay apart exactly as in SAS; the improved filter (bins of 1/rho_A) fills the disc."""
    lf = point_lightfield(S)
    paper = refocus_quiet(lf, "spatio_angular_paper", focus=-delta, aperture=rho)
    sas = refocus_quiet(lf, "sas", focus=-delta, aperture=rho)
    improved = refocus_quiet(lf, "spatio_angular", focus=-delta, aperture=rho)
    assert np.abs(paper - sas).max() < 1e-6
    assert (improved[..., 0] > 1e-6).sum() > (sas[..., 0] > 1e-6).sum()


def test_foreground_blur_is_opaque_with_binary_alpha():
    """Eq. 12 with alpha_f = I_f^d > 0: wherever any of a foreground's blur lands it hides the in-focus background.

    A red point at Delta = 2.25 (foreground, rho_A = 2) on a green background in focus at d_F = 0.  The views are
    all the centre view, so Eq. 9 moves nothing and every view's (unmoved) alpha_d reads the point: this isolates the
    compositing from the mask placement.  (With consistent views the printed, unmoved mask reads the background in
    the side views, and a foreground point keeps only the centre view's share of its light.)  Each view's window then
    lies on the point itself: the blur covers |u| <= floor(2.25) = 2 px around it.  Binary: all of it is the point's
    colour; coverage: the background shows through the point's faint blur (I_f^d << 1).
    """
    S, H, k0 = 5, 64, 32
    img = np.zeros((H, H, 3), np.float32)
    img[..., 1] = 1.0
    img[k0, k0] = (1.0, 0.0, 0.0)
    disp = np.zeros((H, H), np.float32)
    disp[k0, k0] = 2.25
    lf = lfbench.LightField.from_arrays(np.broadcast_to(img, (S, S, H, H, 3)).copy(), disparity=disp)
    yy, xx = np.mgrid[:H, :H]
    blur = np.maximum(abs(yy - k0), abs(xx - k0)) <= 2
    binary = refocus_quiet(lf, "spatio_angular_paper", focus=0.0, aperture=2.0)
    coverage = refocus_quiet(lf, "spatio_angular_paper", focus=0.0, aperture=2.0, foreground_alpha="coverage")
    assert np.allclose(binary[blur], (1.0, 0.0, 0.0), atol=1e-5)  # opaque: no green anywhere in the blur
    ring = blur.copy()
    ring[k0, k0] = False  # (the point's own pixel has no background behind it in the centre view)
    assert coverage[ring][:, 1].min() > 0.5  # the background shows through
    assert np.array_equal(binary[~blur], img[~blur]) and np.array_equal(coverage[~blur], img[~blur])


# ------------------------------------------------------------ in focus, constants, the printed "+ 1"
@pytest.mark.parametrize("method", PAPER)
def test_in_focus_plane_is_the_centre_view(method):
    lf = plane_lightfield(5, 5, 48, 48, d=0.7)
    out = refocus_quiet(lf, method, focus=0.7, aperture=2.0)
    assert np.array_equal(out, lf.centre)


@pytest.mark.parametrize("method", PAPER)
def test_in_focus_background_away_from_the_foreground_is_unchanged(method):
    """Focus on the far plane: its pixels beyond the near square's blur (rho_C = 2 * 1.4 = 2.8 px, +2) are the centre's."""
    lf = two_planes(S=5, H=96, d_near=0.8, d_far=-0.6)
    out = refocus_quiet(lf, method, focus=-0.6, aperture=2.0)
    far = np.ones((96, 96), bool)
    far[28 - 6 : 68 + 6, 28 - 6 : 68 + 6] = False
    assert np.array_equal(out[far], lf.centre[far])


@pytest.mark.parametrize("method", PAPER)
@pytest.mark.parametrize("foreground_alpha", ["binary", "coverage"])
def test_constant_field_refocuses_to_itself(method, foreground_alpha):
    S, H = 5, 64
    rng = np.random.default_rng(3)
    disp = np.where(rng.random((H, H)) < 0.3, 2.6, -3.1).astype(np.float32)  # depth edges everywhere
    disp[:, :20] = np.linspace(-5, 5, 20, dtype=np.float32)[None, :]
    colour = np.array([0.2, 0.5, 0.9], np.float32)
    lf = lfbench.LightField.from_arrays(np.broadcast_to(colour, (S, S, H, H, 3)).copy(), disparity=disp)
    for focus in (0.0, 1.3, -2.2):
        out = refocus_quiet(lf, method, focus=focus, aperture=2.0, foreground_alpha=foreground_alpha)
        # float32 sums: at |d - d_F| = 7.2 a pixel gathers up to 25 views x 225 window taps (relative
        # rounding ~ sqrt(5600) x 6e-8 = 4.5e-6; measured worst 1.8e-5)
        assert np.abs(out / colour - 1).max() < 3e-5


def test_printed_denominator_darkens_the_background():
    """Eq. 12 as printed (``+ 1``): a blurred background pixel becomes I_b^n / (I_b^d + 1), not I_b^n / I_b^d."""
    S, H = 5, 48
    disp = np.full((H, H), -2.0, np.float32)
    disp[:, : H // 2] = 0.0  # left half in focus
    lf = lfbench.LightField.from_arrays(np.full((S, S, H, H, 3), 0.5, np.float32), disparity=disp)
    fixed = refocus_quiet(lf, "spatio_angular_paper", focus=0.0, aperture=2.0)
    printed = refocus_quiet(lf, "spatio_angular_paper", focus=0.0, aperture=2.0, denominator="one")
    assert np.allclose(fixed, 0.5, rtol=1e-5)
    assert np.allclose(printed[:, : H // 2], 0.5, rtol=1e-5)  # in focus: right either way
    assert printed[8:-8, H // 2 + 8 : -8].max() < 0.5 * 0.9  # the blurred background is darkened


# ------------------------------------------------------------ the readings themselves
def test_loop_bins_are_unit_steps_from_the_threshold_half_open():
    """Line 17, t <= |D - d_F| < t + 1 with t = 1/(2 rho_A) + n; |D - d_F| <= 1/(2 rho_A) is in focus (Eq. 8)."""
    D = np.array([[0.25, 0.2501, 1.2499, 1.25, 2.3, -0.25, -0.26, -1.25, -3.0]])
    bins = loop_bins(D, 0.0, 2.0)  # t0 = 0.25
    got = {(b.side, b.delta): sorted(np.nonzero(b.mask[0])[0].tolist()) for b in bins}
    assert got == {(-1, -0.25): [6], (-1, -1.25): [7], (-1, -2.25): [8], (1, 0.25): [1, 2], (1, 1.25): [3], (1, 2.25): [4]}


@pytest.mark.parametrize("delta,level", [(0.9, 0), (1.9, 0), (2.0, 1), (-3.99, 1), (4.0, 2), (17.0, 4)])
def test_multiscale_level_is_floor_log2(delta, level):
    assert paper_level(delta) == level


def test_multiscale_equals_single_scale_below_two_pixels():
    """Every loop value under 2 stays at level 0: the two variants agree exactly."""
    lf = two_planes(S=5, H=64, d_near=0.8, d_far=-0.6, lo=20, hi=44)
    a = refocus_quiet(lf, "spatio_angular_paper", focus=0.1, aperture=2.0)  # Delta 0.7 / -0.7: loop values 0.25
    b = refocus_quiet(lf, "spatio_angular_paper_ms", focus=0.1, aperture=2.0)
    assert np.array_equal(a, b)


# ------------------------------------------------------------ against the improved filter on occluders
@pytest.mark.parametrize("focus", [-0.6, 0.1])
def test_printed_filter_loses_to_the_improved_one_on_occluders(focus):
    """Two planes (near square 0.8, far -0.6 px/view on 9x9), refocused from the 3x3 subsampling (rho_A = 1) and scored
    against dense SAS (9x9, rho_A = 4).  Measured (96 px, margin 8): focus -0.6: improved 36.5 dB, printed 27.2 dB,
    SAS 34.7 dB; focus 0.1: 48.0, 33.5, 35.6 dB.  The printed choices cost more than 5 dB."""
    lf = two_planes()
    ref = refocus_quiet(lf, "sas", focus=focus, aperture=4.0)
    sub = lf.subsample(4)
    improved = psnr(refocus_quiet(sub, "spatio_angular", focus=4 * focus, aperture=1.0), ref)
    printed = psnr(refocus_quiet(sub, "spatio_angular_paper", focus=4 * focus, aperture=1.0), ref)
    assert improved - printed > 5.0
