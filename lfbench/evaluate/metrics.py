"""Scores: one colour pipeline and one border crop for references and methods alike.

Colour pipeline (:func:`to_display`): linear float RGB -> clip to [0, 1] ->
sRGB-encoded float64 (IEC 61966-2-1 curve), no quantisation.  Why: PSNR and
SSIM are meant for display-referred images (the paper scores 8-bit sRGB
PNGs of HCI/Stanford); encoding weights errors in the shadows like the eye
does, clipping removes highlights no display shows, and skipping 8-bit
quantisation keeps the noise floor of the renderer (not of the file format)
as the limit of what can be measured.  ``data_range=1`` is passed explicitly.

Border crop (:func:`border_crop`): ``ceil(rho_A * max|d - d_F| + rho_A * |d_F|) + 1``
pixels on every side, in units of the full grid.  Why: within that band the
largest circle of confusion (Eq. 6, rho_C = rho_A |d - d_F|) plus the
largest refocusing shift (Eq. 9) reaches past the image border, where every
method extrapolates (edge padding, FFT wrap-around, single-image blur) and
the thin-lens camera sees content no view holds.  The band is invariant to
subsampling (rho_A / alpha_s times alpha_s d).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from lfbench.core.imaging import psnr as _psnr
from lfbench.core.imaging import srgb_encode

DATA_RANGE = 1.0


def to_display(image: np.ndarray) -> np.ndarray:
    """Linear float RGB (H, W, 3) -> clipped, sRGB-encoded float64 in [0, 1]."""
    image = np.asarray(image)
    if image.ndim != 3 or image.shape[-1] != 3:
        raise ValueError(f"image must have shape (H, W, 3), got {image.shape} ({image.dtype})")
    if not np.isfinite(image).all():
        raise ValueError("image contains NaN or Inf values")
    return srgb_encode(np.clip(image.astype(np.float64), 0.0, 1.0))


def border_crop(aperture: float, focus: float, disparity_range: tuple[float, float]) -> int:
    """Border width in pixels (see module docstring); arguments in the same grid's units."""
    if not (np.isfinite(aperture) and aperture > 0):
        raise ValueError(f"aperture must be a finite number > 0, got {aperture!r}")
    dmin, dmax = (float(v) for v in disparity_range)
    if not (np.isfinite(dmin) and np.isfinite(dmax)) or dmin > dmax:
        raise ValueError(f"disparity_range must be finite (d_min <= d_max), got {disparity_range!r}")
    coc = aperture * max(abs(dmin - focus), abs(dmax - focus))
    shift = aperture * abs(focus)
    return int(math.ceil(coc + shift - 1e-9)) + 1


def crop(image: np.ndarray, width: int) -> np.ndarray:
    """Remove `width` pixels on every side."""
    if width < 0:
        raise ValueError(f"crop width must be >= 0, got {width}")
    H, W = image.shape[:2]
    if 2 * width >= min(H, W):
        raise ValueError(f"crop width {width} px leaves nothing of a {H}x{W} image")
    return image[width : H - width, width : W - width] if width else image


def prepare(image: np.ndarray, width: int) -> np.ndarray:
    """The colour pipeline then the crop: what every score sees."""
    return crop(to_display(image), width)


def psnr(reference: np.ndarray, test: np.ndarray) -> float:
    """PSNR in dB of prepared images (data_range=1, :func:`lfbench.core.imaging.psnr`); inf for identical images."""
    return _psnr(reference, test, data_range=DATA_RANGE)


def ssim(reference: np.ndarray, test: np.ndarray) -> float:
    """SSIM of prepared RGB images (skimage defaults: 7x7 window, channel_axis=-1, data_range=1)."""
    from skimage.metrics import structural_similarity

    _same_shape(reference, test)
    return float(structural_similarity(reference, test, data_range=DATA_RANGE, channel_axis=-1))


def score(reference: np.ndarray, test: np.ndarray, width: int) -> tuple[float, float]:
    """(PSNR, SSIM) of two linear images through the pipeline and crop."""
    r, t = prepare(reference, width), prepare(test, width)
    return psnr(r, t), ssim(r, t)


def worst_error(reference: np.ndarray, test: np.ndarray, width: int) -> float:
    """The largest absolute difference of any pixel and channel, through the same pipeline and crop
    (display-referred, 0..1): where a method breaks shows here long before it moves the mean."""
    r, t = prepare(reference, width), prepare(test, width)
    _same_shape(r, t)
    return _max_error(r, t)


@dataclass(frozen=True)
class Truth:
    """What region-aware metrics need besides the two images: the centre view's ground-truth disparity
    of the full image and the (d_F, rho_A) its regions are cut at (:func:`lfbench.core.regions.regions`;
    ``regions``: those masks, when the caller has them already), and the scene's name."""

    disparity: np.ndarray | None = None
    focus: float = math.nan
    aperture: float = math.nan
    scene: str = ""
    regions: dict | None = None


def score_all(reference: np.ndarray, test: np.ndarray, width: int, *, truth: Truth = Truth(),
              names: list[str] | None = None) -> dict[str, dict]:
    """Every registered metric (or ``names``) of two linear images, the pipeline and crop applied once.

    Regions (from ``truth``) are cut by the same crop.  Returns ``{metric id: {"value": float, "pixels": int}}``
    (:mod:`lfbench.evaluate.metric_registry`).
    """
    from lfbench.evaluate.metric_registry import METRICS, MetricContext, ordered_names
    from lfbench.core.regions import regions as make_regions

    r, t = prepare(reference, width), prepare(test, width)
    _same_shape(r, t)
    focus, aperture = truth.focus, truth.aperture
    ctx = MetricContext(focus=float(focus), aperture=float(aperture), scene=truth.scene)
    if truth.disparity is not None and np.isfinite(focus) and np.isfinite(aperture) and aperture > 0:
        d = np.asarray(truth.disparity, np.float64)
        if d.shape != reference.shape[:2]:
            raise ValueError(f"disparity has shape {d.shape}, the images {reference.shape[:2]}")
        regions = truth.regions if truth.regions is not None else make_regions(d, focus=focus, aperture=aperture)
        ctx.regions = {k: crop(m, width) for k, m in regions.items()}
        ctx.disparity = crop(d, width)
    out = {}
    for name in names or ordered_names():
        v = METRICS.get(name)(t, r, ctx)
        out[name] = {"value": v.value, "pixels": v.pixels}
    return out


def _max_error(r: np.ndarray, t: np.ndarray) -> float:
    return float(np.max(np.abs(r - t)))


def _same_shape(a, b):
    if a.shape != b.shape:
        raise ValueError(f"images must have the same shape, got {a.shape} and {b.shape}")
