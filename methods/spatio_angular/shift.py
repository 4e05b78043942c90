"""Eq. 9 (Algorithm 1, line 5): the views shifted towards the refocus disparity d_F, by whole pixels.

Eq. 9, lfbench's sign (d > 0 near; the paper prints the opposite sign):
``I^{d_F}_{ij}(k, l) = I_{ij}(k - (i - i_r) d_F, l - (j - j_r) d_F)``.  It is
split into an integer shift of the views (exact, no interpolation) and the
sub-pixel rest ``frac``, which the kernels of DISPBLUR apply by drawing each
view's cell at its exact position (:func:`.kernels.copy_residuals`):
interpolating the views and then drawing the cells around whole pixels
would misplace them by up to 1/2 px (non-uniform bokeh).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lfbench.ops import jit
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
    # A group of the aperture's views (their memory bounded, :mod:`.lfrefocus`): the offsets and
    # rests of *all* of them, and which of them these N are.  Eq. 10's kernels are made for all
    # (normalised by their joint mass, on one raster) and each group takes its rows.
    all_offsets: np.ndarray | None = None
    all_frac: np.ndarray | None = None
    rows: np.ndarray | None = None

    def group_offsets(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(offsets, frac, rows) of the whole aperture, ``rows`` picking this group's views from them."""
        if self.rows is None:
            return self.offsets, self.frac, np.arange(len(self.offsets))
        return self.all_offsets, self.all_frac, self.rows


def views_in_aperture(request, shape: Aperture) -> np.ndarray:
    """(N, 2) grid indices of the views whose cell meets the aperture (Eq. 10 gives the others no mass)."""
    return np.argwhere(views_touching(request.offsets, request.aperture, shape))


def shift_to_focus(lf, request, shape: Aperture, border: str, rows: slice | None = None,
                   idx: np.ndarray | None = None) -> ShiftedViews:
    """Eq. 9 for the views whose cell meets the aperture (``idx``, :func:`views_in_aperture`), or for
    ``rows`` of them (a group)."""
    idx = views_in_aperture(request, shape) if idx is None else idx
    all_offsets = request.offsets[idx[:, 0], idx[:, 1]] if len(idx) else np.zeros((0, 2))
    all_shift = all_offsets * request.focus
    all_q = np.round(all_shift)
    all_frac = all_shift - all_q
    sel = np.arange(len(idx))[rows] if rows is not None else np.arange(len(idx))
    H, W = lf.image_shape
    views = np.empty((len(sel), H, W, 3), np.float32)

    def one(n: int) -> None:
        m = sel[n]
        i, j = idx[m]
        # Eq. 9, whole pixels: I_{ij}(k - round((i - i_r) d_F), l - round((j - j_r) d_F))
        views[n] = sample_shifted(lf.views[i, j], -all_q[m, 0], -all_q[m, 1], interpolation="nearest", border=border)

    jit.map_threads(one, list(range(len(sel))))  # memory-bound copies, independent views
    if rows is None:
        return ShiftedViews(views, all_offsets, all_q, all_frac)
    return ShiftedViews(views, all_offsets[sel], all_q[sel], all_frac[sel], all_offsets, all_frac, sel)
