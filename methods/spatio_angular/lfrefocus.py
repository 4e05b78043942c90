"""Algorithm 1 (LFRefocus) of Alain & Smolic 2021, lines 2-10, for ``spatio_angular`` and ``spatio_angular_ms``."""

from __future__ import annotations

import numpy as np

from lfbench.core import rules
from lfbench.ops.aperture import Aperture
from lfbench.ops.composite import all_in_focus_image, composite
from lfbench.ops.defocus import disparity_bins
from lfbench.ops.layer_pass import MAX_TAPS
from lfbench.ops.masked_blur import LayerSums
from lfbench.ops.pyramid import level_for, max_level_for
from lfbench.ops.tilt import SUPPORT_PX, refocus_on_planes, stack_margin

from .dispblur import dispblur
from .masks import view_pixel_index
from .settings import BlurSettings
from .shift import shift_to_focus, views_in_aperture

#: Bytes per pixel of a view while it is blurred: its map of bin codes (int16: 2) and slack (2) when every
#: bin goes through the one pass, which reads the views in place; a shifted copy (12) and its pyramid (4)
#: besides when some bin needs them (:func:`_copies_needed`).  The paper's and ci suites' grids fit in one group.
BYTES_PER_VIEW_PIXEL = 4
BYTES_PER_COPIED_VIEW_PIXEL = 20
VIEW_GROUP_BYTES = 2 * 2**30


def lf_refocus(lf, request, params, *, multiscale: bool = False) -> np.ndarray:
    """The refocused image of ``request``; ``multiscale`` blurs each bin at its pyramid level (``params.max_cell_px``)."""
    return refocus_with(lf, request, params, Aperture.of(params), multiscale=multiscale)


def refocus_with(lf, request, params, shape: Aperture, *, multiscale: bool = False) -> np.ndarray:
    """:func:`lf_refocus` through the aperture ``shape`` (any :class:`lfbench.ops.aperture.Aperture`).

    A tilted focal plane (``request.tilted``) is refocused as a stack of flat planes spaced by at most
    Eq. 8's band (:func:`lfbench.ops.tilt.refocus_on_planes`, its error bound there), each on the strip
    where it is blended plus the margin the filter reads (:func:`lfbench.ops.tilt.stack_margin`; the
    multi-scale levels add two level pixels, their splat and upsampling); a flat one is Algorithm 1 as is.
    """
    H, W = lf.image_shape
    max_level = max_level_for((H, W)) if multiscale else 0
    if not request.tilted:
        return _flat_refocus(lf, request, params, shape, max_level if multiscale else None)
    o_max = min(float(np.abs(request.offsets).max()), request.aperture + 1.0)  # views whose cell meets A

    def reach(focus: float, delta_max: float) -> int:
        lvl = min(level_for(delta_max, params.max_cell_px), max_level) if multiscale else 0
        extra = 2 * 2**lvl if lvl > 0 else 0
        return stack_margin(o_max, focus, delta_max, request.aperture, SUPPORT_PX + extra)

    def flat(lf_crop, request_crop):
        return _flat_refocus(lf_crop, request_crop, params, shape, max_level if multiscale else None)

    return refocus_on_planes(lf, request, flat, reach, align=2**max_level)


def _flat_refocus(lf, request, params, shape: Aperture, max_level: int | None) -> np.ndarray:
    """Algorithm 1 on the flat plane ``request.focus``; ``max_level`` None for single scale, else the deepest
    pyramid level (that of the whole image when ``lf`` is a crop of it)."""
    rho_A, d_F = request.aperture, request.focus
    D = np.asarray(request.disparity, dtype=np.float64)  # line 3: D_{i_r,j_r}
    centre = all_in_focus_image(lf, request.centre)  # line 2: I_{i_r,j_r}
    H, W = lf.image_shape
    bins = disparity_bins(D, d_F, rho_A, bin_px=params.bin_px)  # line 4 and the loop's steps
    sums = LayerSums()
    if bins:
        multiscale = max_level is not None
        settings = BlurSettings(
            rho_A, shape, params.supersample, params.mask_interpolation, params.interpolation,
            max_cell_px=params.max_cell_px if multiscale else None,
            max_level=max_level if multiscale else 0, backend=params.backend, grid=_wide_grid(request),
        )
        # Eq. 11 sums over the views, so groups of views (each with its rows of the kernels made for
        # all) give the same image with a bounded memory: all at once up to VIEW_GROUP_BYTES.
        idx = views_in_aperture(request, shape)
        n_views = len(idx)
        per_pixel = BYTES_PER_COPIED_VIEW_PIXEL if _copies_needed(bins, settings, params) else BYTES_PER_VIEW_PIXEL
        step = max(1, int(VIEW_GROUP_BYTES // (H * W * per_pixel)))
        for a in range(0, n_views, step):
            rows = slice(a, a + step) if step < n_views else None
            shifted = shift_to_focus(lf, request, shape, params.border, rows, idx)  # line 5: L^{d_F}, Eq. 9
            view_pixels = None
            if params.masks == "warped":
                # alpha_d per view: each view's own disparity, forward-warped from D (z-buffer, holes
                # from the background), in the integer-shifted frame (see .masks).
                view_pixels = view_pixel_index(D, shifted.offsets, shifted.shift, d_F, rho_A, bin_px=params.bin_px)
            sums.merge(dispblur(shifted, bins, settings, view_pixels))  # lines 6-7: DISPBLUR (Eq. 10-11)
            del shifted, view_pixels
    bg = sums.collapse(-1, (H, W))  # I_b^n, I_b^d
    fg = sums.collapse(1, (H, W))  # I_f^n, I_f^d
    # lines 8-10: alpha_F, alpha_f and Eq. 12
    return composite(
        centre, D, d_F, rho_A, bg, fg, denominator=params.denominator, foreground_alpha=params.foreground_alpha,
        matting=params.matting,
    )


def _wide_grid(request):
    """The grid's outermost offsets ``((lo_y, lo_x), (hi_y, hi_x))`` when the aperture reaches past the views
    (:func:`lfbench.core.rules.reach_problem`): their cells then fill the CoC beyond them; else None."""
    if rules.reach_problem(request.aperture, request.offsets, "the grid") is None:
        return None
    o = np.asarray(request.offsets, np.float64).reshape(-1, 2)
    return tuple(o.min(axis=0).tolist()), tuple(o.max(axis=0).tolist())


def _copies_needed(bins, settings: BlurSettings, params) -> bool:
    """Whether a bin may need the views' shifted copies: one outside the one pass (a multi-scale level above 0,
    a kernel over :data:`lfbench.ops.layer_pass.MAX_TAPS` taps - a cell of ~(|d - d_F| + 2)^2 -, soft or
    centre masks, or the Dr.Jit backend)."""
    if params.masks != "warped" or params.mask_interpolation != "nearest" or params.backend == "drjit":
        return True
    if settings.grid is not None:  # a border view's cell reaches the CoC's edge: ~(2 rho_A |d - d_F| + 3)^2
        return any(settings.level(b.delta) > 0 or (2 * settings.aperture * abs(b.delta) + 3) ** 2 > MAX_TAPS
                   for b in bins)
    return any(settings.level(b.delta) > 0 or (abs(b.delta) + 3) ** 2 > MAX_TAPS for b in bins)
