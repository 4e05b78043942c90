"""slfr, slfr_gt - selective light field refocusing (Wang, Yang, Guo, Xiao, An, IEEE SPL 26(1), 2019).

Compared in Alain & Smolic 2021 (Sec. 4, Tables 1-3, "SLFR") with the
authors' Matlab code and its recommended parameters; this is our Python
reading of that code (``YingqianWang/Selective-LF-Refocusing``, commit
dd11b47): same steps, same defaults, file and line named at each.

1. **Views**: the 3x3 views around the refocus view at the grid's own
   spacing (the code's ``m = 3`` camera array, ``Demo_run.m`` line 17;
   Alain & Smolic: "by design [SLFR] only uses 3x3 SAIs").  A grid without them (fewer than 3 views on
   an axis, or a refocus position that is no view or sits at the edge)
   raises NotImplementedError, recorded as "x" in the tables.
2. **Disparity** of the refocus view (``slfr``): local estimate, reliability
   and RGDP, :mod:`.disparity`; ``slfr_gt`` takes the request's disparity
   (ground truth) instead.
3. **Bokeh** of the centre view from that disparity with the CoC radius
   ``rho_A |d - d_F|`` (Eq. 6): :mod:`.bokeh`.
4. **Super-resolution** of the in-focus region from the 3x3 views, at 2x,
   regularised towards the bokeh image where defocused: :mod:`.superres`.
5. The 2x result brought back to the light field's resolution by the
   SR's own downsampling (``imresize(., 1/2)``, bicubic): lfbench scores at
   the input resolution, and under that operator the fidelity term makes
   the in-focus region agree with the views.  Alain & Smolic do not say how
   they compared SLFR's 2x output.

Values: the code works on 8-bit images as doubles in [0, 255], and its
BTV step and reliability epsilon are in those units; the views (lfbench's
linear RGB) are multiplied by 255 for the computation and the result
divided by it; in floating point throughout (the code's ``imresize`` and
``ImWarp`` of ``uint8`` views round to whole levels).  Linear RGB, not sRGB
as in the PNGs the code reads: all lfbench methods filter linear values.

Parameters (:class:`SLFRParams`; ``slfr_gt``: :class:`SLFRGTParams`):
``iterations`` (NoI = 10), ``decay`` (a = 15), ``threshold`` (b = 0.3),
``bokeh_weight`` (lambda_b = 5), ``Demo_run.m`` lines 43-45 and 47; ``slfr``
also ``layers`` (``depth_res = 20``, line 20) and ``disparity_range``, the
disparity range searched (``slope_begin`` /
``slope_end``, line 19, set per scene by hand there, from the two numbers HCI
ships in each scene's ``parameters.cfg``; by default here the range a coarse
plane sweep of the 3x3 views finds, :mod:`lfbench.ops.view_range`: ``slfr``
reads no ground truth).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lfbench import note_range_source, register_method
from lfbench.ops.view_range import range_from_views
from lfbench.core.validate import choice, integer, number

from .bokeh import bokeh
from .disparity import estimate_disparity
from .resample import downsample2
from .superres import super_resolve

VALUE_SCALE = 255.0  # the code's 8-bit range
_NEIGHBOURS = np.array([(a, b) for a in (-1, 0, 1) for b in (-1, 0, 1)], np.float64)  # row-major, as the code's files


@dataclass(frozen=True)
class SLFRGTParams:
    """Parameters of ``slfr_gt`` (and of ``slfr``); defaults from ``Demo_run.m``.

    Attributes
    ----------
    iterations : int in [0, 100]
        Steepest-descent steps of the super-resolution (NoI, 10).
    decay : float in (0, 1000]
        Slope a of the sigmoid that turns the relative defocus into the bokeh weight (15).
    threshold : float in (0, 1]
        Its threshold b, a fraction of the scene's disparity range (0.3).
    bokeh_weight : float in [0, 1000]
        Weight lambda_b of the bokeh term (5).
    grid : {"3x3", "any"}
        ``"3x3"`` (default): the input must be a 3x3 grid, as Alain & Smolic ran
        SLFR ("by design [it] only uses 3x3 SAIs from the input light fields,
        which corresponds to the maximum subsampling factor"), so every other
        setting is "x" in the tables, as in theirs; ``"any"``: the 3x3 views
        around the refocus view of a larger grid.
    """

    iterations: int = 10
    decay: float = 15.0
    threshold: float = 0.3
    bokeh_weight: float = 5.0
    grid: str = "3x3"

    def __post_init__(self):
        choice("grid", self.grid, ("3x3", "any"))
        integer("iterations", self.iterations, 0, 100)
        number("decay", self.decay, 0, 1000)
        number("threshold", self.threshold, 0, 1)
        number("bokeh_weight", self.bokeh_weight, 0, 1000, low_open=False)


@dataclass(frozen=True)
class SLFRParams(SLFRGTParams):
    """Parameters of ``slfr``: :class:`SLFRGTParams` plus its own disparity search.

    Attributes
    ----------
    layers : int in [2, 256]
        Disparities tried between the range's ends (depth_res, 20).
    disparity_range : (d_min, d_max) or None
        The range searched, px per view step of the light field, d_min < d_max;
        None: found from the 3x3 views by a coarse plane sweep (:func:`lfbench.ops.view_range.range_from_views`).
    """

    layers: int = 20
    disparity_range: tuple | None = None

    def __post_init__(self):
        super().__post_init__()
        integer("layers", self.layers, 2, 256)
        r = self.disparity_range
        if r is not None:
            try:
                lo, hi = (float(v) for v in r)
                ok = np.isfinite(lo) and np.isfinite(hi) and lo < hi and not any(isinstance(v, (bool, str)) for v in r)
            except (TypeError, ValueError):
                ok = False
            if not ok:
                raise ValueError(f"disparity_range must be (d_min, d_max) with finite d_min < d_max, got {r!r}")
            object.__setattr__(self, "disparity_range", (lo, hi))


def neighbour_views(lf, request, grid: str = "any") -> np.ndarray:
    """The 3x3 views around the refocus view, ``(9, H, W, 3)`` row-major; NotImplementedError where the grid has none
    (or, with ``grid="3x3"``, where the grid is not exactly 3x3)."""
    if grid == "3x3" and tuple(lf.grid_shape) != (3, 3):
        raise NotImplementedError(
            f"slfr runs on a 3x3 grid, as in Alain & Smolic's comparison (the maximum subsampling); this one is "
            f"{lf.grid_shape[0]}x{lf.grid_shape[1]} (pass grid='any' to use the 3x3 views around the refocus view)"
        )
    out = []
    for o in _NEIGHBOURS:
        ij = lf.view_index(np.asarray(request.centre, np.float64) + o)
        if ij is None:
            raise NotImplementedError(
                f"slfr needs the 3x3 views around the refocus view {request.centre} at the grid's spacing; "
                f"the {lf.grid_shape[0]}x{lf.grid_shape[1]} grid has no view at offset {tuple(o.tolist())}"
            )
        out.append(lf.views[ij])
    return np.stack(out)


def _search_layers(views: np.ndarray, params: SLFRParams) -> np.ndarray:
    """``SLOPE = linspace(slope_begin, slope_end, depth_res)`` (``Demo_run.m`` line 21) for the 3x3 ``views``
    (9, H, W, 3), linear values.

    The authors set ``slope_begin`` / ``slope_end`` per scene by hand (HCI ships them in each scene's
    ``parameters.cfg``); here ``disparity_range``, else the range a coarse plane sweep of the 3x3 views finds
    (:func:`lfbench.ops.view_range.range_from_views`): never the light field's ground truth.
    """
    if params.disparity_range is not None:
        lo, hi = params.disparity_range
        note_range_source("params")
    else:
        lo, hi = range_from_views(views.reshape(3, 3, *views.shape[1:]), _NEIGHBOURS.reshape(3, 3, 2), (1, 1))
        note_range_source("views")
    if not lo < hi:
        raise ValueError(f"slfr's disparity range is empty: [{lo:g}, {hi:g}]; pass disparity_range=(d_min, d_max)")
    return np.linspace(float(lo), float(hi), int(params.layers))


def slfr_refocus(lf, request, params, disparity=None) -> np.ndarray:
    """Steps 1-5 of the module docstring; ``disparity`` (H, W) replaces the own estimate (``slfr_gt``)."""
    views = neighbour_views(lf, request, params.grid)
    slopes = _search_layers(views, params) if disparity is None else None
    views = views * np.float32(VALUE_SCALE)  # step 1, 8-bit units
    centre = views[4]
    D = estimate_disparity(views, _NEIGHBOURS, slopes) if disparity is None else disparity
    D = np.asarray(D, np.float64)
    B = bokeh(centre, D, request.focus, request.aperture)  # step 3
    hr = super_resolve(views, _NEIGHBOURS, request.focus, D, B, params)  # step 4
    return downsample2(hr) / np.float32(VALUE_SCALE)  # step 5


@register_method("slfr", params=SLFRParams, needs="none",
                 summary="selective LF refocusing (Wang et al. 2019): own disparity, bokeh + 2x SR of the 3x3 views")
def slfr(lf, request, params):
    return slfr_refocus(lf, request, params)


@register_method("slfr_gt", params=SLFRGTParams, needs="centre",
                 summary="slfr with the given (ground-truth) disparity of the refocus view")
def slfr_gt(lf, request, params):
    return slfr_refocus(lf, request, params, disparity=request.disparity)
