"""The provenance of a report: the code and input files it was made from, so that one can tell whether it is current.

Every command that writes a report (``lfbench run``, ``report``, ``stats``, ``bench``, ``check --update``)
records, in the report's folder, ``provenance.json``::

    {"format": "lfbench-provenance/1", "report": "paper",
     "steps": [{"step": "run", "command": "lfbench run paper", "commit": "5c1f366ecb51", "time": "...Z",
                "lfbench_version": "0.1.0", "files": {"methods/sas.py": "<sha256>", ...},
                "outside_repository": [...]}, ...]}

``files`` maps the repository-relative path of every source file the step depends on to the sha256 of its
bytes: the import closure (:func:`lfbench.evaluate.codeversion.import_closures`) of each method the step ran
(a method family: every module of its package, as for the cache keys) and of the lfbench modules the command
used (a package: every module below it, so ``lfbench.report`` covers every table and plot), plus its input
files inside the repository (the suite TOML, the scene XML and sidecar TOML, a family's
``scenes/families/*.toml``, the results file a table or statistic is made of).  Files outside the repository
(the render cache, a plugin folder of ``LFBENCH_METHODS_PATH``, ``/tmp``) cannot be checked and are not
listed; ``outside_repository`` names them (a module name or a file name, never an absolute path).

A folder written by several commands (``lfbench run stats`` then ``lfbench stats`` into the same folder) has
one step each; a step replaces the earlier step of its name only.  A report made from the results of a run in
another folder (``stats`` of a run's results, a ci baseline of a run in ``/tmp``) copies that run's step, so it
goes stale with the code that computed its input.  An input file that git ignores (``reports/stats/results.csv``,
committed as its gzip) is not listed: a checkout could not check it.  :func:`status` compares the recorded
hashes with the files as they are: the report is current when none changed or disappeared.
"""

from __future__ import annotations

import datetime
import hashlib
import json
import subprocess
import sys
import warnings
from pathlib import Path
from typing import Iterable, NamedTuple

from lfbench.core.atomic import write_json
from lfbench.evaluate import machine
from lfbench.evaluate.codeversion import import_closures, module_spec
from lfbench.evaluate.runfolder import PROVENANCE, REPOSITORY, portable_path

FILE = PROVENANCE
FORMAT = "lfbench-provenance/1"
CHANGED_DURING = "changed while the command ran"  # a recorded value no file hashes to: the step is stale

# the run step: the cases' code, apart from the tables' (the report step, rebuilt alone by `lfbench report`)
RUN_MODULES = ("lfbench.evaluate.runner", "lfbench.evaluate.distributed", "lfbench.evaluate.metric_plugins")
REPORT_MODULES = ("lfbench.report",)
STATS_MODULES = ("lfbench.report.stats", "lfbench.cli.stats")
ABLATION_MODULES = ("lfbench.report.ablation", "lfbench.report.stats", "lfbench.cli.ablation")
BENCH_MODULES = ("lfbench.evaluate.bench", "lfbench.report.bench", "lfbench.estimate.bench",
                 "lfbench.estimate.estimators", "lfbench.cli.bench")
CHECK_MODULES = ("lfbench.evaluate.check", "lfbench.cli.check")


class Sources(NamedTuple):
    """What a step depends on: {path relative to `root`: sha256}, and the names of what lies outside `root`."""

    files: dict
    outside: tuple
    root: Path


class Status(NamedTuple):
    """Whether a report is current; the recorded files whose bytes changed, and those that are gone."""

    current: bool
    changed: list
    missing: list


# ------------------------------------------------------------------------------------------- what a step reads
def collect(methods: Iterable[str] = (), modules: Iterable[str] = (), extra_files: Iterable = (), *,
            root: str | Path | None = None) -> Sources:
    """The files of `methods` (registered names; ``NAME+drjit`` counts as NAME), of `modules` (module names;
    a package with every module below it) and `extra_files` (paths; None and absent files are left out),
    hashed now, relative to `root` (default: the checkout lfbench runs from).  Files outside `root`, and
    those git ignores there, are named in ``outside`` instead."""
    root = Path(root or REPOSITORY).resolve()
    names = [n for m in dict.fromkeys(methods) for n in _method_modules(m)]
    names += [n for m in dict.fromkeys(modules) for n in _package_modules(m)]
    found: dict[str, Path] = {}
    outside: list[str] = []
    for name, path in sorted(import_closures(dict.fromkeys(names)).items()):
        rel = _relative(path, root)
        if rel is None:
            outside.append(name)
        else:
            found[rel] = path
    for f in extra_files:
        if f is None or not Path(f).is_file():
            continue
        rel = _relative(f, root)
        if rel is None:
            outside.append(Path(f).name)
        else:
            found[rel] = Path(f)
    ignored = git_ignored(root, found)
    outside += ignored  # never committed (reports/stats/results.csv): a checkout could not check them
    files = {rel: file_hash(path) for rel, path in sorted(found.items()) if rel not in ignored}
    return Sources(files, tuple(sorted(set(outside))), root)


def git_ignored(root: Path, paths: Iterable[str]) -> set[str]:
    """The `paths` (relative to `root`) that git ignores there; none where git or the repository is missing."""
    paths = list(paths)
    if not paths:
        return set()
    try:
        out = subprocess.run(["git", "-C", str(root), "check-ignore", "--stdin"], input="\n".join(paths),
                             capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.SubprocessError):
        return set()
    return set(out.stdout.splitlines()) if out.returncode in (0, 1) else set()


def suite_inputs(suite, methods: Iterable[str]) -> tuple[list, list, list]:
    """(methods, modules, extra files) of a run of `suite` with `methods`: the methods and the dense-SAS
    reference's ``sas``, the runner's modules and the suite's estimator, the suite file and its scenes' files."""
    from lfbench.estimate import DEFAULT_ESTIMATOR, ESTIMATORS

    methods = list(methods) + (["sas"] if "dense_sas" in suite.references else [])
    modules = list(RUN_MODULES)
    if "estimated" in suite.disparity:
        modules.append(ESTIMATORS.get(suite.estimator or DEFAULT_ESTIMATOR).fn.__module__)
    extra = [suite.path] + [f for g in suite.groups for sc in g.scenes for f in scene_files(sc)]
    return methods, modules, list(dict.fromkeys(extra))


def scene_files(scene) -> list[Path]:
    """The files a suite's scene (a :class:`lfbench.evaluate.suite.SceneSpec`) is made from, where they can be
    told without rendering: a scene file, its sidecar and the files it names; a family's TOML.  A saved light
    field is data, not listed."""
    from lfbench.render import families
    from lfbench.render.scene import resolve_scene

    try:
        if scene.kind == "family":
            family = families.parse_name(scene.source)
            return [families.family_dir() / f"{family[0].name}.toml"] if family else []
        if scene.kind in ("builtin", "file"):
            s = resolve_scene(scene.source)
            return [s.path] + ([s.sidecar] if s.sidecar else []) + list(s.files)
    except (ValueError, OSError):  # a scene that cannot be read fails its cases; the run says why
        pass
    return []


def _method_modules(name: str) -> list[str]:
    """The module a registered method is defined in, or every module of its package (a method family)."""
    from lfbench.refocusing.registry import METHODS

    impl = METHODS.get(str(name).split("+")[0]).impl
    module = impl.__module__
    package = getattr(sys.modules.get(module), "__package__", "") or ""
    if "." in package:  # lfbench_methods.fdl: the family's every module, as object_version hashes it
        return _package_modules(package)
    return [module]


def _package_modules(name: str) -> list[str]:
    """`name`, and when it is a package every module in its folder and below."""
    spec = module_spec(name)
    if spec is None or not spec.submodule_search_locations:
        return [name]
    out = [name]
    for folder in spec.submodule_search_locations:
        for p in sorted(Path(folder).rglob("*.py")):
            parts = p.relative_to(folder).with_suffix("").parts
            if parts[-1] == "__init__":
                parts = parts[:-1]
            if parts and all(part.isidentifier() for part in parts):
                out.append(".".join((name, *parts)))
    return out


def _relative(path, root: Path) -> str | None:
    try:
        return Path(path).resolve().relative_to(root).as_posix()
    except ValueError:
        return None


def file_hash(path) -> str:
    """sha256 of the file's bytes (hex)."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


# --------------------------------------------------------------------------------------------------- writing
def record(folder, report: str | None, command: str, sources: Sources, *, step: str | None = None,
           inputs_from=None) -> Path | None:
    """Record in `folder`'s ``provenance.json`` the step `step` (default: `command`'s sub-command) of `report`
    (None: keep the recorded name) made by `command` from `sources` (:func:`collect`); return the file, or None
    when it was not written.

    Collect the sources before the work: an edit during a long run is then not recorded as what ran (a file
    whose bytes changed since is recorded as :data:`CHANGED_DURING`, with a warning).  The ``run`` step of
    `inputs_from`'s provenance (the folder of the command's input results) is copied in.  A
    ``provenance.json`` that is not lfbench's is never replaced (a warning says so).
    """
    folder = Path(folder)
    target = folder / FILE
    try:
        old = read(folder)
    except ValueError as e:
        warnings.warn(f"{target} not replaced: {e}", RuntimeWarning)
        return None
    root = Path(sources.root)
    moved = [rel for rel, h in sources.files.items() if not (root / rel).is_file() or file_hash(root / rel) != h]
    files = dict(sources.files)
    for rel in moved:
        files[rel] = CHANGED_DURING
    if moved:
        warnings.warn(f"{len(moved)} files changed while `{command}` ran ({', '.join(moved[:5])}): "
                      f"{target} records the report as stale", RuntimeWarning)
    commit = machine.commit()
    entry = {"step": step or _sub_command(command), "command": command,
             "commit": None if commit == "unknown" else commit,
             "time": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds").replace("+00:00", "Z"),
             "lfbench_version": _version(), "files": files, "outside_repository": list(sources.outside)}
    steps = list(old["steps"]) if old else []
    inherited = _inherited(inputs_from, folder)
    for new in [*inherited, entry]:
        steps = [s for s in steps if s.get("step") != new["step"]]
        steps.append(new)
    name = report if report is not None else (old or {}).get("report") or folder.name
    write_json(target, {"format": FORMAT, "report": name, "steps": steps})
    return target


def record_baseline(baseline, results, command: str) -> Path | None:
    """Provenance of a ci baseline rewritten by ``lfbench check --update`` from `results`: the step of the run
    that wrote `results` (from its folder's ``provenance.json``), else the methods its rows name and the
    runner's modules; then ``check``'s own modules."""
    results = Path(results)
    methods: list[str] = []
    modules = list(CHECK_MODULES)
    if not _inherited(results.parent, Path(baseline).parent):  # no run step to copy: what the rows name
        from lfbench.evaluate.results import read_results
        from lfbench.refocusing.registry import METHODS

        names = read_results(results)["method"].dropna().astype(str).unique()
        methods = [m for m in names if m.split("+")[0] in METHODS]
        modules += RUN_MODULES
    return record(Path(baseline).parent, "baseline", command, collect(methods, modules, [results]), step="check",
                  inputs_from=results.parent)


def _inherited(inputs_from, folder: Path) -> list[dict]:
    """The ``run`` step of the input's folder, the one that computed its results (none when it is `folder`
    itself, or has no readable provenance)."""
    if inputs_from is None or Path(inputs_from).resolve() == folder.resolve():
        return []
    try:
        doc = read(inputs_from)
    except ValueError as e:
        warnings.warn(f"the steps that made the input are not copied: {e}", RuntimeWarning)
        return []
    via = portable_path(inputs_from)
    return [{**s, "via": s.get("via") or via} for s in doc["steps"] if s.get("step") == "run"] if doc else []


def _sub_command(command: str) -> str:
    words = str(command).split()
    return words[1] if len(words) > 1 and words[0] == "lfbench" else (words[0] if words else "command")


def _version() -> str:
    from lfbench import __version__

    return __version__


# --------------------------------------------------------------------------------------------------- reading
def read(folder) -> dict | None:
    """`folder`'s provenance (``format``, ``report``, ``steps``), None when it has none; ValueError naming the
    file when it is unreadable or not lfbench's."""
    path = Path(folder) / FILE
    if not path.is_file():
        return None
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as e:
        raise ValueError(f"{path} cannot be read as JSON ({e})") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise ValueError(f"{path} is not lfbench's provenance (expected \"format\": \"{FORMAT}\")")
    steps = doc.get("steps")
    if not isinstance(steps, list) or not all(isinstance(s, dict) and isinstance(s.get("files"), dict) for s in steps):
        raise ValueError(f"{path}: expected \"steps\", a list of objects each with \"files\" {{path: sha256}}")
    for s in steps:
        for rel in s["files"]:
            p = Path(rel)
            if p.is_absolute() or ".." in p.parts or not rel:
                raise ValueError(f"{path}: file {rel!r} is not a path inside the repository")
    return doc


def status(folder, *, root: str | Path | None = None) -> Status:
    """(current, changed, missing) of the report in `folder`: the recorded files, relative to `root` (default:
    the repository that holds `folder`, :func:`repository_of`), whose bytes differ from the record or that are
    gone.  FileNotFoundError when `folder` has no ``provenance.json``."""
    doc = read(folder)
    if doc is None:
        raise FileNotFoundError(f"{Path(folder) / FILE} does not exist (the report was made before provenance was "
                                "recorded, or by hand)")
    root = Path(root).resolve() if root is not None else repository_of(folder)
    changed, missing = set(), set()
    hashes: dict[str, str] = {}
    for s in doc["steps"]:
        for rel, recorded in s["files"].items():
            path = root / rel
            if not path.is_file():
                missing.add(rel)
                continue
            if rel not in hashes:
                hashes[rel] = file_hash(path)
            if hashes[rel] != recorded:
                changed.add(rel)
    return Status(not changed and not missing, sorted(changed), sorted(missing))


def repository_of(folder) -> Path:
    """The checkout that holds `folder` (the nearest folder above it with ``lfbench/__init__.py``), else the one
    lfbench runs from: the root that a report's recorded paths are relative to."""
    here = Path(folder).resolve()
    for p in (here, *here.parents):
        if (p / "lfbench" / "__init__.py").is_file():
            return p
    return Path(REPOSITORY).resolve()
