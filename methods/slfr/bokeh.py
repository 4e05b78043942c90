"""The bokeh rendering of ``slfr`` (``bokeh_rendering.m`` of ``YingqianWang/Selective-LF-Refocusing``).

A gathering filter on the centre view with the CoC radius of every pixel,
``R = rho_A (D - d_F)`` (Eq. 6 of Alain & Smolic 2021 with sign; the code's
``Radius = K (Disparity - slope)`` with the "bokeh intensity" K, 3 in
``Demo_run.m`` line 46, here the request's aperture rho_A so that the blur is the
other methods' physical aperture).  Output pixel p averages its neighbours
q within ``P = ceil(2 max|R|)`` (made odd) with weights::

    w(p, q) = clip(|R_q| - |q - p| + 1/2, 0, 1)          q's CoC reaches p (anti-aliased edge)
            x [R_q - R_p > -0.2 max|R|]   if |R_p| < K     (near-focus p: no much farther neighbour spreads onto it)
            x 1                           otherwise

normalised to sum 1.  ``K`` in the near-focus test is the same rho_A: ``|R_p|
< rho_A`` is ``|D_p - d_F| < 1``.  Pixels within ``(P - 1) / 2`` of the
border copy the nearest computed pixel, as the code does (its last loop).
Where nothing is defocused (``max|R| = 0``, which the code turns into 0/0)
the centre view is returned.
"""

from __future__ import annotations

import math

import numpy as np

from lfbench.ops import jit

NEAR_FOCUS_MARGIN = 0.2  # bokeh_rendering.m: RPatch - RPatch(pr, pr) > -0.2 * Rmax


def bokeh(centre: np.ndarray, D: np.ndarray, focus: float, aperture: float) -> np.ndarray:
    """The bokeh image (H, W, 3) of ``centre`` with disparity ``D`` at focus d_F and aperture rho_A."""
    centre = np.asarray(centre, np.float32)
    R = (float(aperture) * (np.asarray(D, np.float64) - float(focus))).astype(np.float32)  # Eq. 6, signed
    r_max = float(np.abs(R).max())
    if r_max == 0:
        return centre.copy()
    size = math.ceil(2 * r_max)
    size += 1 - size % 2  # odd
    half = (size - 1) // 2
    H, W = R.shape
    Rp = np.pad(R, half, mode="edge")
    Ip = np.pad(centre, ((half, half), (half, half), (0, 0)), mode="edge")
    near = np.abs(R) < aperture  # |R_p| < K
    floor_ = R - np.float32(NEAR_FOCUS_MARGIN * r_max)  # R_q must exceed this at a near-focus p
    taps = [(dy, dx, np.float32(math.hypot(dy, dx) - 0.5)) for dy in range(-half, half + 1)
            for dx in range(-half, half + 1) if math.hypot(dy, dx) - 0.5 < r_max]  # farther: no CoC reaches
    if jit.enabled():
        out = np.empty((H, W, 3), np.float32)
        t = (np.array([a for a, _, _ in taps], np.int64), np.array([b for _, b, _ in taps], np.int64),
             np.array([c for _, _, c in taps], np.float32))
        jit.map_threads(lambda r: _gather_rows((Rp, Ip, half), (near, floor_), t, out, r),
                        [(a, min(a + 64, H)) for a in range(0, H, 64)])
    else:
        num = np.zeros((H, W, 3), np.float32)
        den = np.zeros((H, W), np.float32)
        for dy, dx, reach in taps:
            Rq = Rp[half + dy : half + dy + H, half + dx : half + dx + W]
            w = np.clip(np.abs(Rq) - reach, 0, 1)
            w = np.where(near & (Rq <= floor_), np.float32(0), w)
            num += w[..., None] * Ip[half + dy : half + dy + H, half + dx : half + dx + W]
            den += w
        out = num / np.maximum(den, np.float32(1e-30))[..., None]
    if H > 2 * half and W > 2 * half:  # the border band copies the nearest inner pixel
        out[:, :half] = out[:, half : half + 1]
        out[:, W - half :] = out[:, W - half - 1 : W - half]
        out[:half] = out[half]
        out[H - half :] = out[H - half - 1]
    return out


@jit.compiled
def _gather_rows(padded, tests, taps, out, rows):
    """Rows ``r0 .. r1`` of :func:`bokeh`'s gather, compiled: the numpy loop's sums pixel by pixel, in its order
    (the same float32 result).  ``padded = (R, I, half)`` edge-padded by ``half``, ``tests = (near, floor_)``,
    ``taps = (dy, dx, |q - p| - 1/2)``."""
    Rp, Ip, half = padded
    near, floor_ = tests
    tdy, tdx, reach = taps
    zero, one = np.float32(0), np.float32(1)
    for y in range(rows[0], rows[1]):
        for x in range(out.shape[1]):
            n0 = n1 = n2 = den = zero
            for i in range(len(tdy)):
                qy, qx = half + y + tdy[i], half + x + tdx[i]
                rq = Rp[qy, qx]
                w = min(max(abs(rq) - reach[i], zero), one)  # w(p, q) of the module docstring
                if near[y, x] and rq <= floor_[y, x]:
                    w = zero
                n0 += w * Ip[qy, qx, 0]
                n1 += w * Ip[qy, qx, 1]
                n2 += w * Ip[qy, qx, 2]
                den += w
            d = max(den, np.float32(1e-30))
            out[y, x, 0] = n0 / d
            out[y, x, 1] = n1 / d
            out[y, x, 2] = n2 / d
