"""What the estimators match: views as sRGB-encoded luminance or colour, and a texture measure.

Matching runs on sRGB-encoded values (README: the benchmark's colour
pipeline clips linear RGB to [0, 1] and encodes it): equal steps there are
roughly equal steps of perceived brightness, so dark texture weighs as much
as bright texture, which it does not in linear values.
"""

from __future__ import annotations

import cv2
import numpy as np

from lfbench.core.imaging import srgb_encode

LUMA = np.array([0.2126, 0.7152, 0.0722], np.float32)  # Rec. 709 luminance of linear RGB


def encoded_luma(view: np.ndarray) -> np.ndarray:
    """``(H, W)`` float32 in [0, 1]: the luminance of linear RGB ``view``, clipped and sRGB-encoded."""
    return srgb_encode(np.clip(view @ LUMA, 0.0, 1.0))


def encoded_colour(view: np.ndarray) -> np.ndarray:
    """``(H, W, 3)`` float32 in [0, 1]: linear RGB clipped and sRGB-encoded."""
    return srgb_encode(np.clip(np.asarray(view, np.float32), 0.0, 1.0))


def to_u8(grey: np.ndarray) -> np.ndarray:
    """[0, 1] float -> uint8, rounded (what OpenCV's DIS flow takes)."""
    return (grey * np.float32(255) + np.float32(0.5)).astype(np.uint8)


def textured_fraction(grey: np.ndarray, *, radius: int = 3, threshold: float = 2 / 255) -> float:
    """Fraction of pixels whose local standard deviation (window ``2 radius + 1``) exceeds ``threshold``.

    ``threshold`` is two 8-bit grey levels of the encoded image: below it a
    window holds no structure any matching cost can lock onto.
    """
    k = (2 * radius + 1, 2 * radius + 1)
    g = np.ascontiguousarray(grey, np.float32)
    mean = cv2.boxFilter(g, -1, k, borderType=cv2.BORDER_REFLECT)
    var = cv2.boxFilter(g * g, -1, k, borderType=cv2.BORDER_REFLECT) - mean * mean
    return float(np.mean(var > threshold**2))
