"""``plane_sweep`` - a cost volume over all views, guided-filter aggregation, occlusion-aware, sub-pixel WTA.

Where ``flow`` uses the centre row and column, this estimator uses every view
of the (sparse) grid: a plane sweep (Collins, CVPR 1996) over candidate
disparities, with the cost-volume filtering of Hosni, Rhemann, Bleyer, Rother
& Gelautz, "Fast cost-volume filtering for visual correspondence and
beyond", TPAMI 35(2) 2013.  Steps:

1. **Candidates.**  ``d_range`` if given; else a coarse search: the same
   sweep on the views downsampled to ~``COARSE_SIZE`` px over
   ``|d| max|o| <= min(H, W) / 4`` (the farthest view shifted by up to a
   quarter of the image); the 0.5th-99.5th percentiles of its confident
   pixels, widened by half a coarse candidate step, are the range.
   Candidates are spaced so that the *nearest* views move ``step_px`` px
   between neighbouring planes (0.25 px by default: a coarser spacing leaves
   the sub-pixel fit locked towards the candidates).
2. **Matching cost** of each view at each candidate ``d``: the view is
   shifted to the centre's frame, ``J(p) = V(p - o d)`` (README
   "Conventions"), with ``cv2.warpAffine`` (bilinear, float32; samples
   outside the view cost the truncation maximum), and compared with the
   centre by Hosni et al.'s Eq. 4,
   ``C = (1 - alpha) min(|J - I|, tau_1) + alpha min(|g_o(J) - g_o(I)|, tau_2)``
   with their ``alpha = 0.9``, ``tau_1 = 7/255``, ``tau_2 = 2/255``, on the
   sRGB-encoded colours (truncated per channel, then averaged) and the
   luminance gradient ``g_o`` along the view's offset ``o`` (the epipolar
   direction; texture across it carries no disparity).  Their tight
   truncation is what keeps occlusion edges sharp (on
   :func:`lfbench.estimate.synthetic.two_planes`, a looser ``tau`` gives
   many more bad pixels there).
3. **Occlusion handling** (``occlusion=True``): a background point next to
   a nearer object is hidden from the views on the object's side only, so
   per pixel the cost is the mean over the better of the four half-grids of
   views (left, right, top, bottom of the centre): Kang, Szeliski & Chai's
   "temporal selection" ("Handling occlusions in dense multi-view stereo",
   CVPR 2001) for a 2-D array - the better half of the views, chosen among
   the halves an occluder can hide, at the price of four running sums per
   plane instead of a per-pixel sort of all views.  Off: the mean over all
   views.  A 1xN grid has a single half (the views on one side of the
   centre) and so no choice.
4. **Aggregation**: each plane filtered by the guided filter of the centre
   view's grey (Rec. 709 weights of its encoded colours; Hosni et al. Eq. 5-7;
   :mod:`lfbench.estimate.guided`): edge-aware windows in time independent
   of the radius.  The colour guide does no better at three times the
   cost.
5. **Winner-take-all** per pixel, refined by the equiangular (V) fit through
   the costs at the winner and its neighbours,
   ``delta = (c_- - c_+) / (2 (max(c_-, c_+) - c_0))`` planes: the
   counterpart of the parabola for absolute-difference costs, whose minimum
   is a V, not a parabola (Shimizu & Okutomi, "Sub-pixel estimation error
   cancellation on area-based matching", IJCV 63(3) 2005); on textured
   planes the parabola's errors are several times the V's.  Streamed plane by plane: memory is a few ``(H, W)`` arrays, not
   the volume.  Confidence ``1 - c_min / mean(c)``: 0 where the cost is flat
   (no texture), near 1 at a sharp minimum.  When more than ``MAX_AT_END``
   of the confident pixels win at an end of the range, an
   :class:`EstimateWarning` says that the range may miss the scene.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import cv2
import numpy as np

from lfbench.core.validate import integer, number
from lfbench.estimate._images import LUMA, encoded_colour
from lfbench.estimate.guided import GuidedFilter
from lfbench.estimate.registry import EstimateResult, EstimateWarning, ViewsNeeded, register_estimator

ALPHA = 0.9  # weight of the gradient term (Hosni et al. Eq. 4)
TAU_COLOUR = 7 / 255  # truncation of the colour term (Hosni et al.)
TAU_GRADIENT = 2 / 255  # truncation of the gradient term (Hosni et al.)
OUTSIDE = 1e6  # feature value of samples outside a view: any difference with it is truncated to the maximum
MAX_PLANES = 1024  # candidates per sweep; more is a range far wider than the scene or a step far too fine
COARSE_SIZE = 128  # short side of the coarse search's views, px
COARSE_STEP_PX = 1.0  # shift of the farthest view between the coarse search's candidates, px
COARSE_MARGIN = 0.5  # the range found widens by this many coarse candidate steps on each side
MAX_AT_END = 0.05  # fraction of confident pixels at a range end that triggers the warning
_CONFIDENT = 0.1  # confidence above which a pixel counts for that warning
_WEIGHTS = np.float32([[(1 - ALPHA) * TAU_COLOUR / 3] * 3 + [ALPHA * TAU_GRADIENT]])  # back to Eq. 4's units


@dataclass(frozen=True)
class PlaneSweepParams:
    """Parameters of ``plane_sweep``.

    Attributes
    ----------
    d_range : (float, float) or None
        Candidate disparities ``(d_min, d_max)``, px per view step, finite and
        ``d_min < d_max``; None: found by a coarse search (module docstring).
    step_px : float in [0.05, 2]
        Shift of the views nearest the centre between neighbouring candidates, px.
    radius : int in [1, 32]
        Guided-filter window radius of the aggregation, px.
    eps : float in (0, 1]
        Guided-filter regularisation (guide: the grey of the encoded centre view, units squared).
    occlusion : bool
        Keep the better half-grid of views per pixel (True) or average all.
    """

    d_range: tuple[float, float] | None = None
    step_px: float = 0.25
    radius: int = 4
    eps: float = 1e-4
    occlusion: bool = True

    def __post_init__(self):
        if self.d_range is not None:
            r = self.d_range
            if not (isinstance(r, (tuple, list)) and len(r) == 2):
                raise ValueError(f"d_range must be a pair (d_min, d_max) or None, got {r!r}")
            numbers = all(isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool) for v in r)
            if not (numbers and all(math.isfinite(v) for v in r)):
                raise ValueError(f"d_range must be two finite numbers (d_min, d_max), got {tuple(r)!r}")
            if not r[0] < r[1]:
                raise ValueError(f"d_range must be ordered, d_min < d_max, got {tuple(r)!r}")
            object.__setattr__(self, "d_range", (float(r[0]), float(r[1])))
        number("step_px", self.step_px, 0.05, 2.0, low_open=False)
        integer("radius", self.radius, 1, 32)
        number("eps", self.eps, 0.0, 1.0)
        if not isinstance(self.occlusion, (bool, np.bool_)):
            raise ValueError(f"occlusion must be True or False, got {self.occlusion!r}")


@dataclass(frozen=True)
class _View:
    """One non-centre view, ready to sweep: its features and the centre's along its offset."""

    offset: tuple[float, float]  # (o_y, o_x), view steps
    features: np.ndarray  # (H, W, 4) float32: encoded colour, gradient along the offset
    centre: np.ndarray  # the centre's (H, W, 4) features for this offset
    halves: tuple[int, ...]  # the half-grids (0 left, 1 right, 2 top, 3 bottom) it belongs to


@dataclass(frozen=True)
class _Sweep:
    """The inputs of one sweep: views, the centre's guided filter, the occlusion switch."""

    views: list[_View]
    guided: GuidedFilter
    occlusion: bool
    shape: tuple[int, int]


def _channels(colour: np.ndarray) -> tuple[list[np.ndarray], tuple[np.ndarray, np.ndarray]]:
    """The colour planes divided by ``tau_1`` and the luminance gradients (x, y) divided by ``tau_2`` (step 2)."""
    planes = cv2.split(colour * np.float32(1 / TAU_COLOUR))
    grey = colour @ LUMA
    k = 0.5 / TAU_GRADIENT  # central differences
    gx = cv2.Sobel(grey, cv2.CV_32F, 1, 0, ksize=1, scale=k, borderType=cv2.BORDER_REPLICATE)
    gy = cv2.Sobel(grey, cv2.CV_32F, 0, 1, ksize=1, scale=k, borderType=cv2.BORDER_REPLICATE)
    return planes, (gx, gy)


def _features(channels, offset: tuple[float, float]) -> np.ndarray:
    """``(H, W, 4)``: colour, and the gradient along the unit vector of ``offset`` (the epipolar direction)."""
    planes, (gx, gy) = channels
    n = math.hypot(*offset)
    return cv2.merge([*planes, np.float32(offset[1] / n) * gx + np.float32(offset[0] / n) * gy])


def _halves(offset: tuple[float, float]) -> tuple[int, ...]:
    oy, ox = offset
    return tuple(h for h, inside in enumerate((ox < 0, ox > 0, oy < 0, oy > 0)) if inside)


def _prepare(colours: list[list[np.ndarray]], offsets: np.ndarray, centre: tuple[int, int], p: PlaneSweepParams,
             radius: int) -> _Sweep:
    """Features of every view (``colours[i][j]``), the centre's per offset direction, and its guided filter."""
    S, T, (H, W) = len(colours), len(colours[0]), colours[0][0].shape[:2]
    ci, cj = centre
    c = _channels(colours[ci][cj])
    views, centre_features = [], {}  # the centre's features per offset direction, shared by the views along it
    for i in range(S):
        for j in range(T):
            o = (float(offsets[i, j, 0]), float(offsets[i, j, 1]))
            if (i, j) == centre or o == (0.0, 0.0):
                continue
            n = math.hypot(*o)
            key = (round(o[0] / n, 9), round(o[1] / n, 9))
            if key not in centre_features:
                centre_features[key] = _features(c, o)
            views.append(_View(o, _features(_channels(colours[i][j]), o), centre_features[key], _halves(o)))
    return _Sweep(views, GuidedFilter(colours[ci][cj] @ LUMA, radius, p.eps), bool(p.occlusion), (H, W))


def _view_terms(v: _View, d: float) -> np.ndarray:
    """The truncated differences of Hosni et al. Eq. 4, per channel, of view ``v`` shifted to the centre at ``d``."""
    H, W = v.features.shape[:2]
    oy, ox = v.offset
    M = np.float32([[1, 0, -ox * d], [0, 1, -oy * d]])  # J(p) = V(p - o d)
    J = cv2.warpAffine(v.features, M, (W, H), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                       borderMode=cv2.BORDER_CONSTANT, borderValue=(OUTSIDE,) * 4)
    diff = cv2.absdiff(J, v.centre)  # |J - I| / tau per channel (the features are divided by tau)
    return cv2.threshold(diff, 1.0, 0.0, cv2.THRESH_TRUNC, dst=diff)[1]  # min(., 1): the truncation at tau


def _plane_cost(sweep: _Sweep, d: float) -> np.ndarray:
    """The aggregated cost of candidate ``d``: the better half-grid's mean, or all views' (steps 2-4)."""
    sums, counts = {}, {}  # half-grid (0-3), or all views (4) -> sum of the views' terms, count
    for v in sweep.views:
        terms = _view_terms(v, d)
        for h in v.halves if sweep.occlusion else (4,):
            if h in sums:
                sums[h] += terms
            else:
                sums[h] = terms.copy()
            counts[h] = counts.get(h, 0) + 1
    # Eq. 4 weighs the truncated terms linearly: weigh the channels once per group, not once per view
    costs = [cv2.transform(sums[h], _WEIGHTS) / np.float32(counts[h]) for h in sums]
    return sweep.guided(np.minimum.reduce(costs) if len(costs) > 1 else costs[0])


class _Winner:
    """Streaming winner-take-all with the costs of the winner's neighbours (step 5)."""

    def __init__(self, shape: tuple[int, int]):
        self.best = np.full(shape, np.inf, np.float32)
        self.index = np.zeros(shape, np.int32)
        self.before = np.full(shape, np.inf, np.float32)
        self.after = np.full(shape, np.inf, np.float32)
        self.total = np.zeros(shape, np.float32)
        self._prev = None
        self.count = 0

    def add(self, cost: np.ndarray) -> None:
        last = self.index == self.count - 1
        self.after[last] = cost[last]
        better = cost < self.best
        self.best[better] = cost[better]
        self.index[better] = self.count
        self.before[better] = self._prev[better] if self._prev is not None else np.inf
        self.after[better] = np.inf
        self.total += cost
        self._prev = cost
        self.count += 1

    def subpixel(self) -> np.ndarray:
        """The winner's plane index plus the equiangular fit's offset in [-0.5, 0.5] (0 at the ends)."""
        cm, c0, cp = self.before, self.best, self.after
        inner = np.isfinite(cm) & np.isfinite(cp)
        denom = np.where(inner, 2 * (np.maximum(cm, cp) - c0), 0)
        delta = np.where(denom > 0, (cm - cp) / np.where(denom > 0, denom, 1), 0)
        return self.index + np.clip(delta, -0.5, 0.5)

    def confidence(self) -> np.ndarray:
        mean = self.total / np.float32(self.count)
        return np.where(mean > 0, 1 - self.best / np.where(mean > 0, mean, 1), 0).clip(0, 1).astype(np.float32)


def _sweep(sweep: _Sweep, candidates: np.ndarray) -> tuple[np.ndarray, _Winner]:
    """Sub-pixel winner-take-all disparity over ``candidates`` (evenly spaced)."""
    win = _Winner(sweep.shape)
    for d in candidates:
        win.add(_plane_cost(sweep, float(d)))
    step = candidates[1] - candidates[0] if len(candidates) > 1 else 0.0
    return (candidates[0] + win.subpixel() * step).astype(np.float32), win


def _candidates(lo: float, hi: float, step: float) -> np.ndarray:
    """Evenly spaced candidates from ``lo`` to ``hi``, at most ``step`` apart."""
    n = int(math.ceil((hi - lo) / step - 1e-9)) + 1
    if n > MAX_PLANES:
        raise ValueError(
            f"plane_sweep: d_range ({lo:g}, {hi:g}) at a step of {step:g} px per view step is {n} candidates, "
            f"more than {MAX_PLANES}; narrow d_range or raise step_px"
        )
    return np.linspace(lo, hi, max(n, 2))


def _check_range(lo: float, hi: float, shape: tuple[int, int], max_offset: float) -> None:
    """A range whose shifts move every view out of the frame is refused before the sweep."""
    limit = max(shape) / max_offset
    if max(abs(lo), abs(hi)) > limit:
        raise ValueError(
            f"plane_sweep: d_range ({lo:g}, {hi:g}) shifts views by more than the image size; "
            f"|d| must stay within {limit:g} px per view step on this grid"
        )


def _offset_extent(offsets: np.ndarray) -> tuple[float, float]:
    """The nearest and the farthest view from the centre, in view steps along the larger axis."""
    reach = np.abs(offsets).max(axis=-1)
    reach = reach[reach > 0]
    return float(reach.min()), float(reach.max())


def _coarse_range(colours: list[list[np.ndarray]], offsets: np.ndarray, centre, p: PlaneSweepParams,
                  fine_step: float) -> tuple[float, float]:
    """The candidate range from a sweep at ~COARSE_SIZE px (step 1 of the module docstring).

    The margin is at least two fine steps, so that the scene's extremes are
    inner candidates, whose neighbours the sub-pixel fit needs.
    """
    H, W = colours[0][0].shape[:2]
    f = max(1, math.ceil(min(H, W) / COARSE_SIZE))
    size = (max(1, round(W / f)), max(1, round(H / f)))
    small = [[cv2.resize(v, size, interpolation=cv2.INTER_AREA) for v in row] for row in colours] if f > 1 else colours
    farthest = _offset_extent(offsets)[1]
    step = COARSE_STEP_PX / farthest
    reach = min(size) / 4 / farthest
    d, win = _sweep(_prepare(small, offsets, centre, p, radius=max(1, p.radius // f)), _candidates(-reach, reach, step))
    confident = win.confidence() > _CONFIDENT
    margin = max(COARSE_MARGIN * step * f, 2 * fine_step)
    if not confident.any():  # no texture anywhere: nothing to search, stay around the focal plane
        return -margin, margin
    lo, hi = np.percentile(d[confident], [0.5, 99.5])
    return float(lo) * f - margin, float(hi) * f + margin


@register_estimator("plane_sweep", params=PlaneSweepParams, needs_views=ViewsNeeded.ALL,
                    summary="cost volume over all views (colour + gradient), guided aggregation, half-grid occlusion selection")
def plane_sweep(lf, p: PlaneSweepParams) -> EstimateResult:
    """The centre view's disparity by the five steps of the module docstring."""
    offsets, centre = lf.view_offsets(), lf.centre_index
    nearest, farthest = _offset_extent(offsets)
    step = p.step_px / nearest
    if p.d_range is not None:  # refused before any work
        _check_range(*p.d_range, lf.image_shape, farthest)
        _candidates(*p.d_range, step)
    colours = [[encoded_colour(v) for v in row] for row in lf.views]  # a list: stacking would copy 80 MB at 5x5x512^2
    lo, hi = p.d_range if p.d_range is not None else _coarse_range(colours, offsets, centre, p, step)
    d, win = _sweep(_prepare(colours, offsets, centre, p, p.radius), _candidates(lo, hi, step))
    confidence = win.confidence()
    _warn_at_ends(win, confidence, (lo, hi))
    return EstimateResult(d, confidence)


def _warn_at_ends(win: _Winner, confidence: np.ndarray, d_range: tuple[float, float]) -> None:
    confident = confidence > _CONFIDENT
    at_end = (win.index == 0) | (win.index == win.count - 1)
    frac = float((at_end & confident).sum()) / max(1, int(confident.sum()))
    if frac > MAX_AT_END:
        warnings.warn(
            f"plane_sweep: {frac:.0%} of the confident pixels take an end of the candidate range "
            f"({d_range[0]:g}, {d_range[1]:g}); the scene's disparity may lie outside it - widen d_range",
            EstimateWarning,
            stacklevel=2,
        )
