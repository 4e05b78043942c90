"""Box pyramids with factor sigma = 1/2, linear upsampling back to full size, and the level of a blur.

The multi-scale layered methods (``spatio_angular_ms``, ``sibr``) blur a
disparity bin at a coarser level of a pyramid so that its kernel stays a
few taps (Alain & Smolic 2021, Sec. 3, after Eq. 12), and bring each
level's sums back to full resolution before compositing.  Level l halves
the image l times: level pixel ``p`` covers full-resolution pixels ``[p 2^l,
(p+1) 2^l)``, so a displacement of ``x`` px becomes ``x / 2^l`` and means
are preserved.
"""

from __future__ import annotations

import math

import numpy as np

from lfbench.ops import jit


def level_shape(shape: tuple[int, int], level: int) -> tuple[int, int]:
    """``(h, w)`` of level ``level`` of an image of ``shape`` (each halving rounds up)."""
    h, w = shape
    for _ in range(level):
        h, w = -(-h // 2), -(-w // 2)
    return h, w


@jit.compiled
def _box_halve(a, out):
    """``out`` (M, ceil(H/2), ceil(W/2), C) = the 2x2 box means of ``a`` (M, H, W, C), an odd last row or
    column repeated (edge padding), float32: ``((a00 + a01) + (a10 + a11)) / 4``."""
    M, H, W, C = a.shape
    for m in range(M):
        for y in range(out.shape[1]):
            y0, y1 = 2 * y, min(2 * y + 1, H - 1)
            for x in range(out.shape[2]):
                x0, x1 = 2 * x, min(2 * x + 1, W - 1)
                for c in range(C):
                    out[m, y, x, c] = ((a[m, y0, x0, c] + a[m, y0, x1, c]) + (a[m, y1, x0, c] + a[m, y1, x1, c])) \
                        * np.float32(0.25)


def downsample(a: np.ndarray, levels: int = 1) -> np.ndarray:
    """Halve the last-but-one two axes ``levels`` times by 2x2 box averages (edge-padded to even).

    Compiled for float32 (:mod:`lfbench.ops.jit`: one pass, no padded copy; equal to the numpy reference
    to float32 rounding, tested), else numpy.
    """
    if jit.enabled() and a.dtype == np.float32 and a.ndim >= 3 and levels > 0:
        *lead, H, W, C = a.shape
        flat = np.ascontiguousarray(a).reshape(-1, H, W, C)
        for _ in range(levels):
            out = np.empty((flat.shape[0], -(-flat.shape[1] // 2), -(-flat.shape[2] // 2), C), np.float32)
            _box_halve(flat, out)
            flat = out
        return flat.reshape(*lead, *flat.shape[1:])
    for _ in range(levels):
        *lead, H, W, C = a.shape
        if H % 2 or W % 2:
            pad = [(0, 0)] * len(lead) + [(0, H % 2), (0, W % 2), (0, 0)]
            a = np.pad(a, pad, mode="edge")
            H, W = H + H % 2, W + W % 2
        a = a.reshape(*lead, H // 2, 2, W // 2, 2, C).mean(axis=(-4, -2), dtype=np.float32)
    return a


def downsample_mask(mask: np.ndarray, box: tuple[int, int, int, int], level: int):
    """A binary ``(H, W)`` mask and its bounding box at ``level``: box averages (soft), the box's ends rounded outwards.

    Only the box, grown to whole level pixels, is averaged (outside it the mask is 0 at every level):
    a level pixel is the mean of its own 2^l x 2^l block, so the crop gives the same values as the whole
    image wherever the grown box needs no edge padding (else the whole image is averaged).
    """
    r0, r1, c0, c1 = box
    s = 2**level
    lbox = (r0 // s, -(-r1 // s), c0 // s, -(-c1 // s))
    H, W = mask.shape
    R0, R1, C0, C1 = lbox
    if level > 0 and R1 * s <= H and C1 * s <= W:
        soft = np.zeros(level_shape((H, W), level), np.float32)
        soft[R0:R1, C0:C1] = downsample(mask[R0 * s:R1 * s, C0 * s:C1 * s].astype(np.float32)[..., None], level)[..., 0]
        return soft, lbox
    return downsample(mask.astype(np.float32)[..., None], level)[..., 0], lbox


def _up_table(m: int, n: int, s: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(i0, i1, t): output pixel k of ``n`` reads level pixels i0[k], i1[k] of ``m`` with weights 1 - t[k], t[k]."""
    x = (np.arange(n) - (s - 1) / 2.0) / s  # full-res pixel centre in level coordinates
    x = np.clip(x, 0, m - 1)
    i0 = np.floor(x).astype(np.int64)
    i1 = np.minimum(i0 + 1, m - 1)
    return i0, i1, (x - i0).astype(np.float32)


def _up_axis(a: np.ndarray, axis: int, n: int, s: int) -> np.ndarray:
    i0, i1, t = _up_table(a.shape[axis], n, s)
    shape = [1] * a.ndim
    shape[axis] = n
    t = t.reshape(shape)
    return np.take(a, i0, axis=axis) * (1 - t) + np.take(a, i1, axis=axis) * t


def upsample(a: np.ndarray, level: int, shape: tuple[int, int]) -> np.ndarray:
    """Bring a level-``level`` ``(h, w, C)`` array back to ``shape`` by separable linear interpolation.

    Pixel centres are matched (level pixel p is centred on full-res
    ``p 2^l + (2^l - 1)/2``); beyond the outermost centres values are held.
    Round trip ``upsample(downsample(x, l), l)`` is exact for constants and
    for ramps away from the border, and a low-pass (box 2^l then linear)
    otherwise - that is the detail multi-scale loses.
    """
    s = 2**level
    a = _up_axis(a, 0, shape[0], s)
    return _up_axis(a, 1, shape[1], s).astype(np.float32)


def upsample_add(out: np.ndarray, a: np.ndarray, level: int) -> None:
    """``out += upsample(a, level, out.shape[:2])`` for float32 ``(H, W, C)`` ``out`` and ``(h, w, C)`` ``a``.

    Compiled (:mod:`lfbench.ops.jit`: one pass, no full-resolution
    temporaries; the same float32 products and sums, bit for bit: tested),
    else the numpy reference.
    """
    H, W = out.shape[:2]
    if not jit.enabled():
        out += upsample(a, level, (H, W))
        return
    s = 2**level
    ty, tx = _up_table(a.shape[0], H, s), _up_table(a.shape[1], W, s)
    jit.upsample_add(out, np.ascontiguousarray(a, np.float32), *ty, *tx)


class Pyramid:
    """Lazily built box pyramid of ``(N, H, W, C)`` images (factor sigma = 1/2, the paper's); ``images`` may be
    a function that makes them, called on the first use of any level."""

    def __init__(self, images):
        self.levels = {} if callable(images) else {0: images}
        self._make = images if callable(images) else None

    def level(self, l: int) -> np.ndarray:
        if l not in self.levels:
            self.levels[l] = self._make() if l == 0 else downsample(self.level(l - 1), 1)
        return self.levels[l]


def pyramid_round_trip(img: np.ndarray, level: int) -> np.ndarray:
    """Down ``level`` times then up again: what the multi-scale path does to content."""
    img = np.asarray(img, np.float32)
    squeeze = img.ndim == 2
    a = img[..., None] if squeeze else img
    out = upsample(downsample(a, level), level, img.shape[:2])
    return out[..., 0] if squeeze else out


def level_for(extent: float, bound: float) -> int:
    """Pyramid level of a blur: the smallest l >= 0 with ``|extent| 2^-l <= bound``.

    ``extent`` is what must stay small at the level: a view's cell
    ``|d - d_F|`` for ``spatio_angular_ms``, the CoC radius rho_C for ``sibr``.
    The paper's ``l = log_sigma(d)`` with sigma = 1/2 (read as
    ``log_{1/sigma}``, the only reading that gives l >= 0) reduces the
    disparity to ``d sigma^l ~ 1``; we round up so that the extent is at most
    ``bound`` pixels at its level (with 1 this is the paper's rule rounded up).
    """
    ad = abs(float(extent))
    if ad <= bound:
        return 0
    return int(math.ceil(math.log2(ad / bound) - 1e-12))


def max_level_for(shape: tuple[int, int], min_size: int = 8) -> int:
    """Deepest level whose images are still at least ``min_size`` px on each side."""
    n = min(shape)
    l = 0
    while n // 2 >= min_size:
        n //= 2
        l += 1
    return l
