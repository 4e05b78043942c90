"""Speed benchmark of the disparity estimators: median wall time on a synthetic light field.

``bench_estimators()`` times every registered estimator on
:func:`lfbench.estimate.synthetic.two_planes` (``views x views`` views of
``size^2`` px, a square at +1 px/view over a plane at -0.5): one warm-up,
then the median of ``repeats`` runs of :func:`lfbench.estimate.estimate_disparity`
(input checks included), with the error against the ground truth so that a
fast but broken estimator shows.  Speed targets are for the default
5x5x512 on a 2-core machine, and live here, not in the tests.
"""

from __future__ import annotations

import statistics
import time
import warnings

import numpy as np

from lfbench.core.validate import integer
from lfbench.estimate.api import estimate_disparity
from lfbench.estimate.registry import ESTIMATORS
from lfbench.estimate.synthetic import two_planes

TARGETS_S = {"flow": 1.0, "plane_sweep": 2.0}  # seconds at 5x5 views of 512^2 px on 2 cores
TARGET_SHAPE = (5, 512)
BORDER = 16  # px left out of the error (views shifted past the frame there)
BADPIX = 0.07  # px per view step, the HCI benchmark's BadPix threshold


def bench_estimators(views: int = 5, size: int = 512, repeats: int = 3) -> list[dict]:
    """One row per registered estimator: median/min/max seconds, target, mean abs error and BadPix(0.07).

    An estimator that raises gets a row with ``error`` (and no times), so a
    broken plugin does not end the benchmark.
    """
    integer("views", views, 2, 17)
    integer("size", size, 4 * BORDER, 2048)
    integer("repeats", repeats, 1, 100)
    lf = two_planes(views, size)
    truth = lf.centre_disparity[BORDER:-BORDER, BORDER:-BORDER]
    return [_bench_one(spec, lf, truth, views, size, repeats) for spec in ESTIMATORS.specs()]


def _bench_one(spec, lf, truth: np.ndarray, views: int, size: int, repeats: int) -> dict:
    row = {"estimator": spec.name, "source": spec.source, "views": views, "size": size, "repeats": repeats,
           "target_s": TARGETS_S.get(spec.name) if (views, size) == TARGET_SHAPE else None}
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the benchmark reports errors, not the estimators' doubts
            times, d = _timed(spec.name, lf, repeats)
    except Exception as e:  # a broken estimator is a row, not the end of the benchmark
        return {**row, "error": f"{type(e).__name__}: {e}"}
    err = np.abs(d[BORDER:-BORDER, BORDER:-BORDER] - truth)
    return {**row, "median_s": statistics.median(times), "min_s": min(times), "max_s": max(times),
            "mae_px": float(err.mean()), "badpix_007": float(np.mean(err > BADPIX))}


def _timed(name: str, lf, repeats: int) -> tuple[list[float], np.ndarray]:
    d = estimate_disparity(lf, name)  # warm-up: imports, OpenCV's thread pool, caches
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        d = estimate_disparity(lf, name)
        times.append(time.perf_counter() - t0)
    return times, d
