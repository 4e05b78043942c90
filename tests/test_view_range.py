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
