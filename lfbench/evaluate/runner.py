"""Run a suite: every (scene, method, alpha_s, disparity) case, cached, resumable; then the reports.

Protocol (the reasons are in ``reports/README.md``):

* refocus the centre view with rho_A = (N - 1) / 2 original view steps (half
  the camera array), i.e. rho_A / alpha_s on the subsampled grid;
* d_F at the middle of the disparity range, (d_min + d_max) / 2 (the paper
  prints (d_max - d_min) / 2, a misprint for the midpoint); rendered scenes
  put their focal plane there (``focus="middle"``), so d_F = 0 and the
  in-focus region is never resampled.  A stored reference whose focus lies
  within the in-focus band 1 / (2 rho_A) of the midpoint (Eq. 8) is taken as
  the focus, so that d_F matches the thin-lens render exactly;
* references ``dense_sas`` (``sas`` on the full grid, the paper's protocol)
  and ``thin_lens`` (the Mitsuba render stored in the light field);
* scores through :mod:`lfbench.evaluate.metrics` (one colour pipeline, one crop);
* time: ``warmup`` runs (the first one's image is scored) then the median of
  ``repeats`` runs of :func:`lfbench.refocus_timed` (method alone, no I/O).

Cache: ``OUT/cases/<key>.json`` per case, written atomically after its image
(``<key>.png``, 8-bit sRGB for visuals) so a case is complete or absent; the
key hashes every input that changes the result (scene, grid, method, its
parameters and source, alpha_s, disparity source, references, lfbench core
sources).  A failed case is recorded with its error and retried only with
``retry_failed``; a case that cannot run (no such disparity, the method raises
NotImplementedError) is *skipped*.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import sys
import time
import traceback
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from lfbench.evaluate import machine as _machine
from lfbench.evaluate import metrics
from lfbench.evaluate.codeversion import module_version, object_version
from lfbench.evaluate.results import rows_from_record, wide_frame, write_results
from lfbench.core.atomic import atomic_file, write_json
from lfbench.core.lightfield import LightField
from lfbench.core.outdir import claim_output_dir
from lfbench.refocusing.registry import METHODS, Needs
from lfbench.refocusing.request import MethodError, make_request, run_method
from lfbench.evaluate.suite import Suite, load_suite, preset_grid_views
from lfbench.render.scene import resolve_scene

PROTOCOL_VERSION = 1
FRACTIONAL_FILE = "fractional_focus.json"  # the fractional-focus study's numbers; the report renders its .md


# ------------------------------------------------------------ disparity sources
def _gt(lf: LightField):
    """The light field's own (ground-truth) disparity."""
    return lf.disparity if lf.disparity is not None else lf.centre_disparity


ESTIMATED = "estimated"  # the source that runs the suite's disparity estimator (lfbench.evaluate.estimates)
DISPARITY_SOURCES: dict[str, Callable[[LightField], np.ndarray | None]] = {"gt": _gt}
"""Name -> function(light field as the method sees it) -> disparity or None (skipped).

Other sources plug in with ``register_disparity_source(name, fn)``, ``fn`` taking the
(subsampled) light field the method sees.  ``estimated`` is built in (the suite's
estimator, :func:`_disparity_for`); ``none`` is implicit: the source of every method
with ``needs="none"``."""


def register_disparity_source(name: str, fn: Callable[[LightField], np.ndarray | None]) -> None:
    if name in DISPARITY_SOURCES or name in ("none", ESTIMATED):
        raise ValueError(f"disparity source {name!r} is registered already")
    DISPARITY_SOURCES[name] = fn


class Skip(Exception):
    """A case that cannot run (recorded as skipped, NaN)."""


class SetupError(ValueError):
    """The run's setup or environment failed (a scene that cannot load, a request the suite makes impossible).

    Never cached as a result: the run stops (``lfbench run`` exits 2) and a rerun
    after the cause is fixed computes the cases.
    """


# ------------------------------------------------------------------- hashing
def _h(obj) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True, default=str).encode()).hexdigest()[:16]


def _file_hash(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()[:16]


def method_version(spec) -> str:
    """Version of the code a method runs (asv-style): its module's import closure, or its whole package
    for a method family (:func:`lfbench.evaluate.codeversion.object_version`); edited code never reuses old results."""
    try:
        return object_version(spec.impl)
    except (ValueError, OSError, SyntaxError):
        return _h(spec.source)


def core_version() -> str:
    """Version of the protocol code every case runs through (this runner's import closure: metrics,
    light field, request validation, ...)."""
    return module_version(__name__)


def _renderer_version() -> str:
    return module_version("lfbench.render.grid")


# --------------------------------------------------------------------- plan
@dataclass
class Case:
    group: int
    scene: object  # SceneSpec
    method: str
    alpha_s: int
    disparity: str
    params: dict
    key: str = ""


def preset_views(render_preset: str, views: int | None, scene=None) -> int | None:
    """Grid size a scene will be rendered with: `views`, else the preset's, else the scene sidecar's."""
    if views:
        return views
    if render_preset == "scene":
        try:
            p = resolve_scene(scene).params
        except (ValueError, OSError):
            return None
        return int(p.views) if p is not None else None
    return preset_grid_views(render_preset)


def scene_key(suite: Suite, gi: int, scene, references=()) -> str:
    """Identity of a group's scene before loading it (the light-field cache key)."""
    g = suite.groups[gi]
    if scene.kind == "lightfield":
        folder = Path(scene.source)
        files = sorted((p.name, p.stat().st_size, int(p.stat().st_mtime)) for p in folder.iterdir() if p.is_file())
        meta = next((folder / n for n in ("lightfield.json", "parameters.cfg") if (folder / n).is_file()), None)
        return _h({"kind": "lightfield", "path": str(folder), "json": _file_hash(meta) if meta else "", "files": files})
    try:
        content = resolve_scene(scene.source).content_hash()
    except Exception as e:  # unknown scene: the case records the failure
        content = f"unresolved: {e}"
    spec = {"kind": scene.kind, "source": scene.source, "content": content, "preset": g.render_preset,
            "views": g.views, "size": g.size, "focus": g.focus, "references": list(references),
            "renderer": _renderer_version()}
    if g.camera_blur:  # absent at 0: the keys of sharp scenes are what they were before the blur existed
        spec["camera_blur"] = g.camera_blur
    return _h(spec)


def plan(suite: Suite, methods: list[str] | None = None) -> list[Case]:
    """Every case of the suite, in run order (scene by scene), with its cache key."""
    names = _methods(suite, methods)
    specs = {m: METHODS.get(m) for m in names}
    refs_id = {}
    if "dense_sas" in suite.references and "sas" in METHODS:
        refs_id["dense_sas"] = method_version(METHODS.get("sas"))
    if "thin_lens" in suite.references:
        refs_id["thin_lens"] = 1
    for g in suite.groups:
        for sc in g.scenes:
            _check_scene_usable(sc, suite)
    cases = []
    core = core_version()
    for m, spec in specs.items():
        p = spec.make_params(**suite.params.get(m, {}))  # bad parameters fail before any work
        suite_params = dataclasses.asdict(p)
        specs[m] = (spec, suite_params)
    for gi, g in enumerate(suite.groups):
        for sc in g.scenes:
            skey = scene_key(suite, gi, sc)
            for m, (spec, params) in specs.items():
                if m in g.skip_methods:
                    continue
                sources = ["none"] if spec.needs is Needs.NONE else [s for s in suite.disparity if s != "none"]
                if m in suite.gt_only:
                    sources = [s for s in sources if s == "gt"]
                for a in g.alpha_s:
                    for src in sources:
                        c = Case(gi, sc, m, a, src, params)
                        est = _estimator_id(suite) if src == ESTIMATED else None
                        c.key = _h({"v": PROTOCOL_VERSION, "scene": skey, "method": m, "mv": method_version(spec),
                                    "params": params, "alpha": a, "disparity": src, "refs": refs_id, "core": core,
                                    "crop": suite.crop, "focus": g.focus, "preset": g.preset, "estimator": est})
                        cases.append(c)
    return cases


def _check_scene_usable(scene, suite: Suite) -> None:
    """A saved light field needs disparity for the protocol's focus (the middle of its range): ground truth,
    or - for a folder without it - the suite's estimate (``estimated`` among its disparity sources)."""
    if scene.kind != "lightfield":
        return
    meta = Path(scene.source) / "lightfield.json"
    if not meta.is_file():  # another tool's folder (lfbench.core.formats)
        folder = Path(scene.source)
        if ESTIMATED in suite.disparity:
            return  # no ground truth: the focus comes from the estimate (prepare_scene)
        if not any((folder / n).is_file() for n in ("gt_disp_lowres.pfm", "gt_depth_lowres.pfm")):
            raise SetupError(f"scene {scene.name!r}: {folder} has no ground-truth disparity, so the protocol's focus "
                             "(the middle of the disparity range) must come from an estimate: add \"estimated\" to "
                             "the suite's disparity sources")
        return
    try:
        arrays = json.loads(meta.read_text()).get("arrays", {})
    except (OSError, ValueError, AttributeError) as e:
        raise SetupError(f"scene {scene.name!r}: {meta} cannot be read: {e}") from None
    if not isinstance(arrays, dict) or "disparity" not in arrays:
        raise SetupError(f"scene {scene.name!r}: {scene.source} has no disparity, so the protocol's focus "
                         "(the middle of the disparity range) is undefined")


def _estimator_id(suite: Suite) -> list:
    """What an estimated case's result depends on besides the protocol: the estimator, its code, its parameters."""
    from lfbench.estimate import DEFAULT_ESTIMATOR, ESTIMATORS

    name = suite.estimator or DEFAULT_ESTIMATOR
    spec = ESTIMATORS.get(name)
    return [name, object_version(spec.fn), sorted(suite.estimator_params.items())]


def _methods(suite: Suite, methods: list[str] | None) -> list[str]:
    known = METHODS.names()
    chosen = list(suite.methods) if suite.methods is not None else known
    for m in chosen:
        METHODS.get(m)  # unknown -> KeyError with "did you mean"
    if methods:
        for m in methods:
            METHODS.get(m)
            if m not in chosen:
                raise ValueError(f"--methods: {m!r} is not in suite {suite.name!r} (its methods: {', '.join(chosen)})")
        chosen = [m for m in chosen if m in methods]
    if not chosen:
        raise ValueError("no method to run: none is registered (see `lfbench methods`)")
    return chosen


# ------------------------------------------------------------------ scenes
@dataclass
class Prepared:
    """A scene ready to score against: light field, protocol numbers, reference images."""

    lf: LightField
    focus: float  # d_F on the full grid
    aperture: float  # rho_A on the full grid
    midpoint: float
    d_range: tuple[float, float]
    crop: int
    references: dict  # name -> image or an error string (skipped)
    scene_key: str = ""
    cache_dir: str | Path | None = None  # the render cache, where estimates are cached too
    cases_dir: Path | None = None  # where the run keeps its data (estimated maps for the report's figure)
    range_source: str = "gt"  # where d_min, d_max (so d_F and the crop) came from: "gt" or "estimated:<estimator>"
    regions: dict | None = None  # lfbench.evaluate.regions of the centre's ground truth at (focus, aperture), once per scene


def load_lightfield(suite: Suite, gi: int, scene, *, cache_dir=None, progress=True) -> LightField:
    """Render (cached by the renderer) or load the light field of a scene."""
    g = suite.groups[gi]
    if scene.kind == "lightfield":
        from lfbench.core.lightfield import load

        return load(scene.source)
    try:
        from lfbench.render.grid import render_lightfield
    except ImportError as e:
        raise RuntimeError(f"scene {scene.name!r} needs lfbench.render.grid, which cannot be imported ({e})") from None
    n = preset_views(g.render_preset, g.views, scene.source)
    rho = (n - 1) / 2 if n else None
    refs = [(0.0, rho)] if rho else []
    ff = suite.fractional_focus
    if ff is not None and ff.group == gi and ff.scene == scene.name and rho and ff.focus != 0.0:
        refs.append((ff.focus, rho))
    kwargs = dict(focus="middle", references=refs, cache_dir=cache_dir, progress=progress, camera_blur=g.camera_blur)
    if g.views:
        kwargs["views"] = g.views
    if g.size:
        kwargs["size"] = g.size
    preset = None if g.render_preset == "scene" else g.render_preset
    lf = render_lightfield(scene.source, preset=preset, **kwargs)
    if g.focus != "middle" and rho:
        d_min, d_max = lf.disparity_range()
        d_end = d_max if g.focus == "near" else d_min
        if lf.reference(d_end, (min(lf.grid_shape) - 1) / 2) is None:
            # A second call adds the thin-lens image at the extreme focus (views come from the cache).
            lf = render_lightfield(scene.source, preset=preset, **{**kwargs, "references": refs + [(d_end, rho)]})
    return lf


#: Without ground truth the disparity range is that of the suite's estimate on the full grid, between
#: these percentiles (an estimate's outliers would otherwise set d_F and the crop).
ESTIMATED_RANGE_PERCENTILES = (0.5, 99.5)


def prepare_scene(suite: Suite, gi: int, lf: LightField, *, cases_dir: Path, skey: str, cache_dir=None) -> Prepared:
    g = suite.groups[gi]
    S, T = lf.grid_shape
    rho = (min(S, T) - 1) / 2
    if rho <= 0:
        raise ValueError(f"a {S}x{T} grid has no aperture to refocus with")
    range_source = "gt"
    if lf.centre_disparity is not None:
        d_min, d_max = lf.disparity_range()
    else:  # a folder without ground truth: the range of the suite's estimate (cached like any estimate)
        from lfbench.evaluate.estimates import estimate_for_case

        est = estimate_for_case(lf, scene_key=skey, alpha_s=1, estimator=suite.estimator,
                                params=suite.estimator_params, cache_dir=cache_dir)
        d_min, d_max = (float(v) for v in np.percentile(est.disparity, ESTIMATED_RANGE_PERCENTILES))
        range_source = f"estimated:{est.estimator}"
    mid = 0.5 * (d_min + d_max)
    if g.focus == "near":
        focus = d_max
    elif g.focus == "far":
        focus = d_min
    else:
        focus = mid
        near = [r.focus for r in lf.references if abs(r.aperture - rho) < 1e-6 and abs(r.focus - mid) <= 0.5 / rho]
        if near:
            focus = min(near, key=lambda f: abs(f - mid))
    crop = suite.crop if suite.crop is not None else metrics.border_crop(rho, focus, (d_min, d_max))
    refs: dict = {}
    for name in suite.references:
        if name == "thin_lens":
            r = lf.reference(focus, rho)
            refs[name] = r.image if r is not None else f"no thin-lens reference at d_F={focus:g}, rho_A={rho:g} in the light field"
        elif name == "dense_sas":
            if "sas" not in METHODS:
                refs[name] = "method 'sas' is not registered"
                continue
            path = cases_dir / "refs" / f"{skey}-dense_sas-{_h([focus, rho, method_version(METHODS.get('sas'))])}.npy"
            if path.is_file():
                refs[name] = np.load(path)
            else:
                from lfbench.refocusing.request import refocus

                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    img = refocus(lf, "sas", focus=focus, aperture=rho)
                with atomic_file(path, "wb") as f:
                    np.save(f, img)
                refs[name] = img
    for name, img in refs.items():
        if not isinstance(img, str):
            _save_png(cases_dir / "refs" / f"{skey}-{name}.png", img)
    masks = None
    if lf.centre_disparity is not None:  # the scored regions, once per scene; saved for the visuals' crops
        from lfbench.evaluate.regions import regions

        masks = regions(lf.centre_disparity, focus=focus, aperture=rho)
        _save_regions(cases_dir / "refs" / f"{skey}-regions.png", masks)
    return Prepared(lf, focus, rho, mid, (d_min, d_max), crop, refs, scene_key=skey, range_source=range_source,
                    regions=masks)


def _save_regions(path: Path, r: dict) -> None:
    """Region masks (:func:`lfbench.evaluate.regions.regions`) as one 8-bit label image:
    0 in focus, 1 background, 2 foreground, + 4 inside the depth-edge band."""
    import imageio.v3 as iio

    label = (r["background"] * 1 + r["foreground"] * 2 + r["edges"] * 4).astype(np.uint8)
    with atomic_file(path, "wb") as f:
        f.write(iio.imwrite("<bytes>", label, extension=".png"))


def _save_png(path: Path, image: np.ndarray) -> None:
    import imageio.v3 as iio

    data = np.round(metrics.to_display(image) * 255).astype(np.uint8)
    with atomic_file(path, "wb") as f:
        f.write(iio.imwrite("<bytes>", data, extension=".png"))


# -------------------------------------------------------------------- cases
def run_case(suite: Suite, case: Case, prep: Prepared, *, repeats: int, warmup: int, cases_dir: Path) -> dict:
    """Compute one case (image, timing, scores) and return its record (not yet saved)."""
    g = suite.groups[case.group]
    lf = prep.lf.subsample(case.alpha_s) if case.alpha_s > 1 else prep.lf
    focus = prep.focus * case.alpha_s
    aperture = prep.aperture / case.alpha_s
    rec = {
        "key": case.key, "suite": suite.name, "preset": g.preset, "scene": case.scene.name, "method": case.method,
        "alpha_s": case.alpha_s, "disparity": case.disparity, "params": case.params, "focus": focus,
        "aperture": aperture, "focus_full": prep.focus, "aperture_full": prep.aperture,
        "focus_midpoint": prep.midpoint, "d_min": prep.d_range[0], "d_max": prep.d_range[1], "crop": prep.crop,
        "d_range_source": prep.range_source,
        "grid": "x".join(map(str, lf.grid_shape)), "size": "x".join(map(str, lf.image_shape)),
        "render_preset": g.render_preset if case.scene.kind != "lightfield" else "",
        "camera_blur": float(prep.lf.meta.get("camera_blur_px", math.nan)),  # a saved light field: what it was made with
        **_machine.record(),
    }
    try:
        request_kwargs = _disparity_for(case, lf, suite, prep)
    except Skip as e:
        rec.update(status="skipped", error=str(e))
        return rec
    rec.update(request_kwargs.pop("_estimate", {}))
    spec = METHODS.get(case.method)
    params = spec.make_params(**case.params)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            request = make_request(lf, spec, focus=focus, aperture=aperture, **request_kwargs)
        except ValueError as e:  # the suite asks this light field for something impossible: not a result
            raise SetupError(f"{case.scene.name} {case.method} alpha_s={case.alpha_s}: {e}") from None
        try:
            image, times = _timed_runs(spec, lf, request, params, repeats=repeats, warmup=warmup,
                                       slow_seconds=suite.slow_seconds)
        except NotImplementedError as e:
            rec.update(status="skipped", error=f"NotImplementedError: {e}", warnings=_messages(caught))
            return rec
        except (MethodError, ValueError) as e:  # the method's own failure on a valid request: a result
            rec.update(status="failed", error=f"{type(e).__name__}: {e}", warnings=_messages(caught),
                       traceback=traceback.format_exc(limit=8))
            return rec
    rec["warnings"] = _messages(caught)
    t = np.array(times)
    rec.update(status="ok", error="", seconds=float(np.median(t[:, 0])), seconds_spread=float(t[:, 0].max() - t[:, 0].min()),
               prepare_seconds=float(np.median(t[:, 1])), render_seconds=float(np.median(t[:, 2])), repeats=len(times))
    scores = {}
    for name, ref in prep.references.items():
        if isinstance(ref, str):
            scores[name] = {"status": "skipped", "error": ref}
        else:
            scores[name] = {"status": "ok", "metrics": metrics.score_all(
                ref, image, prep.crop, disparity=prep.lf.centre_disparity, focus=prep.focus, aperture=prep.aperture,
                scene=case.scene.name, regions=prep.regions)}
    rec["scores"] = scores
    _save_png(cases_dir / f"{case.key}.png", image)
    return rec


def _disparity_for(case: Case, lf: LightField, suite: Suite, prep: Prepared) -> dict:
    """``{"disparity": map}`` from the case's disparity source, ``{}`` for ``none``; Skip when unavailable.

    ``estimated`` is the suite's estimator run on `lf`, the light field the method sees
    (:mod:`lfbench.evaluate.estimates`: cached, scored against the ground truth); its record goes
    into ``{"estimate": ...}`` beside the map.
    """
    if case.disparity == "none":
        return {}
    if case.disparity == ESTIMATED:
        from lfbench.evaluate.estimates import estimate_for_case

        try:
            est = estimate_for_case(lf, scene_key=prep.scene_key, alpha_s=case.alpha_s, estimator=suite.estimator,
                                    params=suite.estimator_params, cache_dir=prep.cache_dir)
        except ValueError as e:  # an estimator that cannot serve this light field (too few views, ...)
            raise Skip(f"no estimated disparity: {e}") from None
        if prep.cases_dir is not None:
            _save_estimate(prep.cases_dir, suite.groups[case.group].preset, case, est, lf)
        info = {"estimator": est.estimator, "estimate_seconds": est.seconds,
                **{f"est_{k}": v for k, v in est.accuracy.items() if k != "pixels"}}
        return {"disparity": est.disparity, "_estimate": info}
    if case.disparity not in DISPARITY_SOURCES:
        raise Skip(f"disparity source {case.disparity!r} is not available (known: {', '.join(DISPARITY_SOURCES)}, {ESTIMATED})")
    d = DISPARITY_SOURCES[case.disparity](lf)
    if d is None:
        raise Skip(f"the light field has no {case.disparity!r} disparity")
    return {"disparity": d}


ESTIMATES_DIR = "estimates"  # under cases/: <preset>-<scene>-a<alpha_s>-<estimator>.npz, the maps the report draws


def _save_estimate(cases_dir: Path, preset: str, case: Case, est, lf: LightField) -> None:
    """The estimated and ground-truth centre maps, in full-grid px, for ``disparity.png`` (once per scene, alpha_s)."""
    from lfbench.core.atomic import atomic_file

    path = cases_dir / ESTIMATES_DIR / f"{preset}-{case.scene.name}-a{case.alpha_s}-{est.estimator}.npz"
    if path.is_file():
        return
    gt = lf.centre_disparity
    with atomic_file(path, "wb") as f:
        np.savez_compressed(f, estimate=est.disparity / case.alpha_s,
                            truth=(gt / case.alpha_s) if gt is not None else np.full_like(est.disparity, np.nan))


def _timed_runs(spec, lf: LightField, request, params, *, repeats: int, warmup: int, slow_seconds: float):
    """(image of the first run, [(seconds, prepare, render)] of the timed runs): warm-ups, then the median's samples."""
    first = run_method(spec, lf, request, params)  # the first run is a warm-up and gives the image
    if first.seconds > slow_seconds:  # a slow method: its own first run is the one timing (warm-up is noise there)
        return first.image, [(first.seconds, first.prepare_seconds, first.render_seconds)]
    for _ in range(max(warmup, 1) - 1):
        run_method(spec, lf, request, params)
    n = repeats
    times = []
    for _ in range(n):
        r = run_method(spec, lf, request, params)
        times.append((r.seconds, r.prepare_seconds, r.render_seconds))
    return first.image, times


def _messages(caught) -> list[str]:
    """Distinct warning messages of a case, in order, with their category."""
    return list(dict.fromkeys(f"{w.category.__name__}: {w.message}" for w in caught))


# --------------------------------------------------------------------- run
def run_suite(
    suite: Suite | str,
    *,
    out: str | Path,
    methods: list[str] | None = None,
    full: bool = False,
    repeats: int | None = None,
    progress: bool = True,
    cache_dir: str | Path | None = None,
    retry_failed: bool = False,
    force: bool = False,
    scheduler: str | None = None,
    workers: int | None = None,
):
    """Run (or resume) a suite into `out`: ``cases/``, ``results.csv``, ``run.json``; returns the results DataFrame.

    Eleven parameters: the suite and the ten options of ``lfbench run``, one to one.  ``scheduler``
    (a dask.distributed address) or ``workers`` (a local cluster of that many processes) run the
    scenes on Dask (:mod:`lfbench.evaluate.distributed`); the default runs them in this process.

    `out` must be lfbench's to write (:func:`lfbench.core.outdir.claim_output_dir`: new, empty, or
    marked by an earlier run; `force` accepts another non-empty folder).  The tables, plots and
    claims are the report stage's (:func:`lfbench.report.build_reports`).
    """
    if not isinstance(suite, Suite):
        suite = load_suite(suite, full=full)
    if repeats is not None and (isinstance(repeats, bool) or not isinstance(repeats, int) or not 1 <= repeats <= 1000):
        raise ValueError(f"repeats must be an integer in [1, 1000], got {repeats!r}")
    reps = repeats or suite.repeats
    if scheduler is not None and workers is not None:
        raise ValueError("give --scheduler (an existing cluster) or --workers (a local one), not both")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or not 1 <= workers <= 256):
        raise ValueError(f"workers must be an integer in [1, 256], got {workers!r}")
    if scheduler is not None and (not isinstance(scheduler, str) or not scheduler.strip()):
        raise ValueError(f"scheduler must be a dask.distributed address such as tcp://host:8786, got {scheduler!r}")
    if scheduler is not None or workers is not None:
        from lfbench.evaluate.distributed import _distributed

        _distributed()  # not installed: say so before any work
    cases = plan(suite, methods)  # first: bad methods or scenes fail before anything is written
    if cache_dir is not None:
        _check_writable_folder(cache_dir, "cache_dir")
    out = claim_output_dir(out, force=force, what="--out")
    cases_dir = _cases_dir(out)
    records, todo = _resume(cases, cases_dir, retry_failed)
    from tqdm import tqdm

    bar = tqdm(total=len(cases), initial=len(cases) - len(todo), desc=f"lfbench run {suite.name}", unit="case",
               disable=not progress, file=sys.stderr, dynamic_ncols=True)
    t_start = time.perf_counter()
    try:
        by_scene: dict = {}
        for c in todo:
            by_scene.setdefault((c.group, c.scene.name), []).append(c)
        if scheduler is not None or workers is not None:
            from lfbench.evaluate.distributed import run_scenes

            run_scenes(by_scene, suite=suite, out=out, cases_dir=cases_dir, repeats=reps, cache_dir=cache_dir,
                       records=records, bar=bar, scheduler=scheduler, workers=workers)
        else:
            run = _Run(suite, out, cases_dir, reps, cache_dir, progress, records, bar)
            for (gi, _), group_cases in by_scene.items():
                _run_scene(run, gi, group_cases)
    finally:
        bar.close()
    rows = []
    for c in cases:
        rows.extend(rows_from_record(records[c.key], suite.references))
    df = wide_frame(rows)
    write_results(df, out / "results.csv")
    write_json(out / "run.json", {"suite": suite.name, "suite_path": suite.path, "full": full, "repeats": reps,
                                  "cases": len(cases), "computed": len(todo),
                                  "scheduler": scheduler or (f"local cluster of {workers} workers" if workers else "in-process"),
                                  "wall_seconds": time.perf_counter() - t_start, **_machine.record()})
    return df


def _check_writable_folder(path, what: str) -> None:
    """Refuse, before any work, a folder that cannot be created or written (an environment error, never a result)."""
    import tempfile

    p = Path(path)
    try:
        p.mkdir(parents=True, exist_ok=True)
        tempfile.TemporaryFile(dir=p).close()
    except OSError as e:
        raise ValueError(f"{what} {str(path)!r} is not a writable folder: {e.strerror or e}") from None


def _cases_dir(out: Path) -> Path:
    """``OUT/cases``, created with a .gitignore (the per-case cache is never committed)."""
    cases_dir = out / "cases"
    cases_dir.mkdir(parents=True, exist_ok=True)
    gi_path = cases_dir / ".gitignore"
    if not gi_path.exists():
        gi_path.write_text("# per-case cache of `lfbench run` (images, JSON): never committed\n*\n")
    return cases_dir


def _resume(cases: list[Case], cases_dir: Path, retry_failed: bool) -> tuple[dict[str, dict], list[Case]]:
    """(records already computed, cases still to run): a complete case's JSON is its completion marker."""
    records: dict[str, dict] = {}
    todo = []
    for c in cases:
        rec = _read_record(cases_dir / f"{c.key}.json")
        if rec is not None and (not retry_failed or rec.get("status") != "failed"):
            records[c.key] = rec
        else:
            todo.append(c)
    return records, todo


@dataclass
class _Run:
    """What the run loop holds while it works through the scenes."""

    suite: Suite
    out: Path
    cases_dir: Path
    repeats: int
    cache_dir: str | Path | None
    progress: bool
    records: dict  # case key -> record, filled as cases finish
    bar: object  # the tqdm progress bar


def _run_scene(run: _Run, gi: int, group_cases: list[Case]) -> None:
    """Load (or render) one scene, then run and save each of its cases; a scene that cannot load fails its cases."""
    suite, cases_dir, records, bar = run.suite, run.cases_dir, run.records, run.bar
    sc = group_cases[0].scene
    skey = scene_key(suite, gi, sc)
    bar.set_postfix_str(f"{sc.name}: loading")
    try:
        lf = load_lightfield(suite, gi, sc, cache_dir=run.cache_dir, progress=run.progress)
        prep = prepare_scene(suite, gi, lf, cases_dir=cases_dir, skey=skey, cache_dir=run.cache_dir)
        prep.cache_dir, prep.cases_dir = run.cache_dir, run.cases_dir
    except (ValueError, RuntimeError) as e:  # OSError, MemoryError and bugs go through as they are
        raise SetupError(f"scene {sc.name!r} could not be prepared: {type(e).__name__}: {e}") from e
    _save_spectrum(cases_dir, suite.groups[gi], sc.name, lf)
    ff = suite.fractional_focus
    if ff and ff.group == gi and ff.scene == sc.name:
        _fractional_study(suite, prep, run.out, cases_dir, skey)
    for c in group_cases:
        bar.set_postfix_str(f"{sc.name} {c.method} a={c.alpha_s} {c.disparity}")
        rec = run_case(suite, c, prep, repeats=run.repeats, warmup=suite.warmup, cases_dir=cases_dir)
        rec["scene_key"] = skey
        write_json(cases_dir / f"{c.key}.json", rec)  # the completion marker, written last
        records[c.key] = rec
        bar.update(1)


SPECTRA_DIR = "spectra"  # under cases/: <preset>-<scene>.json, the centre view's sharpness (report/sharpness.py)


def _save_spectrum(cases_dir: Path, g, scene: str, lf: LightField) -> None:
    """The centre view's spectral sharpness (:func:`lfbench.evaluate.spectrum.sharpness`), for the report."""
    from lfbench.evaluate.spectrum import sharpness

    try:
        s = sharpness(lf.centre)
    except ValueError:  # a constant view has no spectrum to fit
        return
    write_json(cases_dir / SPECTRA_DIR / f"{g.preset}-{scene}.json",
               {"preset": g.preset, "scene": scene, "render_preset": g.render_preset,
                "camera_blur": float(lf.meta.get("camera_blur_px", math.nan)), "s2": s.s2, "slope": s.slope,
                "high_fraction": s.high_fraction})


def _read_record(path: Path) -> dict | None:
    if not path.is_file():
        return None
    try:
        return json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return None  # unreadable: recompute


def _fractional_study(suite: Suite, prep: Prepared, out: Path, cases_dir: Path, skey: str) -> None:
    """dense_sas vs thin_lens at d_F = 0 and at a fractional d_F (what interpolation costs the reference)."""
    from lfbench.refocusing.request import refocus

    ff = suite.fractional_focus
    rows = []
    for f in (prep.focus, prep.focus + ff.focus):
        r = prep.lf.reference(f, prep.aperture)
        row = {"scene": ff.scene, "focus": f, "aperture": prep.aperture}
        if r is None or "sas" not in METHODS:
            row.update(psnr=math.nan, ssim=math.nan, note="no thin-lens reference" if r is None else "no sas")
        else:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                img = refocus(prep.lf, "sas", focus=f, aperture=prep.aperture)
            crop = suite.crop if suite.crop is not None else metrics.border_crop(prep.aperture, f, prep.d_range)
            p, s = metrics.score(r.image, img, crop)
            row.update(psnr=p, ssim=s, crop=crop, note="")
        rows.append(row)
    S, T = prep.lf.grid_shape
    write_json(out / FRACTIONAL_FILE, {"scene": ff.scene, "grid": f"{S}x{T}", "aperture": prep.aperture, "rows": rows})
    write_json(cases_dir / "refs" / f"{skey}-fractional.json", rows)
