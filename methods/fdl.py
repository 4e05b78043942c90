"""Fourier Disparity Layers (FDL): refocusing from layers built in the Fourier domain.

Implements M. Le Pendu, C. Guillemot and A. Smolic, "A Fourier Disparity Layer
Representation for Light Fields", IEEE Trans. Image Processing 28(11), 2019
(doi:10.1109/TIP.2019.2922099), the "FDL [11]" competitor of Alain & Smolic
(ICME-W 2021), who ran "the Matlab implementation provided by the authors with
the recommended parameters".  Written from the paper and from the facts of the
authors' toolbox (LEPENDUM/FDL-Toolbox: ``Demo/Demo_FDL_Simple.m``,
``Calibration/CalibrateFDL_UVD_cpu.m``, ``Calibration/ScaleParams.m``,
``FDL_Construction/ComputeFDL_cpu.m``, ``Render/RenderHalfFT_cpu.m``,
``utils/padImgs.m``, ``utils/GenerateWindowIntensity.m``); no code is taken from it.

Model (the paper's layer model in lfbench's sign convention; the equation
numbers (1)-(5) are this file's own, the toolbox files named are where each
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
returned a constant field scaled by 1 - 5e-5 (one layer, lambdas (0.01, 0.01), no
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

Layer disparities (``Demo_FDL_Simple.m:67-74``): the toolbox does not spread
the layers over a given range; it calibrates them from the views
(``CalibrateFDL_UVD_cpu.m``, Eq. 5 of :func:`calibrate_layers`) and builds the
layers at the disparities found.  The calibration never reads a disparity
map, so by default the request's disparity (ground truth or an estimate) is
not used and "FDL - GT" equals "FDL"; ``layer_source="disparity"`` spreads them
uniformly over the request's disparity range instead.

Defaults: the toolbox demo's (``Demo/Demo_FDL_Simple.m``, line numbers)
-----------------------------------------------------------------------
* numLayers = 20 (36): ``n_layers = 20``;
* the layers calibrated from the views, CalibrateFDL_UVD (70-74) with
  lambdaCalib = 1 (33): ``layer_source = "views"``, :data:`TOOLBOX_CALIBRATION`;
* lambdaConstruct_L2 = 1, lambdaConstruct_2ndOrderView = 0.1 (34-35, passed to
  ComputeFDL at 80-82; ``ComputeFDL_cpu.m:72-76`` takes [1, 1] when none is
  given): ``lambdas = TOOLBOX_LAMBDAS``;
* padType = 'symmetric' (19), padSizeX = padSizeY = 15 (21-22): ``pad = 15``,
  symmetric;
* Windowing = true (20): a Hann window over the padded band
  (``BorderParams.m:53``, ``GenerateWindowIntensity.m:30-37``): ``window = "hann"``;
* linearizeInput = true (23; BT.709-decoded PNGs, 44-46): the linear values,
  ``color_space = "linear"`` (lfbench's views are linear).

Kept departures from the toolbox, each documented where it is made: the
constant m removed before the construction (above; not before the
calibration, which sees the views as the toolbox does); the padded size
rounded up to a fast FFT size (:func:`_Frame.padded`, a few pixels more on
the far sides); the view positions known (``fixed_UV``) rather than
calibrated with the disparities; numpy's random generator for the toolbox's
``rng(0)``.  The demo's ``crop = [1 1 1 1]`` (line 18) trims its Lytro views
and is not a parameter of the method.

lfbench's tuned setting, :data:`TUNED_PARAMS`
---------------------------------------------
The defaults before the toolbox's: ``layer_source="disparity"`` (20 layers
uniform over the disparity source's range) and ``lambdas=(0.01, 0.01)``.
The lam1 term of Eq. 3 is a ridge that shrinks every layer combination: for
a single layer (and nearly so at low frequencies, where the layers' columns
of A coincide) the gain is 1 / (1 + 0.005 lam1), a 0.5 % loss at lam1 = 1 of
the deviation from m (the toolbox loses it on the whole signal, its renders
normalising the aperture's transform to 1 at DC, not the layers).  Measured
(``tests/test_fdl.py``, uniform layers), lambdas (0.01, 0.01) vs TOOLBOX_LAMBDAS:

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

The calibrated layers are not uniform: they gather at the disparities the
views hold and spread around them, and layers the views do not pull in stay
near their start (``linspace(0, 10)`` in normalised positions).  Against
dense shift-and-sum of the full grid (the paper's protocol, rho_A half the
grid, ``lfbench.evaluate.bench.two_plane_lightfield`` at 128 px, 96 px for
17x17), default vs tuned PSNR at the middle focus / at d_max: 5x5 from 9x9
(d = +-2) 46.3 / 49.2 vs 48.0 / 43.3 dB; 3x3 from 9x9 (d = +-4) 41.1 / 37.6
vs 38.0 / 34.7 dB; 5x5 from 17x17 (d = +-4) 45.8 / 42.2 vs 43.4 / 37.3 dB.
The calibration is the cost: about 100 ms an iteration of 4096 frequencies on
this project's 2-core machine, 100-500 iterations, so 10-20 s for those
cases; 5x5 x 512^2: build 12.3 s with it against 1.8 s tuned, 9x9 x 512^2:
36.6 s against 4.8 s (measured on a loaded machine; render 0.1-0.2 s at both).

Parameters (:class:`FDLParams`)
-------------------------------
n_layers : int = 20
    Number of layers (toolbox demo: 20); 1 to :data:`MAX_LAYERS`.
layers : tuple of float or None
    Explicit layer disparities (overrides everything below), 1 to
    :data:`MAX_LAYERS` of them.
disparity_range : (dmin, dmax) or None
    ``n_layers`` uniform over this range (overrides ``layer_source``).
layer_source : "views" | "disparity"
    Where the layers come from otherwise: ``"views"`` (default), the
    toolbox's calibration (:func:`calibrate_layers`); ``"disparity"``, uniform
    over the range of the request's disparity, else of the light field's
    centre disparity (then required).  Whatever their source, no layer may
    move by more than the image between the origin and the farthest view
    (``max |d_k| max |v - o| <= max(H, W)``, the rule the refocus stage applies
    to d_F).
lambdas : (lam1, lam2) = TOOLBOX_LAMBDAS = (1, 0.1)
    Regularisation of Eq. 3, each at most :data:`MAX_LAMBDA`.  lam1 > 0 keeps
    Eq. 2 positive definite.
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
    :func:`block_bytes_per_frequency`, :func:`working_memory_bytes`); also the
    bound of a block of the calibration's batches.
    Toolbox: freqBlockSz = 4096 frequencies.  17x17 views of 1024^2 with 20
    layers: 4.35 GiB besides the 3.39 GiB input (7.74 GiB, under 8 GiB; the
    light field's disparity/depth arrays are the caller's and not counted).
    :func:`build_layers` refuses, before allocating, a build whose
    :func:`working_memory_bytes` exceed the memory available.
workers : int = 2
    Threads for scipy.fft, for the frequency blocks of the solve and for the
    per-layer aperture weights of the render (numpy/LAPACK release the GIL);
    at most :data:`MAX_WORKERS`.
"""

from __future__ import annotations

import warnings
from types import MappingProxyType
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, replace

import numpy as np
import scipy.fft as sfft

from lfbench.core.imaging import srgb_decode, srgb_encode
from lfbench.core.validate import choice, integer
from lfbench.core.memory import available_bytes as _available_bytes
from lfbench.ops import jit
from lfbench.ops.linalg import solve_spd
from lfbench.ops.aperture import SHAPES, Aperture, jinc
from lfbench.refocusing.registry import register_method

__all__ = [
    "FDLParams",
    "FDLState",
    "TOOLBOX_LAMBDAS",
    "TOOLBOX_CALIBRATION",
    "TUNED_PARAMS",
    "LAYER_SOURCES",
    "Calibration",
    "CalibrationSettings",
    "calibrate_layers",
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


#: The FDL-Toolbox demo's construction lambdas (``Demo/Demo_FDL_Simple.m:34-35``:
#: lambdaConstruct_L2 = 1, lambdaConstruct_2ndOrderView = 0.1), the defaults.
TOOLBOX_LAMBDAS = (1.0, 0.1)

#: Where the layers come from when neither ``layers`` nor ``disparity_range`` is given:
#: "views" calibrates them from the views as the toolbox does (:func:`calibrate_layers`),
#: "disparity" spreads them uniformly over the request's (or the light field's) disparity range.
LAYER_SOURCES = ("views", "disparity")

#: lfbench's tuned setting, the defaults before the toolbox's: uniform layers over the
#: disparity source's range and lambdas (0.01, 0.01) (see the module docstring).
#: ``lfbench.refocus(lf, "fdl", ..., **TUNED_PARAMS)`` is the "FDL (tuned)" row.
TUNED_PARAMS = MappingProxyType({"layer_source": "disparity", "lambdas": (0.01, 0.01)})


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
    layer_source: str = "views"  # the toolbox's calibration; "disparity": uniform over the request's disparity range
    lambdas: tuple = TOOLBOX_LAMBDAS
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
        choice("layer_source", self.layer_source, LAYER_SOURCES)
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
    """Layer disparities: explicit ``layers``, else ``n_layers`` over ``disparity_range``, else from ``layer_source``.

    ``layer_source="views"`` (default): the toolbox's calibration from the
    views (:func:`calibrate_layers`), which never reads a disparity map, so
    `disparity` is not used.  ``"disparity"``: uniform over the range of the
    given `disparity` map (the request's: ground truth or an estimate), else
    of the light field's centre disparity.  ``disparity_range`` spreads them
    uniformly over it whatever the source.  Each layer must move by at most
    the image between the origin and the farthest view
    (:func:`_check_layer_reach`), the rule the refocus stage applies to d_F.
    """
    if params.layers is not None:
        d, source = np.asarray(params.layers, dtype=np.float64), "layers"
    elif params.disparity_range is None and params.layer_source == "views":
        d, source = calibrate_layers(lf.views, lf.view_coords, params).disparities, "the calibration from the views"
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
                "disparity_range=(dmin, dmax), layers=(d_1, ..., d_K) or layer_source='views'"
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


@jit.compiled(fastmath={"reassoc", "contract", "nsz"})
def _real_rows_kernel(Gy, Gx, gamma, EyH, ExH, spec, out, a, b, failed):
    """:func:`_solve_rows_real`, one frequency at a time: Eq. 2 with no (R, Wr, K, K) or (R, Wr, K, N) temporaries.

    Per (row i, column j): G = Gy[i] * Gx[j] + diag(gamma) (float64), its
    Cholesky factor (G is A^H A + Gamma, symmetric positive definite), and for
    row i and its mirror -i the right-hand sides A^H V (complex, in float32
    as the reference's complex64 product), both solved by the one
    factorisation in float64.  Not :func:`lfbench.ops.linalg.solve_spd`: that
    needs the (R, Wr, K, K) Grams built first, the temporaries this avoids.  A pivot that is not
    positive and finite marks ``failed[i - a, j]`` (the caller solves those
    by LU); their outputs are left unwritten.
    """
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


def _solve_rows_real_compiled(system: _LayerSystem, spec: np.ndarray, out: np.ndarray, a: int, b: int) -> None:
    """:func:`_solve_rows_real` by :func:`_real_rows_kernel` (lfbench.ops.jit; the numpy function is its reference).

    Frequencies whose Gram does not factorise (not positive definite in
    float64; never seen: Gamma > 0) are solved again by the reference's LU,
    row by row.
    """
    failed = np.zeros((b - a, spec.shape[1]), np.bool_)
    _real_rows_kernel(system.Gy, system.Gx, system.gamma(a, b), system.EyH, system.ExH, spec, out, a, b, failed)
    for r in np.flatnonzero(failed.any(axis=1)):
        _solve_rows_real(system, spec, out, a + int(r), a + int(r) + 1)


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
    threads share the blocks.  A real Gram (views symmetric about their mean,
    every rectangular grid lfbench renders) is solved by the compiled
    :func:`_real_rows_kernel` (lfbench.ops.jit; per frequency, Cholesky;
    ``LFBENCH_JIT=0`` runs the batched numpy reference): measured at 5x5 x 512^2
    (83.5k systems of 20 layers, one thread) 1.25-2.9 s (median 1.5) -> 0.76-0.97 s, the
    image within 1e-4 of the reference (tested; near-singular Grams are held to
    a float64 solve instead, as both float32 paths then differ).  What bounds
    it: A^H V, 2 x 20 x 25 x 3 complex products per frequency, about 2 GFlop.
    """
    Hp, Wr, N, C = spec.shape
    K = system.d.size
    out = np.empty((Hp, Wr, K, C), dtype=np.complex64)
    rows = solve_block_rows(system.n_rows, Wr, N, K, C, params.max_block_bytes // params.workers, system.gram)
    if system.gram == "real":
        solve = _solve_rows_real_compiled if jit.enabled() else _solve_rows_real
    else:
        solve = _solve_rows_complex
    blocks = [(a, min(system.n_rows, a + rows)) for a in range(0, system.n_rows, rows)]
    _on_workers(params.workers, lambda ab: solve(system, spec, out, *ab), blocks)
    return out


def _on_workers(workers: int, fn, items) -> None:
    """``fn(x)`` for every x of ``items``, on ``workers`` threads when there are several of both (numpy,
    scipy.special, the FFT and the compiled kernels release the GIL), else in order on this thread."""
    items = list(items)
    if workers > 1 and len(items) > 1:
        with ThreadPoolExecutor(workers) as pool:
            list(pool.map(fn, items))
    else:
        for x in items:
            fn(x)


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
    C = views.shape[-1]
    if views.flags.c_contiguous:
        # column sums of rows of W C values in float64 (numpy vectorises a reduction along axis 0), then the
        # W pixels folded: 0.11 s -> 0.016 s at 5x5 x 512^2 against np.mean over the leading axes (the same
        # float64 sums in another order); a strided input is not copied for it
        rows = views.reshape(-1, views.shape[-2] * C)  # (S T H, W C)
        total = rows.sum(axis=0, dtype=np.float64).reshape(-1, C).sum(axis=0) / (views.size // C)
    else:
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


# --------------------------------------------------------- calibration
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
    p_v = wy u_v + wx t_v: Z is optimal, so its change drops out).

    The calibration never reads a disparity map.  Memory: the luma views and
    their spectra, a third of the build's spectra for RGB, are freed before
    the build; :func:`working_memory_bytes` of the build, which bounds them,
    is checked first.  ValueError for views at a single position (no
    parallax to calibrate from) or for a light field without non-zero frequencies.
    """
    views, coords, _ = _checked_inputs(views, view_coords, [0.0])
    S, T, H, W, C = views.shape
    K = params.n_layers
    _check_memory(S, T, H, W, K, C, params)
    pos = coords - coords.mean(axis=0)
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
    frame = _Frame.padded(H, W, params.pad)
    linear = replace(params, color_space="linear")  # the luma below is already in color_space
    spec = _view_spectra(_luma(views.reshape(N, H, W, C), params.color_space), frame, np.zeros(1, np.float32), linear)
    rows, cols = np.meshgrid(np.arange(frame.Hp), np.arange(frame.Wr), indexing="ij")
    usable = (cols > 0) | ((rows >= 1) & (rows <= frame.Hp // 2))  # one of each conjugate pair, no DC
    fy = sfft.fftfreq(frame.Hp)[rows[usable]]
    fx = sfft.rfftfreq(frame.Wp)[cols[usable]]
    if fy.size == 0:
        raise ValueError("fdl: the calibration needs an image with non-zero frequencies; pass layers= or disparity_range=")
    grid = None
    real_gram = False
    if _separable(pos, S, T):
        u, t = pos.reshape(S, T, 2)[:, 0, 0], pos.reshape(S, T, 2)[0, :, 1]
        grid = (u, t)
        real_gram = bool(np.allclose(np.sort(u), -np.sort(u)[::-1]) and np.allclose(np.sort(t), -np.sort(t)[::-1]))
    per_frequency = 64 * (N * K if grid is None else (S + T) * K + N) + 48 * K * K  # the arrays of one fit, generously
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
        _on_workers(state.workers, layer_weight, range(K))  # K whole-spectrum array operations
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
    float32 table, and one compiled pass per band of rows sums the layers.
    Measured at 5x5 x 512^2 (K = 20, 576 x 289 frequencies, 2 threads, the two
    paths alternated in one process): 0.093-0.114 s per render -> 0.046-0.053 s,
    of which the jinc table is about half and the sum (80 MB of layer spectra
    read) most of the rest.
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

    _on_workers(state.workers, layer, range(K))
    _on_workers(state.workers, band, range(len(bounds) - 1))
    return out


@jit.compiled
def _disk_sum_kernel(table, spectra, out, r0, r1):
    """``out[y, x, :] = sum_k table[k, |y|, x] spectra[y, x, k, :]`` for rows r0..r1, on the float32 (re, im)
    pairs of the complex arrays (``.view(np.float32)``: (Hp, Wr, K, 2C) and (Hp, Wr, 2C)); |y| is the row of
    -fy folded onto 0..Hp//2; float32, in the order k = 0..K-1 (the reference's products; its BLAS may sum
    in another order: RGB bit-identical, grey within 1.2e-7, measured).  RGB's six sums are kept in
    registers (twice as fast as the general loop, measured)."""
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


@register_method("fdl", params=FDLParams, needs="none",
                 summary="Fourier Disparity Layers (Le Pendu et al., TIP 2019) as its toolbox runs it: layers calibrated from the views")
class FDL:
    """Fourier Disparity Layers: ``prepare`` places (Eq. 5) and builds (Eq. 2-3) the layers, ``render`` refocuses (Eq. 4).

    ``prepare`` uses the views, not the request's focus, aperture or centre,
    so one state serves every render of the same light field.  As the
    toolbox, it calibrates the layers from the views and takes no disparity
    (``needs="none"``: its rows are plain "FDL"); ``layers`` or
    ``disparity_range`` place them explicitly.  lfbench's tuned setting, with
    the layers spread over a disparity source's range, is :class:`FDLTuned`.
    """

    def prepare(self, lf, request, params: FDLParams) -> FDLState:
        disparity = None if request is None else request.disparity
        if disparity is None and params.layer_source == "disparity" and params.layers is None \
                and params.disparity_range is None:
            raise ValueError("fdl takes no disparity (it calibrates its layers from the views): for "
                             "layer_source='disparity' use the method 'fdl_tuned', or pass disparity_range=(dmin, dmax)")
        d = layer_disparities(lf, params, disparity)
        return build_layers(lf.views, lf.view_coords, d, params)

    def render(self, state: FDLState, request, params: FDLParams) -> np.ndarray:
        return render_layers(
            state, focus=request.focus, radius=request.aperture, centre=request.centre, aperture=params.aperture
        )


@dataclass(frozen=True)
class FDLTunedParams(FDLParams):
    """:class:`FDLParams` with lfbench's tuned defaults (:data:`TUNED_PARAMS`): lambdas (0.01, 0.01), layers
    uniform over the disparity source's range."""

    layer_source: str = TUNED_PARAMS["layer_source"]
    lambdas: tuple = TUNED_PARAMS["lambdas"]


@register_method("fdl_tuned", params=FDLTunedParams, needs="optional",
                 summary="FDL with lfbench's tuned setting: lambdas (0.01, 0.01), layers over the disparity source's range")
class FDLTuned(FDL):
    """The "FDL (tuned)" row: the same build and render, the layers spread over the request's disparity range
    (ground truth: "FDL (tuned) - GT"; an estimate: "FDL (tuned)"), with the regularisation lfbench chose."""
