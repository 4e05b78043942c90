"""Whole-image metrics: PSNR, SSIM, the worst pixel and FLIP, of prepared images (metrics.prepare).

* ``psnr``: ``10 log10(1 / MSE)``, data range 1 (:func:`lfbench.evaluate.metrics.psnr`);
* ``ssim``: scikit-image's SSIM (7x7 window, channel_axis=-1, data range 1), its map kept in the
  context's cache for the region scores (:func:`ssim_map`);
* ``max_error``: the largest absolute difference of any pixel and channel (where a method breaks
  shows here long before it moves the mean); not regression-checked (one pixel decides it);
* ``flip``: FLIP (Andersson et al. 2020), mean of its error map in [0, 1] on the LDR path: the
  prepared images are display-referred sRGB, which is what LDR-FLIP models (67 pixels per degree, its
  default).  Lower is better.  Computed by lfbench's own LDR-FLIP
  (:func:`lfbench.evaluate.metric_plugins.flip_ldr.flip_ldr`), which gives NVIDIA's ``flip-evaluator``
  (BSD) numbers, maps and means alike, several times faster; that package stays the outside reference
  of ``tests/test_flip_ldr.py``.

Valid ranges (``valid_range``): PSNR ``[0, +Inf]`` (images in [0, 1] have MSE <= 1; identical ones +Inf),
SSIM ``[-1, 1]``, the worst pixel and FLIP ``[0, 1]`` (differences and FLIP's error of [0, 1] images).
"""

from __future__ import annotations

import math

import numpy as np

from lfbench.evaluate import metrics
from lfbench.evaluate.metric_plugins.flip_ldr import flip_ldr
from lfbench.evaluate.metric_registry import register_metric

SSIM_WIN = 7  # scikit-image's default window; its mean leaves out (SSIM_WIN - 1) // 2 px at every border


def ssim_map(image, reference, context) -> np.ndarray:
    """The per-pixel SSIM (h, w), channel mean, computed once per (image, reference) pair."""
    if "ssim_map" not in context.cache:
        from skimage.metrics import structural_similarity

        mean, S = structural_similarity(reference, image, data_range=metrics.DATA_RANGE, channel_axis=-1,
                                        win_size=SSIM_WIN, full=True)
        context.cache["ssim"] = float(mean)
        context.cache["ssim_map"] = S.mean(axis=-1)
    return context.cache["ssim_map"]


@register_metric("psnr", higher_is_better=True, tolerance=0.1, display="PSNR (dB)", valid_range=(0.0, math.inf),
                 summary="peak signal-to-noise ratio, dB (data range 1)")
def psnr(image, reference, context):
    return metrics.psnr(reference, image)


@register_metric("ssim", higher_is_better=True, tolerance=0.002, display="SSIM", valid_range=(-1.0, 1.0),
                 summary="structural similarity (scikit-image, 7x7 window, RGB)")
def ssim(image, reference, context):
    ssim_map(image, reference, context)
    return context.cache["ssim"]


@register_metric("max_error", higher_is_better=False, display="worst pixel", valid_range=(0.0, 1.0),
                 summary="largest absolute difference of any pixel and channel (display-referred, 0..1)")
def max_error(image, reference, context):
    return float(np.max(np.abs(reference - image)))


@register_metric("flip", higher_is_better=False, tolerance=0.002, display="FLIP", valid_range=(0.0, 1.0),
                 summary="FLIP mean error (LDR, 67 ppd, as NVIDIA's flip-evaluator; 0 = identical), lower is better")
def flip(image, reference, context):
    _, mean = flip_ldr(reference, image)
    return mean
