"""FDL's layers: where they lie (explicit, uniform over a range, or calibrated) and their construction (Eq. 2-3).

:func:`layer_disparities` places the layers (``Demo_FDL_Simple.m:67-74``: the
toolbox calibrates them from the views); :func:`build_layers` removes the
constant m, transforms the views and solves Eq. 2 at every frequency, giving
the :class:`FDLState` that :func:`.render.render_layers` refocuses.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from lfbench import note_range_source
from lfbench.core.rules import shift_problem
from lfbench.ops.view_range import range_from_views

from .calibration import calibrate_layers
from .memory import check_block_bytes, check_memory
from .params import DegenerateLayersWarning, FDLParams
from .solve import gram_of, layer_system, solve_layers
from .spectra import Frame, checked_inputs, view_mean, view_spectra

__all__ = ["FDLState", "check_blocks", "layer_disparities", "build_layers"]


@dataclass
class FDLState:
    """Layers of one light field: what :func:`.render.render_layers` needs."""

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


def check_blocks(lf, params: FDLParams) -> None:
    """ValueError when ``params.max_block_bytes`` is below the smallest block of the build of `lf` (and of the
    calibration, where ``params`` calibrates the layers): :func:`.memory.check_block_bytes`, with the
    ``n_layers`` (or ``layers``) of `params`."""
    S, T = lf.grid_shape
    coords = np.asarray(lf.view_coords, dtype=np.float64).reshape(-1, 2)
    calibrates = params.layers is None and params.disparity_range is None and params.layer_source == "views"
    K = params.n_layers if params.layers is None else len(params.layers)
    check_block_bytes(lf.views.shape, K, params, gram_of(coords - coords.mean(axis=0), S, T), calibrates)


def layer_disparities(lf, params: FDLParams, disparity: np.ndarray | None = None) -> np.ndarray:
    """Layer disparities: explicit ``layers``, else ``n_layers`` over ``disparity_range``, else from ``layer_source``.

    ``layer_source="views"`` (default): the toolbox's calibration from the
    views (:func:`.calibration.calibrate_layers`), which never reads a disparity map, so
    `disparity` is not used.  ``"disparity"``: uniform over the range of the
    given `disparity` map (the request's: ground truth or an estimate), else
    over the range a coarse plane sweep of the views finds
    (:func:`lfbench.ops.view_range.range_from_views`; never the light field's
    own disparity).  ``disparity_range`` spreads them
    uniformly over it whatever the source.  Each layer must move by at most
    the image between the origin and the farthest view
    (:func:`_check_layer_reach`), the rule the refocus stage applies to d_F.
    """
    if params.layers is not None:
        d, source = np.asarray(params.layers, dtype=np.float64), "layers"
        note_range_source("params")
    elif params.disparity_range is None and params.layer_source == "views":
        d, source = calibrate_layers(lf.views, lf.view_coords, params).disparities, "the calibration from the views"
        note_range_source("views")
    else:
        if params.disparity_range is not None:
            (lo, hi), source = params.disparity_range, "disparity_range"
            note_range_source("params")
        elif disparity is not None:
            lo, hi = float(np.min(disparity)), float(np.max(disparity))
            source = "the request's disparity"
            note_range_source("request")
        else:  # never the light field's ground truth: the range a coarse plane sweep of the views finds
            (lo, hi), source = range_from_views(lf.views, lf.view_offsets(), lf.centre_index), "the views"
            note_range_source("views")
        if params.n_layers == 1 or hi - lo <= 1e-9 * max(1.0, abs(hi)):
            d = np.array([(lo + hi) / 2])  # one layer for a one-disparity scene (not n coincident ones)
        else:
            d = np.linspace(lo, hi, params.n_layers)
    coords = np.asarray(lf.view_coords, dtype=np.float64).reshape(-1, 2)
    _check_layer_reach(d, coords - coords.mean(axis=0), lf.image_shape, source)
    return d


def _check_layer_reach(d: np.ndarray, pos: np.ndarray, image_shape, source: str) -> None:
    """Refuse layers that move farther than the image between the origin and the farthest view
    (``max |d_k| max |v - o| > max(H, W)``): Eq. 1 would wrap them around the padded frame.

    The layer farthest from d = 0 moves as a refocus at that disparity shifts the views, so the
    rule is the refocus's (:func:`lfbench.core.rules.shift_problem`, Eq. 9) with the view
    positions `pos` counted from the layers' origin.
    """
    worst = float(np.abs(d).max())
    problem = shift_problem(worst, pos, image_shape)
    if problem is not None:
        raise ValueError(f"fdl: {source} {np.round(d[[0, -1]], 6).tolist()} puts a layer at |d| = {worst:g} px/view, "
                         f"which moves as a refocus there would: {problem}")


def _warn_if_degenerate(d: np.ndarray, pos: np.ndarray) -> None:
    """DegenerateLayersWarning when the views do not determine the K layers of Eq. 2.

    ``stacklevel=4`` points at the caller of :meth:`lfbench_methods.fdl.FDL.prepare` (or of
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


def build_layers(views: np.ndarray, view_coords: np.ndarray, disparities, params: FDLParams) -> FDLState:
    """Construct the FDL (Eq. 2-3) from ``(S, T, H, W, C)`` views at ``(S, T, 2)`` positions.

    Steps: the inputs checked and the memory they need
    (:func:`.memory.working_memory_bytes`) against the memory available, before
    anything large is allocated; the constant m (:func:`.spectra.view_mean`); the view
    spectra V of Eq. 1 (:func:`.spectra.view_spectra`), the matrices of Eq. 2 shared by
    all frequencies (:func:`.solve.layer_system`), the regularised solve per block of
    frequencies (:func:`.solve.solve_layers`).
    """
    views, coords, d = checked_inputs(views, view_coords, disparities)
    S, T, H, W, C = views.shape
    N = S * T
    origin = coords.mean(axis=0)
    pos = coords - origin  # (u_v, t_v) of Eq. 1
    _check_layer_reach(d, pos, (H, W), "disparities")
    check_block_bytes(views.shape, d.size, params, gram_of(pos, S, T), calibrates=False)
    check_memory(S, T, H, W, d.size, C, params)
    _warn_if_degenerate(d, pos)
    frame = Frame.padded(H, W, params.pad)
    mean = view_mean(views, params.color_space)
    spec = view_spectra(views.reshape(N, H, W, C), frame, mean, params)
    system = layer_system(d, pos, (S, T), frame, params.lambdas)
    layers = solve_layers(system, spec, params)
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
