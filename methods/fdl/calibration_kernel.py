"""The compiled fit of the toolbox's calibration (Eq. 5 of :mod:`.calibration`) on a grid symmetric about its centre.

One fit of ``CalibrateFDL_UVD_cpu.m``'s loop (lines 234-381) solves, for every
frequency w of a batch, the ridge problem of Eq. 5 and differentiates it:

    Z = (A^H A + R)^-1 A^H V,   r = A Z - V,   dJ/dD_k = 4 pi Im(conj(Z_k) sum_v p_v conj(A_vk) r_v)

with A = Ey (x) Ex separable on a grid (``Ey[i, k] = exp(2 pi i wy u_i D_k)``,
``Ex[j, k] = exp(2 pi i wx t_j D_k)``) and A^H A real when the grid is
symmetric about its centre (every grid lfbench renders).  The numpy
reference, :func:`.calibration._fit_grid` (``LFBENCH_JIT=0``), batches
these over the frequencies with ``(F, K, K)`` temporaries and one batched
Cholesky (:func:`lfbench.ops.linalg.solve_spd`); :func:`fit_grid_real`
runs the same float32 arithmetic (the toolbox computes in single precision)
in blocks of :data:`LANES` frequencies, each array of a block laid out with
the frequency last so that every step of the block - the phases, the Grams
``Re(Ey^H Ey) * Re(Ex^H Ex) + R``, one Cholesky factorisation per frequency
of the block, both substitutions, the residual and the gradient's sums -
is one contiguous loop over the block's frequencies (SIMD), with no
temporary larger than a block; the spectra are read in place from the
calibration's half spectra.  On positions exactly symmetric about 0 the
phases of half the rows (and columns) are computed, the others being their
conjugates, and the Gram's sums run over that half, each term counted twice
(:func:`gram_rows`).  A frequency whose pivot is not positive and finite is
handed back (``failed``) for the reference to solve.
"""

from __future__ import annotations

import numpy as np

from lfbench.ops import jit

__all__ = ["LANES", "fit_grid_real", "gram_rows"]

#: Frequencies per block of the compiled fit (the SIMD lanes of each step).
LANES = 64


def fit_grid_real(V: np.ndarray, freqs: tuple, grid: tuple, D: np.ndarray, reg: np.ndarray, gradient: bool,
                  workers: int = 1, rows: np.ndarray | None = None) -> tuple[float, np.ndarray | None, np.ndarray]:
    """Eq. 5's residual and gradient over complex64 spectra by :func:`_fit_kernel`.

    The spectra of frequency f are ``V[rows[f]]`` (``(M, S T)`` V; `rows` None: ``V`` is ``(F, S T)``, a
    row per frequency), read by the kernel in place.  ``freqs = (fy, fx)`` (cycles/pixel, ``(F,)``),
    ``grid = (u, t)`` (the normalised view rows and columns).  Returns ``(residual, gradient or None,
    failed)``: `failed` the indices (into the F frequencies) of those left to the reference (their terms
    are not in the sums).  The frequencies are split in `workers` parts run on
    :func:`lfbench.ops.jit.map_threads` (the kernel releases the GIL); the parts' sums are added in float64.
    """
    fy, fx = freqs
    u, t = grid
    F = np.size(fy)
    rows = np.arange(F, dtype=np.int64) if rows is None else np.asarray(rows, np.int64)
    V = V.reshape(V.shape[0], np.size(u) * np.size(t))
    K = D.size
    bounds = np.linspace(0, F, max(1, min(workers, F // LANES)) + 1).round().astype(np.int64)
    sums = np.zeros((len(bounds) - 1, K + 1))
    failed = np.zeros(F, np.bool_)
    u, t = np.asarray(u, np.float64), np.asarray(t, np.float64)
    axes = (u, t, np.asarray(fy, np.float64), np.asarray(fx, np.float64))
    halves = (gram_rows(u), gram_rows(t))

    def part(p: int) -> None:
        _fit_kernel((V, rows, u.size, t.size), axes, (np.asarray(D, np.float64), np.asarray(reg, np.float32), halves),
                    int(bounds[p]), int(bounds[p + 1]), gradient, (sums[p], failed))

    jit.map_threads(part, list(range(len(bounds) - 1)))  # a kept pool: a fit lasts milliseconds
    total = sums.sum(axis=0)
    return float(total[0]), (total[1:] if gradient else None), np.flatnonzero(failed)


def gram_rows(pos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The view rows (or columns) whose phases :func:`_axis_phases` computes and their weights in :func:`_gram`:
    ``(rows int64, weights float32)``.

    Positions exactly symmetric about 0 (``pos[n - 1 - i] == -pos[i]``, every grid lfbench renders, as
    :func:`.calibration.calibrate_layers` normalises it) give mirrored phases, ``E[n - 1 - i] = conj(E[i])``:
    the first half of the rows (the centre one included) is computed and mirrored, and in
    ``Re(E^H E) = sum_i Re(E_ik) Re(E_il) + Im(E_ik) Im(E_il)`` a row and its mirror give the same term, so the
    first half counts twice (the centre once).  Other positions: every row, weight 1.
    """
    n = pos.size
    if n > 1 and np.array_equal(pos[::-1], -pos):
        rows = np.arange((n + 1) // 2, dtype=np.int64)
        weights = np.where(rows == n - 1 - rows, 1.0, 2.0).astype(np.float32)
        return rows, weights
    return np.arange(n, dtype=np.int64), np.ones(n, np.float32)


@jit.compiled(fastmath={"reassoc", "contract", "nsz", "arcp"})
def _fit_kernel(spectra, axes, model, f0, f1, gradient, outs):
    """The fits of frequencies f0..f1-1, :data:`LANES` at a time: ``outs = (sums, failed)`` with
    ``sums[0] += sum |r|^2`` and ``sums[1 + k] += dJ/dD_k`` (float64), ``failed[f]`` for a Gram that
    does not factorise (:func:`_cholesky`); ``spectra = (V, rows, S, T)``: frequency f's spectra are
    ``V[rows[f]]``, view (i, j) at column i T + j."""
    u, t, fy, fx = axes
    D, reg, halves = model
    sums, failed = outs
    S, T = spectra[2], spectra[3]
    K = D.size
    B = LANES
    E = np.empty((4, max(S, T), K, B), np.float32)  # Re/Im of Ey (0, 1) and of Ex (2, 3)
    L = np.empty((K, K, B), np.float32)
    Z = np.empty((2, K, B), np.float32)
    ok = np.empty(B, np.bool_)
    for a in range(f0, f1, B):
        nb = min(B, f1 - a)
        _phases(E, (u, t, fy, fx), (D, halves), a, nb)
        _gram(E, reg, L, halves, nb)
        _cholesky(L, ok, nb)
        _project(E, spectra, Z, a, nb)
        _substitute(L, Z, nb)
        _residual(E, spectra, Z, (t, fy, fx, u), (a, nb), ok, gradient, sums)
        for f in range(nb):
            if not ok[f]:
                failed[a + f] = True


@jit.compiled(fastmath={"reassoc", "contract", "nsz", "arcp"})
def _phases(E, axes, model, a, nb):
    """Ey = exp(2 pi i wy u_i D_k), Ex = exp(2 pi i wx t_j D_k): the phase in float64 rounded to float32
    (the reference's ``_cis``), its cosine and sine by :func:`_sincos` rounded to float32;
    ``model = (D, halves)`` with ``halves`` the rows of :func:`gram_rows` for u and t."""
    u, t, fy, fx = axes
    D, halves = model
    _axis_phases(E, 0, (u, fy, halves[0][0]), D, (a, nb))
    _axis_phases(E, 2, (t, fx, halves[1][0]), D, (a, nb))


@jit.compiled(fastmath={"reassoc", "contract", "nsz", "arcp"})
def _axis_phases(E, at, axis, D, block):
    """One axis of :func:`_phases`: ``E[at]`` (cosine) and ``E[at + 1]`` (sine) of 2 pi w_f p_i D_k for the
    view positions ``p`` and the block's frequencies ``w[a .. a + nb - 1]`` (``axis = (p, w, rows)``): the
    positions ``rows`` computed, and where these are fewer than the positions (:func:`gram_rows`: symmetric
    ones) their mirrors ``n - 1 - i`` as the conjugates."""
    pos, w, rows = axis
    a, nb = block
    n = pos.size
    for i in rows:
        m = n - 1 - i
        mirror = rows.size < n and m != i
        for k in range(D.size):
            for f in range(nb):
                c, s = _sincos(np.float64(np.float32(((2 * np.pi) * w[a + f]) * pos[i] * D[k])))
                E[at, i, k, f] = c
                E[at + 1, i, k, f] = s
            if mirror:
                for f in range(nb):
                    E[at, m, k, f] = E[at, i, k, f]
                    E[at + 1, m, k, f] = -E[at + 1, i, k, f]


@jit.compiled
def _sincos(x):
    """(cos x, sin x) in float64 for a float32-exact |x| < 1e6, without branches (so that the lane loops of
    :func:`_phases` vectorise): x = n pi/2 + r with |r| <= pi/4 (pi/2 in two parts: r exact to 1e-16 |n|),
    Taylor polynomials of degree 13 and 14 (error below 1e-13, far under float32's 6e-8 to which the
    result is rounded), the quadrant n mod 4 swapping and negating them."""
    n = np.floor(x * 0.6366197723675814 + 0.5)
    r = (x - n * 1.5707963267341256) - n * 6.077100506506192e-11
    r2 = r * r
    s = r + r * r2 * (-1.0 / 6 + r2 * (1.0 / 120 + r2 * (-1.0 / 5040 + r2 * (1.0 / 362880 + r2 * (
        -1.0 / 39916800 + r2 * (1.0 / 6227020800))))))
    c = 1.0 + r2 * (-0.5 + r2 * (1.0 / 24 + r2 * (-1.0 / 720 + r2 * (1.0 / 40320 + r2 * (
        -1.0 / 3628800 + r2 * (1.0 / 479001600 - r2 / 87178291200))))))
    q = np.int64(n) & 3
    swap = (q & 1) == 1
    co = s if swap else c
    si = c if swap else s
    co = -co if (q == 1 or q == 2) else co
    si = -si if q >= 2 else si
    return co, si


@jit.compiled(fastmath={"reassoc", "contract", "nsz", "arcp"})
def _gram(E, reg, L, halves, nb):
    """Lower triangle of ``Re(Ey^H Ey) * Re(Ex^H Ex) + R`` (A^H A + R of Eq. 5 for a symmetric grid) into L,
    each axis summed over the rows of :func:`gram_rows` with their weights (``halves = ((rows, weights) of u,
    (rows, weights) of t)``)."""
    (ry, wy), (rx, wx) = halves
    K = reg.shape[0]
    gy = np.empty(L.shape[2], np.float32)
    for k in range(K):
        for l in range(k + 1):
            for f in range(nb):
                gy[f] = 0.0
                L[k, l, f] = 0.0
            for q in range(ry.size):
                i, c = ry[q], wy[q]
                for f in range(nb):
                    gy[f] += c * (E[0, i, k, f] * E[0, i, l, f] + E[1, i, k, f] * E[1, i, l, f])
            for q in range(rx.size):
                j, c = rx[q], wx[q]
                for f in range(nb):
                    L[k, l, f] += c * (E[2, j, k, f] * E[2, j, l, f] + E[3, j, k, f] * E[3, j, l, f])
            for f in range(nb):
                L[k, l, f] = gy[f] * L[k, l, f] + reg[k, l]


@jit.compiled(fastmath={"reassoc", "contract", "nsz", "arcp"})
def _cholesky(L, ok, nb):
    """In place, per frequency: G = L L^T (lower triangle), the diagonal stored as its reciprocals (so that
    this and :func:`_substitute` multiply rather than divide).  ``ok[f]`` is False where a pivot is not
    positive and finite; that frequency's pivot is taken as 1 (its terms are discarded)."""
    K = L.shape[0]
    for f in range(nb):
        ok[f] = True
    for j in range(K):
        for q in range(j):
            for f in range(nb):
                L[j, j, f] -= L[j, q, f] * L[j, q, f]
        for f in range(nb):
            d = L[j, j, f]
            if not (d > 0.0) or not np.isfinite(d):
                ok[f] = False
                d = 1.0
            L[j, j, f] = 1.0 / np.sqrt(d)
        for i in range(j + 1, K):
            for q in range(j):
                for f in range(nb):
                    L[i, j, f] -= L[i, q, f] * L[j, q, f]
            for f in range(nb):
                L[i, j, f] *= L[j, j, f]


@jit.compiled(fastmath={"reassoc", "contract", "nsz", "arcp"})
def _project(E, spectra, Z, a, nb):
    """``A^H V = sum_i conj(Ey_ik) sum_j V_ij conj(Ex_jk)`` into Z (real part Z[0], imaginary Z[1]).

    Row by row of views: the row's spectra copied to contiguous lanes once, then ``W_ik = sum_j V_ij
    conj(Ex_jk)`` for every layer (the same sums in the same order as layer by layer)."""
    V, rows, S, T = spectra
    K = Z.shape[1]
    B = Z.shape[2]
    w = np.empty((2, K, B), np.float32)
    v = np.empty((2, T, B), np.float32)
    for k in range(K):
        for f in range(nb):
            Z[0, k, f] = 0.0
            Z[1, k, f] = 0.0
    for i in range(S):
        for j in range(T):
            for f in range(nb):
                z = V[rows[a + f], i * T + j]
                v[0, j, f] = z.real
                v[1, j, f] = z.imag
        for k in range(K):
            for f in range(nb):
                w[0, k, f] = 0.0
                w[1, k, f] = 0.0
            for j in range(T):
                for f in range(nb):
                    vr, vi = v[0, j, f], v[1, j, f]
                    er, ei = E[2, j, k, f], E[3, j, k, f]
                    w[0, k, f] += vr * er + vi * ei
                    w[1, k, f] += vi * er - vr * ei
            for f in range(nb):
                er, ei = E[0, i, k, f], E[1, i, k, f]
                Z[0, k, f] += er * w[0, k, f] + ei * w[1, k, f]
                Z[1, k, f] += er * w[1, k, f] - ei * w[0, k, f]


@jit.compiled(fastmath={"reassoc", "contract", "nsz", "arcp"})
def _substitute(L, Z, nb):
    """In place: Z = (L L^T)^-1 Z for both parts (forward, then backward substitution; L's diagonal holds
    the reciprocals, :func:`_cholesky`)."""
    K = L.shape[0]
    for p in range(2):
        for k in range(K):
            for q in range(k):
                for f in range(nb):
                    Z[p, k, f] -= L[k, q, f] * Z[p, q, f]
            for f in range(nb):
                Z[p, k, f] *= L[k, k, f]
        for k in range(K - 1, -1, -1):
            for q in range(k + 1, K):
                for f in range(nb):
                    Z[p, k, f] -= L[q, k, f] * Z[p, q, f]
            for f in range(nb):
                Z[p, k, f] *= L[k, k, f]


@jit.compiled(fastmath={"reassoc", "contract", "nsz", "arcp"})
def _residual(E, spectra, Z, axes, block, ok, gradient, sums):
    """``sums[0] += |A Z - V|^2`` and, with `gradient`, ``sums[1 + k] += 4 pi Im(conj(Z_k) inner_k)``,
    ``inner_k = wy sum_i u_i conj(Ey_ik) Q_ik + wx sum_i conj(Ey_ik) P_ik`` with
    ``Q_ik = sum_j r_ij conj(Ex_jk)`` and ``P_ik = sum_j t_j r_ij conj(Ex_jk)``; frequencies not `ok` skipped;
    ``block = (a, nb)``: the frequencies a..a+nb-1."""
    V, rows, S, T = spectra
    t, fy, fx, u = axes
    a, nb = block  # the block's first frequency and its size
    K = Z.shape[1]
    B = Z.shape[2]
    y = np.empty((2, K, B), np.float32)
    r = np.empty((2, T, B), np.float32)
    inner = np.zeros((2, K, B), np.float32)
    acc = np.zeros(B)
    for i in range(S):
        for k in range(K):  # Y_ik = Ey_ik Z_k
            for f in range(nb):
                er, ei = E[0, i, k, f], E[1, i, k, f]
                y[0, k, f] = er * Z[0, k, f] - ei * Z[1, k, f]
                y[1, k, f] = er * Z[1, k, f] + ei * Z[0, k, f]
        for j in range(T):  # r_ij = sum_k Y_ik Ex_jk - V_ij
            for f in range(nb):
                z = V[rows[a + f], i * T + j]
                r[0, j, f] = -z.real
                r[1, j, f] = -z.imag
            for k in range(K):
                for f in range(nb):
                    er, ei = E[2, j, k, f], E[3, j, k, f]
                    r[0, j, f] += y[0, k, f] * er - y[1, k, f] * ei
                    r[1, j, f] += y[0, k, f] * ei + y[1, k, f] * er
            for f in range(nb):
                acc[f] += np.float64(r[0, j, f]) ** 2 + np.float64(r[1, j, f]) ** 2
        if gradient:
            _gradient_row(E, r, (i, u[i], t, fy, fx), a, nb, inner)
    for f in range(nb):
        if ok[f]:
            sums[0] += acc[f]
    if gradient:
        for k in range(K):
            g = 0.0
            for f in range(nb):
                if ok[f]:
                    g += np.float64(Z[0, k, f] * inner[1, k, f] - Z[1, k, f] * inner[0, k, f])
            sums[1 + k] += 4 * np.pi * g


@jit.compiled(fastmath={"reassoc", "contract", "nsz", "arcp"})
def _gradient_row(E, r, row, a, nb, inner):
    """Row i's share of ``inner_k`` (:func:`_residual`): ``conj(Ey_ik) (wy u_i Q_ik + wx P_ik)``."""
    i, ui, t, fy, fx = row
    T = r.shape[1]
    K, B = inner.shape[1], inner.shape[2]
    q = np.empty((4, B), np.float32)  # Re Q, Im Q, Re P, Im P
    for k in range(K):
        for f in range(nb):
            q[0, f] = q[1, f] = q[2, f] = q[3, f] = 0.0
        for j in range(T):
            tj = np.float32(t[j])
            for f in range(nb):
                er, ei = E[2, j, k, f], E[3, j, k, f]
                cr = r[0, j, f] * er + r[1, j, f] * ei  # r_ij conj(Ex_jk)
                ci = r[1, j, f] * er - r[0, j, f] * ei
                q[0, f] += cr
                q[1, f] += ci
                q[2, f] += tj * cr
                q[3, f] += tj * ci
        for f in range(nb):
            wy = np.float32(fy[a + f]) * np.float32(ui)
            wx = np.float32(fx[a + f])
            wr = wy * q[0, f] + wx * q[2, f]
            wi = wy * q[1, f] + wx * q[3, f]
            er, ei = E[0, i, k, f], E[1, i, k, f]
            inner[0, k, f] += er * wr + ei * wi  # conj(Ey_ik) (wr + i wi)
            inner[1, k, f] += er * wi - ei * wr
