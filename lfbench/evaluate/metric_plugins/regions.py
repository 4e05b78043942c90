"""PSNR and SSIM inside each region of :func:`lfbench.core.regions.regions` (ground truth needed).

``psnr_<region>``: PSNR of the region's pixels alone; ``ssim_<region>``: the mean of the SSIM map
(:func:`lfbench.evaluate.metric_plugins.image.ssim_map`) inside the region, leaving out the border
that scikit-image's mean leaves out.  Each carries the region's pixel count; a region of fewer than
:data:`MIN_PIXELS` pixels or under :data:`MIN_FRACTION` of the image is not scored (NaN, its size kept),
and neither is any region of a light field without ground truth.  Valid ranges as the whole image's: PSNR
``[0, +Inf]``, SSIM ``[-1, 1]``.
"""

from __future__ import annotations

import math

import numpy as np

from lfbench.evaluate import metrics
from lfbench.evaluate.metric_plugins.image import SSIM_WIN, ssim_map
from lfbench.evaluate.metric_registry import MetricValue, register_metric
from lfbench.core.regions import EDGE_PX, REGIONS

MIN_PIXELS = 64
MIN_FRACTION = 0.002

_WHAT = {"in_focus": "in focus (|d - d_F| <= 1/(2 rho_A))", "background": "behind the focal plane",
         "foreground": "in front of the focal plane", "edges": f"within {EDGE_PX} px of a depth edge"}


def _region(image, context, region: str, pad: int = 0):
    """``(mask, None)`` of the region's pixels (``pad`` px from the border left out), or ``(None, MetricValue)``
    saying why it is not scored: no ground truth (0 pixels), or too small (its size)."""
    if context.regions is None:
        return None, MetricValue(math.nan, 0)
    m = context.regions[region]
    if m.shape != image.shape[:2]:
        raise ValueError(f"region {region!r} has shape {m.shape}, the image {image.shape[:2]}")
    if pad:
        inner = np.zeros_like(m)
        inner[pad : m.shape[0] - pad, pad : m.shape[1] - pad] = True
        m = m & inner
    n = int(m.sum())
    if n < MIN_PIXELS or n < MIN_FRACTION * m.size:
        return None, MetricValue(math.nan, n)
    return m, None


def _register(region: str) -> None:
    @register_metric(f"psnr_{region}", higher_is_better=True, tolerance=0.2, display=f"PSNR {region} (dB)",
                     valid_range=(0.0, math.inf),
                     summary=f"PSNR of the pixels {_WHAT[region]}")
    def region_psnr(image, reference, context):
        m, skipped = _region(image, context, region)
        return skipped or MetricValue(metrics.psnr(reference[m], image[m]), int(m.sum()))

    @register_metric(f"ssim_{region}", higher_is_better=True, tolerance=0.004, display=f"SSIM {region}",
                     valid_range=(-1.0, 1.0),
                     summary=f"mean SSIM map over the pixels {_WHAT[region]}")
    def region_ssim(image, reference, context):
        m, skipped = _region(image, context, region, pad=(SSIM_WIN - 1) // 2)
        return skipped or MetricValue(float(ssim_map(image, reference, context)[m].mean()), int(m.sum()))


for _r in REGIONS:
    _register(_r)
