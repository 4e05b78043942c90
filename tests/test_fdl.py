"""Fourier Disparity Layers (methods/fdl/): reconstruction, refocus, degenerate input, memory.

Light fields are built from arrays with exact Fourier shifts of band-limited
textures (as tests/conftest.py does), so the expected images are known
without a renderer.  Comparisons are on the interior: a view's border holds
content that the other views never saw (it left their frames), which no
method recovers; the margin is the largest parallax plus 4 px.
"""

from __future__ import annotations

import math
import tracemalloc
import warnings

import numpy as np
import pytest

import lfbench
from lfbench.core.imaging import psnr
from lfbench.ops.aperture import Aperture
from lfbench.ops.shift import shift_views
from lfbench.render.grid import RenderOptions, render_lightfield
from lfbench_methods import fdl

from .conftest import plane_lightfield


def _texture(rng, n, sigma=0.08):
    F = np.fft.fft2(rng.random((n, n, 3)), axes=(0, 1))
    f = np.fft.fftfreq(n)
    F *= np.exp(-(f[:, None, None] ** 2 + f[None, :, None] ** 2) / (2 * sigma**2))
    t = np.real(np.fft.ifft2(F, axes=(0, 1)))
    return (t - t.min()) / (t.max() - t.min())


def _shifted(tex, sy, sx):
    f = np.fft.fftfreq(tex.shape[0])
    F = np.fft.fft2(tex, axes=(0, 1)) * np.exp(-2j * np.pi * (f[:, None, None] * sy + f[None, :, None] * sx))
    return np.real(np.fft.ifft2(F, axes=(0, 1)))


def two_plane_lightfield(S=5, T=5, H=64, W=64, d_back=-1.0, d_front=1.0, seed=0, coords=None):
    """A textured disk (d_front) occluding a textured background (d_back), exact shifts.

    The disk's edge is a smooth 1-px ramp, moved analytically per view.  The
    centre view's disparity map is stored so that FDL's layer range with
    ``layer_source="disparity"`` is [d_back, d_front].
    """
    rng = np.random.default_rng(seed)
    ci, cj = (S - 1) / 2, (T - 1) / 2
    if coords is None:
        ii, jj = np.meshgrid(np.arange(S, dtype=float), np.arange(T, dtype=float), indexing="ij")
        coords = np.stack([ii, jj], -1)
    pad = int(np.ceil(max(abs(d_back), abs(d_front)) * max(S, T))) + 8
    n = H + 2 * pad
    back, front = _texture(rng, n), _texture(rng, n)
    yy, xx = np.mgrid[0:H, 0:W].astype(float)
    views = np.empty((S, T, H, W, 3), np.float32)
    for i in range(S):
        for j in range(T):
            du, dv = coords[i, j, 0] - ci, coords[i, j, 1] - cj
            b = _shifted(back, -du * d_back, -dv * d_back)[pad : pad + H, pad : pad + W]
            f = _shifted(front, -du * d_front, -dv * d_front)[pad : pad + H, pad : pad + W]
            r = np.hypot(yy - (H / 2 - du * d_front), xx - (W / 2 - dv * d_front))
            m = np.clip(H / 4 - r + 0.5, 0, 1)[..., None]
            views[i, j] = m * f + (1 - m) * b
    r0 = np.hypot(yy - H / 2, xx - W / 2)
    disp = np.where(r0 <= H / 4, d_front, d_back).astype(np.float32)
    return lfbench.LightField(views, disparity=disp, view_coords=coords)


def _margin(lf, d):
    off = lf.view_offsets()
    return int(np.ceil(np.abs(off).max() * np.abs(d).max())) + 4


def _reconstruction_psnr(lf, state, margin):
    S, T = lf.grid_shape
    out = []
    for i in range(S):
        for j in range(T):
            img = fdl.render_layers(state, focus=0.0, radius=0.0, centre=lf.view_coords[i, j])
            sl = (slice(margin, -margin), slice(margin, -margin))
            out.append(psnr(img[sl], lf.views[i, j][sl]))
    return np.array(out)


# Uniform layers over the disparity source's range at each lambda setting: weak regularisation (0.01, 0.01),
# lfbench's former tuned setting), the tuned setting (TUNED_PARAMS, (1, 1e-4): chosen by
# `lfbench tune fdl_lambdas` on the dev scenes) and the toolbox's lambdas.
LOW_LAMBDAS = (0.01, 0.01)
UNIFORM = {"low": dict(layer_source="disparity", lambdas=LOW_LAMBDAS), "tuned": dict(fdl.TUNED_PARAMS),
           "toolbox": dict(layer_source="disparity", lambdas=fdl.TOOLBOX_LAMBDAS)}


# ---------------------------------------------------------------- reconstruction
@pytest.mark.parametrize("setting, worst, mean", [("low", 35.0, 37.0), ("tuned", 33.5, 36.5), ("toolbox", 32.0, 35.0)])
def test_reconstructs_every_view_two_planes(setting, worst, mean):
    """Pinhole rendering at each view (Eq. 4 with rho_A = 0) gives that view back.

    Measured (5x5, 64 px, occluding disk at +0.5 over a background at -0.5,
    20 uniform layers): worst / mean view 36.1 / 39.2 dB at the low lambdas
    (0.01, 0.01), 34.2 / 37.3 dB at the tuned (1, 1e-4) and 33.9 / 37.2 dB at the toolbox's (1, 0.1).  The shortfall is the occlusion
    edge, which the linear layer model cannot fit (at +-1 px/view: 30.4 / 33.0
    dB even at lambdas 1e-6); the toolbox itself gave 32 / 35 dB on a
    rendered scene at the same two settings.
    """
    lf = two_plane_lightfield(d_back=-0.5, d_front=0.5)
    p = fdl.FDLParams(**UNIFORM[setting])
    state = fdl.build_layers(lf.views, lf.view_coords, fdl.layer_disparities(lf, p, lf.centre_disparity), p)
    ps = _reconstruction_psnr(lf, state, _margin(lf, [-0.5, 0.5]))
    assert ps.min() >= worst and ps.mean() >= mean, ps.round(1)


def test_reconstructs_transparent_planes_exactly():
    """Two additive (non-occluding) planes follow Eq. 1 exactly: with layers at
    their disparities the views come back at 50.1 dB (measured, interior; lambdas
    1e-6), against 36 dB for the occluding pair of the test above."""
    a = plane_lightfield(5, 5, 64, 64, d=0.8, seed=1)
    b = plane_lightfield(5, 5, 64, 64, d=-0.6, seed=2)
    lf = lfbench.LightField((a.views + b.views) / 2)
    p = fdl.FDLParams(layers=(-0.6, 0.8), lambdas=(1e-6, 1e-6))
    state = fdl.build_layers(lf.views, lf.view_coords, fdl.layer_disparities(lf, p, lf.centre_disparity), p)
    assert _reconstruction_psnr(lf, state, _margin(lf, [0.8])).min() >= 45.0


def test_reconstruction_irregular_view_positions():
    """Jittered (non-grid) positions take the general Gram path (A^H A by products).

    Measured (4x4, 48 px, +-0.2 view jitter): worst / mean 34.3 / 37.4 dB, the
    regular grid of the same scene 35.0 / 38.0 dB (separable path); both paths
    agree on a regular grid to 1.3e-4 of the largest layer coefficient.
    """
    rng = np.random.default_rng(3)
    ii, jj = np.meshgrid(np.arange(4.0), np.arange(4.0), indexing="ij")
    coords = np.stack([ii, jj], -1) + rng.uniform(-0.2, 0.2, (4, 4, 2))
    lf = two_plane_lightfield(4, 4, 48, 48, d_back=-0.5, d_front=0.5, coords=coords)
    p = fdl.FDLParams(n_layers=12, layer_source="disparity", lambdas=(0.01, 0.01))
    state = fdl.build_layers(lf.views, lf.view_coords, fdl.layer_disparities(lf, p, lf.centre_disparity), p)
    ps = _reconstruction_psnr(lf, state, _margin(lf, [-0.5, 0.5]))
    assert ps.min() >= 33.0 and ps.mean() >= 36.0, ps.round(1)


def test_reconstruction_separable_asymmetric_grid_and_odd_size():
    """Rows at 0, 1, 2.5 and columns at 0, 1.2, 2 (separable, not symmetric about their
    mean: the complex-Gram path) on a 45 x 50 image without padding (odd FFT size,
    so no row is its own mirror but row 0).  Transparent planes with layers at their
    disparities: measured worst view 49.9 dB (50.6 dB on the regular 3x3 grid,
    which takes the real, row-paired path)."""
    ui, tj = np.array([0.0, 1.0, 2.5]), np.array([0.0, 1.2, 2.0])
    coords = np.stack(np.meshgrid(ui, tj, indexing="ij"), -1)
    lfs = []
    for d, seed in ((0.6, 1), (-0.4, 2)):
        lfs.append(two_plane_lightfield(3, 3, 45, 50, d_back=d, d_front=d, seed=seed, coords=coords))
    lf = lfbench.LightField((lfs[0].views + lfs[1].views) / 2, view_coords=coords)
    p = fdl.FDLParams(layers=(-0.4, 0.6), lambdas=(1e-6, 1e-6), pad=0)
    state = fdl.build_layers(lf.views, lf.view_coords, fdl.layer_disparities(lf, p, lf.centre_disparity), p)
    assert state.padded_shape == (45, 50)
    assert _reconstruction_psnr(lf, state, _margin(lf, [0.6])).min() >= 45.0


def test_reconstruction_srgb_space():
    lf = two_plane_lightfield(3, 3, 48, 48, d_back=-0.5, d_front=0.5)
    p = fdl.FDLParams(color_space="srgb", n_layers=8, layer_source="disparity", lambdas=(0.01, 0.01))
    state = fdl.build_layers(lf.views, lf.view_coords, fdl.layer_disparities(lf, p, lf.centre_disparity), p)
    assert _reconstruction_psnr(lf, state, _margin(lf, [-0.5, 0.5])).min() >= 35.0


@pytest.mark.render
@pytest.mark.parametrize("setting, worst", [("low", 35.0), ("toolbox", 32.0)])
def test_reconstructs_rendered_scene(setting, worst):
    """The built-in "planes" scene, 5x5 at 128 px (Mitsuba, cached after the first run).

    Every view >= 35 dB with the low lambdas.  Measured (disparity -0.37 ..
    0.29, 20 uniform layers): worst / mean view 36.3 / 37.9 dB at the low lambdas
    (0.01, 0.01), 33.0 / 35.5 dB at the toolbox's (1, 0.1) (the toolbox
    itself: 35 / 32 dB at the same two settings).
    """
    lf = render_lightfield("planes", views=5, size=128, options=RenderOptions(progress=False))
    assert lf.centre_disparity is not None, "the rendered light field must carry its disparity"
    p = fdl.FDLParams(**UNIFORM[setting])
    state = fdl.build_layers(lf.views, lf.view_coords, fdl.layer_disparities(lf, p, lf.centre_disparity), p)
    ps = _reconstruction_psnr(lf, state, _margin(lf, lf.disparity_range()))
    assert ps.min() >= worst, ps.round(1)


# ---------------------------------------------------------------- refocus
def test_plane_at_focus_returns_centre_view():
    """A plane refocused at its own disparity is the centre view, whatever the aperture.

    With uniform layers (one layer for a one-disparity scene) and lambdas (0.01,
    0.01) the interior error is 7.3e-5 (measured; bound 1e-3); the tuned lam1 = 1 adds the 0.5 % gain loss of
    test_plane_gain_is_the_l2_bias.
    """
    lf = plane_lightfield(5, 5, 64, 64, d=1.5)
    m = _margin(lf, [1.5])
    for radius in (0.5, 2.0):
        img = lfbench.refocus(lf, "fdl_tuned", focus=1.5, aperture=radius, **UNIFORM["low"])
        assert np.abs(img - lf.centre)[m:-m, m:-m].max() < 1e-3


@pytest.mark.parametrize("lambdas", [LOW_LAMBDAS, fdl.TUNED_PARAMS["lambdas"], fdl.TOOLBOX_LAMBDAS],
                         ids=["low", "tuned", "toolbox"])
def test_plane_gain_is_the_l2_bias(lambdas):
    """Why the tuned lambdas are not the toolbox's: with one layer, Eq. 2-3 reduce to
    L = A^H V / (N + lam1') with lam1' = 0.005 lam1 N (the lam2 term vanishes at
    d' = d'_0), so every frequency of the views less their mean m has the gain
    1 / (1 + 0.005 lam1): a 0.5 % loss (2.5e-3 measured max error) at the
    toolbox's lam1 = 1.  Undoing that gain on x - m leaves 7.7e-5 at either
    setting (measured; the border and float32).  Undoing it on x, as if the mean
    were shrunk too (it is not: the constant is removed before the solve),
    leaves the 0.5 % of the mean."""
    lf = plane_lightfield(5, 5, 64, 64, d=1.5)
    m = _margin(lf, [1.5])
    mean = lf.views.mean(axis=(0, 1, 2, 3))
    img = lfbench.refocus(lf, "fdl_tuned", focus=1.5, aperture=2.0, lambdas=lambdas, layer_source="disparity")
    gain = 1 / (1 + 0.005 * lambdas[0])
    assert np.abs((img - mean) / gain + mean - lf.centre)[m:-m, m:-m].max() < 2e-4
    if lambdas[0] >= 1:
        assert np.abs(img / gain - lf.centre)[m:-m, m:-m].max() > 1e-3


def _sas(lf, focus, radius, ap: Aperture):
    """Minimal shift-and-sum (Eq. 9, our sign): mean of the views inside the aperture."""
    off = lf.view_offsets()
    sel = ap.contains(off[..., 0], off[..., 1], radius)
    shifted = shift_views(lf.views, off, focus, interpolation="fourier", border="reflect")
    return shifted[sel].mean(axis=0)


@pytest.mark.parametrize(
    "ap", [Aperture("disk"), Aperture("polygon", blades=3)], ids=["disk", "triangle"]
)
def test_dense_grid_matches_shift_and_sum(ap):
    """On a dense 9x9 grid the continuous aperture of Eq. 4 equals the discrete SAS.

    Measured (interior PSNR against SAS): disk 50.6 dB, triangle 42.9 dB; the
    triangle turned upside down (rotation pi, what a flipped sign of
    (d_F - d_k) in Eq. 4 would render) 40.7 dB: worse, deterministically, but
    only by 2.2 dB because the texture is smooth.
    """
    lf = two_plane_lightfield(9, 9, 64, 64, d_back=-0.4, d_front=0.4)
    m = _margin(lf, [0.4]) + 4
    kw = dict(aperture_shape=ap.shape, blades=ap.blades, rotation=ap.rotation, **fdl.TUNED_PARAMS)
    img = lfbench.refocus(lf, "fdl_tuned", focus=-0.4, aperture=4.0, **kw)
    ref = _sas(lf, -0.4, 4.0, ap)
    assert psnr(img[m:-m, m:-m], ref[m:-m, m:-m]) >= 35.0
    if ap.shape == "polygon":
        bad = lfbench.refocus(lf, "fdl_tuned", focus=-0.4, aperture=4.0, aperture_shape="polygon", blades=3, rotation=math.pi,
                              **fdl.TUNED_PARAMS)
        assert psnr(bad[m:-m, m:-m], ref[m:-m, m:-m]) < psnr(img[m:-m, m:-m], ref[m:-m, m:-m]) - 1.0


@pytest.mark.parametrize("setting", ["tuned", "toolbox"])
def test_dense_grid_matches_registered_sas(setting):
    """Against the registered `sas`, uniform layers; measured 49.3 dB at the tuned
    lambdas, 48.5 dB at the toolbox's."""
    lf = two_plane_lightfield(9, 9, 64, 64, d_back=-0.4, d_front=0.4)
    m = _margin(lf, [0.4]) + 4
    img = lfbench.refocus(lf, "fdl_tuned", focus=-0.4, aperture=4.0, **UNIFORM[setting])
    ref = lfbench.refocus(lf, "sas", focus=-0.4, aperture=4.0)
    assert psnr(img[m:-m, m:-m], ref[m:-m, m:-m]) >= 35.0


def test_off_centre_refocus_position():
    """Refocus at a non-view position (i_r, j_r) = (1.5, 2.5) equals SAS about that point."""
    lf = two_plane_lightfield(7, 7, 64, 64, d_back=-0.4, d_front=0.4)
    c = (2.5, 3.5)
    m = _margin(lf, [0.4]) + 4
    img = lfbench.refocus(lf, "fdl_tuned", focus=0.4, aperture=2.0, centre=c, **fdl.TUNED_PARAMS)
    off = lf.view_offsets(c)
    sel = Aperture().contains(off[..., 0], off[..., 1], 2.0)
    ref = shift_views(lf.views, off, 0.4, interpolation="fourier", border="reflect")[sel].mean(0)
    assert psnr(img[m:-m, m:-m], ref[m:-m, m:-m]) >= 35.0


# ---------------------------------------------------------------- degenerate input
def _build(lf, **kw):
    """Layers at ``kw``'s disparities, uniform over the range of the light field's disparity (passed as the
    request's map: FDL never reads the light field's own) unless ``layers`` are given."""
    p = fdl.FDLParams(**{"layer_source": "disparity", **kw})
    return fdl.build_layers(lf.views, lf.view_coords, fdl.layer_disparities(lf, p, lf.centre_disparity), p)


def _finite_render(state, lf, **kw):
    img = fdl.render_layers(state, focus=0.3, radius=1.0, centre=lf.view_coords[lf.centre_index], **kw)
    assert np.isfinite(img).all()
    return img


def test_single_layer_is_finite_and_quiet():
    lf = two_plane_lightfield(3, 3, 32, 32)
    with warnings.catch_warnings():
        warnings.simplefilter("error", fdl.DegenerateLayersWarning)
        state = _build(lf, layers=(0.5,))
    _finite_render(state, lf)


def test_coincident_layers_warn_and_stay_finite():
    lf = two_plane_lightfield(3, 3, 32, 32)
    with pytest.warns(fdl.DegenerateLayersWarning, match="coincident"):
        state = _build(lf, layers=(0.5, 0.5, 0.5), lambdas=(1e-6, 0.0))
    _finite_render(state, lf)


def test_two_by_two_grid_with_many_layers_warns():
    lf = two_plane_lightfield(2, 2, 32, 32)
    with pytest.warns(fdl.DegenerateLayersWarning, match="under-determined"):
        state = _build(lf, n_layers=20)
    _finite_render(state, lf)


def test_single_view_warns():
    lf = two_plane_lightfield(1, 1, 32, 32)
    with pytest.warns(fdl.DegenerateLayersWarning, match="single position"):
        state = _build(lf, n_layers=4)
    assert np.isfinite(fdl.render_layers(state, focus=0.0, radius=0.0, centre=(0, 0))).all()


def test_constant_images_stay_constant():
    views = np.full((3, 3, 32, 32, 3), 0.25, np.float32)
    lf = lfbench.LightField(views)
    state = _build(lf, disparity_range=(-1.0, 1.0), n_layers=4, lambdas=(1e-4, 0.1))
    img = _finite_render(state, lf)
    assert np.abs(img - 0.25).max() < 1e-3


def test_one_disparity_scene_gets_one_layer():
    lf = plane_lightfield(3, 3, 32, 32, d=0.7)
    np.testing.assert_allclose(fdl.layer_disparities(lf, fdl.FDLParams(layer_source="disparity"), lf.centre_disparity), [0.7], rtol=1e-6)


# ---------------------------------------------------------------- memory
def test_block_rows_small_case():
    # N = 4 views, K = 3 layers, C = 3 channels, by hand from block_bytes_per_frequency:
    # real    8 KK + 32 KC + max(8 KN + 8 NC + 8 KC, 32 KC) = 72 + 288 + max(264, 288) = 648
    # complex max(8 KN + 8 KC, 16 KK + 32 KC)               = max(168, 432)           = 432
    # general max(24 KN + 8 KC, 16 KN + 8 KC + 24 KK, 32 KK + 8 KC, 16 KK + 32 KC)
    #                                                       = max(360, 480, 360, 432) = 480
    for gram, per_freq in (("real", 648), ("complex", 432), ("general", 480)):
        assert fdl.block_bytes_per_frequency(4, 3, 3, gram) == per_freq
        # 6 columns per row
        assert fdl.solve_block_rows(10, 6, 4, 3, 3, 2 * 6 * per_freq, gram) == 2
        assert fdl.solve_block_rows(10, 6, 4, 3, 3, 2 * 6 * per_freq - 1, gram) == 1
        assert fdl.solve_block_rows(10, 6, 4, 3, 3, 1, gram) == 1  # never zero rows
        assert fdl.solve_block_rows(10, 6, 4, 3, 3, 10**12, gram) == 10  # never more than there are
    with pytest.raises(ValueError, match="gram"):
        fdl.block_bytes_per_frequency(4, 3, 3, "dense")


def _coords(gram, S, T, seed=0):
    """View positions that take each path of the solve: a regular grid (real Gram),
    a separable grid that is not symmetric about its mean (complex), jittered (general)."""
    ii, jj = np.meshgrid(np.arange(S, dtype=float), np.arange(T, dtype=float), indexing="ij")
    if gram == "complex":
        ii, jj = ii**1.3, jj**1.2
    c = np.stack([ii, jj], -1)
    if gram == "general":
        c = c + np.random.default_rng(seed).uniform(-0.2, 0.2, c.shape)
    return c


@pytest.mark.parametrize("gram", fdl.GRAMS)
def test_blocked_equals_unblocked(gram):
    lf = two_plane_lightfield(3, 3, 32, 32, coords=_coords(gram, 3, 3))
    def smallest(workers):  # the smallest block FDL takes here: one row of the half spectrum per worker
        return fdl.min_block_bytes(lf.views.shape, 6, fdl.FDLParams(workers=workers), gram, calibrates=False)[0]

    one = _build(lf, n_layers=6, max_block_bytes=smallest(1), workers=1)  # one row per block
    two = _build(lf, n_layers=6, max_block_bytes=smallest(2), workers=2)  # threaded one-row blocks
    full = _build(lf, n_layers=6, max_block_bytes=2**40, workers=1)  # a single block
    np.testing.assert_allclose(one.spectra, full.spectra, rtol=0, atol=1e-4 * np.abs(full.spectra).max())
    np.testing.assert_allclose(two.spectra, full.spectra, rtol=0, atol=1e-4 * np.abs(full.spectra).max())


def _traced_peak(lf, p):
    d = fdl.layer_disparities(lf, p, lf.centre_disparity)
    tracemalloc.start()
    try:
        fdl.build_layers(lf.views, lf.view_coords, d, p)
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


@pytest.mark.parametrize("gram", fdl.GRAMS)
def test_working_memory_estimate_bounds_the_build(gram, monkeypatch):
    """working_memory_bytes is an upper bound of the traced peak, and a tight one for the numpy solve.

    The compiled solve of a real Gram (lfbench.ops.jit, the default) keeps no
    per-block temporaries of the solve, so there the estimate is a bound only.

    Measured est / peak (4x4 x 48^2, 8 layers, 1 MiB blocks): 1.087 real, 1.085
    complex, 1.089 general with one worker (the slack is mostly the 256 KiB
    casting allowance); 1.03-1.37 with two workers, whose blocks need not peak
    together (how much they overlap depends on thread timing, so on the load
    of the machine); 1.005 at 17x17 x 256^2 with the defaults (20 layers, 256 MiB).
    """
    S, H, K = 4, 48, 8
    lf = two_plane_lightfield(S, S, H, H, coords=_coords(gram, S, S))
    p = fdl.FDLParams(n_layers=K, max_block_bytes=2**20, workers=2, layer_source="disparity")
    assert _traced_peak(lf, p) <= fdl.working_memory_bytes(S, S, H, H, K, 3, p, gram=gram)  # compiled where real
    monkeypatch.setenv("LFBENCH_JIT", "0")
    for workers, tight in ((1, 1.12), (2, 1.6)):
        p = fdl.FDLParams(n_layers=K, max_block_bytes=2**20, workers=workers, layer_source="disparity")
        peak = _traced_peak(lf, p)
        est = fdl.working_memory_bytes(S, S, H, H, K, 3, p, gram=gram)
        assert peak <= est <= tight * peak, (workers, peak, est)
        assert est <= fdl.working_memory_bytes(S, S, H, H, K, 3, p)  # gram=None: the worst path


@pytest.mark.parametrize("color_space, pad", [("linear", 15), ("srgb", 15), ("srgb", 0)])
def test_fft_stage_within_estimate(color_space, pad):
    """One layer and large blocks make the FFT stage the peak (all 25 views padded
    and transformed at once; without padding the sRGB encoding's temporaries are the
    largest part).  Measured est / peak: 1.008 in all three cases."""
    lf = two_plane_lightfield(5, 5, 64, 64)
    p = fdl.FDLParams(layers=(0.0,), max_block_bytes=2**30, workers=1, color_space=color_space, pad=pad)
    peak = _traced_peak(lf, p)
    est = fdl.working_memory_bytes(5, 5, 64, 64, 1, 3, p, gram="real")
    assert peak <= est <= 1.03 * peak, (peak, est, est / peak)


def test_17x17_1024_fits_8_gib():
    """The Stanford-size case, input included: 17x17 views of 1024^2 (3.39 GiB float32)
    with 20 layers, the default 256 MiB blocks and 2 workers: 4.37 GiB of working
    memory and layers, 7.76 GiB in all (estimate 4477.7 MiB; a run of that case
    with the previous, row-at-a-time compiled solve, not repeated here: traced
    peak 4456.5 MiB against its 4457.1 MiB estimate, process peak RSS 7.8 GiB).  Smaller blocks lower it (the blocks and the FFT chunk are the
    only parts that max_block_bytes controls)."""
    views = 17 * 17 * 1024 * 1024 * 3 * 4
    est = fdl.working_memory_bytes(17, 17, 1024, 1024, 20, 3)
    assert est + views < 8 * 2**30
    small = fdl.working_memory_bytes(17, 17, 1024, 1024, 20, 3, fdl.FDLParams(max_block_bytes=64 * 2**20))
    assert est - 256 * 2**20 < small < est


# ---------------------------------------------------------------- parameters
@pytest.mark.parametrize(
    "kw, name",
    [
        (dict(n_layers=0), "n_layers"),
        (dict(n_layers=2.5), "n_layers"),
        (dict(layers=()), "layers"),
        (dict(layers=(0.0, float("nan"))), "layers"),
        (dict(disparity_range=(2.0, 1.0)), "disparity_range"),
        (dict(disparity_range=(1.0,)), "disparity_range"),
        (dict(lambdas=(0.0, 0.1)), "lambdas"),
        (dict(lambdas=(1.0, -1.0)), "lambdas"),
        (dict(lambdas="big"), "lambdas"),
        (dict(pad=-1), "pad"),
        (dict(window="gauss"), "window"),
        (dict(color_space="xyz"), "color_space"),
        (dict(layer_source="gt"), "layer_source"),
        (dict(aperture_shape="star"), "aperture_shape"),
        (dict(aperture_shape="polygon", blades=2), "blades"),
        (dict(max_block_bytes=0), "max_block_bytes"),
        (dict(workers=0), "workers"),
    ],
)
def test_bad_parameters_name_themselves(kw, name):
    with pytest.raises(ValueError, match=name):
        fdl.FDLParams(**kw)


def test_missing_disparity_range_is_a_clear_error():
    """Uniform layers need a range; the default calibration needs none (black views: the
    calibration has nothing to fit and leaves the layers where they start)."""
    lf = lfbench.LightField(np.zeros((3, 3, 16, 16, 3), np.float32))
    with pytest.raises(ValueError, match="disparity_range"):
        lfbench.refocus(lf, "fdl", focus=0.0, aperture=1.0, layer_source="disparity")
    for kw in (dict(disparity_range=(-1, 1), n_layers=3), {}):
        img = lfbench.refocus(lf, "fdl", focus=0.0, aperture=1.0, **kw)
        assert img.shape == (16, 16, 3) and np.isfinite(img).all()


def test_registered_two_phase():
    spec = lfbench.METHODS.get("fdl")
    assert spec.two_phase and spec.needs.value == "none"  # as the toolbox: layers calibrated from the views
    assert lfbench.METHODS.get("fdl_tuned").needs.value == "optional"  # the disparity source sets its layers' range
    lf = plane_lightfield(3, 3, 32, 32, d=0.5)
    r = lfbench.refocus_timed(lf, "fdl_tuned", focus=0.5, aperture=1.0, **fdl.TUNED_PARAMS)
    assert r.prepare_seconds > 0 and r.render_seconds > 0


def test_regulariser_matches_toolbox_form():
    """Eq. 3 by hand for d = (-1, 0, 1), N = 25, lambdas (1, 0.1) at w = (0.1, 0.2):
    lam1' = 0.005 * 25 * 3 = 0.375, lam2' = 0.1 * 50 * 25 * 3 = 375, |w|^4 = 0.05^2,
    (d' - d'_0)^4 = (1, 0, 1): diagonal (1.3125, 0.375, 1.3125).  The disparity
    normalisation to a range of 2 makes it invariant to scaling d."""
    g = fdl.regulariser(np.array([0.1]), np.array([0.2]), [-1.0, 0.0, 1.0], (1.0, 0.1), 25)
    np.testing.assert_allclose(g[0, 0], [1.3125, 0.375, 1.3125], rtol=1e-12)
    g10 = fdl.regulariser(np.array([0.1]), np.array([0.2]), [-10.0, 0.0, 10.0], (1.0, 0.1), 25)
    np.testing.assert_allclose(g10, g, rtol=1e-12)
    one = fdl.regulariser(np.array([0.3]), np.array([0.0]), [0.7], (2.0, 0.1), 4)
    np.testing.assert_allclose(one[0, 0], [2.0 * 0.005 * 4 * 1], rtol=1e-12)  # a single layer: l2 term only


def test_view_mean_is_the_float64_mean_for_contiguous_and_strided_views():
    """m of Eq. 1 by column sums (contiguous views) or np.mean (a strided view, not copied): both the mean."""
    from lfbench_methods.fdl import spectra

    rng = np.random.default_rng(5)
    wide = rng.random((3, 2, 9, 14, 3), dtype=np.float32)
    strided = wide[:, :, :, ::2]
    contiguous = np.ascontiguousarray(strided)
    expected = strided.astype(np.float64).mean(axis=(0, 1, 2, 3))
    for v in (strided, contiguous):
        assert np.allclose(spectra.view_mean(v, "linear"), expected, rtol=1e-7, atol=0)
    bad = contiguous.copy()
    bad[1, 1, 4, 3, 2] = np.inf
    with pytest.raises(ValueError, match="NaN or Inf"):
        spectra.view_mean(bad, "linear")
