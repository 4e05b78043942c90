"""No ground truth behind a row that does not say "- GT": a method given an estimate or nothing reads none.

Two levels:

* every registered method, called as the runner calls it for a row without ground truth (the explicit
  estimate, or nothing), gives the same image, bit for bit, on a light field whose ground-truth disparity
  and depth were replaced by wrong values - so no method reads the light field's own disparity (SLFR's
  search range and FDL's layers come from the views: :mod:`lfbench.ops.view_range`);
* the runner gives a method of such a row a light field with no disparity, depth or references at all,
  and records in ``method_range_source`` where the method's own range came from.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import lfbench
from lfbench.core.lightfield import LightField
from lfbench.evaluate.bench import ramp_lightfield
from lfbench.evaluate.cases import method_range_source
from lfbench.evaluate.results import read_results
from lfbench.evaluate.runner import run_suite
from lfbench.refocusing.registry import METHODS, Needs, register_method

from .test_runner import tiny_suite

METHODS.load_plugins()  # the built-in methods, for the parametrisation below


def _poisoned(lf: LightField, seed: int = 7) -> LightField:
    """The same views with a ground truth that is wrong everywhere: uniform noise over [-9, 9] px/view."""
    rng = np.random.default_rng(seed)
    wrong = rng.uniform(-9, 9, lf.disparity.shape).astype(np.float32)
    return LightField(lf.views, disparity=wrong, view_coords=lf.view_coords, meta=dict(lf.meta))


def _quiet(lf, method, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return lfbench.refocus_timed(lf, method, **kw)


@pytest.fixture(scope="module")
def scenes():
    lf = ramp_lightfield(3, 64, 2)  # a slanted plane over [-4, 4] px/view on a 3x3 grid: every method runs
    estimate = np.clip(lf.centre_disparity + 0.3, -4, 4).astype(np.float32)  # what an estimator would pass
    return lf, _poisoned(lf), estimate


def _non_gt_call(spec, estimate):
    """The disparity the runner passes a method in a row without ground truth: the estimate, or nothing."""
    if spec.needs is Needs.NONE:
        return {}
    if spec.needs is Needs.ALL:
        return {"disparity": np.broadcast_to(estimate, (3, 3, *estimate.shape)).copy()}
    return {"disparity": estimate}


@pytest.mark.parametrize("method", sorted(m for m in METHODS.names() if not m.startswith("t_")))
def test_no_method_reads_the_light_fields_own_disparity(scenes, method):
    lf, poisoned, estimate = scenes
    spec = METHODS.get(method)
    kw = dict(focus=0.41, aperture=1.0, **_non_gt_call(spec, estimate))
    clean = _quiet(lf, method, **kw)
    assert np.array_equal(clean.image, _quiet(poisoned, method, **kw).image), \
        f"{method} reads the light field's ground truth in a row without it"
    assert clean.range_source in ("none", "views", "request"), clean.range_source


def test_slfr_range_comes_from_the_views(scenes):
    lf, _, _ = scenes
    r = _quiet(lf.without_truth(), "slfr", focus=0.41, aperture=1.0)
    assert r.range_source == "views" and np.isfinite(r.image).all()
    # the old rule read the ground truth's range: an explicit range says "params"
    assert _quiet(lf, "slfr", focus=0.41, aperture=1.0, disparity_range=(-4.0, 4.0)).range_source == "params"


SEEN: list = []


def _t_peek(lf, request, params):
    """Records what a method receives: whether the light field holds a disparity, a depth, references."""
    SEEN.append((request.disparity is not None, lf.disparity is not None, lf.depth is not None, len(lf.references)))
    if request.disparity is None:
        lfbench.note_range_source("views")
    return lf.centre


@pytest.fixture()
def peek():
    METHODS.load_plugins()
    register_method("t_peek_none", needs="none", summary="test: what a disparity-free row sees")(_t_peek)
    register_method("t_peek_centre", needs="centre", summary="test: what a disparity row sees")(_t_peek)
    yield
    for m in ("t_peek_none", "t_peek_centre"):
        METHODS.unregister(m)


def test_the_runner_hides_the_truth_from_rows_without_it(tmp_path, peek):
    suite = tiny_suite(tmp_path, methods=("t_peek_none", "t_peek_centre"), disparity=["gt", "estimated"])
    SEEN.clear()
    df = run_suite(suite, out=tmp_path / "out", progress=False)
    assert (df["status"] == "ok").all()
    # no method saw a reference; a disparity-free row saw no disparity or depth
    assert all(refs == 0 for *_, refs in SEEN)
    assert (False, False, False, 0) in SEEN  # t_peek_none
    assert any(req and lf_d for req, lf_d, _, _ in SEEN)  # t_peek_centre on gt rows: the truth, labelled
    assert any(req and not lf_d for req, lf_d, _, _ in SEEN)  # ... on estimated rows: the estimate alone
    csv = read_results(tmp_path / "out" / "results.csv")
    by = csv.groupby(["method", "disparity"])["method_range_source"].agg(set).to_dict()
    assert by[("t_peek_none", "none")] == {"views"}
    assert by[("t_peek_centre", "gt")] == {"gt"}
    (est,) = by[("t_peek_centre", "estimated")]
    assert est.startswith("estimated:")
    assert not ((csv["disparity"].isin(["estimated", "none"])) & (csv["method_range_source"] == "gt")).any()


def test_range_source_labels():
    assert method_range_source("request", "gt") == "gt"
    assert method_range_source("request", "estimated", "plane_sweep") == "estimated:plane_sweep"
    assert method_range_source("request", "gt+noise:0.25") == "gt+noise:0.25"
    assert method_range_source("views", "estimated", "flow") == "views"
    assert method_range_source("none", "none") == "none"
    with pytest.raises(ValueError, match="range source"):
        lfbench.note_range_source("gt")
