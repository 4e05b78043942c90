"""Resampling used by ``slfr``: sub-pixel warps with a mirrored border, and Matlab's bicubic 2x resize.

The authors' code (``YingqianWang/Selective-LF-Refocusing``) shifts images
with ``ImWarp.m`` and resizes them with Matlab's ``imresize`` (bicubic; for
shrinking with its antialiasing kernel).  Here:

* :func:`warp` - ``out(y, x) = img(y + dy, x + dx)`` (``ImWarp(img, dx, dy)``),
  mirrored border (``imfilter(..., 'symmetric')``).  Bilinear: ``ImWarp.m``
  uses the three taps ``1 - fx - fy, fx, fy`` (bilinear without its ``fx fy``
  corner term); both are exact for whole-pixel shifts, which is what 2x the
  refocus shift of a view is whenever ``d_F`` is a multiple of 1/2.
* :func:`upsample2` / :func:`downsample2` - ``imresize(img, 2)`` and
  ``imresize(img, 1/2)``: Keys' cubic (a = -1/2), output pixel ``x`` taken at
  input ``u = (x + 1/2) / s - 1/2``; shrinking widens the kernel to
  ``s cubic(s t)`` (8 taps); indices past the border mirrored.  The weights
  of both are the same at every output pixel of a phase (they sum to 1
  exactly for this kernel), so they are applied as shifted slices.

All in float32 on ``(H, W)`` or ``(H, W, C)`` arrays.
"""

from __future__ import annotations

import math

import numpy as np


def _cubic(t: np.ndarray) -> np.ndarray:
    """Keys' cubic convolution kernel with a = -1/2 (Matlab's ``imresize`` bicubic)."""
    t = np.abs(np.asarray(t, np.float64))
    near = (1.5 * t - 2.5) * t * t + 1
    far = ((-0.5 * t + 2.5) * t - 4) * t + 2
    return np.where(t <= 1, near, np.where(t < 2, far, 0.0))


# imresize(., 2): output 2n reads input n - 1/4 (taps n-2 .. n+1), output 2n+1 reads n + 1/4 (taps n-1 .. n+2)
_UP_EVEN = _cubic(np.array([1.75, 0.75, -0.25, -1.25]))
_UP_ODD = _cubic(np.array([1.25, 0.25, -0.75, -1.75]))
# imresize(., 1/2) with antialiasing: output n reads input 2n + 1/2, kernel cubic(t/2)/2 over taps 2n-3 .. 2n+4
_DOWN = 0.5 * _cubic(0.5 * (0.5 - np.arange(-3, 5)))


def _mirror(a: np.ndarray, axis: int, before: int, after: int) -> np.ndarray:
    pad = [(0, 0)] * a.ndim
    pad[axis] = (before, after)
    return np.pad(a, pad, mode="symmetric")


def mirror2(a: np.ndarray, margin: int) -> np.ndarray:
    """``a`` with ``margin`` mirrored pixels on every side of its first two axes."""
    pad = [(margin, margin), (margin, margin)] + [(0, 0)] * (a.ndim - 2)
    return np.pad(a, pad, mode="symmetric")


def _taps(p: np.ndarray, axis: int, weights: np.ndarray, start: int, n: int, step: int) -> np.ndarray:
    """``sum_t weights[t] p[start + t + step k]`` for k < n along ``axis``."""
    out = tmp = None
    for t, w in enumerate(weights):
        sl = [slice(None)] * p.ndim
        sl[axis] = slice(start + t, start + t + step * (n - 1) + 1, step)
        if out is None:
            out = p[tuple(sl)] * np.float32(w)
            tmp = np.empty_like(out)
        else:
            np.multiply(p[tuple(sl)], np.float32(w), out=tmp)
            out += tmp
    return out


def upsample2(a: np.ndarray) -> np.ndarray:
    """``imresize(a, 2, 'bicubic')`` over the first two axes."""
    a = np.asarray(a, np.float32)
    for axis in (0, 1):
        n = a.shape[axis]
        p = _mirror(a, axis, 2, 2)  # input index i sits at p[i + 2]
        even = _taps(p, axis, _UP_EVEN, 0, n, 1)
        odd = _taps(p, axis, _UP_ODD, 1, n, 1)
        shape = list(a.shape)
        shape[axis] = 2 * n
        out = np.empty(shape, np.float32)
        sl = [slice(None)] * a.ndim
        sl[axis] = slice(0, None, 2)
        out[tuple(sl)] = even
        sl[axis] = slice(1, None, 2)
        out[tuple(sl)] = odd
        a = out
    return a


def downsample2(a: np.ndarray) -> np.ndarray:
    """``imresize(a, 1/2, 'bicubic')`` (antialiased) over the first two axes; even sizes."""
    a = np.asarray(a, np.float32)
    for axis in (0, 1):
        n = a.shape[axis] // 2
        p = _mirror(a, axis, 3, 4)  # output k: input taps 2k-3 .. 2k+4 = p[2k .. 2k+7]
        a = _taps(p, axis, _DOWN, 0, n, 2)
    return a


def warp(img: np.ndarray, dy: float, dx: float) -> np.ndarray:
    """``out(y, x) = img(y + dy, x + dx)``, bilinear, mirrored border (``ImWarp(img, dx, dy)``)."""
    img = np.asarray(img, np.float32)
    dy, dx = float(dy), float(dx)
    if dy == 0 and dx == 0:
        return img
    by, bx = math.floor(dy), math.floor(dx)
    margin = max(abs(by), abs(bx)) + 2
    return shifted_slice(mirror2(img, margin), margin, img.shape[:2], dy, dx)


def shifted_slice(p: np.ndarray, margin: int, shape: tuple[int, int], dy: float, dx: float) -> np.ndarray:
    """:func:`warp` read from ``p``, the image already mirrored by ``margin`` (> |shift| + 1) on every side."""
    H, W = shape
    by, bx = math.floor(dy), math.floor(dx)
    fy, fx = dy - by, dx - bx
    out = None
    for ty, wy in ((0, 1.0 - fy), (1, fy)):
        for tx, wx in ((0, 1.0 - fx), (1, fx)):
            w = wy * wx
            if w == 0:
                continue
            y0, x0 = margin + by + ty, margin + bx + tx
            term = p[y0 : y0 + H, x0 : x0 + W]
            if out is None:
                out = term * np.float32(w) if w != 1 else term.copy()
            else:
                out += term * np.float32(w)
    return out


# ------------------------------------------------------------------ the same operators as 1-D matrices
def mirror_index(i: np.ndarray, n: int) -> np.ndarray:
    """Index ``i`` of a line of ``n`` samples folded back by the symmetric border (``np.pad(..., 'symmetric')``):
    ``-1 -> 0``, ``n -> n - 1``, period ``2 n``."""
    i = np.mod(np.asarray(i, np.int64), 2 * n)
    return np.where(i >= n, 2 * n - 1 - i, i)


def _line_matrix(n_out: int, n_in: int, cols: np.ndarray, weights: np.ndarray):
    """The sparse (n_out, n_in) matrix of ``out[k] = sum_t weights[k, t] in[M(cols[k, t])]`` (folded taps summed)."""
    from scipy.sparse import csr_matrix

    rows = np.repeat(np.arange(n_out), cols.shape[1])
    return csr_matrix((weights.ravel(), (rows, mirror_index(cols, n_in).ravel())), shape=(n_out, n_in))


def warp_matrix(n: int, d: float):
    """:func:`warp` along one axis of ``n`` samples: ``out[k] = (1 - f) in[M(k + b)] + f in[M(k + b + 1)]``,
    ``b = floor(d)``, ``f = d - b``."""
    b = math.floor(float(d))
    f = float(d) - b
    k = np.arange(n)[:, None]
    return _line_matrix(n, n, k + b + np.array([[0, 1]]), np.broadcast_to(np.array([1.0 - f, f]), (n, 2)))


def upsample_matrix(n: int):
    """:func:`upsample2` along one axis: row ``2k`` the taps ``k-2 .. k+1`` (``_UP_EVEN``), row ``2k+1`` the taps
    ``k-1 .. k+2`` (``_UP_ODD``)."""
    k = np.arange(n)[:, None]
    cols = np.stack([k - 2 + np.arange(4), k - 1 + np.arange(4)], axis=1).reshape(2 * n, 4)
    weights = np.broadcast_to(np.stack([_UP_EVEN, _UP_ODD]), (n, 2, 4)).reshape(2 * n, 4)
    return _line_matrix(2 * n, n, cols, weights)


def downsample_matrix(n: int):
    """:func:`downsample2` along one axis (``n`` even): row ``k`` the taps ``2k-3 .. 2k+4`` (``_DOWN``)."""
    k = np.arange(n // 2)[:, None]
    return _line_matrix(n // 2, n, 2 * k - 3 + np.arange(8), np.broadcast_to(_DOWN, (n // 2, 8)))


def band_of(matrix) -> tuple[np.ndarray, np.ndarray]:
    """``(start, weights)`` of a sparse 1-D operator: row k reads ``in[start[k] + t]`` with ``weights[k, t]`` (float32,
    zero-padded to the widest row), the form :func:`lfbench_methods.slfr.kernels.apply_band` applies."""
    m = matrix.tocsr()
    m.sum_duplicates()
    m.eliminate_zeros()
    n_out = m.shape[0]
    row = np.repeat(np.arange(n_out), np.diff(m.indptr))  # csr after sum_duplicates: columns sorted in a row
    start = np.zeros(n_out, np.int64)
    nonempty = np.diff(m.indptr) > 0
    start[nonempty] = m.indices[m.indptr[:-1][nonempty]]
    width = int((m.indices - start[row]).max()) + 1 if m.nnz else 1
    weights = np.zeros((n_out, width), np.float32)
    weights[row, m.indices - start[row]] = m.data
    return start, weights
