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
failed ones), runs the rest scene by scene, and writes ``results.csv`` and ``run.json``.
"""

from __future__ import annotations

import dataclasses
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from lfbench.core.atomic import write_json
from lfbench.core.outdir import claim_output_dir
from lfbench.evaluate import machine, provenance
from lfbench.evaluate.cases import DISPARITY_SOURCES, RunState, run_scene
from lfbench.evaluate.protocol import Case, SetupError, Setting, core_version, method_version, plan, scene_key
from lfbench.evaluate.results import rows_from_record, wide_frame, write_results
from lfbench.evaluate.runfolder import RunFolder, portable_path
from lfbench.evaluate.suite import Suite, load_suite

__all__ = ["DISPARITY_SOURCES", "Case", "RunOptions", "SetupError", "Setting", "core_version", "method_version",
           "plan", "run_suite", "scene_key"]


@dataclass(frozen=True)
class RunOptions:
    """The options of ``lfbench run``, one to one, checked when made.

    ``scheduler`` (a dask.distributed address) or ``workers`` (a local cluster of that many
    processes) run the scenes on Dask; the default runs them in this process.  ``force`` accepts a
    non-empty output folder that lfbench did not create.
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
        if self.methods is not None:
            object.__setattr__(self, "methods", tuple(self.methods))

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
    (:mod:`lfbench.evaluate.provenance`).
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
    cases = plan(suite, list(opts.methods) if opts.methods else None)  # bad methods or scenes fail before any write
    sources = provenance.collect(*provenance.suite_inputs(suite, dict.fromkeys(c.method for c in cases)))
    if opts.cache_dir is not None:
        _check_writable_folder(opts.cache_dir, "cache_dir")
    folder = RunFolder(claim_output_dir(out, force=opts.force, what="--out"))
    folder.create_cases()
    records, todo = _resume(cases, folder, opts.retry_failed)
    t_start = time.perf_counter()
    _run_cases(todo, RunState(suite, folder, reps, opts.cache_dir, opts.progress, records, None), opts,
               total=len(cases))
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
        "wall_seconds": time.perf_counter() - t_start, **machine.record()})
    provenance.record(folder.root, suite.name, command or f"run_suite({suite.name!r})", sources, step="run")
    return df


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
