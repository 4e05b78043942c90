"""The toolbox's calibration of the layer disparities from the views (``Calibration/CalibrateFDL_UVD_cpu.m``): Eq. 5.

Mini-batch gradient descent on the disparities D of the layer model's residual
(:func:`calibrate_layers`), with the view positions known (the toolbox's
``fixed_UV``); it never reads a disparity map.  Written from the toolbox's
file (line numbers below are its lines); numpy's random generator stands for
MATLAB's ``rng(0)``.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import scipy.fft as sfft

from lfbench.core.imaging import srgb_encode
from lfbench.ops import jit
from lfbench.ops.linalg import solve_spd

from .calibration_kernel import fit_grid_real
from .memory import calibration_bytes_per_frequency, check_block_bytes, check_memory
from .params import FDLParams
from .solve import gram_of
from .spectra import Frame, checked_inputs, separable, view_spectra

__all__ = ["CalibrationSettings", "TOOLBOX_CALIBRATION", "Calibration", "calibrate_layers"]


@dataclass(frozen=True)
class CalibrationSettings:
    """The toolbox's calibration of the layer disparities (``Calibration/CalibrateFDL_UVD_cpu.m``, its defaults).

    Each field names the toolbox option and line it reproduces.  ``seed``
    seeds numpy's generator where the toolbox calls MATLAB's ``rng(0)``: the
    random frequency batches are the same in law, not the same numbers.
    """

    lam: float = 1.0  # Demo_FDL_Simple.m:33 lambdaCalib = 1 (the demo's; CalibrateFDL_UVD_cpu.m:14 "typical value = 1")
    init: tuple = (0.0, 10.0)  # :197 D = linspace(0, 10, numDisp), in the normalised view positions below
    max_iterations: int = 500  # :90 numIterMax
    low_freq_iterations: int = 20  # :84 numIterLowFreqs
    low_freq_threshold: float = 0.1  # :85 lowFreqThreshold, on wx^2 + wy^2 (cycles/pixel)
    stop_threshold: float = 1e-3  # :89 stopTh
    smooth: int = 10  # :91 numIterSmooth
    average: int = 10  # :86 numIterSigError: the result is the mean of the last `average` iterates
    batch: int = 4096  # :93 freqBlockSz
    momentum: float = 0.3  # :280 gradD = ... + .3*gradD
    step: float = 0.2  # :343 stepD = .2/(EpsgradD + |gradD|)
    seed: int = 0  # :218, :233 rng(0)


#: The settings that ``Demo_FDL_Simple.m`` runs the calibration with.
TOOLBOX_CALIBRATION = CalibrationSettings()

#: Luma weights of the calibration (CalibrateFDL_UVD_cpu.m:121, SeparateChannels = false).
_LUMA = (0.2126, 0.7152, 0.0722)


@dataclass(frozen=True)
class Calibration:
    """What :func:`calibrate_layers` found."""

    disparities: np.ndarray  # (K,) float64, sorted, px per view step of the light field
    iterations: int
    converged: bool  # the stopping criterion was met before max_iterations
    residuals: np.ndarray  # squared residual of Eq. 5 on the evaluation frequencies, one per evaluated iteration


@dataclass(frozen=True)
class _CalibrationData:
    """What every iteration of the calibration shares: the luma spectra and their frequencies."""

    spectra: np.ndarray  # (Hp * Wr, N) complex64: rfft2 half spectra of the padded, windowed luma views
    index: np.ndarray  # (M,) flat indices of the half spectrum without DC (CalibrateFDL_UVD_cpu.m:140)
    fy: np.ndarray  # (M,) cycles/pixel
    fx: np.ndarray  # (M,)
    low: np.ndarray  # positions in `index` of the low frequencies of the first iterations
    pos: np.ndarray  # (N, 2) view positions, centred and normalised to a largest range of 2
    grid: tuple | None  # (u (S,), t (T,)) of a rectangular grid, else None (any positions)
    real_gram: bool  # the grid is symmetric about its centre: A^H A is real
    reg: np.ndarray  # (K, K) float32: the layer regulariser of Eq. 5
    chunk: int  # frequencies per block of a batch (memory bound)
    workers: int = 1  # threads of the compiled fit (calibration_kernel.fit_grid_real)


def calibrate_layers(views, view_coords, params: FDLParams, settings: CalibrationSettings = TOOLBOX_CALIBRATION) -> Calibration:
    """The toolbox's calibration of the ``params.n_layers`` layer disparities from the views.

    ``CalibrateFDL_UVD_cpu.m`` run as ``Demo_FDL_Simple.m`` runs it, with the
    view positions known (its ``fixed_UV`` option; the demo estimates them
    too, which lfbench does not need: ``LightField.view_coords`` are exact).
    Mini-batch gradient descent on the disparities D of the layer model's
    residual: for each batch of frequencies w

        J(D) = sum_w min_Z |A(D) Z - V|^2 + Z^H R Z,   R = lam N K / 4 L^T L          (5)

    with A of Eq. 2 in luma (0.2126 R + 0.7152 G + 0.0722 B of the views in
    ``color_space``, padded and windowed as for the construction but with
    their mean kept, as the toolbox), L the second-order difference of the
    layers with its first and last rows e_1 and e_K (:func:`_calibration_regulariser`).
    The view positions are centred and scaled to a largest range of 2, the
    normalisation of the toolbox's loop (line 357); the disparities start at
    ``linspace(0, 10, K)`` in those units, move by a normalised step of 0.2
    (momentum 0.3) and are sorted after each step; the first 20 iterations
    use the frequencies with |w|^2 < 0.1 only.  It stops when the mean of
    the last 10 residuals differs from that of the 10 before by less than
    1e-3 of it (or after 500 iterations) and returns the mean of 10 more
    iterates, in px per view step of the light field.  The gradient is
    exact at the solved Z (dJ/dD_k = 4 pi sum_w sum_v p_v Im(r_v conj(A_vk Z_k)),
    p_v = wy u_v + wx t_v: Z is optimal, so its change drops out).  On a grid
    symmetric about its centre each fit runs compiled
    (:func:`.calibration_kernel.fit_grid_real`), the numpy :func:`_fit_grid` its
    reference (``LFBENCH_JIT=0``; the layers found agree within 1e-4 px/view, tested).

    The calibration never reads a disparity map.  Memory: the luma views and
    their spectra, a third of the build's spectra for RGB, are freed before
    the build; :func:`.memory.working_memory_bytes` of the build, which bounds them,
    is checked first.  ValueError for views at a single position (no
    parallax to calibrate from) or for a light field without non-zero frequencies.
    """
    views, coords, _ = checked_inputs(views, view_coords, [0.0])
    S, T, H, W, C = views.shape
    K = params.n_layers
    pos = coords - coords.mean(axis=0)
    check_block_bytes(views.shape, K, params, gram_of(pos, S, T), calibrates=True)
    check_memory(S, T, H, W, K, C, params)
    extent = float(np.ptp(pos, axis=0).max())
    if extent <= 1e-9:
        raise ValueError("fdl: the calibration needs views at two or more positions; pass layers= or disparity_range=")
    scale = 2.0 / extent  # positions of range 2 (CalibrateFDL_UVD_cpu.m:357)
    data = _calibration_data(views, pos * scale, params, settings)
    D, iterations, converged, residuals = _descend(data, K, settings)
    return Calibration(np.sort(D * scale), iterations, converged, residuals)  # u D_cal = (u scale) D_cal: D = scale D_cal


def _calibration_regulariser(K: int, lam: float, n_views: int) -> np.ndarray:
    """R of Eq. 5 (CalibrateFDL_UVD_cpu.m:149-162): ``lam N K / 4 L^T L``, float32 ``(K, K)``.

    L is the (K + 2) x K second-order difference [1 0 ...; 1 -2 1; ...; ... 0 1]
    for K > 2, [[-2, 1], [1, -2]] for K = 2 and 1 for K = 1.
    """
    if K > 2:
        L = np.zeros((K + 2, K))
        rows = np.arange(K)
        L[rows + 1, rows] = -2.0
        L[rows[1:] + 1, rows[1:] - 1] = 1.0
        L[rows[:-1] + 1, rows[:-1] + 1] = 1.0
        L[0, 0] = L[K + 1, K - 1] = 1.0
    elif K == 2:
        L = np.array([[-2.0, 1.0], [1.0, -2.0]])
    else:
        L = np.ones((1, 1))
    return (lam * K * n_views / 4 * (L.T @ L)).astype(np.float32)


def _calibration_data(views: np.ndarray, pos: np.ndarray, params: FDLParams, settings: CalibrationSettings) -> _CalibrationData:
    """The luma spectra of the views (``fftImgs.m``: padded, windowed, mean kept) and the frequency sets."""
    S, T, H, W, C = views.shape
    N, K = S * T, params.n_layers
    frame = Frame.padded(H, W, params.pad)
    linear = replace(params, color_space="linear")  # the luma below is already in color_space
    spec = view_spectra(_luma(views.reshape(N, H, W, C), params.color_space), frame, np.zeros(1, np.float32), linear)
    rows, cols = np.meshgrid(np.arange(frame.Hp), np.arange(frame.Wr), indexing="ij")
    usable = (cols > 0) | ((rows >= 1) & (rows <= frame.Hp // 2))  # one of each conjugate pair, no DC
    fy = sfft.fftfreq(frame.Hp)[rows[usable]]
    fx = sfft.rfftfreq(frame.Wp)[cols[usable]]
    if fy.size == 0:
        raise ValueError("fdl: the calibration needs an image with non-zero frequencies; pass layers= or disparity_range=")
    grid = None
    real_gram = False
    if separable(pos, S, T):
        u, t = pos.reshape(S, T, 2)[:, 0, 0], pos.reshape(S, T, 2)[0, :, 1]
        grid = (u, t)
        real_gram = bool(np.allclose(np.sort(u), -np.sort(u)[::-1]) and np.allclose(np.sort(t), -np.sort(t)[::-1]))
    per_frequency = calibration_bytes_per_frequency(S, T, K, grid is not None)
    return _CalibrationData(
        spectra=spec.reshape(frame.Hp * frame.Wr, N),
        index=np.flatnonzero(usable),
        fy=fy,
        fx=fx,
        low=np.flatnonzero(fy**2 + fx**2 < settings.low_freq_threshold),
        pos=pos,
        grid=grid,
        real_gram=real_gram,
        reg=_calibration_regulariser(K, settings.lam, N),
        chunk=max(1, params.max_block_bytes // per_frequency),
        workers=params.workers,
    )


def _luma(views: np.ndarray, color_space: str) -> np.ndarray:
    """``(N, H, W, 1)`` float32 luma of ``(N, H, W, C)`` views in `color_space` (C = 3), or the views (C = 1).

    sRGB-encoded a few views at a time (no encoded copy of the light field).
    ValueError for other channel counts, as the toolbox (CalibrateFDL_UVD_cpu.m:124).
    """
    N, H, W, C = views.shape
    if C not in (1, 3):
        raise ValueError(f"fdl: the calibration works on 1 or 3 channels (luma), got {C}")
    weights = np.asarray(_LUMA if C == 3 else (1.0,), np.float32)
    out = np.empty((N, H, W, 1), np.float32)
    step = max(1, 2**24 // max(1, H * W * C))
    for a in range(0, N, step):
        part = views[a : a + step]
        if color_space == "srgb":
            part = srgb_encode(part)
        out[a : a + step, ..., 0] = part @ weights
    return out


def _descend(data: _CalibrationData, K: int, settings: CalibrationSettings) -> tuple[np.ndarray, int, bool, np.ndarray]:
    """The loop of CalibrateFDL_UVD_cpu.m:234-381 for D alone: (D, iterations, converged, residuals).

    Normalised gradient steps with momentum (lines 280, 343-345), D sorted
    after each (line 363), the stopping criterion on the residual of a fixed
    random evaluation batch smoothed over `smooth` iterations (lines
    293-311), then the mean of `average` more iterates (lines 313-325, 369-377).
    """
    s = settings
    M = data.index.size
    F = min(s.batch, M)
    eval_ids = np.random.default_rng(s.seed).choice(M, F, replace=False)
    rng = np.random.default_rng(s.seed)  # the toolbox seeds again before its loop (line 233)
    dc = data.spectra[0]
    eps = 1e-13 * 4 * np.pi * 2 * K * F * float(np.sum(np.abs(dc.astype(np.complex128)) ** 2))  # EpsgradD, line 210
    D = np.linspace(s.init[0], s.init[1], K)
    if not np.any(data.spectra[data.index]):  # black views: every gradient is 0 and D never moves
        return D, s.max_iterations + s.average, False, np.zeros(s.max_iterations)
    grad = np.zeros(K)
    total = np.zeros(K)
    residuals: list[float] = []
    last, converged, averaging, iteration = s.max_iterations, False, False, 1
    while True:
        if iteration <= s.low_freq_iterations and data.low.size:
            ids = data.low[rng.choice(data.low.size, min(F, data.low.size), replace=False)]
        else:
            ids = rng.choice(M, F, replace=False)
        grad = _calibration_fit(data, D, ids, gradient=True)[1] + s.momentum * grad
        if not averaging:
            residuals.append(_calibration_fit(data, D, eval_ids, gradient=False)[0])
            n, m = len(residuals), s.smooth
            if n > 2 * m - 1:
                recent, before = np.mean(residuals[n - m :]), np.mean(residuals[n - 2 * m : n - m])
                if abs(recent - before) < recent * s.stop_threshold:
                    last, converged, averaging = iteration + s.average, True, True
        if iteration == last:
            if averaging:
                return total / s.average, iteration, converged, np.asarray(residuals)
            last, averaging = iteration + s.average, True  # no convergence: average the next iterates
        norm = float(np.sqrt(np.sum(grad**2)))
        if norm > 0:  # exactly 0: nothing to fit, D stays (the toolbox's step would be 0 / EpsgradD)
            D = D - s.step / (eps + norm) * grad
        D = np.sort(D)
        if averaging:
            total += D
        iteration += 1


def _calibration_fit(data: _CalibrationData, D: np.ndarray, ids: np.ndarray, gradient: bool) -> tuple[float, np.ndarray | None]:
    """Sum over the frequencies `ids` of |A Z - V|^2 at the solved Z of Eq. 5, and its gradient in D (or None)."""
    if data.grid is not None and data.real_gram and jit.enabled():
        # the compiled fit reads the spectra in place and holds no arrays of the batch's size: no chunks
        return _fit_grid_compiled(data.index[ids], (data.fy[ids], data.fx[ids]), data, D, gradient)
    res, grad = 0.0, np.zeros(D.size)
    for a in range(0, ids.size, data.chunk):
        sel = ids[a : a + data.chunk]
        V = data.spectra[data.index[sel]]  # (F, N)
        fy, fx = data.fy[sel], data.fx[sel]
        if data.grid is not None:
            r2, g = _fit_grid(V, fy, fx, data.grid, D, data.reg, data.real_gram, gradient)
        else:
            r2, g = _fit_general(V, fy, fx, data.pos, D, data.reg, gradient)
        res += r2
        if gradient:
            grad += g
    return res, grad if gradient else None


def _fit_grid_compiled(rows, freqs, data: _CalibrationData, D, gradient: bool):
    """:func:`_fit_grid` for a symmetric grid by the compiled :func:`.calibration_kernel.fit_grid_real`
    on the spectra ``data.spectra[rows]``, read in place (the same float32 arithmetic per frequency, summed
    in another order); frequencies whose Gram does not factorise in float32 are solved by :func:`_fit_grid`
    (its LU fallback), as the reference would."""
    fy, fx = freqs
    res, grad, failed = fit_grid_real(data.spectra, freqs, data.grid, D, data.reg, gradient, data.workers, rows=rows)
    if failed.size:
        r2, g = _fit_grid(data.spectra[rows[failed]], fy[failed], fx[failed], data.grid, D, data.reg, True, gradient)
        res += r2
        if gradient:
            grad = grad + g
    return res, grad


def _cis(phase: np.ndarray) -> np.ndarray:
    """exp(i phase) as complex64 from float32 cos and sin (the toolbox computes in single precision)."""
    p = phase.astype(np.float32)
    out = np.empty(p.shape, np.complex64)
    out.real = np.cos(p)
    out.imag = np.sin(p)
    return out


def _axis_gram(E: np.ndarray, real: bool) -> np.ndarray:
    """``E^H E`` of ``(F, S, K)`` E: ``(F, K, K)``; its real part alone, by one real product of [Re E; Im E], when `real`."""
    if real:
        R = np.concatenate([E.real, E.imag], axis=1)
        return np.ascontiguousarray(R.transpose(0, 2, 1)) @ R
    return np.ascontiguousarray(E.conj().transpose(0, 2, 1)) @ E


def _solve_ridge(G: np.ndarray, b: np.ndarray, real: bool) -> np.ndarray:
    """Z = G^-1 b for ``(F, K, K)`` G and ``(F, K)`` b; for a real G, one real solve of [Re b, Im b]."""
    if real:  # G = A^H A + R is symmetric positive definite: batched Cholesky (lfbench.ops.linalg)
        x = solve_spd(G, np.stack([b.real, b.imag], -1))
        return (x[..., 0] + 1j * x[..., 1]).astype(np.complex64)
    return np.linalg.solve(G, b[..., None])[..., 0]


def _fit_grid(V, fy, fx, grid, D, reg, real_gram: bool, gradient: bool):
    """:func:`_calibration_fit` on a rectangular grid, where A = Ey (x) Ex is separable.

    A[v=(i, j), k] = Ey[i, k] Ex[j, k] with Ey = exp(2 pi i wy u_i D_k), so
    A^H A = (Ey^H Ey) * (Ex^H Ex), A^H V = sum_i conj(Ey) (V conj(Ex)), A Z = (Ey Z) Ex^T
    and the gradient's sum over views splits the same way.
    """
    u, t = grid
    F = V.shape[0]
    V = V.reshape(F, u.size, t.size)
    Ey = _cis((2 * np.pi) * fy[:, None, None] * u[None, :, None] * D)  # (F, S, K)
    Ex = _cis((2 * np.pi) * fx[:, None, None] * t[None, :, None] * D)  # (F, T, K)
    Eyc, Exc = Ey.conj(), Ex.conj()
    G = _axis_gram(Ey, real_gram) * _axis_gram(Ex, real_gram)
    G += reg
    b = np.einsum("fsk,fsk->fk", Eyc, V @ Exc)  # A^H V
    Z = _solve_ridge(G, b, real_gram)
    r = (Ey * Z[:, None, :]) @ Ex.transpose(0, 2, 1) - V  # A Z - V: (F, S, T)
    res = float(np.sum(np.abs(r).astype(np.float64) ** 2))
    if not gradient:
        return res, None
    Q = r @ Exc  # sum_j r_ij conj(Ex_jk)
    P = (r * t.astype(np.float32)) @ Exc  # sum_j t_j r_ij conj(Ex_jk)
    inner = (fy.astype(np.float32)[:, None] * np.einsum("s,fsk,fsk->fk", u.astype(np.float32), Eyc, Q)
             + fx.astype(np.float32)[:, None] * np.einsum("fsk,fsk->fk", Eyc, P))
    return res, 4 * np.pi * np.imag(Z.conj() * inner).sum(axis=0, dtype=np.float64)


def _fit_general(V, fy, fx, pos, D, reg, gradient: bool):
    """:func:`_calibration_fit` for any view positions: A of Eq. 2 in full, ``(F, N, K)``."""
    p = fy[:, None] * pos[None, :, 0] + fx[:, None] * pos[None, :, 1]  # wy u_v + wx t_v: (F, N)
    A = _cis((2 * np.pi) * p[:, :, None] * D)
    AH = np.ascontiguousarray(A.conj().transpose(0, 2, 1))
    G = AH @ A
    G += reg
    Z = _solve_ridge(G, (AH @ V[:, :, None])[..., 0], False)
    AZ = A * Z[:, None, :]  # (F, N, K)
    r = AZ.sum(axis=-1) - V
    res = float(np.sum(np.abs(r).astype(np.float64) ** 2))
    if not gradient:
        return res, None
    # Im(r conj(A Z)) = Im(r) Re(A Z) - Re(r) Im(A Z)
    g = (np.einsum("fv,fvk->k", (p * r.imag).astype(np.float32), AZ.real, optimize=True)
         - np.einsum("fv,fvk->k", (p * r.real).astype(np.float32), AZ.imag, optimize=True))
    return res, 4 * np.pi * g.astype(np.float64)
