"""lfbench ablation (lfbench/report/ablation.py): known differences in, signs, verdicts and focus rules out."""

from __future__ import annotations

import re

import numpy as np
import pandas as pd
import pytest

from lfbench.cli import main
from lfbench.report.ablation import ablation_table, focus_rule, read_ablation_scores


def _results(tmp_path, far_loss: float = 2.0):
    """8 scenes x 3 focal planes: `spatio_angular` beats its variant `.soft` by 1 dB at near and middle and loses
    `far_loss` dB at far; `spatio_angular_paper` vs `sas` (no disparity: it joins the gt family) +0.5 dB."""
    rng = np.random.default_rng(1)
    rows = []
    for s in range(8):
        base = 30 + rng.normal(0, 2)
        for rule, focus in (("near", 2.0), ("middle", 0.0), ("far", -2.0)):
            wobble = rng.normal(0, 0.01, 4)
            values = {"spatio_angular": base + wobble[0],
                      "spatio_angular.soft": base + wobble[1] - (-far_loss if rule == "far" else 1.0),
                      "spatio_angular_paper": base + wobble[2], "sas": base + wobble[3] - 0.5}
            for m, v in values.items():
                rows.append({"suite": "t", "preset": "hci", "scene": f"s:{s}", "method": m, "alpha_s": 2,
                             "disparity": "none" if m == "sas" else "gt", "reference": "thin_lens",
                             "focus": 2 * focus, "focus_full": focus, "d_min": -2.0, "d_max": 2.0,
                             "metric": "psnr", "value": v, "status": "ok"})
    path = tmp_path / "results.csv"
    pd.DataFrame(rows).to_csv(path, index=False)
    return path


def test_known_differences_give_their_signs_and_verdicts(tmp_path):
    scores = read_ablation_scores(_results(tmp_path))
    table = ablation_table(scores).set_index(["component", "focus"])
    soft = "spatio_angular with soft"
    assert table.loc[(soft, "near"), "mean_diff"] == pytest.approx(1.0, abs=0.02)
    assert table.loc[(soft, "near"), "verdict"] == "helps"
    assert table.loc[(soft, "far"), "mean_diff"] == pytest.approx(-2.0, abs=0.02)
    assert table.loc[(soft, "far"), "verdict"] == "hurts"
    assert table.loc[(soft, "all"), "mean_diff"] == pytest.approx(0.0, abs=0.02)  # (1 + 1 - 2) / 3 planes
    assert table.loc[(soft, "all"), "verdict"] == "inconclusive"
    sas = table.loc[("the printed filter over SAS", "all")]
    assert sas["mean_diff"] == pytest.approx(0.5, abs=0.02) and sas["disparity"] == "gt" and sas["n"] == 8


def test_focus_rules_follow_the_range():
    df = pd.DataFrame({"focus_full": [2.0, -2.0, 0.3], "d_min": [-2.0, -2.0, -2.0], "d_max": [2.0, 2.0, 2.0]})
    assert list(focus_rule(df)) == ["near", "far", "middle"]


def test_the_command_writes_both_files_and_refuses_a_file_without_pairs(tmp_path, capsys):
    path = _results(tmp_path)
    assert main(["ablation", str(path), "--out", str(tmp_path / "out"), "--resamples", "199"]) == 0
    md = (tmp_path / "out" / "ablation.md").read_text()
    assert (tmp_path / "out" / "ablation.csv").is_file() and re.search(r"\| _-(1\.99|2\.0\d) \[", md), md
    one = pd.read_csv(path)
    one = one[one["method"].isin(["spatio_angular", "sas"])]
    one.to_csv(tmp_path / "one.csv", index=False)
    assert main(["ablation", str(tmp_path / "one.csv"), "--out", str(tmp_path / "o2")]) == 2
    assert "no component to measure" in capsys.readouterr().err


def test_a_group_of_one_focus_rule_gets_one_column_per_alpha(tmp_path):
    from lfbench.report.ablation import render_ablation

    scores = read_ablation_scores(_results(tmp_path))
    far = scores[scores["rule"] == "far"]
    md = render_ablation(ablation_table(far))
    header = next(ln for ln in md.splitlines() if ln.startswith("| component"))
    assert header.count("alpha_s 2") == 1 and "far" in header and "all" not in header
