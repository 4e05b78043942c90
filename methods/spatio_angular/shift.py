"""Eq. 9 (Algorithm 1, line 5): the views shifted towards the refocus disparity d_F, by whole pixels.

Eq. 9, lfbench's sign (d > 0 near; the paper prints the opposite sign):
``I^{d_F}_{ij}(k, l) = I_{ij}(k - (i - i_r) d_F, l - (j - j_r) d_F)``.  It is
split into an integer shift of the views (exact, no interpolation) and the
sub-pixel rest ``frac``, which the kernels of DISPBLUR apply by drawing each
view's cell at its exact position (:func:`.kernels.copy_residuals`):
interpolating the views and then drawing the cells around whole pixels
misplaced them by up to 1/2 px (non-uniform bokeh).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lfbench.ops.aperture import Aperture
from lfbench.ops.shift import sample_shifted

from .kernels import views_touching


@dataclass(frozen=True)
class ShiftedViews:
    """The shifted light field L^{d_F} of Algorithm 1, line 5, restricted to the views that get any mass."""

    views: np.ndarray  # (N, H, W, 3) float32: I_{ij}(k - round(o d_F))
    offsets: np.ndarray  # (N, 2): o = (i - i_r, j - j_r)
    shift: np.ndarray  # (N, 2) px: round(o d_F), the part of Eq. 9 applied to the views
    frac: np.ndarray  # (N, 2) px: o d_F - round(o d_F), the rest, applied by the kernels


def shift_to_focus(lf, request, shape: Aperture, border: str) -> ShiftedViews:
    """Eq. 9 for the views whose cell meets the aperture (Eq. 10 gives the others no mass)."""
    use = views_touching(request.offsets, request.aperture, shape)
    idx = np.argwhere(use)
    offsets = request.offsets[use]
    shift = offsets * request.focus
    q = np.round(shift)
    frac = shift - q
    H, W = lf.image_shape
    views = np.empty((len(idx), H, W, 3), np.float32)
    for n, (i, j) in enumerate(idx):
        # Eq. 9, whole pixels: I_{ij}(k - round((i - i_r) d_F), l - round((j - j_r) d_F))
        views[n] = sample_shifted(lf.views[i, j], -q[n, 0], -q[n, 1], interpolation="nearest", border=border)
    return ShiftedViews(views, offsets, q, frac)
