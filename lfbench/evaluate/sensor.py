"""Sensor noise on a rendered light field's views: the ``noise`` hard case.

A suite group's ``sensor_noise = { photons = N, gaussian = sigma }`` takes every view through a simple
camera sensor model after the scene was prepared, so that the references (the thin-lens image and the
dense shift-and-sum of the clean views) stay clean and every method, and the disparity estimator, sees
the same noisy views:

    x_noisy = Poisson(N x) / N + Normal(0, sigma^2)        (per pixel and colour channel, linear RGB)

``N`` is the photon count of a pixel of radiance 1 (shot noise: variance ``x / N``; 0 = none), ``sigma``
the read noise (in radiance units).  The result is not clipped (a dark pixel may read below 0, as a
raw sensor's does after black-level subtraction).  Seeded by the scene's cache key, so the same scene
gets the same noise in every run and every method of a case the same views.
"""

from __future__ import annotations

import copy
import hashlib
import math
from dataclasses import dataclass

import numpy as np

from lfbench.core.lightfield import LightField


@dataclass(frozen=True)
class SensorNoise:
    """Photons per unit radiance (0: no shot noise) and the read noise's standard deviation."""

    photons: float = 0.0
    gaussian: float = 0.0

    def __post_init__(self):
        for name in ("photons", "gaussian"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
                raise ValueError(f"{name} must be a finite number >= 0, got {v!r}")
        if not (self.photons or self.gaussian):
            raise ValueError("photons or gaussian must be above 0 (a group without noise leaves sensor_noise out)")

    def label(self) -> str:
        """``photons=N,gaussian=S`` (the results column): what a reader needs to tell levels apart."""
        return f"photons={self.photons:g},gaussian={self.gaussian:g}"

    def psnr_expected(self, mean_radiance: float) -> float:
        """The PSNR (data range 1) of the noise alone on a flat image of ``mean_radiance``: its variance is
        ``x / N + sigma^2``."""
        var = (mean_radiance / self.photons if self.photons else 0.0) + self.gaussian**2
        return 10.0 * math.log10(1.0 / var)


def parse_sensor_noise(value) -> SensorNoise | None:
    """A suite's ``sensor_noise`` table as a :class:`SensorNoise` (None: absent); ValueError saying what was expected."""
    if value is None:
        return None
    if not isinstance(value, dict) or not value or set(value) - {"photons", "gaussian"}:
        raise ValueError("expected a table with photons and/or gaussian, e.g. "
                         f"{{ photons = 2000, gaussian = 0.005 }}, got {value!r}")
    return SensorNoise(**{k: float(v) if isinstance(v, int) and not isinstance(v, bool) else v
                          for k, v in value.items()})


def noisy(lf: LightField, noise: SensorNoise, seed_text: str) -> LightField:
    """``lf`` with its views taken through the sensor (module docstring); ground truth and references are
    shared with ``lf``, never changed; ``meta["sensor_noise"]`` records the level and the measured PSNR
    of the noise on the centre view."""
    seed = int.from_bytes(hashlib.sha256(f"sensor\0{seed_text}\0{noise.label()}".encode()).digest()[:8], "big")
    rng = np.random.default_rng(seed)
    views = np.asarray(lf.views, dtype=np.float32)
    out = np.empty_like(views)
    for i in range(views.shape[0]):  # a row of views at a time: the float64 temporaries stay small
        x = np.maximum(views[i].astype(np.float64), 0.0)
        y = rng.poisson(x * noise.photons) / noise.photons if noise.photons else x.copy()
        if noise.gaussian:
            y += rng.normal(0.0, noise.gaussian, size=y.shape)
        out[i] = y
    res = copy.copy(lf)
    res.views = out
    res.meta = copy.deepcopy(lf.meta)
    ci, cj = lf.centre_index
    mse = float(np.mean((out[ci, cj].astype(np.float64) - views[ci, cj]) ** 2))
    res.meta["sensor_noise"] = {"photons": noise.photons, "gaussian": noise.gaussian,
                                "centre_psnr_db": 10.0 * math.log10(1.0 / mse) if mse > 0 else math.inf}
    return res
