"""`lfbench stats`: paired intervals, Wilcoxon and Holm, the verdict rule, the paper ranking, the command."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from lfbench.cli import main
from lfbench.report import stats
from lfbench.report.claims import PSNR_MARGIN_DB
from lfbench.report.published import PUBLISHED

FAST = stats.StatsOptions(n_resamples=999, tau_resamples=200)


def rows(values: dict, *, metric="psnr", disparity=None, preset="hci", alpha=4, reference="dense_sas", focus=None):
    """Long rows: `values` {method: per-scene values}; `disparity` {method: source}, default gt."""
    out = []
    for m, vals in values.items():
        for i, v in enumerate(vals):
            out.append({"suite": "t", "preset": preset, "scene": f"s{i:02d}", "method": m, "alpha_s": alpha,
                        "disparity": (disparity or {}).get(m, "gt"), "reference": reference, "metric": metric,
                        "value": float(v), "status": "ok", "focus": 0.0 if focus is None else focus[i]})
    return pd.DataFrame(out)


def compare(df, options=FAST):
    return stats.paired_comparisons(stats.scene_means(stats.validate_scores(df, "test")), options)


def pick(table, method, rival, **where):
    sel = (table["method"] == method) & (table["rival"] == rival)
    for k, v in where.items():
        sel &= table[k] == v
    assert sel.sum() == 1, table[sel]
    return table[sel].iloc[0]


def shifted(shift: float, seed: int = 1, n: int = 30, centred: bool = False):
    rng = np.random.default_rng(seed)
    base = 30 + rng.normal(0, 2, n)
    noise = rng.normal(0, 0.5, n)
    if centred:
        noise -= noise.mean()
    return {"A": base + shift + noise, "B": base}


def test_one_db_better_passes_and_its_interval_holds_the_truth():
    r = pick(compare(rows(shifted(1.0))), "A", "B")
    assert r["n"] == 30 and r["ci_method"] == "BCa"
    assert 0 < r["ci_low"] < 1 < r["ci_high"]
    assert r["p_value"] < 1e-4
    assert r["margin"] == pytest.approx(PSNR_MARGIN_DB) and r["verdict"] == "PASS"


def test_equal_methods_are_inconclusive_both_ways():
    table = compare(rows(shifted(0.0, centred=True)))
    for m, rv in (("A", "B"), ("B", "A")):
        r = pick(table, m, rv)
        assert r["ci_low"] < 0 < r["ci_high"] and r["verdict"] == "INCONCLUSIVE"


def test_one_db_worse_fails_and_the_rival_passes():
    table = compare(rows(shifted(-1.0)))
    a, b = pick(table, "A", "B"), pick(table, "B", "A")
    assert a["ci_high"] < 0 and a["verdict"] == "FAIL"
    assert b["verdict"] == "PASS" and b["mean_diff"] == pytest.approx(-a["mean_diff"])
    assert (b["ci_low"], b["ci_high"]) == pytest.approx((-a["ci_high"], -a["ci_low"]))
    assert a["p_value"] == b["p_value"] and a["p_adjusted"] == b["p_adjusted"]


@pytest.mark.parametrize("low, high, expect", [(0.3, 2.0, "PASS"), (-2.0, -0.1, "FAIL"), (0.05, 0.2, "INCONCLUSIVE"),
                                               (-0.1, 0.5, "INCONCLUSIVE"), (-1.0, 0.0, "INCONCLUSIVE"),
                                               (0.21, 0.5, "INCONCLUSIVE"), (math.nan, math.nan, "INCONCLUSIVE")])
def test_the_verdict_rule(low, high, expect):
    assert stats.verdict(low, high, 0.21) == expect


def test_a_negative_margin_is_refused():
    with pytest.raises(ValueError, match="margin must be >= 0"):
        stats.verdict(0.0, 1.0, -0.1)


def test_holm_on_a_hand_computed_family():
    # sorted 0.005, 0.01, 0.03, 0.04 -> x4, x3, x2, x1 = 0.02, 0.03, 0.06, 0.04 -> monotone 0.02, 0.03, 0.06, 0.06
    assert stats.holm([0.01, 0.04, 0.03, 0.005]) == pytest.approx([0.03, 0.06, 0.06, 0.02])
    out = stats.holm([0.6, math.nan, 0.9])
    assert out[0] == 1.0 and math.isnan(out[1]) and out[2] == 1.0


def test_holm_runs_over_the_family_each_pair_once():
    rng = np.random.default_rng(3)
    base = rng.normal(30, 2, 12)
    df = rows({"A": base + 0.3 + rng.normal(0, 0.5, 12), "B": base + rng.normal(0, 0.5, 12), "C": base})
    table = compare(df)
    one_way = [pick(table, m, r) for m, r in (("B", "A"), ("C", "A"), ("C", "B"))]
    assert [r["p_adjusted"] for r in one_way] == pytest.approx(stats.holm([r["p_value"] for r in one_way]))


def test_lower_is_better_is_signed_so_that_positive_means_better():
    rng = np.random.default_rng(5)
    b = rng.uniform(0.1, 0.2, 20)
    table = compare(rows({"A": b - 0.05 + rng.normal(0, 0.005, 20), "B": b}, metric="flip"))
    r = pick(table, "A", "B")
    assert r["mean_diff"] == pytest.approx(0.05, abs=0.005) and r["ci_low"] > 0
    assert r["verdict"] == "PASS" and r["margin"] == pytest.approx(0.002)


def test_focus_planes_are_averaged_within_each_scene():
    n, planes = 10, 3
    scene = np.repeat(np.arange(n), planes)
    plane = np.tile(np.arange(planes), n)
    b = 30 + scene + 0.0
    a = b + 2 + 0.1 * scene + (plane - 1.0) * 5  # per scene, the planes average to 2 + 0.1 s
    df = rows({"A": a, "B": b}, focus=plane.astype(float))
    df["scene"] = [f"s{s:02d}" for s in scene] * 2
    r = pick(compare(df), "A", "B")
    assert r["n"] == n
    assert r["mean_diff"] == pytest.approx(np.mean(2 + 0.1 * np.arange(n)))
    assert r["ci_high"] - r["ci_low"] < 0.6  # within-scene spread of 10 dB would widen it far more


def test_a_method_without_disparity_is_compared_under_each_disparity():
    vals = {m: np.linspace(30, 31, 5) + k for k, m in enumerate(["sas", "fdl", "sibr", "spatio_angular"])}
    disp = {"sas": "none", "fdl": "none", "sibr": "gt", "spatio_angular": "estimated"}
    table = compare(rows(vals, disparity=disp))
    pairs = {(r.disparity, r.method, r.rival) for r in table.itertuples()}
    assert ("gt", "sibr", "sas") in pairs and ("estimated", "spatio_angular", "sas") in pairs
    assert ("none", "fdl", "sas") in pairs
    assert ("gt", "fdl", "sas") not in pairs and ("estimated", "fdl", "sas") not in pairs
    assert not any({m, r} == {"sibr", "spatio_angular"} for _, m, r in pairs)  # different disparities: not paired


def test_too_few_scenes_give_no_interval_and_all_zero_differences_p_one():
    r = pick(compare(rows({"A": [31.0, 32.0], "B": [30.0, 30.5]})), "A", "B")
    assert r["n"] == 2 and math.isnan(r["ci_low"]) and r["verdict"] == "INCONCLUSIVE" and "3 scenes" in r["note"]
    same = pick(compare(rows({"A": [30.0, 31, 32, 33], "B": [30.0, 31, 32, 33]})), "A", "B")
    assert same["p_value"] == 1.0 and same["ci_low"] == same["ci_high"] == 0.0 and same["verdict"] == "INCONCLUSIVE"


def minimal_csv(tmp_path, df, name="min.csv"):
    path = tmp_path / name
    df[stats.REQUIRED].to_csv(path, index=False)
    return path


def test_a_file_with_only_the_key_columns_metric_value_status_works(tmp_path):
    path = minimal_csv(tmp_path, rows(shifted(1.0, n=8)))
    scores = stats.read_scores(path)
    written = stats.write_stats(scores, tmp_path / "out", FAST)
    table = pd.read_csv(written[0])
    assert list(table.columns[:len(stats.COLUMNS)]) == stats.COLUMNS
    assert set(table["verdict"]) <= {"PASS", "FAIL", "INCONCLUSIVE"}
    assert "positive = method better" in written[1].read_text()


@pytest.mark.parametrize("edit, message", [
    (lambda df: df.drop(columns=["status"]), "lacks the columns ['status']"),
    (lambda df: df.assign(status="failed"), "no row with status ok"),
    (lambda df: df.assign(value=["abc"] + list(df["value"][1:])), "value must be a number, got 'abc'"),
    (lambda df: df[df["method"] == df["method"].iloc[0]], "hold one method"),
])
def test_bad_input_is_one_line_naming_the_file(tmp_path, capsys, edit, message):
    path = tmp_path / "bad.csv"
    edit(rows(shifted(1.0, n=5))).to_csv(path, index=False)
    out = tmp_path / "never"
    assert main(["stats", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and str(path) in err and message in err
    assert not out.exists()  # refused before any work


def test_kendall_tau_is_one_for_the_published_order_and_minus_one_reversed():
    pub = dict((label, v[4][0]) for label, v in PUBLISHED["hci"]["rows"] if v[4] is not None)
    ours = {"sas": "SAS", "fdl": "FDL", "sibr": "SIBR - GT", "spatio_angular_paper": "Ours - GT",
            "spatio_angular_paper_ms": "Ours w/ MS - GT"}
    disp = {"sas": "none", "fdl": "none"}
    offsets = np.array([0.0, 1.0, -0.5, 0.3])
    for sign, expect in ((1, 1.0), (-1, -1.0)):
        df = rows({m: sign * pub[label] + offsets for m, label in ours.items()}, disparity=disp)
        taus = stats.ranking_table(stats.scene_means(stats.validate_scores(df, "t")), FAST)
        r = taus[(taus["ours"] == "paper") & (taus["disparity"] == "gt")].iloc[0]
        assert r["k"] == 5 and r["n"] == 4
        assert r["tau"] == pytest.approx(expect) and r["tau_low"] == r["tau_high"] == pytest.approx(expect)


def test_the_command_end_to_end_and_its_output_folder_rules(tmp_path, capsys):
    path = minimal_csv(tmp_path, rows(shifted(1.0, n=6)))
    out = tmp_path / "stats"
    assert main(["stats", str(path), "--out", str(out), "--resamples", "999"]) == 0
    assert (out / "stats.csv").is_file() and (out / "stats.md").is_file() and (out / ".lfbench-output").is_file()
    assert "| psnr | gt | B | A |" in (out / "stats.md").read_text()
    assert main(["stats", str(path), "--out", str(out), "--resamples", "999"]) == 0  # lfbench's own: rewritten
    user = tmp_path / "mine"
    user.mkdir()
    (user / "notes.txt").write_text("keep")
    capsys.readouterr()
    assert main(["stats", str(path), "--out", str(user)]) == 2
    err = capsys.readouterr().err
    assert "not written by lfbench" in err and "--force" in err
    assert sorted(p.name for p in user.iterdir()) == ["notes.txt"]
