"""How sharp an image is, from its radial power spectrum: the statistic that sets the scenes' camera blur.

Natural images have a power spectrum close to ``A / f^b`` (b near 2); a
camera's optics and sensor multiply it by an MTF^2, for a Gaussian MTF
``exp(-4 pi^2 sigma^2 f^2)``.  :func:`sharpness` fits

    log P(f) = a - b log f - 4 pi^2 s2 f^2,      0.03 < f < 0.45 cycles/px

to the Hann-windowed radial power spectrum of an image's luma (sRGB-encoded,
as photographs are stored) and reports ``s2``, the *effective Gaussian
variance* in px^2 (negative: sharper than any Gaussian; it also absorbs
roll-off of the content itself, e.g. a magnified texture), and the
fraction of power above 0.25 cycles/px.  Adding a Gaussian blur of sigma
adds sigma^2 to ``s2`` (tested; the fit recovers it within ~0.1 px^2 up
to about 1 px, beyond which the remaining power is below the renders'
noise floor).

:func:`matching_blur` is the rule the suites' camera blur comes from: the
Gaussian that brings the median ``s2`` of our sharp renders' centre views up
to the median ``s2`` of real photographs (:data:`PHOTOS`: the offline
``skimage.data`` photographs and the Middlebury stereo pair, whose camera is
a real one):  ``sigma = sqrt(max(0, median s2_photos - median s2_ours))``.
``lfbench tune camera_blur`` applies it to the dev scenes (the ``dev`` suite,
never a test scene; :mod:`lfbench.evaluate.tuning`) rendered sharp at their
group's size, rounded to 0.05 px, and says whether it still gives the
committed value.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from lfbench.core.imaging import srgb_encode

BAND = (0.03, 0.45)  # cycles/px: above the window's leakage, below Nyquist's corner bins
HIGH = 0.25  # cycles/px: where "high frequencies" start for the power fraction
_LUMA = (0.2126, 0.7152, 0.0722)

#: The real photographs the renders are compared with (``skimage.data`` names; no download).
PHOTOS = ("stereo_motorcycle", "astronaut", "camera", "coffee", "chelsea", "rocket", "immunohistochemistry", "brick",
          "grass", "gravel")


@dataclass(frozen=True)
class Sharpness:
    s2: float  # effective Gaussian variance of the fit, px^2
    slope: float  # b of the fit
    high_fraction: float  # power above HIGH / power above BAND[0]

    @property
    def sigma(self) -> float:
        """Signed sqrt of ``s2`` (px): negative when sharper than any Gaussian."""
        return math.copysign(math.sqrt(abs(self.s2)), self.s2)


def _luma(image: np.ndarray, encoded: bool) -> np.ndarray:
    img = np.asarray(image, dtype=np.float64)
    if not encoded:
        img = srgb_encode(np.clip(img, 0.0, 1.0))
    if img.ndim == 3:
        img = img[..., 0] if img.shape[2] < 3 else img[..., :3] @ np.asarray(_LUMA)
    return img


def radial_power(image: np.ndarray, *, encoded: bool = False, bins: int = 50) -> tuple[np.ndarray, np.ndarray]:
    """(bin centres in cycles/px, mean power) of the Hann-windowed luma; linear radiance unless `encoded`."""
    lum = _luma(image, encoded)
    if lum.ndim != 2 or min(lum.shape) < 16:
        raise ValueError(f"image must be at least 16x16 (H, W[, C]), got shape {np.shape(image)}")
    H, W = lum.shape
    lum = lum - lum.mean()
    power = np.abs(np.fft.fft2(lum * np.outer(np.hanning(H), np.hanning(W)))) ** 2
    f = np.hypot(np.fft.fftfreq(H)[:, None], np.fft.fftfreq(W)[None, :]).ravel()
    edges = np.linspace(0.0, 0.5, bins + 1)
    idx = np.digitize(f, edges)
    count = np.bincount(idx, minlength=bins + 2)[1:bins + 1]
    total = np.bincount(idx, power.ravel(), minlength=bins + 2)[1:bins + 1]
    return 0.5 * (edges[1:] + edges[:-1]), total / np.maximum(count, 1)


def sharpness(image: np.ndarray, *, encoded: bool = False) -> Sharpness:
    """The fit of the module docstring on one image (linear radiance unless `encoded`, e.g. an 8-bit photo / 255)."""
    fc, P = radial_power(image, encoded=encoded)
    m = (fc > BAND[0]) & (fc < BAND[1]) & (P > 0)
    if m.sum() < 5:
        raise ValueError("the image has (almost) no power in the fitted band: a constant image has no sharpness")
    A = np.stack([np.ones(m.sum()), -np.log(fc[m]), -4 * np.pi ** 2 * fc[m] ** 2], axis=1)
    (_, b, s2), *_ = np.linalg.lstsq(A, np.log(P[m]), rcond=None)
    high = P[fc > HIGH].sum() / P[fc > BAND[0]].sum()
    return Sharpness(float(s2), float(b), float(high))


def photographs() -> dict[str, Sharpness]:
    """:func:`sharpness` of each of :data:`PHOTOS` (8-bit sRGB; the left image of the stereo pair)."""
    import skimage.data as data

    out = {}
    for name in PHOTOS:
        img = getattr(data, name)()
        if name == "stereo_motorcycle":
            img = img[0]
        out[name] = sharpness(np.asarray(img, dtype=np.float64) / 255.0, encoded=True)
    return out


def matching_blur(ours: list[float], photos: list[float]) -> float:
    """The camera blur (px) that brings the median effective variance of `ours` to that of `photos` (0 if above)."""
    if not ours or not photos:
        raise ValueError("matching_blur needs at least one value on each side")
    return math.sqrt(max(0.0, float(np.median(photos)) - float(np.median(ours))))
