"""How DISPBLUR blurs (:class:`BlurSettings`): shared by the single-scale bins (:mod:`.dispblur`) and the
multi-scale aligned bins (:mod:`.multiscale`)."""

from __future__ import annotations

from dataclasses import dataclass

from lfbench.ops.aperture import Aperture
from lfbench.ops.pyramid import level_for


@dataclass(frozen=True)
class BlurSettings:
    """How DISPBLUR blurs: the aperture (Eq. 10), the masks' and reads' interpolation, the levels."""

    aperture: float  # rho_A, view steps
    shape: Aperture
    supersample: int  # minimum sub-samples per pixel and axis of the kernels
    mask_interpolation: str  # "nearest" (sparse path) or "bilinear" (dense path)
    read: str  # "bilinear" or "nearest": how a view's content is read at its copy's sub-pixel position
    max_cell_px: float | None = None  # multi-scale: largest cell at any level; None = single scale
    max_level: int = 0
    backend: str = "numpy"  # "drjit": the level-0 one pass on Dr.Jit (lfbench.ops.drjit_layers)
    # An aperture wider than the grid: ((lo_y, lo_x), (hi_y, hi_x)), the offsets of the grid's outermost
    # views, whose cells extend outwards to the CoC (.kernels.view_kernels); None within the grid.
    grid: tuple | None = None

    def level(self, delta: float) -> int:
        """Pyramid level of a bin of d - d_F = ``delta``: the bound is on each view's cell, |Delta| px wide (at most the CoC)."""
        if self.max_cell_px is None:
            return 0
        # a cell is clipped by the CoC: below rho_A = 1/2 its side is the CoC's diameter 2 rho_A |Delta|
        extent = delta if self.aperture >= 0.5 else 2.0 * self.aperture * delta
        return min(level_for(extent, self.max_cell_px), self.max_level)
