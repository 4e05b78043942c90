"""The disparity range of a scene found from its views alone: a coarse plane sweep (no disparity map read).

A method that searches disparities (SLFR's 20 slopes, FDL's layers spread over
a range) and is given no disparity must not take its range from the ground
truth.  This block finds it the way a plane sweep (Collins, CVPR 1996) does
at a coarse scale:

1. the views on the grid's first, centre and last rows and columns (at most
   3x3: the widest baselines and the nearest) are turned to grey (Rec. 709
   weights) and box-downsampled to ~``COARSE_SIZE`` px on their short side
   (``cv2.INTER_AREA``);
2. candidates ``d`` are spaced so that the farthest view moves
   ``STEP_PX`` px between neighbours, over ``|d| max|o| <= size / 4`` (the
   farthest view shifted by up to a quarter of the small image);
3. each view is shifted to the centre's frame, ``J(p) = V(p - o d)``
   (bilinear; samples outside the view are left out of the mean), and the
   cost is the mean absolute difference to the centre, truncated at
   ``TAU`` (a robust, occlusion-tolerant photo-consistency), box-filtered over
   ``WINDOW`` px;
4. winner-take-all per pixel; a pixel takes part where its match is both
   confident and unique: its best cost is at most ``1 - CONFIDENT`` of its
   mean cost (textureless pixels match everywhere and say nothing) and at
   most ``1 - UNIQUE`` of its best cost more than ``APART`` candidates away
   (the uniqueness test of block-matching stereo: a periodic texture matches
   at its aliases about as well as at its disparity, and an alias taken for
   a winner would widen the range by a period);
5. the range is the 0.5th-99.5th percentile of those pixels' winners,
   widened by ``MARGIN`` candidate steps on each side (in px per view step
   of the full-resolution grid).

Measured (``lfbench.evaluate.bench.ramp_lightfield``, a slanted textured
plane): 5x5x256 with d in [-4, 4] gives [-4.25, 4.25]; 3x3x512 with [-8, 8]
gives [-9, 9]; about 0.1 s on 2 cores.  On the paper suite's 128 px scenes
at their sparsest grids, the uniqueness test and the 3 px window took the
range of ``narrow_mixed:2`` (ground truth +-6.0 px/view at alpha_s 8) from
[-18.25, 6.25] to [-6.25, 6.25] and ``narrow_layers:1`` (+-6.0) from
[-18.25, 6.25] to [-6.25, 6.25]; ``clutter:2``, whose background is
vertical stripes (ambiguous in every view of a 3x3 grid), stays at
[-22.25, 10.25] against +-9.2, and ``thin:2``'s one-pixel foreground sticks
are too thin to be found ([-14.25, -4.75] against +-9.3): limits of a
search from the views alone.  A periodic region whose aliases tie is left
out, so its own disparity may be missing from the range.  It is a search range, not an
estimate: the method's own search refines inside it (tests:
``tests/test_view_range.py``).
"""

from __future__ import annotations

import math

import cv2
import numpy as np

COARSE_SIZE = 128  # short side of the downsampled views, px
STEP_PX = 0.5  # shift of the farthest view between neighbouring candidates, px of the small views
TAU = 0.05  # truncation of a view's absolute grey difference (linear values in [0, 1])
WINDOW = 3  # side of the box the costs are averaged over, px of the small views
CONFIDENT = 0.2  # a pixel whose best cost is below (1 - CONFIDENT) of its mean cost is confident
UNIQUE = 0.2  # ... and unique where it is below (1 - UNIQUE) of its best cost APART candidates away
APART = 2  # candidates nearer the winner than this (its own basin) are not a rival
MARGIN = 0.5  # candidate steps added on each side of the range found
LUMA = np.array([0.2126, 0.7152, 0.0722], np.float32)


def range_from_views(views: np.ndarray, offsets: np.ndarray, centre: tuple[int, int]) -> tuple[float, float]:
    """``(d_min, d_max)`` px per view step of the scene seen by ``views`` (S, T, H, W, 3) at grid ``offsets``
    (S, T, 2) from the view ``centre`` = (i, j); steps of the module docstring.  ValueError when the grid has
    no view besides the centre."""
    views = np.asarray(views)
    offsets = np.asarray(offsets, np.float64)
    if views.ndim != 5 or offsets.shape != views.shape[:2] + (2,):
        raise ValueError(f"range_from_views: views (S, T, H, W, 3) and offsets (S, T, 2), got {views.shape} and "
                         f"{offsets.shape}")
    reach_views = np.abs(offsets).max(axis=-1)
    if not (reach_views > 0).any():
        raise ValueError("range_from_views: the grid has no view besides the centre: no disparity to find")
    H, W = views.shape[2:4]
    f = max(1, math.ceil(min(H, W) / COARSE_SIZE))
    size = (max(1, round(W / f)), max(1, round(H / f)))
    small = lambda v: _small_grey(v, size, f)  # noqa: E731
    ci, cj = centre
    ref = small(views[ci, cj])
    rows, cols = _spread(views.shape[0], ci), _spread(views.shape[1], cj)
    others = [(offsets[i, j] * (1.0 / f), small(views[i, j])) for i in rows for j in cols if reach_views[i, j] > 0]
    farthest = float(reach_views.max()) / f  # small-view px the farthest view moves per unit of d
    step = STEP_PX / farthest
    reach = min(size) / 4 / farthest
    candidates = np.arange(-math.floor(reach / step), math.floor(reach / step) + 1) * step
    costs = np.stack([_plane_cost(ref, others, float(d)) for d in candidates])  # (K, h, w), a few MB
    taking = _unique_matches(costs)
    winner = candidates[costs.argmin(axis=0)]
    margin = MARGIN * step
    if not taking.any():  # no texture, or only ambiguous texture: nothing to find, stay around zero
        return -margin, margin
    lo, hi = np.percentile(winner[taking], [0.5, 99.5])
    return float(lo) - margin, float(hi) + margin


def _unique_matches(costs: np.ndarray) -> np.ndarray:
    """Step 4: the pixels whose winner over ``costs`` (K, h, w) is confident and unique (module docstring)."""
    k = costs.argmin(axis=0)
    best = np.take_along_axis(costs, k[None], axis=0)[0]
    mean = costs.mean(axis=0)
    away = np.abs(np.arange(len(costs))[:, None, None] - k[None]) > APART
    rival = np.where(away, costs, np.inf).min(axis=0)
    return (mean > 0) & (best <= (1 - CONFIDENT) * mean) & (best < (1 - UNIQUE) * rival)  # a tie at 0 is no match


def _spread(n: int, c: int) -> list[int]:
    """The grid lines a search reads along one axis of n: the first, the centre's and the last (all when n <= 3)."""
    return sorted({0, int(c), n - 1})


def _small_grey(view: np.ndarray, size: tuple[int, int], f: int) -> np.ndarray:
    """Step 1 for one view (H, W, 3): grey, box-downsampled to ``size`` = (w, h) when ``f`` > 1."""
    g = np.ascontiguousarray(view.astype(np.float32, copy=False) @ LUMA)
    return cv2.resize(g, size, interpolation=cv2.INTER_AREA) if f > 1 else g


def _plane_cost(ref: np.ndarray, others: list, d: float) -> np.ndarray:
    """Step 3 at candidate ``d`` (px per view step, full resolution): the truncated mean absolute difference of
    the views shifted to the centre, over the views that see each pixel, box-filtered."""
    h, w = ref.shape
    acc = np.zeros_like(ref)
    seen = np.zeros_like(ref)
    ones = np.ones_like(ref)
    for o, g in others:
        M = np.float32([[1, 0, -o[1] * d], [0, 1, -o[0] * d]])  # J(p) = V(p - o d), o already in small px per d
        flags = cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP
        J = cv2.warpAffine(g, M, (w, h), flags=flags, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
        inside = cv2.warpAffine(ones, M, (w, h), flags=flags, borderMode=cv2.BORDER_CONSTANT, borderValue=0) > 0.999
        acc += np.where(inside, np.minimum(np.abs(J - ref), TAU), 0)
        seen += inside
    cost = np.where(seen > 0, acc / np.maximum(seen, 1), TAU).astype(np.float32)
    return cv2.blur(cost, (WINDOW, WINDOW), borderType=cv2.BORDER_REPLICATE)
