"""``sibr_paper`` - single-image bokeh rendering as Alain & Smolic 2021 compare it (Sec. 4): "our multi-scale
method applied to a single image, which can be seen as a single image depth-based bokeh rendering (SIBR)".

The printed multi-scale filter (:mod:`.paper`) with the centre view as its only view:

* the disparity loop of DISPBLUR at the printed unit step, each bin with the CoC of its loop value
  (:func:`.paper.loop_bins`);
* each bin at level ``l = floor(log_2 |d - d_F|)`` of the centre view's box pyramid (sigma = 1/2,
  :func:`.paper.paper_level`), ``|d - d_F|`` on the grid the method sees - so, as the paper's SIBR, its
  image changes with alpha_s (lfbench's ``sibr`` picks the level from the CoC in pixels and does not);
* the kernel: one view has no lattice of copies to share the CoC with, so Eq. 10's window condition
  does not apply and each bin's kernel is the whole CoC, ``C_{rho_C} / |C_{rho_C}|`` (Eq. 6; radius
  ``rho_A |d - d_F| 2^-l`` at level l, tested at pixel centres, divided by the disk's area, as
  :mod:`.paper_kernels` reads Eq. 10): :func:`.paper_kernels.paper_coc_disk`;
* alpha_d the centre's pixels of the bin (its box average above level 0);
* Eq. 12 as the printed filter reads it: alpha_F binary (Eq. 8), alpha_f = I_f^d > 0, and the
  denominator's ``+ 1`` read as ``+ alpha_F`` (``denominator="alpha_F"``: as printed it darkens every
  blurred background pixel by ``I_b^d / (I_b^d + 1)``, which no published score shows;
  ``denominator="one"`` keeps it).

Parameters: :class:`.params.SpatioAngularPaperParams` (``denominator``, ``foreground_alpha``).  Needs the
centre view's disparity.
"""

from __future__ import annotations

import numpy as np

from lfbench.ops.composite import all_in_focus_image, composite
from lfbench.ops.masked_blur import CentreMask, CopyPlacement, LayerKernels, LayerSums, blur_sparse, crop_around
from lfbench.ops.pyramid import Pyramid, downsample_mask, max_level_for

from .paper import loop_bins, paper_level
from .paper_kernels import paper_coc_disk


def sibr_refocus_paper(lf, request, params) -> np.ndarray:
    """The module docstring's steps: the printed multi-scale filter on the centre view alone."""
    rho_A, d_F = request.aperture, request.focus
    D = np.asarray(request.disparity, dtype=np.float64)
    centre = all_in_focus_image(lf, request.centre)
    H, W = lf.image_shape
    pyramid = Pyramid(centre[None])
    top = max_level_for((H, W))
    sums = LayerSums()
    for b in loop_bins(D, d_F, rho_A):
        lvl = min(paper_level(b.delta), top)
        V = pyramid.level(lvl)
        size = V.shape[1:3]
        mask, box0 = (b.mask, b.bbox) if lvl == 0 else downsample_mask(b.mask, b.bbox, lvl)
        kernels = LayerKernels([paper_coc_disk(b.delta * 2.0**-lvl, rho_A)], [None])
        box = crop_around(box0, kernels.half + 1, size)
        # Eq. 11 with the one view: (I x alpha_d) * h and alpha_d * h
        sums.add(b.side, lvl, size, box, blur_sparse(V, CentreMask(mask, box0), kernels, CopyPlacement.zero(1), box))
    return composite(centre, D, d_F, rho_A, sums.collapse(-1, (H, W)), sums.collapse(1, (H, W)),
                     denominator=params.denominator, foreground_alpha=params.foreground_alpha)
