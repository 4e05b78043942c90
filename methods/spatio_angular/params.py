"""Parameters of ``spatio_angular``, ``spatio_angular_ms`` and ``spatio_angular_matting`` (the shared ones are :class:`lfbench.ops.params.LayeredParams`), and of the printed variants ``spatio_angular_paper`` / ``_paper_ms``."""

from __future__ import annotations

from dataclasses import dataclass

from lfbench.core.validate import choice, number
from lfbench.ops.composite import DENOMINATORS, FOREGROUND_ALPHAS
from lfbench.ops.matting import Matting, eps_problem, radius_problem
from lfbench.ops.params import LayeredParams
from lfbench.ops.shift import BORDERS

READS = ("bilinear", "nearest")  # the reads the kernels implement (.kernels.copy_residuals)
MASKS = ("warped", "centre")
BACKENDS = ("numpy", "drjit")  # where DISPBLUR's level-0 one pass runs (numpy = the compiled numba pass)


@dataclass(frozen=True)
class SpatioAngularParams(LayeredParams):
    """Parameters of the single-scale filter: :class:`LayeredParams` plus the following.

    Attributes
    ----------
    interpolation : {"bilinear", "nearest"}
        How the sub-pixel part of the refocusing shift (Eq. 9) reads a view's
        content.  The views are shifted by whole pixels only; each view's copy
        of a bin is read at its exact position by a bilinear read folded into
        the kernel ("nearest": the nearest pixel), and its cell is drawn at
        that exact sub-pixel position (cells of 2.5 px and more), so the cells
        tile the CoC whatever the fraction (uniform bokeh;
        :func:`.kernels.copy_residuals`).  In-focus pixels are the centre
        view's and are never resampled.  ``sas``'s "bicubic" and "fourier"
        are refused: the kernels implement no such read.
    border : {"edge", "zero", "reflect"}
        What a shift brings in at the image border (see :mod:`lfbench.ops.shift`).
    masks : {"warped", "centre"}
        alpha_d per view from its warped disparity (default) or the centre's
        mask moved to the copies (the paper-literal reading, for comparison;
        measured difference in :mod:`.masks`).  With ``"warped"`` the masks
        are the views' own, binary; ``mask_interpolation="bilinear"`` then
        only selects the dense code path.
    backend : {"numpy", "drjit"}
        Where DISPBLUR's level-0 bins are summed (Eq. 11, every bin and view
        in one pass): ``numpy`` (default) the compiled numba pass
        (:mod:`lfbench.ops.layer_pass`), ``drjit`` the same pass in Dr.Jit
        (:mod:`lfbench.ops.drjit_layers`: its LLVM backend on the CPU, CUDA on
        a GPU; needs ``masks="warped"`` and ``mask_interpolation="nearest"``).
        The binning, kernels, masks and Eq. 12 stay numpy; the images agree to
        float32 rounding.
    """

    interpolation: str = "bilinear"
    border: str = "edge"
    masks: str = "warped"
    backend: str = "numpy"

    def __post_init__(self):
        super().__post_init__()
        choice("interpolation", self.interpolation, READS)
        choice("border", self.border, BORDERS)
        choice("masks", self.masks, MASKS)
        choice("backend", self.backend, BACKENDS)
        if self.backend == "drjit" and (self.masks != "warped" or self.mask_interpolation != "nearest"):
            raise ValueError("backend='drjit' runs DISPBLUR's one pass over the views' own binary masks: it needs "
                             f"masks='warped' and mask_interpolation='nearest', got masks={self.masks!r}, "
                             f"mask_interpolation={self.mask_interpolation!r}")

    @property
    def matting(self) -> Matting | None:
        """Eq. 12's mattes (:func:`lfbench.ops.composite.composite`): None, Eq. 8's and alpha_f's masks as they are."""
        return None


@dataclass(frozen=True)
class SpatioAngularMSParams(SpatioAngularParams):
    """Parameters of the multi-scale filter: :class:`SpatioAngularParams` plus the following.

    The pyramid factor is the paper's sigma = 1/2 (each level halves the
    views; :mod:`lfbench.ops.pyramid`); it is no parameter.

    Attributes
    ----------
    max_cell_px : float in (0.5, 64]
        Largest per-view cell (kernel side) filtered at any level, px (default 3):
        bin d goes to the first level l with |d - d_F| 2^-l <= max_cell_px.  The
        rule is on the cell, not the CoC, so the kernels stay at most
        (max_cell_px + 2)^2 taps whatever the defocus and a refocus costs
        O(views x pixels) plus what the levels add.  Why 3 and not the paper's
        ~1: a level-l bin is blurred by the splat, the box and the linear
        upsampling on top of its CoC (compensated in variance, :mod:`.multiscale`,
        but not in shape: rims and depth edges soften over ~2^l px), and with the
        compiled kernels the time goes to the per-view passes (warp, labels,
        gathers), not to the kernel size, so a coarser level buys little.  The
        bound is chosen by ``lfbench tune max_cell_px`` on the dev scenes (the
        ``dev`` suite, never a test scene; :mod:`lfbench.evaluate.tuning`): the
        smallest of 2, 3, 4, 5, 6, 8 px whose mean PSNR loss to single scale is
        within 1.5 dB (against dense SAS, ground-truth disparity, the dev groups
        subsampled by 4, Stanford's also by 8); the command prints whether it
        still gives 3 (5 before, chosen on the hand-written test scenes).
        The multi-scale path pays off where single scale is
        slow, at large cells (at 1024 px every |Delta| doubles).
    """

    max_cell_px: float = 3.0

    def __post_init__(self):
        super().__post_init__()
        number("max_cell_px", self.max_cell_px, 0.5, 64)


@dataclass(frozen=True)
class SpatioAngularMattingParams(SpatioAngularParams):
    """Parameters of ``spatio_angular_matting``: :class:`SpatioAngularParams` plus the guided mattes of Eq. 12.

    Eq. 12's three parts - in focus ``a_F (1 - a_f)``, foreground ``a_f``,
    background ``(1 - a_F)(1 - a_f)`` - are replaced by their guided mattes
    (He, Sun & Tang 2013) with the all-in-focus centre view as the guide
    (:func:`lfbench.ops.composite.matted`, :func:`lfbench.ops.matting.soft_masks`),
    so that a mask edge a pixel or two off the image's edge (a disparity
    error) follows the image.  Away from the masks' edges (more than
    ``2 matting_radius`` px) the image is ``spatio_angular``'s, bit for bit.

    Attributes
    ----------
    matting_radius : int in [1, 256]
        Window radius r of the guided filter, px (default 3, chosen by
        reasoning, measured on no scene): a mask edge is pulled onto the
        image's edge only from within a window, so r must exceed the
        displacement to correct - the 1-2 px by which an estimated
        disparity's edges sit off the image's (a matching window's
        fattening, half its 3-5 px side) - while the band where the image may
        change, 2 r around a mask's edge, stays narrow.
    matting_eps : float > 0
        The guided filter's regularisation, in the centre view's units
        squared (default 1e-3, by reasoning, measured on no scene): a
        window's step of contrast c has variance ~c^2 / 4, so edges of
        contrast >= ~0.1 (variance 2.5e-3) steer the matte, while a
        rendering's noise (std ~0.01, variance 1e-4, a tenth of eps) is
        averaged as a flat patch.
    """

    matting_radius: int = 3
    matting_eps: float = 1e-3

    def __post_init__(self):
        super().__post_init__()
        for problem in (radius_problem("matting_radius", self.matting_radius),
                        eps_problem("matting_eps", self.matting_eps)):
            if problem:
                raise ValueError(problem)

    @property
    def matting(self) -> Matting:
        """Eq. 12's mattes: the guided filter of radius ``matting_radius`` and regularisation ``matting_eps``."""
        return Matting(int(self.matting_radius), float(self.matting_eps))


@dataclass(frozen=True)
class SpatioAngularPaperParams:
    """Parameters of ``spatio_angular_paper`` and ``spatio_angular_paper_ms`` (the filter as printed, :mod:`.paper`).

    Everything else is fixed by the printed text: the disk aperture (Eq. 10),
    the unit disparity step (Algorithm 1), bilinear shifts (Eq. 9), the
    pyramid factor sigma = 1/2 and its level rule (Sec. 3).

    Attributes
    ----------
    denominator : {"alpha_F", "one"}
        Eq. 12's denominator term: ``+ alpha_F`` (default; the printed ``+ 1``
        darkens the blurred background by ``I_b^d / (I_b^d + 1)``) or as
        printed (:func:`lfbench.ops.composite.composite`).
    foreground_alpha : {"binary", "coverage"}
        alpha_f of Eq. 12: as printed, ``I_f^d > 0`` (default), or the
        foreground's coverage ``min(I_f^d, 1)``, for comparison.
    """

    denominator: str = "alpha_F"
    foreground_alpha: str = "binary"

    def __post_init__(self):
        choice("denominator", self.denominator, DENOMINATORS)
        choice("foreground_alpha", self.foreground_alpha, FOREGROUND_ALPHAS)
