"""The per-frequency solve of FDL's construction (``FDL_Construction/ComputeFDL_cpu.m``): Eq. 2-3.

For every frequency w of the rfft2 half spectrum (the layers are the transforms
of real images, so the other half is the conjugate mirror)

    (A^H A + Gamma) L = A^H V,   A[v, k] = exp(2 pi i d_k (wy u_v + wx t_v))            (2)
    Gamma = diag(lam1' + lam2' (d'_k - d'_0)^4 |w|^4)                                    (3)

(:func:`regulariser`).  The matrices shared by every frequency are built once
(:func:`layer_system`); blocks of rows are solved on ``workers`` threads
(:func:`solve_layers`): batched numpy for a complex Gram, and for the real Gram of
views symmetric about their mean (every rectangular grid lfbench renders) the
compiled per-frequency Cholesky beside its batched numpy reference
:func:`solve_rows_real` (``LFBENCH_JIT=0``): :func:`_paired_rows_kernel`, A^H V
over pairs of opposite views (:func:`view_pairs`) and :data:`SOLVE_LANES` columns of a row
at a time, else :func:`_real_rows_kernel`.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial

import numpy as np
import scipy.fft as sfft

from lfbench.ops import jit

from .memory import TABLE_CHUNK, solve_block_rows
from .params import FDLParams
from .spectra import Frame, separable
from .threads import on_workers

__all__ = ["regulariser", "gram_of", "LayerSystem", "layer_system", "symmetric_about_zero", "view_pairs", "solve_rows_real",
           "lane_tables", "solve_rows_real_compiled", "solve_rows_complex", "solve_layers"]


def regulariser(fy, fx, d, lambdas, n_views) -> np.ndarray:
    """Diagonal of Gamma (Eq. 3) on the (fy, fx) grid: ``(len(fy), len(fx), K)`` float64.

    As ComputeFDL_cpu.m: disparities scaled to a range of 2 (skipped for a
    single value), ``d' = 2 d / (max d - min d)``, ``d'_0 = mean d'``,
    ``lam1' = 0.005 lam1 N K``, ``lam2' = 50 lam2 N K`` (N views, K layers: the
    scaling keeps lambdas comparable across N and K), |w|^4 = wx^4 + wy^4 + 2 wx^2 wy^2
    in cycles/pixel.
    """
    d = np.asarray(d, dtype=np.float64)
    K = d.size
    span = d.max() - d.min()
    dn = d * 2 / span if span > 0 else d
    dd4 = (dn - dn.mean()) ** 4
    lam1 = lambdas[0] * n_views * K * 0.005
    lam2 = lambdas[1] * 50 * n_views * K
    w4 = (np.asarray(fy)[:, None] ** 2 + np.asarray(fx)[None, :] ** 2) ** 2
    return lam1 + lam2 * w4[:, :, None] * dd4


def _phase_table(f: np.ndarray, d: np.ndarray, p: np.ndarray) -> np.ndarray:
    """``exp(-2 pi i f d_k p_v)``: (len f, K, N) complex64, built in chunks of rows (phase in float64)."""
    out = np.empty((f.size, d.size, p.size), dtype=np.complex64)
    step = max(1, TABLE_CHUNK // (d.size * p.size))
    for a in range(0, f.size, step):
        ph = (-2 * np.pi) * f[a : a + step, None, None] * d[None, :, None] * p[None, None, :]
        out[a : a + step].real = np.cos(ph)
        out[a : a + step].imag = np.sin(ph)
        del ph
    return out


def _gram_axis(f: np.ndarray, u: np.ndarray, d: np.ndarray, real: bool = False) -> np.ndarray:
    """``G[f, k, l] = sum_i exp(2 pi i f u_i (d_l - d_k))``: (len f, K, K) complex128, one view row at a time;
    with `real`, its real part alone (float64: the sum of the cosines, the same values as the complex one's)."""
    dd = d[None, :] - d[:, None]
    G = np.zeros((f.size, d.size, d.size), dtype=np.float64 if real else np.complex128)
    for ui in u:
        ph = (2 * np.pi * ui) * f[:, None, None] * dd
        if real:
            G += np.cos(ph)
        else:
            G.real += np.cos(ph)
            G.imag += np.sin(ph)
        del ph
    return G


def symmetric_about_zero(u: np.ndarray) -> bool:
    """The positions `u` are those of -u (within 1e-12 of their scale): then every Gram factor of
    :func:`_gram_axis` is real, its sines cancelling pairwise."""
    u = np.sort(np.asarray(u, dtype=np.float64))
    return bool(np.abs(u + u[::-1]).max() <= 1e-12 * max(1.0, float(np.abs(u).max())))


def gram_of(pos: np.ndarray, S: int, T: int) -> str:
    """The path of the solve for views at `pos` ``(S T, 2)``, counted from their mean (one of :data:`.memory.GRAMS`):
    ``"real"`` for a rectangular grid symmetric about its centre, ``"complex"`` for another rectangular grid,
    ``"general"`` for any other positions."""
    if not separable(pos, S, T):
        return "general"
    u, t = pos.reshape(S, T, 2)[:, 0, 0], pos.reshape(S, T, 2)[0, :, 1]
    return "real" if symmetric_about_zero(u) and symmetric_about_zero(t) else "complex"


@dataclass(frozen=True)
class LayerSystem:
    """What every frequency block of Eq. 2 shares.

    ``conj(A)[y, x, k, v] = EyH[y, k, v] * ExH[x, k, v]``, exact for any view
    positions (the exponent of Eq. 2 is a sum of a wy and a wx term).  On a
    rectangular grid the Gram is separable too, ``A^H A = Gy[y] * Gx[x]``
    elementwise (`gram` "real" or "complex"); otherwise (`gram` "general") each
    block forms it from A^H.
    """

    d: np.ndarray  # (K,) layer disparities
    fy: np.ndarray  # (Hp,) cycles/pixel
    fx: np.ndarray  # (Wr,)
    EyH: np.ndarray  # (Hp, K, N) complex64
    ExH: np.ndarray  # (Wr, K, N) complex64
    Gy: np.ndarray | None  # (Hp, K, K): complex128, or its real part for "real"
    Gx: np.ndarray | None  # (Wr, K, K)
    gram: str  # one of memory.GRAMS
    lambdas: tuple
    n_views: int
    pairs: tuple | None = None  # for "real": the views paired about the origin (view_pairs), or None

    @property
    def n_rows(self) -> int:
        """Rows of the half spectrum to solve: with a real Gram, wy >= 0 only (each paired with -wy)."""
        return self.fy.size // 2 + 1 if self.gram == "real" else self.fy.size

    def gamma(self, a: int, b: int) -> np.ndarray:
        """Diagonal of Gamma (Eq. 3) for rows a..b-1."""
        return regulariser(self.fy[a:b], self.fx, self.d, self.lambdas, self.n_views)


def layer_system(d: np.ndarray, pos: np.ndarray, grid: tuple[int, int], frame: Frame, lambdas) -> LayerSystem:
    """Phase tables of A^H (Eq. 2) and, on a rectangular `grid` of positions `pos`, the Gram factors."""
    fy = sfft.fftfreq(frame.Hp)
    fx = sfft.rfftfreq(frame.Wp)
    N = pos.shape[0]
    EyH = _phase_table(fy, d, pos[:, 0])
    ExH = _phase_table(fx, d, pos[:, 1])
    Gy = Gx = None
    S, T = grid
    gram = gram_of(pos, S, T)
    if gram != "general":
        # G[k, l] = sum_i exp(2 pi i wy u_i (d_l - d_k)) * sum_j exp(2 pi i wx t_j (d_l - d_k)).
        # Views symmetric about the origin make G real (imaginary parts cancel pairwise): then only the
        # cosines are summed, and one real solve with 2C right-hand sides replaces a complex one (4x fewer flops).
        u, t = pos.reshape(S, T, 2)[:, 0, 0], pos.reshape(S, T, 2)[0, :, 1]
        Gy = _gram_axis(fy, u, d, gram == "real")  # (Hp, K, K)
        Gx = _gram_axis(fx, t, d, gram == "real")  # (Wr, K, K)
    pairs = view_pairs(pos) if gram == "real" else None
    return LayerSystem(d, fy, fx, EyH, ExH, Gy, Gx, gram, lambdas, N, pairs)


def solve_rows_real(system: LayerSystem, spec: np.ndarray, out: np.ndarray, a: int, b: int) -> None:
    """Eq. 2 with a real Gram for rows a..b-1 (wy >= 0) and their mirror rows -wy, into `out`.

    G(-wy, wx) = G(wy, wx), so one factorisation serves 4C real right-hand sides:
    the real and imaginary parts of A^H V at both rows.  Batched over the block (no
    per-frequency loop); the arrays alive at each stage are those that
    :func:`.memory.block_bytes_per_frequency` counts for ``"real"``.
    """
    Hp, Wr, _, C = spec.shape
    K = system.d.size
    sl = slice(a, b)
    mirror = (-np.arange(a, b)) % Hp
    G = system.Gy[sl, None] * system.Gx[None]  # (R, Wr, K, K) float64
    G.reshape(b - a, Wr, K * K)[..., :: K + 1] += system.gamma(a, b)  # A^H A + Gamma (Eq. 2-3)
    rhs = np.empty((b - a, Wr, K, 4 * C))
    for j, ys in enumerate((sl, mirror)):
        AH = system.EyH[ys, None] * system.ExH[None]  # (R, Wr, K, N) complex64
        r = AH @ spec[ys]  # A^H V: (R, Wr, K, C)
        del AH
        rhs[..., 2 * j * C : (2 * j + 1) * C] = r.real
        rhs[..., (2 * j + 1) * C : (2 * j + 2) * C] = r.imag
        del r
    x = np.linalg.solve(G, rhs)  # (R, Wr, K, 4C)
    del G, rhs
    o = out[sl]
    o.real, o.imag = x[..., :C], x[..., C : 2 * C]
    o = np.empty((b - a, Wr, K, C), dtype=np.complex64)
    o.real, o.imag = x[..., 2 * C : 3 * C], x[..., 3 * C :]
    out[mirror] = o


@jit.compiled(fastmath={"reassoc", "contract", "nsz"})
def _real_rows_kernel(gram, phases, spec, out, a, b, failed):
    """:func:`solve_rows_real`, one frequency at a time: Eq. 2 with no (R, Wr, K, K) or (R, Wr, K, N) temporaries.

    ``gram = (Gy, Gx, gamma)`` (the Gram factors of :class:`LayerSystem` and the
    diagonal of Gamma for rows a..b-1) and ``phases = (EyH, ExH)`` (its phase
    tables of A^H).  Per (row i, column j): G = Gy[i] * Gx[j] + diag(gamma) (float64), its
    Cholesky factor (G is A^H A + Gamma, symmetric positive definite), and for
    row i and its mirror -i the right-hand sides A^H V (complex, in float32
    as the reference's complex64 product), both solved by the one
    factorisation in float64.  Not :func:`lfbench.ops.linalg.solve_spd`: that
    needs the (R, Wr, K, K) Grams built first, the temporaries this avoids.  A pivot that is not
    positive and finite marks ``failed[i - a, j]`` (the caller solves those
    by LU); their outputs are left unwritten.
    """
    Gy, Gx, gamma = gram
    EyH, ExH = phases
    Hp, Wr, N, C = spec.shape
    K = Gy.shape[1]
    L = np.empty((K, K))
    x = np.empty((4 * C, K))
    U = np.empty((K, K))
    zr = np.empty((C, N), np.float32)
    zi = np.empty((C, N), np.float32)
    er = np.empty(N, np.float32)
    ei = np.empty(N, np.float32)
    for i in range(a, b):
        m = (Hp - i) % Hp
        for j in range(Wr):
            ok = True
            for k in range(K):  # Cholesky, lower triangle of L
                for l in range(k + 1):
                    s = Gy[i, k, l] * Gx[j, k, l]
                    if k == l:
                        s += gamma[i - a, j, k]
                    for q in range(l):
                        s -= L[k, q] * L[l, q]
                    if k == l:
                        if not (s > 0.0) or not np.isfinite(s):
                            ok = False
                            break
                        L[k, k] = np.sqrt(s)
                    else:
                        L[k, l] = s / L[l, l]
                if not ok:
                    break
            if not ok:
                failed[i - a, j] = True
                continue
            for slot in range(2):  # A^H V at row i (slot 0) and at its mirror (slot 1): conj(A) = EyH * ExH
                ys = i if slot == 0 else m
                for v in range(N):  # V split into float32 rows along v (contiguous: the sums below vectorise)
                    for c in range(C):
                        z = spec[ys, j, v, c]
                        zr[c, v] = z.real
                        zi[c, v] = z.imag
                for k in range(K):
                    for v in range(N):
                        e1 = EyH[ys, k, v]
                        e2 = ExH[j, k, v]
                        er[v] = e1.real * e2.real - e1.imag * e2.imag
                        ei[v] = e1.real * e2.imag + e1.imag * e2.real
                    for c in range(C):
                        re = np.float32(0.0)
                        im = np.float32(0.0)
                        for v in range(N):
                            re += er[v] * zr[c, v] - ei[v] * zi[c, v]
                            im += er[v] * zi[c, v] + ei[v] * zr[c, v]
                        x[2 * slot * C + c, k] = re
                        x[(2 * slot + 1) * C + c, k] = im
            for k in range(K):  # U = L^T, rows contiguous for the backward substitution
                for q in range(k, K):
                    U[k, q] = L[q, k]
            for r in range(4 * C):  # L y = x, then L^T z = y, in place (x[r] contiguous)
                for k in range(K):
                    s = x[r, k]
                    for q in range(k):
                        s -= L[k, q] * x[r, q]
                    x[r, k] = s / L[k, k]
                for k in range(K - 1, -1, -1):
                    s = x[r, k]
                    for q in range(k + 1, K):
                        s -= U[k, q] * x[r, q]
                    x[r, k] = s / U[k, k]
            for k in range(K):
                for c in range(C):
                    out[i, j, k, c] = complex(x[c, k], x[C + c, k])
            if m != i:
                for k in range(K):
                    for c in range(C):
                        out[m, j, k, c] = complex(x[2 * C + c, k], x[3 * C + c, k])


def view_pairs(pos: np.ndarray) -> tuple | None:
    """The views paired about the origin for :func:`_paired_rows_kernel`, or None where they do not pair.

    ``(half, opp, flip, centre)`` (int64): opp[v] is the view at -pos[v], flip[v] the view at
    (-u_v, t_v), half the views v < opp[v] (one of each pair) and centre the view at the origin
    (or -1).  None unless opp and flip are involutions of the views (within 1e-9 of the
    positions' scale) with at most one view on the origin.
    """
    tol = 1e-9 * max(1.0, float(np.abs(pos).max()))
    maps = []
    for target in (-pos, pos * np.array([-1.0, 1.0])):
        dist = np.abs(target[:, None, :] - pos[None, :, :]).max(axis=2)
        idx = dist.argmin(axis=1)
        if dist[np.arange(pos.shape[0]), idx].max() > tol or not np.array_equal(idx[idx], np.arange(pos.shape[0])):
            return None
        maps.append(idx.astype(np.int64))
    opp, flip = maps
    fixed = np.flatnonzero(opp == np.arange(opp.size))
    if fixed.size > 1:
        return None
    half = np.flatnonzero(np.arange(opp.size) < opp).astype(np.int64)
    return half, opp, flip, int(fixed[0]) if fixed.size else -1


#: Columns of a row solved at once by :func:`_paired_rows_kernel` (the SIMD lanes of each step).
SOLVE_LANES = 32


@jit.compiled(fastmath={"reassoc", "contract", "nsz"})
def _cholesky_lanes(gram, i, j0, L, dinv, ok):
    """Per lane f (column j0 + f of row i): L L^T = Gy[i] * Gx[j0 + f] + diag(gamma[f]) in float64 (lower triangle
    of ``L[:, :, f]``, ``dinv[:, f]`` = 1 / its diagonal), ``gram = (Gy, GxT, gamma)`` with ``GxT[k, l, j]`` and
    ``gamma[k, f]``.  ``ok[f]`` False at a pivot not positive and finite (that lane's factor is then garbage)."""
    Gy, GxT, gamma = gram
    K = Gy.shape[1]
    nb = ok.size
    for f in range(nb):
        ok[f] = True
    for k in range(K):
        for l in range(k + 1):
            g = Gy[i, k, l]
            for f in range(nb):
                L[k, l, f] = g * GxT[k, l, j0 + f]
            if k == l:
                for f in range(nb):
                    L[k, k, f] += gamma[k, f]
            for q in range(l):
                for f in range(nb):
                    L[k, l, f] -= L[k, q, f] * L[l, q, f]
            if k == l:
                for f in range(nb):
                    s = L[k, k, f]
                    if not (s > 0.0) or not np.isfinite(s):
                        ok[f] = False
                        s = 1.0
                    L[k, k, f] = np.sqrt(s)
                    dinv[k, f] = 1.0 / L[k, k, f]
            else:
                for f in range(nb):
                    L[k, l, f] *= dinv[l, f]


@jit.compiled(fastmath={"reassoc", "contract", "nsz"})
def _substitute_lanes(L, dinv, x, n, nb):
    """In place, per lane f < nb, for the right-hand sides r < n of ``x (K, R, lanes)``: L y = x, then L^T z = y."""
    K = L.shape[0]
    for k in range(K):
        for q in range(k):
            for r in range(n):
                for f in range(nb):
                    x[k, r, f] -= L[k, q, f] * x[q, r, f]
        for r in range(n):
            for f in range(nb):
                x[k, r, f] *= dinv[k, f]
    for k in range(K - 1, -1, -1):
        for q in range(k + 1, K):
            for r in range(n):
                for f in range(nb):
                    x[k, r, f] -= L[q, k, f] * x[q, r, f]
        for r in range(n):
            for f in range(nb):
                x[k, r, f] *= dinv[k, f]


@jit.compiled(fastmath={"reassoc", "contract", "nsz"})
def _pair_sums(spec, pairs, ys, j0, slot, sums):
    """``sums[slot] = (Re, Im of x + y, Re, Im of x - y)[c, h, f]`` for the views x, y of pair h at row `ys`,
    columns j0 + f (the mirror row, ``slot`` 1, pairs flip[v], flip[opp[v]]: :func:`_paired_rows_kernel`)."""
    half, opp, flip, _ = pairs
    C = spec.shape[3]
    nb = sums.shape[4]
    for h in range(half.size):
        v = half[h]
        w = opp[v]
        if slot == 1:
            v, w = flip[v], flip[w]
        for c in range(C):
            for f in range(nb):
                zv = spec[ys, j0 + f, v, c]
                zw = spec[ys, j0 + f, w, c]
                sums[slot, 0, c, h, f] = zv.real + zw.real
                sums[slot, 1, c, h, f] = zv.imag + zw.imag
                sums[slot, 2, c, h, f] = zv.real - zw.real
                sums[slot, 3, c, h, f] = zv.imag - zw.imag


@jit.compiled(fastmath={"reassoc", "contract", "nsz"})
def _paired_rows_kernel(gram, phases, pairs, spec, out, a, b, failed):
    """:func:`solve_rows_real` for rows a..b-1 with A^H V summed over pairs of opposite views (``pairs`` of
    :func:`view_pairs`), :data:`SOLVE_LANES` columns of a row at a time (every step a loop over the columns).

    conj(A)[v', k] = conj(conj(A)[v, k]) for v' = opp[v] (Eq. 2's phase is odd in the position), so with
    P = conj(A)[v, k] = pr + i pi and x, y the spectra of v and v',

        P x + conj(P) y = pr (x + y) + i pi (x - y)                                   (half the products)

    and the view on the origin adds its spectrum (P = 1).  The mirror row -wy sees view v's phase at
    row wy for view flip[v] ((-u, t)), so one phase table serves both rows.  Row 0 and the Nyquist row
    are their own mirrors and are solved once.  ``gram = (Gy, GxT, gamma)`` (Gx as (K, K, Wr), the diagonal
    of Gamma as (rows, K, Wr)), ``phases = (EyH, ExHT)`` (ExH as (2, K, N, Wr): real and imaginary parts):
    per column, the Cholesky factor of G = Gy[i] * Gx[j] + diag(gamma) in float64 (:func:`_cholesky_lanes`,
    G is A^H A + Gamma, symmetric positive definite), A^H V in float32 (the reference's complex64 product),
    both rows' 4C right-hand sides solved in float64 by it (:func:`_substitute_lanes`).  A pivot that is not
    positive and finite marks ``failed[i - a, j]`` (the caller solves those by LU); their outputs are left
    unwritten.
    """
    Gy, GxT, gamma = gram
    EyH, ExHT = phases
    half, _, _, centre = pairs
    Hp, Wr, _, C = spec.shape
    K = Gy.shape[1]
    P = half.size
    B = SOLVE_LANES
    L = np.empty((K, K, B))
    dinv = np.empty((K, B))
    x = np.empty((K, 4 * C, B))
    pr = np.empty((P, B), np.float32)
    pi = np.empty((P, B), np.float32)
    re = np.empty(B, np.float32)
    im = np.empty(B, np.float32)
    g = np.empty((K, B))
    for i in range(a, b):
        m = (Hp - i) % Hp
        rows = 1 if m == i else 2
        for j0 in range(0, Wr, B):
            nb = min(B, Wr - j0)
            ok = np.empty(nb, np.bool_)
            sums = np.empty((2, 4, C, P, nb), np.float32)  # per row: Re, Im of x + y, Re, Im of x - y
            for k in range(K):
                for f in range(nb):
                    g[k, f] = gamma[i - a, k, j0 + f]
            _cholesky_lanes((Gy, GxT, g), i, j0, L, dinv, ok)
            for slot in range(rows):
                _pair_sums(spec, pairs, i if slot == 0 else m, j0, slot, sums)
            for k in range(K):
                for h in range(P):  # conj(A) = EyH * ExH at row i for view half[h]
                    e1 = EyH[i, k, half[h]]
                    for f in range(nb):
                        e2r = ExHT[0, k, half[h], j0 + f]
                        e2i = ExHT[1, k, half[h], j0 + f]
                        pr[h, f] = e1.real * e2r - e1.imag * e2i
                        pi[h, f] = e1.real * e2i + e1.imag * e2r
                for slot in range(rows):
                    ys = i if slot == 0 else m
                    for c in range(C):
                        for f in range(nb):
                            re[f] = 0.0
                            im[f] = 0.0
                        for h in range(P):
                            for f in range(nb):
                                re[f] += pr[h, f] * sums[slot, 0, c, h, f] - pi[h, f] * sums[slot, 3, c, h, f]
                                im[f] += pr[h, f] * sums[slot, 1, c, h, f] + pi[h, f] * sums[slot, 2, c, h, f]
                        if centre >= 0:
                            for f in range(nb):
                                z = spec[ys, j0 + f, centre, c]
                                re[f] += z.real
                                im[f] += z.imag
                        for f in range(nb):
                            x[k, 2 * slot * C + c, f] = re[f]
                            x[k, (2 * slot + 1) * C + c, f] = im[f]
            _substitute_lanes(L, dinv, x, 2 * rows * C, nb)
            for f in range(nb):
                if not ok[f]:
                    failed[i - a, j0 + f] = True
                    continue
                for slot in range(rows):
                    ys = i if slot == 0 else m
                    for k in range(K):
                        for c in range(C):
                            out[ys, j0 + f, k, c] = complex(x[k, 2 * slot * C + c, f], x[k, (2 * slot + 1) * C + c, f])


def lane_tables(system: LayerSystem) -> tuple[np.ndarray, np.ndarray]:
    """The tables of :func:`_paired_rows_kernel` laid out with the column last: ``(GxT (K, K, Wr) float64,
    ExHT (2, K, N, Wr) float32)``, the real and imaginary parts of ExH in ExHT."""
    GxT = np.ascontiguousarray(system.Gx.transpose(1, 2, 0))
    ExHT = np.ascontiguousarray(np.stack([system.ExH.real, system.ExH.imag]).transpose(0, 2, 3, 1))
    return GxT, ExHT


def solve_rows_real_compiled(system: LayerSystem, spec: np.ndarray, out: np.ndarray, a: int, b: int,
                             tables: tuple | None = None) -> None:
    """:func:`solve_rows_real` by :func:`_paired_rows_kernel` where the views pair about the origin, else by
    :func:`_real_rows_kernel` (lfbench.ops.jit; the numpy function is their reference).

    Frequencies whose Gram does not factorise (not positive definite in
    float64, which Gamma > 0 rules out in exact arithmetic) are solved again by
    the reference's LU, row by row.  `tables`: :func:`lane_tables` of `system`, made here when None
    (:func:`solve_layers` makes them once for all its blocks).
    """
    failed = np.zeros((b - a, spec.shape[1]), np.bool_)
    if system.pairs is not None:
        GxT, ExHT = lane_tables(system) if tables is None else tables
        gram = (system.Gy, GxT, np.ascontiguousarray(system.gamma(a, b).transpose(0, 2, 1)))
        _paired_rows_kernel(gram, (system.EyH, ExHT), system.pairs, spec, out, a, b, failed)
    else:
        _real_rows_kernel((system.Gy, system.Gx, system.gamma(a, b)), (system.EyH, system.ExH), spec, out, a, b,
                          failed)
    for r in np.flatnonzero(failed.any(axis=1)):
        solve_rows_real(system, spec, out, a + int(r), a + int(r) + 1)


def solve_rows_complex(system: LayerSystem, spec: np.ndarray, out: np.ndarray, a: int, b: int) -> None:
    """Eq. 2 with a complex Gram (separable, or formed from A^H for "general") for rows a..b-1, into `out`.

    Batched over the block; the arrays alive at each stage are those that
    :func:`.memory.block_bytes_per_frequency` counts for ``"complex"`` / ``"general"``.
    """
    Wr, K = spec.shape[1], system.d.size
    sl = slice(a, b)
    AH = system.EyH[sl, None] * system.ExH[None]  # (R, Wr, K, N) complex64
    r = AH @ spec[sl]  # A^H V: (R, Wr, K, C) complex64
    if system.gram == "complex":
        del AH
        G = system.Gy[sl, None] * system.Gx[None]  # (R, Wr, K, K) complex128
    else:
        # The Gram in double (its small eigenvalues matter), by real products:
        # A^H A = (Xr + i Xi)(Xr - i Xi)^T with X = A^H.
        Xr = AH.real.astype(np.float64)
        Xi = AH.imag.astype(np.float64)
        del AH
        Gr = Xr @ Xr.swapaxes(-1, -2)
        Gr += Xi @ Xi.swapaxes(-1, -2)
        Gi = Xi @ Xr.swapaxes(-1, -2)
        Gi -= Xr @ Xi.swapaxes(-1, -2)
        del Xr, Xi
        G = np.empty(Gr.shape, dtype=np.complex128)
        G.real, G.imag = Gr, Gi
        del Gr, Gi
    G.reshape(b - a, Wr, K * K)[..., :: K + 1] += system.gamma(a, b)  # A^H A + Gamma (Eq. 2-3)
    rb = r.astype(np.complex128)
    del r
    out[sl] = np.linalg.solve(G, rb)


def solve_layers(system: LayerSystem, spec: np.ndarray, params: FDLParams) -> np.ndarray:
    """L of Eq. 2 at every frequency: ``(Hp, Wr, K, C)`` complex64 (ComputeFDL_cpu.m's freqBlockSz loop).

    Frequency blocks of rows bound the memory (:func:`.memory.solve_block_rows`); numpy
    releases the GIL in the batched products and LAPACK calls, so `workers`
    threads share the blocks.  A real Gram (views symmetric about their mean,
    every rectangular grid lfbench renders) is solved by the compiled
    :func:`_paired_rows_kernel` (lfbench.ops.jit; a Cholesky factor per frequency, :data:`SOLVE_LANES`
    columns at a time; ``LFBENCH_JIT=0`` runs the batched numpy reference :func:`solve_rows_real`),
    the image within 1e-4 of the reference (tested; near-singular Grams are held
    to a float64 solve instead, as both float32 paths then differ).  What bounds
    it: the Cholesky factor (K^3 / 6) and the substitutions for 4C right-hand
    sides (4 C K^2) per pair of frequencies (+-wy), then A^H V over pairs of
    opposite views (2 K N C real products per row).
    """
    Hp, Wr, N, C = spec.shape
    K = system.d.size
    out = np.empty((Hp, Wr, K, C), dtype=np.complex64)
    rows = solve_block_rows(system.n_rows, Wr, N, K, C, params.max_block_bytes // params.workers, system.gram)
    if system.gram == "real":
        solve = solve_rows_real_compiled if jit.enabled() else solve_rows_real
    else:
        solve = solve_rows_complex
    if solve is solve_rows_real_compiled:
        tables = lane_tables(system) if system.pairs is not None else None
        solve = partial(solve_rows_real_compiled, tables=tables)
        if params.workers > 1:
            # the kernel holds no block-sized temporaries: blocks of at most an eighth of a worker's share of
            # the rows, so that the workers finish together (a few equal blocks leave one idle a block long)
            rows = min(rows, max(1, -(-system.n_rows // (8 * params.workers))))
    blocks = [(a, min(system.n_rows, a + rows)) for a in range(0, system.n_rows, rows)]
    on_workers(params.workers, lambda ab: solve(system, spec, out, *ab), blocks)
    return out
