"""One disparity bin blurred in every view: Eq. 11's ``(I x alpha_d) * h`` and ``alpha_d * h``, summed over views.

The machinery of the layered methods (``spatio_angular``, ``spatio_angular_ms``,
``sibr``; Alain & Smolic 2021, Eq. 11 and Algorithm 1, lines 18-21).  A
method supplies, for one bin and one pyramid level:

* the images (``(N, h, w, 3)``: the shifted views, or the centre view alone);
* which of their pixels the bin takes (alpha_d): the centre view's mask moved
  onto each view (:class:`CentreMask`) or each view's own pixels
  (:class:`ViewPixels`);
* one kernel per view (:class:`LayerKernels`) and where each view's copy is
  read and drawn in whole pixels (:class:`CopyPlacement`);

and gets back the 4-channel crop ``(numerator RGB, denominator)``, which
:class:`LayerSums` adds up per side and level and brings to full resolution.

Performance: with the compiled kernels (:mod:`lfbench.ops.jit`, the
default) every kernel of up to 64 taps (36 when separable,
:func:`scatters_directly`) is applied by one pass over the view's pixels of
the bin, read, premultiplied, moved and scattered through the taps at once;
the filter's level-0 bins with the views' own masks go further, all bins and
views in one pass (:mod:`lfbench.ops.layer_pass`).  Otherwise (larger kernels, or
``LFBENCH_JIT=0``) a kernel that is a (scaled) whole cell has a separable form,
so views with the same sub-pixel residuals are summed first and convolved
once (an x pass per group, a y pass per row key); only the other kernels
are applied view by view (direct taps when small, else FFT accumulated in
the Fourier domain, one inverse per bin).  Each bin works on the bounding
box of its mask, grown by the largest copy offset and kernel reach (the
caller's ``box``), and the three colour channels and the mask (numerator and
denominator of Eq. 11) are one 4-channel array.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import scipy.fft as sfft
from scipy.ndimage import convolve1d
import cv2

from lfbench.ops import jit
from lfbench.ops.pyramid import upsample_add
from lfbench.ops.shift import sample_shifted

# non-separable kernels: sparse scatter up to this many taps, else the accumulator (faster on 5x5 and 9x9 x 512^2)
_SPARSE_MAX_TAPS = 2
_DIRECT_MAX_TAPS = 12  # kernels with at most this many non-zero taps are applied by direct sums
# Compiled (lfbench.ops.jit): kernels up to this many taps are scattered pixel by pixel, straight from the
# view (no gathered arrays, so no fresh pages per view and bin); larger separable ones are grouped and
# convolved, larger others go through the FFT.
_JIT_MAX_TAPS = 64
_JIT_SEPARABLE_MAX_TAPS = 36


MAX_RASTER_SAMPLES = 4096  # sub-samples per axis of one kernel raster: bounds its memory (4096^2 bools = 16 MiB)


def kernel_subsamples(extent_px: float, minimum: int, side_px: int = 1) -> int:
    """Sub-samples per pixel and axis for rasterising a kernel: enough that ``extent_px`` spans >= 8 of them,
    but never more than :data:`MAX_RASTER_SAMPLES` over the raster's ``side_px`` pixels (a kernel that wide is
    sampled more coarsely instead of allocating gigabytes; kernels of the benchmark's sizes are unaffected)."""
    s = int(max(minimum, math.ceil(8.0 / max(extent_px, 1e-3))))
    return max(1, min(s, MAX_RASTER_SAMPLES // max(int(side_px), 1)))


class SeparableGroup(NamedTuple):
    """A kernel equal to ``scale * outer(ky, kx)``; views of equal ``key`` are summed and convolved once."""

    key: tuple
    scale: float
    ky: np.ndarray
    kx: np.ndarray


class LayerKernels(NamedTuple):
    """One ``(2 half + 1)^2`` kernel per view (None: no mass), and its :class:`SeparableGroup` or None."""

    kernels: list
    groups: list

    def take(self, rows) -> "LayerKernels":
        """The kernels of the views ``rows`` (a group of the views they were made for)."""
        rows = list(rows)
        if rows == list(range(len(self.kernels))):
            return self
        return LayerKernels([self.kernels[i] for i in rows], [self.groups[i] for i in rows])

    @property
    def half(self) -> int:
        for k in self.kernels:
            if k is not None:
                return k.shape[0] // 2
        return 0


@dataclass(frozen=True)
class CopyPlacement:
    """Where each view's copy of the bin is read and drawn, in whole pixels ((N, 2) int arrays).

    View n's content of centre pixel p is read at ``p - gather[n]`` and its
    kernel is centred on ``p - draw[n]``; the sub-pixel rest is in the kernel.
    """

    gather: np.ndarray
    draw: np.ndarray

    @classmethod
    def zero(cls, n: int) -> "CopyPlacement":
        z = np.zeros((n, 2), np.int64)
        return cls(z, z)


def _premultiplied(views: np.ndarray, n: int, y: np.ndarray, x: np.ndarray, wv: np.ndarray) -> np.ndarray:
    """(K, 4): ``I x alpha_d`` (RGB) and ``alpha_d`` at view n's pixels (y, x) of weights wv."""
    w_ = views.shape[2]
    if jit.enabled():
        return jit.premultiplied(views[n], y * w_ + x, wv)
    vals = np.empty((len(y), 4), np.float32)
    np.multiply(views[n].reshape(-1, 3)[y * w_ + x], wv[:, None], out=vals[:, :3])  # I^{d_F}_{ij} x alpha_d
    vals[:, 3] = wv  # and alpha_d itself (denominator of Eq. 11)
    return vals


class CentreMask:
    """alpha_d in the centre view's frame (soft at coarse pyramid levels), moved onto each view's copy.

    ``box``: the mask's bounding box.  ``moves`` (N, 2) px, for the dense
    path only: view n takes ``alpha_d(y + moves[n])``, bilinearly resampled;
    the sparse path moves the mask by the whole-pixel ``gather`` offsets.
    """

    def __init__(self, mask: np.ndarray, box: tuple[int, int, int, int], moves: np.ndarray | None = None):
        self.mask, self.box, self.moves = mask, box, moves
        self._pixels = None

    def _masked(self):
        """(rows, cols, weights) of the mask's non-zero pixels, found once."""
        if self._pixels is None:
            r0, r1, c0, c1 = self.box
            sub = self.mask[r0:r1, c0:c1]
            py, px = np.nonzero(sub)
            self._pixels = (py + r0, px + c0, sub[py, px].astype(np.float32))
        return self._pixels

    def gather(self, n: int, views: np.ndarray, place: CopyPlacement, box):
        """(yc, xc, values) of view n's masked pixels in crop coordinates, or None."""
        g, t = place.gather[n], place.draw[n]
        h_, w_ = views.shape[1:3]
        py, px, wv = self._masked()
        y, x = py - g[0], px - g[1]  # the bin's pixels as view n sees them: alpha_d(y + gather)
        ok = (y >= 0) & (y < h_) & (x >= 0) & (x < w_)
        if not ok.all():
            y, x, wv = y[ok], x[ok], wv[ok]
        if len(y) == 0:
            return None
        vals = _premultiplied(views, n, y, x, wv)  # read at the copy's exact position (the fraction is in the kernel)
        # scattered around p - draw, the cell drawn at the residual
        yc = y + (g[0] - t[0]) - box[0]
        xc = x + (g[1] - t[1]) - box[2]
        if (g != t).any():
            yc, xc, vals = _inside_crop(yc, xc, vals, box)
        return yc, xc, vals

    def plane(self, n: int, box) -> np.ndarray:
        """View n's alpha_d on the crop ``box`` (dense path): ``alpha_d(y + moves[n])``, zero outside the image."""
        r0, r1, c0, c1 = box
        full = sample_shifted(self.mask, self.moves[n, 0], self.moves[n, 1], interpolation="bilinear", border="zero")
        return full[r0:r1, c0:c1]


@dataclass(frozen=True)
class ViewPixels:
    """Each view's own alpha_d: per view ``(y, x, weight)`` in its own coordinates, y sorted.

    ``values`` (per view (K, 4)), when given, are the premultiplied colours
    and alpha_d themselves (the weights are then unused).
    """

    pixels: list
    values: list | None = None

    def gather(self, n: int, views: np.ndarray | None, place: CopyPlacement, box):
        """(yc, xc, values) of view n's pixels in crop coordinates, or None."""
        y, x, wv = self.pixels[n]
        if len(y) == 0:
            return None
        g, t = place.gather[n], place.draw[n]
        if self.values is None and jit.enabled():  # read, moved and cropped in one pass
            got = jit.gather_into_crop(views[n], y, x, wv, g[0] - t[0] - box[0], g[1] - t[1] - box[2],
                                       box[1] - box[0], box[3] - box[2])
            return got if len(got[0]) else None
        vals = self.values[n] if self.values is not None else _premultiplied(views, n, y, x, wv)
        yc = y + (g[0] - t[0]) - box[0]
        xc = x + (g[1] - t[1]) - box[2]
        ch, cw = box[1] - box[0], box[3] - box[2]
        if yc[0] < 0 or yc[-1] >= ch or xc.min() < 0 or xc.max() >= cw:
            yc, xc, vals = _inside_crop(yc, xc, vals, box)
        return yc, xc, vals

    def plane(self, n: int, box) -> np.ndarray:
        """View n's alpha_d rasterised on the crop ``box`` (dense path)."""
        ch, cw = box[1] - box[0], box[3] - box[2]
        a = np.zeros((ch, cw), np.float32)
        y, x, wv = self.pixels[n]
        y, x = y - box[0], x - box[2]
        ok = (y >= 0) & (y < ch) & (x >= 0) & (x < cw)
        a[y[ok], x[ok]] = wv[ok]
        return a


def _inside_crop(yc, xc, vals, box):
    ch, cw = box[1] - box[0], box[3] - box[2]
    inb = (yc >= 0) & (yc < ch) & (xc >= 0) & (xc < cw)
    if not inb.all():
        yc, xc, vals = yc[inb], xc[inb], vals[inb]
    return yc, xc, vals


def crop_around(box: tuple[int, int, int, int], margin: int, shape: tuple[int, int]) -> tuple[int, int, int, int]:
    """``box`` grown by ``margin`` px on every side, clipped to an image of ``shape``."""
    r0, r1, c0, c1 = box
    return (max(r0 - margin, 0), min(r1 + margin, shape[0]), max(c0 - margin, 0), min(c1 + margin, shape[1]))


# ------------------------------------------------------------ convolutions
_ONE = np.ones(1, np.float32)


def conv1d(M: np.ndarray, k: np.ndarray, axis: int) -> np.ndarray:
    """``scipy.ndimage.convolve1d(M, k, axis, mode="constant")`` of an ``(h, w, C <= 4)`` float32 array.

    Through OpenCV's ``sepFilter2D`` (a correlation, so with the kernel
    reversed; zero border) for odd kernels, which is faster than scipy's;
    the tests hold the two within 1e-6 of the result's scale.  Even kernels
    and more channels take scipy.
    """
    k = np.asarray(k, np.float32)
    if k.size % 2 == 0 or M.ndim != 3 or M.shape[2] > 4 or M.dtype != np.float32 or min(M.shape[:2]) == 0:
        return convolve1d(M, k, axis=axis, mode="constant")
    kr = np.ascontiguousarray(k[::-1])
    kx, ky = (kr, _ONE) if axis == 1 else (_ONE, kr)
    out = cv2.sepFilter2D(np.ascontiguousarray(M), -1, kx, ky, borderType=cv2.BORDER_CONSTANT)
    return out.reshape(M.shape)


def _sep_conv(M: np.ndarray, ky: np.ndarray, kx: np.ndarray) -> np.ndarray:
    """Convolve (h, w, C) with ``outer(ky, kx)`` (centred, zero outside)."""
    return conv1d(conv1d(M, ky, 0), kx, 1)


def _int_shift(M: np.ndarray, dy: int, dx: int) -> np.ndarray:
    """``out(x) = M(x - (dy, dx))`` with zeros brought in (moves content by (dy, dx))."""
    if dy == 0 and dx == 0:
        return M
    out = np.zeros_like(M)
    h, w = M.shape[:2]
    out[max(dy, 0) : h + min(dy, 0), max(dx, 0) : w + min(dx, 0)] = M[max(-dy, 0) : h - max(dy, 0), max(-dx, 0) : w - max(dx, 0)]
    return out


class _Accumulator:
    """Sum of convolutions ``sum_o M_o * h_o`` over one crop: direct taps or FFT."""

    def __init__(self, shape: tuple[int, int, int], half: int):
        self.shape = shape
        self.h = half
        self.spatial = np.zeros(shape, dtype=np.float32)
        self.fshape = None
        self.freq = None

    def add(self, M: np.ndarray, k: np.ndarray) -> None:
        nz = np.argwhere(k > 0)
        if len(nz) <= _DIRECT_MAX_TAPS:
            self._direct(M, k, nz)
        else:
            self._fft(M, k)

    def _direct(self, M, k, nz):
        H, W, _ = self.shape
        h = self.h
        for ky, kx in nz:
            uy, ux = ky - h, kx - h  # out(x) += k(u) M(x - u)
            w = np.float32(k[ky, kx])
            ys, ye = max(0, uy), min(H, H + uy)
            xs, xe = max(0, ux), min(W, W + ux)
            if ys >= ye or xs >= xe:
                continue
            self.spatial[ys:ye, xs:xe] += w * M[ys - uy : ye - uy, xs - ux : xe - ux]

    def _fft(self, M, k):
        H, W, _ = self.shape
        if self.fshape is None:
            n = k.shape[0]
            self.fshape = (sfft.next_fast_len(H + n - 1, real=True), sfft.next_fast_len(W + n - 1, real=True))
            self.freq = 0
        F = sfft.rfft2(M, s=self.fshape, axes=(0, 1))
        K = sfft.rfft2(k, s=self.fshape)
        self.freq = self.freq + F * K[..., None]

    def result(self) -> np.ndarray:
        out = self.spatial
        if self.fshape is not None:
            full = sfft.irfft2(self.freq, s=self.fshape, axes=(0, 1))
            h = self.h
            out = out + full[h : h + self.shape[0], h : h + self.shape[1]].astype(np.float32)
        return out


def scatters_directly(k: np.ndarray, group: SeparableGroup | None) -> bool:
    """Whether view kernel ``k`` goes straight through the compiled tap scatter (:mod:`lfbench.ops.jit`,
    :mod:`lfbench.ops.layer_pass`): small kernels, separable or not; the others are grouped (separable) or
    go through the FFT."""
    if not jit.enabled():
        return False
    return int(np.count_nonzero(k)) <= (_JIT_SEPARABLE_MAX_TAPS if group is not None else _JIT_MAX_TAPS)


class _ScatterSums:
    """Sparse form of one bin: the views' masked pixels scattered through their kernels' taps.

    Why: a bin's mask covers a small part of the image, and every pixel lies
    in one bin, so gathering the masked pixels of each view and scattering
    them through the kernel's taps costs O(H W taps) per view over *all*
    bins, instead of O(H W) per bin.  Within one view and tap the target
    pixels are distinct, so ``+=`` on a fancy index is exact.  Large kernels
    go through the FFT instead.
    """

    def __init__(self, ch: int, cw: int):
        self.ch, self.cw = ch, cw
        self.flat = np.zeros((ch * cw, 4), np.float32)
        self.grouped: dict = {}
        self.acc: _Accumulator | None = None

    def add(self, k: np.ndarray, group: SeparableGroup | None, yc, xc, vals) -> None:
        ch, cw = self.ch, self.cw
        if scatters_directly(k, group):
            jit.scatter_taps(self.flat, ch, cw, yc, xc, vals, k)  # * h^d_{ij}: out(x + u) += h(u) M(x)
            return
        if group is not None:
            v = vals if group.scale == 1.0 else np.float32(group.scale) * vals
            self.grouped.setdefault(group.key, [group.ky, group.kx, []])[2].append((yc * cw + xc, v))
            return
        taps = np.argwhere(k > 0)
        if len(taps) <= _SPARSE_MAX_TAPS:
            hk = k.shape[0] // 2
            for ty, tx in taps:  # * h^d_{ij}: out(x + u) += h(u) M(x)
                uy, ux = ty - hk, tx - hk
                yy, xx = yc + uy, xc + ux
                sel = (yy >= 0) & (yy < ch) & (xx >= 0) & (xx < cw)
                wk = np.float32(k[ty, tx])
                if sel.all():
                    self.flat[yy * cw + xx] += wk * vals
                else:
                    self.flat[yy[sel] * cw + xx[sel]] += wk * vals[sel]
        else:
            if self.acc is None:
                self.acc = _Accumulator((ch, cw, 4), k.shape[0] // 2)
            M = np.zeros((ch * cw, 4), np.float32)
            M[yc * cw + xc] = vals
            self.acc.add(M.reshape(ch, cw, 4), k)

    def result(self) -> np.ndarray:
        ch, cw = self.ch, self.cw
        res = self.flat.reshape(ch, cw, 4)
        if self.acc is not None:
            res += self.acc.result()
        if self.grouped:
            # Separable: sum_g ky_g (x) kx_g * B_g = sum over row keys of ky * (sum of kx_g * B_g):
            # one x-pass per group, one y-pass per distinct (residual, fraction) along y.
            buf = np.zeros((ch * cw, 4), np.float32)  # one buffer, reused group after group
            rows: dict = {}
            for key, (ky, kx, items) in self.grouped.items():
                for idx, v in items:
                    if jit.enabled():
                        jit.add_rows(buf, idx, v)
                    else:
                        buf[idx] += v
                xs = conv1d(buf.reshape(ch, cw, 4), kx, 1)
                ykey = (key[0], key[2], ky.tobytes())
                if ykey in rows:
                    rows[ykey][1] += xs
                else:
                    rows[ykey] = [ky, xs]
                for idx, _ in items:
                    buf[idx] = 0
            for ky, xs in rows.values():
                res += conv1d(xs, ky, 0)
        return res


def blur_sparse(views, masks, kernels: LayerKernels, place: CopyPlacement, box) -> np.ndarray:
    """One bin of Eq. 11 touching only the masked pixels (binary masks moved by whole pixels, or given pixels).

    ``views`` (N, h, w, 3) at the bin's level (None when ``masks`` carries
    its values); ``masks`` a :class:`CentreMask` or :class:`ViewPixels`;
    ``box`` the crop (r0, r1, c0, c1).  Returns the crop's ``(ch, cw, 4)``
    numerator RGB and denominator.
    """
    out = _ScatterSums(box[1] - box[0], box[3] - box[2])
    fused = isinstance(masks, ViewPixels) and masks.values is None
    for n, k in enumerate(kernels.kernels):
        if k is None:
            continue
        if fused and scatters_directly(k, kernels.groups[n]):
            pixels = masks.pixels[n]
            if len(pixels[0]):  # gathered, moved and scattered in one compiled pass
                g, t = place.gather[n], place.draw[n]
                move = (int(g[0] - t[0] - box[0]), int(g[1] - t[1] - box[2]))
                jit.gather_scatter(out.flat, out.ch, out.cw, views[n], pixels, move, k)
            continue
        got = masks.gather(n, views, place, box)
        if got is not None:
            out.add(k, kernels.groups[n], *got)
    return out.result()


def blur_dense(views, masks, kernels: LayerKernels, place: CopyPlacement, box) -> np.ndarray:
    """One bin of Eq. 11 with dense per-view arrays (any mask: :meth:`CentreMask.plane`, :meth:`ViewPixels.plane`)."""
    ch, cw = box[1] - box[0], box[3] - box[2]
    acc = _Accumulator((ch, cw, 4), kernels.half)
    g, t = place.gather, place.draw
    grouped: dict = {}
    for n, k in enumerate(kernels.kernels):
        if k is None:
            continue
        a = masks.plane(n, box)
        if not a.any():
            continue
        M = np.empty((ch, cw, 4), dtype=np.float32)
        np.multiply(views[n, box[0] : box[1], box[2] : box[3]], a[..., None], out=M[..., :3])  # I^{d_F}_{ij} x alpha_d
        M[..., 3] = a  # and alpha_d itself (denominator of Eq. 11)
        M = _int_shift(M, int(g[n, 0] - t[n, 0]), int(g[n, 1] - t[n, 1]))  # around p - draw
        gr = kernels.groups[n]
        if gr is not None:
            M *= np.float32(gr.scale)
            if gr.key in grouped:
                grouped[gr.key][0] += M
            else:
                grouped[gr.key] = [M, gr.ky, gr.kx]
        else:
            acc.add(M, k)  # * h^d_{ij}
    res = acc.result()
    for M, ky, kx in grouped.values():
        res = res + _sep_conv(M, ky, kx)
    return res


class LayerSums:
    """Eq. 11's numerator I^n and denominator I^d, per side (-1 background, +1 foreground) and pyramid level."""

    def __init__(self):
        self._sums: dict[int, dict[int, tuple[np.ndarray, np.ndarray]]] = {-1: {}, 1: {}}

    def arrays(self, side: int, level: int, shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
        """The (numerator (h, w, 3), denominator (h, w)) float32 sums of ``side`` at a level of ``shape``, to add
        into (zeros when new)."""
        return self._sums[side].setdefault(level, (np.zeros((*shape, 3), np.float32), np.zeros(shape, np.float32)))

    def add(self, side: int, level: int, shape: tuple[int, int], box, res: np.ndarray) -> None:
        """Add a bin's crop ``res`` (from :func:`blur_sparse` / :func:`blur_dense`) at ``box`` of a level of ``shape``."""
        num, den = self.arrays(side, level, shape)
        num[box[0] : box[1], box[2] : box[3]] += res[..., :3]  # I^n += B_{ij} (Algorithm 1, line 20)
        den[box[0] : box[1], box[2] : box[3]] += res[..., 3]  # I^d += alpha_{ij} (line 21)

    def merge(self, other: "LayerSums") -> None:
        """Add ``other``'s sums (another group of views: Eq. 11 sums over the views) into these."""
        for side, levels in other._sums.items():
            for lvl, (n, d) in levels.items():
                mine = self._sums[side].get(lvl)
                if mine is None:
                    self._sums[side][lvl] = (n, d)
                else:
                    np.add(mine[0], n, out=mine[0])
                    np.add(mine[1], d, out=mine[1])

    def collapse(self, side: int, shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
        """(I^n, I^d) of ``side`` at full resolution ``shape``: the levels > 0 upsampled, then summed."""
        H, W = shape
        num = np.zeros((H, W, 3), np.float32)
        den = np.zeros((H, W), np.float32)
        for lvl, (n, d) in self._sums[side].items():
            if lvl == 0:
                num += n
                den += d
            else:
                upsample_add(num, n, lvl)
                upsample_add(den[..., None], d[..., None], lvl)
        return num, np.maximum(den, 0)
