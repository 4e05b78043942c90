"""How defocused a pixel is: the CoC radius (Eq. 6), the in-focus test (Eq. 8) and the disparity bins.

Shared by the layered methods (``spatio_angular``, ``spatio_angular_ms``,
``sibr``): each walks the bins of :func:`disparity_bins` from the focal
plane outwards, blurs the pixels of a bin with a kernel of the bin's CoC,
and composites the results (Eq. 12, :mod:`lfbench.ops.composite`).

Notation (lfbench's sign convention, see :mod:`lfbench.core.geometry`):
``Delta = d - d_F`` is a disparity relative to the focal plane and rho_A
the aperture radius in view steps.  Sides, our sign (d > 0 near):
background ``Delta < -1/(2 rho_A)``, foreground ``Delta > 1/(2 rho_A)``, in
focus otherwise (Eq. 8).  The paper's d_end = -1/(2 rho_A) for the
background and d_start = 1/(2 rho_A) for the foreground (Algorithm 1, lines
6-7) are these bounds on d - d_F (line 13 subtracts d_F); by Eq. 2 the
paper's d > 0 is also near, so background means d - d_F < 0 there too.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lfbench.ops import jit


def coc_radius(delta, aperture: float):
    """Eq. 6: ``rho_C = rho_A |d - d_F|`` in pixels (``delta = d - d_F``)."""
    return float(aperture) * np.abs(delta)


@dataclass(frozen=True)
class Bin:
    """One step of the disparity loop of Algorithm 1 (DISPBLUR, lines 14-21)."""

    side: int  # -1 background (d - d_F < -1/(2 rho_A)), +1 foreground (> +1/(2 rho_A))
    index: int  # 0 = nearest to the focal plane
    delta: float  # representative d - d_F: the mean over the bin's pixels
    mask: np.ndarray  # (H, W) bool, alpha_d (centre view coordinates)
    bbox: tuple[int, int, int, int]  # r0, r1, c0, c1 (exclusive ends) of the mask

    @property
    def code(self) -> int:
        """The bin's label in :func:`bin_codes`: ``2 index + (side > 0)``."""
        return 2 * self.index + (1 if self.side > 0 else 0)


def bin_labels(D: np.ndarray, focus: float, aperture: float, *, bin_px: float = 1.0) -> np.ndarray:
    """int64 ``2 n + (Delta > 0)`` of every pixel's bin n (``Delta = D - d_F``), -1 in focus: the one
    quantisation rule (numpy; :func:`lfbench.ops.jit.bin_labels` is its compiled form).

    Why these bins: the paper's "for d = d_start to d_end" has no step, and
    line 17's ``d <= |D - d_F| <= d + 1`` is a unit step in disparity whose
    closed ends put a pixel in two bins.  The bins are half-open, of width
    ``w = bin_px / rho_A`` in ``|Delta|``, counted outwards from the in-focus
    threshold ``t = 1/(2 rho_A)`` of Eq. 8 (t and w from
    :func:`lfbench.ops.jit.bin_steps`): bin n holds ``t + n w < |Delta| <=
    t + (n+1) w`` on its side.  Between two bins the CoC radius changes by ``bin_px``
    pixels (1 px by default), and inside a bin a view's copy of a point is
    misplaced by at most ``|o| w / 2 <= bin_px / 2`` px when the bin's
    ``Delta`` (the mean of its pixels, exact for a plane) is used.  At rho_A =
    1 and bin_px = 1 this is the paper's unit step.
    """
    t, w = jit.bin_steps(aperture, bin_px)
    delta = np.asarray(D, dtype=np.float64) - float(focus)
    mag = np.abs(delta)
    out = np.full(delta.shape, -1, dtype=np.int64)
    sel = mag > t  # outside Eq. 8's in-focus range
    # ceil((|Delta| - t) / w) - 1 puts |Delta| = t + (n+1) w into bin n (half-open below).
    n = np.maximum(np.ceil((mag[sel] - t) / w).astype(np.int64) - 1, 0)
    out[sel] = 2 * n + (delta[sel] > 0)
    return out


def bin_codes(D: np.ndarray, focus: float, aperture: float, *, bin_px: float = 1.0) -> np.ndarray:
    """Per-pixel bin of :func:`disparity_bins` as one int16 code: ``2 n + (side > 0)``, -1 in focus.

    For labelling a disparity map other than the centre's (a view's own,
    forward-warped map) with the centre's bins; int16 keeps a view's code map
    at two bytes a pixel.
    """
    return bin_labels(D, focus, aperture, bin_px=bin_px).astype(np.int16)


def code_boxes(codes: np.ndarray, top: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Per bin code c of the map ``codes`` (H x W; -1 in focus, below -1 in no bin), for c = -1 .. ``top``
    (default: the largest code) at row c + 1: the box ``(r0, r1, c0, c1)`` that holds its pixels and their
    count (int64 each); a code without pixels has ``r0 >= r1`` and count 0.  Compiled when
    :func:`lfbench.ops.jit.enabled` (a run of equal codes at a time; equal to this numpy reference: tested)."""
    codes = np.asarray(codes)
    top = int(codes.max(initial=-1)) if top is None else int(top)
    boxes = np.empty((top + 2, 4), np.int64)
    counts = np.empty(top + 2, np.int64)
    if jit.enabled():
        jit.code_boxes(codes, top, boxes, counts)
        return boxes, counts
    H, W = codes.shape
    boxes[:] = (H, 0, W, 0)
    flat = codes.ravel().astype(np.int64)
    keep = (flat >= -1) & (flat <= top)
    k, y, x = flat[keep] + 1, (np.flatnonzero(keep) // W), (np.flatnonzero(keep) % W)
    counts[:] = np.bincount(k, minlength=top + 2)
    np.minimum.at(boxes[:, 0], k, y)
    np.maximum.at(boxes[:, 1], k, y + 1)
    np.minimum.at(boxes[:, 2], k, x)
    np.maximum.at(boxes[:, 3], k, x + 1)
    return boxes, counts


def disparity_bins(D: np.ndarray, focus: float, aperture: float, *, bin_px: float = 1.0) -> list[Bin]:
    """Quantise ``Delta = D - d_F`` into the bins of the disparity loop (rule: :func:`bin_labels`).

    Background bins first, then foreground, each from the focal plane
    outwards; empty bins are skipped.
    """
    D = np.asarray(D, dtype=np.float64)
    delta = D - float(focus)
    if jit.enabled():
        codes = jit.bin_labels(D, focus, aperture, bin_px)
    else:
        codes = bin_labels(D, focus, aperture, bin_px=bin_px)
    flat = codes.ravel()
    valid = flat >= 0
    counts = np.bincount(flat[valid])
    sums = np.bincount(flat[valid], weights=delta.ravel()[valid])
    boxes, _ = code_boxes(codes, len(counts) - 1)  # each code's box: its mask is compared inside it only
    bins = []
    for side in (-1, 1):
        for code in np.nonzero(counts)[0]:
            if code % 2 != (side > 0):
                continue
            r0, r1, c0, c1 = (int(v) for v in boxes[code + 1])
            mask = np.zeros(codes.shape, bool)
            mask[r0:r1, c0:c1] = codes[r0:r1, c0:c1] == code
            bins.append(Bin(side, int(code // 2), float(sums[code] / counts[code]), mask, (r0, r1, c0, c1)))
    return bins
