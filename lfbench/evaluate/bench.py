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

import dataclasses
import math
import re
import warnings
from dataclasses import dataclass

import numpy as np

from lfbench.evaluate import machine as _machine
from lfbench.core import rules
from lfbench.core.geometry import centre_index
from lfbench.core.lightfield import LightField
from lfbench.core.memory import available_bytes
from lfbench.core.validate import integer
from lfbench.refocusing.registry import METHODS

@dataclass(frozen=True)
class BenchCase:
    name: str  # e.g. "hci a=2"
    views: int
    size: int
    alpha_s: int
    paper: tuple[str, int] | None  # (preset, alpha_s) column of the paper's Table 3
    scene: str = "two_plane"  # "two_plane" (:func:`two_plane_lightfield`) or "ramp" (:func:`ramp_lightfield`)

    @property
    def shape(self) -> str:
        return f"{self.views}x{self.views}x{self.size}"

    @property
    def aperture(self) -> float:
        return rules.grid_aperture(self.views)


#: The paper's Table 3 shapes at its sizes (HCI 512 px, Stanford 1024 px): `lfbench bench`'s default.
PAPER_CASES = (
    BenchCase("hci a=2", 5, 512, 2, ("hci", 2)),
    BenchCase("hci a=4", 3, 512, 4, ("hci", 4)),
    BenchCase("stanford a=2", 9, 1024, 2, ("stanford", 2)),
    BenchCase("stanford a=4", 5, 1024, 4, ("stanford", 4)),
    BenchCase("stanford a=8", 3, 1024, 8, ("stanford", 8)),
    # a disparity ramp over [-4, 4] px/view: every bin of the filter's loop occupied (the speed targets' case)
    BenchCase("hci a=2 ramp", 5, 512, 2, None, "ramp"),
)
#: The same shapes with Stanford at 512 px (`lfbench bench --quick`).
QUICK_CASES = tuple(dataclasses.replace(c, size=512) for c in PAPER_CASES)

#: The sweeps of `lfbench bench --scaling`: one axis at a time around 5x5 x 256^2, disparity +-2 px/view.
SCALING_AXES = {
    "pixels": [BenchCase(f"5x5x{n}@2", 5, n, 2, None) for n in (128, 256, 512, 1024)],
    "views": [BenchCase(f"{v}x{v}x256@2", v, 256, 2, None) for v in (3, 5, 9, 17)],
    "disparity range": [BenchCase(f"5x5x256@{a}", 5, 256, a, None) for a in (1, 2, 4, 8)],
}


#: The methods `lfbench bench --scaling` times by default (the slow ones, fdl's calibration and synth_sas, left out).
SCALING_METHODS = ("sas", "sibr", "fdl_tuned", "spatio_angular_paper", "spatio_angular_paper_ms", "spatio_angular",
                   "spatio_angular_ms")


def axis_value(axis: str, case: BenchCase) -> float:
    """The x of a scaling point: pixels per view, number of views, or the disparity range width (px/view)."""
    return {"pixels": case.size * case.size, "views": case.views * case.views, "disparity range": 2 * case.alpha_s}[axis]


def fit_exponent(x, t) -> float:
    """k of ``t ~ x^k``: least squares on log t against log x (NaN with fewer than two points)."""
    x, t = np.asarray(x, float), np.asarray(t, float)
    ok = (x > 0) & (t > 0) & np.isfinite(t)
    if ok.sum() < 2:
        return float("nan")
    return float(np.polyfit(np.log(x[ok]), np.log(t[ok]), 1)[0])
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
    need = 2 * s * s * n * n * (3 + 1) * 4  # views and disparity (float32), twice: the builder's copies
    have = available_bytes()
    if have is not None and need > have:
        raise ValueError(f"--sizes: {spec!r} needs about {need / 2**30:.1f} GiB to build its light field, "
                         f"{have / 2**30:.1f} GiB are available; choose fewer views or pixels")
    return BenchCase(spec, s, n, a, None)


def two_plane_lightfield(views: int, size: int, alpha_s: int = 1, seed: int = 0) -> LightField:
    """Textured background at d = -alpha_s, a textured square at d = +alpha_s (integer shifts, exact)."""
    rng = np.random.default_rng(seed)
    c = centre_index(views, views)[0]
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


def ramp_lightfield(views: int, size: int, alpha_s: int = 1, seed: int = 0) -> LightField:
    """A textured slanted plane: disparity linear along x over [-2 alpha_s, 2 alpha_s] px/view (every bin of
    the layered methods' disparity loop occupied, in stripes), each view the texture warped by it."""
    import cv2
    from scipy.ndimage import gaussian_filter

    rng = np.random.default_rng(seed)
    c = centre_index(views, views)[0]
    tex = gaussian_filter(rng.random((size, size, 3)), (1.0, 1.0, 0)).astype(np.float32)
    D = np.broadcast_to(np.linspace(-2 * alpha_s, 2 * alpha_s, size, dtype=np.float32), (size, size))
    yy, xx = np.mgrid[0:size, 0:size].astype(np.float32)
    views_arr = np.empty((views, views, size, size, 3), np.float32)
    for i in range(views):
        for j in range(views):
            # view (i, j) shows at k the point of disparity d(k) that the centre view shows at k + o d(k)
            views_arr[i, j] = cv2.remap(tex, xx + (j - c) * D, yy + (i - c) * D, cv2.INTER_LINEAR,
                                        borderMode=cv2.BORDER_REFLECT)
    disp = np.ascontiguousarray(np.broadcast_to(D, (views, views, size, size)))
    return LightField.from_arrays(views_arr, disparity=disp, meta={"bench": "ramp", "alpha_s": alpha_s,
                                                                    "disparity_scale": alpha_s})


SLOW_SECONDS = 20.0  # a method whose warm-up takes longer is timed once more, not `repeats` times
DEFAULT_FOCUS = 0.41  # px per view step: a generic fractional refocus, so that every shift interpolates
MAX_FOCUS = 64.0  # px per view step: a larger |d_F| moves the bench's grids out of their frames


@dataclass(frozen=True)
class BenchOptions:
    """How `lfbench bench` times (its options one to one), checked when made.

    ``repeats`` timed runs after one warm-up; a method whose warm-up takes over ``slow_seconds``
    is timed by one more run (its `repeats` column says 1), as the suites do: at the paper's sizes
    FDL's calibration takes minutes.  ``focus`` (d_F, px per view step of each benchmarked grid) is
    fractional by default: at d_F = 0 shift-and-sum shifts nothing and would be timed as a plain
    mean.  With ``memory``, each method runs once more, untimed, under ``tracemalloc``:
    ``peak_mib`` is the peak of the Python and numpy allocations of that run (the light field
    itself excluded; native scratch of OpenCV or pocketfft is not seen).
    """

    repeats: int = 3
    focus: float = DEFAULT_FOCUS
    progress: bool = True
    memory: bool = True
    slow_seconds: float = SLOW_SECONDS

    def __post_init__(self):
        integer("--repeats", self.repeats, 1, 1000)
        f = self.focus
        if isinstance(f, bool) or not isinstance(f, (int, float, np.integer, np.floating)) or not (
                math.isfinite(f) and abs(f) <= MAX_FOCUS):
            raise ValueError(f"--focus must be a finite number of px per view step in [-{MAX_FOCUS:g}, {MAX_FOCUS:g}], "
                             f"got {f!r}")


BACKEND_SUFFIX = "+drjit"  # a bench row of a method with backend="drjit" (its own row beside the numpy one)


def default_methods() -> list[str]:
    """Every registered method but the parameter variants ``<method>.<what>`` (the ablation's: they run the code
    of ``<method>``, whose row times it; ``--methods`` names them to time one), and ``NAME+drjit`` beside each one
    that has a Dr.Jit backend."""
    names = [n for n in METHODS.names() if "." not in n]
    return names + [n + BACKEND_SUFFIX for n in names if _has_backend(METHODS.get(n))]


def _has_backend(spec) -> bool:
    """Whether a method chooses where it runs (a ``backend`` parameter, as sas's) and its defaults allow Dr.Jit's."""
    if "backend" not in {f for f, *_ in spec.parameter_table()}:
        return False
    try:
        spec.make_params(backend="drjit")
    except ValueError:  # a variant whose defaults the Dr.Jit pass does not cover (masks="centre")
        return False
    return True


def bench_entry(name: str) -> tuple[str, object, object]:
    """(row label, method spec, parameters) of a bench method name: ``sas``, or ``sas+drjit`` for its Dr.Jit backend."""
    base = name[: -len(BACKEND_SUFFIX)] if name.endswith(BACKEND_SUFFIX) else name
    spec = METHODS.get(base)
    if base == name:
        return name, spec, spec.make_params()
    if not _has_backend(spec):
        raise ValueError(f"--methods {name}: method {base!r} has no Dr.Jit backend (no 'backend' parameter, or "
                         "its defaults rule the Dr.Jit pass out)")
    return name, spec, spec.make_params(backend="drjit")


def run_bench(cases=PAPER_CASES, methods: list[str] | None = None, options: BenchOptions | None = None, **values):
    """Time every method on every case (:class:`BenchOptions`: ``options`` or its keyword ``values``);
    returns a DataFrame (one row per case and method)."""
    if options is not None and values:
        raise TypeError("run_bench takes options= or option keywords, not both")
    opts = options if options is not None else BenchOptions(**values)
    repeats, focus, progress, memory, slow_seconds = (opts.repeats, opts.focus, opts.progress, opts.memory,
                                                      opts.slow_seconds)
    import pandas as pd
    from tqdm import tqdm

    from lfbench.refocusing.request import make_request, run_method

    entries = [bench_entry(m) for m in (methods or default_methods())]
    if not entries:
        raise ValueError("no method is registered (see `lfbench methods`)")
    rec = _machine.record()
    rows = []
    bar = tqdm(total=len(cases) * len(entries) * (repeats + 1), desc="lfbench bench", unit="run", disable=not progress)
    for case in cases:
        lf = (ramp_lightfield if case.scene == "ramp" else two_plane_lightfield)(case.views, case.size, case.alpha_s)
        yardstick = yardstick_seconds(lf)
        jobs = []
        for label, spec, params in entries:
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    req = make_request(lf, spec, focus=focus, aperture=case.aperture)
                    warm = run_method(spec, lf, req, params)  # warm-up
                jobs.append((label, spec, req, params, [], 1 if warm.seconds > slow_seconds else repeats))
            except Exception as e:
                rows.append({"case": case.name, "shape": case.shape, "method": label, "status": "failed",
                             "error": f"{type(e).__name__}: {e}", **rec})
            bar.update(1)
        bar.total -= sum(repeats - n for *_, n in jobs)
        for rep in range(repeats):
            for _, spec, req, params, times, n in jobs:  # round-robin: side by side
                if rep >= n:
                    continue
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    r = run_method(spec, lf, req, params)
                times.append((r.seconds, r.prepare_seconds, r.render_seconds))
                bar.update(1)
        peaks = {label: _peak_mib(spec, lf, req, params) for label, spec, req, params, *_ in jobs} if memory else {}
        lf_mib = (lf.views.nbytes + (lf.disparity.nbytes if lf.disparity is not None else 0)) / 2**20
        for label, spec, req, params, times, n in jobs:
            t = np.array(times)
            rows.append({"peak_mib": peaks.get(label, float("nan")), "input_mib": lf_mib, "case": case.name, "shape": case.shape, "method": label, "status": "ok", "error": "",
                         "seconds": float(np.median(t[:, 0])), "spread": float(t[:, 0].max() - t[:, 0].min()),
                         "min_seconds": float(t[:, 0].min()), "yardstick_seconds": yardstick,
                         "prepare_seconds": float(np.median(t[:, 1])), "render_seconds": float(np.median(t[:, 2])),
                         "repeats": n, "two_phase": spec.two_phase, "aperture": case.aperture, "focus": focus,
                         "alpha_s": case.alpha_s, "paper_column": f"{case.paper[0]} a={case.paper[1]}" if case.paper else "",
                         **rec})
        del lf
    bar.close()
    df = pd.DataFrame(rows)
    first = ["case", "shape", "method", "seconds", "spread", "min_seconds", "yardstick_seconds", "prepare_seconds",
             "render_seconds", "peak_mib", "repeats", "status", "error"]
    return df[[c for c in first if c in df.columns] + [c for c in df.columns if c not in first]]


YARDSTICK_RUNS = 20


def yardstick_seconds(lf) -> float:
    """The yardstick every method's time is divided by: the mean of the views (one read of the light field),
    the minimum of :data:`YARDSTICK_RUNS` runs in this process."""
    import time

    best = math.inf
    for _ in range(YARDSTICK_RUNS):
        t0 = time.perf_counter()
        lf.views.mean(axis=(0, 1))
        best = min(best, time.perf_counter() - t0)
    return best


def _peak_mib(spec, lf, req, params) -> float:
    """Peak MiB of the Python/numpy allocations of one run of the method (tracemalloc; untimed)."""
    import tracemalloc

    from lfbench.refocusing.request import run_method

    tracemalloc.start()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            run_method(spec, lf, req, params)
        return tracemalloc.get_traced_memory()[1] / 2**20
    except Exception:
        return float("nan")
    finally:
        tracemalloc.stop()


def run_scaling(methods: list[str], options: BenchOptions = BenchOptions()):
    """Time `methods` along each axis of :data:`SCALING_AXES`; one row per axis, case and method (``x`` its value)."""
    import pandas as pd

    frames = []
    for axis, cases in SCALING_AXES.items():
        df = run_bench(cases, methods, options=dataclasses.replace(options, memory=False))
        df.insert(0, "axis", axis)
        df.insert(1, "x", [axis_value(axis, next(c for c in cases if c.name == n)) for n in df["case"]])
        frames.append(df)
    return pd.concat(frames, ignore_index=True)
