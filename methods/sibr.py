"""sibr - single-image depth-based bokeh rendering, as compared in Alain & Smolic 2021 (Sec. 4).

The multi-scale filter of ``spatio_angular_ms`` applied to the centre view
alone: one "view" at offset 0 whose kernel is the whole CoC (Eq. 10 without
the cell condition), ``C_{rho_C} / |C_{rho_C}|`` with rho_C = rho_A |d - d_F|
(Eq. 6), in the aperture shape (point-reflected for the foreground, as the
light-field methods produce).  The disparity bins, masks, pyramid (sigma =
1/2) and the Eq. 12 compositing are the same as ``spatio_angular_ms``, but the
level of a bin is chosen from its CoC radius in pixels, ``l = min l >= 0 with
rho_C 2^-l <= max_radius_px``: the whole disk is the kernel, so only rho_C
matters, and a light field subsampled by alpha (d_F alpha, rho_A / alpha,
D alpha: the same rho_C) gives the same image at every alpha (tested).  The
bins are in CoC px too (width bin_px / rho_A in |d - d_F|); only the centre view's pixels exist, so nothing hidden
behind a foreground edge can show through its blur (the classic
single-image limitation the light-field methods avoid).

Needs the centre view's disparity.  Parameters: aperture_shape, blades,
rotation, bin_px, mask_interpolation, denominator, foreground_alpha,
supersample, max_radius_px (largest CoC radius filtered at any level, px;
default 4, which at rho_A = 2 is the same level as spatio_angular_ms's
max_cell_px = 2), sigma (0.5 only).
"""

from __future__ import annotations

from dataclasses import dataclass

from lfbench import register_method
from lfbench.ops import layered as bokeh


@dataclass(frozen=True)
class SIBRParams(bokeh.BokehParams):
    max_radius_px: float = 4.0
    sigma: float = 0.5


@register_method("sibr", params=SIBRParams, needs="centre",
                 summary="single-image depth-based bokeh (multi-scale filter on the centre view)")
def sibr(lf, request, params):
    return bokeh.lf_refocus(lf, request, params, multiscale=True, single_image=True)
