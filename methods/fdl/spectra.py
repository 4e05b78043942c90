"""The views as FDL's solve sees them: checked, less their mean m, padded, windowed and transformed (V of Eq. 1).

Borders as the toolbox's ``utils/padImgs.m`` and ``utils/GenerateWindowIntensity.m``:
symmetric padding of `pad` pixels (a few more on the far sides for a fast FFT
size), tapered by a Hann window over the padded band.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.fft as sfft

from lfbench.core.imaging import srgb_encode
from lfbench.ops import jit

from .params import MAX_LAYERS, FDLParams
from .threads import on_workers

__all__ = ["Frame", "checked_inputs", "view_mean", "view_spectra", "fft_bytes_per_view", "fft_chunk", "separable"]


@dataclass(frozen=True)
class Frame:
    """An H x W image padded by (top, bottom) rows and (left, right) columns to Hp x Wp."""

    H: int
    W: int
    top: int
    bottom: int
    left: int
    right: int

    @classmethod
    def padded(cls, H: int, W: int, pad: int) -> "Frame":
        """`pad` pixels on each side (utils/padImgs.m: 15), a few more on the far sides
        so that the FFT size is fast (scipy next_fast_len)."""
        return cls(H, W, *_pad_lengths(H, pad), *_pad_lengths(W, pad))

    @property
    def Hp(self) -> int:
        return self.H + self.top + self.bottom

    @property
    def Wp(self) -> int:
        return self.W + self.left + self.right

    @property
    def Wr(self) -> int:
        """Columns of the rfft2 half spectrum."""
        return self.Wp // 2 + 1


def _pad_lengths(n: int, pad: int) -> tuple[int, int]:
    total = sfft.next_fast_len(n + 2 * pad, real=True)
    return pad, total - n - pad


def _taper(n: int, before: int, after: int) -> np.ndarray:
    """1 inside, a Hann ramp 0.5 - 0.5 cos(pi t / pad) over each padded band (utils/GenerateWindowIntensity.m)."""
    w = np.ones(n + before + after)
    if before:
        w[:before] = 0.5 - 0.5 * np.cos(np.pi * np.arange(before) / before)
    if after:
        w[n + before :] = 0.5 - 0.5 * np.cos(np.pi * np.arange(after - 1, -1, -1) / after)
    return w


def checked_inputs(views, view_coords, disparities) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The views as float32 ``(S, T, H, W, C)``, the positions ``(S T, 2)`` and the layer disparities ``(K,)``.

    ValueError naming the argument for a wrong shape, a non-finite value or
    more than :data:`.params.MAX_LAYERS` layers (the views' finiteness is checked by
    :func:`view_mean`, which reads them anyway).
    """
    views = np.asarray(views, dtype=np.float32)
    if views.ndim != 5 or 0 in views.shape:
        raise ValueError(f"fdl: views must have shape (S, T, H, W, C) with no empty axis, got {views.shape}")
    S, T = views.shape[:2]
    coords = np.asarray(view_coords, dtype=np.float64)
    if coords.shape != (S, T, 2) or not np.isfinite(coords).all():
        raise ValueError(f"fdl: view_coords must be finite with shape (S, T, 2) = {(S, T, 2)}, got shape {coords.shape}")
    d = np.asarray(disparities, dtype=np.float64).ravel()
    if not 1 <= d.size <= MAX_LAYERS or not np.isfinite(d).all():
        raise ValueError(f"fdl: disparities must be 1 to {MAX_LAYERS} finite layer disparities, got {d.size} values "
                         f"{'with NaN or Inf' if d.size and not np.isfinite(d).all() else ''}".rstrip())
    return views, coords.reshape(S * T, 2), d


def view_mean(views: np.ndarray, color_space: str) -> np.ndarray:
    """m: the per-channel mean of the float32 views (sRGB-encoded for ``color_space="srgb"``), float32 ``(C,)``.

    Why: the construction works on V - m and the render adds m back (Eq. 1 and
    4).  A constant is exact under every shift and normalised aperture (its
    only frequency is DC, where a^ = 1), while the ridge lam1' of Eq. 3 and the
    taper of the padded band would scale it: the ridge by 1 / (1 + 0.005
    lam1) at DC, the taper by its mixing into the layers at the frequencies
    next to DC.  Removing m leaves them acting on the deviation from it only, so
    a constant light field comes back exactly.  The sRGB mean is the encoded
    mean of the linear values (any constant is exact; this one needs no
    encoded copy).  ValueError when the views hold NaN or Inf (the sum reads
    every value without a temporary of their size).
    """
    C = views.shape[-1]
    if views.flags.c_contiguous:
        # column sums of rows of W C values in float64 (numpy vectorises a reduction along axis 0), then the
        # W pixels folded: the same float64 sums as np.mean over the leading axes in another, faster order;
        # a strided input takes np.mean, which does not copy it
        rows = views.reshape(-1, views.shape[-2] * C)  # (S T H, W C)
        total = rows.sum(axis=0, dtype=np.float64).reshape(-1, C).sum(axis=0) / (views.size // C)
    else:
        total = np.mean(views, axis=tuple(range(views.ndim - 1)), dtype=np.float64)
    if not np.isfinite(total).all():
        raise ValueError("fdl: views contain NaN or Inf values")
    m = total.astype(np.float32)
    return srgb_encode(m) if color_space == "srgb" else m


def view_spectra(views: np.ndarray, frame: Frame, mean: np.ndarray, params: FDLParams) -> np.ndarray:
    """V of Eq. 1 for ``(N, H, W, C)`` float32 views less `mean`: ``(Hp, Wr, N, C)`` complex64 rfft2 half spectra.

    Borders as utils/padImgs.m: symmetric padding, tapered by a Hann window over
    the padded band (:func:`_taper`), here towards the constant `mean` rather
    than towards 0 (:func:`view_mean`).  ``color_space="srgb"`` encodes the views
    first (:func:`lfbench.core.imaging.srgb_encode`; the toolbox with
    linearizeInput = false).  Each frequency's N x C data is contiguous for the
    solve; a few views are padded and transformed at a time so that no padded copy
    of the light field is held (the chunk of :func:`fft_chunk`).
    """
    N, H, W, C = views.shape
    f = frame
    taper = None
    if params.window == "hann":
        taper = (_taper(H, f.top, f.bottom)[:, None] * _taper(W, f.left, f.right)[None, :]).astype(np.float32)
    spec = np.empty((f.Hp, f.Wr, N, C), dtype=np.complex64)
    chunk = fft_chunk(N, f, C, params)
    if jit.enabled():
        _view_spectra_compiled(views, (f, taper, mean), spec, chunk, params)
        return spec
    for v0 in range(0, N, chunk):
        part = views[v0 : v0 + chunk]
        if params.color_space == "srgb":
            part = srgb_encode(part)
        padded = np.pad(part, ((0, 0), (f.top, f.bottom), (f.left, f.right), (0, 0)), mode="symmetric")
        del part
        padded -= mean  # V - m (in place: no copy)
        if taper is not None:
            padded *= taper[None, :, :, None]
        spec[:, :, v0 : v0 + chunk] = sfft.rfft2(padded, axes=(1, 2), workers=params.workers).transpose(1, 2, 0, 3)
        del padded  # before the next chunk is padded
    return spec


def _view_spectra_compiled(views: np.ndarray, border: tuple, spec: np.ndarray, chunk: int, params: FDLParams) -> None:
    """:func:`view_spectra`'s loop by :func:`_pad_window_kernel` and :func:`_to_frequency_major_kernel`.

    ``border = (frame, taper, mean)``.  The same padded, windowed float32 values as the
    reference (the symmetric padding as index maps made by np.pad itself), but laid out
    (n, C, Hp, Wp) so that each rfft2 is of a contiguous image, and the transforms copied
    to the frequency-major (Hp, Wr, N, C) layout of the solve by a compiled pass per band of
    rows (numpy's transposing copy of the strided result is slower than the transforms).
    """
    f, taper, mean = border
    N, H, W, _ = views.shape
    rows = np.pad(np.arange(H), (f.top, f.bottom), mode="symmetric")  # source row of each padded row
    cols = np.pad(np.arange(W), (f.left, f.right), mode="symmetric")
    window = np.ones((f.Hp, f.Wp), np.float32) if taper is None else taper
    for v0 in range(0, N, chunk):
        _chunk_spectra(views, (v0, min(N, v0 + chunk)), (rows, cols, window, mean.astype(np.float32)), spec, params)


def _chunk_spectra(views: np.ndarray, chunk: tuple, border: tuple, spec: np.ndarray, params: FDLParams) -> None:
    """Views ``chunk = (v0, v1)`` (sRGB-encoded for ``color_space="srgb"``) padded and windowed
    (``border = (rows, cols, window, mean)``), transformed and copied into ``spec[:, :, v0:v1]``; the
    encoded copy is released before the transform, as the reference's."""
    v0, v1 = chunk
    part = views[v0:v1]
    if params.color_space == "srgb":
        part = srgb_encode(part)
    Hp, Wp = border[2].shape
    padded = np.empty((v1 - v0, part.shape[3], Hp, Wp), np.float32)
    bands = np.linspace(0, Hp, max(1, params.workers) + 1).round().astype(int)
    _pad_window(part, border, padded, bands, params.workers)
    del part
    t = sfft.rfft2(padded, axes=(2, 3), workers=params.workers)  # (n, C, Hp, Wr)
    del padded
    on_workers(params.workers, lambda p: _to_frequency_major_kernel(t, spec, v0, bands[p], bands[p + 1]),
               range(bands.size - 1))


def _pad_window(part: np.ndarray, border: tuple, padded: np.ndarray, bands: np.ndarray, workers: int) -> None:
    """:func:`_pad_window_kernel` on `workers` threads, one band of padded rows each."""
    on_workers(workers, lambda p: _pad_window_kernel(part, border, padded, bands[p], bands[p + 1]),
               range(bands.size - 1))


@jit.compiled
def _pad_window_kernel(views, border, out, r0, r1):
    """``out[v, c, y, x] = (views[v, rows[y], cols[x], c] - mean[c]) * window[y, x]`` for rows r0..r1, float32:
    the reference's symmetric np.pad, ``padded -= mean`` and ``padded *= taper`` in one pass
    (``border = (rows, cols, window, mean)``)."""
    rows, cols, window, mean = border
    n, _, _, C = views.shape
    Wp = out.shape[3]
    for v in range(n):
        for c in range(C):
            m = mean[c]
            for y in range(r0, r1):
                sy = rows[y]
                for x in range(Wp):  # the padded image written in order
                    out[v, c, y, x] = (views[v, sy, cols[x], c] - m) * window[y, x]


@jit.compiled
def _to_frequency_major_kernel(t, spec, v0, r0, r1):
    """``spec[y, x, v0 + v, c] = t[v, c, y, x]`` for rows r0..r1: (n, C, Hp, Wr) to (Hp, Wr, N, C)."""
    n, C, _, Wr = t.shape
    for y in range(r0, r1):  # a row's (Wr, N, C) block of `spec` stays in cache while the n C rows are read
        for v in range(n):
            for c in range(C):
                for x in range(Wr):
                    spec[y, x, v0 + v, c] = t[v, c, y, x]


def fft_bytes_per_view(frame: Frame, C: int, p: FDLParams) -> int:
    """One view in the FFT stage: padded float32 and its rfft2 complex64; with sRGB, the
    encoding (its input clipped, a mask and the encoded copy) and the encoded copy while padding."""
    H, W, Hp, Wp = frame.H, frame.W, frame.Hp, frame.Wp
    b = Hp * Wp * C * 4 + Hp * (Wp // 2 + 1) * C * 8
    if p.color_space == "srgb":
        b = max(b, 9 * H * W * C, 4 * H * W * C + Hp * Wp * C * 4)
    return b


def fft_chunk(N: int, frame: Frame, C: int, p: FDLParams) -> int:
    """Views padded and transformed at once: within max_block_bytes, at least one."""
    return int(min(N, max(1, p.max_block_bytes // fft_bytes_per_view(frame, C, p))))


def separable(pos: np.ndarray, S: int, T: int) -> bool:
    """View rows share one vertical position and columns one horizontal position."""
    p = pos.reshape(S, T, 2)
    return bool(np.allclose(p[:, :, 0], p[:, :1, 0]) and np.allclose(p[:, :, 1], p[:1, :, 1]))
