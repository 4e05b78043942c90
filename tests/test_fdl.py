"""Fourier Disparity Layers (methods/fdl.py): reconstruction, refocus, degenerate input, memory.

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
from lfbench.aperture import Aperture
from lfbench.shift import shift_views

fdl = pytest.importorskip("lfbench_methods.fdl")

from .conftest import plane_lightfield  # noqa: E402


def psnr(a, b, peak=1.0):
    return 10 * np.log10(peak**2 / np.mean((np.asarray(a, np.float64) - b) ** 2))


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
    centre view's disparity map is stored so that FDL's default layer range is
    [d_back, d_front].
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


# ---------------------------------------------------------------- reconstruction
@pytest.mark.parametrize("lambdas, worst, mean", [((0.01, 0.01), 35.0, 37.0), ((1.0, 0.1), 32.0, 35.0)])
def test_reconstructs_every_view_two_planes(lambdas, worst, mean):
    """Pinhole rendering at each view (Eq. 4 with rho_A = 0) gives that view back.

    Measured (5x5, 64 px, occluding disk at +0.5 over a background at -0.5,
    20 layers): worst / mean view 36.1 / 39.2 dB at lambdas (0.01, 0.01) and
    33.7 / 37.0 dB at the toolbox's (1, 0.1).  The shortfall is the occlusion
    edge, which the linear layer model cannot fit (at +-1 px/view: 30.4 / 33.0
    dB even at lambdas 1e-6); the brief's toolbox run gave 32 / 35 dB on a
    real scene at the same two settings.
    """
    lf = two_plane_lightfield(d_back=-0.5, d_front=0.5)
    p = fdl.FDLParams(lambdas=lambdas)
    state = fdl.build_layers(lf.views, lf.view_coords, fdl.layer_disparities(lf, p), p)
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
    state = fdl.build_layers(lf.views, lf.view_coords, fdl.layer_disparities(lf, p), p)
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
    p = fdl.FDLParams(n_layers=12, lambdas=(0.01, 0.01))
    state = fdl.build_layers(lf.views, lf.view_coords, fdl.layer_disparities(lf, p), p)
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
    state = fdl.build_layers(lf.views, lf.view_coords, fdl.layer_disparities(lf, p), p)
    assert state.padded_shape == (45, 50)
    assert _reconstruction_psnr(lf, state, _margin(lf, [0.6])).min() >= 45.0


def test_reconstruction_srgb_space():
    lf = two_plane_lightfield(3, 3, 48, 48, d_back=-0.5, d_front=0.5)
    p = fdl.FDLParams(color_space="srgb", n_layers=8, lambdas=(0.01, 0.01))
    state = fdl.build_layers(lf.views, lf.view_coords, fdl.layer_disparities(lf, p), p)
    assert _reconstruction_psnr(lf, state, _margin(lf, [-0.5, 0.5])).min() >= 35.0


def _render_lightfield():
    try:
        from lfbench.render import render_lightfield
    except Exception as e:  # the renderer is built in parallel (issue 2)
        pytest.skip(f"lfbench.render is not available yet: {type(e).__name__}: {e}")
    return render_lightfield


@pytest.mark.parametrize("lambdas, worst", [((0.01, 0.01), 35.0), ((1.0, 0.1), 32.0)])
def test_reconstructs_rendered_scene(lambdas, worst):
    """The built-in "planes" scene, 5x5 at 128 px (Mitsuba, cached after the first run).

    Measured (disparity -0.37 .. 0.29, 20 layers): worst / mean view 36.4 /
    37.9 dB at lambdas (0.01, 0.01), 33.0 / 35.4 dB at the toolbox's (1, 0.1).
    """
    render_lightfield = _render_lightfield()
    try:
        lf = render_lightfield("planes", views=5, size=128, progress=False)
    except (TypeError, KeyError, ValueError, FileNotFoundError) as e:
        pytest.skip(f"render_lightfield('planes', views=5, size=128) is not available: {type(e).__name__}: {e}")
    if lf.centre_disparity is None:
        pytest.skip("the rendered light field has no disparity for the default layer range")
    p = fdl.FDLParams(lambdas=lambdas)
    state = fdl.build_layers(lf.views, lf.view_coords, fdl.layer_disparities(lf, p), p)
    ps = _reconstruction_psnr(lf, state, _margin(lf, lf.disparity_range()))
    assert ps.min() >= worst, ps.round(1)


# ---------------------------------------------------------------- refocus
def test_plane_at_focus_returns_centre_view():
    """A plane refocused at its own disparity is the centre view, whatever the aperture.

    With lam1 = 1e-4 the interior error is 4e-5 (measured).  At the toolbox's
    lam1 = 1 the l2 term biases every layer by 1/(1 + 0.005 lam1) (DC gain of
    Eq. 2-3 for coincident columns), 0.5 % of the value, which is why this
    algebraic check uses a small lam1.
    """
    lf = plane_lightfield(5, 5, 64, 64, d=1.5)
    m = _margin(lf, [1.5])
    for radius in (0.5, 2.0):
        img = lfbench.refocus(lf, "fdl", focus=1.5, aperture=radius, lambdas=(1e-4, 0.1))
        assert np.abs(img - lf.centre)[m:-m, m:-m].max() < 1e-3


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

    Measured (interior PSNR against SAS): disk 45.2 dB, triangle 41.3 dB; the
    triangle turned upside down (rotation pi, what a flipped sign of
    (d_F - d_k) in Eq. 4 would render) 39.8 dB: worse, deterministically, but
    only by 1.4 dB because the texture is smooth.
    """
    lf = two_plane_lightfield(9, 9, 64, 64, d_back=-0.4, d_front=0.4)
    m = _margin(lf, [0.4]) + 4
    kw = dict(aperture_shape=ap.shape, blades=ap.blades, rotation=ap.rotation)
    img = lfbench.refocus(lf, "fdl", focus=-0.4, aperture=4.0, **kw)
    ref = _sas(lf, -0.4, 4.0, ap)
    assert psnr(img[m:-m, m:-m], ref[m:-m, m:-m]) >= 35.0
    if ap.shape == "polygon":
        bad = lfbench.refocus(lf, "fdl", focus=-0.4, aperture=4.0, aperture_shape="polygon", blades=3, rotation=math.pi)
        assert psnr(bad[m:-m, m:-m], ref[m:-m, m:-m]) < psnr(img[m:-m, m:-m], ref[m:-m, m:-m]) - 1.0


def test_dense_grid_matches_registered_sas():
    if "sas" not in lfbench.METHODS:
        pytest.skip("method 'sas' is not registered yet (methods/sas.py is written in parallel)")
    lf = two_plane_lightfield(9, 9, 64, 64, d_back=-0.4, d_front=0.4)
    m = _margin(lf, [0.4]) + 4
    img = lfbench.refocus(lf, "fdl", focus=-0.4, aperture=4.0)
    ref = lfbench.refocus(lf, "sas", focus=-0.4, aperture=4.0)  # measured 47.2 dB
    assert psnr(img[m:-m, m:-m], ref[m:-m, m:-m]) >= 35.0


def test_off_centre_refocus_position():
    """Refocus at a non-view position (i_r, j_r) = (1.5, 2.5) equals SAS about that point."""
    lf = two_plane_lightfield(7, 7, 64, 64, d_back=-0.4, d_front=0.4)
    c = (2.5, 3.5)
    m = _margin(lf, [0.4]) + 4
    img = lfbench.refocus(lf, "fdl", focus=0.4, aperture=2.0, centre=c)
    off = lf.view_offsets(c)
    sel = Aperture().contains(off[..., 0], off[..., 1], 2.0)
    ref = shift_views(lf.views, off, 0.4, interpolation="fourier", border="reflect")[sel].mean(0)
    assert psnr(img[m:-m, m:-m], ref[m:-m, m:-m]) >= 35.0


# ---------------------------------------------------------------- degenerate input
def _build(lf, **kw):
    p = fdl.FDLParams(**kw)
    return fdl.build_layers(lf.views, lf.view_coords, fdl.layer_disparities(lf, p), p)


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
    np.testing.assert_allclose(fdl.layer_disparities(lf, fdl.FDLParams()), [0.7], rtol=1e-6)


# ---------------------------------------------------------------- memory
def test_block_rows_small_case():
    # per frequency 8 (2 N K + 3 K^2 + 4 K C) = 8 (24 + 27 + 36) = 696 bytes; 6 columns per row.
    assert fdl.solve_block_rows(10, 6, 4, 3, 3, 2 * 6 * 696) == 2
    assert fdl.solve_block_rows(10, 6, 4, 3, 3, 2 * 6 * 696 - 1) == 1
    assert fdl.solve_block_rows(10, 6, 4, 3, 3, 1) == 1  # never zero rows
    assert fdl.solve_block_rows(10, 6, 4, 3, 3, 10**12) == 10  # never more than there are


def test_blocked_equals_unblocked():
    lf = two_plane_lightfield(3, 3, 32, 32)
    one = _build(lf, n_layers=6, max_block_bytes=1, workers=1)  # one row per block
    two = _build(lf, n_layers=6, max_block_bytes=1000, workers=2)  # threaded small blocks
    full = _build(lf, n_layers=6, max_block_bytes=2**40, workers=1)  # a single block
    np.testing.assert_allclose(one.spectra, full.spectra, rtol=0, atol=1e-4 * np.abs(full.spectra).max())
    np.testing.assert_allclose(two.spectra, full.spectra, rtol=0, atol=1e-4 * np.abs(full.spectra).max())


def test_working_memory_estimate_bounds_the_build_and_17x17_1024_fits():
    lf = two_plane_lightfield(4, 4, 48, 48)
    p = fdl.FDLParams(n_layers=8, max_block_bytes=2**20)
    d = fdl.layer_disparities(lf, p)
    tracemalloc.start()
    try:
        fdl.build_layers(lf.views, lf.view_coords, d, p)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak <= fdl.working_memory_bytes(4, 4, 48, 48, 8, 3, p) * 1.5
    # The target case: 17x17 views of 1024^2 with 20 layers, input (3.6 GiB) included.
    est = fdl.working_memory_bytes(17, 17, 1024, 1024, 20, 3) + 17 * 17 * 1024 * 1024 * 3 * 4
    assert est < 8 * 2**30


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
    lf = lfbench.LightField(np.zeros((3, 3, 16, 16, 3), np.float32))
    with pytest.raises(ValueError, match="disparity_range"):
        lfbench.refocus(lf, "fdl", focus=0.0, aperture=1.0)
    img = lfbench.refocus(lf, "fdl", focus=0.0, aperture=1.0, disparity_range=(-1, 1), n_layers=3)
    assert img.shape == (16, 16, 3) and np.isfinite(img).all()


def test_registered_two_phase():
    spec = lfbench.METHODS.get("fdl")
    assert spec.two_phase and spec.needs.value == "none"
    lf = plane_lightfield(3, 3, 32, 32, d=0.5)
    r = lfbench.refocus_timed(lf, "fdl", focus=0.5, aperture=1.0)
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
