"""Re-choosing lfbench's tuned constants on the dev scenes (``lfbench tune NAME``).

Three constants of lfbench were chosen by measuring: ``spatio_angular_ms``'s
``max_cell_px``, ``fdl_tuned``'s ``lambdas`` and the suites' ``camera_blur``.
Each has a tuner here (:data:`TUNERS`): a stated rule, its candidates, the
value the code holds now (read from the code: the method's default
parameters, the ``paper`` suite's groups) and a function that measures the
candidates and applies the rule.

A tuner reads **dev scenes only**: the scenes of a built-in suite with
``split = "dev"`` (the ``dev`` suite: seeds 1001+ of the scene families)
that no test suite holds.  :func:`require_dev` refuses any other scene, and
every tuner calls it on the scenes it is handed before any work, so a
constant is never fitted to the scenes it is scored on.

The runs go through :func:`lfbench.evaluate.runner.run_suite` (``repeats=1``),
their run folder under the render cache (``<cache>/tune/NAME``, so a second
tuning resumes); nothing is written into the repository.  A tuner returns a
:class:`TuneResult`; :func:`format_result` prints it and :func:`write_record`
saves it as JSON or markdown.

Rules
-----
``max_cell_px``
    For each candidate, ``spatio_angular`` (single scale) and
    ``spatio_angular_ms`` at that bound, ground-truth disparity, against
    ``dense_sas``, on the dev groups at their alpha_s >= 4.  The loss is the
    mean over the paired cases of PSNR(single) - PSNR(ms); the choice is the
    smallest bound whose loss is at most :data:`MAX_CELL_LOSS_DB`
    (:func:`choose_max_cell`).
``fdl_lambdas``
    ``fdl_tuned`` at each (lam1, lam2) of :data:`FDL_LAMBDA_GRID`,
    ground-truth disparity, against ``thin_lens``, on the dev ``hci`` group at
    alpha_s 2 and 4: the best mean PSNR, a candidate within
    :data:`TIE_DB` of the best losing to the current value
    (:func:`choose_best`).
``camera_blur``
    The dev scenes rendered sharp (camera blur 0) at their group's size, the
    spectral sharpness of each centre view
    (:func:`lfbench.evaluate.spectrum.sharpness`), and
    :func:`lfbench.evaluate.spectrum.matching_blur` against
    :func:`lfbench.evaluate.spectrum.photographs`, rounded to
    :data:`BLUR_STEP` px (:func:`round_blur`).
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from lfbench.core.atomic import atomic_file
from lfbench.core.validate import did_you_mean
from lfbench.evaluate.runner import RunOptions, run_suite
from lfbench.evaluate.scene_prep import load_lightfield
from lfbench.evaluate.suite import Suite, builtin_suites, load_suite
from lfbench.refocusing.registry import METHODS

#: The suite whose scenes the tuners read by default.
DEV_SUITE = "dev"
#: max_cell_px: the largest mean PSNR loss (dB) to single scale a bound may cost.
MAX_CELL_LOSS_DB = 1.5
#: fdl_lambdas: a candidate must beat the current value by more than this (dB) to replace it.
TIE_DB = 0.1
#: camera_blur: the step (px) the matching blur is rounded to.
BLUR_STEP = 0.05
#: fdl_lambdas: the (lam1, lam2) grid searched.
FDL_LAMBDA1 = (10.0, 1.0, 0.1, 0.01, 0.001)
FDL_LAMBDA2 = (0.1, 0.01, 0.001, 0.0001)
FDL_LAMBDA_GRID = tuple((l1, l2) for l1 in FDL_LAMBDA1 for l2 in FDL_LAMBDA2)
#: The first line (markdown) or the ``written_by`` value (JSON) of a record :func:`write_record` may replace.
RECORD_MARK = "lfbench tune"


@dataclass(frozen=True)
class TuneResult:
    """What a tuner measured and chose."""

    name: str
    rule: str
    chosen: object  # None: no candidate meets the rule
    current: object
    scores: list[dict]  # one per candidate: {"candidate": ..., score fields ...}
    scenes: list[str]  # the dev scenes measured
    notes: list[str] = field(default_factory=list)
    seconds: float = 0.0

    @property
    def agrees(self) -> bool:
        """Whether the chosen value equals the committed one (numbers within 1e-9)."""
        return _same(self.chosen, self.current)


@dataclass(frozen=True)
class Tuner:
    """A tuned constant: its rule in one line, its candidates, the committed value, the function that re-chooses it."""

    name: str
    summary: str
    candidates: tuple
    current: Callable[[], object]  # read from the code each time (a default parameter, a suite's value)
    fn: Callable[..., TuneResult]  # fn(scenes=None, *, cache_dir=None, progress=True)


def _same(a, b) -> bool:
    if a is None or b is None:
        return a is b
    if isinstance(a, (tuple, list)) or isinstance(b, (tuple, list)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    return math.isclose(float(a), float(b), rel_tol=1e-9, abs_tol=1e-9)


# ---------------------------------------------------------------------------------------------------------------
# The guard: dev scenes only


def scene_splits() -> tuple[dict[str, list[str]], dict[str, list[str]]]:
    """({scene: [dev suites holding it]}, {scene: [test suites holding it]}) over the built-in suites' groups."""
    dev: dict[str, list[str]] = {}
    test: dict[str, list[str]] = {}
    for name in builtin_suites():
        suite = load_suite(name)
        into = dev if suite.split == "dev" else test
        for scene in suite.scene_names():
            into.setdefault(scene, []).append(name)
    return dev, test


def require_dev(scenes) -> list[str]:
    """The scene names, each checked to be a dev scene; else a one-line ValueError naming it and its suite.

    A dev scene is a scene of a built-in suite with ``split = "dev"`` that no test suite's groups hold.
    """
    if isinstance(scenes, str):
        scenes = [scenes]
    names = [getattr(s, "name", s) for s in scenes]
    if not names:
        raise ValueError("scenes: expected at least one dev scene, got none")
    dev, test = scene_splits()
    for n in names:
        if not isinstance(n, str):
            raise ValueError(f"scenes: expected scene names, got {n!r}")
        if n in test:
            raise ValueError(f"scenes: {n!r} is a test scene (held by the test suite{'s' if len(test[n]) > 1 else ''} "
                             f"{', '.join(test[n])}); "
                             f"tuning reads dev scenes only (e.g. the {DEV_SUITE!r} suite's)")
        if n not in dev:
            raise ValueError(f"scenes: {n!r} is not a scene of any dev suite{did_you_mean(n, dev)}; "
                             f"tuning reads dev scenes only (the {DEV_SUITE!r} suite's: {', '.join(dev)})")
    return list(dict.fromkeys(names))


def dev_scenes() -> list[str]:
    """The default scenes of every tuner: the dev suite's."""
    return load_suite(DEV_SUITE).scene_names()


def _dev_suite(scenes, keep_group=lambda g: True, alphas=lambda g: g.alpha_s, **changes) -> Suite:
    """The dev suite cut to `scenes` (already checked), the groups `keep_group` accepts and their `alphas`."""
    suite = load_suite(DEV_SUITE)
    wanted = set(scenes)
    groups = []
    for g in suite.groups:
        kept = tuple(s for s in g.scenes if s.name in wanted)
        a = tuple(alphas(g))
        if kept and a and keep_group(g):
            groups.append(dataclasses.replace(g, scenes=kept, alpha_s=a))
    if not groups:
        raise ValueError(f"scenes: none of {sorted(wanted)} is in a {DEV_SUITE!r} group this tuner measures")
    return dataclasses.replace(suite, groups=tuple(groups), fractional_focus=None, repeats=1, warmup=0,
                               slow_seconds=1e-6, **changes)


def _run(suite: Suite, name: str, cache_dir, progress: bool):
    from lfbench.render.locations import cache_root

    out = cache_root(cache_dir) / "tune" / name
    suite = dataclasses.replace(suite, name=f"tune-{name}")  # the progress bar's label, not in any key
    return run_suite(suite, out=out, options=RunOptions(repeats=1, progress=progress, cache_dir=cache_dir))


def _ok(df):
    return df[(df["status"].fillna("ok") == "ok") & np.isfinite(df["psnr"].astype(float))]


# ---------------------------------------------------------------------------------------------------------------
# Rules, on scores alone


def choose_max_cell(losses: dict, limit: float = MAX_CELL_LOSS_DB):
    """The smallest bound whose loss (dB, single scale minus multi-scale) is at most `limit`; None if none is."""
    ok = [c for c, loss in losses.items() if loss is not None and np.isfinite(loss) and loss <= limit]
    return min(ok) if ok else None


def choose_best(scores: dict, current, tie: float = TIE_DB):
    """The candidate of the highest score; the `current` one when it is within `tie` of it."""
    finite = {c: s for c, s in scores.items() if s is not None and np.isfinite(s)}
    if not finite:
        return None
    best = max(finite, key=lambda c: finite[c])
    for c, s in finite.items():
        if _same(c, current) and finite[best] - s <= tie:
            return c
    return best


def round_blur(sigma: float, step: float = BLUR_STEP) -> float:
    """`sigma` rounded to a multiple of `step` (px)."""
    return round(round(float(sigma) / step) * step, 10)


# ---------------------------------------------------------------------------------------------------------------
# The tuners


def current_max_cell_px() -> float:
    return float(METHODS.get("spatio_angular_ms").make_params().max_cell_px)


def current_fdl_lambdas() -> tuple:
    return tuple(float(v) for v in METHODS.get("fdl_tuned").make_params().lambdas)


def current_camera_blur() -> float:
    """The ``paper`` suite's camera blur (every group's; the dev suite uses the same)."""
    blurs = sorted({g.camera_blur for g in load_suite("paper").groups})
    if len(blurs) != 1:
        raise ValueError(f"the paper suite's groups disagree on camera_blur ({blurs}): no one committed value")
    return blurs[0]


MAX_CELL_CANDIDATES = (2.0, 3.0, 4.0, 5.0, 6.0, 8.0)


def tune_max_cell_px(scenes=None, *, cache_dir=None, progress=True) -> TuneResult:
    """``spatio_angular_ms``'s ``max_cell_px`` by the module docstring's rule."""
    scenes = require_dev(dev_scenes() if scenes is None else scenes)
    t0 = time.perf_counter()
    base = _dev_suite(scenes, alphas=lambda g: [a for a in g.alpha_s if a >= 4], methods=("spatio_angular",
                      "spatio_angular_ms"), disparity=("gt",), references=("dense_sas",), gt_only=())
    keys = ["preset", "scene", "alpha_s"]
    scores, losses, used = [], {}, set()
    for c in MAX_CELL_CANDIDATES:
        df = _ok(_run(dataclasses.replace(base, params={"spatio_angular_ms": {"max_cell_px": c}}), "max_cell_px",
                      cache_dir, progress))
        df = df[df["reference"] == "dense_sas"]
        single = df[df["method"] == "spatio_angular"].set_index(keys)["psnr"].astype(float)
        multi = df[df["method"] == "spatio_angular_ms"].set_index(keys)["psnr"].astype(float)
        both = single.index.intersection(multi.index)
        loss = float((single[both] - multi[both]).mean()) if len(both) else math.nan
        losses[c] = loss
        used.update(both.get_level_values("scene"))
        scores.append({"candidate": c, "loss_db": loss, "single_psnr": float(single[both].mean()) if len(both) else
                       math.nan, "ms_psnr": float(multi[both].mean()) if len(both) else math.nan, "cases": len(both)})
    return TuneResult("max_cell_px", TUNERS["max_cell_px"].summary, choose_max_cell(losses), current_max_cell_px(),
                      scores, [s for s in scenes if s in used], seconds=time.perf_counter() - t0)


def tune_fdl_lambdas(scenes=None, *, cache_dir=None, progress=True) -> TuneResult:
    """``fdl_tuned``'s ``lambdas`` by the module docstring's rule."""
    scenes = require_dev(dev_scenes() if scenes is None else scenes)
    t0 = time.perf_counter()
    base = _dev_suite(scenes, keep_group=lambda g: g.preset == "hci", alphas=lambda g: [a for a in g.alpha_s if a in
                      (2, 4)], methods=("fdl_tuned",), disparity=("gt",), references=("thin_lens",), gt_only=())
    current = current_fdl_lambdas()
    scores, means, used = [], {}, set()
    for lam in FDL_LAMBDA_GRID:
        df = _ok(_run(dataclasses.replace(base, params={"fdl_tuned": {"lambdas": list(lam)}}), "fdl_lambdas",
                      cache_dir, progress))
        df = df[(df["reference"] == "thin_lens") & (df["method"] == "fdl_tuned")]
        means[lam] = float(df["psnr"].astype(float).mean()) if len(df) else math.nan
        used.update(df["scene"].astype(str))
        scores.append({"candidate": list(lam), "mean_psnr": means[lam], "cases": len(df)})
    chosen = choose_best(means, current)
    return TuneResult("fdl_lambdas", TUNERS["fdl_lambdas"].summary, None if chosen is None else list(chosen),
                      list(current), scores, [s for s in scenes if s in used], seconds=time.perf_counter() - t0)


def tune_camera_blur(scenes=None, *, cache_dir=None, progress=True) -> TuneResult:
    """The suites' ``camera_blur`` by the module docstring's rule."""
    scenes = require_dev(dev_scenes() if scenes is None else scenes)
    t0 = time.perf_counter()
    from tqdm import tqdm

    from lfbench.evaluate.spectrum import matching_blur, photographs, sharpness

    suite = _dev_suite(scenes)
    suite = dataclasses.replace(suite, groups=tuple(dataclasses.replace(g, camera_blur=0.0) for g in suite.groups))
    work = [(gi, sc) for gi, g in enumerate(suite.groups) for sc in g.scenes]
    ours, scores, used = [], [], []
    with tqdm(work, desc="lfbench tune camera_blur", unit="scene", disable=not progress) as bar:
        for gi, sc in bar:
            bar.set_postfix_str(sc.name)
            lf = load_lightfield(suite, gi, sc, cache_dir=cache_dir, progress=False)
            s = sharpness(lf.centre)
            ours.append(s.s2)
            used.append(sc.name)
            scores.append({"candidate": f"{suite.groups[gi].preset} {sc.name}", "s2": s.s2, "slope": s.slope})
    photos = photographs()
    photo_s2 = [p.s2 for p in photos.values()]
    for name, p in photos.items():
        scores.append({"candidate": f"photo {name}", "s2": p.s2, "slope": p.slope})
    raw = matching_blur(ours, photo_s2)
    notes = [f"median s2: photographs {np.median(photo_s2):.4f} px^2, our sharp centre views {np.median(ours):.4f} "
             f"px^2; matching blur sqrt(difference) = {raw:.4f} px, rounded to {BLUR_STEP:g} px",
             "current: the paper suite's camera_blur; the dev suite's groups use "
             + ", ".join(f"{b:g}" for b in sorted({g.camera_blur for g in load_suite(DEV_SUITE).groups})) + " px"]
    return TuneResult("camera_blur", TUNERS["camera_blur"].summary, round_blur(raw), current_camera_blur(), scores,
                      used, notes, seconds=time.perf_counter() - t0)


TUNERS: dict[str, Tuner] = {t.name: t for t in (
    Tuner("max_cell_px", "spatio_angular_ms's max_cell_px: the smallest bound whose mean PSNR loss to single scale "
          f"(GT disparity, vs dense_sas, dev groups at alpha_s >= 4) is <= {MAX_CELL_LOSS_DB:g} dB",
          MAX_CELL_CANDIDATES, current_max_cell_px, tune_max_cell_px),
    Tuner("fdl_lambdas", "fdl_tuned's lambdas: the best mean PSNR over {" + ", ".join(f"{v:g}" for v in FDL_LAMBDA1) + "} x {"
          + ", ".join(f"{v:g}" for v in FDL_LAMBDA2) + "} "
          f"(GT disparity, vs thin_lens, dev hci group, alpha_s 2 and 4; within {TIE_DB:g} dB the current value)",
          FDL_LAMBDA_GRID, current_fdl_lambdas, tune_fdl_lambdas),
    Tuner("camera_blur", "the suites' camera_blur: sqrt(median s2 of photographs - median s2 of the sharp dev "
          f"centre views), rounded to {BLUR_STEP:g} px", (), current_camera_blur, tune_camera_blur),
)}


def get_tuner(name: str) -> Tuner:
    """The tuner called `name`; a one-line ValueError listing the known ones otherwise."""
    if name not in TUNERS:
        raise ValueError(f"NAME: unknown tuned constant {name!r}{did_you_mean(name, TUNERS)}; "
                         f"expected one of {', '.join(TUNERS)}")
    return TUNERS[name]


def tune(name: str, scenes=None, *, cache_dir=None, progress=True) -> TuneResult:
    """Run the tuner `name` on `scenes` (default: the dev suite's)."""
    return get_tuner(name).fn(scenes, cache_dir=cache_dir, progress=progress)


# ---------------------------------------------------------------------------------------------------------------
# Output


def _fmt(v) -> str:
    if v is None:
        return "none (no candidate meets the rule)"
    if isinstance(v, (list, tuple)):
        return "(" + ", ".join(_fmt(x) for x in v) + ")"
    if isinstance(v, float):
        return "nan" if math.isnan(v) else f"{v:.4g}"
    return str(v)


def _score(v) -> str:
    return f"{v:.3f}" if isinstance(v, float) and not math.isnan(v) else _fmt(v)


def _same_candidate(candidate, value) -> bool:
    try:
        return _same(candidate, value)
    except (TypeError, ValueError):  # a labelled row (camera_blur's scenes and photos), not a candidate value
        return False


def format_result(r: TuneResult) -> str:
    """The result as plain text: the rule, chosen and current values, agreement, the scores, the scenes."""
    cols = [k for k in r.scores[0] if k != "candidate"] if r.scores else []
    lines = [f"{r.name}: {r.rule}",
             f"chosen:  {_fmt(r.chosen)}", f"current: {_fmt(r.current)} (committed)",
             f"agree:   {'yes' if r.agrees else 'NO'}", "", "candidate | " + " | ".join(cols)]
    for s in r.scores:
        mark = (" <- chosen" if _same_candidate(s["candidate"], r.chosen) else "") + \
               (" <- current" if _same_candidate(s["candidate"], r.current) else "")
        lines.append(f"{_fmt(s['candidate'])} | " + " | ".join(_score(s[c]) for c in cols) + mark)
    lines += [""] + r.notes + [f"scenes ({len(r.scenes)}, dev only): {', '.join(r.scenes)}",
                               f"wall time: {r.seconds:.1f} s"]
    return "\n".join(lines)


def _record(r: TuneResult) -> dict:
    return {"written_by": RECORD_MARK, "name": r.name, "rule": r.rule, "chosen": r.chosen, "current": r.current,
            "agrees": r.agrees, "scores": r.scores, "scenes": r.scenes, "notes": r.notes, "seconds": r.seconds}


def _ours(path: Path) -> bool:
    """Whether the existing file `path` is a record :func:`write_record` wrote."""
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError):
        return False
    if text.startswith(f"<!-- {RECORD_MARK} -->"):
        return True
    try:
        doc = json.loads(text)
    except ValueError:
        return False
    return isinstance(doc, dict) and doc.get("written_by") == RECORD_MARK


def write_record(r: TuneResult, path) -> Path:
    """The result as JSON (``.json``) or markdown (anything else), atomically; an existing file only if ours."""
    path = Path(path)
    if path.exists() and (not path.is_file() or not _ours(path)):
        raise ValueError(f"--out {path}: exists and was not written by `lfbench tune`; choose another file")
    with atomic_file(path, "w", encoding="utf-8") as f:
        if path.suffix.lower() == ".json":
            json.dump(_record(r), f, indent=2, default=str)
        else:
            f.write(f"<!-- {RECORD_MARK} -->\n# `lfbench tune {r.name}`\n\n```\n{format_result(r)}\n```\n")
    return path
