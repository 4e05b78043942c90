"""Fourier Disparity Layers (FDL): refocusing from layers built in the Fourier domain.

Implements M. Le Pendu, C. Guillemot and A. Smolic, "A Fourier Disparity Layer
Representation for Light Fields", IEEE Trans. Image Processing 28(11), 2019
(doi:10.1109/TIP.2019.2922099), the "FDL [11]" competitor of Alain & Smolic
(ICME-W 2021).  Written from the paper and from the facts of the authors'
toolbox (LEPENDUM/FDL-Toolbox: ``FDL_Construction/ComputeFDL_cpu.m``,
``Render/RenderHalfFT_cpu.m``, ``utils/padImgs.m``, ``utils/GenerateWindowIntensity.m``,
``Demo/Demo_FDL_Simple.m``); no code is taken from it.

Model (the paper's layer model in lfbench's sign convention; the equation
numbers (1)-(4) are this file's own, the toolbox files named are where each
fact was read).  A point at pixel k of the reference (origin o = mean view
position, as the toolbox's ``ScaleParams.m`` centres it) appears in view v at
``k - (v - o) d``; a layer L_k of disparity d_k therefore contributes
``L_k(x + (v - o) d_k)`` to view v and, with numpy's FFT sign,

    V_v(w) = sum_k exp(+2 pi i d_k (wy u_v + wx t_v)) L_k(w),     (u_v, t_v) = v - o   (1)

with w = (wy, wx) in cycles per pixel.  Construction (``ComputeFDL_cpu.m``
with its active "infinite camera plane" second-order view regulariser)
solves for every frequency the regularised least squares

    (A^H A + Gamma) L = A^H V,   A[v, k] = exp(2 pi i d_k (wy u_v + wx t_v))            (2)
    Gamma = diag(lam1' + lam2' (d'_k - d'_0)^4 |w|^4)                                    (3)
    d' = 2 d / (max d - min d),  d'_0 = mean d',  lam1' = 0.005 lam1 N K,  lam2' = 50 lam2 N K

(N views, K layers; the scaling keeps lambdas comparable across N and K, as
the toolbox does).  Only the rfft2 half spectrum is solved: the layers are the
transforms of real images, so the other half is the conjugate mirror (irfft2).

Rendering (``RenderHalfFT_cpu.m``: aperture transform at (s - D) * radius * w,
phase exp(2i pi D (u0 wx + v0 wy))): refocus at d_F through an aperture a of
radius rho_A centred at viewpoint c:

    R(w) = sum_k a^((d_F - d_k) rho_A w) exp(2 pi i d_k (wy (c_i - o_i) + wx (c_j - o_j))) L_k(w)   (4)

where a^ is the Fourier transform of the normalised unit aperture
(:meth:`lfbench.Aperture.fourier`, 1 at w = 0).  Eq. 4 is the continuous
aperture integral of the shift-and-sum of Alain & Smolic's Eq. 9 (our sign):
averaging
``L_k(x + (c - o) d_k + p (d_k - d_F))`` over p in the aperture.

Parameters (:class:`FDLParams`)
-------------------------------
n_layers : int = 20
    Number of layers, uniform over the disparity range (toolbox demo: 20).
layers : tuple of float or None
    Explicit layer disparities (overrides n_layers and the range).
disparity_range : (dmin, dmax) or None
    Range for the uniform layers; default the light field's centre disparity
    range.  Required when the light field has no disparity.
lambdas : (lam1, lam2) = (1.0, 0.1)
    Regularisation of Eq. 3 (``Demo_FDL_Simple.m``: lambdaConstruct_L2 = 1,
    lambdaConstruct_2ndOrderView = 0.1; ``ComputeFDL_cpu.m`` alone defaults to
    [1, 1]).  lam1 > 0 keeps Eq. 2 positive definite.  lam1 biases the layers
    by about 1 / (1 + 0.005 lam1) at low frequencies (0.5 % at lam1 = 1).
pad : int = 15
    Symmetric padding on each side before the FFT (toolbox: 15 px), tapered by
    a Hann window over the padded band and cropped after rendering.  The far
    sides get a few more pixels so that the FFT size is fast (scipy next_fast_len).
window : "hann" | "none"
color_space : "linear" | "srgb"
    Work on the linear values (default; the toolbox's linearizeInput = true,
    which BT.709-decodes its PNGs first) or on sRGB-encoded values (what the
    toolbox does with linearizeInput = false); the output is linear either way.
aperture_shape, blades, rotation :
    The :class:`lfbench.Aperture` of Eq. 4 (the request gives its radius rho_A).
max_block_bytes : int = 256 MiB
    Working memory of the frequency blocks of the solve, all workers together
    (see :func:`solve_block_rows`, :func:`working_memory_bytes`).  Toolbox:
    freqBlockSz = 4096 frequencies.
workers : int = 2
    Threads for scipy.fft, for the frequency blocks of the solve and for the
    per-layer aperture weights of the render (numpy/LAPACK release the GIL).

Not implemented: the toolbox's calibration of unknown view positions
(``Calibration/CalibrateFDL_UVD_cpu.m``); lfbench knows them exactly
(``LightField.view_coords``), including non-grid positions.
"""

from __future__ import annotations

import warnings
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
import scipy.fft as sfft

from lfbench.aperture import SHAPES, Aperture
from lfbench.registry import register_method

__all__ = [
    "FDLParams",
    "FDLState",
    "FDL",
    "DegenerateLayersWarning",
    "layer_disparities",
    "build_layers",
    "render_layers",
    "solve_block_rows",
    "working_memory_bytes",
    "regulariser",
]


class DegenerateLayersWarning(UserWarning):
    """The layer system is degenerate (coincident layers, fewer views than layers):
    the regulariser, not the views, decides part of the solution."""


@dataclass(frozen=True)
class FDLParams:
    n_layers: int = 20
    layers: tuple | None = None
    disparity_range: tuple | None = None
    lambdas: tuple = (1.0, 0.1)
    pad: int = 15
    window: str = "hann"
    color_space: str = "linear"
    aperture_shape: str = "disk"
    blades: int = 6
    rotation: float = 0.0
    max_block_bytes: int = 256 * 2**20
    workers: int = 2

    def __post_init__(self):
        if isinstance(self.n_layers, bool) or not isinstance(self.n_layers, (int, np.integer)) or self.n_layers < 1:
            raise ValueError(f"n_layers must be an integer >= 1, got {self.n_layers!r}")
        if self.layers is not None:
            d = np.asarray(self.layers, dtype=np.float64).ravel() if _numeric(self.layers) else None
            if d is None or d.size == 0 or not np.isfinite(d).all():
                raise ValueError(f"layers must be a non-empty sequence of finite disparities, got {self.layers!r}")
            object.__setattr__(self, "layers", tuple(float(x) for x in d))
        if self.disparity_range is not None:
            r = np.asarray(self.disparity_range, dtype=np.float64) if _numeric(self.disparity_range) else None
            if r is None or r.shape != (2,) or not np.isfinite(r).all() or r[0] > r[1]:
                raise ValueError(f"disparity_range must be (dmin, dmax) with finite dmin <= dmax, got {self.disparity_range!r}")
            object.__setattr__(self, "disparity_range", (float(r[0]), float(r[1])))
        lam = np.asarray(self.lambdas, dtype=np.float64) if _numeric(self.lambdas) else None
        if lam is None or lam.shape != (2,) or not np.isfinite(lam).all() or lam[0] <= 0 or lam[1] < 0:
            raise ValueError(f"lambdas must be (lam1 > 0, lam2 >= 0), got {self.lambdas!r}")
        object.__setattr__(self, "lambdas", (float(lam[0]), float(lam[1])))
        if isinstance(self.pad, bool) or not isinstance(self.pad, (int, np.integer)) or self.pad < 0:
            raise ValueError(f"pad must be an integer >= 0 pixels, got {self.pad!r}")
        if self.window not in ("hann", "none"):
            raise ValueError(f"window must be 'hann' or 'none', got {self.window!r}")
        if self.color_space not in ("linear", "srgb"):
            raise ValueError(f"color_space must be 'linear' or 'srgb', got {self.color_space!r}")
        if self.aperture_shape not in SHAPES:
            raise ValueError(f"aperture_shape must be one of {SHAPES}, got {self.aperture_shape!r}")
        Aperture(self.aperture_shape, self.blades, self.rotation)  # validates blades, rotation
        if isinstance(self.max_block_bytes, bool) or not isinstance(self.max_block_bytes, (int, np.integer)) or self.max_block_bytes < 1:
            raise ValueError(f"max_block_bytes must be a positive integer, got {self.max_block_bytes!r}")
        if isinstance(self.workers, bool) or not isinstance(self.workers, (int, np.integer)) or self.workers < 1:
            raise ValueError(f"workers must be an integer >= 1, got {self.workers!r}")

    @property
    def aperture(self) -> Aperture:
        return Aperture(self.aperture_shape, self.blades, self.rotation)


def _numeric(x) -> bool:
    try:
        a = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError):
        return False
    return a.dtype.kind == "f"


@dataclass
class FDLState:
    """Layers of one light field: what :func:`render_layers` needs."""

    spectra: np.ndarray  # (Hp, Wr, K, C) complex64: rfft2 half spectra of the layers
    disparities: np.ndarray  # (K,) float64
    origin: np.ndarray  # (2,) view position (row, col) the layers are expressed at
    image_shape: tuple  # (H, W)
    padded_shape: tuple  # (Hp, Wp)
    offset: tuple  # (top, left) padding
    color_space: str
    workers: int

    @property
    def nbytes(self) -> int:
        return int(self.spectra.nbytes)


# --------------------------------------------------------------- layers
def layer_disparities(lf, params: FDLParams) -> np.ndarray:
    """Layer disparities: explicit ``layers``, else ``n_layers`` uniform over the range.

    The range is ``disparity_range`` or the light field's centre disparity range.
    """
    if params.layers is not None:
        return np.asarray(params.layers, dtype=np.float64)
    if params.disparity_range is not None:
        lo, hi = params.disparity_range
    elif lf.centre_disparity is not None:
        lo, hi = lf.disparity_range()
    else:
        raise ValueError(
            "fdl needs the layer disparities: the light field has no disparity, so pass "
            "disparity_range=(dmin, dmax) or layers=(d_1, ..., d_K)"
        )
    if params.n_layers == 1 or hi - lo <= 1e-9 * max(1.0, abs(hi)):
        return np.array([(lo + hi) / 2])  # one layer for a one-disparity scene (not n coincident ones)
    return np.linspace(lo, hi, params.n_layers)


def regulariser(fy, fx, d, lambdas, n_views) -> np.ndarray:
    """Diagonal of Gamma (Eq. 3) on the (fy, fx) grid: ``(len(fy), len(fx), K)`` float64.

    As ComputeFDL_cpu.m: disparities scaled to a range of 2 (skipped for a
    single value), |w|^4 = wx^4 + wy^4 + 2 wx^2 wy^2 in cycles/pixel.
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


def solve_block_rows(n_rows: int, n_cols: int, n_views: int, n_layers: int, n_channels: int, max_bytes: int) -> int:
    """Rows of the half spectrum solved at once so that a block's arrays fit `max_bytes`.

    Per frequency a block holds A (N x K complex64), its conjugate transpose,
    the Gram matrix (K x K, complex and real copies), the right-hand side and
    solution (K x C complex + 2C real) and LAPACK's copy: about
    ``8 (2 N K + 3 K K + 4 K C)`` bytes.  At least one row.
    """
    per_freq = 8 * (2 * n_views * n_layers + 3 * n_layers * n_layers + 4 * n_layers * n_channels)
    rows = max_bytes // max(1, per_freq * n_cols)
    return int(min(n_rows, max(1, rows)))


def working_memory_bytes(S: int, T: int, H: int, W: int, n_layers: int, n_channels: int = 3, params: FDLParams | None = None) -> int:
    """Peak bytes :func:`build_layers` allocates besides its input (an upper estimate).

    View spectra ``Hp Wr N C`` complex64, layers ``Hp Wr K C`` complex64, the
    regulariser ``Hp Wr K`` float64, the phase tables, one FFT chunk and one
    solve block per worker.  17x17 views of 1024^2 px with 20 layers: 4.4 GiB,
    so that with the 3.4 GiB float32 input the whole stays under 8 GiB.
    """
    p = params or FDLParams()
    N, K, C = S * T, n_layers, n_channels
    Hp = H + sum(_pad_lengths(H, p.pad))
    Wp = W + sum(_pad_lengths(W, p.pad))
    Wr = Wp // 2 + 1
    spectra = Hp * Wr * N * C * 8
    layers = Hp * Wr * K * C * 8
    reg = Hp * Wr * K * 8
    tables = (Hp + Wr) * K * (N * 8 + K * 16)
    rows = solve_block_rows(Hp, Wr, N, K, C, p.max_block_bytes // p.workers)
    per_freq = 8 * (2 * N * K + 3 * K * K + 4 * K * C)
    blocks = p.workers * rows * Wr * per_freq
    chunk = max(1, p.max_block_bytes // (Hp * Wp * C * 4 * 3))
    fft = min(chunk, N) * Hp * Wp * C * 4 * 3  # padded chunk, its spectrum and the transpose
    return int(spectra + layers + reg + tables + max(blocks, fft))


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


def _srgb_encode(x):
    x = np.clip(x, 0, None)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)


def _srgb_decode(y):
    y = np.clip(y, 0, None)
    return np.where(y <= 0.04045, y / 12.92, np.power((y + 0.055) / 1.055, 2.4))


def _separable(pos: np.ndarray, S: int, T: int) -> bool:
    """View rows share one vertical position and columns one horizontal position."""
    p = pos.reshape(S, T, 2)
    return bool(np.allclose(p[:, :, 0], p[:, :1, 0]) and np.allclose(p[:, :, 1], p[:1, :, 1]))


def build_layers(views: np.ndarray, view_coords: np.ndarray, disparities, params: FDLParams) -> FDLState:
    """Construct the FDL (Eq. 2-3) from ``(S, T, H, W, C)`` views at ``(S, T, 2)`` positions."""
    views = np.asarray(views, dtype=np.float32)
    S, T, H, W, C = views.shape
    N = S * T
    d = np.asarray(disparities, dtype=np.float64).ravel()
    K = d.size
    coords = np.asarray(view_coords, dtype=np.float64).reshape(N, 2)
    origin = coords.mean(axis=0)
    pos = coords - origin  # (u_v, t_v) of Eq. 1
    if K > 1 and np.unique(np.round(d, 9)).size < K:
        warnings.warn(
            f"fdl: coincident layer disparities {d.tolist()}: their split is set by the regulariser only",
            DegenerateLayersWarning,
            stacklevel=3,
        )
    if K > 1 and np.unique(np.round(pos, 9), axis=0).shape[0] < 2:
        warnings.warn(
            f"fdl: {K} layers from views at a single position: the layers are not identifiable",
            DegenerateLayersWarning,
            stacklevel=3,
        )
    elif K > N:
        warnings.warn(
            f"fdl: {K} layers from only {N} views: the system is under-determined and the regulariser fills it",
            DegenerateLayersWarning,
            stacklevel=3,
        )

    # Borders: symmetric padding, Hann taper on the padded band (utils/padImgs.m).
    top, bottom = _pad_lengths(H, params.pad)
    left, right = _pad_lengths(W, params.pad)
    Hp, Wp = H + top + bottom, W + left + right
    data = views.reshape(N, H, W, C)
    Wr = Wp // 2 + 1
    taper = None
    if params.window == "hann":
        taper = (_taper(H, top, bottom)[:, None] * _taper(W, left, right)[None, :]).astype(np.float32)
    # V of Eq. 1 in a (Hp, Wr, N, C) layout, so that each frequency's N x C data is
    # contiguous for the solve; padded and transformed a few views at a time so
    # that no full padded copy of the light field is held (see working_memory_bytes).
    spec = np.empty((Hp, Wr, N, C), dtype=np.complex64)
    chunk = max(1, params.max_block_bytes // (Hp * Wp * C * 4 * 3))
    for v0 in range(0, N, chunk):
        part = data[v0 : v0 + chunk]
        if params.color_space == "srgb":
            part = _srgb_encode(part).astype(np.float32)
        padded = np.pad(part, ((0, 0), (top, bottom), (left, right), (0, 0)), mode="symmetric")
        if taper is not None:
            padded *= taper[None, :, :, None]
        spec[:, :, v0 : v0 + chunk] = sfft.rfft2(padded, axes=(1, 2), workers=params.workers).transpose(1, 2, 0, 3)
    del padded
    fy = sfft.fftfreq(Hp)
    fx = sfft.rfftfreq(Wp)

    # Per-axis phase tables of A^H (Eq. 2): conj(A)[y, x, k, v] = EyH[y, k, v] * ExH[x, k, v],
    # exact for any view positions (the exponent is a sum of a wy and a wx term).
    EyH = np.exp(-2j * np.pi * fy[:, None, None] * d[:, None] * pos[None, None, :, 0]).astype(np.complex64)
    ExH = np.exp(-2j * np.pi * fx[:, None, None] * d[:, None] * pos[None, None, :, 1]).astype(np.complex64)
    separable = _separable(pos, S, T)
    real_gram = False
    if separable:
        # A^H A = Gy * Gx elementwise on a rectangular grid:
        # G[k, l] = sum_i exp(2 pi i wy u_i (d_l - d_k)) * sum_j exp(2 pi i wx t_j (d_l - d_k)).
        dd = d[None, :] - d[:, None]  # (K, K): d_l - d_k
        ui = pos.reshape(S, T, 2)[:, 0, 0]
        tj = pos.reshape(S, T, 2)[0, :, 1]
        Gy = np.exp(2j * np.pi * fy[:, None, None, None] * ui[None, :, None, None] * dd).sum(1)  # (Hp, K, K)
        Gx = np.exp(2j * np.pi * fx[:, None, None, None] * tj[None, :, None, None] * dd).sum(1)  # (Wr, K, K)
        # Views symmetric about the origin make G real (imaginary parts cancel pairwise):
        # then one real solve with 2C right-hand sides replaces a complex one (4x fewer flops).
        real_gram = bool(np.abs(Gy.imag).max() <= 1e-9 * N and np.abs(Gx.imag).max() <= 1e-9 * N)
        if real_gram:
            Gy, Gx = Gy.real, Gx.real
    reg = regulariser(fy, fx, d, params.lambdas, N)  # diagonal of Eq. 3: (Hp, Wr, K)

    out = np.empty((Hp, Wr, K, C), dtype=np.complex64)
    rows = solve_block_rows(Hp, Wr, N, K, C, params.max_block_bytes // params.workers)
    diag = np.arange(K)

    def solve_rows(ys: np.ndarray) -> None:
        """Eq. 2 for the frequencies of the rows `ys`, batched (no per-frequency loop).

        With a real Gram (views symmetric about the origin) G(-wy, wx) = G(wy, wx):
        each row is solved together with its mirror row -wy, one factorisation
        for both (4C real right-hand sides).
        """
        if real_gram:
            ys = np.unique(np.concatenate([ys, (-ys) % Hp]))
        AH = EyH[ys, None] * ExH[None]  # (R, Wr, K, N)
        rhs = AH @ spec[ys]  # A^H V: (R, Wr, K, C)
        if not real_gram:
            if separable:
                G = Gy[ys, None] * Gx[None]  # (R, Wr, K, K) complex128
            else:
                AH2 = AH.astype(np.complex128)  # the Gram in double: its small eigenvalues matter
                G = AH2 @ np.conj(AH2).swapaxes(-1, -2)
            del AH
            G[..., diag, diag] += reg[ys]
            out[ys] = np.linalg.solve(G, rhs.astype(np.complex128))
            return
        del AH
        # Pair each row with its mirror (a row that is its own mirror pairs with itself).
        pos_rows = ys[ys <= Hp // 2]
        mirror = np.searchsorted(ys, (-pos_rows) % Hp)
        here = np.searchsorted(ys, pos_rows)
        G = Gy[pos_rows, None] * Gx[None]  # (P, Wr, K, K) float64
        G[..., diag, diag] += reg[pos_rows]
        b = np.concatenate([rhs[here].real, rhs[here].imag, rhs[mirror].real, rhs[mirror].imag], axis=-1)
        x = np.linalg.solve(G, b.astype(np.float64))  # (P, Wr, K, 4C)
        out[pos_rows] = x[..., :C] + 1j * x[..., C : 2 * C]
        out[(-pos_rows) % Hp] = x[..., 2 * C : 3 * C] + 1j * x[..., 3 * C :]

    # Frequency blocks bound the memory (solve_block_rows); numpy releases the GIL in
    # the batched products and LAPACK calls, so `workers` threads share the blocks.
    if real_gram:
        half = np.arange(Hp // 2 + 1)  # rows wy >= 0; their mirrors come with them
        blocks = [half[i : i + max(1, rows // 2)] for i in range(0, half.size, max(1, rows // 2))]
    else:
        blocks = [np.arange(y0, min(Hp, y0 + rows)) for y0 in range(0, Hp, rows)]
    if params.workers > 1 and len(blocks) > 1:
        with ThreadPoolExecutor(params.workers) as pool:
            list(pool.map(solve_rows, blocks))
    else:
        for ys in blocks:
            solve_rows(ys)
    return FDLState(
        spectra=out,
        disparities=d,
        origin=origin,
        image_shape=(H, W),
        padded_shape=(Hp, Wp),
        offset=(top, left),
        color_space=params.color_space,
        workers=params.workers,
    )


# -------------------------------------------------------------- render
def render_layers(state: FDLState, *, focus: float, radius: float, centre, aperture: Aperture | None = None) -> np.ndarray:
    """Eq. 4: the image refocused at `focus` through `aperture` of `radius` at viewpoint `centre`.

    ``radius = 0`` renders the pinhole view at `centre` (the model of Eq. 1).
    """
    aperture = aperture or Aperture()
    Hp, Wp = state.padded_shape
    d = state.disparities
    fy = sfft.fftfreq(Hp)[:, None]
    fx = sfft.rfftfreq(Wp)[None, :]
    cy, cx = np.asarray(centre, dtype=np.float64) - state.origin
    K = d.size
    Hr, Wr = state.spectra.shape[:2]
    weights = np.empty((Hr, Wr, 1, K), dtype=np.complex64)
    q = np.hypot(fy, fx).astype(np.float32) if aperture.shape == "disk" else None  # the disk's FT is radial

    def layer_weight(k: int) -> None:
        s = (focus - d[k]) * radius  # (d_F - d_k) rho_A of Eq. 4
        if s == 0:
            a = np.ones((Hr, Wr), np.float32)
        elif q is not None:
            a = _disk_ft(q * np.float32(abs(s)))
        else:
            a = aperture.fourier(s * fy, s * fx, 1.0)
        if cy or cx:  # viewpoint phase of Eq. 4, separable in (wy, wx)
            a = a * (np.exp(2j * np.pi * d[k] * cy * fy) * np.exp(2j * np.pi * d[k] * cx * fx))
        weights[:, :, 0, k] = a

    if state.workers > 1 and K > 1:  # scipy.special and numpy release the GIL
        with ThreadPoolExecutor(state.workers) as pool:
            list(pool.map(layer_weight, range(K)))
    else:
        for k in range(K):  # K whole-spectrum array operations, no loop over frequencies
            layer_weight(k)
    spec = (weights @ state.spectra)[:, :, 0, :]  # sum_k W_k L_k: (Hp, Wr, C)
    img = sfft.irfft2(spec, s=(Hp, Wp), axes=(0, 1), workers=state.workers)
    top, left = state.offset
    H, W = state.image_shape
    img = img[top : top + H, left : left + W]
    if state.color_space == "srgb":
        img = _srgb_decode(img)
    return np.ascontiguousarray(img, dtype=np.float32)


def _disk_ft(q: np.ndarray) -> np.ndarray:
    """jinc(q) = 2 J1(2 pi q) / (2 pi q), the disk of Aperture.fourier, in float32 for speed."""
    from scipy.special import j1

    z = np.float32(2 * np.pi) * q
    small = z < 1e-3
    zs = np.where(small, np.float32(1), z)
    return np.where(small, np.float32(1) - z * z / 8, 2 * j1(zs) / zs)


@register_method("fdl", params=FDLParams, needs="none", summary="Fourier Disparity Layers (Le Pendu et al., TIP 2019)")
class FDL:
    """Fourier Disparity Layers: ``prepare`` builds the layers (Eq. 2-3), ``render`` refocuses (Eq. 4).

    ``prepare`` uses the views only (not the request's focus, aperture or
    centre), so one state serves every render of the same light field.
    """

    def prepare(self, lf, request, params: FDLParams) -> FDLState:
        d = layer_disparities(lf, params)
        return build_layers(lf.views, lf.view_coords, d, params)

    def render(self, state: FDLState, request, params: FDLParams) -> np.ndarray:
        return render_layers(
            state, focus=request.focus, radius=request.aperture, centre=request.centre, aperture=params.aperture
        )
