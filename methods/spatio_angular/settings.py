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

    def level(self, delta: float) -> int:
        """Pyramid level of a bin of d - d_F = ``delta``: the bound is on each view's cell, |Delta| px wide."""
        if self.max_cell_px is None:
            return 0
        return min(level_for(delta, self.max_cell_px), self.max_level)
