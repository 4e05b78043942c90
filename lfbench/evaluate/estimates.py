"""The runner's ``estimated`` disparity source: estimates cached like renders, and scored like the HCI benchmark.

An estimate is made from the light field *as the method sees it* (the subsampled grid: the paper
estimates from the sparse input), by the suite's estimator (default :data:`lfbench.estimate.DEFAULT_ESTIMATOR`)
with the suite's parameters.  It is cached under ``<render cache>/estimates/<key>.npz``, keyed by the
scene, alpha_s, the estimator's name, the version of its code (import closure,
:mod:`lfbench.evaluate.codeversion`) and its parameters, so every method of a case gets the same map and
a rerun recomputes nothing.  The cache file carries its sha256 (:mod:`lfbench.core.checked`): one that is
unreadable, altered or not a finite map is moved into ``<render cache>/quarantine/estimates/`` with one
:class:`~lfbench.core.checked.CacheEntryWarning` and estimated again.

Accuracy (HCI 4D benchmark measures, Honauer et al. 2016), on the centre view against the ground truth
where the light field has one, with the HCI border crop of 15 px (scaled to the image: 15/512 of its side)
and in px per view step of the FULL grid (the estimate divided by alpha_s), so that thresholds and scores
compare across alpha_s: ``mse100`` = 100 * mean squared error, ``badpix_007`` / ``badpix_003`` /
``badpix_001`` = fraction of pixels with |error| > 0.07 / 0.03 / 0.01.  Pixels whose ray misses the scene
(depth inf) are left out.
"""

from __future__ import annotations

import hashlib
import json
import math
import time
from dataclasses import dataclass

import numpy as np

from lfbench.core import checked
from lfbench.core.lightfield import LightField

HCI_BORDER = 15 / 512  # the HCI evaluation's 15 px border of 512 px views, as a fraction of the side
BADPIX = (0.07, 0.03, 0.01)


@dataclass(frozen=True)
class Estimate:
    disparity: np.ndarray  # (H, W) float32, px per view step of the given light field
    seconds: float  # the estimator's wall time (the first, uncached computation)
    estimator: str
    accuracy: dict  # HCI measures, empty without ground truth


def estimate_for_case(lf: LightField, *, scene_key: str, alpha_s: int, estimator: str | None, params: dict,
                      cache_dir=None) -> Estimate:
    """The (cached) estimate of ``lf``'s centre view and its accuracy (see module docstring)."""
    from lfbench.estimate import DEFAULT_ESTIMATOR, ESTIMATORS, estimate_disparity
    from lfbench.evaluate.codeversion import object_version
    from lfbench.render.grid import cache_root

    name = estimator or DEFAULT_ESTIMATOR
    spec = ESTIMATORS.get(name)
    p = spec.make_params(**params)  # bad parameters fail here, before any work
    key = hashlib.sha256(json.dumps({"scene": scene_key, "alpha": alpha_s, "estimator": name,
                                     "code": object_version(spec.fn), "params": repr(p)}, sort_keys=True).encode()
                         ).hexdigest()[:20]
    root = cache_root(cache_dir)
    path = root / "estimates" / f"{name}-{key}.npz"
    cached = checked.read_entry(path, lambda data: _parse(data, lf.image_shape), root=root)
    if cached is not None:
        d, seconds = cached
    else:
        t0 = time.perf_counter()
        d = estimate_disparity(lf.without_truth(), name, **params)  # from the views alone; scored against the truth
        seconds = time.perf_counter() - t0
        checked.write_npz(path, {"disparity": np.asarray(d, np.float32), "seconds": np.float64(seconds)})
    return Estimate(d, seconds, name, accuracy(d, lf, alpha_s))


def accuracy(d: np.ndarray, lf: LightField, alpha_s: int) -> dict:
    """HCI measures of the centre-view estimate ``d`` against ``lf``'s ground truth ({} without one)."""
    gt = lf.centre_disparity
    if gt is None:
        return {}
    H, W = d.shape
    b = int(round(HCI_BORDER * min(H, W)))
    valid = np.ones((H, W), bool)
    if lf.depth is not None:
        depth = lf.depth[lf.centre_index] if lf.depth.ndim == 4 else lf.depth
        valid &= np.isfinite(depth)
    sl = (slice(b, H - b), slice(b, W - b))
    err = (np.asarray(d, np.float64) - np.asarray(gt, np.float64))[sl][valid[sl]] / float(alpha_s)
    if err.size == 0:
        return {}
    out = {"mse100": float(100.0 * np.mean(err**2))}
    for t in BADPIX:
        out[f"badpix_{int(round(t * 100)):03d}"] = float(np.mean(np.abs(err) > t))
    out["pixels"] = int(err.size)
    return out


def _parse(data: bytes, shape: tuple[int, int]) -> tuple[np.ndarray, float]:
    """(map, seconds) of a cached estimate's ``.npz`` bytes, the map of `shape`; ValueError for anything else."""
    z = checked.parse_npz(data)
    d = np.asarray(z["disparity"], np.float32)
    seconds = float(z["seconds"])
    if d.shape != tuple(shape) or not np.isfinite(d).all() or not math.isfinite(seconds):
        raise ValueError(f"not a finite map of shape {tuple(shape)} and a time (map of shape {d.shape})")
    return d, seconds
