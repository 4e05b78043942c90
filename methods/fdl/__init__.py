"""fdl, fdl_tuned - Fourier Disparity Layers (FDL): refocusing from layers built in the Fourier domain.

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
numbers (1)-(5) are this package's own, the toolbox files named are where each
fact was read).  A point at pixel k of the reference (origin o = mean view
position, as the toolbox's ``ScaleParams.m`` centres it) appears in view v at
``k - (v - o) d``; a layer L_k of disparity d_k therefore contributes
``L_k(x + (v - o) d_k)`` to view v and, with numpy's FFT sign,

    V_v(w) = sum_k exp(+2 pi i d_k (wy u_v + wx t_v)) L_k(w),     (u_v, t_v) = v - o   (1)

with w = (wy, wx) in cycles per pixel.  Where each step is:

* Eq. 1's V, the views padded, windowed and transformed less their mean m:
  :mod:`.spectra`;
* Eq. 2-3, the regularised least squares per frequency (``ComputeFDL_cpu.m``
  with its active "infinite camera plane" second-order view regulariser) and
  its compiled kernel: :mod:`.solve`; its memory: :mod:`.memory`;
* Eq. 4, the refocus (``RenderHalfFT_cpu.m``) and its compiled disk sum: :mod:`.render`;
* Eq. 5, the toolbox's calibration of the layer disparities
  (``CalibrateFDL_UVD_cpu.m``): :mod:`.calibration`;
* where the layers lie and the build: :mod:`.layers`; the parameters: :mod:`.params`.

The views enter Eq. 1-2 less a constant m (per channel, the mean of the views;
of their sRGB encoding with ``color_space="srgb"``), which Eq. 4 adds back.  A
constant is the same image after every shift and every normalised aperture,
so the model is unchanged, but the ridge lam1' of Eq. 3 (a gain 1 / (1 + 0.005
lam1) at DC) and the taper of the padded band (which mixes the constant into
the layers at the frequencies next to DC) then act on the deviation from m
only: a constant light field comes back exactly, at every level, focus and
aperture.  The toolbox does not remove it; on the whole signal the ridge and
the taper would scale a constant field by up to 1 +- 1e-2 (layers away from
d = 0 with the taper, depending on focus and aperture).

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
constant m removed from the views of the construction (above; the
calibration sees the views as the toolbox does); the padded size rounded up
to a fast FFT size (:meth:`.spectra.Frame.padded`, a few pixels more on the
far sides); the view positions known (``fixed_UV``) rather than calibrated
with the disparities; numpy's random generator for the toolbox's ``rng(0)``.
The demo's ``crop = [1 1 1 1]`` (line 18) trims its Lytro views and is not a
parameter of the method.

lfbench's tuned setting, :data:`TUNED_PARAMS` (the method ``fdl_tuned``)
-----------------------------------------------------------------------
``layer_source="disparity"`` (20 layers uniform over the disparity source's
range) and ``lambdas=(1, 1e-4)`` ((0.01, 0.01) before, chosen on the
hand-written test scenes).  The lambdas are chosen by
``lfbench tune fdl_lambdas`` on the dev scenes (the ``dev`` suite, never a test
scene; :mod:`lfbench.evaluate.tuning`): the best mean PSNR over
{10, 1, 0.1, 0.01, 0.001} x {0.1, 0.01, 0.001, 0.0001} against the thin-lens reference
(ground-truth disparity, the dev HCI group at alpha_s 2 and 4), the current
value kept within 0.1 dB of the best.  The lam1 term of Eq. 3 is a ridge that
shrinks every layer combination: for a single layer (and nearly so at low
frequencies, where the layers' columns of A coincide) the gain is
1 / (1 + 0.005 lam1), a 0.5 % loss at lam1 = 1 of the deviation from m (the
toolbox loses it on the whole signal, its renders normalising the aperture's
transform to 1 at DC, not the layers).  ``tests/test_fdl.py`` holds both
lambdas on uniform layers: a plane at d_F, the views of an occluding disk and
of the rendered "planes" scene (worst view 35 dB tuned, 32 dB at the toolbox's
lambdas), a dense 9x9 grid against the registered ``sas``.

The calibrated layers are not uniform: they gather at the disparities the
views hold and spread around them, and layers the views do not pull in stay
near their start (``linspace(0, 10)`` in normalised positions).  Against
dense shift-and-sum of the full grid (the paper's protocol, rho_A half the
grid, ``lfbench.evaluate.bench.two_plane_lightfield`` at 128 px, 96 px for
17x17), default vs tuned PSNR at the middle focus / at d_max: 5x5 from 9x9
(d = +-2) 46.3 / 49.2 vs 48.0 / 43.3 dB; 3x3 from 9x9 (d = +-4) 41.1 / 37.6
vs 38.0 / 34.7 dB; 5x5 from 17x17 (d = +-4) 45.8 / 42.2 vs 43.4 / 37.3 dB.
The calibration (100-500 iterations of a batch of 4096 frequencies) is the
cost of the default: its build takes several times the tuned one; the render
costs the same at both.  On a grid symmetric about its centre each fit of the
calibration runs compiled (:mod:`.calibration_kernel`, blocks of frequencies
with one Cholesky factorisation per frequency of the block, the same float32
arithmetic as the numpy reference that ``LFBENCH_JIT=0`` runs).

Parameters: :class:`FDLParams` (``fdl``), :class:`FDLTunedParams` (``fdl_tuned``).
"""

from __future__ import annotations

import numpy as np

from lfbench.ops.aperture import Aperture
from lfbench.refocusing.registry import register_method

from .calibration import TOOLBOX_CALIBRATION, Calibration, CalibrationSettings, calibrate_layers
from .layers import FDLState, build_layers, check_blocks, layer_disparities
from .memory import GRAMS, block_bytes_per_frequency, min_block_bytes, solve_block_rows, working_memory_bytes
from .params import (
    LAYER_SOURCES, MAX_BLOCK_BYTES, MAX_LAMBDA, MAX_LAYERS, MAX_PAD, MAX_WORKERS, TOOLBOX_LAMBDAS, TUNED_PARAMS,
    DegenerateLayersWarning, FDLParams, FDLTunedParams,
)
from .render import render_layers
from .solve import regulariser

__all__ = [
    "FDLParams",
    "FDLTunedParams",
    "FDLState",
    "TOOLBOX_LAMBDAS",
    "TOOLBOX_CALIBRATION",
    "TUNED_PARAMS",
    "LAYER_SOURCES",
    "MAX_LAYERS",
    "MAX_LAMBDA",
    "MAX_PAD",
    "MAX_BLOCK_BYTES",
    "MAX_WORKERS",
    "Calibration",
    "CalibrationSettings",
    "calibrate_layers",
    "GRAMS",
    "block_bytes_per_frequency",
    "FDL",
    "FDLTuned",
    "DegenerateLayersWarning",
    "layer_disparities",
    "build_layers",
    "render_layers",
    "solve_block_rows",
    "min_block_bytes",
    "check_blocks",
    "working_memory_bytes",
    "regulariser",
]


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

    #: whether, given no disparity, layer_source="disparity" spreads the layers over the views' own range
    #: (:func:`.layers.layer_disparities`) instead of refusing
    ranges_from_views = False

    def prepare(self, lf, request, params: FDLParams) -> FDLState:
        check_blocks(lf, params)  # before any work: a block smaller than FDL's smallest is refused
        disparity = None if request is None else request.disparity
        if disparity is None and params.layer_source == "disparity" and params.layers is None \
                and params.disparity_range is None and not self.ranges_from_views:
            raise ValueError("fdl takes no disparity (it calibrates its layers from the views): for "
                             "layer_source='disparity' use the method 'fdl_tuned', or pass disparity_range=(dmin, dmax)")
        d = layer_disparities(lf, params, disparity)
        return build_layers(lf.views, lf.view_coords, d, params)

    def render(self, state: FDLState, request, params: FDLParams) -> np.ndarray:
        return render_layers(
            state, focus=request.focus, radius=request.aperture, centre=request.centre, aperture=Aperture.of(params)
        )


@register_method("fdl_tuned", params=FDLTunedParams, needs="optional",
                 summary="FDL with lfbench's tuned setting: lambdas (1, 1e-4), layers over the disparity source's range")
class FDLTuned(FDL):
    """The "FDL (tuned)" row: the same build and render, the layers spread over the request's disparity range
    (ground truth: "FDL (tuned) - GT"; an estimate: "FDL (tuned)"; none: the range a coarse plane sweep of the
    views finds), with the regularisation lfbench chose."""

    ranges_from_views = True
