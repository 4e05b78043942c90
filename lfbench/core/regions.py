"""Regions of the centre view by its ground-truth disparity: where a refocused image can fail.

Whole-image scores average over parts that fail differently: shift-and-sum
breaks into copies in the defocused background, a filter leaves halos at
foreground rims, FDL rings at depth edges.  With the ground truth, each part
can be scored alone (the region metrics of the evaluate stage).

For a request ``(d_F, rho_A)`` (any grid's units: they scale together under
subsampling, so the regions are the same for every alpha_s):

* ``in_focus``:   ``|d - d_F| <= 1 / (2 rho_A)``, a circle of confusion
  ``rho_A |d - d_F|`` (Eq. 6) of at most half a pixel: sharp in the truth;
* ``background``: ``d < d_F - 1 / (2 rho_A)`` (farther than the focal plane);
* ``foreground``: ``d > d_F + 1 / (2 rho_A)`` (nearer; d > 0 is nearer, README "Conventions").

These three partition the image.  ``edges`` (not part of the partition) is
the band of pixels within ``edge_px`` (Chebyshev distance) of a depth edge:
a step of more than the in-focus tolerance between 4-neighbours, both
pixels of the step marked.
"""

from __future__ import annotations

import numpy as np

from lfbench.core.rules import in_focus_threshold

__all__ = ["EDGE_PX", "REGIONS", "regions"]

#: The regions :func:`regions` returns, in this order (the first three partition the image).
REGIONS = ("in_focus", "background", "foreground", "edges")
#: Default half-width of the depth-edge band, px: a filter's halo or a ring reaches a few pixels past a rim.
EDGE_PX = 3


def regions(disparity, *, focus: float, aperture: float, edge_px: int = EDGE_PX) -> dict[str, np.ndarray]:
    """``{region: (H, W) bool mask}`` of a centre-view disparity map (see module docstring).

    ValueError for a disparity that is not a finite 2-D map, a non-finite focus, an aperture that
    is not > 0, or an ``edge_px`` that is not an integer >= 0.
    """
    d = np.asarray(disparity, dtype=np.float64)
    if d.ndim != 2 or d.size == 0:
        raise ValueError(f"disparity must be a 2-D map (H, W), got shape {d.shape}")
    if not np.isfinite(d).all():
        raise ValueError("disparity contains NaN or Inf values")
    if not np.isfinite(focus):
        raise ValueError(f"focus must be finite, got {focus!r}")
    if not (np.isfinite(aperture) and aperture > 0):
        raise ValueError(f"aperture must be a finite number > 0, got {aperture!r}")
    if isinstance(edge_px, bool) or not isinstance(edge_px, (int, np.integer)) or edge_px < 0:
        raise ValueError(f"edge_px must be an integer >= 0, got {edge_px!r}")
    tol = in_focus_threshold(aperture)
    delta = d - float(focus)
    out = {
        "in_focus": np.abs(delta) <= tol,
        "background": delta < -tol,
        "foreground": delta > tol,
    }
    step = np.zeros(d.shape, bool)
    dy = np.abs(np.diff(d, axis=0)) > tol
    dx = np.abs(np.diff(d, axis=1)) > tol
    step[1:] |= dy
    step[:-1] |= dy
    step[:, 1:] |= dx
    step[:, :-1] |= dx
    if edge_px and step.any():
        import cv2

        kernel = np.ones((2 * int(edge_px) + 1, 2 * int(edge_px) + 1), np.uint8)
        step = cv2.dilate(step.astype(np.uint8), kernel, borderType=cv2.BORDER_CONSTANT, borderValue=0).astype(bool)
    out["edges"] = step
    return out
