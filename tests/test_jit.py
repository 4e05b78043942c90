"""The compiled kernels (lfbench.ops.jit) against their numpy references (the plain numpy path is the reference:
the warp and the bin index exactly, sums to float32 rounding, whole methods within 1e-4)."""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pytest

from lfbench.ops import jit
from lfbench.ops.defocus import bin_codes, code_boxes
from lfbench.ops.forward_warp import warp_disparity_reference
from lfbench.ops.masked_blur import CopyPlacement, ViewPixels
from lfbench.ops.shift import sample_shifted

pytestmark = pytest.mark.skipif(jit.numba is None, reason="numba is not installed")


def _scene_disparity(seed: int, shape=(61, 73)) -> np.ndarray:
    """A ramp background, a nearer square and speckle: occlusions, disocclusions and cracks when warped."""
    rng = np.random.default_rng(seed)
    H, W = shape
    D = np.linspace(-2.3, 0.7, W)[None, :] + np.zeros((H, 1))
    D[H // 4 : H // 2, W // 3 : 2 * W // 3] = 3.1
    D += 0.05 * rng.standard_normal(shape)
    return D


@pytest.mark.parametrize("offset,shift", [((0, 0), (0, 0)), ((2, -1), (1, 0)), ((0, 1), (0, 0)), ((-2, -2), (-1, -1)),
                                          ((1, 2), (3, -2)), ((-4, 0), (2, 0)), ((3, 3), (0, 0))])
@pytest.mark.parametrize("seed", [0, 1])
def test_compiled_warp_equals_reference(offset, shift, seed):
    D = _scene_disparity(seed)
    ref = warp_disparity_reference(D, offset, shift)
    got = jit.warp_disparity(D, offset, shift)
    assert np.array_equal(ref, got)
    assert np.isfinite(got).all()


def test_compiled_warp_rounds_ties_as_the_reference():
    """Half-pixel landings (planes at d = 0.5 and 1.5, odd offsets) round half to even in both."""
    D = np.full((30, 34), 0.5)
    D[8:20, 10:22] = 1.5
    for offset in ((1, 0), (0, -1), (3, 1), (-1, -3)):
        assert np.array_equal(warp_disparity_reference(D, offset, (0, 0)), jit.warp_disparity(D, offset, (0, 0)))


def test_compiled_warp_fills_holes_along_both_axes():
    """A large offset empties whole lines: the first fill leaves holes, the second (and the centre fallback) fill them."""
    D = _scene_disparity(3, (20, 24)) * 4
    ref = warp_disparity_reference(D, (5, 4), (0, 0))
    assert np.array_equal(ref, jit.warp_disparity(D, (5, 4), (0, 0)))


@pytest.mark.parametrize("aperture,bin_px,focus", [(2.0, 1.0, 0.0), (1.0, 1.0, 0.41), (4.0, 0.5, -0.3), (0.5, 2.0, 1.0)])
def test_compiled_view_codes_equal_the_warped_maps_labels(aperture, bin_px, focus):
    """A view's codes carried through the compiled warp = the reference's warped map labelled afresh, values
    on the bins' edges included (the half-open rule decides them)."""
    D = _scene_disparity(2)
    t, w = 1 / (2 * aperture), bin_px / aperture
    edges = focus + np.array([t, t + w, t + 3 * w, -t, -(t + 2 * w)])
    D.flat[: len(edges)] = edges
    centre = bin_codes(D, focus, aperture, bin_px=bin_px)
    assert len(np.unique(centre)) >= 4
    for offset, shift in (((0, 0), (0, 0)), ((2, -1), (1, 0)), ((-1, 3), (0, -2)), ((5, 4), (0, 0))):
        got = np.full(D.shape, -9, np.int16)
        jit.warp_codes(D, centre, offset, shift, got)
        ref = bin_codes(warp_disparity_reference(D, offset, shift), focus, aperture, bin_px=bin_px)
        assert np.array_equal(got, ref), (offset, shift)


def test_compiled_code_boxes_equal_reference(reference):
    rng = np.random.default_rng(7)
    codes = rng.integers(-3, 6, (33, 47)).astype(np.int16)  # below -1: in no bin
    codes[:, 30:] = 2  # long runs
    codes[codes == 4] = 3  # a code with no pixels
    got = code_boxes(codes, 7)  # codes 6 and 7: none either
    with reference:
        ref = code_boxes(codes, 7)
    assert np.array_equal(got[0], ref[0]) and np.array_equal(got[1], ref[1])
    for c in range(-1, 8):
        y, x = np.nonzero(codes == c)
        r0, r1, c0, c1 = got[0][c + 1]
        assert got[1][c + 1] == len(y)
        if len(y):
            assert (r0, r1, c0, c1) == (y.min(), y.max() + 1, x.min(), x.max() + 1)
        else:
            assert r0 >= r1


def test_scatter_taps_equals_add_at():
    rng = np.random.default_rng(2)
    ch, cw, K = 23, 31, 400
    yc, xc = rng.integers(0, ch, K), rng.integers(0, cw, K)  # repeated pixels too
    vals = rng.random((K, 4)).astype(np.float32)
    k = rng.random((5, 5)) * (rng.random((5, 5)) > 0.4)
    flat = np.zeros((ch * cw, 4), np.float32)
    jit.scatter_taps(flat, ch, cw, yc, xc, vals, k)
    ref = np.zeros((ch * cw, 4), np.float64)
    for ty, tx in np.argwhere(k > 0):  # out(x + u) += k(u) vals(x), outside the crop dropped
        yy, xx = yc + ty - 2, xc + tx - 2
        ok = (yy >= 0) & (yy < ch) & (xx >= 0) & (xx < cw)
        np.add.at(ref, yy[ok] * cw + xx[ok], k[ty, tx] * vals[ok])
    assert np.abs(flat - ref).max() <= 1e-5 * ref.max()


def test_gather_into_crop_equals_reference_gather(reference):
    rng = np.random.default_rng(4)
    views = rng.random((3, 40, 50, 3)).astype(np.float32)
    idx = np.sort(rng.choice(40 * 50, 600, replace=False))
    pix = [(idx // 50, idx % 50, rng.random(600).astype(np.float32)) for _ in range(3)]
    place = CopyPlacement(np.array([[0, 0], [3, -2], [-5, 7]]), np.array([[0, 0], [1, 1], [-1, 0]]))
    box = (4, 33, 6, 44)
    for n in range(3):
        got = ViewPixels(pix).gather(n, views, place, box)
        with reference:
            ref = ViewPixels(pix).gather(n, views, place, box)
        for a, b in zip(got, ref):
            assert np.array_equal(a, b)


def test_premultiplied_and_add_rows():
    rng = np.random.default_rng(5)
    view = rng.random((9, 11, 3)).astype(np.float32)
    idx = rng.choice(99, 40, replace=False)
    wv = rng.random(40).astype(np.float32)
    got = jit.premultiplied(view, idx, wv)
    assert np.array_equal(got[:, :3], view.reshape(-1, 3)[idx] * wv[:, None]) and np.array_equal(got[:, 3], wv)
    buf = np.zeros((99, 4), np.float32)
    rep = np.concatenate([idx, idx[:10]])  # repeated rows are summed, as np.add.at
    vals = rng.random((50, 4)).astype(np.float32)
    jit.add_rows(buf, rep, vals)
    ref = np.zeros((99, 4), np.float32)
    np.add.at(ref, rep, vals)
    assert np.allclose(buf, ref, rtol=1e-6, atol=0)


@pytest.mark.parametrize("lvl", [1, 2, 3])
@pytest.mark.parametrize("a", [(0.3, -2.7), (5.0, 1.25), (-3.99, 0.001), (2.0, 3.0)])
def test_aligned_level_pixels_equals_reference(lvl, a, reference):
    from lfbench_methods.spatio_angular import multiscale

    rng = np.random.default_rng(lvl)
    view = rng.random((60, 90, 3)).astype(np.float32)
    idx = np.sort(rng.choice(60 * 90, 1500, replace=False))
    got = multiscale.aligned_level_pixels(idx, view, lvl, np.array(a))
    with reference:
        ref = multiscale.aligned_level_pixels(idx, view, lvl, np.array(a))
    assert np.array_equal(got[0], ref[0]) and np.array_equal(got[1], ref[1])
    assert np.abs(got[2] - ref[2]).max() <= 1e-6


@pytest.mark.parametrize("border", ["edge", "zero", "reflect"])
@pytest.mark.parametrize("shape", [(7, 9), (7, 9, 3), (6, 5, 1), (5, 8, 4), (4, 6, 5)])
def test_integer_shifts_equal_the_numpy_taps(border, shape):
    rng = np.random.default_rng(len(shape))
    img = rng.random(shape).astype(np.float32)
    for dy in (-10, -7, -3, 0, 1, 4, 9, 12):
        for dx in (-9, -1, 0, 2, 5, 8, 11):
            for interp in ("nearest", "bilinear", "bicubic"):
                a = sample_shifted(img, dy, dx, interpolation=interp, border=border, backend="numpy")
                b = sample_shifted(img, dy, dx, interpolation=interp, border=border)
                assert a.shape == b.shape and np.array_equal(a, b), (dy, dx, interp)


def test_map_threads_keeps_order():
    items = list(range(17))
    assert jit.map_threads(lambda x: x * x, items) == [x * x for x in items]


def _ramp_lightfield(views: int = 5, size: int = 72):
    """Textured slanted plane before a farther square: many bins, fractional disparities, occlusions."""
    from lfbench import LightField

    rng = np.random.default_rng(11)
    c = (views - 1) // 2
    H = W = size
    tex = rng.random((H + 40, W + 40, 3)).astype(np.float32)
    D = np.linspace(-3.2, 2.9, W)[None, :].repeat(H, 0)
    D[20:45, 25:50] = -3.6
    yy, xx = np.mgrid[0:H, 0:W].astype(np.float32)
    import cv2

    out = np.empty((views, views, H, W, 3), np.float32)
    for i in range(views):
        for j in range(views):
            # backward warp of the centre's texture by its own disparity (approximate views: enough for equality)
            my = (yy + 20 + (i - c) * D).astype(np.float32)
            mx = (xx + 20 + (j - c) * D).astype(np.float32)
            out[i, j] = cv2.remap(tex, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
    disp = np.broadcast_to(D.astype(np.float32), (views, views, H, W)).copy()
    return LightField.from_arrays(out, disparity=disp)


def _refocus_both_paths(method: str, reference, focus: float, **changes):
    """(compiled, numpy reference) images of `method` (its default parameters with `changes`) on the ramp field."""
    from lfbench.refocusing.registry import METHODS
    from lfbench.refocusing.request import make_request, run_method

    lf = _ramp_lightfield()
    spec = METHODS.get(method)
    params = dataclasses.replace(spec.make_params(), **changes)
    req = make_request(lf, spec, focus=focus, aperture=2.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        got = run_method(spec, lf, req, params).image
        with reference:
            ref = run_method(spec, lf, req, params).image
    return got, ref


@pytest.mark.parametrize("method", ["spatio_angular", "spatio_angular_ms", "spatio_angular_paper", "spatio_angular_paper_ms"])
@pytest.mark.parametrize("focus", [0.0, 0.41])
def test_methods_compiled_equal_numpy_reference(method, focus, reference):
    """Whole refocuses on the compiled kernels against the numpy path: max abs diff <= 1e-4."""
    # spatio_angular_ms: levels 1 and 2 (the default cell bound keeps this field at level 0)
    got, ref = _refocus_both_paths(method, reference, focus, **({"max_cell_px": 1.5} if method == "spatio_angular_ms" else {}))
    assert np.abs(got - ref).max() <= 1e-4
    assert np.abs(ref).max() > 0.1  # not an empty image on both paths


def test_scatter_taps_split_over_threads_is_bit_identical(monkeypatch):
    """The row split (two threads) adds the same terms in the same order as one thread: equal bits."""
    rng = np.random.default_rng(8)
    ch, cw, K = 300, 220, 40000
    order = np.sort(rng.choice(ch * cw, K, replace=False))
    yc, xc = order // cw, order % cw
    vals = rng.random((K, 4)).astype(np.float32)
    k = rng.random((6, 6)) * (rng.random((6, 6)) > 0.3)
    outs = []
    for n in (1, 2, 3):
        monkeypatch.setattr(jit, "threads", lambda n=n: n)
        for ys, xs in ((yc, xc), (yc[::-1], xc[::-1])):  # sorted rows, and not
            flat = np.zeros((ch * cw, 4), np.float32)
            jit.scatter_taps(flat, ch, cw, ys, xs, vals if ys is yc else vals[::-1], k)
            outs.append(flat)
    for o in outs[2::2]:
        assert np.array_equal(o, outs[0])
    for o in outs[3::2]:
        assert np.array_equal(o, outs[1])
    assert np.allclose(outs[0], outs[1], rtol=1e-5, atol=1e-6)


def test_gather_scatter_equals_gather_then_scatter(monkeypatch):
    """The fused pass gives the bits of the two steps, on one thread and on the row split."""
    rng = np.random.default_rng(9)
    view = rng.random((120, 90, 3)).astype(np.float32)
    idx = np.sort(rng.choice(120 * 90, 5000, replace=False))
    y, x, wv = idx // 90, idx % 90, rng.random(5000).astype(np.float32)
    k = rng.random((5, 5)) * (rng.random((5, 5)) > 0.3)
    ch, cw, dy, dx = 100, 80, -7, 4  # some pixels land outside the crop
    yc, xc, vals = jit.gather_into_crop(view, y, x, wv, dy, dx, ch, cw)
    monkeypatch.setattr(jit, "PARALLEL_MIN_WORK", 0)
    for n in (1, 2):
        monkeypatch.setattr(jit, "threads", lambda n=n: n)
        two = np.zeros((ch * cw, 4), np.float32)
        jit.scatter_taps(two, ch, cw, yc, xc, vals, k)
        one = np.zeros((ch * cw, 4), np.float32)
        jit.gather_scatter(one, ch, cw, view, (y, x, wv), (dy, dx), k)
        assert np.array_equal(one, two) and one.any()


@pytest.mark.parametrize("method,extra", [("fdl_tuned", {}), ("fdl_tuned", {"lambdas": (1.0, 0.1)}), ("fdl", {})])
def test_fdl_compiled_solve_equals_numpy_reference(method, extra, reference):
    """FDL's per-frequency solve (Eq. 2, real Gram) compiled against the batched LAPACK reference, whole refocus."""
    got, ref = _refocus_both_paths(method, reference, 0.41, **extra)
    assert np.abs(got - ref).max() <= 1e-4
    assert np.abs(ref).max() > 0.1


@pytest.mark.parametrize("denominator", ["alpha_F", "one"])
@pytest.mark.parametrize("foreground_alpha", ["coverage", "binary"])
def test_composite_compiled_equals_reference(denominator, foreground_alpha, reference):
    """Eq. 12 in one compiled pass against the numpy reference, on the cases its branches split:
    pixels in focus (a_F = 1, D on the threshold too), no light (denominators 0), foreground masses 0, <1, >1."""
    from lfbench.core.rules import in_focus_threshold
    from lfbench.ops.composite import composite

    rng = np.random.default_rng(11)
    H, W = 37, 41
    centre = rng.random((H, W, 3), np.float32)
    D = rng.uniform(-2, 2, (H, W))
    thr = in_focus_threshold(2.0)
    D[:3] = 0.3 + thr  # exactly on a_F's threshold
    D[3:6] = 0.3
    db = rng.random((H, W)).astype(np.float32)
    db[6:9] = 0.0  # no background light
    nb = (rng.random((H, W, 3)) * db[..., None]).astype(np.float32)
    df = rng.uniform(0, 1.3, (H, W)).astype(np.float32)
    df[9:12] = 0.0
    df[12:15] = 5e-7  # under the 1e-6 floor
    nf = (rng.random((H, W, 3)) * df[..., None]).astype(np.float32)
    kw = dict(denominator=denominator, foreground_alpha=foreground_alpha)
    got = composite(centre, D, 0.3, 2.0, (nb, db), (nf, df), **kw)
    with reference:
        ref = composite(centre, D, 0.3, 2.0, (nb, db), (nf, df), **kw)
    assert got.dtype == ref.dtype == np.float32 and got.shape == ref.shape
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-6)
    assert np.isfinite(got).all()


@pytest.mark.parametrize("shape,level,channels", [((64, 48), 1, 3), ((37, 29), 2, 3), ((5, 3), 3, 1), ((1, 1), 1, 3),
                                                  ((33, 70), 1, 1)])
def test_upsample_add_equals_reference_bit_for_bit(shape, level, channels, reference):
    from lfbench.ops.pyramid import level_shape, upsample_add

    rng = np.random.default_rng(level)
    a = rng.standard_normal((*level_shape(shape, level), channels)).astype(np.float32)
    base = rng.standard_normal((*shape, channels)).astype(np.float32)
    got = base.copy()
    upsample_add(got, a, level)
    ref = base.copy()
    with reference:
        upsample_add(ref, a, level)
    assert np.array_equal(got, ref)
    assert not np.array_equal(got, base)


@pytest.mark.parametrize("aperture,bin_px,focus", [(2.0, 1.0, 0.0), (1.0, 1.0, 0.41), (4.0, 0.5, -0.3), (0.5, 2.0, 1.0)])
def test_compiled_bin_labels_and_bins_equal_reference(aperture, bin_px, focus, reference):
    """The centre's bin labels (and so disparity_bins' masks, boxes and mean disparities), values on the edges included."""
    from lfbench.ops.defocus import bin_labels, disparity_bins

    rng = np.random.default_rng(11)
    D = rng.uniform(-4, 4, (29, 41))
    t, w = 1 / (2 * aperture), bin_px / aperture
    D.flat[:6] = focus + np.array([t, t + w, t + 3 * w, -t, -(t + 2 * w), 0.0])
    assert np.array_equal(jit.bin_labels(D, focus, aperture, bin_px), bin_labels(D, focus, aperture, bin_px=bin_px))
    got = disparity_bins(D, focus, aperture, bin_px=bin_px)
    with reference:
        ref = disparity_bins(D, focus, aperture, bin_px=bin_px)
    assert len(got) == len(ref) > 2
    for g, r in zip(got, ref):
        assert (g.side, g.index, g.delta, g.bbox) == (r.side, r.index, r.delta, r.bbox)
        assert np.array_equal(g.mask, r.mask)


@pytest.mark.parametrize("shape", [(5, 64, 64, 3), (1, 63, 77, 3), (2, 3, 5, 7, 1), (9, 9, 4)])
def test_downsample_compiled_equals_numpy_reference(shape, reference):
    """The pyramid's 2x2 box means (odd sizes edge-padded), 1-3 levels: compiled against numpy to float32 rounding."""
    from lfbench.ops.pyramid import downsample

    a = np.random.default_rng(len(shape)).random(shape).astype(np.float32)
    for levels in (1, 2, 3):
        got = downsample(a, levels)
        with reference:
            ref = downsample(a, levels)
        assert got.shape == ref.shape and got.dtype == np.float32
        assert np.abs(got - ref).max() <= 2e-7
