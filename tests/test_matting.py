"""The guided mattes of Eq. 12's masks (lfbench.ops.matting, composite's ``matting``) and ``spatio_angular_matting``.

Analytic cases: a constant guide reduces the guided filter to the box mean of
the box mean (checked against a brute-force window loop); a guide edge on
the mask's edge keeps it sharp; a mask edge 2 px off the guide's is pulled
onto it (the 0.5 crossing measured, against 21.5 px unmoved with a constant
guide); outside ``2 r`` of a mask edge nothing changes, bit for bit.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import lfbench
import lfbench_methods.spatio_angular.lfrefocus as lfrefocus_module
from lfbench.ops.composite import composite
from lfbench.ops.matting import Matting, guided_filter, soft_masks
from lfbench_methods.spatio_angular.params import SpatioAngularMattingParams, SpatioAngularParams
from tests.test_methods_spatio_angular import refocus_quiet, two_planes


def brute_box(x: np.ndarray, r: int) -> np.ndarray:
    """The mean of each (2r+1)^2 window clipped at the border, one window at a time."""
    H, W = x.shape
    return np.array([[x[max(0, i - r):i + r + 1, max(0, j - r):j + r + 1].mean() for j in range(W)] for i in range(H)])


def step_guide(H=16, W=40, edge=20):
    g = np.zeros((H, W, 3))
    g[:, :edge] = (0.1, 0.2, 0.3)
    g[:, edge:] = (0.8, 0.6, 0.4)
    return g


def two_masks(H=16, W=40, edge=20):
    m = np.zeros((H, W))
    m[:, edge:] = 1.0
    return np.stack([m, 1 - m])


def crossing(row: np.ndarray) -> float:
    """Where a rising row of alphas crosses 0.5, linearly between pixel centres (pixel index units)."""
    i = int(np.flatnonzero((row[:-1] < 0.5) & (row[1:] >= 0.5))[0])
    return i + (0.5 - row[i]) / (row[i + 1] - row[i])


def near_edges(masks: np.ndarray, reach: int) -> np.ndarray:
    """Pixels within Chebyshev distance `reach` of a pixel whose neighbour (right or below) has another mask value."""
    edge = np.zeros(masks.shape[1:], bool)
    for m in masks:
        dx, dy = m[:, 1:] != m[:, :-1], m[1:] != m[:-1]
        edge[:, 1:] |= dx
        edge[:, :-1] |= dx
        edge[1:] |= dy
        edge[:-1] |= dy
    out = np.zeros_like(edge)
    for i, j in np.argwhere(edge):
        out[max(0, i - reach):i + reach + 1, max(0, j - reach):j + reach + 1] = True
    return out


# --------------------------------------------------------------- the guided filter
def test_constant_guide_gives_the_box_filtered_mask():
    """Sigma_k = 0, so a_k = 0, b_k = mean_k(p) and q = the box mean of the box mean (Eq. 14-16)."""
    rng = np.random.default_rng(0)
    H, W, r = 13, 17, 2
    soft = rng.random((H, W))
    masks = np.stack([soft, 1 - soft])
    expected = brute_box(brute_box(soft, r), r)
    q = guided_filter(np.full((H, W, 3), 0.5), masks, r, 1e-3)
    np.testing.assert_allclose(q[0], expected, rtol=0, atol=1e-12)
    alpha = soft_masks(np.full((H, W, 3), 0.5), masks, r, 1e-3)
    np.testing.assert_allclose(alpha[0], expected, rtol=0, atol=1e-12)


def test_guide_edge_on_the_mask_edge_keeps_it_sharp():
    masks = two_masks()
    alpha = soft_masks(step_guide(), masks, 3, 1e-3)
    assert np.abs(alpha - masks).max() < 0.01  # measured 0.002, next to the edge
    blurred = soft_masks(np.full((16, 40, 3), 0.5), masks, 3, 1e-3)
    assert np.abs(blurred - masks)[..., 19:21].min() > 0.3  # without the guide's edge the box means blur it


def test_displaced_mask_edge_is_pulled_onto_the_guide_edge():
    """Guide edge between columns 19 and 20 (19.5), mask edge 2 px right (21.5)."""
    masks = two_masks(edge=22)
    unguided = soft_masks(np.full((16, 40, 3), 0.5), masks, 4, 1e-3)[0]
    assert crossing(unguided[8]) == pytest.approx(21.5, abs=1e-9)  # a box blur is symmetric: the edge stays
    alpha = soft_masks(step_guide(edge=20), masks, 4, 1e-3)[0]
    assert crossing(alpha[8]) < 20.5  # more than half-way to 19.5 (measured 20.18)
    assert alpha[8, 19] < 0.01 and alpha[8, 20] > 0.45  # the matte jumps at the guide's edge


def test_alphas_partition_and_keep_the_masks_away_from_edges():
    rng = np.random.default_rng(1)
    H, W, r = 40, 48, 3
    guide = np.clip(rng.normal(0.5, 0.05, (H, W, 3)), 0, 1)
    guide[10:30, 12:36] += 0.3
    labels = np.zeros((H, W), int)
    labels[12:31, 10:30] = 1
    labels[20:, 30:] = 2
    masks = np.stack([(labels == k).astype(float) for k in range(3)])
    masks[:, :, 5] = np.array([0.2, 0.5, 0.3])[:, None]  # a soft column
    masks[:, :12, 32:] = np.array([0.3, 0.7, 0.0])[:, None, None]  # a soft block: its box means round off
    alpha = soft_masks(guide, masks, r, 1e-3)
    assert alpha.min() >= 0 and alpha.max() <= 1
    np.testing.assert_allclose(alpha.sum(axis=0), 1.0, rtol=0, atol=1e-12)
    near = near_edges(masks, 2 * r)
    assert np.array_equal(alpha[:, ~near], masks[:, ~near])
    assert np.any(alpha[:, near] != masks[:, near])


@pytest.mark.parametrize(("kw", "field"), [
    ({"radius": 0}, "radius"), ({"radius": 1.5}, "radius"), ({"radius": True}, "radius"),
    ({"eps": 0.0}, "eps"), ({"eps": -1e-3}, "eps"), ({"eps": float("nan")}, "eps"), ({"eps": "0.1"}, "eps"),
    ({"masks": np.stack([np.ones((16, 40)), np.ones((16, 40))])}, "partition"),
    ({"masks": np.stack([np.full((16, 40), 1.5), np.full((16, 40), -0.5)])}, r"\[0, 1\]"),
    ({"masks": np.ones((1, 16, 40))}, "K >= 2"),
    ({"guide": np.zeros((16, 41, 3))}, r"\(H, W\) = \(16, 41\)"),
    ({"guide": np.full((16, 40, 3), np.nan)}, "guide"),
])
def test_bad_input_is_refused_naming_the_argument(kw, field):
    args = {"guide": step_guide(), "masks": two_masks(), "radius": 3, "eps": 1e-3} | kw
    with pytest.raises(ValueError, match=field):
        soft_masks(**args)
    if "radius" in kw or "eps" in kw:
        with pytest.raises(ValueError, match=field):
            Matting(args["radius"], args["eps"])


# ------------------------------------------------------------------ Eq. 12 matted
def eq12_inputs(H=32, W=40, edge=20):
    """An in-focus half (left, colour A) beside a blurred background (right: sharp colour B, blurred Bb)."""
    centre = np.zeros((H, W, 3), np.float32)
    centre[:, :edge] = (0.7, 0.3, 0.2)
    centre[:, edge:] = (0.1, 0.4, 0.9)
    db = np.zeros((H, W), np.float32)
    db[:, edge - 3:] = 1.0
    nb = (np.array([0.3, 0.5, 0.6], np.float32) * db[..., None]).astype(np.float32)
    z, z3 = np.zeros((H, W), np.float32), np.zeros((H, W, 3), np.float32)
    return centre, (nb, db), (z3, z)


def test_matting_repairs_a_disparity_edge_off_by_two_pixels():
    """D's in-focus region reaches 2 px past the image's edge: those pixels show the sharp background colour
    instead of its blur; the mattes pull the edge back towards the image's, and change nothing 2 r away."""
    centre, bg, fg = eq12_inputs()
    true_D = np.where(np.arange(40) < 20, 0.0, 2.0)[None].repeat(32, 0)
    bad_D = np.where(np.arange(40) < 22, 0.0, 2.0)[None].repeat(32, 0)
    truth = composite(centre, true_D, 0.0, 2.0, bg, fg)
    plain = composite(centre, bad_D, 0.0, 2.0, bg, fg)
    matted = composite(centre, bad_D, 0.0, 2.0, bg, fg, matting=Matting(3, 1e-3))
    err_plain = np.abs(plain - truth)[:, 20:22].mean()
    err_matted = np.abs(matted - truth)[:, 20:22].mean()
    assert err_plain > 0.15 and err_matted < 0.7 * err_plain  # |B - Bb| = 0.2 in the mean
    far = np.r_[0:22 - 7, 22 + 6:40]  # mask edge between 21 and 22: 2 r = 6 px either side may change
    assert np.array_equal(matted[:, far], plain[:, far])


@pytest.mark.parametrize("jit", [True, False], ids=["compiled", "numpy"])
def test_matted_composite_is_eq12_bit_for_bit_away_from_the_mask_edges(jit, reference):
    rng = np.random.default_rng(2)
    H, W, r = 48, 56, 3
    centre = rng.random((H, W, 3)).astype(np.float32)
    D = np.full((H, W), 1.5)
    D[10:40, 8:30] = 0.0  # in focus
    db = np.where(D != 0, 1.0, 0.0).astype(np.float32)
    nb = (rng.random((H, W, 3)) * db[..., None]).astype(np.float32)
    df = np.zeros((H, W), np.float32)
    df[5:20, 35:50] = 1.0  # an opaque foreground
    df[5:20, 33:35] = 0.5  # its rim
    nf = (rng.random((H, W, 3)) * df[..., None]).astype(np.float32)
    args = (centre, D, 0.0, 2.0, (nb, db), (nf, df))
    if jit:
        plain, matted = composite(*args), composite(*args, matting=Matting(r, 1e-3))
    else:
        with reference:
            plain, matted = composite(*args), composite(*args, matting=Matting(r, 1e-3))
    aF = (D == 0).astype(float)
    af = np.minimum(df, 1.0).astype(float)
    near = near_edges(np.stack([aF * (1 - af), af, (1 - aF) * (1 - af)]), 2 * r)
    assert matted.dtype == np.float32
    assert np.array_equal(matted[~near], plain[~near])
    assert np.abs(matted[near] - plain[near]).max() > 0.05


def test_composite_refuses_a_bad_matting():
    centre, bg, fg = eq12_inputs()
    with pytest.raises(ValueError, match="matting must be None or"):
        composite(centre, np.zeros((32, 40)), 0.0, 2.0, bg, fg, matting=(3, 1e-3))


# ------------------------------------------------------------ spatio_angular_matting
def with_matting(monkeypatch):
    """lf_refocus's Eq. 12 call with ``matting=`` the variant's default mattes where the call gives none."""
    matting = SpatioAngularMattingParams().matting
    plain = lfrefocus_module.composite

    def composite_matted(*args, **kw):
        kw.setdefault("matting", matting)
        return plain(*args, **kw)

    monkeypatch.setattr(lfrefocus_module, "composite", composite_matted)


def test_variant_keeps_spatio_angular_defaults_and_checks_its_own():
    base = dataclasses.asdict(SpatioAngularParams())
    own = dataclasses.asdict(SpatioAngularMattingParams())
    assert {k: own[k] for k in base} == base
    assert lfbench.METHODS.get("spatio_angular_matting").params is SpatioAngularMattingParams
    assert SpatioAngularParams().matting is None
    lf = two_planes(H=48)
    for kw, field in (({"matting_radius": 0}, "matting_radius"), ({"matting_eps": 0.0}, "matting_eps")):
        with pytest.raises(ValueError, match=field):
            refocus_quiet(lf, "spatio_angular_matting", focus=-0.6, aperture=2.0, **kw)


def test_variant_differs_from_spatio_angular_only_near_the_square_edge(monkeypatch):
    """Two planes, the background in focus: the square's blurred rim (CoC radius 2 x 1.4 = 2.8 px) and the
    in-focus edge are the only mask edges, so the images agree bit for bit further than 3 + 2 r from it."""
    lf = two_planes()
    plain = refocus_quiet(lf, "spatio_angular", focus=-0.6, aperture=2.0)
    with_matting(monkeypatch)
    matted = refocus_quiet(lf, "spatio_angular_matting", focus=-0.6, aperture=2.0)
    r = SpatioAngularMattingParams().matting_radius
    reach = 3 + 2 * r + 1
    square = np.zeros((64, 64), bool)
    square[20:44, 20:44] = True
    near = near_edges(square[None].astype(float), reach)
    assert np.array_equal(matted[~near], plain[~near])
    assert np.any(matted[near] != plain[near])
