"""One compiled pass for a level's (bin, view) pairs (lfbench/ops/layer_pass.py) against a plain np.add.at scatter."""

from __future__ import annotations

import numpy as np
import pytest

from lfbench.ops import jit, layer_pass
from lfbench.ops.defocus import bin_codes

pytestmark = pytest.mark.skipif(not jit.enabled(), reason="the pass is compiled (numba) only")

H, W, N = 61, 73, 4
FOCUS, APERTURE = 0.0, 1.0


def _view_bins(rng) -> tuple[layer_pass.PixelBins, list[dict]]:
    """Each view's pixels by bin: a disparity ramp along x (runs of consecutive pixels) with 10 % of the
    pixels set at random (isolated pixels and short runs), binned as the filter bins them; and per view
    ``{code: its pixels, ascending}`` for the reference."""
    maps, codes = [], []
    for n in range(N):
        D = np.broadcast_to(np.linspace(-3, 3, W), (H, W)).copy() + 0.3 * n
        salt = rng.random((H, W)) < 0.1
        D[salt] = rng.uniform(-3, 3, int(salt.sum()))
        c = bin_codes(D, FOCUS, APERTURE)
        maps.append(c)
        codes.append({int(k): np.flatnonzero(c.ravel() == k) for k in np.unique(c) if k >= 0})
    return layer_pass.PixelBins.from_codes(np.stack(maps)), codes


def _kernel(rng):
    """A centred kernel of odd side 1..7 with some zero taps, or None (a view without mass)."""
    if rng.random() < 0.1:
        return None
    n = int(rng.choice([1, 3, 5, 7]))
    k = rng.random((n, n)) * (rng.random((n, n)) > 0.3)
    k[n // 2, n // 2] = 0.5
    return k


def _reference(views, pairs):
    """sum over pairs: out(x + move + u) += k(u) (I(x), 1), a pixel moved outside the image not read."""
    out = {s: np.zeros((H * W, 4)) for s in (-1, 1)}
    for side, pix, kernels, moves in pairs:
        for n, k in enumerate(kernels):
            idx = pix[n]
            if k is None or len(idx) == 0:
                continue
            y, x = idx // W + moves[n, 0], idx % W + moves[n, 1]
            ok = (y >= 0) & (y < H) & (x >= 0) & (x < W)
            vals = np.concatenate([views[n].reshape(-1, 3)[idx[ok]], np.ones((int(ok.sum()), 1))], axis=1)
            h = k.shape[0] // 2
            for ty, tx in np.argwhere(k > 0):
                yy, xx = y[ok] + ty - h, x[ok] + tx - h
                inb = (yy >= 0) & (yy < H) & (xx >= 0) & (xx < W)
                np.add.at(out[side], yy[inb] * W + xx[inb], k[ty, tx] * vals[inb])
    return out


def _pairs(rng, codes):
    all_codes = sorted({c for d in codes for c in d})
    pairs = []
    for c in all_codes:
        kernels = [_kernel(rng) for _ in range(N)]
        moves = rng.integers(-9, 10, (N, 2))  # some pixels leave the image
        pairs.append((1 if c % 2 else -1, c, [d.get(c, np.zeros(0, np.int32)) for d in codes], kernels, moves))
    return pairs


def _run(views, bins, pairs):
    one = layer_pass.ScatterPass(views, bins)
    for side, code, _, kernels, moves in pairs:
        one.add_bin(side, code, kernels, moves)
    bg = (np.zeros((H, W, 3), np.float32), np.zeros((H, W), np.float32))
    fg = (np.zeros((H, W, 3), np.float32), np.zeros((H, W), np.float32))
    one.run(bg, fg)
    return bg, fg


def test_pass_equals_a_plain_scatter():
    rng = np.random.default_rng(3)
    views = rng.random((N, H, W, 3)).astype(np.float32)
    bins, codes = _view_bins(rng)
    pairs = _pairs(rng, codes)
    bg, fg = _run(views, bins, pairs)
    ref = _reference(views, [(s, p, k, m) for s, _, p, k, m in pairs])
    for (num, den), side in ((bg, -1), (fg, 1)):
        r = ref[side].reshape(H, W, 4)
        assert r[..., 3].max() > 1  # several pairs overlap
        assert np.abs(num - r[..., :3]).max() <= 1e-5 * r[..., :3].max()
        assert np.abs(den - r[..., 3]).max() <= 1e-5 * r[..., 3].max()


def test_pass_is_bit_identical_whatever_the_threads(monkeypatch):
    rng = np.random.default_rng(5)
    views = rng.random((N, H, W, 3)).astype(np.float32)
    bins, codes = _view_bins(rng)
    pairs = _pairs(rng, codes)
    monkeypatch.setattr(jit, "PARALLEL_MIN_WORK", 0)
    outs = []
    for n in (1, 2, 3):
        monkeypatch.setattr(jit, "threads", lambda n=n: n)
        outs.append(_run(views, bins, pairs))
    for o in outs[1:]:
        for a, b in zip(o, outs[0]):
            assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    assert outs[0][0][1].any() and outs[0][1][1].any()


def test_value_pass_equals_a_plain_scatter(monkeypatch):
    """Given values (the multi-scale filter's aligned level pixels): rows of runs and single pixels, some
    outside the level image, moved, through kernels of several sizes; on one thread and on the row split."""
    rng = np.random.default_rng(7)
    h, w = 40, 52
    jobs = []
    for side in (-1, 1, -1):
        y, x = np.nonzero(rng.random((h + 6, w + 6)) < 0.6)  # rows of runs, y sorted and x ascending
        y, x = y - 3, x - 3  # some outside the image
        vals = rng.random((len(y), 4)).astype(np.float32)
        k = _kernel(rng)
        k = k if k is not None else np.ones((3, 3))
        jobs.append((side, (y, x, vals), k, rng.integers(-5, 6, 2)))
    ref = {s: np.zeros((h * w, 4)) for s in (-1, 1)}
    for side, (y, x, vals), k, move in jobs:
        yy0, xx0 = y + move[0], x + move[1]
        ok = (yy0 >= 0) & (yy0 < h) & (xx0 >= 0) & (xx0 < w)  # moved outside: not read
        hk = k.shape[0] // 2
        for ty, tx in np.argwhere(k > 0):
            yy, xx = yy0[ok] + ty - hk, xx0[ok] + tx - hk
            inb = (yy >= 0) & (yy < h) & (xx >= 0) & (xx < w)
            np.add.at(ref[side], yy[inb] * w + xx[inb], k[ty, tx] * vals[ok][inb])
    monkeypatch.setattr(jit, "PARALLEL_MIN_WORK", 0)
    outs = []
    for n in (1, 2):
        monkeypatch.setattr(jit, "threads", lambda n=n: n)
        one = layer_pass.ValuePass((h, w))
        for side, pixels, k, move in jobs:
            one.add(side, pixels, k, move)
        bg = (np.zeros((h, w, 3), np.float32), np.zeros((h, w), np.float32))
        fg = (np.zeros((h, w, 3), np.float32), np.zeros((h, w), np.float32))
        one.run(bg, fg)
        outs.append((bg, fg))
        for (num, den), side in ((bg, -1), (fg, 1)):
            r = ref[side].reshape(h, w, 4)
            assert np.abs(num - r[..., :3]).max() <= 1e-5 * r.max() and np.abs(den - r[..., 3]).max() <= 1e-5 * r.max()
    for a, b in zip(outs[0], outs[1]):
        assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])


def test_shared_bins_list_each_bins_pixels_for_every_view():
    rng = np.random.default_rng(11)
    codes = rng.integers(-3, 6, (23, 31))  # below -1: in no bin, as -1
    shared = layer_pass.PixelBins.shared(codes)
    flat = codes.ravel()
    for c in range(-1, 6):
        want = np.flatnonzero(np.maximum(flat, -1) == c)
        assert np.array_equal(shared.pixels(0, c), want) and shared.count(0, c) == len(want)
        assert np.array_equal(shared.pixels(3, c), want) and shared.box(3, c) == shared.box(0, c)  # every view alike
    assert shared.box(0, 9) is None and shared.pixels(0, 9).size == 0  # a bin past the last has no pixels


def test_pixel_bins_boxes_hold_their_pixels_and_empty_bins_have_none():
    rng = np.random.default_rng(14)
    maps = np.full((3, 20, 25), -1, np.int16)
    maps[0, 3:7, 10:12] = 2
    maps[1, 15, 0] = 2
    maps[1, 0:2, 20:25] = 0
    maps[2][rng.random((20, 25)) < 0.2] = 1
    bins = layer_pass.PixelBins.from_codes(maps)
    assert bins.box(0, 2) == (3, 7, 10, 12) and bins.count(0, 2) == 8
    assert bins.box(1, 2) == (15, 16, 0, 1) and bins.box(1, 0) == (0, 2, 20, 25)
    assert bins.box(0, 0) is None and bins.box(2, 2) is None and bins.count(2, 0) == 0
    y, x = np.nonzero(maps[2] == 1)
    assert np.array_equal(bins.pixels(2, 1), y * 25 + x)


def test_add_masked_equals_the_views_values_listed_by_hand():
    """One soft mask for every view: (I_n x alpha, alpha) at its pixels, unmoved; the budget refuses."""
    rng = np.random.default_rng(12)
    h, w = 30, 26
    views = rng.random((3, h, w, 3)).astype(np.float32)
    alpha = np.where(rng.random((h, w)) < 0.4, rng.random((h, w)), 0).astype(np.float32)
    box = (2, 27, 3, 24)
    alpha[:box[0]] = alpha[box[1]:] = 0
    alpha[:, :box[2]] = alpha[:, box[3]:] = 0
    kernels = [np.ones((3, 3)) / 9, None, np.pad(np.ones((1, 1)), 1)]
    by_mask = layer_pass.ValuePass((h, w))
    assert not by_mask.add_masked(1, views, (alpha, box), kernels, budget=100)
    assert len(by_mask) == 0
    assert by_mask.add_masked(1, views, (alpha, box), kernels)
    by_hand = layer_pass.ValuePass((h, w))
    y, x = np.nonzero(alpha > 0)
    for n in (0, 2):
        vals = np.concatenate([views[n][y, x] * alpha[y, x, None], alpha[y, x, None]], axis=1)
        by_hand.add(1, (y, x, vals), kernels[n], (0, 0))
    outs = []
    for one in (by_mask, by_hand):
        bg = (np.zeros((h, w, 3), np.float32), np.zeros((h, w), np.float32))
        fg = (np.zeros((h, w, 3), np.float32), np.zeros((h, w), np.float32))
        one.run(bg, fg)
        outs.append(fg)
    assert np.array_equal(outs[0][0], outs[1][0]) and np.array_equal(outs[0][1], outs[1][1]) and outs[0][1].any()


def test_shared_pixels_on_drjit_equal_the_numba_pass():
    """One row of pixels for every view (PixelBins.shared): the Dr.Jit pass reads it for each view as numba does."""
    from lfbench.ops import drjit_sum

    if drjit_sum.variants()["llvm"] != "ok":
        pytest.skip("Dr.Jit's LLVM backend does not work here")
    rng = np.random.default_rng(13)
    views = rng.random((3, H, W, 3)).astype(np.float32)
    shared = layer_pass.PixelBins.shared(rng.integers(-1, 3, (H, W)))
    pairs = [([_kernel(rng) for _ in range(3)], rng.integers(-4, 5, (3, 2))) for _ in range(3)]
    outs = []
    for backend in ("numba", "drjit"):
        one = layer_pass.ScatterPass(views, shared, backend)
        for code, (kernels, moves) in enumerate(pairs):
            one.add_bin(1, code, kernels, moves)
        fg = (np.zeros((H, W, 3), np.float32), np.zeros((H, W), np.float32))
        one.run((np.zeros((H, W, 3), np.float32), np.zeros((H, W), np.float32)), fg)
        outs.append(fg)
    assert np.abs(outs[0][0] - outs[1][0]).max() <= 1e-5 and np.abs(outs[0][1] - outs[1][1]).max() <= 1e-5
    assert outs[0][1].any()


@pytest.mark.parametrize("border", ["edge", "zero", "reflect"])
def test_pass_reading_views_in_place_equals_the_pass_on_shifted_copies(border):
    """The views read at their whole-pixel shifts from the light field's array (borders brought in as
    sample_shifted brings them) give the same sums, bit for bit, as the pass over shifted copies."""
    from lfbench.ops.shift import sample_shifted

    rng = np.random.default_rng(15)
    grid = rng.random((N + 2, H, W, 3)).astype(np.float32)  # more images than views: each view picks one
    index = np.array([3, 0, 5, 2])
    shifts = np.array([[0, 0], [4, -7], [-H + 5, 2], [9, W - 3]])  # some reads far across the border
    copies = np.stack([sample_shifted(grid[index[n]], -shifts[n, 0], -shifts[n, 1], interpolation="nearest",
                                      border=border) for n in range(N)])
    bins, codes = _view_bins(rng)
    pairs = _pairs(rng, codes)
    outs = []
    for one in (layer_pass.ScatterPass(copies, bins),
                layer_pass.ScatterPass.reading((grid, index, -shifts, border), bins)):
        for side, code, _, kernels, moves in pairs:
            one.add_bin(side, code, kernels, moves)
        bg = (np.zeros((H, W, 3), np.float32), np.zeros((H, W), np.float32))
        fg = (np.zeros((H, W, 3), np.float32), np.zeros((H, W), np.float32))
        one.run(bg, fg)
        outs.append((bg, fg))
    for a, b in zip(*outs):
        assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    assert outs[0][0][1].any() and outs[0][1][1].any()


def test_pass_refuses_a_reflected_read_beyond_one_image():
    views = np.zeros((1, H, W, 3), np.float32)
    bins = layer_pass.PixelBins.shared(np.zeros((H, W), np.int16))
    with pytest.raises(ValueError, match="one image size"):
        layer_pass.ScatterPass.reading((views, [0], [[H + 1, 0]], "reflect"), bins)
    with pytest.raises(ValueError, match="border must be one of"):
        layer_pass.ScatterPass.reading((views, [0], [[0, 0]], "wrap"), bins)
