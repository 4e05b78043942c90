"""Algorithm 1 (LFRefocus) of Alain & Smolic 2021, lines 2-10, for ``spatio_angular`` and ``spatio_angular_ms``."""

from __future__ import annotations

import numpy as np

from lfbench.ops.aperture import Aperture
from lfbench.ops.composite import all_in_focus_image, composite
from lfbench.ops.defocus import disparity_bins
from lfbench.ops.layer_pass import MAX_TAPS
from lfbench.ops.masked_blur import LayerSums
from lfbench.ops.pyramid import max_level_for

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
    shape = Aperture.of(params)
    rho_A, d_F = request.aperture, request.focus
    D = np.asarray(request.disparity, dtype=np.float64)  # line 3: D_{i_r,j_r}
    centre = all_in_focus_image(lf, request.centre)  # line 2: I_{i_r,j_r}
    H, W = lf.image_shape
    bins = disparity_bins(D, d_F, rho_A, bin_px=params.bin_px)  # line 4 and the loop's steps
    sums = LayerSums()
    if bins:
        settings = BlurSettings(
            rho_A, shape, params.supersample, params.mask_interpolation, params.interpolation,
            max_cell_px=params.max_cell_px if multiscale else None,
            max_level=max_level_for((H, W)) if multiscale else 0, backend=params.backend,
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
        centre, D, d_F, rho_A, bg, fg, denominator=params.denominator, foreground_alpha=params.foreground_alpha
    )


def _copies_needed(bins, settings: BlurSettings, params) -> bool:
    """Whether a bin may need the views' shifted copies: one outside the one pass (a multi-scale level above 0,
    a kernel over :data:`lfbench.ops.layer_pass.MAX_TAPS` taps - a cell of ~(|d - d_F| + 2)^2 -, soft or
    centre masks, or the Dr.Jit backend)."""
    if params.masks != "warped" or params.mask_interpolation != "nearest" or params.backend == "drjit":
        return True
    return any(settings.level(b.delta) > 0 or (abs(b.delta) + 3) ** 2 > MAX_TAPS for b in bins)
