"""The protocol: which cases a suite expands to, the numbers each case is evaluated with, and their keys.

* :class:`Setting` - the protocol's numbers of one scene (its full grid, d_F, rho_A) and, through
  :meth:`Setting.on_grid`, of the sub-grid a case runs on (alpha_s, the kept views, d_F and rho_A in
  the sub-grid's view steps, Eq. 8's threshold).  The arithmetic is :mod:`lfbench.core.rules`'s.
* :class:`Case` - one (scene, method, alpha_s, disparity source) of a suite, with the key of its
  cached result; :func:`plan` lists a suite's cases in run order.
* The keys hash every input that changes a result: the scene (:func:`scene_key`), the method's code
  (:func:`method_version`), the protocol code (:func:`core_version`), parameters, alpha_s, disparity
  source, references, crop and focus rule.

The protocol's reasons are in ``reports/README.md``: refocus the centre view with rho_A = (N - 1) / 2
original view steps (the whole camera array), i.e. rho_A / alpha_s on the subsampled grid; d_F at the
middle of the disparity range (the paper prints (d_max - d_min) / 2, a misprint for the midpoint).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

from lfbench.core import rules
from lfbench.core.geometry import centre_index
from lfbench.core.lens import Lens
from lfbench.evaluate.codeversion import module_version, object_version
from lfbench.evaluate.runfolder import portable_path
from lfbench.evaluate.suite import Suite, preset_grid_views
from lfbench.refocusing.registry import METHODS, Needs
from lfbench.render.scene import resolve_scene

PROTOCOL_VERSION = 2  # 2: records carry the references' noise floors; focus is in the results key
ESTIMATED = "estimated"  # the disparity source that runs the suite's estimator (lfbench.evaluate.estimates)
RUNNER_MODULE = "lfbench.evaluate.runner"  # the protocol code every case runs through (its import closure)
RENDERER_MODULE = "lfbench.render.grid"


class SetupError(ValueError):
    """The run's setup or environment failed (a scene that cannot load, a request the suite makes impossible).

    Never cached as a result: the run stops (``lfbench run`` exits 2) and a rerun
    after the cause is fixed computes the cases.
    """


@dataclass(frozen=True)
class Setting:
    """The protocol's numbers of one scene, on its full grid (``alpha_s = 1``) or on a sub-grid.

    ``full_focus`` and ``full_aperture`` are d_F (px per view step) and rho_A (view steps) on the
    full ``full_grid``; the properties give them in the view steps of the grid the case runs on.
    ``lens`` (aperture shape, tilt, viewpoint) is in full-grid units; :attr:`lens_on_grid` in the case's.
    New protocol quantities are fields here, so that every consumer receives them with the setting.
    """

    full_grid: tuple[int, int]
    full_focus: float
    full_aperture: float
    alpha_s: int = 1
    lens: Lens = Lens()

    @classmethod
    def of_grid(cls, grid: tuple[int, int], focus: float, *, lens: Lens = Lens(),
                aperture: float | None = None) -> "Setting":
        """The setting of a full grid: rho_A = `aperture`, by default the whole camera array's
        (rules.grid_aperture); the viewpoint of `lens` must be a view of the grid (:func:`viewpoint_problem`)."""
        S, T = (int(n) for n in grid)
        rho = rules.grid_aperture(S, T) if aperture is None else float(aperture)
        if rho <= 0:
            raise ValueError(f"a {S}x{T} grid has no aperture to refocus with")
        problem = viewpoint_problem(lens.offset, (S, T), 1)
        if problem:
            raise ValueError(problem)
        return cls((S, T), float(focus), rho, 1, lens)

    def on_grid(self, alpha_s: int) -> "Setting":
        """The same setting on the sub-grid of `alpha_s` (every alpha_s-th view from the centre); a ValueError
        when the viewpoint is no view of that sub-grid (:func:`viewpoint_problem`)."""
        problem = viewpoint_problem(self.lens.offset, self.full_grid, alpha_s)
        if problem:
            raise ValueError(problem)
        return dataclasses.replace(self, alpha_s=int(alpha_s))

    @property
    def lens_on_grid(self) -> Lens:
        """The lens in the sub-grid's view steps: tilt times alpha_s, viewpoint offset over alpha_s."""
        return self.lens.on_subgrid(self.alpha_s)

    @property
    def view(self) -> tuple[int, int]:
        """Index (i, j) of the viewpoint among the sub-grid's views: the centre view plus the lens's offset."""
        ci, cj = centre_index(*self.grid)
        di, dj = self.lens_on_grid.offset
        return ci + int(round(di)), cj + int(round(dj))

    @property
    def grid(self) -> tuple[int, int]:
        """Views kept on each axis (rules.subgrid_views)."""
        S, T = self.full_grid
        return rules.subgrid_views(S, self.alpha_s), rules.subgrid_views(T, self.alpha_s)

    @property
    def focus(self) -> float:
        """d_F in px per view step of the sub-grid."""
        return rules.on_subgrid(self.full_focus, self.full_aperture, self.alpha_s)[0]

    @property
    def aperture(self) -> float:
        """rho_A in view steps of the sub-grid."""
        return rules.on_subgrid(self.full_focus, self.full_aperture, self.alpha_s)[1]

    @property
    def threshold(self) -> float:
        """Eq. 8's in-focus band on the full grid, 1 / (2 rho_A) px per full-grid view step."""
        return rules.in_focus_threshold(self.full_aperture)


def viewpoint_problem(offset, full_grid: tuple[int, int], alpha_s: int) -> str | None:
    """Why the viewpoint ``offset = (di, dj)`` (full-grid view steps from the centre view) is no view of the
    alpha_s sub-grid of `full_grid`: not whole multiples of alpha_s, or outside the grid; None when it is one."""
    di, dj = (float(v) for v in offset)
    a = int(alpha_s)
    if di % a or dj % a:
        return f"viewpoint ({di:+g}, {dj:+g}) is no view of the alpha_s={a} sub-grid: its steps must be multiples of {a}"
    S, T = full_grid
    ci, cj = centre_index(S, T)
    if not (0 <= ci + di < S and 0 <= cj + dj < T):
        return f"viewpoint ({di:+g}, {dj:+g}) lies outside the {S}x{T} grid"
    return None


@dataclass(frozen=True)
class Case:
    """One evaluated case of a suite: a scene of a group, a method with its parameters, alpha_s, a disparity source."""

    group: int
    scene: object  # SceneSpec
    method: str
    alpha_s: int
    disparity: str
    params: dict
    key: str = ""


def digest(obj) -> str:
    """A short hash of a JSON-able value (a cache key)."""
    return hashlib.sha256(json.dumps(obj, sort_keys=True, default=str).encode()).hexdigest()[:16]


def _file_hash(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()[:16]


def method_version(spec) -> str:
    """Version of the code a method runs (asv-style): its module's import closure, or its whole package
    for a method family (:func:`lfbench.evaluate.codeversion.object_version`); edited code never reuses old results."""
    try:
        return object_version(spec.impl)
    except (ValueError, OSError, SyntaxError):
        return digest(spec.source)


def core_version() -> str:
    """Version of the protocol code every case runs through (the runner's import closure: metrics,
    light field, request validation, ...)."""
    return module_version(RUNNER_MODULE)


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


def scene_key(suite: Suite, gi: int, scene, references=(), *, with_lens: bool = True) -> str:
    """Identity of a group's scene before loading it (the light-field cache key); without `with_lens`, that of its
    views alone (the key of the paper's lens and radius: what an estimate from the views is cached by)."""
    g = suite.groups[gi]
    if scene.kind == "lightfield":
        folder = Path(scene.source)
        files = sorted((p.name, p.stat().st_size, int(p.stat().st_mtime)) for p in folder.iterdir() if p.is_file())
        meta = next((folder / n for n in ("lightfield.json", "parameters.cfg") if (folder / n).is_file()), None)
        return digest({"kind": "lightfield", "path": portable_path(folder), "json": _file_hash(meta) if meta else "", "files": files})
    try:
        content = resolve_scene(scene.source).content_hash()
    except Exception as e:  # unknown scene: the case records the failure
        content = f"unresolved: {e}"
    source = scene.source if scene.kind in ("builtin", "family") else portable_path(scene.source)
    spec = {"kind": scene.kind, "source": source, "content": content, "preset": g.render_preset,
            "views": g.views, "size": g.size, "focus": g.focus, "references": list(references),
            "renderer": module_version(RENDERER_MODULE)}
    if g.camera_blur:  # absent at 0: a sharp scene's key does not name the blur option
        spec["camera_blur"] = g.camera_blur
    if g.sensor_noise is not None:  # likewise: a noise-free scene's key is as it was
        spec["sensor_noise"] = g.sensor_noise.label()
    if g.category:
        spec["category"] = g.category
    if with_lens and not g.lens.is_default:  # the paper's lens and radius leave the key as it was
        spec["lens"] = g.lens.key()
    if with_lens and g.aperture_radius is not None:
        spec["aperture_radius"] = g.aperture_radius
    return digest(spec)


def plan(suite: Suite, methods: list[str] | None = None) -> list[Case]:
    """Every case of the suite, in run order (scene by scene), with its cache key."""
    names = _methods(suite, methods)
    specs = {m: METHODS.get(m) for m in names}
    refs_id = {}
    if "dense_sas" in suite.references and "sas" in METHODS:
        refs_id["dense_sas"] = method_version(METHODS.get("sas"))
    if "thin_lens" in suite.references:
        refs_id["thin_lens"] = 1
    for gi, g in enumerate(suite.groups):
        _check_viewpoint(suite, gi)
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
                sources = ["none"] if spec.needs is Needs.NONE else [s for s in g.disparity or suite.disparity
                                                                      if s != "none"]
                if m in suite.gt_only:
                    sources = [s for s in sources if s == "gt"]
                for a in g.alpha_s:
                    for src in sources:
                        est = _estimator_id(suite) if src == ESTIMATED else None
                        key = digest({"v": PROTOCOL_VERSION, "scene": skey, "method": m, "mv": method_version(spec),
                                    "params": params, "alpha": a, "disparity": src, "refs": refs_id, "core": core,
                                    "crop": suite.crop, "focus": g.focus, "preset": g.preset, "estimator": est,
                                    "lens": g.lens.key(), "radius": g.aperture_radius})
                        cases.append(Case(gi, sc, m, a, src, params, key))
    return cases


def _check_viewpoint(suite: Suite, gi: int) -> None:
    """A SetupError naming the group when its viewpoint is no view of a sub-grid it runs (:func:`viewpoint_problem`);
    a grid known only once loaded (a saved light field, a scene's own sidecar) is checked then (Setting.of_grid)."""
    g = suite.groups[gi]
    if g.lens.offset == (0.0, 0.0):
        return
    n = preset_views(g.render_preset, g.views, g.scenes[0].source) if g.scenes[0].kind != "lightfield" else None
    for a in g.alpha_s:
        problem = viewpoint_problem(g.lens.offset, (n, n) if n else (10**6, 10**6), a)
        if problem:
            raise SetupError(f"suite {suite.name!r}, groups[{gi}] (preset {g.preset!r}): {problem}")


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
