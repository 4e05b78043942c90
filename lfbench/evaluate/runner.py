"""Run a suite: every case of its plan, cached in the run folder, resumable; then the results files.

The stages of a run, each in its module:

* :mod:`lfbench.evaluate.protocol` - which cases a suite expands to (:func:`plan`), their keys, and
  the protocol's numbers of a case (:class:`Setting`);
* :mod:`lfbench.evaluate.runfolder` - where every file of the run lives (:class:`RunFolder`);
* :mod:`lfbench.evaluate.scene_prep` - a scene's light field, setting, references and regions;
* :mod:`lfbench.evaluate.cases` - one scene's cases: run, timed, scored, saved (:func:`run_scene`);
* :mod:`lfbench.evaluate.distributed` - the same scenes as Dask tasks.

This module is the loop: it validates the options, claims the output folder, skips the cases whose
record is already there (a complete case's JSON is its completion marker; ``retry_failed`` recomputes
failed ones), runs the rest scene by scene, and writes ``results.csv`` and ``run.json``.  A run that
fails before any case is recorded (a scene that cannot be loaded or rendered, a request the suite cannot
make) takes its claim back: a folder it created is removed, a folder that was there before is left as
it was; once a case is recorded the folder stays, to resume.

``add_methods`` runs methods beside the suite's own (a plugin through ``LFBENCH_METHODS_PATH``): the
suite keeps its name (the ``suite`` column) and its own cases their keys, so its run folder resumes with
the new methods' cases alone, and ``lfbench check`` against the suite's baseline reports only their rows
as new.
"""

from __future__ import annotations

import dataclasses
import os
import shutil
import sys
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from lfbench.core.atomic import write_json
from lfbench.core.outdir import MARKER, claim_output_dir
from lfbench.evaluate import machine, provenance
from lfbench.evaluate.cases import DISPARITY_SOURCES, RunState, run_scene
from lfbench.evaluate.protocol import Case, SetupError, Setting, core_version, method_version, plan, scene_key
from lfbench.evaluate.results import rows_from_record, wide_frame, write_results
from lfbench.evaluate.runfolder import RunFolder, portable_path
from lfbench.evaluate.suite import Suite, case_timeout_problem, load_suite, with_methods
from lfbench.refocusing.registry import METHODS, UnknownMethodError

__all__ = ["DISPARITY_SOURCES", "Case", "RunOptions", "SetupError", "Setting", "core_version", "method_version",
           "plan", "run_suite", "scene_key"]


@dataclass(frozen=True)
class RunOptions:
    """The options of ``lfbench run``, one to one, checked when made.

    ``scheduler`` (a dask.distributed address) or ``workers`` (a local cluster of that many
    processes) run the scenes on Dask; the default runs them in this process.  ``force`` accepts a
    non-empty output folder that lfbench did not create.  ``case_timeout`` (seconds) overrides the suite's
    ``case_timeout_s`` (:class:`lfbench.evaluate.cases.TimeLimit`); ``add_methods`` are registered methods run
    after the suite's own, under the suite's name (module docstring).
    """

    methods: tuple[str, ...] | None = None
    full: bool = False
    repeats: int | None = None
    progress: bool = True
    cache_dir: str | Path | None = None
    retry_failed: bool = False
    force: bool = False
    scheduler: str | None = None
    workers: int | None = None
    case_timeout: float | None = None
    add_methods: tuple[str, ...] | None = None

    def __post_init__(self):
        r, w, s = self.repeats, self.workers, self.scheduler
        if r is not None and (isinstance(r, bool) or not isinstance(r, int) or not 1 <= r <= 1000):
            raise ValueError(f"--repeats must be an integer in [1, 1000], got {r!r}")
        if s is not None and w is not None:
            raise ValueError("give --scheduler (an existing cluster) or --workers (a local one), not both")
        if w is not None and (isinstance(w, bool) or not isinstance(w, int) or not 1 <= w <= 256):
            raise ValueError(f"--workers must be an integer in [1, 256], got {w!r}")
        if s is not None and (not isinstance(s, str) or not s.strip()):
            raise ValueError(f"--scheduler must be a dask.distributed address such as tcp://host:8786, got {s!r}")
        problem = case_timeout_problem(self.case_timeout)
        if problem:
            raise ValueError(f"--case-timeout: {problem}")
        for name in ("methods", "add_methods"):
            names = getattr(self, name)
            if names is not None:
                if isinstance(names, str) or not all(isinstance(m, str) and m for m in names):
                    raise ValueError(f"--{name.replace('_', '-')} must be a list of method names, got {names!r}")
                object.__setattr__(self, name, tuple(names))

    @property
    def on_dask(self) -> bool:
        return self.scheduler is not None or self.workers is not None


def run_suite(suite: Suite | str, *, out: str | Path, options: RunOptions | None = None, command: str | None = None,
              **values):
    """Run (or resume) a suite into the run folder `out`; returns the results DataFrame.

    ``options`` is a :class:`RunOptions`; keyword ``values`` make one (``run_suite(s, out=o,
    progress=False)``), not both.  `out` must be lfbench's to write
    (:func:`lfbench.core.outdir.claim_output_dir`: new, empty, or marked by an earlier run).  The
    tables, plots and claims are the report stage's (:func:`lfbench.report.build_reports`).
    ``command`` is the command line that ``provenance.json`` records (default: this call), with the files
    of the code, suite and scenes the run used, hashed once the cases are planned
    (:mod:`lfbench.evaluate.provenance`).  A run that fails before any case is recorded takes its claim on `out`
    back (module docstring).
    """
    if options is not None and values:
        raise TypeError("run_suite takes options= or option keywords, not both")
    opts = options if options is not None else RunOptions(**values)
    if not isinstance(suite, Suite):
        suite = load_suite(suite, full=opts.full)
    reps = opts.repeats or suite.repeats
    if opts.on_dask:
        from lfbench.evaluate.distributed import require_dask

        require_dask()  # not installed: say so before any work
    suite, only = _added_methods(suite, opts)
    cases = plan(suite, only)  # bad methods or scenes fail before any write
    sources = provenance.collect(*provenance.suite_inputs(suite, dict.fromkeys(c.method for c in cases)))
    if opts.cache_dir is not None:
        _check_writable_folder(opts.cache_dir, "cache_dir")
    timeout = opts.case_timeout if opts.case_timeout is not None else suite.case_timeout_s
    if timeout is not None and opts.on_dask:
        warnings.warn(f"case_timeout_s = {timeout:g} s is not enforced on Dask workers (their cases run outside "
                      "a main thread, where no signal reaches them); the cases run without a time limit",
                      RuntimeWarning, stacklevel=2)
    folder, take_back = _claim(out, opts.force)
    try:
        folder.create_cases()
        records, todo = _resume(cases, folder, opts.retry_failed)
        t_start = time.perf_counter()
        state = RunState(suite, folder, reps, opts.cache_dir, opts.progress, records, None, timeout)
        _run_cases(todo, state, opts, total=len(cases))
    except BaseException:
        take_back()
        raise
    rows = []
    for c in cases:
        rows.extend(rows_from_record(records[c.key], suite.references))
    df = wide_frame(rows)
    write_results(df, folder.results)
    write_json(folder.run_info, {
        "suite": suite.name, "suite_path": portable_path(suite.path), "full": opts.full, "repeats": reps,
        "split": {"this": suite.split, "scenes": suite.scene_names(), "dev_suite": suite.dev_suite},
        "cases": len(cases), "computed": len(todo),
        "scheduler": opts.scheduler or (f"local cluster of {opts.workers} workers" if opts.workers else "in-process"),
        "wall_seconds": time.perf_counter() - t_start,
        **({"case_timeout_s": timeout} if timeout is not None else {}),
        **({"added_methods": list(opts.add_methods)} if opts.add_methods else {}), **machine.record()})
    provenance.record(folder.root, suite.name, command or f"run_suite({suite.name!r})", sources, step="run")
    return df


def _added_methods(suite: Suite, opts: RunOptions) -> tuple[Suite, list[str] | None]:
    """(the suite with ``opts.add_methods`` after its own methods, the methods ``plan`` keeps: None for all).

    Each added name must be a registered method (an unknown one: "did you mean", before any work); with
    ``opts.methods`` the added ones are kept beside those.
    """
    added = list(opts.add_methods or ())
    for m in added:
        try:
            METHODS.get(m)
        except UnknownMethodError as e:
            raise UnknownMethodError(f"--add-methods: {e}") from None
    only = list(dict.fromkeys([*opts.methods, *added])) if opts.methods else None
    return with_methods(suite, added), only


def _claim(out, force: bool) -> tuple[RunFolder, Callable[[], None]]:
    """The run folder `out`, claimed (:func:`lfbench.core.outdir.claim_output_dir`), and a function that takes the
    claim back while no case is recorded in it: it removes the folders the claim created (`out` and any parent
    made for it), or, in a folder that was there without lfbench's marker, the entries the run added.  A folder
    marked by an earlier run, and any folder once a case record is in it, is left as it is."""
    root = Path(out).absolute()
    created = None
    p = root
    while not os.path.lexists(p) and p.parent != p:
        created, p = p, p.parent
    before = None
    if created is None and root.is_dir() and not (root / MARKER).is_file():
        before = set(os.listdir(root))
    folder = RunFolder(claim_output_dir(out, force=force, what="--out"))

    def take_back() -> None:
        try:
            if folder.cases.is_dir() and any(folder.cases.glob("*.json")):
                return  # a case is computed: the folder resumes
            if created is not None:
                shutil.rmtree(created, ignore_errors=True)
            elif before is not None:
                _remove_new_entries(root, before)
        except OSError:  # the run's own error is the one to report
            pass

    return folder, take_back


def _remove_new_entries(root: Path, before: set[str]) -> None:
    """Remove what is in `root` now and was not in `before` (the names it held)."""
    for name in set(os.listdir(root)) - before:
        q = root / name
        if q.is_dir() and not q.is_symlink():
            shutil.rmtree(q, ignore_errors=True)
        else:
            q.unlink(missing_ok=True)


def _run_cases(todo: list[Case], state: RunState, opts: RunOptions, *, total: int) -> None:
    """Run the cases still to do, scene by scene, in this process or on Dask, behind one progress bar."""
    from tqdm import tqdm

    bar = tqdm(total=total, initial=total - len(todo), desc=f"lfbench run {state.suite.name}", unit="case",
               disable=not opts.progress, file=sys.stderr, dynamic_ncols=True)
    state = dataclasses.replace(state, bar=bar)
    try:
        by_scene: dict = {}
        for c in todo:
            by_scene.setdefault((c.group, c.scene.name), []).append(c)
        if opts.on_dask:
            from lfbench.evaluate.distributed import run_scenes

            run_scenes(by_scene, state, scheduler=opts.scheduler, workers=opts.workers)
        else:
            for (gi, _), group_cases in by_scene.items():
                run_scene(state, gi, group_cases)
    finally:
        bar.close()


def _check_writable_folder(path, what: str) -> None:
    """Refuse, before any work, a folder that cannot be created or written (an environment error, never a result)."""
    import tempfile

    p = Path(path)
    try:
        p.mkdir(parents=True, exist_ok=True)
        tempfile.TemporaryFile(dir=p).close()
    except OSError as e:
        raise ValueError(f"{what} {str(path)!r} is not a writable folder: {e.strerror or e}") from None


def _resume(cases: list[Case], folder: RunFolder, retry_failed: bool) -> tuple[dict[str, dict], list[Case]]:
    """(records already computed, cases still to run): a complete case's JSON is its completion marker."""
    records: dict[str, dict] = {}
    todo = []
    for c in cases:
        rec = folder.read_record(c.key)
        if rec is not None and (not retry_failed or rec.get("status") != "failed"):
            records[c.key] = rec
        else:
            todo.append(c)
    return records, todo
