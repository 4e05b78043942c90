"""Multi-scale spatio-angular and single-image bokeh: level-0 equality, pyramid round trip, energy."""

from __future__ import annotations

import numpy as np
import pytest

import lfbench
from lfbench.ops.pyramid import downsample, level_for, max_level_for, pyramid_round_trip, upsample
from tests.conftest import plane_lightfield
from tests.test_methods_spatio_angular import bar_neighbourhood, bars, point_lightfield, refocus_quiet, two_planes


def test_ms_equals_single_scale_where_kernels_fit_level_0():
    lf = two_planes(d_near=0.8, d_far=-1.0)
    for focus in (-1.0, 0.8, 0.0):  # |d - d_F| <= 1.8 <= max_cell_px: every bin at level 0
        a = lfbench.refocus(lf, "spatio_angular", focus=focus, aperture=2.0)
        b = lfbench.refocus(lf, "spatio_angular_ms", focus=focus, aperture=2.0)
        assert np.array_equal(a, b)


def test_ms_differs_but_keeps_energy_on_large_defocus():
    lf = point_lightfield(S=5, d=0.0)
    a = refocus_quiet(lf, "spatio_angular", focus=6.0, aperture=2.0)[..., 0]
    b = refocus_quiet(lf, "spatio_angular_ms", focus=6.0, aperture=2.0, max_cell_px=2.0)[..., 0]  # |Delta| = 6 -> level 2
    assert level_for(6.0, 2.0) == 2
    assert not np.allclose(a, b)
    assert abs(b.sum() - 1) < 0.01  # box-down / linear-up keep the point's energy
    yy, xx = np.mgrid[:64, :64]
    r = np.hypot(yy - 32, xx - 32)
    # CoC 12 px; the level-2 round trip (box 4 px down, rasterised kernel, linear 4 px up)
    # softens the rim over about 2 level pixels.
    assert b[r > 12 + 8 + 1].sum() < 1e-6
    assert b[r <= 12 + 4].sum() > 0.97
    inner = a[r <= 10]
    assert inner.max() / inner.min() < 1.1  # single scale is uniform


@pytest.mark.parametrize("focus", [3.0, 4.5, 6.0, -6.0])
def test_ms_point_disk_is_uniform_at_levels_1_and_2(focus):
    # Each view's pixels are moved to their exact centre position at full
    # resolution before the level-l blur (spatio_angular.multiscale.aligned_level_pixels), so the
    # cells tile the CoC at every level.  Measured max/min inside r <= rho_C -
    # 2^l (max_cell_px = 2): 1.16 (level 1), 1.27-1.34 (level 2; what is left
    # is the coarse rasterisation of the rim, the box prefilter's placement of
    # the point to its level pixel and the linear upsampling).  The box-pyramid
    # path (box pyramid of each view, copies snapped to the 2^l grid one by one)
    # gives 3.8 (level 1) and 2.2-5.1 (level 2).  The level kernels' disk is the CoC shrunk by the
    # pyramid's own blur (multiscale.compensated_aperture): measured 1.12 (level 1), 1.30 (level 2)
    # inside r <= r' - 2^l.
    from methods.spatio_angular.multiscale import compensated_aperture

    lf = point_lightfield(S=5, d=0.0)
    lvl = level_for(focus, 2.0)
    assert lvl in (1, 2)
    b = refocus_quiet(lf, "spatio_angular_ms", focus=focus, aperture=2.0, max_cell_px=2.0)[..., 0]
    assert np.isfinite(b).all() and abs(b.sum() - 1) < 1e-3
    yy, xx = np.mgrid[:64, :64]
    r = np.hypot(yy - 32, xx - 32)
    r_kernel = compensated_aperture(2.0, focus / 2**lvl, lvl) * abs(focus)
    assert 0.85 * 2.0 * abs(focus) < r_kernel < 2.0 * abs(focus)
    inner = b[r <= r_kernel - 2**lvl]
    assert inner.max() / inner.min() < 1.4


@pytest.mark.parametrize("focus", [3.0, 4.5, 6.0, -6.0])
def test_ms_point_keeps_the_coc_variance(focus):
    """Kernels shrunk by the pyramid's variance: the point's spread has the CoC disk's variance r^2/4 (within 3 %)."""
    lf = point_lightfield(S=5, d=0.0)
    b = refocus_quiet(lf, "spatio_angular_ms", focus=focus, aperture=2.0, max_cell_px=2.0)[..., 0].astype(np.float64)
    b /= b.sum()
    yy, xx = np.mgrid[:64, :64]
    for g in (yy, xx):
        c = (b * g).sum()
        assert (b * (g - c) ** 2).sum() == pytest.approx((2.0 * focus) ** 2 / 4, rel=0.03)


def test_level_choice():
    assert [level_for(d, 2.0) for d in (0.3, 2.0, 2.1, 4.0, 4.1, -9.0)] == [0, 0, 1, 1, 2, 3]
    assert level_for(3.0, 1.0) == 2  # the paper's l = log_{1/sigma}|d - d_F| rounded up
    assert max_level_for((64, 64)) == 3


def test_pyramid_round_trip():
    H = 64
    const = np.full((H, H, 3), 0.7, np.float32)
    for l in (1, 2, 3):
        assert np.allclose(pyramid_round_trip(const, l), 0.7, atol=1e-6)  # constants exact
    yy, xx = np.mgrid[:H, :H].astype(np.float32)
    ramp = 0.01 * yy + 0.005 * xx
    rt = pyramid_round_trip(ramp, 2)
    m = 4  # held values beyond the outermost level-2 pixel centres
    assert np.allclose(rt[m:-m, m:-m], ramp[m:-m, m:-m], atol=1e-5)  # linear ramps exact inside
    # A smooth texture loses little, a one-pixel detail is low-passed (what multi-scale gives up).
    smooth = plane_lightfield(1, 1, H, H, 0.0).centre
    err = np.abs(pyramid_round_trip(smooth, 1) - smooth)[2:-2, 2:-2].max()
    assert err < 0.1  # measured 0.077 for this texture (spectrum sigma 0.08 cycles/px)
    spike = np.zeros((H, H), np.float32)
    spike[32, 32] = 1.0
    rt = pyramid_round_trip(spike, 1)
    assert rt.max() < 0.5 and abs(rt.sum() - 1) < 1e-5


def test_downsample_upsample_shapes_odd_sizes():
    a = np.random.default_rng(0).random((2, 37, 29, 3)).astype(np.float32)
    d = downsample(a, 2)
    assert d.shape == (2, 10, 8, 3)
    u = upsample(d[0], 2, (37, 29))
    assert u.shape == (37, 29, 3) and np.isfinite(u).all()


@pytest.mark.parametrize("focus", [4.0, -4.0])
def test_sibr_point_is_a_disk_from_the_centre_view_alone(focus):
    lf = point_lightfield(S=5, d=0.0)
    img = refocus_quiet(lf, "sibr", focus=focus, aperture=2.0)[..., 0]
    assert abs(img.sum() - 1) < 0.01
    yy, xx = np.mgrid[:64, :64]
    r = np.hypot(yy - 32, xx - 32)
    assert img[r > 8 + 4 + 1].sum() < 1e-6  # CoC 8 px at level 1 (|Delta| = 4 > 2), rim +2 level px
    assert img[r <= 8 + 2].sum() > 0.99
    assert (img[r <= 6] > 0).all()
    # only the centre view is used: changing the other views changes nothing
    lf2 = lfbench.LightField.from_arrays(
        np.where(np.arange(5)[:, None, None, None, None] == 2, lf.views, 0.5).astype(np.float32),
        disparity=lf.disparity,
    )
    lf2.views[:, :2] = 0.5
    lf2.views[2, 2] = lf.views[2, 2]
    assert np.array_equal(refocus_quiet(lf2, "sibr", focus=focus, aperture=2.0)[..., 0], img)


def test_sibr_hides_what_the_centre_view_cannot_see():
    """Just inside a blurred foreground edge the background is seen by side views only.

    Reference: SAS on a dense 17x17 grid (|d| = 0.25 px/view, alias-free); the
    methods run on its alpha_s = 4 subsampling (5x5, |d| = 1, rho_A = 2), focus on
    the background, the square blurred (rho_C = 4 px).  In the 4 px band inside
    the square's edge (centre view: foreground) SAS on 5x5 sees the background
    through its side views, SIBR cannot.  Measured when written (PSNR in the
    band): SAS 43.9, sibr 27.5, spatio_angular 27.8 dB: the filter shares the
    limitation, because the hidden background is in focus and in-focus pixels
    are the centre view's (alpha_F from its disparity, Eq. 12): it is in no
    blurred bin, so the per-view (warped) masks do not bring it back either
    (27.8 dB with masks="warped" and "centre" alike, measured).  Elsewhere (> 4 px
    from the edge) both are fine.  Bounds: the measured values with 3 dB margin.
    """
    dense = two_planes(S=17, d_near=0.25, d_far=-0.25)
    lf = dense.subsample(4)
    ref = lfbench.refocus(dense, "sas", focus=-0.25, aperture=8.0)
    out = {m: lfbench.refocus(lf, m, focus=-1.0, aperture=2.0) for m in ("sas", "spatio_angular", "sibr")}
    yy, xx = np.mgrid[:64, :64] + 0.5
    outside = np.maximum(np.maximum(20 - yy, yy - 44), np.maximum(20 - xx, xx - 44))  # > 0 outside the square
    inner = (yy > 8) & (yy < 56) & (xx > 8) & (xx < 56)
    band = (outside > -4) & (outside <= 0) & inner
    away = (np.abs(outside) > 4) & inner

    def psnr(a, m):
        return 10 * np.log10(1 / np.mean((a[m].astype(np.float64) - ref[m]) ** 2))

    assert psnr(out["sas"], band) > 40.9  # 43.9 measured
    assert psnr(out["sibr"], band) < 30.5  # 27.5 measured: the hidden background is missing
    assert psnr(out["sas"], band) - psnr(out["sibr"], band) > 10  # the effect itself: 16.4 dB
    assert abs(psnr(out["spatio_angular"], band) - psnr(out["sibr"], band)) < 1.5  # 0.3 dB measured
    assert psnr(out["sibr"], away) > psnr(out["sibr"], band) + 5  # the loss is at the edge


@pytest.mark.parametrize("focus,rho", [(-0.5, 4.0), (0.75, 4.0), (0.1, 2.0)], ids=["bg-focus", "fg-focus", "between"])
def test_sibr_is_invariant_to_subsampling(focus, rho):
    """sibr sees only the centre view, and rho_C = rho_A |d - d_F| is the same for
    (d_F alpha, rho_A / alpha, D alpha): the image must not depend on alpha.

    The pyramid level follows rho_C in px; chosen from |d - d_F| in grid units
    it made sibr at alpha 4 differ from alpha 1 by up to 0.11 (34 dB) on these
    cases.  Powers of two scale floats exactly, so the tolerance is round-off only.
    """
    lf = two_planes(S=9, H=64, d_near=0.75, d_far=-0.5)  # rho_C up to 5 px at alpha 1: levels 0 and 1 both used
    want = refocus_quiet(lf, "sibr", focus=focus, aperture=rho)
    for a in (2, 4):
        got = refocus_quiet(lf.subsample(a), "sibr", focus=focus * a, aperture=rho / a)
        assert np.abs(got - want).max() < 1e-5, a
    assert not np.allclose(want, lf.centre, atol=1e-3)  # something is blurred


def test_ms_thin_bars_leave_no_ghosts_at_level_1():
    """As the single-scale ghost test, with the background bin at level 1 (Delta = -4 px, max_cell_px = 2).

    Dense 9x9 SAS reference (d = 0.5 / -1.5 px/view, rho_A = 4) against the
    5x5 subsampling.  Measured when written, PSNR in the 0.5-10 px band beside
    the bars: warped masks 59.1 dB (max error 0.005), centre masks 21.9 dB
    (0.22), SAS on 5x5 51.7 dB.  Bounds: > 50 dB; centre < 30 dB.
    """
    lf = bars(H=128, d_far=-1.5)
    ref = lfbench.refocus(lf, "sas", focus=0.5, aperture=4.0)
    sub = lf.subsample(2)
    region = bar_neighbourhood(128, 10, 20)
    warped = lfbench.refocus(sub, "spatio_angular_ms", focus=1.0, aperture=2.0, max_cell_px=2.0)
    centre = lfbench.refocus(sub, "spatio_angular_ms", focus=1.0, aperture=2.0, masks="centre", max_cell_px=2.0)
    err = lambda img: 10 * np.log10(1 / np.mean((img[region].astype(np.float64) - ref[region]) ** 2))  # noqa: E731
    assert err(warped) > 50.0
    assert err(centre) < 30.0


def _aligned_level_pixels_scatter(idx, view, lvl, a):
    """The reference: every pixel's four bilinear taps scattered onto the level grid with np.bincount (float64)."""
    H, W = view.shape[:2]
    y, x = idx // W, idx % W
    fay, fax = int(np.floor(a[0])), int(np.floor(a[1]))
    fy, fx = a[0] - fay, a[1] - fax
    y1, x1 = y + fay, x + fax
    taps = [(y1, x1, (1 - fy) * (1 - fx)), (y1, x1 + 1, (1 - fy) * fx), (y1 + 1, x1, fy * (1 - fx)),
            (y1 + 1, x1 + 1, fy * fx)]
    out = {}
    for ty, tx, w in taps:
        for k, (py, px) in enumerate(zip(ty >> lvl, tx >> lvl)):
            acc = out.setdefault((int(py), int(px)), np.zeros(4))
            acc[:3] += w * view.reshape(-1, 3)[idx[k]] / 4**lvl
            acc[3] += w / 4**lvl
    return out


@pytest.mark.parametrize("lvl", [1, 2, 3])
def test_aligned_splat_matches_the_scatter_reference(lvl):
    """The dense OpenCV splat of the multi-scale path against the per-pixel scatter: same cells, values <= 1e-4."""
    from methods.spatio_angular.multiscale import aligned_level_pixels

    rng = np.random.default_rng(lvl)
    view = rng.random((40, 36, 3)).astype(np.float32)
    idx = np.sort(rng.choice(40 * 36, 300, replace=False))
    for a in [(0.0, 0.0), (3.3, -2.7), (-5.5, 0.25), (0.999, -0.001)]:
        y, x, vals = aligned_level_pixels(idx, view, lvl, np.array(a))
        ref = _aligned_level_pixels_scatter(idx, view, lvl, np.array(a))
        ref = {k: v for k, v in ref.items() if v[3] > 1e-7}
        assert set(zip(y.tolist(), x.tolist())) == set(ref)
        assert list(y) == sorted(y)
        for yy, xx, v in zip(y, x, vals):
            assert np.abs(v - ref[(int(yy), int(xx))]).max() <= 1e-4


@pytest.mark.parametrize("border", ["edge", "zero", "reflect"])
def test_aligned_bins_read_in_place_equal_the_shifted_copies(monkeypatch, border):
    """The multi-scale bins above level 0 read each view's pixels of a bin straight from its code map and the
    light field (no pixel list, no shifted copy; reads across the border answered as ``border``): the same
    image, bit for bit, as the pixel lists over the shifted copies.  A slanted plane at d_F = 2.6 px/view on a
    5x5 grid: shifts of up to 5 px bring the border in, and |d - d_F| up to 6.6 puts bins at levels 1 and 2."""
    import methods.spatio_angular.multiscale as ms
    from lfbench.evaluate.bench import ramp_lightfield

    lf = ramp_lightfield(5, 64, 1)
    kw = dict(focus=2.6, aperture=2.0, border=border, max_cell_px=2.0)
    fast = refocus_quiet(lf, "spatio_angular_ms", **kw)
    monkeypatch.setattr(ms, "reads_in_place", lambda *a: False)  # the pixel lists over the shifted copies
    ref = refocus_quiet(lf, "spatio_angular_ms", **kw)
    assert np.array_equal(fast, ref)
    single = refocus_quiet(lf, "spatio_angular", focus=2.6, aperture=2.0, border=border)
    assert not np.array_equal(fast, single)  # some bins were above level 0
