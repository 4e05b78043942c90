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
from functools import cached_property

import numpy as np

from lfbench.ops import jit
from lfbench.ops.aperture import Aperture
from lfbench.ops.shift import sample_shifted

from .kernels import views_touching


@dataclass(frozen=True)
class ShiftedViews:
    """The shifted light field L^{d_F} of Algorithm 1, line 5, restricted to the views that get any mass.

    The shifted copies are made only when something asks for :attr:`views` (a pyramid level, the
    multi-scale path's aligned pixels, the Dr.Jit pass): the one-pass DISPBLUR reads each view straight from
    the light field at its whole-pixel shift (:meth:`read`), so a single-scale refocus copies nothing.
    """

    offsets: np.ndarray  # (N, 2): o = (i - i_r, j - j_r)
    shift: np.ndarray  # (N, 2) px: round(o d_F), the part of Eq. 9 applied to the views
    frac: np.ndarray  # (N, 2) px: o d_F - round(o d_F), the rest, applied by the kernels
    source: np.ndarray  # (S T, H, W, 3) float32: the light field's views (not a copy)
    index: np.ndarray  # (N,): where each of these views is in ``source``
    border: str  # what a shift brings in at the image border (lfbench.ops.shift)
    # A group of the aperture's views (their memory bounded, :mod:`.lfrefocus`): the offsets and
    # rests of *all* of them, and which of them these N are.  Eq. 10's kernels are made for all
    # (normalised by their joint mass, on one raster) and each group takes its rows.
    all_offsets: np.ndarray | None = None
    all_frac: np.ndarray | None = None
    rows: np.ndarray | None = None

    @property
    def image_shape(self) -> tuple[int, int]:
        return self.source.shape[1], self.source.shape[2]

    @cached_property
    def views(self) -> np.ndarray:
        """(N, H, W, 3) float32: ``I_{ij}(k - round(o d_F))`` (Eq. 9, whole pixels), made on first use."""
        H, W = self.image_shape
        views = np.empty((len(self.index), H, W, 3), np.float32)

        def one(n: int) -> None:
            # Eq. 9, whole pixels: I_{ij}(k - round((i - i_r) d_F), l - round((j - j_r) d_F))
            views[n] = sample_shifted(self.source[self.index[n]], -self.shift[n, 0], -self.shift[n, 1],
                                      interpolation="nearest", border=self.border)

        jit.map_threads(one, list(range(len(self.index))))  # memory-bound copies, independent views
        return views

    def read(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, str]:
        """``(source, index, moves, border)``: view n's shifted copy at pixel k is ``source[index[n]]`` at
        ``k + moves[n]`` (whole pixels, ``border`` outside), for a pass that reads the views in place."""
        return self.source, self.index, -self.shift.astype(np.int64), self.border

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
    S, T = lf.views.shape[:2]
    H, W = lf.image_shape
    source = lf.views.reshape(S * T, H, W, 3)  # a view of the light field's array, no copy
    index = idx[sel, 0] * T + idx[sel, 1]
    if rows is None:
        return ShiftedViews(all_offsets, all_q, all_frac, source, index, border)
    return ShiftedViews(all_offsets[sel], all_q[sel], all_frac[sel], source, index, border, all_offsets, all_frac, sel)
