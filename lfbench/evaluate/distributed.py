"""The runner's scenes on a Dask cluster (``lfbench run SUITE --scheduler ADDRESS`` or ``--workers N``).

The unit of work is one scene of one group: load (or render, through the shared render cache) its
light field, prepare its references, run and score each of its cases (:func:`scene_task`).  It is a
pure function of its arguments: the suite, the cases, the output and cache folders; what it computes
it writes as the in-process runner does (each case's JSON last, under ``OUT/cases/``), and returns
the records.  So a cluster needs the same lfbench on every worker and the output and cache folders
on a file system every worker sees; an interrupted run resumes from the case files, and the results
are the in-process run's (the timings are each worker's own).

Threads: each task sets OpenCV's, Dr.Jit's and numpy's BLAS (``threadpoolctl``, in the extra)
thread counts to ``threads``; a local cluster (``--workers N``) also starts its worker processes
with ``OMP_NUM_THREADS`` etc. set to ``cores // N``, so N workers do not oversubscribe the cores.
Dask is an optional extra: ``pip install 'lfbench[dask]'``.

A per-case time limit (``case_timeout_s``, ``--case-timeout``) is not enforced here: a worker runs its tasks
outside its main thread, where SIGALRM cannot interrupt them (:class:`lfbench.evaluate.cases.TimeLimit`); the
runner says so with a warning.
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["DaskUnavailable", "require_dask", "run_scenes", "scene_task", "threads_per_worker"]

from lfbench.evaluate.machine import THREAD_VARIABLES  # the variables every result row records


class DaskUnavailable(ValueError):
    """``--scheduler``/``--workers`` without dask.distributed installed (a usage error)."""


def require_dask():
    """The dask.distributed module, or :class:`DaskUnavailable` saying how to install it."""
    try:
        import distributed
    except ImportError:
        raise DaskUnavailable("--scheduler and --workers need dask.distributed: pip install 'lfbench[dask]'") from None
    return distributed


def threads_per_worker(workers: int) -> int:
    return max(1, (os.cpu_count() or 1) // max(1, workers))


def _limit_threads(threads: int) -> None:
    from lfbench.core.memory import keep_freed_memory

    keep_freed_memory()  # as the command line does (lfbench.core.memory)
    try:
        import cv2

        cv2.setNumThreads(threads)
    except ImportError:
        pass
    from lfbench.render.mitsuba import set_threads

    set_threads(threads)
    try:
        from threadpoolctl import threadpool_limits

        threadpool_limits(threads)
    except ImportError:
        pass


class _NoBar:
    def set_postfix_str(self, *_):
        pass

    def update(self, *_):
        pass


def scene_task(suite, gi: int, cases: list, out: str, repeats: int, cache_dir, threads: int) -> dict:
    """Run one scene's cases (see module docstring); returns ``{case key: record}``."""
    from lfbench.evaluate.cases import RunState, run_scene
    from lfbench.evaluate.runfolder import RunFolder

    _limit_threads(threads)
    records: dict = {}
    run_scene(RunState(suite, RunFolder(Path(out)), repeats, cache_dir, False, records, _NoBar()), gi, cases)
    return records


def run_scenes(scenes: dict, state, *, scheduler: str | None = None, workers: int | None = None) -> None:
    """Run ``{(group, scene): cases}`` on a cluster, filling ``state.records`` and its progress bar as scenes finish.

    ``state`` is the runner's :class:`lfbench.evaluate.cases.RunState` (suite, run folder, repeats, cache).
    """
    distributed = require_dask()
    cluster = None
    if scheduler:
        client = distributed.Client(scheduler, timeout="30s")
        threads = 1  # a worker of someone else's cluster may run several tasks at once: one thread each
    else:
        n = int(workers or 1)
        threads = threads_per_worker(n)
        env = {v: str(threads) for v in THREAD_VARIABLES}
        cluster = distributed.LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                                           env=env)
        client = distributed.Client(cluster)
    cache_dir = None if state.cache_dir is None else str(state.cache_dir)
    try:
        futures = {}
        for (gi, _), group_cases in scenes.items():
            f = client.submit(scene_task, state.suite, gi, group_cases, str(state.folder.root), state.repeats,
                              cache_dir, threads, pure=False)
            futures[f] = len(group_cases)
        for f in distributed.as_completed(list(futures)):
            state.records.update(f.result())  # a task's exception surfaces here, as in-process
            state.bar.update(futures[f])
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
