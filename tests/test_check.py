"""The quality regression check: planted drops fail, equal numbers pass, --update rewrites."""

import math

import pandas as pd
import pytest

from lfbench.evaluate.check import compare, check_files
from lfbench.evaluate.results import write_csv


def baseline():
    return pd.DataFrame([
        {"suite": "ci", "preset": "hci", "scene": s, "method": m, "alpha_s": a, "disparity": "gt", "reference": "thin_lens",
         "psnr": 30.0 + a, "ssim": 0.95, "seconds": 0.1, "status": "ok"}
        for s in ("A", "B") for m in ("sas", "fdl") for a in (2, 4)])


def test_equal_numbers_pass():
    r = compare(baseline(), baseline())
    assert r.ok and r.compared == 8 and not r.improvements


def test_planted_psnr_drop_fails():
    cur = baseline()
    cur.loc[3, "psnr"] -= 0.2
    r = compare(cur, baseline())
    assert not r.ok and len(r.regressions) == 1
    assert "-0.200" in r.regressions[0] and "method=fdl" in r.regressions[0]
    cur = baseline()
    cur.loc[3, "psnr"] -= 0.09  # inside the tolerance
    assert compare(cur, baseline()).ok


def test_ssim_drop_missing_row_and_lost_score_fail():
    cur = baseline()
    cur.loc[0, "ssim"] -= 0.003
    assert len(compare(cur, baseline()).regressions) == 1
    r = compare(baseline().drop(index=5), baseline())
    assert not r.ok and len(r.missing) == 1 and "scene=B" in r.missing[0]
    cur = baseline()
    cur.loc[1, ["psnr", "ssim"]] = math.nan
    cur.loc[1, "status"] = "failed"
    r = compare(cur, baseline())
    assert not r.ok and "no score now" in r.regressions[0]


def test_improvements_and_new_rows_pass():
    cur = baseline()
    cur.loc[2, "psnr"] += 1.0
    extra = cur.iloc[[0]].assign(method="new")
    r = compare(pd.concat([cur, extra]), baseline())
    assert r.ok and len(r.improvements) == 1 and len(r.new) == 1
    assert "improved" in r.report() and "check: OK" in r.report()


def test_update_rewrites_the_baseline(tmp_path):
    b, c = tmp_path / "baseline.csv", tmp_path / "results.csv"
    write_csv(baseline(), b)
    cur = baseline()
    cur["psnr"] -= 1.0
    write_csv(cur, c)
    res, msg = check_files(c, b)
    assert not res.ok and "FAILED" in msg
    res, msg = check_files(c, b, update=True)
    assert res is None and "updated" in msg
    res, _ = check_files(c, b)
    assert res.ok
    with pytest.raises(FileNotFoundError, match="--update"):
        check_files(c, tmp_path / "none.csv")


def test_a_check_of_nothing_fails(tmp_path, capsys):
    """A baseline with only its header, or one sharing no row with the results, compares nothing: FAILED (exit 1),
    naming the baseline - even against results that regressed by 3 dB everywhere."""
    from lfbench.cli import main

    worse = baseline().assign(psnr=lambda d: d["psnr"] - 3.0)
    results = tmp_path / "results.csv"
    write_csv(worse, results)
    empty = tmp_path / "header_only.csv"
    write_csv(baseline().iloc[:0], empty)
    assert main(["check", str(results), "--baseline", str(empty)]) == 1
    out = capsys.readouterr().out
    assert "compared 0 rows" in out and "nothing compared" in out and str(empty) in out and "check: FAILED" in out
    other = tmp_path / "other.csv"
    write_csv(baseline().assign(scene=lambda d: d["scene"] + "z"), other)
    r = compare(baseline(), pd.read_csv(other))
    assert not r.ok and r.compared == 0 and len(r.missing) == 8
    empty_both = compare(baseline().iloc[:0], baseline().iloc[:0])
    assert not empty_both.ok and "nothing compared" in empty_both.report()
