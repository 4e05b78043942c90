"""Parameter groups and checks that several methods share; every error names the field.

* :func:`check_aperture` - the aperture shape fields of every method (sas and
  the layered filters);
* :class:`LayeredParams` - what the layered methods (``spatio_angular``,
  ``spatio_angular_ms``, ``sibr``) have in common: aperture shape, disparity
  bins, masks, kernel rasterisation and the Eq. 12 compositing.  Each of
  those methods' parameter dataclasses extends it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from lfbench.core.validate import choice, integer, number
from lfbench.ops.aperture import SHAPES
from lfbench.ops.composite import DENOMINATORS, FOREGROUND_ALPHAS
from lfbench.ops.shift import BORDERS, INTERPOLATIONS

MASK_INTERPOLATIONS = ("nearest", "bilinear")


def check_aperture(p) -> None:
    """Validate ``p.aperture_shape``, ``p.blades`` and ``p.rotation`` (:class:`lfbench.Aperture`)."""
    choice("aperture_shape", p.aperture_shape, SHAPES)
    integer("blades", p.blades, 3, 64)
    v = p.rotation
    if isinstance(v, bool) or not isinstance(v, (int, float, np.floating)) or not math.isfinite(v):
        raise ValueError(f"rotation must be a finite number (radians), got {v!r}")


@dataclass(frozen=True)
class ShiftSumParams:
    """Parameters of every shift-and-sum method (``sas``, ``synth_sas``): the shift of Eq. 9 and the aperture.

    Attributes
    ----------
    interpolation : {"bilinear", "nearest", "bicubic", "fourier"}
        Sub-pixel interpolation of the shift (bilinear default; :mod:`lfbench.ops.shift`).
    border : {"edge", "zero", "reflect"}
        Border policy: a shift brings in, at the image border, the nearest edge
        pixel (``edge``, default: no dark frame in the mean), zeros (``zero``:
        light leaving the frame is lost and the border darkens), or the mirror
        image (``reflect``).  The mean is always over the same set of views, so
        ``zero`` darkens the border rather than renormalising.
    aperture_shape : {"disk", "polygon", "square"}
        The aperture A; ``blades`` (polygon, >= 3) and ``rotation`` (radians) as :class:`lfbench.Aperture`.
    """

    interpolation: str = "bilinear"
    border: str = "edge"
    aperture_shape: str = "disk"
    blades: int = 6
    rotation: float = 0.0

    def __post_init__(self):
        choice("interpolation", self.interpolation, INTERPOLATIONS)
        choice("border", self.border, BORDERS)
        check_aperture(self)


@dataclass(frozen=True)
class LayeredParams:
    """Parameters of every layered method (blur per disparity bin, then Eq. 12).

    Attributes
    ----------
    aperture_shape : {"disk", "polygon", "square"}
        The aperture A (and so the CoC's shape, point-reflected in front of
        the focal plane); see :class:`lfbench.Aperture`.
    blades : int in [3, 64]
        Sides of the ``polygon`` aperture.
    rotation : float
        Rotation of the aperture, radians.
    bin_px : float in [0.25, 16]
        CoC-radius step between disparity bins, px (default 1: the paper's
        unit step at rho_A = 1; :func:`lfbench.ops.defocus.disparity_bins`).
    mask_interpolation : {"nearest", "bilinear"}
        How the centre view's alpha_d is moved to where a view (or a pyramid
        level) takes it: ``nearest`` keeps it binary, as the paper says, and
        selects the sparse code path; ``bilinear`` the dense one.
    denominator : {"alpha_F", "one"}
        Eq. 12 denominator term: our reading ``+ alpha_F`` (default) or as
        printed, ``+ 1`` (which halves the blurred background).
    foreground_alpha : {"coverage", "binary"}
        alpha_f of Eq. 12 as the foreground's coverage (default) or as
        printed (``I_f^d > 0``); see :func:`lfbench.ops.composite.composite`.
    supersample : int in [1, 16]
        Minimum sub-samples per pixel and axis when rasterising kernels.
    """

    aperture_shape: str = "disk"
    blades: int = 6
    rotation: float = 0.0
    bin_px: float = 1.0
    mask_interpolation: str = "nearest"
    denominator: str = "alpha_F"
    foreground_alpha: str = "coverage"
    supersample: int = 4

    def __post_init__(self):
        check_aperture(self)
        number("bin_px", self.bin_px, 0.25, 16, low_open=False)  # finer bins multiply the work, not the accuracy
        choice("mask_interpolation", self.mask_interpolation, MASK_INTERPOLATIONS)
        choice("denominator", self.denominator, DENOMINATORS)
        choice("foreground_alpha", self.foreground_alpha, FOREGROUND_ALPHAS)
        integer("supersample", self.supersample, 1, 16)
