"""Speed benchmark of every registered method's phases on light fields built from arrays.

Why arrays and not renders: timing needs the paper's *shapes* (Table 3:
HCI 9x9 subsampled to 5x5 and 3x3, Stanford 17x17 to 9x9, 5x5 and 3x3), not
photorealism, and must not wait for Mitsuba.  The scene is a textured
background plane at disparity -alpha_s behind a textured square at
+alpha_s (the paper-like range of about +-1 px per original view step,
scaled by the subsampling), built with exact integer shifts, so methods
that loop over disparities see a realistic range and an occlusion edge.

Protocol: one warm-up run per method, then ``repeats`` rounds; in each
round every method runs once, in turn (round-robin), so that load from
other processes hits all methods alike and the ratios are measured side by
side.  Prepare and render are timed apart through
:func:`lfbench.refocusing.request.run_method`.  Median and spread (max - min) are
reported with the machine and thread count.
"""

from __future__ import annotations

import re
import warnings
from dataclasses import dataclass

import numpy as np

from lfbench.evaluate import machine as _machine
from lfbench.core.lightfield import LightField
from lfbench.refocusing.registry import METHODS

@dataclass(frozen=True)
class BenchCase:
    name: str  # e.g. "hci a=2"
    views: int
    size: int
    alpha_s: int
    paper: tuple[str, int] | None  # (preset, alpha_s) column of the paper's Table 3

    @property
    def shape(self) -> str:
        return f"{self.views}x{self.views}x{self.size}"

    @property
    def aperture(self) -> float:
        return (self.views - 1) / 2


PAPER_CASES = (
    BenchCase("hci a=2", 5, 512, 2, ("hci", 2)),
    BenchCase("hci a=4", 3, 512, 4, ("hci", 4)),
    BenchCase("stanford a=2", 9, 512, 2, ("stanford", 2)),
    BenchCase("stanford a=4", 5, 512, 4, ("stanford", 4)),
    BenchCase("stanford a=8", 3, 512, 8, ("stanford", 8)),
)
_SPEC = re.compile(r"^(\d+)x(\d+)x(\d+)(?:@(\d+))?$")


def parse_size(spec: str) -> BenchCase:
    """'5x5x512' or '5x5x512@2' (views x views x pixels, @ the subsampling that sets the disparity range)."""
    m = _SPEC.match(spec.strip())
    if not m:
        raise ValueError(f"--sizes: expected SxTxN[@alpha] such as 5x5x512 or 3x3x512@4, got {spec!r}")
    s, t, n, a = int(m[1]), int(m[2]), int(m[3]), int(m[4] or 1)
    if s != t or s < 2 or s % 2 == 0:
        raise ValueError(f"--sizes: the grid must be square with an odd number >= 3 of views per side, got {spec!r}")
    if not 16 <= n <= 4096:
        raise ValueError(f"--sizes: images must be 16 to 4096 px, got {spec!r}")
    if s > 33:
        raise ValueError(f"--sizes: at most 33x33 views, got {spec!r}")
    if not 1 <= a <= 16:
        raise ValueError(f"--sizes: alpha must be 1 to 16, got {spec!r}")
    if s * s * n * n * 3 * 4 * 3 > 8 * 2**30:  # views, disparity and the method's working copies
        raise ValueError(f"--sizes: {spec!r} needs more than 8 GiB for its light field; choose fewer views or pixels")
    return BenchCase(spec, s, n, a, None)


def two_plane_lightfield(views: int, size: int, alpha_s: int = 1, seed: int = 0) -> LightField:
    """Textured background at d = -alpha_s, a textured square at d = +alpha_s (integer shifts, exact)."""
    rng = np.random.default_rng(seed)
    c = (views - 1) // 2
    dmax = alpha_s
    pad = dmax * c + 1
    n = size + 2 * pad
    from scipy.ndimage import gaussian_filter

    bg = gaussian_filter(rng.random((n, n, 3)), (1.5, 1.5, 0)).astype(np.float32)
    fg = gaussian_filter(rng.random((n, n, 3)), (0.8, 0.8, 0)).astype(np.float32)
    bg = (bg - bg.min()) / (np.ptp(bg) + 1e-12)
    fg = 0.2 + 0.8 * (fg - fg.min()) / (np.ptp(fg) + 1e-12)
    lo, hi = pad + size // 4, pad + 3 * size // 4
    mask = np.zeros((n, n), bool)
    mask[lo:hi, lo:hi] = True
    views_arr = np.empty((views, views, size, size, 3), np.float32)
    disp = np.empty((views, views, size, size), np.float32)
    for i in range(views):
        for j in range(views):
            # a point at (k0, l0) of the centre view sits at (k0 - (i - c) d, l0 - (j - c) d) in view (i, j)
            def window(d):
                y0, x0 = pad + (i - c) * d, pad + (j - c) * d
                return slice(y0, y0 + size), slice(x0, x0 + size)

            yb, xb = window(-dmax)
            yf, xf = window(dmax)
            m = mask[yf, xf]
            views_arr[i, j] = np.where(m[..., None], fg[yf, xf], bg[yb, xb])
            disp[i, j] = np.where(m, dmax, -dmax)
    return LightField.from_arrays(views_arr, disparity=disp, meta={"bench": "two_plane", "alpha_s": alpha_s,
                                                                    "disparity_scale": alpha_s})


DEFAULT_FOCUS = 0.41  # px per view step: a generic fractional refocus, so that every shift interpolates


def run_bench(
    cases=PAPER_CASES,
    methods: list[str] | None = None,
    *,
    repeats: int = 3,
    progress: bool = True,
    focus: float = DEFAULT_FOCUS,
):
    """Time every method on every case; returns a DataFrame (one row per case and method).

    `focus` (d_F, px per view step of each benchmarked grid) defaults to a
    fractional value: at d_F = 0 (the suites' protocol) shift-and-sum shifts
    nothing and would be timed as a plain mean, not as refocusing.
    """
    if not np.isfinite(focus):
        raise ValueError(f"focus must be finite, got {focus!r}")
    import pandas as pd
    from tqdm import tqdm

    from lfbench.refocusing.request import make_request, run_method

    if isinstance(repeats, bool) or not isinstance(repeats, int) or repeats < 1:
        raise ValueError(f"repeats must be an integer >= 1, got {repeats!r}")
    names = methods or METHODS.names()
    specs = [METHODS.get(m) for m in names]
    if not specs:
        raise ValueError("no method is registered (see `lfbench methods`)")
    rec = _machine.record()
    rows = []
    bar = tqdm(total=len(cases) * len(specs) * (repeats + 1), desc="lfbench bench", unit="run", disable=not progress)
    for case in cases:
        lf = two_plane_lightfield(case.views, case.size, case.alpha_s)
        jobs = []
        for spec in specs:
            params = spec.make_params()
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    req = make_request(lf, spec, focus=focus, aperture=case.aperture)
                    run_method(spec, lf, req, params)  # warm-up
                jobs.append((spec, req, params, []))
            except Exception as e:
                rows.append({"case": case.name, "shape": case.shape, "method": spec.name, "status": "failed",
                             "error": f"{type(e).__name__}: {e}", **rec})
            bar.update(1)
        for _ in range(repeats):
            for spec, req, params, times in jobs:  # round-robin: side by side
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    r = run_method(spec, lf, req, params)
                times.append((r.seconds, r.prepare_seconds, r.render_seconds))
                bar.update(1)
        for spec, req, params, times in jobs:
            t = np.array(times)
            rows.append({"case": case.name, "shape": case.shape, "method": spec.name, "status": "ok", "error": "",
                         "seconds": float(np.median(t[:, 0])), "spread": float(t[:, 0].max() - t[:, 0].min()),
                         "prepare_seconds": float(np.median(t[:, 1])), "render_seconds": float(np.median(t[:, 2])),
                         "repeats": repeats, "two_phase": spec.two_phase, "aperture": case.aperture, "focus": focus,
                         "alpha_s": case.alpha_s, "paper_column": f"{case.paper[0]} a={case.paper[1]}" if case.paper else "",
                         **rec})
        del lf
    bar.close()
    df = pd.DataFrame(rows)
    first = ["case", "shape", "method", "seconds", "spread", "prepare_seconds", "render_seconds", "repeats", "status", "error"]
    return df[[c for c in first if c in df.columns] + [c for c in df.columns if c not in first]]
