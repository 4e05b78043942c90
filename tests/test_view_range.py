"""The disparity range found from the views alone (lfbench.ops.view_range): analytic scenes, edge cases."""

from __future__ import annotations

import numpy as np
import pytest

from lfbench.evaluate.bench import ramp_lightfield, two_plane_lightfield
from lfbench.ops.view_range import range_from_views


def _range(lf):
    return range_from_views(lf.views, lf.view_offsets(), lf.centre_index)


@pytest.mark.parametrize("views,size,alpha_s", [(5, 256, 2), (3, 512, 4), (9, 256, 1)])
def test_a_slanted_plane_range_is_found_within_a_coarse_step(views, size, alpha_s):
    """A ramp over [-2 alpha_s, 2 alpha_s] px/view: the range holds it, and is at most a coarse step (the
    farthest view moving 1 px of the ~128 px search images, plus the half-step margin) wider on each side."""
    lf = ramp_lightfield(views, size, alpha_s)
    lo, hi = _range(lf)
    d = 2.0 * alpha_s
    f = size / 128
    step = 0.5 * f / ((views - 1) / 2)
    assert lo <= -d + 0.05 and hi >= d - 0.05, (lo, hi)
    assert lo >= -d - 2 * step and hi <= d + 2 * step, (lo, hi)


def test_two_planes_and_no_texture():
    lf = two_plane_lightfield(5, 128, 1, seed=2)  # planes at -1 and +1 px/view
    lo, hi = _range(lf)
    assert -1.6 <= lo <= -0.9 and 0.9 <= hi <= 1.6, (lo, hi)
    flat = np.full((5, 5, 64, 64, 3), 0.5, np.float32)
    offsets = np.stack(np.meshgrid(np.arange(5) - 2.0, np.arange(5) - 2.0, indexing="ij"), -1)
    lo, hi = range_from_views(flat, offsets, (2, 2))  # nothing to match: a small range around 0
    assert lo < 0 < hi and hi - lo < 1.0


def test_bad_grids_are_refused():
    with pytest.raises(ValueError, match="no view besides the centre"):
        range_from_views(np.zeros((1, 1, 8, 8, 3), np.float32), np.zeros((1, 1, 2)), (0, 0))
    with pytest.raises(ValueError, match="offsets"):
        range_from_views(np.zeros((3, 3, 8, 8, 3), np.float32), np.zeros((3, 2)), (1, 1))


def _periodic_band_lightfield(period: int = 8, band_d: int = 1):
    """3x3x128 views of a random texture at d = 0 with a band of rows (40-88) that is a plane at ``band_d``
    px/view textured by vertical stripes of ``period`` px: along x its aliases band_d + k period match exactly
    as well as its disparity, along y every candidate does."""
    rng = np.random.default_rng(5)
    h = w = 128
    back = rng.random((h, w, 3), np.float32)
    x = np.arange(w)
    stripes = (0.5 + 0.4 * np.sin(2 * np.pi * x / period)).astype(np.float32)[None, :, None] * np.ones((h, 1, 3))
    views = np.empty((3, 3, h, w, 3), np.float32)
    offsets = np.stack(np.meshgrid(np.arange(3) - 1.0, np.arange(3) - 1.0, indexing="ij"), -1)
    for i in range(3):
        for j in range(3):
            oy, ox = (int(v) for v in offsets[i, j])
            v = back.copy()  # V(p) = C(p + o d): the plane at d = 0 does not move
            moved = np.roll(stripes, (-oy * band_d, -ox * band_d), axis=(0, 1))
            v[40:88] = moved[40:88]
            views[i, j] = v
    return views, offsets


def test_a_periodic_texture_does_not_widen_the_range_to_its_aliases():
    """Stripes of period 8 px at d = 1 tie at d = 1 - 8, 1 - 16, ... (the search reaches +-32 px/view); the
    confidence test alone takes those ties as winners, the uniqueness test leaves them out, so the range stays
    within a step of the scene's [0, 1] instead of reaching an alias 8 px/view away."""
    views, offsets = _periodic_band_lightfield()
    lo, hi = range_from_views(views, offsets, (1, 1))
    assert -1.5 <= lo <= 0.0 and 0.0 <= hi <= 2.5, (lo, hi)
