"""The runner on a local 2-worker Dask cluster gives the in-process results (lfbench.evaluate.distributed)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("distributed")

from lfbench.evaluate.results import metric_columns
from lfbench.evaluate.runner import run_suite

from .test_runner import make_lightfields


def _suite(tmp_path):
    from lfbench.evaluate.suite import parse_suite

    folders = make_lightfields(tmp_path)
    return parse_suite({
        "name": "dask", "methods": ["sas", "sibr", "spatio_angular"], "references": ["thin_lens", "dense_sas"],
        "repeats": 1, "warmup": 1,
        "groups": [{"preset": "hci", "alpha_s": [1, 2],
                    "scenes": [{"lightfield": str(folders["twoplane"]), "name": "twoplane"},
                               {"lightfield": str(folders["plane"]), "name": "plane"}]}],
    })


def test_local_cluster_matches_in_process(tmp_path):
    suite = _suite(tmp_path)
    a = run_suite(suite, out=tmp_path / "local", progress=False)
    b = run_suite(suite, out=tmp_path / "dask", progress=False, workers=2)
    assert len(a) == len(b) == 24
    assert (a["case_key"].to_numpy() == b["case_key"].to_numpy()).all()
    assert (a["status"].to_numpy() == b["status"].to_numpy()).all()
    for m in metric_columns(a):
        x, y = a[m].to_numpy(float), b[m].to_numpy(float)
        assert np.array_equal(x, y, equal_nan=True), m
    # resumed on the cluster: nothing is computed again
    c = run_suite(suite, out=tmp_path / "dask", progress=False, workers=2)
    assert (c["seconds"].to_numpy() == b["seconds"].to_numpy()).all()


def test_bad_cluster_arguments_fail_before_work(tmp_path):
    suite = _suite(tmp_path)
    with pytest.raises(ValueError, match="not both"):
        run_suite(suite, out=tmp_path / "x", progress=False, workers=2, scheduler="tcp://127.0.0.1:1")
    with pytest.raises(ValueError, match="workers"):
        run_suite(suite, out=tmp_path / "x", progress=False, workers=0)
    assert not (tmp_path / "x").exists()


def test_a_task_limits_its_threads():
    """scene_task's thread limit reaches OpenCV, Dr.Jit (through lfbench.render.mitsuba) and numpy's BLAS."""
    import cv2
    from threadpoolctl import threadpool_info

    from lfbench.evaluate.distributed import _limit_threads

    before = cv2.getNumThreads()
    try:
        _limit_threads(1)
        assert cv2.getNumThreads() == 1
        assert all(p["num_threads"] == 1 for p in threadpool_info() if p.get("user_api") == "blas")
    finally:
        cv2.setNumThreads(before)
        _limit_threads(max(1, before))
