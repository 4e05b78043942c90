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
lambdas : (lam1, lam2) = (0.01, 0.01)
    Regularisation of Eq. 3.  lam1 > 0 keeps Eq. 2 positive definite.  Not
    the toolbox demo's ``TOOLBOX_LAMBDAS = (1, 0.1)`` (``Demo_FDL_Simple.m``:
    lambdaConstruct_L2 = 1, lambdaConstruct_2ndOrderView = 0.1;
    ``ComputeFDL_cpu.m`` alone defaults to [1, 1]), because the lam1 term is a
    ridge that shrinks every layer combination, DC included: for a single layer
    (and nearly so at low frequencies, where the layers' columns of A coincide)
    the gain is 1 / (1 + 0.005 lam1), a 0.5 % loss at lam1 = 1.  The toolbox
    has the same loss (its renders normalise the aperture's transform to 1 at
    DC, not the layers), so there is no renormalisation to copy, and exempting
    DC alone would leave the bias at the low frequencies next to it.  Measured
    (``tests/test_fdl.py``), defaults vs TOOLBOX_LAMBDAS:

    * plane at d_F (5x5 x 64^2, one layer), max interior error: 9.8e-5 vs 4.9e-3
      (with 20-21 layers spanning 2-3 px of disparity the error is set by the
      borders instead, ~1e-2 at 7 px from the edge falling to ~1e-3 at 30 px,
      at either setting);
    * rendered "planes" scene (5x5 x 128^2, 20 layers), worst / mean view
      reconstruction: 36.3 / 37.9 dB vs 33.0 / 35.5 dB;
    * occluding disk (5x5 x 64^2): 36.1 / 39.2 dB vs 33.7 / 37.0 dB;
    * dense 9x9 grid against the registered ``sas``: 49.3 dB vs 47.2 dB;
    * 5x5 x 512^2, 20 layers, 2 workers: build 0.8-0.9 s, render 0.06 s at both
      (the lambdas only change numbers on the diagonal of Eq. 3).

    The issue asks 1e-3 and 35 dB; the brief's run of the toolbox itself gave
    35 dB at (0.01, 0.01) and 32 dB at (1, 0.1).  Alain & Smolic ran FDL "with
    the recommended parameters": pass ``lambdas=TOOLBOX_LAMBDAS`` to match them.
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
    Working memory of the frequency blocks of the solve, all workers together,
    and of the chunk of views padded and transformed at once (see
    :func:`block_bytes_per_frequency`, :func:`working_memory_bytes`).
    Toolbox: freqBlockSz = 4096 frequencies.  17x17 views of 1024^2 with 20
    layers: 4.35 GiB besides the 3.39 GiB input (7.74 GiB, inside the issue's
    8 GiB; the light field's disparity/depth arrays are the caller's and not
    counted).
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

from lfbench.ops.aperture import SHAPES, Aperture
from lfbench.refocus.registry import register_method

__all__ = [
    "FDLParams",
    "FDLState",
    "TOOLBOX_LAMBDAS",
    "GRAMS",
    "block_bytes_per_frequency",
    "FDL",
    "DegenerateLayersWarning",
    "layer_disparities",
    "build_layers",
    "render_layers",
    "solve_block_rows",
    "working_memory_bytes",
    "regulariser",
]


#: The FDL-Toolbox demo's construction lambdas (``Demo_FDL_Simple.m``), which Alain &
#: Smolic call "the recommended parameters"; pass ``lambdas=TOOLBOX_LAMBDAS`` to use them.
TOOLBOX_LAMBDAS = (1.0, 0.1)


class DegenerateLayersWarning(UserWarning):
    """The layer system is degenerate (coincident layers, fewer views than layers):
    the regulariser, not the views, decides part of the solution."""


@dataclass(frozen=True)
class FDLParams:
    n_layers: int = 20
    layers: tuple | None = None
    disparity_range: tuple | None = None
    lambdas: tuple = (0.01, 0.01)  # not the toolbox demo's TOOLBOX_LAMBDAS: see the module docstring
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


GRAMS = ("real", "complex", "general")
_TABLE_CHUNK = 2**19  # elements of one float64 phase chunk of the tables (4 MiB)


def block_bytes_per_frequency(n_views: int, n_layers: int, n_channels: int, gram: str = "real") -> int:
    """Peak bytes per frequency (per solved row x column) of one block of the solve.

    The largest of the stages of ``solve_rows`` in :func:`build_layers`, every
    array alive at that stage counted (N views, K layers, C channels):

    * ``"real"`` (views symmetric about the origin on a rectangular grid; a
      block row is solved with its mirror row): real Gram G 8KK and the
      right-hand sides b (4C real columns) 32KC held throughout; while b is
      filled, A^H (K x N complex64) 8KN, the mirror rows' copy of the spectra
      8NC and A^H V 8KC; during the solve, the solution 32KC.
    * ``"complex"`` (rectangular grid, not symmetric): A^H 8KN and A^H V 8KC;
      then G complex128 16KK with A^H V in complex64 and complex128 24KC; during
      the solve G, A^H V in complex128 and the solution 32KC.
    * ``"general"`` (any positions): A^H 8KN with its real and imaginary parts in
      float64 16KN and A^H V 8KC; then the parts, the Gram's real and imaginary
      parts and a product 24KK; then those and G 32KK; the solve as ``"complex"``.

    Not per frequency: NumPy's casting buffers (``np.getbufsize()`` elements of
    source and destination), counted once per block by :func:`working_memory_bytes`.
    """
    N, K, C = int(n_views), int(n_layers), int(n_channels)
    if gram == "real":
        return 8 * K * K + 32 * K * C + max(8 * K * N + 8 * N * C + 8 * K * C, 32 * K * C)
    if gram == "complex":
        return max(8 * K * N + 8 * K * C, 16 * K * K + 32 * K * C)
    if gram == "general":
        return max(24 * K * N + 8 * K * C, 16 * K * N + 8 * K * C + 24 * K * K, 32 * K * K + 8 * K * C, 16 * K * K + 32 * K * C)
    raise ValueError(f"gram must be one of {GRAMS}, got {gram!r}")


def solve_block_rows(n_rows: int, n_cols: int, n_views: int, n_layers: int, n_channels: int, max_bytes: int, gram: str = "real") -> int:
    """Rows of the half spectrum solved at once so that a block's arrays fit `max_bytes`.

    ``rows * n_cols * block_bytes_per_frequency(...) <= max_bytes``, at least
    one row and at most `n_rows`.  For ``gram="real"`` a row is solved with its
    mirror row and `n_rows` counts the rows wy >= 0 only.
    """
    per_freq = block_bytes_per_frequency(n_views, n_layers, n_channels, gram)
    rows = max_bytes // max(1, per_freq * n_cols)
    return int(min(n_rows, max(1, rows)))


def working_memory_bytes(S: int, T: int, H: int, W: int, n_layers: int, n_channels: int = 3, params: FDLParams | None = None, gram: str | None = None) -> int:
    """Peak bytes that :func:`build_layers` allocates (the layers it returns included).

    Included: the view spectra ``Hp Wr N C`` complex64, the layers ``Hp Wr K C``
    complex64 (the result), the phase tables of A^H ``(Hp + Wr) K N`` complex64,
    the separable Gram factors ``(Hp + Wr) K K`` complex128 and their building
    chunks, one solve block per worker (:func:`block_bytes_per_frequency`, plus
    NumPy's casting buffers), and in the FFT stage the taper and one chunk of
    padded views, their spectra and (sRGB) the encoding's temporaries.  The
    stages do not overlap, so the peak is the largest of their sums.
    Excluded: the input views themselves (the caller's, float32: a different
    dtype adds one float32 copy), the light field's disparity and depth arrays,
    the interpreter and libraries, and the per-matrix scratch of LAPACK and
    pocketfft (kilobytes).  `gram` None takes the largest of the three paths.

    Checked against tracemalloc in tests/test_fdl.py (estimate / traced peak
    1.01-1.09 on small cases, the slack being the casting allowance; 1.005 at
    17x17 x 256^2 with the defaults, where the process's peak RSS grew by
    557.5 MiB against the 562.7 MiB estimate).  17x17 views of 1024^2 with 20
    layers and the default parameters: 4.35 GiB, which with the 3.39 GiB
    float32 input is 7.74 GiB, inside the issue's 8 GiB.  Measured once on
    that case (random views, 2 workers): traced peak 4456.5 MiB against the
    4457.1 MiB estimate, peak RSS of the whole process 7.8 GiB (input and
    interpreter included), build 27.9 s on the shared 2 cores.
    """
    p = params or FDLParams()
    N, K, C = S * T, n_layers, n_channels
    Hp = H + sum(_pad_lengths(H, p.pad))
    Wp = W + sum(_pad_lengths(W, p.pad))
    Wr = Wp // 2 + 1
    spectra = Hp * Wr * N * C * 8
    layers = Hp * Wr * K * C * 8
    tables = (Hp + Wr) * K * N * 8
    table_chunk = 2 * 8 * min(max(Hp, Wr) * K * N, max(_TABLE_CHUNK, K * N))  # phase + cos/sin
    gram_tables = (Hp + Wr) * K * K * 16
    gram_chunk = 2 * 8 * max(Hp, Wr) * K * K
    chunk = _fft_chunk(N, H, W, Hp, Wp, C, p)
    taper = 12 * Hp * Wp if p.window == "hann" else 0  # float32 taper, built in float64
    fft = taper + chunk * _fft_bytes_per_view(H, W, Hp, Wp, C, p)
    cast = 32 * np.getbufsize()  # NumPy's casting buffers (<= 16 + 16 bytes an element)
    solve = 0
    for g in GRAMS if gram is None else (gram,):
        n_rows = Hp // 2 + 1 if g == "real" else Hp
        rows = solve_block_rows(n_rows, Wr, N, K, C, p.max_block_bytes // p.workers, g)
        # + the block's rows of the phase table EyH[rows], a temporary of the A^H product
        per_worker = rows * Wr * block_bytes_per_frequency(N, K, C, g) + rows * K * N * 8 + cast
        blocks = min(p.workers, -(-n_rows // rows)) * per_worker
        gt = 0 if g == "general" else gram_tables  # the separable Gram factors
        solve = max(solve, table_chunk, gt + gram_chunk * (g != "general"), gt + layers + blocks)
    return int(spectra + max(fft, tables + solve))


def _fft_bytes_per_view(H, W, Hp, Wp, C, p) -> int:
    """One view in the FFT stage: padded float32 and its rfft2 complex64; with sRGB, the
    encoding (its input clipped, a mask and the encoded copy) and the encoded copy while padding."""
    b = Hp * Wp * C * 4 + Hp * (Wp // 2 + 1) * C * 8
    if p.color_space == "srgb":
        b = max(b, 9 * H * W * C, 4 * H * W * C + Hp * Wp * C * 4)
    return b


def _fft_chunk(N, H, W, Hp, Wp, C, p) -> int:
    """Views padded and transformed at once: within max_block_bytes, at least one."""
    return int(min(N, max(1, p.max_block_bytes // _fft_bytes_per_view(H, W, Hp, Wp, C, p))))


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
    """float32 in, float32 out, two temporaries of the input's size (see _fft_bytes_per_view)."""
    x = np.clip(x, 0, None)
    lo = x <= 0.0031308
    y = np.power(x, np.float32(1 / 2.4))
    y *= np.float32(1.055)
    y -= np.float32(0.055)
    y[lo] = np.float32(12.92) * x[lo]
    return y


def _srgb_decode(y):
    y = np.clip(y, 0, None)
    return np.where(y <= 0.04045, y / 12.92, np.power((y + 0.055) / 1.055, 2.4))


def _separable(pos: np.ndarray, S: int, T: int) -> bool:
    """View rows share one vertical position and columns one horizontal position."""
    p = pos.reshape(S, T, 2)
    return bool(np.allclose(p[:, :, 0], p[:, :1, 0]) and np.allclose(p[:, :, 1], p[:1, :, 1]))


def _phase_table(f: np.ndarray, d: np.ndarray, p: np.ndarray) -> np.ndarray:
    """``exp(-2 pi i f d_k p_v)``: (len f, K, N) complex64, built in chunks of rows (phase in float64)."""
    out = np.empty((f.size, d.size, p.size), dtype=np.complex64)
    step = max(1, _TABLE_CHUNK // (d.size * p.size))
    for a in range(0, f.size, step):
        ph = (-2 * np.pi) * f[a : a + step, None, None] * d[None, :, None] * p[None, None, :]
        out[a : a + step].real = np.cos(ph)
        out[a : a + step].imag = np.sin(ph)
        del ph
    return out


def _gram_axis(f: np.ndarray, u: np.ndarray, d: np.ndarray) -> np.ndarray:
    """``G[f, k, l] = sum_i exp(2 pi i f u_i (d_l - d_k))``: (len f, K, K) complex128, one view row at a time."""
    dd = d[None, :] - d[:, None]
    G = np.zeros((f.size, d.size, d.size), dtype=np.complex128)
    for ui in u:
        ph = (2 * np.pi * ui) * f[:, None, None] * dd
        G.real += np.cos(ph)
        G.imag += np.sin(ph)
        del ph
    return G


def build_layers(views: np.ndarray, view_coords: np.ndarray, disparities, params: FDLParams) -> FDLState:
    """Construct the FDL (Eq. 2-3) from ``(S, T, H, W, C)`` views at ``(S, T, 2)`` positions.

    Memory: :func:`working_memory_bytes` (checked against tracemalloc in the tests).
    """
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
    chunk = _fft_chunk(N, H, W, Hp, Wp, C, params)
    for v0 in range(0, N, chunk):
        part = data[v0 : v0 + chunk]
        if params.color_space == "srgb":
            part = _srgb_encode(part)
        padded = np.pad(part, ((0, 0), (top, bottom), (left, right), (0, 0)), mode="symmetric")
        del part
        if taper is not None:
            padded *= taper[None, :, :, None]
        spec[:, :, v0 : v0 + chunk] = sfft.rfft2(padded, axes=(1, 2), workers=params.workers).transpose(1, 2, 0, 3)
        del padded  # before the next chunk is padded
    del taper
    fy = sfft.fftfreq(Hp)
    fx = sfft.rfftfreq(Wp)

    # Per-axis phase tables of A^H (Eq. 2): conj(A)[y, x, k, v] = EyH[y, k, v] * ExH[x, k, v],
    # exact for any view positions (the exponent is a sum of a wy and a wx term).
    EyH = _phase_table(fy, d, pos[:, 0])
    ExH = _phase_table(fx, d, pos[:, 1])
    separable = _separable(pos, S, T)
    gram = "general"
    if separable:
        # A^H A = Gy * Gx elementwise on a rectangular grid:
        # G[k, l] = sum_i exp(2 pi i wy u_i (d_l - d_k)) * sum_j exp(2 pi i wx t_j (d_l - d_k)).
        Gy = _gram_axis(fy, pos.reshape(S, T, 2)[:, 0, 0], d)  # (Hp, K, K)
        Gx = _gram_axis(fx, pos.reshape(S, T, 2)[0, :, 1], d)  # (Wr, K, K)
        # Views symmetric about the origin make G real (imaginary parts cancel pairwise):
        # then one real solve with 2C right-hand sides replaces a complex one (4x fewer flops).
        gram = "complex"
        if np.abs(Gy.imag).max() <= 1e-9 * N and np.abs(Gx.imag).max() <= 1e-9 * N:
            gram = "real"
            Gy, Gx = Gy.real, Gx.real

    out = np.empty((Hp, Wr, K, C), dtype=np.complex64)
    n_rows = Hp // 2 + 1 if gram == "real" else Hp
    rows = solve_block_rows(n_rows, Wr, N, K, C, params.max_block_bytes // params.workers, gram)

    def gamma(a: int, b: int) -> np.ndarray:
        return regulariser(fy[a:b], fx, d, params.lambdas, N)  # diagonal of Eq. 3, this block only

    def solve_rows(a: int, b: int) -> None:
        """Eq. 2 for the frequencies of rows a..b-1, batched (no per-frequency loop).

        The arrays alive at each stage are those that block_bytes_per_frequency counts.
        """
        sl = slice(a, b)
        if gram == "real":
            # G(-wy, wx) = G(wy, wx): rows a..b-1 (wy >= 0) are solved together with
            # their mirror rows -wy, one factorisation for 4C real right-hand sides.
            mirror = (-np.arange(a, b)) % Hp
            G = Gy[sl, None] * Gx[None]  # (R, Wr, K, K) float64
            G.reshape(b - a, Wr, K * K)[..., :: K + 1] += gamma(a, b)
            rhs = np.empty((b - a, Wr, K, 4 * C))
            for j, ys in enumerate((sl, mirror)):
                AH = EyH[ys, None] * ExH[None]  # (R, Wr, K, N) complex64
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
            return
        AH = EyH[sl, None] * ExH[None]  # (R, Wr, K, N) complex64
        r = AH @ spec[sl]  # A^H V: (R, Wr, K, C) complex64
        if gram == "complex":
            del AH
            G = Gy[sl, None] * Gx[None]  # (R, Wr, K, K) complex128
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
        G.reshape(b - a, Wr, K * K)[..., :: K + 1] += gamma(a, b)
        rb = r.astype(np.complex128)
        del r
        out[sl] = np.linalg.solve(G, rb)

    # Frequency blocks bound the memory (solve_block_rows); numpy releases the GIL in
    # the batched products and LAPACK calls, so `workers` threads share the blocks.
    blocks = [(a, min(n_rows, a + rows)) for a in range(0, n_rows, rows)]
    if params.workers > 1 and len(blocks) > 1:
        with ThreadPoolExecutor(params.workers) as pool:
            list(pool.map(lambda ab: solve_rows(*ab), blocks))
    else:
        for ab in blocks:
            solve_rows(*ab)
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
