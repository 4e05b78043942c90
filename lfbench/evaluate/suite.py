"""Benchmark suites: a TOML file naming scenes, grids, subsampling factors, methods,
disparity sources and references.

A suite is the name of a file shipped in ``lfbench/evaluate/suites/`` (:func:`builtin_suites`; ``lfbench
suites`` lists them: ``ci``, ``dev``, ``extensions``, ``hard``, ``paper``, ``sharpness``, ``stats``, ...)
or a path to a ``.toml`` file.  Every key with its default: ``lfbench/evaluate/suites/README.md``.  Layout::

    name = "ci"
    description = "..."
    methods = ["sas", "fdl"]          # optional: default every registered method
    disparity = ["gt"]                # sources for methods that need disparity; also "gt+noise:0.25",
                                      # "gt+outliers:0.05" (lfbench.evaluate.perturb)
    references = ["dense_sas", "thin_lens"]
    repeats = 3                       # timed repeats after `warmup` runs
    warmup = 1
    crop = "auto"                     # or a border width in pixels
    slow_seconds = 60                 # a case whose first run is slower is timed once
    case_timeout_s = 600              # optional: a case whose method runs longer fails (default: no limit)
    estimator = "flow"                # the `estimated` disparity source (or a table: name = ..., parameters)
    gt_only = ["slfr_gt"]             # methods that run with the gt source only

    [[groups]]
    preset = "hci"                    # the `preset` column; also the renderer preset
    render_preset = "hci"             # optional, default `preset`; "scene": the scene sidecar's own grid
    full_preset = "stanford_full"     # optional, used by `lfbench run --full`
    views = 9                         # optional override of the preset's grid
    size = 128                        # optional override of the preset's image size
    alpha_s = [2, 4]
    focus = "middle"                  # "middle" | "near" (d_F = d_max) | "far" (d_F = d_min)
    scenes = ["builtin_name", "layers:3", "path/to/scene.xml", { lightfield = "saved/folder", name = "x" },
              { lightfield = "hci/training/*" }]  # folders: lfbench's, HCI, Stanford, PNG views (a glob: each by its name)
    skip_methods = ["synth_sas"]      # optional: suite methods this group does not run
    camera_blur = 0.25                # optional, px: the camera's Gaussian MTF (lfbench.render.camera), default 0
    category = "noise"                # optional: the hard case the group stands for (default: each scene's own)
    sensor_noise = { photons = 2000, gaussian = 0.005 }   # optional: noise on the views (lfbench.evaluate.sensor)
    aperture = { aperture_shape = "polygon", blades = 6 }  # optional: the lens's aperture (lfbench.core.lens fields;
                                      # a `mask` image path relative to the file); default the disk
    tilt = [0.01, 0.0]                # optional: a tilted focal plane, (g_x, g_y) px per full-grid view step per px
    viewpoint = [2, -2]               # optional: the refocused view, full-grid view steps from the centre (integers)
    aperture_radius = 2.0             # optional: rho_A in full-grid view steps (default (N - 1) / 2)
    disparity = ["gt"]                # optional: the sources this group runs, among the suite's (default all)

    [params.spatio_angular]           # optional parameters per method
    levels = 4

    split = "test"                    # "test" (default): scored, never read by tuning; "dev": the scenes
                                      # `lfbench tune` chooses constants on (no scene in both)
    dev_suite = "dev"                 # optional: the dev suite its tuned constants were chosen on
    sweep = "disparity_noise"         # optional: a sweep over its perturbed disparity sources, reported in
                                      # reports/sweeps/<sweep>/ (lfbench.report.sweep); needs "gt" among them

    [fractional_focus]                # optional: what dense_sas loses at a fractional d_F
    group = 0
    scene = "builtin_name"
    focus = 0.41                      # px per view of the full grid, relative to the middle

Relative paths are relative to the TOML file.  Errors name the file, the key
and what was expected.  Groups with the same ``preset`` label share the lens and the radius (the label tells
groups apart in every table), and a light-field folder is listed under one scene name.
"""

from __future__ import annotations

import dataclasses
import glob
import math
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

from lfbench.core.lens import APERTURE_FIELDS, Lens
from lfbench.ops.aperture import Aperture
from lfbench.core.validate import is_real_number
from lfbench.evaluate.sensor import SensorNoise, parse_sensor_noise
from lfbench.render.transport import CATEGORIES

REFERENCES = ("dense_sas", "thin_lens")
SPLITS = ("test", "dev")
FOCUS_MODES = ("middle", "near", "far")

_TOP_KEYS = {"name", "description", "methods", "disparity", "references", "repeats", "warmup", "crop", "estimator", "gt_only",
             "slow_seconds", "groups", "params", "fractional_focus", "split", "dev_suite", "sweep", "case_timeout_s"}
_GROUP_KEYS = {"preset", "render_preset", "full_preset", "views", "size", "alpha_s", "focus", "scenes", "skip_methods",
               "camera_blur", "category", "sensor_noise", "aperture", "tilt", "viewpoint", "aperture_radius", "disparity"}


class SuiteError(ValueError):
    """A suite file that cannot be used; the message names the file and the key."""


@dataclass(frozen=True)
class SceneSpec:
    """One scene of a group: a built-in name, ``FAMILY:SEED`` of a scene family, a scene file or a saved light-field
    folder."""

    name: str
    kind: str  # "builtin" | "family" (FAMILY:SEED) | "file" | "lightfield"
    source: str  # the name, or an absolute path


@dataclass(frozen=True)
class Group:
    preset: str
    render_preset: str
    full_preset: str | None
    views: int | None
    size: int | None
    alpha_s: tuple[int, ...]
    focus: str
    scenes: tuple[SceneSpec, ...]
    skip_methods: tuple[str, ...] = ()  # suite methods not run in this group (say why in the suite file)
    camera_blur: float = 0.0  # px: the renderer's Gaussian MTF on every view and reference (lfbench.render.camera)
    category: str = ""  # the hard case the group stands for (lfbench.render.transport.CATEGORIES); "": its scenes'
    sensor_noise: SensorNoise | None = None  # noise on the views, not the references (lfbench.evaluate.sensor)
    lens: Lens = Lens()  # aperture shape, tilt, viewpoint, in full-grid units (lfbench.core.lens)
    aperture_radius: float | None = None  # rho_A in full-grid view steps; None: the protocol's (N - 1) / 2
    disparity: tuple[str, ...] | None = None  # the suite's sources this group runs; None: all of them


@dataclass(frozen=True)
class FractionalFocus:
    group: int
    scene: str
    focus: float


@dataclass(frozen=True)
class Suite:
    name: str
    path: Path | None
    description: str
    methods: tuple[str, ...] | None  # None: every registered method
    disparity: tuple[str, ...]
    references: tuple[str, ...]
    repeats: int
    warmup: int
    crop: int | None  # None: automatic (lfbench.evaluate.metrics.border_crop)
    slow_seconds: float
    groups: tuple[Group, ...]
    params: dict = field(default_factory=dict)
    estimator: str | None = None  # the `estimated` source's estimator (None: lfbench.estimate's default)
    estimator_params: dict = field(default_factory=dict)
    gt_only: tuple[str, ...] = ()  # methods run with the ground-truth source only (a "- GT" variant of another row)
    fractional_focus: FractionalFocus | None = None
    split: str = "test"  # "test": scored; "dev": what tuning reads (lfbench.evaluate.tuning)
    dev_suite: str | None = None  # the dev suite its tuned constants come from
    sweep: str | None = None  # a sweep's name (its report: lfbench.report.sweep, in reports/sweeps/<name>/)
    case_timeout_s: float | None = None  # seconds a case's method runs may take (None: no limit; lfbench.evaluate.cases)

    def scene_names(self) -> list[str]:
        """Every scene name of the suite's groups, each once, in order."""
        return list(dict.fromkeys(s.name for g in self.groups for s in g.scenes))

    def n_scenes(self) -> int:
        return sum(len(g.scenes) for g in self.groups)


def preset_grid_views(render_preset: str) -> int | None:
    """N of the N x N grid of a renderer preset (:data:`lfbench.render.grid.PRESETS`, the one table), else None."""
    from lfbench.render.grid import PRESETS

    p = PRESETS.get(render_preset)
    if p is None:
        return None
    return int(p["views"] if isinstance(p, dict) else p.views)


def builtin_suites() -> list[str]:
    """Names of the suites shipped with lfbench."""
    folder = resources.files("lfbench.evaluate") / "suites"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml"))


def suite_path(name_or_path: str | Path) -> Path:
    """Resolve a suite name or a path to its TOML file."""
    s = str(name_or_path)
    p = Path(s)
    if s.endswith(".toml") or p.parent != Path("."):
        if not p.is_file():
            raise FileNotFoundError(f"suite file {s} does not exist")
        return p.resolve()
    folder = resources.files("lfbench.evaluate") / "suites"
    cand = folder / f"{s}.toml"
    if not cand.is_file():
        from lfbench.core.validate import did_you_mean

        known = builtin_suites()
        raise SuiteError(f"unknown suite {s!r}{did_you_mean(s, known)}: expected one of {', '.join(known)} "
                         "or a path to a .toml file")
    return Path(str(cand))


def suite_description(name_or_path: str | Path) -> str:
    """One line about a suite: its ``description``, else the first sentence of its leading comment, else "".

    Reads the TOML only (no scene, method or folder is checked), so listing suites is quick and never fails on a
    suite whose light-field folders are not there yet.
    """
    path = suite_path(name_or_path)
    text = path.read_text(encoding="utf-8")
    try:
        described = tomllib.loads(text).get("description")
    except tomllib.TOMLDecodeError as e:
        raise SuiteError(f"{path}: not valid TOML: {e}") from None
    if isinstance(described, str) and described.strip():
        return " ".join(described.split())
    comment = []
    for line in text.splitlines():
        if not line.startswith("#"):
            break
        comment.append(line.lstrip("#").strip())
    words = " ".join(" ".join(comment).split())
    end = words.find(". ")
    return words if end < 0 else words[:end + 1]


def load_suite(name_or_path: str | Path, *, full: bool = False) -> Suite:
    """Load and validate a suite; with `full`, groups with a `full_preset` use it."""
    path = suite_path(name_or_path)
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as e:
        raise SuiteError(f"{path}: not valid TOML: {e}") from None
    return parse_suite(doc, path=path, full=full)


def _check_lightfield_folder(p: Path, err, skey: str) -> None:
    """A saved light field (lightfield.json) or a folder another tool wrote (lfbench.core.formats), else err."""
    if (p / "lightfield.json").is_file():
        return
    if not p.is_dir():
        raise err(skey, f"{p} is not a folder")
    from lfbench.core.formats import detect

    try:
        detect(p)
    except (ValueError, OSError) as e:
        raise err(skey, str(e)) from None


def parse_suite(doc: dict, *, path: Path | None = None, full: bool = False) -> Suite:
    """Validate a suite given as a dict (what the TOML parses to)."""
    where = str(path) if path else "suite"
    base = path.parent if path else Path.cwd()

    def err(key, msg):
        return SuiteError(f"{where}: {key}: {msg}")

    unknown = set(doc) - _TOP_KEYS
    if unknown:
        raise err(sorted(unknown)[0], f"unknown key; expected some of {', '.join(sorted(_TOP_KEYS))}")
    name = doc.get("name", path.stem if path else "suite")
    if not isinstance(name, str) or not name:
        raise err("name", f"expected a non-empty string, got {name!r}")
    _safe(name, err, "name")
    methods = doc.get("methods")
    if methods is not None:
        methods = tuple(_str_list(methods, err, "methods"))
        if not methods:
            raise err("methods", "expected at least one method name (leave the key out for every registered method)")
    disparity = _disparity_sources(doc, err)
    references = tuple(_str_list(doc.get("references", list(REFERENCES)), err, "references"))
    for r in references:
        if r not in REFERENCES:
            raise err("references", f"unknown reference {r!r}; expected some of {', '.join(REFERENCES)}")
    if not references:
        raise err("references", "expected at least one reference")
    repeats = _int(doc.get("repeats", 3), err, "repeats", 1)
    warmup = _int(doc.get("warmup", 1), err, "warmup", 0)
    crop = None if doc.get("crop", "auto") == "auto" else _int(doc.get("crop"), err, "crop", 0)
    slow, timeout = _parse_seconds(doc, err)

    groups_doc = doc.get("groups")
    if not isinstance(groups_doc, list) or not groups_doc:
        raise err("groups", "expected at least one [[groups]] table with preset, alpha_s and scenes")
    groups = [_parse_group(g, gi, err, base, full) for gi, g in enumerate(groups_doc)]
    _check_groups_apart(groups, disparity, err)
    split = doc.get("split", "test")
    if split not in SPLITS:
        raise err("split", f"expected one of {', '.join(SPLITS)}, got {split!r}")
    dev_suite = doc.get("dev_suite")
    if dev_suite is not None and (not isinstance(dev_suite, str) or not dev_suite):
        raise err("dev_suite", f"expected a suite name, got {dev_suite!r}")
    for gi, g in enumerate(groups):
        for m in g.skip_methods:
            if methods is not None and m not in methods:
                raise err(f"groups[{gi}].skip_methods", f"method {m!r} is not in this suite's methods {list(methods)}")

    params = doc.get("params", {})
    if not isinstance(params, dict) or not all(isinstance(v, dict) for v in params.values()):
        raise err("params", "expected tables [params.METHOD] of parameter = value")
    if methods is not None:
        for m in params:
            if m not in methods:
                raise err(f"params.{m}", f"method {m!r} is not in this suite's methods {list(methods)}")

    estimator, estimator_params = _parse_estimator(doc.get("estimator"), err)
    gt_only = tuple(_str_list(doc.get("gt_only", []), err, "gt_only")) if doc.get("gt_only") else ()
    if methods is not None:
        for m in gt_only:
            if m not in methods:
                raise err("gt_only", f"method {m!r} is not in this suite's methods {list(methods)}")

    ff = doc.get("fractional_focus")
    fractional = None
    if ff is not None:
        if not isinstance(ff, dict) or set(ff) - {"group", "scene", "focus"}:
            raise err("fractional_focus", "expected a table with group, scene and focus")
        gi = _int(ff.get("group", 0), err, "fractional_focus.group", 0)
        if gi >= len(groups):
            raise err("fractional_focus.group", f"there are only {len(groups)} groups")
        sc = ff.get("scene")
        if sc not in [s.name for s in groups[gi].scenes]:
            raise err("fractional_focus.scene", f"expected one of the group's scenes {[s.name for s in groups[gi].scenes]}, got {sc!r}")
        f = ff.get("focus")
        if isinstance(f, bool) or not isinstance(f, (int, float)):
            raise err("fractional_focus.focus", f"expected a number (px per view), got {f!r}")
        fractional = FractionalFocus(gi, sc, float(f))

    return Suite(
        name=name, path=path, description=str(doc.get("description", "")), methods=methods,
        disparity=disparity, references=references, repeats=repeats, warmup=warmup, crop=crop,
        slow_seconds=slow, groups=tuple(groups), params=params, fractional_focus=fractional, sweep=doc.get("sweep"),
        estimator=estimator, estimator_params=estimator_params, gt_only=gt_only, split=split, dev_suite=dev_suite,
        case_timeout_s=timeout,
    )


#: The largest per-case time limit, in seconds (about 116 days: beyond any case, within what setitimer takes).
MAX_CASE_TIMEOUT = 1e7


def case_timeout_problem(value) -> str | None:
    """Why `value` is no per-case time limit (``case_timeout_s``, ``lfbench run --case-timeout``); None when it is one.

    A limit is a finite real number of seconds in (0, :data:`MAX_CASE_TIMEOUT`]; None means no limit.  A bool, a
    str (``"10"``), NaN and infinity are refused (:func:`lfbench.core.validate.is_real_number`).
    """
    if value is None:
        return None
    if is_real_number(value) and math.isfinite(float(value)) and 0 < float(value) <= MAX_CASE_TIMEOUT:
        return None
    return (f"expected a finite number of seconds > 0 (at most {MAX_CASE_TIMEOUT:g}), got {value!r} "
            f"({type(value).__name__})")


def _parse_seconds(doc, err) -> tuple[float, float | None]:
    """``slow_seconds`` and ``case_timeout_s`` (None: no limit), checked."""
    slow = doc.get("slow_seconds", 60.0)
    if isinstance(slow, bool) or not isinstance(slow, (int, float)) or not 0 < slow < 1e7:
        raise err("slow_seconds", f"expected a finite number of seconds > 0, got {slow!r}")
    timeout = doc.get("case_timeout_s")
    problem = case_timeout_problem(timeout)
    if problem:
        raise err("case_timeout_s", problem)
    return float(slow), None if timeout is None else float(timeout)


def with_methods(suite: Suite, names) -> Suite:
    """`suite` with the methods `names` run after its own (each once), its name and every other key unchanged.

    Its rows keep the suite's name in their ``suite`` column, and the suite's own cases keep their keys, so a run
    folder of the suite resumes with only the added methods' cases to compute.  A suite without ``methods`` runs
    every registered method already: it is returned as it is.  The names are not checked here: the runner checks
    them against the method registry (:func:`lfbench.evaluate.runner.run_suite`).
    """
    if suite.methods is None:
        return suite
    added = tuple(m for m in dict.fromkeys(names) if m not in suite.methods)
    return dataclasses.replace(suite, methods=suite.methods + added) if added else suite


def _disparity_sources(doc, err) -> tuple[str, ...]:
    """The ``disparity`` list, its ``gt+...`` labels and the ``sweep`` name checked (lfbench.evaluate.perturb)."""
    from lfbench.evaluate.perturb import sweep_problem

    disparity = tuple(_str_list(doc.get("disparity", ["gt"]), err, "disparity"))
    problem = sweep_problem(disparity, doc.get("sweep"))
    if problem:
        raise err(*problem)
    return disparity


def _parse_estimator(doc, err) -> tuple[str | None, dict]:
    """``estimator = "flow"`` or ``[estimator] name = "plane_sweep"`` plus its parameters."""
    if doc is None:
        return None, {}
    if isinstance(doc, str):
        doc = {"name": doc}
    if not isinstance(doc, dict) or not isinstance(doc.get("name"), str):
        raise err("estimator", f"expected an estimator name or a table with name = \"...\" and its parameters, got {doc!r}")
    from lfbench.estimate import ESTIMATORS

    name = doc["name"]
    try:
        spec = ESTIMATORS.get(name)
        params = {k: v for k, v in doc.items() if k != "name"}
        spec.make_params(**params)
    except ValueError as e:
        raise err("estimator", str(e)) from None
    return name, params


def _parse_group(g, gi, err, base: Path, full: bool) -> Group:
    key = f"groups[{gi}]"
    if not isinstance(g, dict):
        raise err(key, f"expected a table, got {g!r}")
    unknown = set(g) - _GROUP_KEYS
    if unknown:
        raise err(f"{key}.{sorted(unknown)[0]}", f"unknown key; expected some of {', '.join(sorted(_GROUP_KEYS))}")
    preset = g.get("preset")
    if not isinstance(preset, str) or not preset:
        raise err(f"{key}.preset", f"expected a preset label such as 'hci' or 'stanford', got {preset!r}")
    _safe(preset, err, f"{key}.preset")
    render_preset = g.get("render_preset", preset)
    full_preset = g.get("full_preset")
    if full and full_preset:
        render_preset = full_preset
    views = None if g.get("views") is None else _int(g.get("views"), err, f"{key}.views", 1)
    size = g.get("size")
    if size is not None:
        size = _int(size, err, f"{key}.size", 8)
        if full and full_preset:
            size = None  # --full means the full preset's size
    alphas = g.get("alpha_s")
    if not isinstance(alphas, list) or not alphas:
        raise err(f"{key}.alpha_s", f"expected a list of integer subsampling factors >= 1, got {alphas!r}")
    alphas = tuple(_int(a, err, f"{key}.alpha_s", 1) for a in alphas)
    focus = g.get("focus", "middle")
    if focus not in FOCUS_MODES:
        raise err(f"{key}.focus", f"expected one of {', '.join(FOCUS_MODES)}, got {focus!r}")
    scenes_doc = g.get("scenes")
    if not isinstance(scenes_doc, list) or not scenes_doc:
        raise err(f"{key}.scenes", "expected a non-empty list of scene names, scene files or {lightfield = \"folder\"} tables")
    scenes = []
    for si, s in enumerate(scenes_doc):
        skey = f"{key}.scenes[{si}]"
        if isinstance(s, str):
            if s.endswith(".xml") or "/" in s:
                p = (base / s).resolve()
                if not p.is_file():
                    raise err(skey, f"scene file {p} does not exist")
                scenes.append(SceneSpec(p.stem, "file", str(p)))
            elif _family_name(s):  # FAMILY:SEED, a seeded scene family's (lfbench.render.families)
                from lfbench.render.families import parse_name

                try:
                    parse_name(s)
                except ValueError as e:
                    raise err(skey, str(e)) from None
                scenes.append(SceneSpec(s, "family", s))
            else:
                from lfbench.render.scene import builtin_scenes

                known = builtin_scenes()
                if s not in known:
                    from lfbench.core.validate import did_you_mean

                    raise err(skey, f"unknown built-in scene {s!r}{did_you_mean(s, known)}; known: {', '.join(sorted(known))}")
                scenes.append(SceneSpec(s, "builtin", s))
        elif isinstance(s, dict):
            if set(s) - {"lightfield", "name"} or "lightfield" not in s:
                raise err(skey, "expected a table {lightfield = \"folder\", name = \"optional\"}")
            pattern = str(s["lightfield"])
            if any(ch in pattern for ch in "*?["):  # a glob: every matching light-field folder, named by its folder
                if "name" in s:
                    raise err(skey, "a glob names several light fields; give no `name` (each is named by its folder)")
                full = pattern if Path(pattern).is_absolute() else str(base / pattern)
                found = sorted(Path(q).resolve() for q in glob.glob(full) if Path(q).is_dir())
                if not found:
                    raise err(skey, f"{pattern!r} matches no folder")
            else:
                found = [(base / pattern).resolve()]
            for p in found:
                _check_lightfield_folder(p, err, skey)
                name = str(s.get("name", p.name))
                _safe(name, err, skey + ".name")
                scenes.append(SceneSpec(name, "lightfield", str(p)))
        else:
            raise err(skey, f"expected a string or a table, got {s!r}")
    n = views or preset_grid_views(render_preset)
    if n is not None:
        for a in alphas:
            if (n - 1) % a and all(sc.kind != "lightfield" for sc in scenes):
                raise err(f"{key}.alpha_s", f"alpha_s={a} does not divide the {n}x{n} grid's {n - 1} view steps")
    skip = tuple(_str_list(g["skip_methods"], err, f"{key}.skip_methods")) if g.get("skip_methods") else ()
    blur, category, noise = _parse_conditions(g, key, err, scenes)
    lens, radius = _parse_lens(g, key, err, base)
    disparity = tuple(_str_list(g["disparity"], err, f"{key}.disparity")) if "disparity" in g else None
    return Group(preset, render_preset, full_preset, views, size, alphas, focus, tuple(scenes), skip, blur, category,
                 noise, lens, radius, disparity)


def _parse_lens(g, key, err, base: Path) -> tuple[Lens, float | None]:
    """The group's lens (``aperture``, ``tilt``, ``viewpoint``) and ``aperture_radius``, checked."""
    ap = g.get("aperture", {})
    if not isinstance(ap, dict) or set(ap) - set(APERTURE_FIELDS):
        raise err(f"{key}.aperture", f"expected a table of some of {', '.join(APERTURE_FIELDS)}, got {ap!r}")
    ap = dict(ap)
    if isinstance(ap.get("mask"), str) and ap["mask"]:
        ap["mask"] = str((base / ap["mask"]).resolve())
    try:
        Aperture.of_lens(Lens(ap))
    except (TypeError, ValueError) as e:
        raise err(f"{key}.aperture", str(e)) from None
    tilt, view = g.get("tilt", [0.0, 0.0]), g.get("viewpoint", [0, 0])
    if not (isinstance(tilt, list) and len(tilt) == 2 and all(is_real_number(t) and math.isfinite(t) for t in tilt)):
        raise err(f"{key}.tilt", f"expected [g_x, g_y], px per full-grid view step per px, got {tilt!r}")
    if not (isinstance(view, list) and len(view) == 2 and all(isinstance(v, int) and not isinstance(v, bool)
                                                              and abs(v) <= LIMITS["views"] for v in view)):
        raise err(f"{key}.viewpoint", f"expected [di, dj], whole full-grid view steps from the centre view, got {view!r}")
    if any(tilt) and any(view):  # rules.focus_plane's plane is on the centre view's pixels, not a viewpoint's
        raise err(f"{key}.tilt", "a group takes a tilt or a viewpoint, not both (the plane is the centre view's)")
    radius = g.get("aperture_radius")
    if radius is not None and not (is_real_number(radius) and math.isfinite(radius) and 0 < radius <= LIMITS["views"]):
        raise err(f"{key}.aperture_radius", f"expected rho_A in full-grid view steps, in (0, {LIMITS['views']}], "
                                            f"got {radius!r}")
    return Lens(ap, tuple(tilt), tuple(view)), None if radius is None else float(radius)


def _check_groups_apart(groups, disparity, err) -> None:
    """A scene once per preset and focus; one lens and radius per preset label; one scene name per light-field
    folder; a group's disparity sources among the suite's."""
    seen, lenses, folders = set(), {}, {}
    for gi, g in enumerate(groups):
        if g.disparity is not None and set(g.disparity) - set(disparity):
            raise err(f"groups[{gi}].disparity", f"expected some of the suite's disparity {list(disparity)}, "
                                                 f"got {list(g.disparity)}")
        first = lenses.setdefault(g.preset, (gi, g.lens.key(), g.aperture_radius))
        if first[1:] != (g.lens.key(), g.aperture_radius):
            raise err(f"groups[{gi}]", f"preset {g.preset!r} of groups[{first[0]}] and groups[{gi}] has two lenses or "
                                       f"radii ({first[1] or 'paper'}, rho_A {first[2]}; {g.lens.key() or 'paper'}, "
                                       f"rho_A {g.aperture_radius}): give each its own preset label")
        for s in g.scenes:
            if (g.preset, g.focus, s.name) in seen:
                raise err("groups", f"scene {s.name!r} appears twice in preset {g.preset!r} at focus {g.focus!r}")
            seen.add((g.preset, g.focus, s.name))
            if s.kind == "lightfield" and folders.setdefault(s.source, s.name) != s.name:
                raise err(f"groups[{gi}].scenes", f"the light-field folder {s.source} is listed as {folders[s.source]!r} "
                                                  f"and as {s.name!r}: give it one scene name")


def _parse_conditions(g, key, err, scenes) -> tuple[float, str, SensorNoise | None]:
    """The group's camera blur, hard-case category and sensor noise, checked."""
    from lfbench.render.camera import CAMERA_BLUR_RULE, is_camera_blur

    blur = g.get("camera_blur", 0.0)
    if not is_camera_blur(blur):
        raise err(f"{key}.camera_blur", f"expected {CAMERA_BLUR_RULE}, got {blur!r}")
    blur = float(blur)
    if blur and any(sc.kind == "lightfield" for sc in scenes):
        raise err(f"{key}.camera_blur", "applies to rendered scenes; a saved light field keeps the blur it was made with")
    category = g.get("category", "")
    if not isinstance(category, str) or category not in CATEGORIES:
        raise err(f"{key}.category", f"expected one of {', '.join(repr(c) for c in CATEGORIES)}, got {category!r}")
    try:
        noise = parse_sensor_noise(g.get("sensor_noise"))
    except (TypeError, ValueError) as e:
        raise err(f"{key}.sensor_noise", str(e)) from None
    return blur, category, noise


def _safe(text, err, key) -> None:
    """Names that become file names (suite, preset, scene labels) must be one safe path component."""
    from lfbench.core.outdir import safe_name

    try:
        safe_name(text, "the name")
    except ValueError as e:
        raise err(key, str(e)) from None


def _str_list(v, err, key) -> list[str]:
    if isinstance(v, str):
        v = [v]
    if not isinstance(v, list) or not all(isinstance(x, str) and x for x in v):
        raise err(key, f"expected a list of names, got {v!r}")
    if len(set(v)) != len(v):
        raise err(key, f"names repeat in {v!r}")
    return list(v)


# Upper bounds of a suite's numbers: far beyond any benchmark, small enough that no value allocates absurdly
# or runs for ever (the renderer still checks that a grid fits in memory).
LIMITS = {"repeats": 1000, "warmup": 100, "crop": 4096, "views": 65, "size": 8192, "alpha_s": 64, "group": 10_000}


def _int(v, err, key, lo) -> int:
    hi = LIMITS.get(key.rsplit(".", 1)[-1], 10**6)
    if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
        raise err(key, f"expected an integer in [{lo}, {hi}], got {v!r}")
    return int(v)


def _family_name(s: str) -> bool:
    """Whether ``s`` has the form ``FAMILY:SEED`` (:data:`lfbench.render.families.NAME_RE`)."""
    from lfbench.render.families import NAME_RE

    return NAME_RE.match(s) is not None
