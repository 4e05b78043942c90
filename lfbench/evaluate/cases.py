"""Running cases: one scene's cases after its preparation, each timed, scored and saved.

* :func:`run_scene` loads (or renders) one scene, prepares it (:mod:`lfbench.evaluate.scene_prep`),
  then runs and saves each of its cases through the run folder; the in-process runner and each
  Dask task (:mod:`lfbench.evaluate.distributed`) call it alike;
* :func:`run_case` computes one case: its sub-grid (:meth:`Setting.on_grid`), the disparity its
  source gives, the method's image and times, and the scores against every reference;
* a group's lens (:class:`lfbench.core.lens.Lens`): the request refocuses the viewpoint (``centre``) on the
  tilted plane (``tilt``, in the sub-grid's units), and a shaped aperture's fields join the method's
  parameters; a method whose parameters lack those fields, or that does not declare a feature the request
  needs (``tilt``, ``wide_aperture``: :data:`lfbench.refocusing.registry.FEATURES`), is *skipped* with the reason;
* time: ``warmup`` runs (the first one's image is scored) then the median of ``repeats`` runs of
  the method alone (no I/O);
* a time limit (the suite's ``case_timeout_s``, ``lfbench run --case-timeout``): a case whose method runs
  (warm-ups and timed repeats together; not the scene's loading, the disparity estimate or the scoring)
  take longer fails, ``timed out after N s``, and the run goes on with the next case (:class:`TimeLimit`).

A case's record is written atomically after its image, so a case is complete or absent.  A failed
case is recorded with its error; a case that cannot run (no such disparity, the method raises
NotImplementedError) is *skipped*.  A case with a score outside its metric's valid range
(:func:`score_range_problem`) fails with that score named, and writes neither the score nor the image.
"""

from __future__ import annotations

import dataclasses
import math
import signal
import threading
import time
import traceback
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from lfbench.core.atomic import atomic_file
from lfbench.core.lightfield import LightField
from lfbench.evaluate import machine
from lfbench.evaluate import metrics, sensor
from lfbench.evaluate.perturb import is_perturbed, perturbed_disparity
from lfbench.evaluate.protocol import ESTIMATED, Case, SetupError, Setting, scene_key
from lfbench.evaluate.runfolder import RunFolder
from lfbench.evaluate.scene_prep import (Prepared, fractional_study, lens_request, load_lightfield, prepare_scene,
                                         save_png, save_render_info, save_spectrum)
from lfbench.evaluate.suite import Suite
from lfbench.ops.jit import compilations
from lfbench.refocusing.registry import METHODS
from lfbench.refocusing.request import MethodError, make_request, run_method


def _gt(lf: LightField):
    """The light field's own (ground-truth) disparity."""
    return lf.disparity if lf.disparity is not None else lf.centre_disparity


DISPARITY_SOURCES: dict[str, Callable[[LightField], np.ndarray | None]] = {"gt": _gt}
"""Name -> function(light field as the method sees it) -> disparity or None (skipped).

``estimated`` is the suite's estimator (:func:`_disparity_for`; a new estimator is a plugin of
:mod:`lfbench.estimate`); ``none`` is implicit: the source of every method with ``needs="none"``;
``gt+noise:SIGMA``, ``gt+outliers:RATE`` are the ground truth with errors (:mod:`lfbench.evaluate.perturb`)."""


class Skip(Exception):
    """A case that cannot run (recorded as skipped, NaN)."""


@dataclass(frozen=True)
class Timing:
    """How a case is timed: ``warmup`` runs, then the median of ``repeats``; a first run over
    ``slow_seconds`` is the only one.  ``timeout_s``: the seconds all of them may take (None: no limit)."""

    repeats: int
    warmup: int
    slow_seconds: float
    timeout_s: float | None = None


class CaseTimeout(Exception):
    """Raised in a case's method runs when its time limit is over (:class:`TimeLimit`)."""


def time_limit_problem() -> str | None:
    """Why this thread cannot stop a case at its time limit (no SIGALRM, or not the main thread); None when it can."""
    if not hasattr(signal, "SIGALRM") or not hasattr(signal, "setitimer"):
        return "this platform has no SIGALRM"
    if threading.current_thread() is not threading.main_thread():
        return "cases run outside the main thread, where no signal reaches them"
    return None


class TimeLimit:
    """``with TimeLimit(seconds):`` raises :class:`CaseTimeout` in the block once `seconds` are over (None: no limit).

    A POSIX interval timer (``signal.setitimer``) sends SIGALRM; Python runs the handler, which raises, between two
    of its bytecodes, so a compiled kernel (numba, numpy, Dr.Jit) that does not return to Python is stopped only
    when it does.  The timer fires again every second (every `seconds` when shorter) after the limit, so a method
    that catches the exception and goes on is interrupted again (one that swallows every exception in a loop cannot
    be stopped this way); :attr:`fired` tells a caller that the limit was reached, whatever the method made of the
    exception.  It works in the main thread of a platform with SIGALRM (:func:`time_limit_problem`); the
    runner warns and runs without a limit elsewhere.  The previous SIGALRM handler and timer are restored on exit.
    """

    def __init__(self, seconds: float | None):
        self.seconds = seconds
        self.fired = False
        self._armed = False
        self._previous = None
        self._pending = (0.0, 0.0)
        self._start = 0.0

    def _on_alarm(self, signum, frame):
        if self._armed:
            self.fired = True
            raise CaseTimeout(f"timed out after {self.seconds:g} s")

    def __enter__(self):
        if self.seconds is None:
            return self
        self._previous = signal.signal(signal.SIGALRM, self._on_alarm)
        self._start = time.monotonic()
        self._armed = True
        self._pending = signal.setitimer(signal.ITIMER_REAL, self.seconds, min(self.seconds, 1.0))
        return self

    def __exit__(self, *exc):
        if self.seconds is None:
            return False
        self._armed = False
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, signal.SIG_DFL if self._previous is None else self._previous)
        left, interval = self._pending
        if left > 0:  # someone else's timer was running: it goes on, less the time spent here
            signal.setitimer(signal.ITIMER_REAL, max(left - (time.monotonic() - self._start), 1e-3), interval)
        return False


@dataclass(frozen=True)
class RunState:
    """What the run loop holds while it works through the scenes."""

    suite: Suite
    folder: RunFolder
    repeats: int
    cache_dir: str | Path | None
    progress: bool
    records: dict  # case key -> record, filled as cases finish
    bar: object  # a progress bar (tqdm's set_postfix_str and update)
    case_timeout: float | None = None  # seconds a case's method runs may take (None: no limit)


def enforceable_timeout(seconds: float | None) -> float | None:
    """`seconds` when this thread can hold a case to them (:func:`time_limit_problem`); else None, with a
    RuntimeWarning saying that the cases run without a limit."""
    problem = None if seconds is None else time_limit_problem()
    if problem:
        warnings.warn(f"case_timeout_s = {seconds:g} s is not enforced: {problem}; the cases run without a time limit",
                      RuntimeWarning, stacklevel=2)
        return None
    return seconds


def run_scene(run: RunState, gi: int, group_cases: list[Case]) -> None:
    """Load (or render) one scene, then run and save each of its cases; a scene that cannot load fails its cases."""
    suite, folder, bar = run.suite, run.folder, run.bar
    sc = group_cases[0].scene
    skey = scene_key(suite, gi, sc)
    bar.set_postfix_str(f"{sc.name}: loading")
    try:
        lf = load_lightfield(suite, gi, sc, cache_dir=run.cache_dir, progress=run.progress)
        prep = prepare_scene(suite, gi, lf, folder=folder, skey=skey, cache_dir=run.cache_dir,
                             views_key=scene_key(suite, gi, sc, with_lens=False))
        noise = suite.groups[gi].sensor_noise
        if noise is not None:  # after the references: they stay clean (lfbench.evaluate.sensor)
            # seeded by the scene's identity, not its cache key (which moves with the renderer's code)
            prep = dataclasses.replace(prep, lf=sensor.noisy(prep.lf, noise, f"{suite.groups[gi].preset}/{sc.name}"))
    except (ValueError, RuntimeError) as e:  # OSError, MemoryError and bugs go through as they are
        raise SetupError(f"scene {sc.name!r} could not be prepared: {type(e).__name__}: {e}") from e
    save_spectrum(folder, suite.groups[gi], sc.name, lf)
    save_render_info(folder, suite.groups[gi], sc.name, lf)
    ff = suite.fractional_focus
    if ff and ff.group == gi and ff.scene == sc.name:
        fractional_study(suite, prep, folder)
    timing = Timing(run.repeats, suite.warmup, suite.slow_seconds, enforceable_timeout(run.case_timeout))
    for c in group_cases:
        bar.set_postfix_str(f"{sc.name} {c.method} a={c.alpha_s} {c.disparity}")
        rec = run_case(suite, c, prep, timing)
        rec["scene_key"] = skey
        folder.write_record(c.key, rec)  # the completion marker, written last (with its sha256)
        run.records[c.key] = rec
        bar.update(1)


def _record(suite: Suite, case: Case, prep: Prepared, lf: LightField, s: Setting) -> dict:
    """The case's identity and the protocol's numbers (`s`: its setting on `lf`'s grid), before it runs."""
    g = suite.groups[case.group]
    return {
        "key": case.key, "suite": suite.name, "preset": g.preset, "scene": case.scene.name, "method": case.method,
        "alpha_s": case.alpha_s, "disparity": case.disparity, "params": case.params, "focus": s.focus,
        "aperture": s.aperture, "focus_full": s.full_focus, "aperture_full": s.full_aperture,
        "focus_midpoint": prep.midpoint, "d_min": prep.d_range[0], "d_max": prep.d_range[1], "crop": prep.crop,
        "d_range_source": prep.range_source, "floors": dict(prep.floors or {}),
        "grid": "x".join(map(str, lf.grid_shape)), "size": "x".join(map(str, lf.image_shape)),
        "render_preset": g.render_preset if case.scene.kind != "lightfield" else "", "lens": g.lens.label(),
        "camera_blur": float(prep.lf.meta.get("camera_blur_px", math.nan)),  # a saved light field: what it was made with
        **scene_kind(g, prep.lf),
        **machine.record(),
    }


def scene_kind(g, lf: LightField) -> dict:
    """What the rows say of the scene's kind: its hard-case ``category`` (the group's, else the scene's sidecar's),
    the ``transport`` and ``max_depth`` it was rendered with (lfbench.render.transport) and the views'
    ``sensor_noise`` ("" for none)."""
    params = lf.meta.get("scene_params") or {}
    depth = lf.meta.get("max_depth")
    return {"category": g.category or params.get("category", ""), "transport": lf.meta.get("transport", ""),
            "max_depth": math.nan if depth is None else int(depth),
            "sensor_noise": g.sensor_noise.label() if g.sensor_noise is not None else ""}


def run_case(suite: Suite, case: Case, prep: Prepared, timing: Timing) -> dict:
    """Compute one case (image, timing, scores) and return its record (not yet saved)."""
    lf = prep.lf.subsample(case.alpha_s) if case.alpha_s > 1 else prep.lf
    try:
        setting = prep.setting.on_grid(case.alpha_s)
    except ValueError as e:  # a viewpoint off this sub-grid (a saved light field's grid is known once loaded)
        raise SetupError(f"{case.scene.name} groups[{case.group}] alpha_s={case.alpha_s}: {e}") from None
    rec = _record(suite, case, prep, lf, setting)
    spec = METHODS.get(case.method)
    try:
        request_kwargs = _disparity_for(case, lf, suite, prep, setting)
        params = spec.make_params(**_lens_params(case, setting))
    except Skip as e:
        rec.update(status="skipped", error=str(e))
        return rec
    rec.update(request_kwargs.pop("_estimate", {}))
    seen = lf.without_truth(keep_disparity=_from_truth(case.disparity))  # what the method may read
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            request = make_request(seen, spec, focus=setting.focus, aperture=setting.aperture,
                                   **request_kwargs, **lens_request(lf, setting))
        except ValueError as e:
            if _missing_features(spec, lf, setting):  # a lens the method does not declare it serves: skipped
                rec.update(status="skipped", error=str(e))
                return rec
            # the suite asks this light field for something impossible: not a result
            raise SetupError(f"{case.scene.name} {case.method} alpha_s={case.alpha_s}: {e}") from None
        limit = TimeLimit(timing.timeout_s)
        try:
            with limit:
                image, times, source = _timed_runs(spec, seen, request, params, timing)
        except (CaseTimeout, NotImplementedError, MethodError, ValueError) as e:
            rec.update(_failure(e, limit, case), warnings=_messages(caught))
            return rec
        if limit.fired:  # the method caught the time limit's exception and returned late: it still ran too long
            rec.update(_failure(CaseTimeout(), limit, case), warnings=_messages(caught))
            return rec
    rec["warnings"] = _messages(caught)
    rec["method_range_source"] = method_range_source(source, case.disparity, rec.get("estimator", ""))
    t = np.array(times)
    rec.update(status="ok", error="", seconds=float(np.median(t[:, 0])), seconds_spread=float(t[:, 0].max() - t[:, 0].min()),
               prepare_seconds=float(np.median(t[:, 1])), render_seconds=float(np.median(t[:, 2])), repeats=len(times))
    rec["scores"] = _scores(prep, case, image)
    problem = score_range_problem(case, rec["scores"])
    if problem:  # a metric (or the image it scored) is broken: the case fails rather than write the number
        del rec["scores"]
        rec.update(status="failed", error=f"score out of range: {problem}")
        return rec
    save_png(prep.folder.case_image(case.key), image)
    return rec


def _failure(e: BaseException, limit: TimeLimit, case: Case) -> dict:
    """The status and error of a case whose method runs raised `e`: failed at its time limit (whatever the method
    made of it), skipped for NotImplementedError, else failed with the method's own error (a result)."""
    if limit.fired:
        return {"status": "failed", "error": f"method {case.method!r} timed out after {limit.seconds:g} s "
                                             "(case_timeout_s)"}
    if isinstance(e, NotImplementedError):
        return {"status": "skipped", "error": f"NotImplementedError: {e}"}
    return {"status": "failed", "error": f"{type(e).__name__}: {e}", "traceback": traceback.format_exc(limit=8)}


def _lens_params(case: Case, setting: Setting) -> dict:
    """The case's parameters with a shaped lens's aperture fields merged in; Skip naming the method and the
    fields when its parameters have none of that name."""
    lens = setting.lens
    if not lens.shaped:
        return dict(case.params)
    lacking = [k for k in lens.aperture if k not in case.params]
    if lacking:
        raise Skip(f"method {case.method!r} takes no aperture parameter {', '.join(lacking)}, so it cannot use the "
                   f"lens {lens.label()!r}")
    return {**case.params, **lens.aperture}


def _missing_features(spec, lf: LightField, setting: Setting) -> list[str]:
    """The features (:data:`lfbench.refocusing.registry.FEATURES`) the setting's request on `lf` needs and the
    method does not declare: ``tilt`` for a tilted plane, ``wide_aperture`` for a rho_A past the views' reach."""
    from lfbench.core import rules

    need = ["tilt"] if setting.lens.tilted else []
    offsets = lf.view_offsets(lf.view_coords[setting.view])
    if rules.reach_problem(setting.aperture, offsets, "the grid"):
        need.append("wide_aperture")
    return [f for f in need if f not in spec.features]


def _scores(prep: Prepared, case: Case, image: np.ndarray) -> dict:
    """Every metric of `image` against each reference (a missing reference: skipped, with its reason); regions
    are those of the viewpoint's ground truth at d_F(x, y) (:func:`lfbench.evaluate.scene_prep.scene_regions`)."""
    truth = metrics.Truth(disparity=prep.truth, focus=prep.focus, aperture=prep.aperture,
                          scene=case.scene.name, regions=prep.regions)
    scores = {}
    for name, ref in prep.references.items():
        if isinstance(ref, str):
            scores[name] = {"status": "skipped", "error": ref}
        else:
            scores[name] = {"status": "ok", "metrics": metrics.score_all(ref, image, prep.crop, truth=truth)}
    return scores


def score_range_problem(case: Case, scores: dict) -> str | None:
    """The first score of a case's `scores` (:func:`_scores`) outside its metric's valid range
    (:func:`lfbench.evaluate.metric_registry.range_problem`), naming the row - scene, method, alpha_s, disparity,
    reference - the metric and the value; None when every score is admitted (NaN, not scored, always is)."""
    from lfbench.evaluate.metric_registry import range_problem

    for ref, s in scores.items():
        for name, m in (s.get("metrics") or {}).items():
            where = (f"scene={case.scene.name} method={case.method} alpha_s={case.alpha_s} "
                     f"disparity={case.disparity} reference={ref}")
            problem = range_problem(name, m["value"], where)
            if problem:
                return problem
    return None


def _from_truth(source: str) -> bool:
    """Whether a row's disparity source is the ground truth or made from it (``gt``, ``gt+noise:...``): its
    method may read the light field's own disparity; every other row's method sees none."""
    return source in DISPARITY_SOURCES or is_perturbed(source)


def method_range_source(noted: str, source: str, estimator: str = "") -> str:
    """The ``method_range_source`` column: where the method's own disparity range came from - ``none``,
    ``views``, ``params``, or, where it took the request's map (``noted == "request"``), the row's source:
    ``gt``, ``estimated:<estimator>``, or the perturbed label (``gt+noise:0.25``)."""
    if noted != "request":
        return noted
    if source == ESTIMATED:
        return f"estimated:{estimator}" if estimator else "estimated"
    return source


def _disparity_for(case: Case, lf: LightField, suite: Suite, prep: Prepared, setting: Setting) -> dict:
    """``{"disparity": map}`` from the case's disparity source, ``{}`` for ``none``; Skip when unavailable.

    ``estimated`` is the suite's estimator run on `lf`, the light field the method sees
    (:mod:`lfbench.evaluate.estimates`: cached, scored against the ground truth); its record goes
    into ``{"estimate": ...}`` beside the map.  The estimators estimate the centre view's map, so at another
    viewpoint ``estimated`` is skipped; ``gt`` and its perturbations there need every view's ground truth
    (the request takes the viewpoint's map from it).
    """
    if case.disparity == "none":
        return {}
    off_centre = setting.view != lf.centre_index
    if off_centre and case.disparity == ESTIMATED:
        raise Skip(f"no estimated disparity at viewpoint {setting.lens.label()}: the estimators estimate the centre "
                   "view's map")
    if off_centre and lf.disparity is None:
        raise Skip(f"the light field has no ground-truth disparity at viewpoint {setting.lens.label()} (only the "
                   "centre view's)")
    if case.disparity == ESTIMATED:
        from lfbench.evaluate.estimates import estimate_for_case

        try:
            est = estimate_for_case(lf, scene_key=prep.views_key or prep.scene_key, alpha_s=case.alpha_s, estimator=suite.estimator,
                                    params=suite.estimator_params, cache_dir=prep.cache_dir)
        except ValueError as e:  # an estimator that cannot serve this light field (too few views, ...)
            raise Skip(f"no estimated disparity: {e}") from None
        _save_estimate(prep.folder.estimate(suite.groups[case.group].preset, case.scene.name, case.alpha_s,
                                            est.estimator), case, est, lf)
        info = {"estimator": est.estimator, "estimate_seconds": est.seconds,
                **{f"est_{k}": v for k, v in est.accuracy.items() if k != "pixels"}}
        return {"disparity": est.disparity, "_estimate": info}
    if is_perturbed(case.disparity):  # seeded by the scene's identity and the label: one map for every method of the case
        seed = f"{suite.groups[case.group].preset}/{case.scene.name}"
        d = perturbed_disparity(_gt(lf), case.disparity, scale=case.alpha_s, seed_key=seed)
        if d is None:
            raise Skip(f"the light field has no ground-truth disparity to perturb ({case.disparity!r})")
        return {"disparity": d}
    if case.disparity not in DISPARITY_SOURCES:
        raise Skip(f"disparity source {case.disparity!r} is not available (known: {', '.join(DISPARITY_SOURCES)}, {ESTIMATED})")
    d = DISPARITY_SOURCES[case.disparity](lf)
    if d is None:
        raise Skip(f"the light field has no {case.disparity!r} disparity")
    return {"disparity": d}


def _save_estimate(path: Path, case: Case, est, lf: LightField) -> None:
    """The estimated and ground-truth centre maps, in full-grid px, for ``disparity.png`` (once per scene, alpha_s)."""
    if path.is_file():
        return
    gt = lf.centre_disparity
    with atomic_file(path, "wb") as f:
        np.savez_compressed(f, estimate=est.disparity / case.alpha_s,
                            truth=(gt / case.alpha_s) if gt is not None else np.full_like(est.disparity, np.nan))


def _timed_runs(spec, lf: LightField, request, params, timing: Timing):
    """(image of the first run, [(seconds, prepare, render)] of the timed runs, its ``range_source``): warm-ups, then
    the median's samples."""
    with compilations() as compiling:
        first = run_method(spec, lf, request, params)  # the first run is a warm-up and gives the image
    source = first.range_source
    if first.seconds > timing.slow_seconds and compiling.count:
        # slow because numba compiled (or loaded) kernels in it: a one-time cost of the process, not the method's;
        # the next run says whether the method itself is slow
        first = dataclasses.replace(run_method(spec, lf, request, params), image=first.image)
    if first.seconds > timing.slow_seconds:  # a slow method: its own first run is the one timing (warm-up is noise there)
        return first.image, [(first.seconds, first.prepare_seconds, first.render_seconds)], source
    for _ in range(max(timing.warmup, 1) - 1):
        run_method(spec, lf, request, params)
    times = []
    for _ in range(timing.repeats):
        r = run_method(spec, lf, request, params)
        times.append((r.seconds, r.prepare_seconds, r.render_seconds))
    return first.image, times, source


def _messages(caught) -> list[str]:
    """Distinct warning messages of a case, in order, with their category."""
    return list(dict.fromkeys(f"{w.category.__name__}: {w.message}" for w in caught))
