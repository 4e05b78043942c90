"""The runner end to end on saved light fields built from arrays, with test plugins (no rendering)."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass

import numpy as np
import pytest

import lfbench
from lfbench.evaluate.bench import two_plane_lightfield
from lfbench.refocusing.registry import METHODS, register_method
from lfbench.evaluate.results import COLUMNS, read_results
from lfbench.evaluate.runner import plan, run_suite
from lfbench.evaluate.runfolder import RunFolder
from lfbench.report import build_reports
from lfbench.evaluate.suite import parse_suite

from .conftest import plane_lightfield

CALLS: list[str] = []
INTERRUPT_AFTER = {"n": None}


@dataclass(frozen=True)
class _BlurParams:
    weight: float = 1.0


def _count(name):
    CALLS.append(name)
    if INTERRUPT_AFTER["n"] is not None and len(CALLS) >= INTERRUPT_AFTER["n"]:
        INTERRUPT_AFTER["n"] = None
        raise KeyboardInterrupt


def _t_mean(lf, request, params):
    """Mean of the views inside the aperture, no shift: exact at d_F = 0 for integer-free data."""
    _count("t_mean")
    off = request.offsets
    inside = (off ** 2).sum(-1) <= request.aperture ** 2 + 1e-9
    return lf.views[inside].mean(0)


def _t_centre(lf, request, params):
    """The centre view blended with its disparity-masked blur (needs the centre disparity)."""
    _count("t_centre")
    assert request.disparity is not None and request.disparity.ndim == 2
    return lf.centre * params.weight


def _t_broken(lf, request, params):
    _count("t_broken")
    raise RuntimeError("planted failure")


@pytest.fixture(autouse=True, scope="module")
def plugins():
    METHODS.load_plugins()
    register_method("t_mean", needs="none", summary="test: plain mean")(_t_mean)
    register_method("t_centre", params=_BlurParams, needs="centre", summary="test: centre view")(_t_centre)
    register_method("t_broken", needs="none", summary="test: always fails")(_t_broken)
    yield
    for m in ("t_mean", "t_centre", "t_broken"):
        METHODS.unregister(m)


def thin_lens_of(lf, aperture):
    """The exact refocus at d_F = 0 of an integer-shift light field: the mean over the aperture disk."""
    off = lf.view_offsets()
    inside = (off ** 2).sum(-1) <= aperture ** 2 + 1e-9
    return lf.views[inside].mean(0)


def make_lightfields(tmp_path):
    """Two saved 5x5 light fields of 40x40: a two-plane scene (d = +-1) and a plane at d = 0."""
    out = {}
    lf = two_plane_lightfield(5, 40, 1, seed=3)
    lf.add_reference(0.0, 2.0, thin_lens_of(lf, 2.0), renderer="test")
    out["twoplane"] = lf.save(tmp_path / "lf_twoplane")
    lf = plane_lightfield(5, 5, 40, 40, d=0.0, seed=4)
    lf.add_reference(0.0, 2.0, lf.centre, renderer="test")
    out["plane"] = lf.save(tmp_path / "lf_plane")
    return out


def tiny_suite(tmp_path, methods=("t_mean", "t_centre"), references=("thin_lens",), **extra):
    folders = make_lightfields(tmp_path)
    doc = {
        "name": "tiny",
        "methods": list(methods),
        "references": list(references),
        "repeats": 1,
        "warmup": 1,
        "groups": [{"preset": "hci", "alpha_s": [1, 2],
                    "scenes": [{"lightfield": str(folders["twoplane"]), "name": "twoplane"},
                               {"lightfield": str(folders["plane"]), "name": "plane"}]}],
        **extra,
    }
    return parse_suite(doc)


def test_results_columns_and_rows(tmp_path):
    suite = tiny_suite(tmp_path)
    CALLS.clear()
    df = run_suite(suite, out=tmp_path / "out", progress=False)
    build_reports(df, tmp_path / "out", run=RunFolder(tmp_path / "out"))
    csv = read_results(tmp_path / "out" / "results.csv")  # the wide view of the long-form file
    assert list(csv.columns[: len(COLUMNS)]) == COLUMNS
    # 2 scenes x 2 methods x 2 alphas x 1 reference; t_centre gets "gt", t_mean "none"
    assert len(csv) == 8
    assert set(csv["disparity"]) == {"gt", "none"}
    assert set(csv[csv["method"] == "t_mean"]["disparity"]) == {"none"}
    assert (csv["status"] == "ok").all()
    assert (csv["seconds"] > 0).all()
    # alpha_s = 1 of t_mean on the full grid is the reference itself
    # (up to float32 rounding: > 100 dB)
    full = csv[(csv["method"] == "t_mean") & (csv["alpha_s"] == 1)]
    assert (full["psnr"] > 100).all()
    # the plane at d = 0: every method returns the centre view = the reference
    assert (csv[csv["scene"] == "plane"]["psnr"] > 100).all()
    # the two-plane scene at alpha_s = 2 is not exact: a finite score (both methods miss the blur)
    tp = csv[(csv["scene"] == "twoplane") & (csv["alpha_s"] == 2)]
    assert np.isfinite(tp["psnr"]).all() and (tp["psnr"] > 10).all()
    # protocol numbers: rho_A = (5 - 1) / 2 = 2 on the full grid, / alpha_s; d_F = midpoint 0
    assert set(zip(csv["alpha_s"], csv["aperture"])) == {(1, 2.0), (2, 1.0)}
    assert (csv["focus"] == 0).all()
    for name in ("tables.md", "tables.tex", "claims.md", "speed_vs_error.png", "visual_twoplane_sheet1_none.png", "visual_twoplane_sheet2_gt.png", "run.json"):
        assert (tmp_path / "out" / name).is_file(), name
    md = (tmp_path / "out" / "tables.md").read_text()
    for label in ("t_mean", "t_centre - GT"):
        assert label in md


def test_resume_recomputes_nothing_done(tmp_path):
    suite = tiny_suite(tmp_path)
    out = tmp_path / "out"
    CALLS.clear()
    INTERRUPT_AFTER["n"] = 7  # 2 calls per case (warm-up + 1 repeat): dies inside the 4th case
    with pytest.raises(KeyboardInterrupt):
        run_suite(suite, out=out, progress=False)
    done = sorted(p for p in (out / "cases").glob("*.json"))
    assert len(done) == 3
    for p in done:  # nothing partial reads as complete
        assert json.loads(p.read_text())["status"] == "ok"
    assert not list((out / "cases").glob(".*partial*"))
    assert not (out / "results.csv").exists()
    CALLS.clear()
    run_suite(suite, out=out, progress=False)
    assert len(CALLS) == 2 * (8 - 3)  # only the 5 missing cases ran
    CALLS.clear()
    df = run_suite(suite, out=out, progress=False)
    assert CALLS == []
    assert len(df) == 8


def test_params_change_the_key_and_failures_are_recorded(tmp_path):
    suite = tiny_suite(tmp_path, methods=("t_centre", "t_broken"), params={"t_centre": {"weight": 0.5}})
    CALLS.clear()
    df = run_suite(suite, out=tmp_path / "out", progress=False)
    broken = df[df["method"] == "t_broken"]
    assert (broken["status"] == "failed").all()
    assert broken["error"].str.contains("planted failure").all()
    assert broken["psnr"].isna().all() and broken["seconds"].isna().all()
    assert json.loads(df[df["method"] == "t_centre"]["params"].iloc[0]) == {"weight": 0.5}
    keys = {c.key for c in plan(suite)}
    other = tiny_suite(tmp_path / "b", methods=("t_centre", "t_broken"), params={"t_centre": {"weight": 0.25}})
    assert not keys & {c.key for c in plan(other) if c.method == "t_centre"}
    # failed cases are not retried by default, but are with retry_failed
    CALLS.clear()
    run_suite(suite, out=tmp_path / "out", progress=False)
    assert CALLS == []
    run_suite(suite, out=tmp_path / "out", progress=False, retry_failed=True)
    assert set(CALLS) == {"t_broken"}


def test_skipped_when_disparity_source_or_reference_is_missing(tmp_path):
    folders = make_lightfields(tmp_path)
    lf = lfbench.load(folders["plane"])
    nodisp = lfbench.LightField(lf.views, references=lf.references)
    nodisp.save(tmp_path / "nodisp")
    # no disparity and no reference: methods needing disparity are skipped; focus needs a range -> failed
    doc = {"name": "t", "methods": ["t_centre"], "references": ["thin_lens"], "repeats": 1, "disparity": ["gt", "nosuch"],
           "groups": [{"preset": "hci", "alpha_s": [1], "scenes": [{"lightfield": str(folders["twoplane"])}]}]}
    df = run_suite(parse_suite(doc), out=tmp_path / "o1", progress=False)
    est = df[df["disparity"] == "nosuch"]
    assert len(est) == 1 and est["status"].iloc[0] == "skipped" and math.isnan(est["psnr"].iloc[0])
    assert "nosuch" in est["error"].iloc[0]
    assert df[df["disparity"] == "gt"]["status"].iloc[0] == "ok"
    # a scene without disparity has no protocol focus (the middle of its range): a setup error before any
    # work, never a cached "failed" case
    doc["groups"][0]["scenes"] = [{"lightfield": str(tmp_path / "nodisp")}]
    with pytest.raises(ValueError, match="no disparity"):
        run_suite(parse_suite(doc), out=tmp_path / "o2", progress=False)
    assert not (tmp_path / "o2").exists()


def test_dense_sas_reference_skipped_or_scored(tmp_path):
    suite = tiny_suite(tmp_path, methods=("t_mean",), references=("dense_sas", "thin_lens"))
    df = run_suite(suite, out=tmp_path / "out", progress=False)
    dense = df[df["reference"] == "dense_sas"]
    if "sas" in METHODS:
        assert (dense["status"] == "ok").all()
        # at d_F = 0 shift-and-sum is the plain mean: t_mean on the full grid equals it
        assert (dense[dense["alpha_s"] == 1]["psnr"] > 100).all()
    else:
        assert (dense["status"] == "skipped").all()


def test_unknown_method_is_an_error(tmp_path):
    suite = tiny_suite(tmp_path, methods=("t_mean",))
    with pytest.raises(ValueError, match="not in suite"):
        run_suite(suite, out=tmp_path / "o", methods=["t_centre"], progress=False)
    bad = tiny_suite(tmp_path / "b", methods=("t_meen",))
    with pytest.raises(KeyError, match="did you mean 't_mean'"):
        run_suite(bad, out=tmp_path / "o", progress=False)
    with pytest.raises(TypeError, match="no parameter"):
        run_suite(tiny_suite(tmp_path / "c", methods=("t_centre",), params={"t_centre": {"wieght": 1}}),
                  out=tmp_path / "o", progress=False)


@pytest.mark.render
def test_rendered_end_to_end(tmp_path):
    """Optional: a 3x3 grid of 24 px rendered by Mitsuba (skips without lfbench.render.grid)."""
    pytest.importorskip("lfbench.render.grid")
    from lfbench.render.scene import builtin_scenes

    if "planes" not in builtin_scenes():
        pytest.skip("no built-in scene 'planes'")
    doc = {"name": "r", "methods": ["t_mean"], "references": ["thin_lens"], "repeats": 1,
           "groups": [{"preset": "hci", "views": 3, "size": 24, "alpha_s": [1, 2], "scenes": ["planes"]}]}
    df = run_suite(parse_suite(doc), out=tmp_path / "out", progress=False, cache_dir=tmp_path / "cache")
    assert (df["status"] == "ok").all(), df[["status", "error"]]
    # rendered with its focal plane at the middle: d_F = 0 and the thin-lens reference exists there
    assert (df["focus"] == 0).all()
    assert df[df["alpha_s"] == 1]["psnr"].iloc[0] > 25


def test_fractional_focus_study_is_written(tmp_path):
    folders = make_lightfields(tmp_path)
    lf = lfbench.load(folders["twoplane"])
    lf.add_reference(0.41, 2.0, thin_lens_of(lf, 2.0), renderer="test (not a real thin-lens image at 0.41)")
    lf.save(tmp_path / "lf_frac")
    doc = {"name": "f", "methods": ["t_mean"], "references": ["thin_lens"], "repeats": 1,
           "groups": [{"preset": "hci", "alpha_s": [2], "scenes": [{"lightfield": str(tmp_path / "lf_frac"), "name": "frac"}]}],
           "fractional_focus": {"group": 0, "scene": "frac", "focus": 0.41}}
    df = run_suite(parse_suite(doc), out=tmp_path / "out", progress=False)
    assert (tmp_path / "out" / "fractional_focus.json").is_file()
    build_reports(df, tmp_path / "out", run=RunFolder(tmp_path / "out"))  # the report renders the .md
    text = (tmp_path / "out" / "fractional_focus.md").read_text()
    assert "| 0.000 |" in text and "| 0.410 |" in text
    if "sas" in METHODS:
        # at d_F = 0 sas is the plain mean = the stored reference; at 0.41 it resamples, so it differs
        rows = [l for l in text.splitlines() if l.startswith("| 0.")]
        p0, p41 = (float(r.split("|")[2]) for r in rows)
        assert p0 > 100 > p41


def test_estimated_disparity_rows_are_computed_cached_and_scored(tmp_path):
    """The `estimated` source runs the suite's estimator on the subsampled light field, caches the map and
    records the estimator's accuracy against the ground truth (HCI measures, full-grid px)."""
    folders = make_lightfields(tmp_path)
    doc = {"name": "e", "methods": ["t_centre"], "references": ["thin_lens"], "repeats": 1,
           "disparity": ["gt", "estimated"], "estimator": "flow",
           "groups": [{"preset": "hci", "alpha_s": [1, 2], "scenes": [{"lightfield": str(folders["twoplane"])}]}]}
    df = run_suite(parse_suite(doc), out=tmp_path / "out", progress=False, cache_dir=tmp_path / "cache")
    est = df[df["disparity"] == "estimated"]
    assert len(est) == 2 and (est["status"] == "ok").all() and (est["estimator"] == "flow").all()
    assert (est["estimate_seconds"] > 0).all() and est["est_badpix_007"].between(0, 1).all()
    assert np.isfinite(est["est_mse100"]).all()
    assert df[df["disparity"] == "gt"]["estimator"].isna().all()
    assert len(list((tmp_path / "cache" / "estimates").glob("flow-*.npz"))) == 2  # one per alpha_s
    written = build_reports(df, tmp_path / "out", run=RunFolder(tmp_path / "out"))
    md = (tmp_path / "out" / "disparity.md").read_text()
    assert "BadPix 0.07" in md and "| hci | lf_twoplane | 2 | flow |" in md
    assert tmp_path / "out" / "disparity.png" in written
