"""Eq. 11's alpha_d as the filter uses them: each view's own pixels of a disparity bin.

Eq. 11 multiplies view (i, j) by "a binary mask identifying pixels
corresponding to the disparity value d"; we read it as *that view's own*
pixels at d (``masks="warped"``, default): each view's disparity is the
centre's D forward-warped into it (z-buffer, nearer wins; holes - what the
centre cannot see - filled from the farther neighbour, i.e. the paper's
view synthesis by disparity warping, :func:`lfbench.ops.forward_warp.warp_disparity`),
so the method still needs the centre's disparity alone.  The warp costs one
z-buffered scatter, a hole fill and a pass for the codes' boxes per view
(compiled: :mod:`lfbench.ops.jit`).

``masks="centre"`` is the paper-literal reading: the centre view's bin mask
moved to each view's copy of it (``alpha_d(y + o (d - d_F))``,
:class:`lfbench.ops.masked_blur.CentreMask`).  Where a side view's copy of a
background point shows an occluder, that reading blurs the occluder's
colour into the background (ghost bars) and never uses the background the
side views see behind it: on the rendered HCI fence (9x9 at 512 px,
subsampled by 2, rho_A = 2, d_F = 0) 28.1 dB against dense SAS with
``"centre"``, 46.9 dB with ``"warped"`` (SAS on the same 5x5: 37.4 dB);
planes 36.4 -> 47.8 dB.  In-focus pixels stay the centre view's (alpha_F,
Eq. 12), so background hidden in the centre view but *in focus* is still
missing (as in sibr).
"""

from __future__ import annotations

import numpy as np

from lfbench.ops import jit
from lfbench.ops.defocus import bin_codes, code_boxes
from lfbench.ops.forward_warp import warp_disparity
from lfbench.ops.layer_pass import PixelBins
from lfbench.ops.pyramid import level_shape


def view_pixel_index(D, offsets, shifts, focus, aperture, *, bin_px: float = 1.0) -> PixelBins:
    """Each view's map of bin codes, from its warped disparity (:func:`warp_disparity`), and the box of each code.

    These are the views' own alpha_d (``masks="warped"``), in the frame of
    the view shifted by the whole pixels ``shifts``; a bin then costs only
    its box (:class:`lfbench.ops.layer_pass.PixelBins`).
    """
    D = np.ascontiguousarray(D, dtype=np.float64)
    offsets, shifts = np.asarray(offsets, np.float64), np.asarray(shifts, np.float64)
    N = len(offsets)
    centre = bin_codes(D, focus, aperture, bin_px=bin_px)  # int16; a warped value keeps its code
    top = int(centre.max(initial=-1))
    codes = np.empty((N,) + D.shape, np.int16)
    boxes = np.empty((N, top + 2, 4), np.int64)
    counts = np.empty((N, top + 2), np.int64)

    def one(n):
        if jit.enabled():  # one compiled call: the codes carried through the warp from the centre's
            jit.warp_codes(D, centre, offsets[n], shifts[n], codes[n])
        else:
            codes[n] = bin_codes(warp_disparity(D, offsets[n], shifts[n]), focus, aperture, bin_px=bin_px)
        boxes[n], counts[n] = code_boxes(codes[n], top)

    # views are independent: on lfbench.ops.jit's threads when compiled
    jit.map_threads(one, list(range(N)))
    return PixelBins(codes, boxes, counts)


def level_pixels(idx: np.ndarray, shape: tuple[int, int], lvl: int):
    """(y, x, weight) of a full-resolution pixel set at pyramid level ``lvl`` (box averages of the binary mask)."""
    H, W = shape
    y, x = idx // W, idx % W
    if lvl == 0:
        return y, x, np.ones(len(idx), np.float32)
    h, w = level_shape(shape, lvl)
    ly, lx = y >> lvl, x >> lvl
    cnt = np.bincount(ly.astype(np.int64) * w + lx, minlength=h * w)
    nz = np.nonzero(cnt)[0]
    return nz // w, nz % w, (cnt[nz] / 4.0**lvl).astype(np.float32)


def own_masks_at_level(view_pixels, code: int, shape: tuple[int, int], lvl: int, moves: np.ndarray, box, level_size):
    """Every view's own pixels of bin ``code`` at level ``lvl``, and the crop that holds them.

    ``moves`` (N, 2) int: how far each view's pixels are drawn from where
    they lie (``gather - draw``); ``box`` the centre mask's box at the level,
    grown to hold where the views' pixels are drawn (they lie within ~|o
    Delta| of the centre's) and clipped to ``level_size``.  Returns ``(pixels,
    box)``, or None when no view has a pixel in the bin.
    """
    pix = [level_pixels(view_pixels.pixels(n, code), shape, lvl) for n in range(len(view_pixels))]
    # y is sorted (row-major pixel order), x is not
    ext = [(p_[0][0] + dy, p_[0][-1] + dy, p_[1].min() + dx, p_[1].max() + dx)
           for p_, dy, dx in zip(pix, moves[:, 0], moves[:, 1]) if len(p_[0])]
    if not ext:
        return None
    e = np.array(ext)
    r0, r1, c0, c1 = box
    box = (min(r0, int(e[:, 0].min())), max(r1, int(e[:, 1].max()) + 1),
           min(c0, int(e[:, 2].min())), max(c1, int(e[:, 3].max()) + 1))
    box = (max(box[0], 0), min(box[1], level_size[0]), max(box[2], 0), min(box[3], level_size[1]))
    return pix, box
