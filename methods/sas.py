"""sas - shift-and-sum refocusing (Isaksen et al. 2000; Alain & Smolic 2021 Eq. 9, then the mean).

    I_r(k, l) = mean over views (i, j) with (i - i_r, j - j_r) in A(rho_A) of
                I_{ij}(k - (i - i_r) d_F, l - (j - j_r) d_F)

(Eq. 9 in lfbench's sign, d > 0 near; the paper prints the opposite sign.)
A(rho_A) is the aperture of radius rho_A view steps around the refocus
position: a view takes part when its *position* lies inside it
(:meth:`lfbench.Aperture.contains`, boundary included), with equal weight.
On a sparse grid a defocused point becomes separate copies, one per view,
|d - d_F| px apart: the angular aliasing the spatio-angular filter removes.

Tilt-shift (``refocus(..., tilt=(g_x, g_y))``): the focal plane is
d_F(k, l) = d_0 + g_x x + g_y y (:meth:`lfbench.refocusing.request.Request.focus_map`)
and Eq. 9 shifts each pixel by its own plane's disparity,

    I_r(k, l) = mean over the same views of I_{ij}(k - (i - i_r) d_F(k, l), l - (j - j_r) d_F(k, l))

(a backward warp, :func:`lfbench.ops.shift.sample_displaced`): a scene point on
the plane is read where every view sees it.  A flat plane (tilt (0, 0)) takes
the per-view shift above, unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lfbench import Aperture, register_method
from lfbench.core.validate import choice
from lfbench.ops import drjit_sum
from lfbench.ops.params import ShiftSumParams
from lfbench.ops.shift import check_displaced, sample_displaced, sample_shifted


BACKENDS = ("numpy", "drjit")


@dataclass(frozen=True)
class SASParams(ShiftSumParams):
    """Parameters of shift-and-sum: those of every shift-and-sum method (:class:`lfbench.ops.params.ShiftSumParams`),
    and where it runs.

    Attributes
    ----------
    backend : {"numpy", "drjit"}
        ``numpy`` (default): one shifted view at a time (OpenCV for fractional bilinear shifts).
        ``drjit``: the same sum in one Dr.Jit kernel over every view (:mod:`lfbench.ops.drjit_sum`;
        its LLVM backend on the CPU, CUDA on a GPU), for bilinear or nearest shifts with the edge or
        zero border; the images agree to float32 rounding.  A tilted focal plane runs on ``numpy`` only.
    """

    backend: str = "numpy"

    def __post_init__(self):
        super().__post_init__()
        choice("backend", self.backend, BACKENDS)
        if self.backend == "drjit":
            drjit_sum.check_options(self.interpolation, self.border)


@register_method("sas", params=SASParams, needs="none", features=("tilt",),
                 summary="shift-and-sum over the views inside the aperture (Eq. 9 + mean)")
def sas(lf, request, params):
    shape = Aperture.of(params)
    o = request.offsets
    inside = shape.contains(o[..., 0], o[..., 1], request.aperture)  # views whose position is in A(rho_A)
    if request.tilted:
        return _tilted(lf, request, params, inside)
    if params.backend == "drjit":
        S, T = lf.grid_shape
        flat = np.flatnonzero(inside.reshape(-1))
        shifts = -o.reshape(-1, 2)[flat] * request.focus  # Eq. 9's (dy, dx) of each view
        return drjit_sum.shift_mean(lf.views.reshape(S * T, *lf.views.shape[2:]), flat, shifts,
                                    interpolation=params.interpolation, border=params.border)
    acc = np.zeros((*lf.image_shape, 3), np.float64)
    for i, j in np.argwhere(inside):
        # Eq. 9: I^{d_F}_{ij}(k, l) = I_{ij}(k - (i - i_r) d_F, l - (j - j_r) d_F)
        acc += sample_shifted(
            lf.views[i, j], -o[i, j, 0] * request.focus, -o[i, j, 1] * request.focus,
            interpolation=params.interpolation, border=params.border,
        )
    return (acc / int(inside.sum())).astype(np.float32)  # the sum, normalised: the mean


def _tilted(lf, request, params: SASParams, inside: np.ndarray) -> np.ndarray:
    """Eq. 9 with the per-pixel plane d_F(k, l): each view of A(rho_A) read at (k, l) - (i - i_r, j - j_r) d_F(k, l)."""
    if params.backend != "numpy":
        raise ValueError(f"backend={params.backend!r} sums one shift per view; a tilted focal plane "
                         f"(tilt={request.tilt}) needs backend='numpy'")
    check_displaced(params.interpolation, params.border)
    plane = request.focus_map(lf.image_shape).astype(np.float64)  # d_F(k, l)
    o = request.offsets
    acc = np.zeros((*lf.image_shape, 3), np.float64)
    for i, j in np.argwhere(inside):
        # Eq. 9 per pixel: I_{ij}(k - (i - i_r) d_F(k, l), l - (j - j_r) d_F(k, l))
        acc += sample_displaced(lf.views[i, j], -o[i, j, 0] * plane, -o[i, j, 1] * plane,
                                interpolation=params.interpolation, border=params.border)
    return (acc / int(inside.sum())).astype(np.float32)  # the sum, normalised: the mean
