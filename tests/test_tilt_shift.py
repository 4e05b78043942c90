"""Tilt-shift refocusing: Eq. 9 with a per-pixel focal plane d_F(x, y) = d_0 + g_x x + g_y y (sas, synth_sas) and
Eq. 6 / 8 against that plane (sibr, sibr_scatter), on analytic light fields."""

from __future__ import annotations

import numpy as np
import pytest

import lfbench
from lfbench.core.imaging import psnr
from lfbench.ops.shift import sample_displaced, sample_shifted

D0, TILT = 0.5, (0.05, -0.03)  # the scene plane d(x, y) = D0 + g_x x + g_y y, px per view step (per px)
CROP = (slice(8, -8), slice(8, -8))  # clear of what the shifts (at most 2 x 3.1 px) bring in at the border


def texture(x, y):
    """A smooth RGB texture at centre-view coordinates (x right, y down from the image centre, px)."""
    tau = 2 * np.pi
    return np.stack([0.5 + 0.2 * np.sin(tau * x / 9 + 0.3 * c) + 0.2 * np.cos(tau * y / 11 - c) * np.sin(tau * (x + y) / 17)
                     for c in range(3)], axis=-1).astype(np.float32)


def tilted_plane(S=5, H=64, W=64, d0=D0, tilt=TILT) -> lfbench.LightField:
    """The views of the textured plane d(x, y) = d0 + g_x x + g_y y, each pixel evaluated exactly.

    A point at (x_q, y_q) of the centre view appears in the view at offset o = (o_i, o_j) at
    (x_q, y_q) - o d(x_q, y_q) (lfbench's sign, d > 0 near); so pixel (x, y) of that view shows the point that
    solves the 2x2 linear system [[1 - o_j g_x, -o_j g_y], [-o_i g_x, 1 - o_i g_y]] (x_q, y_q) = (x, y) + o d0.
    """
    gx, gy = tilt
    c = (S - 1) // 2
    y = (np.arange(H) + 0.5 - H / 2)[:, None] * np.ones((1, W))
    x = (np.arange(W) + 0.5 - W / 2)[None, :] * np.ones((H, 1))
    views = np.empty((S, S, H, W, 3), np.float32)
    disparity = np.empty((S, S, H, W), np.float32)
    for i in range(S):
        for j in range(S):
            oi, oj = i - c, j - c
            M = np.array([[1 - oj * gx, -oj * gy], [-oi * gx, 1 - oi * gy]])
            xq, yq = np.einsum("ab,bhw->ahw", np.linalg.inv(M), np.stack([x + oj * d0, y + oi * d0]))
            views[i, j] = texture(xq, yq)
            disparity[i, j] = d0 + gx * xq + gy * yq  # the disparity of the point each pixel shows
    return lfbench.LightField.from_arrays(views, disparity=disparity)


def crop_psnr(img, ref) -> float:
    return psnr(img[CROP], ref[CROP])


def test_sas_with_the_scene_tilt_refocuses_the_whole_tilted_plane():
    lf = tilted_plane()
    ref = lf.centre  # the texture itself: the plane in focus everywhere
    good = crop_psnr(lfbench.refocus(lf, "sas", focus=D0, aperture=2.0, tilt=TILT), ref)
    flat = crop_psnr(lfbench.refocus(lf, "sas", focus=D0, aperture=2.0), ref)
    wrong = crop_psnr(lfbench.refocus(lf, "sas", focus=D0, aperture=2.0, tilt=(-TILT[0], -TILT[1])), ref)
    # Measured 45.4 dB (bilinear's sub-pixel smoothing only) against 27.5 flat and 21.2 with the sign reversed.
    assert good > 40
    assert good > flat + 15
    assert good > wrong + 20 and flat > wrong
    # one axis at a time: the x tilt alone does not refocus a plane tilted along y too (measured 36.1 dB)
    x_only = crop_psnr(lfbench.refocus(lf, "sas", focus=D0, aperture=2.0, tilt=(TILT[0], 0.0)), ref)
    assert good > x_only + 6


def test_synth_sas_on_a_sub_grid_refocuses_the_tilted_plane():
    lf = tilted_plane()
    sub = lf.subsample(2)  # 3x3 views two steps apart: disparities, and so the tilt, double
    tilt2 = (2 * TILT[0], 2 * TILT[1])
    full = lfbench.refocus(lf, "sas", focus=D0, aperture=2.0, tilt=TILT)
    good = lfbench.refocus(sub, "synth_sas", focus=2 * D0, aperture=1.0, tilt=tilt2)
    flat = lfbench.refocus(sub, "synth_sas", focus=2 * D0, aperture=1.0)
    # Measured: 40.8 dB against the centre (48.4 against sas on the full grid) vs 27.1 flat.
    assert crop_psnr(good, lf.centre) > 37
    assert crop_psnr(good, full) > 44
    assert crop_psnr(good, lf.centre) > crop_psnr(flat, lf.centre) + 10


@pytest.mark.parametrize("method", ["sas", "synth_sas", "sibr", "sibr_scatter"])
def test_tilt_zero_is_the_flat_plane_bit_for_bit(method):
    lf = tilted_plane(S=3, H=32, W=40)
    flat = lfbench.refocus(lf, method, focus=0.3, aperture=1.0)
    zero = lfbench.refocus(lf, method, focus=0.3, aperture=1.0, tilt=(0, 0))
    assert np.array_equal(flat, zero)
    tilted = lfbench.refocus(lf, method, focus=0.3, aperture=1.0, tilt=(0.01, 0.0))
    assert not np.array_equal(flat, tilted)  # the tilt reaches the method


def fronto_parallel(d=0.7, S=5, H=48, W=96) -> lfbench.LightField:
    """A plane at constant disparity d: white-noise views shifted by exact whole pixels would need integer d, but
    sibr reads the centre view and its map only, so every view is the centre's noise."""
    noise = np.random.default_rng(5).random((H, W, 3)).astype(np.float32)
    return lfbench.LightField.from_arrays(np.broadcast_to(noise, (S, S, H, W, 3)).copy(),
                                          disparity=np.full((S, S, H, W), d, np.float32))


def band_variance(img: np.ndarray, cols: slice) -> float:
    """Variance of the pixels of a band of columns (rows clear of the top and bottom edge), averaged over colour."""
    return float(img[10:-10, cols].var(axis=(0, 1)).mean())


@pytest.mark.parametrize("method", ["sibr", "sibr_scatter"])
def test_single_image_tilt_blurs_with_the_distance_to_the_plane(method):
    # d = 0.7 everywhere, the plane through 0.7 at the centre column tilted along x: |d - d_F(x)| = 0.08 |x|, so a
    # pixel's CoC rho_A |d - d_F| (Eq. 6) is 0 at the centre and 0.16 |x| px, 7.7 px at the sides (rho_A = 2).
    lf = fronto_parallel()
    tilted = lfbench.refocus(lf, method, focus=0.7, aperture=2.0, tilt=(0.08, 0.0))
    flat = lfbench.refocus(lf, method, focus=0.7, aperture=2.0)
    # bands of 12 columns at |x| about 32, 14 and 0 px (clear of the side edges, where the kernels leave the image)
    left, mid_left, centre, mid_right, right = (band_variance(tilted, slice(c - 6, c + 6)) for c in (16, 34, 48, 62, 80))
    sharp = band_variance(lf.centre, slice(None))  # 1/12 for uniform noise
    if method == "sibr":
        assert np.array_equal(flat, lf.centre)  # in focus everywhere (Eq. 8): the centre view itself
    else:
        assert band_variance(flat, slice(None)) == pytest.approx(sharp, rel=0.02)  # the soft rim's 3e-4 only
    # Measured (sibr): 0.049 at the centre, 0.0055 / 0.0046 at |x| = 14, 0.0009 / 0.0006 at |x| = 32 (noise: 0.083).
    assert centre > 0.4 * sharp
    assert centre > 4 * max(mid_left, mid_right)
    assert min(mid_left, mid_right) > 2 * max(left, right)
    assert max(left, right) < 2 * min(left, right)  # the plane's distance is symmetric about the centre
    # Eq. 8 around the plane: the in-focus band |0.08 x| <= 1/(2 rho_A) keeps the centre view's pixels where no
    # foreground blurs over them (Eq. 12): on its background side, x > 0 (d_F > d)
    x = np.arange(96) + 0.5 - 48
    band = (np.abs(0.08 * x) <= 0.25 - 1e-9) & (x > 0)
    if method == "sibr":
        assert band.sum() == 3 and np.array_equal(tilted[20:28, band], lf.centre[20:28, band])


def test_a_method_without_the_feature_refuses_a_tilt_naming_itself():
    lf = tilted_plane(S=3, H=32, W=32)
    with pytest.raises(ValueError, match=r"method 'fdl' cannot refocus on a tilted focal plane.*methods that can: .*sas"):
        lfbench.refocus(lf, "fdl", focus=0.3, aperture=1.0, tilt=(0.01, 0.0))


def test_what_the_tilted_path_cannot_compute_is_refused_before_any_work():
    lf = tilted_plane(S=3, H=32, W=32)
    with pytest.raises(ValueError, match=r"^interpolation='fourier' shifts a whole image by one offset"):
        lfbench.refocus(lf, "sas", focus=0.3, aperture=1.0, tilt=(0.01, 0.0), interpolation="fourier")
    with pytest.raises(ValueError, match=r"^backend='drjit' sums one shift per view"):
        lfbench.refocus(lf, "sas", focus=0.3, aperture=1.0, tilt=(0.01, 0.0), backend="drjit")


@pytest.mark.parametrize("interpolation", ["nearest", "bilinear", "bicubic"])
@pytest.mark.parametrize("border", ["edge", "zero", "reflect"])
def test_sample_displaced_with_constant_offsets_is_the_shift(interpolation, border):
    img = np.random.default_rng(2).random((20, 24, 3)).astype(np.float32)
    for dy, dx in [(1.3, -2.7), (-0.5, 0.25), (3.0, -4.0), (-7.9, 12.2)]:
        want = sample_shifted(img, dy, dx, interpolation=interpolation, border=border, backend="numpy")
        got = sample_displaced(img, np.full((20, 24), dy), dx, interpolation=interpolation, border=border,
                               backend="numpy")
        np.testing.assert_allclose(got, want, atol=1e-6)  # measured <= 3e-7: float32 rounding of the taps
        fast = sample_displaced(img, dy, dx, interpolation=interpolation, border=border)
        np.testing.assert_allclose(fast, want, atol=1e-4)


def test_sample_displaced_reads_each_pixel_at_its_own_offset():
    # J(k, l) = I(k + dy(k, l), l + dx(k, l)) on a linear ramp, which bilinear interpolation reproduces exactly
    H, W = 30, 40
    k, l = np.mgrid[0:H, 0:W].astype(np.float64)
    img = (0.01 * k + 0.02 * l).astype(np.float32)
    dy, dx = 0.1 * (l - 20) / 7, -0.05 * (k - 15)  # |dy| <= 0.6, |dx| <= 0.75 px: samples inside but at the rim
    want = 0.01 * (k + dy) + 0.02 * (l + dx)
    inner = (slice(1, -1), slice(1, -1))
    for backend in ("numpy", "opencv"):
        got = sample_displaced(img, dy, dx, backend=backend)
        np.testing.assert_allclose(got[inner], want[inner], atol=2e-5)
