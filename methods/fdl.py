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

The views enter Eq. 1-2 less a constant m (per channel, the mean of the views;
of their sRGB encoding with ``color_space="srgb"``), which Eq. 4 adds back.  A
constant is the same image after every shift and every normalised aperture,
so the model is unchanged, but the ridge lam1' of Eq. 3 (a gain 1 / (1 + 0.005
lam1) at DC) and the taper of the padded band (which mixes the constant into
the layers at the frequencies next to DC) then act on the deviation from m
only: a constant light field comes back exactly, at every level, focus and
aperture.  The toolbox does not remove it; without it this implementation
returned a constant field scaled by 1 - 5e-5 (one layer, default lambdas, no
taper; 1 - 1.1e-4 in sRGB) up to 1 +- 1e-2 (layers away from d = 0 with the
taper, depending on focus and aperture).

Rendering (``RenderHalfFT_cpu.m``: aperture transform at (s - D) * radius * w,
phase exp(2i pi D (u0 wx + v0 wy))): refocus at d_F through an aperture a of
radius rho_A centred at viewpoint c:

    R(w) = m + sum_k a^((d_F - d_k) rho_A w) exp(2 pi i d_k (wy (c_i - o_i) + wx (c_j - o_j))) L_k(w)   (4)

where m is the constant image (w = 0 only) and a^ is the Fourier transform of the normalised unit aperture
(:meth:`lfbench.Aperture.fourier`, 1 at w = 0).  Eq. 4 is the continuous
aperture integral of the shift-and-sum of Alain & Smolic's Eq. 9 (our sign):
averaging
``L_k(x + (c - o) d_k + p (d_k - d_F))`` over p in the aperture.

Parameters (:class:`FDLParams`)
-------------------------------
n_layers : int = 20
    Number of layers, uniform over the disparity range (toolbox demo: 20);
    1 to :data:`MAX_LAYERS`.
layers : tuple of float or None
    Explicit layer disparities (overrides n_layers and the range), 1 to
    :data:`MAX_LAYERS` of them.
disparity_range : (dmin, dmax) or None
    Range for the uniform layers; default the light field's centre disparity
    range.  Required when the light field has no disparity.  Whatever their
    source, no layer may move by more than the image between the origin and
    the farthest view (``max |d_k| max |v - o| <= max(H, W)``, the rule the
    refocus stage applies to d_F).
lambdas : (lam1, lam2) = (0.01, 0.01)
    Regularisation of Eq. 3, each at most :data:`MAX_LAMBDA`.  lam1 > 0 keeps Eq. 2 positive definite.  Not
    the toolbox demo's ``TOOLBOX_LAMBDAS = (1, 0.1)`` (``Demo_FDL_Simple.m``:
    lambdaConstruct_L2 = 1, lambdaConstruct_2ndOrderView = 0.1;
    ``ComputeFDL_cpu.m`` alone defaults to [1, 1]), because the lam1 term is a
    ridge that shrinks every layer combination: for a single layer (and nearly
    so at low frequencies, where the layers' columns of A coincide) the gain is
    1 / (1 + 0.005 lam1), a 0.5 % loss at lam1 = 1 of the deviation from the
    constant m (which is removed first, see above; the toolbox loses it on the
    whole signal, its renders normalising the aperture's transform to 1 at DC,
    not the layers).  Measured (``tests/test_fdl.py``), defaults vs
    TOOLBOX_LAMBDAS:

    * plane at d_F (5x5 x 64^2, one layer), max interior error: 7.3e-5 vs 2.5e-3
      (with 20-21 layers spanning 2-3 px of disparity the error is set by the
      borders instead, ~1e-2 at 7 px from the edge falling to ~1e-3 at 30 px,
      at either setting);
    * rendered "planes" scene (5x5 x 128^2, 20 layers), worst / mean view
      reconstruction: 36.3 / 37.9 dB vs 33.0 / 35.5 dB;
    * occluding disk (5x5 x 64^2): 36.1 / 39.2 dB vs 33.9 / 37.2 dB;
    * dense 9x9 grid against the registered ``sas``: 49.3 dB vs 48.5 dB;
    * 5x5 x 512^2, 20 layers, 2 workers: build 0.8-0.9 s, render 0.06 s at both
      (the lambdas only change numbers on the diagonal of Eq. 3).

    So the defaults keep the plane's error under 1e-3 and every view over 35
    dB; the toolbox itself, run on a rendered scene, gave 35 dB at (0.01, 0.01)
    and 32 dB at (1, 0.1).  Alain & Smolic ran FDL "with the recommended
    parameters": pass ``lambdas=TOOLBOX_LAMBDAS`` to match them.
pad : int = 15
    Symmetric padding on each side before the FFT (toolbox: 15 px; at most
    :data:`MAX_PAD`), tapered by a Hann window over the padded band (towards m)
    and cropped after rendering.  The far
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
    layers: 4.35 GiB besides the 3.39 GiB input (7.74 GiB, under 8 GiB; the
    light field's disparity/depth arrays are the caller's and not counted).
    :func:`build_layers` refuses, before allocating, a build whose
    :func:`working_memory_bytes` exceed the memory available.
workers : int = 2
    Threads for scipy.fft, for the frequency blocks of the solve and for the
    per-layer aperture weights of the render (numpy/LAPACK release the GIL);
    at most :data:`MAX_WORKERS`.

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

from lfbench.core.imaging import srgb_decode, srgb_encode
from lfbench.core.validate import choice, integer
from lfbench.core.memory import available_bytes as _available_bytes
from lfbench.ops.aperture import SHAPES, Aperture, jinc
from lfbench.refocusing.registry import register_method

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


#: Stated caps of the parameters (the toolbox's demo: 20 layers, 15 px of padding); memory
#: is checked separately, before anything is allocated (:func:`working_memory_bytes`).
MAX_LAYERS = 256
MAX_LAMBDA = 1e6  # beyond it the layers are zero to float32 precision
MAX_PAD = 1024
MAX_BLOCK_BYTES = 2**48
MAX_WORKERS = 256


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
        integer("n_layers", self.n_layers, 1, MAX_LAYERS)
        if self.layers is not None:
            d = _reals("layers", self.layers, "a non-empty sequence of finite disparities")
            if not 1 <= len(d) <= MAX_LAYERS:
                raise ValueError(f"layers must hold 1 to {MAX_LAYERS} disparities, got {len(d)}")
            object.__setattr__(self, "layers", d)
        if self.disparity_range is not None:
            r = _reals("disparity_range", self.disparity_range, "(dmin, dmax) with finite dmin <= dmax")
            if len(r) != 2 or r[0] > r[1]:
                raise ValueError(f"disparity_range must be (dmin, dmax) with finite dmin <= dmax, got {self.disparity_range!r}")
            object.__setattr__(self, "disparity_range", r)
        lam = _reals("lambdas", self.lambdas, f"(lam1 in (0, {MAX_LAMBDA:g}], lam2 in [0, {MAX_LAMBDA:g}])")
        if len(lam) != 2 or not (0 < lam[0] <= MAX_LAMBDA and 0 <= lam[1] <= MAX_LAMBDA):
            raise ValueError(f"lambdas must be (lam1 in (0, {MAX_LAMBDA:g}], lam2 in [0, {MAX_LAMBDA:g}]), got {self.lambdas!r}")
        object.__setattr__(self, "lambdas", lam)
        integer("pad", self.pad, 0, MAX_PAD)
        choice("window", self.window, ("hann", "none"))
        choice("color_space", self.color_space, ("linear", "srgb"))
        choice("aperture_shape", self.aperture_shape, SHAPES)
        Aperture(self.aperture_shape, self.blades, self.rotation)  # validates blades, rotation
        integer("max_block_bytes", self.max_block_bytes, 1, MAX_BLOCK_BYTES)
        integer("workers", self.workers, 1, MAX_WORKERS)

    @property
    def aperture(self) -> Aperture:
        return Aperture(self.aperture_shape, self.blades, self.rotation)


def _reals(field: str, value, expected: str) -> tuple:
    """`value` as a tuple of finite floats (each a real number, not a bool or text); ValueError naming `field`."""
    try:
        items = tuple(value)
    except TypeError:
        items = None
    real = (int, float, np.integer, np.floating)
    if (items is None or isinstance(value, (str, bytes)) or not items
            or any(isinstance(v, (bool, np.bool_)) or not isinstance(v, real) or not np.isfinite(v) for v in items)):
        raise ValueError(f"{field} must be {expected}, got {value!r}")
    return tuple(float(v) for v in items)


@dataclass
class FDLState:
    """Layers of one light field: what :func:`render_layers` needs."""

    spectra: np.ndarray  # (Hp, Wr, K, C) complex64: rfft2 half spectra of the layers
    disparities: np.ndarray  # (K,) float64
    origin: np.ndarray  # (2,) view position (row, col) the layers are expressed at
    image_shape: tuple  # (H, W)
    padded_shape: tuple  # (Hp, Wp)
    offset: tuple  # (top, left) padding
    mean: np.ndarray  # (C,) float32: the constant m removed from the views before Eq. 1, added back by Eq. 4
    color_space: str
    workers: int

    @property
    def nbytes(self) -> int:
        return int(self.spectra.nbytes)


# --------------------------------------------------------------- layers
def layer_disparities(lf, params: FDLParams, disparity: np.ndarray | None = None) -> np.ndarray:
    """Layer disparities: explicit ``layers``, else ``n_layers`` uniform over the range.

    The range is ``disparity_range``, else that of the given ``disparity``
    map (the request's: ground truth or an estimate, so that FDL's rows are
    labelled by their disparity source like every method's), else the light
    field's centre disparity range.  Each layer must move by at most the image between the origin and
    the farthest view (:func:`_check_layer_reach`), the rule the refocus stage
    applies to d_F.
    """
    if params.layers is not None:
        d, source = np.asarray(params.layers, dtype=np.float64), "layers"
    else:
        if params.disparity_range is not None:
            (lo, hi), source = params.disparity_range, "disparity_range"
        elif disparity is not None:
            lo, hi = float(np.min(disparity)), float(np.max(disparity))
            source = "the request's disparity"
        elif lf.centre_disparity is not None:
            (lo, hi), source = lf.disparity_range(), "the light field's disparity range"
        else:
            raise ValueError(
                "fdl needs the layer disparities: the light field has no disparity, so pass "
                "disparity_range=(dmin, dmax) or layers=(d_1, ..., d_K)"
            )
        if params.n_layers == 1 or hi - lo <= 1e-9 * max(1.0, abs(hi)):
            d = np.array([(lo + hi) / 2])  # one layer for a one-disparity scene (not n coincident ones)
        else:
            d = np.linspace(lo, hi, params.n_layers)
    coords = np.asarray(lf.view_coords, dtype=np.float64).reshape(-1, 2)
    _check_layer_reach(d, coords - coords.mean(axis=0), lf.image_shape, source)
    return d


def _check_layer_reach(d: np.ndarray, pos: np.ndarray, image_shape, source: str) -> None:
    """Refuse layers that move farther than the image between the origin and the farthest view
    (``max |d_k| max |v - o| > max(H, W)``): Eq. 1 would wrap them around the padded frame."""
    reach = float(np.abs(pos).max(initial=0.0))
    worst = float(np.abs(d).max()) * reach
    limit = float(max(image_shape))
    if worst > limit:
        raise ValueError(
            f"fdl: {source} {np.round(d[[0, -1]], 6).tolist()} moves a layer by {worst:.3g} px between the origin "
            f"and the farthest view ({reach:g} view steps), more than the {image_shape[0]}x{image_shape[1]} image: "
            f"|d| must be at most {limit / max(reach, 1e-12):.4g} px/view"
        )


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


# ---------------------------------------------------------------- build
GRAMS = ("real", "complex", "general")
_TABLE_CHUNK = 2**19  # elements of one float64 phase chunk of the tables (4 MiB)


@dataclass(frozen=True)
class _Frame:
    """An H x W image padded by (top, bottom) rows and (left, right) columns to Hp x Wp."""

    H: int
    W: int
    top: int
    bottom: int
    left: int
    right: int

    @classmethod
    def padded(cls, H: int, W: int, pad: int) -> "_Frame":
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


def _warn_if_degenerate(d: np.ndarray, pos: np.ndarray) -> None:
    """DegenerateLayersWarning when the views do not determine the K layers of Eq. 2.

    ``stacklevel=4`` points at the caller of :meth:`FDL.prepare` (or of
    :func:`build_layers` called directly from a script's function).
    """
    K, N = d.size, pos.shape[0]
    if K > 1 and np.unique(np.round(d, 9)).size < K:
        warnings.warn(
            f"fdl: coincident layer disparities {d.tolist()}: their split is set by the regulariser only",
            DegenerateLayersWarning,
            stacklevel=4,
        )
    if K > 1 and np.unique(np.round(pos, 9), axis=0).shape[0] < 2:
        warnings.warn(
            f"fdl: {K} layers from views at a single position: the layers are not identifiable",
            DegenerateLayersWarning,
            stacklevel=4,
        )
    elif K > N:
        warnings.warn(
            f"fdl: {K} layers from only {N} views: the system is under-determined and the regulariser fills it",
            DegenerateLayersWarning,
            stacklevel=4,
        )


def _view_spectra(views: np.ndarray, frame: _Frame, mean: np.ndarray, params: FDLParams) -> np.ndarray:
    """V of Eq. 1 for ``(N, H, W, C)`` float32 views less `mean`: ``(Hp, Wr, N, C)`` complex64 rfft2 half spectra.

    Borders as utils/padImgs.m: symmetric padding, tapered by a Hann window over
    the padded band (:func:`_taper`), here towards the constant `mean` rather
    than towards 0 (:func:`_view_mean`).  ``color_space="srgb"`` encodes the views
    first (:func:`lfbench.core.imaging.srgb_encode`; the toolbox with
    linearizeInput = false).  Each frequency's N x C data is contiguous for the
    solve; a few views are padded and transformed at a time so that no padded copy
    of the light field is held (the chunk of :func:`working_memory_bytes`).
    """
    N, H, W, C = views.shape
    f = frame
    taper = None
    if params.window == "hann":
        taper = (_taper(H, f.top, f.bottom)[:, None] * _taper(W, f.left, f.right)[None, :]).astype(np.float32)
    spec = np.empty((f.Hp, f.Wr, N, C), dtype=np.complex64)
    chunk = _fft_chunk(N, f, C, params)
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


@dataclass(frozen=True)
class _LayerSystem:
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
    gram: str  # one of GRAMS
    lambdas: tuple
    n_views: int

    @property
    def n_rows(self) -> int:
        """Rows of the half spectrum to solve: with a real Gram, wy >= 0 only (each paired with -wy)."""
        return self.fy.size // 2 + 1 if self.gram == "real" else self.fy.size

    def gamma(self, a: int, b: int) -> np.ndarray:
        """Diagonal of Gamma (Eq. 3) for rows a..b-1."""
        return regulariser(self.fy[a:b], self.fx, self.d, self.lambdas, self.n_views)


def _layer_system(d: np.ndarray, pos: np.ndarray, grid: tuple[int, int], frame: _Frame, lambdas) -> _LayerSystem:
    """Phase tables of A^H (Eq. 2) and, on a rectangular `grid` of positions `pos`, the Gram factors."""
    fy = sfft.fftfreq(frame.Hp)
    fx = sfft.rfftfreq(frame.Wp)
    N = pos.shape[0]
    EyH = _phase_table(fy, d, pos[:, 0])
    ExH = _phase_table(fx, d, pos[:, 1])
    Gy = Gx = None
    gram = "general"
    S, T = grid
    if _separable(pos, S, T):
        # G[k, l] = sum_i exp(2 pi i wy u_i (d_l - d_k)) * sum_j exp(2 pi i wx t_j (d_l - d_k)).
        Gy = _gram_axis(fy, pos.reshape(S, T, 2)[:, 0, 0], d)  # (Hp, K, K)
        Gx = _gram_axis(fx, pos.reshape(S, T, 2)[0, :, 1], d)  # (Wr, K, K)
        # Views symmetric about the origin make G real (imaginary parts cancel pairwise):
        # then one real solve with 2C right-hand sides replaces a complex one (4x fewer flops).
        gram = "complex"
        if np.abs(Gy.imag).max() <= 1e-9 * N and np.abs(Gx.imag).max() <= 1e-9 * N:
            gram = "real"
            Gy, Gx = Gy.real, Gx.real
    return _LayerSystem(d, fy, fx, EyH, ExH, Gy, Gx, gram, lambdas, N)


def _solve_rows_real(system: _LayerSystem, spec: np.ndarray, out: np.ndarray, a: int, b: int) -> None:
    """Eq. 2 with a real Gram for rows a..b-1 (wy >= 0) and their mirror rows -wy, into `out`.

    G(-wy, wx) = G(wy, wx), so one factorisation serves 4C real right-hand sides:
    the real and imaginary parts of A^H V at both rows.  Batched over the block (no
    per-frequency loop); the arrays alive at each stage are those that
    :func:`block_bytes_per_frequency` counts for ``"real"``.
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


def _solve_rows_complex(system: _LayerSystem, spec: np.ndarray, out: np.ndarray, a: int, b: int) -> None:
    """Eq. 2 with a complex Gram (separable, or formed from A^H for "general") for rows a..b-1, into `out`.

    Batched over the block; the arrays alive at each stage are those that
    :func:`block_bytes_per_frequency` counts for ``"complex"`` / ``"general"``.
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


def _solve_layers(system: _LayerSystem, spec: np.ndarray, params: FDLParams) -> np.ndarray:
    """L of Eq. 2 at every frequency: ``(Hp, Wr, K, C)`` complex64 (ComputeFDL_cpu.m's freqBlockSz loop).

    Frequency blocks of rows bound the memory (:func:`solve_block_rows`); numpy
    releases the GIL in the batched products and LAPACK calls, so `workers`
    threads share the blocks.
    """
    Hp, Wr, N, C = spec.shape
    K = system.d.size
    out = np.empty((Hp, Wr, K, C), dtype=np.complex64)
    rows = solve_block_rows(system.n_rows, Wr, N, K, C, params.max_block_bytes // params.workers, system.gram)
    solve = _solve_rows_real if system.gram == "real" else _solve_rows_complex
    blocks = [(a, min(system.n_rows, a + rows)) for a in range(0, system.n_rows, rows)]
    if params.workers > 1 and len(blocks) > 1:
        with ThreadPoolExecutor(params.workers) as pool:
            list(pool.map(lambda ab: solve(system, spec, out, *ab), blocks))
    else:
        for a, b in blocks:
            solve(system, spec, out, a, b)
    return out


def build_layers(views: np.ndarray, view_coords: np.ndarray, disparities, params: FDLParams) -> FDLState:
    """Construct the FDL (Eq. 2-3) from ``(S, T, H, W, C)`` views at ``(S, T, 2)`` positions.

    Steps: the inputs checked and the memory they need
    (:func:`working_memory_bytes`) against the memory available, before
    anything large is allocated; the constant m (:func:`_view_mean`); the view
    spectra V of Eq. 1 (:func:`_view_spectra`), the matrices of Eq. 2 shared by
    all frequencies (:func:`_layer_system`), the regularised solve per block of
    frequencies (:func:`_solve_layers`).
    """
    views, coords, d = _checked_inputs(views, view_coords, disparities)
    S, T, H, W, C = views.shape
    N = S * T
    origin = coords.mean(axis=0)
    pos = coords - origin  # (u_v, t_v) of Eq. 1
    _check_layer_reach(d, pos, (H, W), "disparities")
    _check_memory(S, T, H, W, d.size, C, params)
    _warn_if_degenerate(d, pos)
    frame = _Frame.padded(H, W, params.pad)
    mean = _view_mean(views, params.color_space)
    spec = _view_spectra(views.reshape(N, H, W, C), frame, mean, params)
    system = _layer_system(d, pos, (S, T), frame, params.lambdas)
    layers = _solve_layers(system, spec, params)
    return FDLState(
        spectra=layers,
        disparities=d,
        origin=origin,
        image_shape=(H, W),
        padded_shape=(frame.Hp, frame.Wp),
        offset=(frame.top, frame.left),
        mean=mean,
        color_space=params.color_space,
        workers=params.workers,
    )


def _checked_inputs(views, view_coords, disparities) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The views as float32 ``(S, T, H, W, C)``, the positions ``(S T, 2)`` and the layer disparities ``(K,)``.

    ValueError naming the argument for a wrong shape, a non-finite value or
    more than :data:`MAX_LAYERS` layers (the views' finiteness is checked by
    :func:`_view_mean`, which reads them anyway).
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


def _view_mean(views: np.ndarray, color_space: str) -> np.ndarray:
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
    total = np.mean(views, axis=tuple(range(views.ndim - 1)), dtype=np.float64)
    if not np.isfinite(total).all():
        raise ValueError("fdl: views contain NaN or Inf values")
    m = total.astype(np.float32)
    return srgb_encode(m) if color_space == "srgb" else m


def _check_memory(S: int, T: int, H: int, W: int, K: int, C: int, params: FDLParams) -> None:
    """ValueError, before anything is allocated, when :func:`working_memory_bytes` exceeds the available memory."""
    need = working_memory_bytes(S, T, H, W, K, C, params)
    avail = _available_bytes()
    if avail is not None and need > avail:
        gib = 2.0**30
        raise ValueError(
            f"fdl: {K} layers (n_layers / layers) of {S}x{T} views of {H}x{W} px with pad={params.pad} and "
            f"max_block_bytes={params.max_block_bytes} need about {need / gib:.3g} GiB of working memory, but only "
            f"{avail / gib:.3g} GiB is available; use fewer layers, smaller blocks or a smaller light field"
        )


# --------------------------------------------------------------- memory
def block_bytes_per_frequency(n_views: int, n_layers: int, n_channels: int, gram: str = "real") -> int:
    """Peak bytes per frequency (per solved row x column) of one block of the solve.

    The largest of the stages of :func:`_solve_rows_real` and
    :func:`_solve_rows_complex`, every array alive at that stage counted (N
    views, K layers, C channels):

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
    float32 input is 7.74 GiB, under 8 GiB.  Measured once on
    that case (random views, 2 workers): traced peak 4456.5 MiB against the
    4457.1 MiB estimate, peak RSS of the whole process 7.8 GiB (input and
    interpreter included), build 27.9 s on the shared 2 cores.
    """
    p = params or FDLParams()
    N, K, C = S * T, n_layers, n_channels
    frame = _Frame.padded(H, W, p.pad)
    Hp, Wp, Wr = frame.Hp, frame.Wp, frame.Wr
    spectra = Hp * Wr * N * C * 8
    layers = Hp * Wr * K * C * 8
    tables = (Hp + Wr) * K * N * 8
    table_chunk = 2 * 8 * min(max(Hp, Wr) * K * N, max(_TABLE_CHUNK, K * N))  # phase + cos/sin
    gram_tables = (Hp + Wr) * K * K * 16
    gram_chunk = 2 * 8 * max(Hp, Wr) * K * K
    chunk = _fft_chunk(N, frame, C, p)
    taper = 12 * Hp * Wp if p.window == "hann" else 0  # float32 taper, built in float64
    fft = taper + chunk * _fft_bytes_per_view(frame, C, p)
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


def _fft_bytes_per_view(frame: _Frame, C: int, p: FDLParams) -> int:
    """One view in the FFT stage: padded float32 and its rfft2 complex64; with sRGB, the
    encoding (its input clipped, a mask and the encoded copy) and the encoded copy while padding."""
    H, W, Hp, Wp = frame.H, frame.W, frame.Hp, frame.Wp
    b = Hp * Wp * C * 4 + Hp * (Wp // 2 + 1) * C * 8
    if p.color_space == "srgb":
        b = max(b, 9 * H * W * C, 4 * H * W * C + Hp * Wp * C * 4)
    return b


def _fft_chunk(N: int, frame: _Frame, C: int, p: FDLParams) -> int:
    """Views padded and transformed at once: within max_block_bytes, at least one."""
    return int(min(N, max(1, p.max_block_bytes // _fft_bytes_per_view(frame, C, p))))


# -------------------------------------------------------------- render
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
    weights = np.empty((Hr, Wr, 1, K), dtype=np.complex64)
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
    img = img[top : top + H, left : left + W] + state.mean  # m + the layers' sum: Eq. 4 on V - m
    if state.color_space == "srgb":
        img = srgb_decode(img)
    return np.ascontiguousarray(img, dtype=np.float32)


@register_method("fdl", params=FDLParams, needs="optional", summary="Fourier Disparity Layers (Le Pendu et al., TIP 2019)")
class FDL:
    """Fourier Disparity Layers: ``prepare`` builds the layers (Eq. 2-3), ``render`` refocuses (Eq. 4).

    ``prepare`` uses the views and the disparity range (not the request's
    focus, aperture or centre), so one state serves every render of the same
    light field.  It uses the centre disparity only for the layers' range
    (:func:`layer_disparities`), so it runs with each disparity source: with
    ground truth its rows are "FDL - GT", with an estimate plain "FDL"; with
    ``layers`` or ``disparity_range`` given it needs none.
    """

    def prepare(self, lf, request, params: FDLParams) -> FDLState:
        d = layer_disparities(lf, params, None if request is None else request.disparity)
        return build_layers(lf.views, lf.view_coords, d, params)

    def render(self, state: FDLState, request, params: FDLParams) -> np.ndarray:
        return render_layers(
            state, focus=request.focus, radius=request.aperture, centre=request.centre, aperture=params.aperture
        )
