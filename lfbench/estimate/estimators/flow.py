"""``flow`` - disparity from optical flow along the centre row and column (the estimator of the paper's ref. [5]).

Alain & Smolic 2021 (Sec. 5) give their disparity-based methods disparity
"estimated by an approximate but fast approach described in [5]": Chen,
Alain & Smolic, "Fast and accurate optical flow based depth map estimation
from light fields", IMVIP 2017 - optical flow along the angular rows and
columns of the light field, each flow a disparity estimate, the estimates
aggregated simply because an edge-aware flow (they use feature flow) keeps
them consistent.  Done here with OpenCV's flow and our own edge-aware step:

1. **Views.**  The centre view and the views of its row and column
   (:attr:`ViewsNeeded.CROSS`); a 1xN or Nx1 grid has one of the two.  Each
   such view differs from the centre along one axis only, so its flow is a
   1-D disparity measurement.
2. **Flow.**  OpenCV's DIS optical flow (Kroeger et al., "Fast optical flow
   using dense inverse search", ECCV 2016) from the centre view to each view,
   on the sRGB-encoded luminance as 8-bit grey (DIS takes 8-bit grey;
   encoded values weigh dark texture like bright texture).  DIS is a
   coarse-to-fine patch search, so it needs no disparity range.  The
   settings, chosen on textured planes, the two-plane occlusion scene of
   :mod:`lfbench.estimate.synthetic` and the Middlebury pair of
   ``tests/test_estimate_real.py``: DIS runs down to the full resolution
   (``finest_scale=0``: the presets' coarser finest scales leave a bias of
   a few hundredths of a pixel); 4 px patches at a stride of 3, smaller and
   denser than the ultrafast preset's 8 and 6, for fewer bad pixels at the
   occlusion edges at about twice the time; DIS's variational refinement is
   off (it does not help these scenes and costs time).
3. **Disparity.**  A point at centre pixel ``p`` with disparity ``d``
   appears at ``p - o d`` in the view at offset ``o`` (README
   "Conventions"), so the flow is ``f = -o d`` and
   ``d = -(f . o) / |o|^2``; for a view of the centre row that is
   ``-f_x / o_x``, the flow component along the offset axis (the other
   component carries only noise).
4. **Aggregation.**  The median over the views (robust: a point occluded in
   some of them is an outlier there), and the confidence
   ``tau / (tau + MAD)`` from the views' agreement (median absolute
   deviation, ``tau = 0.05`` px: 0.5 at a spread of 0.05 px).  With a single
   view (a 1x2 grid) there is no agreement to measure: confidence is None.
5. **Refinement.**  A weighted median in windows guided by the centre view's
   encoded luminance and weighted by the confidence
   (:func:`lfbench.estimate.guided.weighted_median`, Ma et al. ICCV 2013):
   it moves the pixels that DIS's patches dragged across an occlusion edge
   back to their side of it and keeps the others' values.  A weighted
   median, not a guided filter of the map: the filter averages across a
   disparity step it cannot see in a textured guide.  The guide is grey:
   the colour guide does no better.
   ``radius = 0`` switches the refinement off.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from lfbench.core.validate import integer, number
from lfbench.estimate._images import encoded_luma, to_u8
from lfbench.estimate.guided import GuidedFilter, weighted_median
from lfbench.estimate.registry import EstimateResult, ViewsNeeded, register_estimator

MAD_SCALE = 0.05  # tau of the confidence tau / (tau + MAD), px per view step


@dataclass(frozen=True)
class FlowParams:
    """Parameters of ``flow``.

    Attributes
    ----------
    finest_scale : int in [0, 4]
        DIS stops at ``1 / 2**finest_scale`` of the resolution (0: full).
    patch_size : int in [4, 32]
        DIS patch side, px.
    patch_stride : int in [1, patch_size - 1]
        Distance between DIS patches, px.
    descent_iterations : int in [1, 256]
        DIS gradient-descent iterations per patch and scale.
    refinement_iterations : int in [0, 100]
        DIS variational refinement iterations per scale (0: off).
    radius : int in [0, 32]
        Window radius of the weighted-median refinement, px (0: no refinement).
    eps : float in (0, 1]
        Its guided-filter regularisation, encoded grey units squared.
    levels : int in [2, 256]
        Its bins (quantiles of the map), one guided filter each.
    """

    finest_scale: int = 0
    patch_size: int = 4
    patch_stride: int = 3
    descent_iterations: int = 16
    refinement_iterations: int = 0
    radius: int = 4
    eps: float = 1e-4
    levels: int = 64

    def __post_init__(self):
        integer("finest_scale", self.finest_scale, 0, 4)
        integer("patch_size", self.patch_size, 4, 32)
        integer("patch_stride", self.patch_stride, 1, self.patch_size - 1)
        integer("descent_iterations", self.descent_iterations, 1, 256)
        integer("refinement_iterations", self.refinement_iterations, 0, 100)
        integer("radius", self.radius, 0, 32)
        number("eps", self.eps, 0.0, 1.0)
        integer("levels", self.levels, 2, 256)


def _cross_views(lf) -> list[tuple[tuple[int, int], np.ndarray]]:
    """``((i, j), offset)`` of every view of the centre row and column but the centre."""
    ci, cj = lf.centre_index
    S, T = lf.grid_shape
    offsets = lf.view_offsets()
    idx = [(ci, j) for j in range(T) if j != cj] + [(i, cj) for i in range(S) if i != ci]
    return [(ij, offsets[ij]) for ij in idx]


def _dis(p: FlowParams):
    dis = cv2.DISOpticalFlow_create(cv2.DISOPTICAL_FLOW_PRESET_ULTRAFAST)
    dis.setFinestScale(p.finest_scale)
    dis.setPatchSize(p.patch_size)
    dis.setPatchStride(p.patch_stride)
    dis.setGradientDescentIterations(p.descent_iterations)
    dis.setVariationalRefinementIterations(p.refinement_iterations)
    return dis


def _view_disparity(dis, centre8: np.ndarray, view8: np.ndarray, offset: np.ndarray) -> np.ndarray:
    """``d = -(f . o) / |o|^2`` from the flow ``f`` of the centre to the view at offset ``o`` (step 3)."""
    f = dis.calc(centre8, view8, None)  # centre(p) ~ view(p + f(p))
    oy, ox = (np.float32(v) for v in offset)
    return -(f[..., 1] * oy + f[..., 0] * ox) / (oy * oy + ox * ox)


def _aggregate(estimates: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray | None]:
    """Median over the views, and the confidence ``tau / (tau + MAD)`` (None for one view; step 4)."""
    if len(estimates) == 1:
        return estimates[0], None
    stack = np.stack(estimates)
    d0 = np.median(stack, axis=0)
    mad = np.median(np.abs(stack - d0), axis=0)
    return d0, (MAD_SCALE / (MAD_SCALE + mad)).astype(np.float32)


def _refine(d0: np.ndarray, confidence: np.ndarray | None, guide: np.ndarray, p: FlowParams) -> np.ndarray:
    """The confidence-weighted median of ``D_0`` in windows guided by the centre view (step 5)."""
    if p.radius == 0:
        return d0
    return weighted_median(d0, GuidedFilter(guide, p.radius, p.eps), confidence, p.levels)


@register_estimator("flow", params=FlowParams, needs_views=ViewsNeeded.CROSS,
                    summary="DIS optical flow from the centre along its row and column, median, guided refinement (paper ref. [5])")
def flow(lf, p: FlowParams) -> EstimateResult:
    grey = encoded_luma(lf.centre)
    centre8, dis = to_u8(grey), _dis(p)
    estimates = [_view_disparity(dis, centre8, to_u8(encoded_luma(lf.views[ij])), o) for ij, o in _cross_views(lf)]
    d0, confidence = _aggregate(estimates)
    return EstimateResult(_refine(d0, confidence, grey, p).astype(np.float32), confidence)
