"""Verdicts that hold (issue #24): the scene sets of the `paper` and `stats` suites, focus in the results key,
the references' noise floors and saturated scores left out of claims."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from lfbench.core.lens import Lens

from lfbench.evaluate.check import compare as check_results
from lfbench.evaluate.results import KEY, read_results, saturated, write_results
from lfbench.evaluate.scene_prep import reference_floor
from lfbench.evaluate.suite import builtin_suites, load_suite
from lfbench.render.families import parse_name
from lfbench.render.scene import LightFieldParams
from lfbench.report.claims import evaluate
from lfbench.report.tables import write_tables


def _families(names):
    return {parse_name(n)[0].name for n in names}


def test_the_paper_suites_two_sets_share_no_scene_and_are_big_enough():
    suite = load_suite("paper")
    sets = {g.preset: [s.name for s in g.scenes] for g in suite.groups}
    assert set(sets) == {"hci", "stanford"}
    assert len(sets["hci"]) >= 11 and len(sets["stanford"]) >= 9
    assert not set(sets["hci"]) & set(sets["stanford"])
    # drawn from the HCI-like (9x9) and the Stanford-like (17x17) families, every kind of scene in each
    assert all(parse_name(n)[0].views == 9 for n in sets["hci"])
    assert all(parse_name(n)[0].views == 17 for n in sets["stanford"])
    assert len(_families(sets["hci"])) == 5 and len(_families(sets["stanford"])) == 5


def test_full_renders_the_papers_sizes():
    sizes = {g.preset: (g.render_preset, g.size) for g in load_suite("paper", full=True).groups}
    assert sizes == {"hci": ("hci", None), "stanford": ("stanford_full", None)}  # 9x9 @ 512, 17x17 @ 1024


def test_the_stats_suite_has_32_scenes_at_three_focal_planes():
    suite = load_suite("stats")
    assert len(suite.scene_names()) >= 32
    assert {g.focus for g in suite.groups} == {"near", "middle", "far"}
    for g in suite.groups:
        assert g.alpha_s == (2, 4) and (g.size or 512) <= 256
        assert [s.name for s in g.scenes] == suite.scene_names()  # every scene at every plane
    assert suite.references == ("thin_lens",) and set(suite.disparity) == {"gt", "estimated"}
    paper = load_suite("paper")
    assert set(suite.methods) == set(paper.methods)
    assert suite.repeats == 1 and suite.warmup == 0


def test_test_suites_share_no_scene_with_the_dev_suite():
    dev = [n for n in builtin_suites() if load_suite(n).split == "dev"]
    assert dev == ["dev"]
    dev_scenes = set(load_suite("dev").scene_names())
    for name in builtin_suites():
        s = load_suite(name)
        if s.split == "test":
            assert not dev_scenes & set(s.scene_names()), name


def test_fixed_disparity_scales_the_baseline_not_the_disparity():
    p = LightFieldParams(size=512, baseline=0.01, fixed_disparity=True)
    q = LightFieldParams(size=512, baseline=0.01)
    for size in (128, 512, 1024):
        # d = b f_px (1/Z - 1/Z_F): f_px grows with the size, so b f_px must stay fixed
        assert p.baseline_at(size) * p.focal_px(size) == pytest.approx(p.baseline * p.focal_px(512))
        assert q.baseline_at(size) == q.baseline
    assert "fixed_disparity" not in q.to_dict()  # the cache keys of the hand-written scenes are unchanged


def _rows(focus_values, psnr=40.0, method="sas"):
    return [{"suite": "s", "preset": "hci", "scene": "a", "method": method, "alpha_s": 2, "disparity": "none",
             "reference": "thin_lens", "focus": f, "psnr": psnr + i, "ssim": 0.9, "seconds": 0.1, "status": "ok"}
            for i, f in enumerate(focus_values)]


def test_focus_is_part_of_the_key(tmp_path):
    """Two focal planes of one case are two rows, through write, read and check."""
    assert "focus" in KEY
    df = pd.DataFrame(_rows([-1.25, 0.0, 1.25]))
    write_results(df, tmp_path / "r.csv")
    back = read_results(tmp_path / "r.csv")
    assert sorted(back["focus"]) == [-1.25, 0.0, 1.25]
    res = check_results(back, back)
    assert res.ok and res.compared == 3
    worse = back.copy()
    worse.loc[worse["focus"] == 1.25, "psnr"] -= 3
    res = check_results(worse, back)
    assert not res.ok and len(res.regressions) == 1 and "focus=1.25" in str(res.regressions[0])


def test_a_file_without_focus_reads_as_one_plane(tmp_path):
    df = pd.DataFrame(_rows([0.0])).drop(columns="focus")
    df.to_csv(tmp_path / "old.csv", index=False)
    back = read_results(tmp_path / "old.csv")
    assert len(back) == 1 and math.isnan(back["focus"].iloc[0])
    assert check_results(back, back).compared == 1


class _Ref:
    def __init__(self, db):
        self.meta = {"noise_psnr": db}


class _LF:
    grid_shape = (9, 9)
    meta = {"noise_psnr_views": 47.0}

    def reference(self, focus, rho, lens=None):
        return _Ref(50.5) if (focus, rho) == (0.0, 4.0) and (lens is None or lens.is_default) else None


class _Setting:
    full_focus, full_aperture, lens = 0.0, 4.0, Lens()


def test_reference_floors():
    lf = _LF()
    assert reference_floor("thin_lens", lf, _Setting()) == 50.5
    # dense SAS averages the independent noise of the 49 views of the 9x9 grid inside the radius-4 disk
    n = sum((i - 4) ** 2 + (j - 4) ** 2 <= 16 for i in range(9) for j in range(9))
    assert n == 49
    assert reference_floor("dense_sas", lf, _Setting()) == pytest.approx(47.0 + 10 * math.log10(49))
    lf.meta = {}
    assert math.isnan(reference_floor("dense_sas", lf, _Setting()))


def _claim_rows(n_scenes, gap, floor, seed=0):
    """SAS and the filter on `n_scenes`: the filter `gap` dB above SAS at alpha_s 2 (noise 0.3 dB)."""
    rng = np.random.default_rng(seed)
    rows = []
    for k in range(n_scenes):
        base = 30.0 + rng.normal(0, 1)
        for m, v in (("sas", base), ("spatio_angular_paper", base + gap + rng.normal(0, 0.3))):
            rows.append({"suite": "s", "preset": "hci", "scene": f"s{k}", "method": m, "alpha_s": 4,
                         "disparity": "none" if m == "sas" else "gt", "reference": "thin_lens", "focus": 0.0,
                         "psnr": v, "ssim": 0.9, "seconds": 0.1, "status": "ok", "floor_db": floor})
    return pd.DataFrame(rows)


def test_saturated_scores_are_left_out_of_claims():
    df = _claim_rows(10, 2.0, floor=60.0)
    sparsest = [c for c in evaluate(df) if c.id == "sparsest" and c.variant == "paper"]
    assert sparsest[0].status == "PASS" and sparsest[0].n == 10
    # the same scores with the references' floor at 33 dB: the filter's (about 32 dB) are within 3 dB of it
    df = _claim_rows(10, 2.0, floor=33.0)
    assert saturated(df).sum() >= 5
    sparsest = [c for c in evaluate(df) if c.id == "sparsest" and c.variant == "paper"]
    assert sparsest[0].n < 10 or sparsest[0].status == "MISSING"


def test_tables_state_the_floor_and_mark_saturated_cells(tmp_path):
    df = _claim_rows(6, 2.0, floor=33.0)
    write_tables(df, tmp_path)
    md = (tmp_path / "tables.md").read_text()
    assert "Noise floor of `thin_lens` (two-seed PSNR, linear RGB): median 33.0 dB" in md
    assert "[sat " in md
    df = _claim_rows(6, 2.0, floor=float("nan"))
    write_tables(df, tmp_path)
    assert "Noise floor of `thin_lens`: not recorded" in (tmp_path / "tables.md").read_text()


def test_a_scene_at_three_planes_is_one_unit_in_tables(tmp_path):
    rows = []
    for k in range(4):
        for f in (-1.0, 0.0, 1.0):
            rows.append({"suite": "s", "preset": "hci", "scene": f"s{k}", "method": "sas", "alpha_s": 2,
                         "disparity": "none", "reference": "thin_lens", "focus": f, "psnr": 30.0 + k + f,
                         "ssim": 0.9, "seconds": 0.1, "status": "ok"})
    write_tables(pd.DataFrame(rows), tmp_path)
    md = (tmp_path / "tables.md").read_text()
    assert "31.50" in md and "(4 scenes)" in md  # mean of the scene means 30..33; n counts scenes


def test_a_baseline_from_before_focus_is_matched_on_the_rest_of_the_key(tmp_path):
    """`lfbench check` and `--update` against a baseline written before focus was in the key."""
    from lfbench.evaluate.check import check_files

    old = pd.DataFrame(_rows([0.0])).drop(columns="focus")
    old.to_csv(tmp_path / "baseline.csv", index=False)
    write_results(pd.DataFrame(_rows([0.0], psnr=40.0)), tmp_path / "new.csv")
    res, _ = check_files(tmp_path / "new.csv", tmp_path / "baseline.csv")
    assert res.ok and res.compared == 1 and not res.new and not res.missing
    write_results(pd.DataFrame(_rows([0.0], psnr=36.0)), tmp_path / "worse.csv")
    res, _ = check_files(tmp_path / "worse.csv", tmp_path / "baseline.csv")
    assert len(res.regressions) == 1
    _, msg = check_files(tmp_path / "new.csv", tmp_path / "baseline.csv", update=True)
    assert "updated" in msg
    assert "focus" in pd.read_csv(tmp_path / "baseline.csv").columns


def test_stats_leaves_saturated_psnr_out_and_says_so(tmp_path):
    from lfbench.report.stats import StatsOptions, read_scores, write_stats

    df = _claim_rows(12, 2.0, floor=33.0, seed=3)
    write_results(df, tmp_path / "r.csv")
    scores = read_scores(tmp_path / "r.csv")
    n_sat = int(saturated(df).sum())
    assert n_sat >= 3 and scores.attrs["saturated"] == n_sat
    assert len(scores[scores["metric"] == "psnr"]) == len(df) - n_sat  # SSIM rows stay
    paths = write_stats(scores, tmp_path / "out", StatsOptions(n_resamples=999))
    md = (tmp_path / "out" / "stats.md").read_text()
    assert f"Left out: {n_sat} PSNR rows within 3 dB" in md
    assert not any(p.name == "paired.png" for p in paths)  # no spatio_angular rows: nothing to pair with
    df["method"] = df["method"].replace("spatio_angular_paper", "spatio_angular")
    write_results(df, tmp_path / "r2.csv")
    paths = write_stats(read_scores(tmp_path / "r2.csv"), tmp_path / "out2", StatsOptions(n_resamples=999))
    assert any(p.name == "paired.png" and p.stat().st_size > 10_000 for p in paths)


def test_tables_print_kendalls_tau_beside_the_published_tables(tmp_path):
    """The paper's own numbers as a run's rows: its ranking agrees with itself, tau = 1 under its table."""
    from tests.test_claims import published_rows

    df = pd.concat([published_rows(scene=f"s{k}") for k in range(3)], ignore_index=True)
    write_tables(df, tmp_path)
    md = (tmp_path / "tables.md").read_text()
    line = next(x for x in md.splitlines() if x.startswith("Kendall's tau of this run's PSNR ranking"))
    assert "dense_sas gt alpha_s=2 ours=paper: 1.00" in line


def test_a_first_run_slowed_by_compilation_is_not_the_timing(monkeypatch):
    """A case whose first run is slow only because numba compiled kernels in it is timed like a fast one
    (warm-up, then the median of the repeats); a genuinely slow first run stays the only timed one."""
    from lfbench.evaluate import cases
    from lfbench.ops import jit
    from lfbench.refocusing.request import Result

    if jit.numba is None:
        pytest.skip("numba is not installed")
    calls = []

    def fake_run(spec, lf, request, params):
        first = not calls
        calls.append(1)
        if first and spec == "compiles":  # a kernel never compiled before, compiled inside the first call
            jit.numba.njit(lambda x: x * 2.0)(1.0)
        return Result(np.zeros(1), 2.0 if first or spec == "slow" else 0.01, 0.0, 0.0)

    monkeypatch.setattr(cases, "run_method", fake_run)
    timing = cases.Timing(repeats=3, warmup=1, slow_seconds=1.0)
    _, times, _ = cases._timed_runs("compiles", None, None, None, timing)
    assert [t[0] for t in times] == [0.01, 0.01, 0.01]
    calls.clear()
    _, times, _ = cases._timed_runs("slow", None, None, None, timing)
    assert [t[0] for t in times] == [2.0]
    with jit.compilations() as c:
        pass
    assert c.count == 0
