"""spatio_angular - the proposed filter of Alain & Smolic 2021 (Eq. 9-12, Algorithm 1).

Shift-and-sum with a disparity-dependent blur applied to every shifted view
*after* the shift and *before* the sum, so that each view fills its own part
of the circle of confusion and a sparse grid gives a filled bokeh instead of
separate copies.  The kernel geometry and the per-bin machinery live in
:mod:`lfbench.ops.layered` (shared with ``spatio_angular_ms`` and ``sibr``); this
file is Algorithm 1 step by step.

Needs the refocus (centre) view's disparity D (``needs="centre"``).

How the paper's ambiguities are resolved (details next to the code in
:mod:`lfbench.ops.layered`):

* Eq. 10 kernel: view o's lattice cell of side |d - d_F| around its copy,
  intersected with the CoC, normalised by the CoC area: the cells tile the
  CoC, the masses of all views sum to 1, and views whose cell crosses the
  aperture rim contribute their clipped part.  Each cell is rasterised at its
  copy's exact sub-pixel position (one partition of a shared sub-sample grid),
  so a point's bokeh is uniform also when o (d - d_F) is no whole pixel
  (max/min inside the disk 1.000 at d - d_F = 4.5 and 3.3, tested); cells
  under 2.5 px are drawn partly around the pixel their content is read at,
  which keeps fine texture registered (``lfbench.ops.layered.exact_weight``).  "|k - i| <= |d - d_F|" is read
  as that cell (half-width |d - d_F| / 2).
* Disparity loop: half-open bins of width ``bin_px / rho_A`` in |d - d_F|
  counted outwards from 1/(2 rho_A) (CoC radius step ``bin_px`` px; the paper's
  unit step at rho_A = 1); each bin uses the mean disparity of its pixels.
* alpha_d (``masks``): Eq. 11 multiplies view (i, j) by "a binary mask
  identifying pixels corresponding to the disparity value d"; we read it as
  *that view's own* pixels at d (default ``"warped"``): each view's disparity
  is the centre's D forward-warped into it (z-buffer, nearer wins; holes -
  what the centre cannot see - filled from the farther neighbour, i.e. the
  paper's view synthesis by disparity warping; ``lfbench.ops.layered.warp_disparity``),
  so still ``needs="centre"``.  ``"centre"`` keeps the first reading: the
  centre view's bin mask moved to each view's copy of it (``alpha_d(y + o
  (d - d_F))``).  Where a side view's copy of a background point shows an
  occluder, that reading blurs the occluder's colour into the background
  (ghost bars) and never uses the background the side views see behind it:
  on the rendered HCI fence (9x9 at 512 px, subsampled by 2, rho_A = 2,
  d_F = 0) 28.1 dB against dense SAS with ``"centre"``, 46.9 dB with
  ``"warped"`` (SAS on the same 5x5: 37.4 dB); planes 36.4 -> 47.8 dB.
  In-focus pixels stay the centre view's (alpha_F, Eq. 12), so background
  hidden in the centre view but *in focus* is still missing (as in sibr).
* Sides, our sign (d > 0 near): background d - d_F < -1/(2 rho_A), foreground
  d - d_F > 1/(2 rho_A), in focus otherwise (Eq. 8).  The paper's d_end =
  -1/(2 rho_A) for the background and d_start = 1/(2 rho_A) for the foreground
  are these bounds on d - d_F (line 13 subtracts d_F); by Eq. 2 the paper's
  d > 0 is also near, so background means d - d_F < 0 there too.
* Eq. 12: "+ 1" in the denominator read as a misprint of "+ alpha_F"
  (``denominator``; the printed form halves the blurred background).
* alpha_f: the paper's ``I_f^d > 0`` makes the blurred foreground opaque
  wherever any of it lands, so a foreground's soft rim hides the background
  that SAS (and a real lens) shows through it (29.7 dB against SAS on the
  dense two-plane test, against 41.4 dB otherwise).  Default ``"coverage"``:
  the normalised foreground composited with opacity ``min(I_f^d, 1)``;
  ``"binary"`` keeps the paper's.  See :func:`lfbench.ops.layered.composite`.
* The refocus position must be a view (the all-in-focus image of line 2);
  the paper's view synthesis for other positions is not implemented.

Parameters
----------
interpolation : {"bilinear", "nearest", "bicubic", "fourier"}
    How the sub-pixel part of the refocusing shift (Eq. 9) reads a view's
    content.  The views are shifted by whole pixels only; each view's copy of
    a bin is read at its exact position by a bilinear read folded into the
    kernel ("nearest": the nearest pixel), and its cell is drawn at that exact
    sub-pixel position (cells of 2.5 px and more), so the cells tile the CoC
    whatever the fraction (uniform bokeh; :func:`lfbench.ops.layered.copy_residuals`).  "bicubic" and
    "fourier" read bilinearly too (accepted for a common parameter set with
    ``sas``).  In-focus pixels are the centre view's and are never resampled.
border : {"edge", "zero", "reflect"}
    What a shift brings in at the image border (see :mod:`lfbench.ops.shift`).
aperture_shape : {"disk", "polygon", "square"}; blades (polygon), rotation (radians)
bin_px : float > 0
    CoC-radius step between disparity bins, px (default 1).
mask_interpolation : {"nearest", "bilinear"}
    With ``masks="centre"``: how alpha_d is moved to each view's copy
    (nearest keeps it binary).  With ``"warped"`` the masks are the views'
    own, binary; "bilinear" then only selects the dense code path.
masks : {"warped", "centre"}
    alpha_d per view from its warped disparity (default) or the centre's
    mask moved to the copies (the paper-literal reading, for comparison).
denominator : {"alpha_F", "one"}
    Eq. 12 denominator term: our reading (default) or as printed.
foreground_alpha : {"coverage", "binary"}
    alpha_f as the foreground's coverage (default) or as printed (I_f^d > 0).
supersample : int >= 1
    Minimum sub-samples per pixel and axis when rasterising kernels.
"""

from __future__ import annotations

from dataclasses import dataclass

from lfbench import register_method
from lfbench.ops import layered as bokeh


@dataclass(frozen=True)
class SpatioAngularParams(bokeh.ViewFilterParams):
    """All fields are shared with spatio_angular_ms (see the module docstring)."""


@register_method("spatio_angular", params=SpatioAngularParams, needs="centre",
                 summary="Alain & Smolic 2021 spatio-angular filter, single scale (Eq. 9-12, Alg. 1)")
def spatio_angular(lf, request, params):
    # Algorithm 1 (lines 2-10) is lfbench.ops.layered.lf_refocus: all-in-focus centre view,
    # Eq. 9 shift, DISPBLUR (Eq. 10-11) per side, alpha_F / alpha_f, Eq. 12.
    return bokeh.lf_refocus(lf, request, params)
