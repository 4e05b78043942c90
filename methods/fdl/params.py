"""FDL's parameters (:class:`FDLParams`, :class:`FDLTunedParams`), their bounds and the toolbox's presets."""

from __future__ import annotations

from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from lfbench.core.validate import choice, integer, is_real_number
from lfbench.ops.aperture import ALL_SHAPES, Aperture

__all__ = [
    "TOOLBOX_LAMBDAS", "LAYER_SOURCES", "TUNED_PARAMS", "DegenerateLayersWarning", "MAX_LAYERS", "MAX_LAMBDA",
    "MAX_PAD", "MAX_BLOCK_BYTES", "MAX_WORKERS", "FDLParams", "FDLTunedParams",
]

#: The FDL-Toolbox demo's construction lambdas (``Demo/Demo_FDL_Simple.m:34-35``:
#: lambdaConstruct_L2 = 1, lambdaConstruct_2ndOrderView = 0.1), the defaults.
TOOLBOX_LAMBDAS = (1.0, 0.1)

#: Where the layers come from when neither ``layers`` nor ``disparity_range`` is given:
#: "views" calibrates them from the views as the toolbox does (:func:`.calibration.calibrate_layers`),
#: "disparity" spreads them uniformly over the request's (or the light field's) disparity range.
LAYER_SOURCES = ("views", "disparity")

#: lfbench's tuned setting: uniform layers over the disparity source's range and lambdas
#: (1, 1e-4) (see the package docstring; (0.01, 0.01) before, chosen on test scenes), the lambdas chosen by ``lfbench tune fdl_lambdas``
#: on the dev scenes (:mod:`lfbench.evaluate.tuning`).
#: ``lfbench.refocus(lf, "fdl", ..., **TUNED_PARAMS)`` is the "FDL (tuned)" row.
TUNED_PARAMS = MappingProxyType({"layer_source": "disparity", "lambdas": (1.0, 1e-4)})


class DegenerateLayersWarning(UserWarning):
    """The layer system is degenerate (coincident layers, fewer views than layers):
    the regulariser, not the views, decides part of the solution."""


#: Stated caps of the parameters (the toolbox's demo: 20 layers, 15 px of padding); memory
#: is checked separately, before anything is allocated (:func:`.memory.working_memory_bytes`).
MAX_LAYERS = 256
MAX_LAMBDA = 1e6  # beyond it the layers are zero to float32 precision
MAX_PAD = 1024
MAX_BLOCK_BYTES = 2**48
MAX_WORKERS = 256


@dataclass(frozen=True)
class FDLParams:
    """The parameters of ``fdl``, the toolbox demo's defaults (``Demo/Demo_FDL_Simple.m``).

    Parameters
    ----------
    n_layers : int = 20
        Number of layers (toolbox demo: 20); 1 to :data:`MAX_LAYERS`.
    layers : tuple of float or None
        Explicit layer disparities (overrides everything below), 1 to
        :data:`MAX_LAYERS` of them.
    disparity_range : (dmin, dmax) or None
        ``n_layers`` uniform over this range (overrides ``layer_source``).
    layer_source : "views" | "disparity"
        Where the layers come from otherwise: ``"views"`` (default), the
        toolbox's calibration (:func:`.calibration.calibrate_layers`);
        ``"disparity"``, uniform over the range of the request's disparity, else
        of the light field's centre disparity (then required).  Whatever their
        source, no layer may move by more than the image between the origin and
        the farthest view (``max |d_k| max |v - o| <= max(H, W)``, the rule the
        refocus stage applies to d_F).
    lambdas : (lam1, lam2) = TOOLBOX_LAMBDAS = (1, 0.1)
        Regularisation of Eq. 3, each at most :data:`MAX_LAMBDA`.  lam1 > 0 keeps
        Eq. 2 positive definite.
    pad : int = 15
        Symmetric padding on each side before the FFT (toolbox: 15 px; at most
        :data:`MAX_PAD`), tapered by a Hann window over the padded band (towards m)
        and cropped after rendering.  The far sides get a few more pixels so that
        the FFT size is fast (scipy next_fast_len).
    window : "hann" | "none"
    color_space : "linear" | "srgb"
        Work on the linear values (default; the toolbox's linearizeInput = true,
        which BT.709-decodes its PNGs first) or on sRGB-encoded values (what the
        toolbox does with linearizeInput = false); the output is linear either way.
    aperture_shape, blades, rotation, inner, mask :
        The :class:`lfbench.Aperture` of Eq. 4, ``Aperture.of(params)`` (the request gives its radius rho_A):
        ``aperture_shape`` one of disk, polygon (``blades``, ``rotation``), square (``rotation``), ring
        (``inner``: inner radius / outer radius in [0, 1), 0 for every other shape) and mask (``mask``: an
        image file whose greyscale is the transmittance, ``""`` for every other shape; read and checked
        here).  Each enters Eq. 4 through its Fourier transform :meth:`lfbench.Aperture.fourier`.
    max_block_bytes : int = 256 MiB
        Working memory of the frequency blocks of the solve, all workers together,
        and of the chunk of views padded and transformed at once (see
        :func:`.memory.block_bytes_per_frequency`, :func:`.memory.working_memory_bytes`);
        also the bound of a block of the calibration's batches.  Toolbox:
        freqBlockSz = 4096 frequencies.  At least :func:`.memory.min_block_bytes` of the
        light field (``prepare`` refuses less, before any work): one row of the half spectrum
        per worker of the solve, one padded view of the FFT stage and, where the layers are
        calibrated, 128 frequencies of the calibration's fit (with 20 layers and 2 workers:
        0.67 MB for 5x5 views of 32^2, 4.3 MB where calibrated; 64 MB for 17x17 views of 1024^2).  17x17 views of 1024^2 with 20 layers:
        4.37 GiB besides the 3.39 GiB input (7.76 GiB, under 8 GiB; the light
        field's disparity/depth arrays are the caller's and not counted).
        :func:`.layers.build_layers` refuses, before allocating, a build whose
        working memory exceeds the memory available.
    workers : int = 2
        Threads for scipy.fft, for the frequency blocks of the solve and for the
        per-layer aperture weights of the render (numpy/LAPACK release the GIL);
        at most :data:`MAX_WORKERS`.
    """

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
    inner: float = 0.0
    mask: str = ""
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
        _check_aperture(self)
        integer("max_block_bytes", self.max_block_bytes, 1, MAX_BLOCK_BYTES)
        integer("workers", self.workers, 1, MAX_WORKERS)


@dataclass(frozen=True)
class FDLTunedParams(FDLParams):
    """:class:`FDLParams` with lfbench's tuned defaults (:data:`TUNED_PARAMS`): lambdas (1, 1e-4), layers
    uniform over the disparity source's range."""

    layer_source: str = TUNED_PARAMS["layer_source"]
    lambdas: tuple = TUNED_PARAMS["lambdas"]


#: The aperture fields of the parameters that :class:`lfbench.Aperture` checks.
_APERTURE_FIELDS = ("inner", "mask", "blades", "rotation")


def _check_aperture(p: FDLParams) -> None:
    """Build the :class:`lfbench.Aperture` the parameters name (reading a mask image), its ValueError
    prefixed with the field it refuses (of :data:`_APERTURE_FIELDS`, the one its message names first)."""
    choice("aperture_shape", p.aperture_shape, ALL_SHAPES)
    if isinstance(p.inner, (bool, np.bool_)) or not is_real_number(p.inner):
        raise ValueError(f"inner must be a number in [0, 1) (the ring's inner radius / outer radius), "
                         f"got {type(p.inner).__name__} {_shown(p.inner)}")
    if not isinstance(p.mask, str):
        raise ValueError(f'mask must be an image path (a str, "" for none), got {type(p.mask).__name__} {_shown(p.mask)}')
    try:
        Aperture.of(p)
    except ValueError as e:
        text = str(e)
        named = [(text.find(f), f) for f in _APERTURE_FIELDS if f in text]
        raise ValueError(f"{min(named)[1] if named else 'aperture_shape'}: {text}") from None


def _shown(value) -> str:
    """`value`'s repr on one line, at most 60 characters (an array prints on several)."""
    return " ".join(repr(value).split())[:60]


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
