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

__all__ = ["JINC_STEP", "render_layers"]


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
    disk = aperture.shape == "disk"  # the disk's FT is radial
    mean = state.mean
    if disk and not (cy or cx) and jit.enabled():
        spec = _disk_sum_compiled(state, (fy[: Hp // 2 + 1, 0], fx[0]), focus, radius)
        # m at w = 0 only (Eq. 4): the irfft2's 1 / (Hp Wp) spreads it over every pixel, which is faster
        # than adding it to the strided crop (float32 rounding of the DC term: about 1e-8 per pixel)
        spec[0, 0] += mean * np.float32(Hp * Wp)
        return _image(state, spec, None)
    q = np.hypot(fy, fx).astype(np.float32) if disk else None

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

    weights = np.empty((Hr, Wr, 1, K), dtype=np.complex64)
    on_workers(state.workers, layer_weight, range(K))  # K whole-spectrum array operations
    spec = (weights @ state.spectra)[:, :, 0, :]  # sum_k W_k L_k: (Hp, Wr, C)
    return _image(state, spec, mean)


def _image(state: FDLState, spec: np.ndarray, mean: np.ndarray | None) -> np.ndarray:
    """The image of the half spectrum `spec` (Hp, Wr, C): its irfft2 cropped, plus `mean` unless None
    (already in the DC term), sRGB-decoded for ``color_space="srgb"``; float32 (H, W, C)."""
    Hp, Wp = state.padded_shape
    img = sfft.irfft2(spec, s=(Hp, Wp), axes=(0, 1), workers=state.workers)
    top, left = state.offset
    H, W = state.image_shape
    img = img[top : top + H, left : left + W]
    if mean is not None:
        img = img + mean  # m + the layers' sum: Eq. 4 on V - m
    if state.color_space == "srgb":
        img = srgb_decode(img)
    return np.ascontiguousarray(img, dtype=np.float32)


def _disk_sum_compiled(state: FDLState, freqs: tuple, focus: float, radius: float) -> np.ndarray:
    """Eq. 4's ``sum_k W_k L_k`` for a disk seen from the layers' origin, by :func:`_disk_sum_kernel`.

    The reference (:func:`render_layers` with ``LFBENCH_JIT=0``) writes each
    layer's jinc into a complex (Hp, Wr, 1, K) array (a strided write per
    layer, as costly as the jinc) and sums by a batched matrix product of
    (1, K) by (K, C) per frequency.  Here the jinc is evaluated on the rows
    ``0..Hp//2`` only - row m > Hp//2 has the frequency -fy of row Hp - m and
    the same |w|, so the same float32 values.  Where the largest argument
    ``max |w| max_k |s_k|`` needs fewer nodes of a cubic Hermite table of the
    jinc (:func:`_jinc_hermite_table`) than there are folded frequencies,
    :func:`_disk_jinc_sum_kernel` evaluates the weights from it inside the
    sum (the read of the layer spectra is then its cost); otherwise the jinc
    of every layer goes into a (K, Hp//2 + 1, Wr) float32 table, summed by
    :func:`_disk_sum_kernel`.
    """
    Hp, Wr, K, C = state.spectra.shape
    d = state.disparities
    half = Hp // 2
    fy, fx = freqs  # (Hp//2 + 1,) and (Wr,) cycles/pixel
    qh = np.hypot(fy[:, None], fx[None, :]).astype(np.float32)  # |w| on the rows 0..Hp//2, as the reference's
    scale = np.abs((focus - d) * radius).astype(np.float32)  # |(d_F - d_k) rho_A| of Eq. 4, float32 as the reference
    out = np.empty((Hp, Wr, C), np.complex64)
    spectra, flat = np.ascontiguousarray(state.spectra).view(np.float32), out.view(np.float32)  # (re, im) pairs
    nodes = int(np.ceil(float(qh.max()) * float(scale.max()) / JINC_STEP)) + 2
    if nodes <= qh.size:  # the Hermite table costs fewer jinc evaluations than the layers' table
        table = _jinc_hermite_table(nodes)
        bounds = np.linspace(0, half + 1, max(1, state.workers) + 1).round().astype(int)

        def fused(p: int) -> None:
            weights = (table, 1.0 / JINC_STEP, qh, scale)
            _disk_jinc_sum_kernel(weights, spectra, flat, int(bounds[p]), int(bounds[p + 1]))

        on_workers(state.workers, fused, range(len(bounds) - 1))
        return out
    weights = np.empty((K, half + 1, Wr), np.float32)

    def layer(k: int) -> None:
        weights[k] = 1.0 if scale[k] == 0 else jinc(qh * scale[k])

    bounds = np.linspace(0, Hp, max(1, state.workers) + 1).round().astype(int)

    def band(p: int) -> None:
        _disk_sum_kernel(weights, spectra, flat, int(bounds[p]), int(bounds[p + 1]))

    on_workers(state.workers, layer, range(K))
    on_workers(state.workers, band, range(len(bounds) - 1))
    return out


# Spacing (in cycles/pixel times |s|) of the jinc table of _disk_jinc_sum_kernel.  The cubic Hermite
# error is at most h^4 / 384 max |jinc''''| = h^4 / 384 (2 pi)^4 / 8 (the z^4 / 192 term of 2 J1(z) / z
# bounds its fourth derivative): 7e-12 at h = 1/512, far below the float32 rounding of the weights (6e-8).
JINC_STEP = 1.0 / 512


def _jinc_hermite_table(nodes: int) -> np.ndarray:
    """``(nodes, 2)`` float64: jinc(q_n) and h jinc'(q_n) at q_n = n h (h = :data:`JINC_STEP`).

    jinc(q) = g(2 pi q), g(z) = 2 J1(z) / z, g'(z) = -2 J2(z) / z, so h jinc'(q) = -2 pi h 2 J2(z) / z
    (0 at q = 0); float64, from scipy.special.
    """
    from scipy.special import jv

    z = 2 * np.pi * JINC_STEP * np.arange(nodes)
    zs = np.where(z > 0, z, 1.0)
    table = np.empty((nodes, 2))
    table[:, 0] = np.where(z > 0, 2 * jv(1, zs) / zs, 1.0)
    table[:, 1] = np.where(z > 0, (-2 * np.pi * JINC_STEP) * 2 * jv(2, zs) / zs, 0.0)
    return table


@jit.compiled
def _disk_jinc_sum_kernel(weights, spectra, out, r0, r1):
    """:func:`_disk_sum_kernel` with the jinc evaluated in the loop, for the folded rows ``ym = r0..r1`` of
    0..Hp//2 and their mirrors ``Hp - ym`` (the same |w|, so the same weights, computed once for both).

    ``weights = (table, 1 / h, q, scale)``: the Hermite table of :func:`_jinc_hermite_table`, |w| on the rows
    0..Hp//2 (float32) and |s_k| per layer (float32).  Weight k at |w| = q: 1 where s_k = 0, else with
    z = q |s_k| (float32, as the reference's argument) in units of h, n = floor(z / h), t = z / h - n,

        jinc(z) = (2t^3 - 3t^2 + 1) f_n + (t^3 - 2t^2 + t) h f'_n + (3t^2 - 2t^3) f_n+1 + (t^3 - t^2) h f'_n+1

    rounded to float32; then the same float32 sums over k = 0..K-1 as :func:`_disk_sum_kernel`.
    """
    table, inv, q, scale = weights
    Hp, Wr, K, C2 = spectra.shape
    w = np.empty(K, np.float32)
    acc = np.empty(C2, np.float32)
    for ym in range(r0, r1):
        mirror = Hp - ym if 0 < ym < Hp - ym else -1  # row 0 and an even Hp's row Hp/2 are their own mirrors
        for x in range(Wr):
            qq = q[ym, x]
            for k in range(K):
                if scale[k] == 0:
                    w[k] = 1.0
                    continue
                u = np.float32(qq * scale[k]) * inv
                n = int(u)
                t = u - n
                t2 = t * t
                t3 = t2 * t
                w[k] = ((2 * t3 - 3 * t2 + 1) * table[n, 0] + (t3 - 2 * t2 + t) * table[n, 1]
                        + (3 * t2 - 2 * t3) * table[n + 1, 0] + (t3 - t2) * table[n + 1, 1])
            for y in (ym, mirror):
                if y < 0:
                    continue
                # RGB: the six sums in registers, as _disk_sum_kernel (written out in both: one helper taking
                # the table's strided column measured 2x slower)
                if C2 == 6:
                    a0 = a1 = a2 = a3 = a4 = a5 = np.float32(0.0)
                    for k in range(K):
                        a = w[k]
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
                    a = w[k]
                    for c in range(C2):
                        acc[c] += a * spectra[y, x, k, c]
                for c in range(C2):
                    out[y, x, c] = acc[c]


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
