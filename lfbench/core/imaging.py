"""Pixel-value rules written once: the sRGB transfer function and PSNR.

Every stage that encodes linear RGB for display or scoring (the metrics, the
CLI's 8-bit output, FDL's sRGB-domain solve) and every PSNR (the scores, the
renderer's noise floor) uses these, so that no two copies can drift apart.
"""

from __future__ import annotations

import math

import numpy as np

SRGB_THRESHOLD = 0.0031308  # IEC 61966-2-1: linear values at or below are scaled by 12.92
SRGB_DECODE_THRESHOLD = 0.04045  # the same knee on the encoded side


def srgb_encode(x: np.ndarray) -> np.ndarray:
    """IEC 61966-2-1 transfer function, computed in the input's float dtype.

    Negative values are taken as 0; values above 1 follow the curve (callers
    that need a display range clip first).  float32 input stays float32 with
    two temporaries of its size (FDL encodes whole light fields); other input
    is computed in float64.
    """
    x = np.asarray(x)
    if x.dtype != np.float32:
        x = x.astype(np.float64)
    t = x.dtype.type
    shape = x.shape
    x = np.clip(x, 0, None).reshape(-1)  # 1-D so that 0-d input works too
    lo = x <= SRGB_THRESHOLD
    y = np.power(x, t(1 / 2.4))
    y *= t(1.055)
    y -= t(0.055)
    y[lo] = t(12.92) * x[lo]
    return y.reshape(shape)


def srgb_decode(y: np.ndarray) -> np.ndarray:
    """Inverse of :func:`srgb_encode` (float64 unless the input is float32); negatives taken as 0."""
    y = np.asarray(y)
    if y.dtype != np.float32:
        y = y.astype(np.float64)
    y = np.clip(y, 0, None)
    return np.where(y <= SRGB_DECODE_THRESHOLD, y / 12.92, np.power((y + 0.055) / 1.055, 2.4))


def srgb8(linear: np.ndarray) -> np.ndarray:
    """Linear RGB -> clipped to [0, 1] -> sRGB -> 8-bit (round to nearest)."""
    x = np.clip(np.asarray(linear, np.float64), 0.0, 1.0)
    return np.round(srgb_encode(x) * 255.0).astype(np.uint8)


def psnr(a: np.ndarray, b: np.ndarray, *, data_range: float = 1.0) -> float:
    """PSNR in dB, ``10 log10(data_range^2 / MSE)`` with the MSE in float64; inf for identical arrays."""
    a, b = np.asarray(a), np.asarray(b)
    if a.shape != b.shape:
        raise ValueError(f"images must have the same shape, got {a.shape} and {b.shape}")
    mse = float(np.mean((a.astype(np.float64) - b.astype(np.float64)) ** 2))
    return math.inf if mse == 0 else 10.0 * math.log10(float(data_range) ** 2 / mse)
