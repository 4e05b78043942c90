"""synth_sas - shift-and-sum over a dense grid reconstructed by disparity-based view synthesis.

The direct route against angular aliasing that Alain & Smolic 2021 cite
(Sec. 1, ref. [15]): reconstruct the views a dense grid would have, then
refocus by shift-and-sum over all of them (Eq. 9 + mean, as ``sas``):

    I_r(k, l) = mean over lattice positions p = (p_i, p_j) in A(rho_A) of
                V_p(k - (p_i - i_r) d_F, l - (p_j - j_r) d_F)

The lattice has step ``1 / density`` view steps of the given light field and
holds the input views at its integer positions; ``V_p`` is the input view
there, and elsewhere the view synthesised from the 2 or 4 input views around
``p`` (:mod:`lfbench.ops.view_synthesis`): the centre's disparity
forward-warped to ``p`` with a z-buffer
(:func:`lfbench.ops.forward_warp.warp_disparity`), each source view sampled
where it sees that surface, checked against the source's own disparity (the
centre's warped to it the same way), blended by distance; holes take the
background.  With ``density = alpha_s`` on a grid from
``LightField.subsample(alpha_s)`` the lattice is the original grid, and with
exact synthesis the result is ``sas`` on the full grid.  A position takes
part when it lies inside A(rho_A) (boundary included), with equal weight;
rho_A and d_F are in view steps and px per view step of the given light field.

Tilt-shift (``tilt=(g_x, g_y)``): every lattice view is shifted by its pixel's
plane disparity d_F(k, l) = d_0 + g_x x + g_y y (as ``sas``,
:func:`lfbench.ops.shift.sample_displaced`),
``V_p(k - (p_i - i_r) d_F(k, l), l - (p_j - j_r) d_F(k, l))``; the synthesis
does not depend on the plane.

Memory: the sum is accumulated view by view, a few views made at once on
threads; the dense grid is never stored (only the input views' own
disparity maps, one ``(H, W)`` float32 each).

Speed: the synthesis of each view is one compiled pass over its rows
(:mod:`lfbench.ops.splat`, after the compiled z-buffered warp of its
disparity), the views on :func:`lfbench.ops.jit.map_threads`; the result
is the same to the last bit as on the numpy references (``LFBENCH_JIT=0``,
one thread; tested), the sum taken in lattice order in both.

Parameters
----------
density : int in [1, 16] or None
    Lattice steps per input view step.  None (default): the light field's
    ``meta["disparity_scale"]`` (alpha_s of ``LightField.subsample``, so the
    lattice is the original grid), 1 when absent (a light field not made by
    subsampling is taken as dense: the result is ``sas``); give it for a
    sparse grid of any other origin.
visibility_tolerance : float in (0, 100]
    px per view step: a source view sees a synthesised pixel's surface where
    its own disparity there is within this of the pixel's (default 0.5: at
    most 0.5 px of misregistration from a source one view step away).
interpolation, border, aperture_shape, blades, rotation, inner, mask
    As ``sas``: the refocusing shift and the aperture A.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lfbench import Aperture, register_method
from lfbench.core.validate import integer, number
from lfbench.ops import jit
from lfbench.ops.forward_warp import warp_disparity
from lfbench.ops.params import ShiftSumParams
from lfbench.ops.shift import check_displaced, sample_displaced, sample_shifted
from lfbench.ops.view_synthesis import SourceView, surrounding_views, synthesise_view

MAX_DENSITY = 16  # lattice steps per view step: the work grows with its square


@dataclass(frozen=True)
class SynthSASParams(ShiftSumParams):
    """Parameters of synth_sas (see the module docstring): those of ``sas`` plus the synthesis's."""

    density: int | None = None
    visibility_tolerance: float = 0.5

    def __post_init__(self):
        super().__post_init__()
        if self.density is not None:
            integer("density", self.density, 1, MAX_DENSITY)
        number("visibility_tolerance", self.visibility_tolerance, 0, 100)


def _density(lf, params: SynthSASParams) -> int:
    """``params.density``, else the light field's ``meta["disparity_scale"]``, else 1."""
    if params.density is not None:
        return int(params.density)
    scale = lf.meta.get("disparity_scale", 1)
    try:
        integer("density", scale, 1, MAX_DENSITY)
    except ValueError:
        raise ValueError(f"density: the light field's meta['disparity_scale'] = {scale!r} is no integer in "
                         f"[1, {MAX_DENSITY}]; pass density= explicitly") from None
    return int(scale)


def _check_regular_grid(lf) -> np.ndarray:
    """The position of view (0, 0); ValueError naming view_coords unless view (i, j) sits at it + (i, j)."""
    S, T = lf.grid_shape
    origin = lf.view_coords[0, 0]
    ii, jj = np.meshgrid(np.arange(S), np.arange(T), indexing="ij")
    off = np.abs(lf.view_coords - origin - np.stack([ii, jj], axis=-1)).max(axis=-1)
    if (off > 1e-6).any():
        i, j = (int(v) for v in np.argwhere(off > 1e-6)[0])
        raise ValueError(f"synth_sas needs view_coords on a regular grid of unit spacing (view (i, j) at view (0, 0)'s "
                         f"position + (i, j)); view {(i, j)} sits at {lf.view_coords[i, j].tolist()}")
    return origin


def _lattice(grid_shape: tuple[int, int], density: int) -> tuple[np.ndarray, np.ndarray]:
    """Every lattice position ``(N, 2)`` in grid index units, and whether it is an input view ``(N,)``."""
    S, T = grid_shape
    ka, kb = np.meshgrid(np.arange(density * (S - 1) + 1), np.arange(density * (T - 1) + 1), indexing="ij")
    k = np.stack([ka.ravel(), kb.ravel()], axis=-1)
    return k / density, (k % density == 0).all(axis=-1)


class _Synthesiser:
    """Views at lattice positions from the input views, with the input views' own disparity maps made up front."""

    def __init__(self, lf, centre_disparity: np.ndarray, centre: np.ndarray, tolerance: float, positions):
        self.lf = lf
        self.disparity = centre_disparity  # the map at the refocus position `centre` (grid index units)
        self.centre = centre
        self.tolerance = float(tolerance)
        # D_q of every input view q that a synthesised position reads, on threads (the compiled warp releases the GIL)
        needed = sorted({q for p in positions for q, _ in surrounding_views(p, lf.grid_shape)})
        self._own = dict(zip(needed, jit.map_threads(self._own_disparity, needed)))

    def _own_disparity(self, q: tuple[int, int]) -> np.ndarray:
        return warp_disparity(self.disparity, np.asarray(q) - self.centre, (0, 0)).astype(np.float32)

    def view(self, position: np.ndarray) -> np.ndarray:
        """The synthesised view at ``position`` (grid index units, no input view)."""
        target = warp_disparity(self.disparity, position - self.centre, (0, 0))  # d_p, z-buffered
        sources = [
            SourceView(self.lf.views[q], self._own[q], tuple(position - np.asarray(q)), w)
            for q, w in surrounding_views(position, self.lf.grid_shape)
        ]
        return synthesise_view(target, sources, tolerance=self.tolerance)


@register_method("synth_sas", params=SynthSASParams, needs="centre", features=("tilt",),
                 summary="shift-and-sum over a dense grid reconstructed by disparity-based view synthesis")
def synth_sas(lf, request, params):
    if request.tilted:
        check_displaced(params.interpolation, params.border)
    density = _density(lf, params)
    origin = _check_regular_grid(lf)
    positions, is_input = _lattice(lf.grid_shape, density)
    centre = np.asarray(request.centre, np.float64) - origin  # the refocus position in grid index units
    offsets = positions - centre  # (p_i - i_r, p_j - j_r)
    shape = Aperture.of(params)
    inside = np.flatnonzero(shape.contains(offsets[:, 0], offsets[:, 1], request.aperture))  # positions in A(rho_A)
    synth = _Synthesiser(lf, np.asarray(request.disparity), centre, params.visibility_tolerance,
                         [positions[n] for n in inside if not is_input[n]])

    plane = request.focus_map(lf.image_shape).astype(np.float64) if request.tilted else None  # d_F(k, l)

    def shifted(n: int) -> np.ndarray:
        p, o = positions[n], offsets[n]
        view = lf.views[int(round(p[0])), int(round(p[1]))] if is_input[n] else synth.view(p)
        if plane is not None:  # Eq. 9 per pixel: V_p(k - (p_i - i_r) d_F(k, l), l - (p_j - j_r) d_F(k, l))
            return sample_displaced(view, -o[0] * plane, -o[1] * plane,
                                    interpolation=params.interpolation, border=params.border)
        # Eq. 9: V_p(k - (p_i - i_r) d_F, l - (p_j - j_r) d_F)
        return sample_shifted(view, -o[0] * request.focus, -o[1] * request.focus,
                              interpolation=params.interpolation, border=params.border)

    acc = np.zeros((*lf.image_shape, 3), np.float64)
    n_threads = jit.threads()
    bands = np.linspace(0, acc.shape[0], n_threads + 1).round().astype(int)
    batch = 4 * n_threads  # views made at once, on threads; the dense grid is never stored
    for b in range(0, len(inside), batch):
        views = jit.map_threads(shifted, list(inside[b:b + batch]))

        def add(t: int, views=views) -> None:  # rows of acc += each view in lattice order: the sum as on one thread
            rows = slice(bands[t], bands[t + 1])
            for view in views:
                acc[rows] += view[rows]

        jit.map_threads(add, list(range(n_threads)))
    return (acc / len(inside)).astype(np.float32)  # the sum, normalised: the mean
