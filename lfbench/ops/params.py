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
from lfbench.ops.aperture import ALL_SHAPES, Aperture
from lfbench.ops.composite import DENOMINATORS, FOREGROUND_ALPHAS
from lfbench.ops.shift import BORDERS, INTERPOLATIONS

MASK_INTERPOLATIONS = ("nearest", "bilinear")


def check_aperture(p) -> None:
    """Validate the aperture fields ``aperture_shape``, ``blades``, ``rotation``, ``inner`` and ``mask``.

    ``inner`` (inner radius / outer radius, in [0, 1)) belongs to the ring and ``mask`` (an image path, ``""``
    for none) to the mask aperture; either set for another shape is refused, as is a mask aperture without
    a readable mask image (read here, once, so that a bad file fails before any work: :class:`lfbench.Aperture`).
    """
    choice("aperture_shape", p.aperture_shape, ALL_SHAPES)
    integer("blades", p.blades, 3, 64)
    v = p.rotation
    if isinstance(v, bool) or not isinstance(v, (int, float, np.floating)) or not math.isfinite(v):
        raise ValueError(f"rotation must be a finite number (radians), got {v!r}")
    inner, mask = getattr(p, "inner", 0.0), getattr(p, "mask", "")
    if isinstance(inner, (bool, np.bool_)) or not isinstance(inner, (int, float, np.integer, np.floating)) \
            or not 0 <= inner < 1:
        raise ValueError(f"inner must be a number in [0, 1) (the ring's inner radius / outer radius), got {inner!r}")
    if inner != 0 and p.aperture_shape != "ring":
        raise ValueError(f"inner applies to aperture_shape='ring' only, got inner={inner!r} with "
                         f"aperture_shape={p.aperture_shape!r}")
    if not isinstance(mask, str):
        raise ValueError(f"mask must be an image path (a str, \"\" for none), got {type(mask).__name__} {mask!r}")
    if mask and p.aperture_shape != "mask":
        raise ValueError(f"mask applies to aperture_shape='mask' only, got mask={mask!r} with "
                         f"aperture_shape={p.aperture_shape!r}")
    if p.aperture_shape == "mask" and not mask:
        raise ValueError("mask must name an image file (transmittance, greyscale) for aperture_shape='mask', got \"\"")
    if p.aperture_shape == "mask":
        try:
            Aperture.of(p)  # reads and checks the image
        except ValueError as e:
            raise ValueError(f"mask: {e}") from None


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
    aperture_shape : {"disk", "polygon", "square", "ring", "mask"}
        The aperture A; ``blades`` (polygon, >= 3) and ``rotation`` (radians) as :class:`lfbench.Aperture`.
    inner : float in [0, 1)
        The ring's inner radius / outer radius (``aperture_shape="ring"`` only; 0 is the disk).
    mask : str
        ``aperture_shape="mask"``: an image file whose greyscale is the aperture (the views under a lit
        pixel take part; :class:`lfbench.ops.aperture.MaskPixels` for how it is scaled); ``""`` otherwise.
    """

    interpolation: str = "bilinear"
    border: str = "edge"
    aperture_shape: str = "disk"
    blades: int = 6
    rotation: float = 0.0
    inner: float = 0.0
    mask: str = ""

    def __post_init__(self):
        choice("interpolation", self.interpolation, INTERPOLATIONS)
        choice("border", self.border, BORDERS)
        check_aperture(self)


@dataclass(frozen=True)
class LayeredParams:
    """Parameters of every layered method (blur per disparity bin, then Eq. 12).

    Attributes
    ----------
    aperture_shape : {"disk", "polygon", "square", "ring", "mask"}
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
    inner : float in [0, 1)
        The ring's inner radius / outer radius (``aperture_shape="ring"`` only).
    mask : str
        The image file of a ``mask`` aperture (its greyscale is the transmittance); ``""`` otherwise.
    """

    aperture_shape: str = "disk"
    blades: int = 6
    rotation: float = 0.0
    bin_px: float = 1.0
    mask_interpolation: str = "nearest"
    denominator: str = "alpha_F"
    foreground_alpha: str = "coverage"
    supersample: int = 4
    inner: float = 0.0
    mask: str = ""

    def __post_init__(self):
        check_aperture(self)
        number("bin_px", self.bin_px, 0.25, 16, low_open=False)  # finer bins multiply the work, not the accuracy
        choice("mask_interpolation", self.mask_interpolation, MASK_INTERPOLATIONS)
        choice("denominator", self.denominator, DENOMINATORS)
        choice("foreground_alpha", self.foreground_alpha, FOREGROUND_ALPHAS)
        integer("supersample", self.supersample, 1, 16)
