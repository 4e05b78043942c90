"""spatio_angular, spatio_angular_ms - the proposed filter of Alain & Smolic 2021 (Eq. 9-12, Algorithm 1).

Shift-and-sum with a disparity-dependent blur applied to every shifted view
*after* the shift and *before* the sum, so that each view fills its own part
of the circle of confusion and a sparse grid gives a filled bokeh instead of
separate copies.  ``spatio_angular_ms`` is the same filter with each
disparity bin blurred at a level of a pyramid with sigma = 1/2 (Sec. 3).
Both need the refocus (centre) view's disparity D (``needs="centre"``).

Where each step is, in the order of Algorithm 1:

* line 2, the all-in-focus image (the refocus position must be a view):
  :func:`lfbench.ops.composite.all_in_focus_image`;
* line 4 and the disparity loop, the CoC radius (Eq. 6) and the in-focus
  threshold (Eq. 8): :mod:`lfbench.ops.defocus` (half-open bins of width
  ``bin_px / rho_A`` in |d - d_F| counted outwards from 1/(2 rho_A); each bin
  uses the mean disparity of its pixels);
* line 5, Eq. 9: :mod:`.shift` (whole-pixel shifts; the rest goes into the kernels);
* Eq. 10, each view's kernel - its lattice cell of side |d - d_F| around its
  copy, intersected with the CoC, drawn at the copy's exact sub-pixel
  position, so the cells tile the CoC (max/min inside a point's disk 1.000 at
  d - d_F = 4.5 and 3.3, tested): :mod:`.kernels`;
* Eq. 11's alpha_d, each view's own pixels of a bin (``masks="warped"``) or
  the centre's moved to the copies (``"centre"``): :mod:`.masks`;
* lines 11-22, DISPBLUR (Eq. 11): :mod:`.dispblur`, on the machinery of
  :mod:`lfbench.ops.masked_blur` (compiled: every level-0 bin in every view in
  one pass, :mod:`lfbench.ops.layer_pass`); the multi-scale levels: :mod:`.multiscale`;
  how both blur (aperture, reads, levels): :class:`.settings.BlurSettings`;
* lines 8-10, Eq. 12 (``+ 1`` in the denominator read as a misprint of
  ``+ alpha_F``; alpha_f as the foreground's coverage):
  :func:`lfbench.ops.composite.composite`;
* Algorithm 1 itself: :func:`.lfrefocus.lf_refocus`.

Beyond the paper's protocol (``FEATURES``): a tilted focal plane
d_F(x, y) = d_0 + g_x x + g_y y by the plane stack of :mod:`lfbench.ops.tilt`
(flat planes at most Eq. 8's band 1/(2 rho_A) apart, each pixel the blend of
the two that bracket its d_F, so a point on the plane keeps a CoC under
1/2 px); an aperture wider than the views reach by the border views' cells
extended outwards to the CoC (:func:`.kernels.view_kernels`, ``grid=``);
rho_A < 1 and the ring and mask apertures through the same kernels.

``spatio_angular_matting`` is ``spatio_angular`` with Eq. 12's three masks
(in focus, foreground, background) replaced by their guided mattes, the
all-in-focus centre view the guide, against disparity errors at the masks'
edges (the paper's future work): :func:`lfbench.ops.composite.matted`,
:mod:`lfbench.ops.matting`.

``spatio_angular_pyramid`` is the printed multi-scale filter without Eq. 10's
kernels (one tap per view: the pyramid's blur alone), the baseline that
measures what the kernels add (:func:`.paper.lf_refocus_pyramid`).

``sibr_paper`` is the paper's SIBR: the printed multi-scale filter on the
centre view alone (:mod:`.sibr_paper`).

``spatio_angular.binary_alpha`` and the other ablation variants are
``spatio_angular`` with one of its additions over the printed filter
switched off (:mod:`.ablation`).  At a far focal plane (``hard``'s
``focus_far`` group) lfbench's filter scores above the printed one; the
ablation (``reports/ablation/``) puts most of that on the soft foreground
coverage.

``spatio_angular_paper`` and ``spatio_angular_paper_ms`` are the filter as
printed, for comparison (one centre mask for every view, Eq. 10's windows
of half-width |d - d_F| on whole pixels, the unit disparity step, binary
alpha_f): :mod:`.paper`, :mod:`.paper_kernels`.

Parameters: :class:`.params.SpatioAngularParams`, :class:`.params.SpatioAngularMSParams`,
:class:`.params.SpatioAngularMattingParams`, :class:`.params.SpatioAngularPaperParams`.
"""

from __future__ import annotations

from lfbench import register_method

from .lfrefocus import lf_refocus
from .paper import lf_refocus_paper, lf_refocus_pyramid
from .params import (
    SpatioAngularMattingParams,
    SpatioAngularMSParams,
    SpatioAngularPaperParams,
    SpatioAngularParams,
)
from .sibr_paper import sibr_refocus_paper

__all__ = ["FEATURES", "VARIANTS", "SpatioAngularMSParams", "SpatioAngularMattingParams", "SpatioAngularPaperParams",
           "SpatioAngularParams", "lf_refocus", "lf_refocus_paper"]

#: The registered variants: name -> (parameters, Algorithm 1 (lfbench's or as printed), multi-scale, summary).
VARIANTS = {
    "spatio_angular": (SpatioAngularParams, lf_refocus, False,
                       "Alain & Smolic 2021 spatio-angular filter, single scale (Eq. 9-12, Alg. 1)"),
    "spatio_angular_ms": (SpatioAngularMSParams, lf_refocus, True,
                          "spatio-angular filter, multi-scale (pyramid sigma = 1/2)"),
    "spatio_angular_matting": (SpatioAngularMattingParams, lf_refocus, False,
                               ("spatio-angular filter with Eq. 12's masks replaced by guided mattes of the centre "
                                "view (against disparity errors at edges)")),
    "spatio_angular_paper": (SpatioAngularPaperParams, lf_refocus_paper, False,
                             "the spatio-angular filter exactly as printed (Eq. 9-12, Alg. 1; Eq. 12 '+1' read "
                             "'+alpha_F')"),
    "spatio_angular_paper_ms": (SpatioAngularPaperParams, lf_refocus_paper, True,
                                "the printed filter, multi-scale (level floor(log2 |d - d_F|), sigma = 1/2)"),
    "spatio_angular_pyramid": (SpatioAngularPaperParams, lf_refocus_pyramid, True,
                               "the printed multi-scale filter without its spatio-angular kernels (Eq. 10): the "
                               "pyramid's blur alone, a baseline"),
}


#: What each variant serves beyond the paper's protocol (:data:`lfbench.refocusing.registry.FEATURES`): a tilted
#: focal plane through the plane stack (:mod:`lfbench.ops.tilt`), an aperture past the grid through the border
#: views' unbounded cells (:func:`.kernels.view_kernels`, ``grid=``).  The matted variant is left out: its
#: mattes read 2 r px beyond a plane's crop, which the stack's margin does not hold.
FEATURES = {"spatio_angular": ("tilt", "wide_aperture"), "spatio_angular_ms": ("tilt", "wide_aperture")}


def _variant(name: str, refocus, multiscale: bool):
    """The method function of one variant: Algorithm 1 at one or several scales."""

    def method(lf, request, params):
        return refocus(lf, request, params, multiscale=multiscale)

    method.__name__ = method.__qualname__ = name
    return method


for _name, (_params, _refocus, _multiscale, _summary) in VARIANTS.items():
    register_method(_name, params=_params, needs="centre", summary=_summary,
                    features=FEATURES.get(_name, ()))(_variant(_name, _refocus, _multiscale))


@register_method("sibr_paper", params=SpatioAngularPaperParams, needs="centre",
                 summary="SIBR as the paper compares it: the printed multi-scale filter on the centre view alone "
                         "(whole CoC, level floor(log2 |d - d_F|))")
def sibr_paper(lf, request, params):
    return sibr_refocus_paper(lf, request, params)


from . import ablation  # noqa: E402,F401  (registers the ablation variants, after the methods they vary)
