"""The compiled paths of ``slfr`` held to their numpy references (``LFBENCH_JIT=0``, the ``reference`` fixture)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from lfbench_methods.slfr import filters, kernels, superres
from lfbench_methods.slfr.bokeh import bokeh
from lfbench_methods.slfr.disparity import estimate_disparity, local_estimate, rgdp
from lfbench_methods.slfr.resample import downsample2, upsample2, warp

OFFSETS = np.array([(a, b) for a in (-1, 0, 1) for b in (-1, 0, 1)], np.float64)


def smooth(rng, shape, scale=255.0):
    from scipy.ndimage import gaussian_filter

    a = gaussian_filter(rng.random(shape), (2, 2) + (0,) * (len(shape) - 2))
    return (scale * (a - a.min()) / np.ptp(a)).astype(np.float32)


@pytest.mark.parametrize("focus", [0.41, -0.75, 0.5])
def test_banded_operators_are_the_warps_and_resizes(focus):
    """downsample2(warp(X, s)) and warp(upsample2(r), -s) as one y and one x operator, borders included."""
    rng = np.random.default_rng(0)
    H, W = 20, 26
    ops = superres.view_operators(OFFSETS, focus, (H, W))
    X = smooth(rng, (2 * H, 2 * W, 3))
    r = smooth(rng, (H, W, 3))
    for oy, ox in ((-1.0, 1.0), (0.0, -1.0), (1.0, 0.0)):
        s = (2 * oy * focus, 2 * ox * focus)
        down = superres.separable(X, ops, (("down", oy), ("down_x", ox)))
        up = superres.separable(r, ops, (("up", oy), ("up_x", ox)))
        assert np.abs(down - downsample2(warp(X, s[0], s[1]))).max() < 1e-3
        assert np.abs(up - warp(upsample2(r), -s[0], -s[1])).max() < 1e-3


def test_btv_step_is_the_reference_update_exactly():
    rng = np.random.default_rng(1)
    X = np.round(smooth(rng, (23, 31, 3)), 1)  # rounded: equal neighbours, so the dead zone is exercised
    G, B = smooth(rng, X.shape), smooth(rng, X.shape)
    W_b = rng.random(X.shape[:2]).astype(np.float32)
    want = X - np.float32(0.1) * ((1 - W_b)[..., None] * G + np.float32(5.0) * W_b[..., None] * (X - B)
                                  + np.float32(0.2) * superres.btv_gradient(X))
    rep = lambda a: np.repeat(a[..., None], 3, axis=2).reshape(23, -1)
    fields = (G.reshape(23, -1), rep(1 - W_b), rep(np.float32(5.0) * W_b), B.reshape(23, -1))
    coef = superres.btv_shifts() + (np.float32(1e-3), np.float32(0.1), np.float32(0.2))
    assert np.array_equal(kernels.btv_step(X, fields, coef), want)


def test_compiled_super_resolution_matches_the_reference(reference):
    rng = np.random.default_rng(2)
    views = smooth(rng, (9, 40, 44, 3))
    D = rng.normal(size=(40, 44))
    B = smooth(rng, (40, 44, 3))
    st = SimpleNamespace(iterations=4, decay=15.0, threshold=0.3, bokeh_weight=5.0)
    got = superres.super_resolve(views, OFFSETS, 0.41, D, B, st)
    with reference:
        want = superres.super_resolve(views, OFFSETS, 0.41, D, B, st)
    assert got.shape == want.shape == (80, 88, 3)
    assert np.abs(got - want).max() < 1e-2  # gray levels (8-bit units): float32 rounding of other sum orders


def test_compiled_bokeh_is_the_reference_exactly(reference):
    rng = np.random.default_rng(3)
    img = smooth(rng, (37, 41, 3))
    D = np.where(rng.random((37, 41)) < 0.5, 3.0, -2.0) + rng.normal(0, 0.3, (37, 41))
    got = bokeh(img, D, 0.41, 1.0)
    with reference:
        want = bokeh(img, D, 0.41, 1.0)
    assert np.array_equal(got, want)


def test_compiled_local_estimate_is_the_reference_exactly(reference):
    rng = np.random.default_rng(4)
    gray = smooth(rng, (9, 33, 35))
    layers = np.linspace(-2.0, 1.5, 8)
    got = local_estimate(gray, OFFSETS, layers)
    with reference:
        want = local_estimate(gray, OFFSETS, layers)
    assert all(np.array_equal(a, b) for a, b in zip(got, want))


@pytest.mark.parametrize("shape", [(40, 37), (6, 9), (1, 12)])
@pytest.mark.parametrize("size", [7, 4, 3, 13])
def test_compiled_window_filters_are_scipys_exactly(reference, shape, size):
    """Box mean, median (few levels: the histogram; many: the selection) and 3x3 maximum, nearest border."""
    rng = np.random.default_rng(5)
    a = rng.random(shape) * 300
    levels = np.round(a / 40) * 0.37  # a handful of values, with ties, as the disparity layers
    cases = [(filters.box_mean, (a, size)), (filters.median, (a, size)), (filters.median, (levels, size)),
             (filters.dilate3, (levels,))]
    for fn, args in cases:
        got = fn(*args)
        with reference:
            want = fn(*args)
        assert got.dtype == want.dtype and np.array_equal(got, want), fn.__name__


def test_compiled_argmin_and_variance_are_numpys_exactly(reference):
    rng = np.random.default_rng(6)
    cost = np.round(rng.random((20, 17, 23)) * 4, 1)  # rounded: ties, so "the first of the least" is exercised
    got = filters.argmin_and_variance(cost)
    with reference:
        want = filters.argmin_and_variance(cost)
    assert all(np.array_equal(g, w) for g, w in zip(got, want))


def test_compiled_rgdp_and_disparity_are_the_reference_exactly(reference):
    rng = np.random.default_rng(7)
    D = np.round(rng.normal(size=(45, 52)) * 3) * 0.25
    W = rng.random((45, 52))
    W[:9, :12] = 0  # no reliability in a window: the weighted mean keeps z there
    views = np.repeat(smooth(rng, (9, 45, 52))[..., None], 3, axis=3)
    layers = np.linspace(-2.0, 1.5, 12)
    got = rgdp(D, W), estimate_disparity(views, OFFSETS, layers)
    with reference:
        want = rgdp(D, W), estimate_disparity(views, OFFSETS, layers)
    assert all(np.array_equal(g, w) for g, w in zip(got, want))
