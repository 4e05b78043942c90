"""FDL's refocus (``Render/RenderHalfFT_cpu.m``): Eq. 4, the layers' spectra weighted by the aperture and summed.

    R(w) = m + sum_k a^((d_F - d_k) rho_A w) exp(2 pi i d_k (wy (c_i - o_i) + wx (c_j - o_j))) L_k(w)   (4)

with m the constant removed before the construction (w = 0 only) and a^ the
Fourier transform of the normalised unit aperture (:meth:`lfbench.Aperture.fourier`,
1 at w = 0); the toolbox evaluates the aperture transform at (s - D) * radius * w
and the phase exp(2i pi D (u0 wx + v0 wy)).  Eq. 4 is the continuous aperture
integral of the shift-and-sum of Alain & Smolic's Eq. 9 (our sign): averaging
``L_k(x + (c - o) d_k + p (d_k - d_F))`` over p in the aperture.  A disk seen from
the layers' origin sums in one compiled pass (:func:`_disk_sum_kernel`), beside
its numpy reference (``LFBENCH_JIT=0``).
"""

from __future__ import annotations

import numpy as np
import scipy.fft as sfft

from lfbench.core.imaging import srgb_decode
from lfbench.ops import jit
from lfbench.ops.aperture import Aperture, jinc

from .layers import FDLState
from .threads import on_workers

__all__ = ["render_layers"]


def render_layers(state: FDLState, *, focus: float, radius: float, centre, aperture: Aperture | None = None) -> np.ndarray:
    """Eq. 4: the image refocused at `focus` through `aperture` of `radius` at viewpoint `centre`.

    ``radius = 0`` renders the pinhole view at `centre` (the model of Eq. 1).
    ValueError naming `focus`, `radius` or `centre` unless finite (radius >= 0).
    """
    focus, radius = float(focus), float(radius)
    if not (np.isfinite(focus) and np.isfinite(radius) and radius >= 0):
        raise ValueError(f"fdl: focus must be finite and radius finite and >= 0, got focus={focus!r}, radius={radius!r}")
    centre = np.asarray(centre, dtype=np.float64)
    if centre.shape != (2,) or not np.isfinite(centre).all():
        raise ValueError(f"fdl: centre must be a finite (row, col) view position, got {centre.tolist()!r}")
    aperture = aperture or Aperture()
    Hp, Wp = state.padded_shape
    d = state.disparities
    fy = sfft.fftfreq(Hp)[:, None]
    fx = sfft.rfftfreq(Wp)[None, :]
    cy, cx = centre - state.origin
    K = d.size
    Hr, Wr = state.spectra.shape[:2]
    q = np.hypot(fy, fx).astype(np.float32) if aperture.shape == "disk" else None  # the disk's FT is radial

    def layer_weight(k: int) -> None:
        s = (focus - d[k]) * radius  # (d_F - d_k) rho_A of Eq. 4
        if s == 0:
            a = np.ones((Hr, Wr), np.float32)
        elif q is not None:
            a = jinc(q * np.float32(abs(s)))  # float32 in, float32 out
        else:
            a = aperture.fourier(s * fy, s * fx, 1.0)
        if cy or cx:  # viewpoint phase of Eq. 4, separable in (wy, wx)
            a = a * (np.exp(2j * np.pi * d[k] * cy * fy) * np.exp(2j * np.pi * d[k] * cx * fx))
        weights[:, :, 0, k] = a

    if q is not None and not (cy or cx) and jit.enabled():
        spec = _disk_sum_compiled(state, q, focus, radius)
    else:
        weights = np.empty((Hr, Wr, 1, K), dtype=np.complex64)
        on_workers(state.workers, layer_weight, range(K))  # K whole-spectrum array operations
        spec = (weights @ state.spectra)[:, :, 0, :]  # sum_k W_k L_k: (Hp, Wr, C)
    img = sfft.irfft2(spec, s=(Hp, Wp), axes=(0, 1), workers=state.workers)
    top, left = state.offset
    H, W = state.image_shape
    img = img[top : top + H, left : left + W] + state.mean  # m + the layers' sum: Eq. 4 on V - m
    if state.color_space == "srgb":
        img = srgb_decode(img)
    return np.ascontiguousarray(img, dtype=np.float32)


def _disk_sum_compiled(state: FDLState, q: np.ndarray, focus: float, radius: float) -> np.ndarray:
    """Eq. 4's ``sum_k W_k L_k`` for a disk seen from the layers' origin, by :func:`_disk_sum_kernel`.

    The reference (:func:`render_layers` with ``LFBENCH_JIT=0``) writes each
    layer's jinc into a complex (Hp, Wr, 1, K) array (a strided write per
    layer, as costly as the jinc) and sums by a batched matrix product of
    (1, K) by (K, C) per frequency.  Here the jinc is evaluated on the rows
    ``0..Hp//2`` only - row m > Hp//2 has the frequency -fy of row Hp - m and
    the same |w|, so the same float32 values - into a (K, Hp//2 + 1, Wr)
    float32 table, and one compiled pass per band of rows sums the layers
    (the jinc table and the read of the layer spectra are its cost).
    """
    Hp, Wr, K, C = state.spectra.shape
    d = state.disparities
    half = Hp // 2
    qh = q[: half + 1]
    table = np.empty((K, half + 1, Wr), np.float32)

    def layer(k: int) -> None:
        s = (focus - d[k]) * radius  # (d_F - d_k) rho_A of Eq. 4
        table[k] = 1.0 if s == 0 else jinc(qh * np.float32(abs(s)))

    out = np.empty((Hp, Wr, C), np.complex64)
    spectra, flat = np.ascontiguousarray(state.spectra).view(np.float32), out.view(np.float32)  # (re, im) pairs
    bounds = np.linspace(0, Hp, max(1, state.workers) + 1).round().astype(int)

    def band(p: int) -> None:
        _disk_sum_kernel(table, spectra, flat, int(bounds[p]), int(bounds[p + 1]))

    on_workers(state.workers, layer, range(K))
    on_workers(state.workers, band, range(len(bounds) - 1))
    return out


@jit.compiled
def _disk_sum_kernel(table, spectra, out, r0, r1):
    """``out[y, x, :] = sum_k table[k, |y|, x] spectra[y, x, k, :]`` for rows r0..r1, on the float32 (re, im)
    pairs of the complex arrays (``.view(np.float32)``: (Hp, Wr, K, 2C) and (Hp, Wr, 2C)); |y| is the row of
    -fy folded onto 0..Hp//2; float32, in the order k = 0..K-1 (the reference's products; its BLAS may sum
    in another order, so grey images agree to float32 rounding, RGB ones exactly).  RGB's six sums are kept
    in registers (faster than the general loop over the channels)."""
    Hp, Wr, K, C2 = spectra.shape
    half = Hp // 2
    acc = np.empty(C2, np.float32)
    for y in range(r0, r1):
        ym = y if y <= half else Hp - y
        for x in range(Wr):
            if C2 == 6:
                a0 = a1 = a2 = a3 = a4 = a5 = np.float32(0.0)
                for k in range(K):
                    a = table[k, ym, x]
                    a0 += a * spectra[y, x, k, 0]
                    a1 += a * spectra[y, x, k, 1]
                    a2 += a * spectra[y, x, k, 2]
                    a3 += a * spectra[y, x, k, 3]
                    a4 += a * spectra[y, x, k, 4]
                    a5 += a * spectra[y, x, k, 5]
                out[y, x, 0], out[y, x, 1], out[y, x, 2] = a0, a1, a2
                out[y, x, 3], out[y, x, 4], out[y, x, 5] = a3, a4, a5
                continue
            for c in range(C2):
                acc[c] = 0.0
            for k in range(K):
                a = table[k, ym, x]
                for c in range(C2):
                    acc[c] += a * spectra[y, x, k, c]
            for c in range(C2):
                out[y, x, c] = acc[c]
