"""Input that could make `lfbench check` pass a regression, or `--update` shrink a baseline, is refused."""

from __future__ import annotations

import math

import pandas as pd
import pytest

from lfbench.cli import main
from lfbench.evaluate.check import check_files, compare
from lfbench.evaluate.results import write_csv
from tests.test_check import baseline


@pytest.fixture
def files(tmp_path):
    """(results.csv, baseline.csv) where the results regress one row by 1 dB."""
    b, r = tmp_path / "baseline.csv", tmp_path / "results.csv"
    write_csv(baseline(), b)
    cur = baseline()
    cur.loc[3, "psnr"] -= 1.0
    write_csv(cur, r)
    return r, b


@pytest.mark.parametrize("flag", ["psnr_tol", "ssim_tol"])
@pytest.mark.parametrize("value", [math.nan, math.inf, -0.1, "x", None, True])
def test_tolerances_must_be_finite_and_not_negative(files, flag, value):
    r, b = files
    name = "--" + flag.replace("_", "-")
    with pytest.raises(ValueError, match=name):
        compare(baseline(), baseline(), **{flag: value})
    with pytest.raises(ValueError, match=name):
        check_files(r, b, **{flag: value})


@pytest.mark.parametrize("value", ["nan", "inf"])
def test_cli_nan_tolerance_does_not_pass_a_regression(files, capsys, value):
    """With a NaN tolerance every `drop < -tol` is False: the 1 dB drop would pass."""
    r, b = files
    assert main(["check", str(r), "--baseline", str(b)]) == 1
    capsys.readouterr()
    assert main(["check", str(r), "--baseline", str(b), "--psnr-tol", value]) == 2
    err = capsys.readouterr().err.strip()
    assert "--psnr-tol" in err and "\n" not in err


def test_zero_tolerance_is_allowed():
    assert compare(baseline(), baseline(), psnr_tol=0, ssim_tol=0.0).ok


@pytest.mark.parametrize("order", ["regressed first", "good first"])
def test_duplicate_result_rows_are_an_error(tmp_path, files, order):
    r, b = files
    good, bad = baseline(), baseline()
    bad.loc[3, "psnr"] -= 1.0
    rows = [bad.iloc[[3]], good] if order == "regressed first" else [good, bad.iloc[[3]]]
    write_csv(pd.concat(rows, ignore_index=True), r)
    with pytest.raises(ValueError) as info:
        check_files(r, b)
    msg = str(info.value)
    assert f"results {r}" in msg and "two rows" in msg
    assert "scene=A method=fdl alpha_s=4" in msg  # the key of row 3
    with pytest.raises(ValueError, match="results has two rows"):
        compare(pd.concat(rows), baseline())


def test_duplicate_baseline_rows_are_an_error(files):
    r, b = files
    write_csv(pd.concat([baseline(), baseline().iloc[[0]]]), b)
    with pytest.raises(ValueError, match=f"baseline {b} has two rows for suite=ci preset=hci scene=A method=sas"):
        check_files(r, b)


def test_non_integer_alpha_s_is_an_error():
    cur = baseline()
    cur["alpha_s"] = cur["alpha_s"].astype(float)
    cur.loc[0, "alpha_s"] = 2.5  # would read as 2 and stand in for the alpha 2 row
    with pytest.raises(ValueError, match="alpha_s must be an integer, got 2.5"):
        compare(cur, baseline())


def test_a_failed_case_from_the_csv_is_a_regression(files):
    r, b = files
    cur = baseline()
    cur.loc[5, ["psnr", "ssim"]] = math.nan
    cur.loc[5, "status"] = "failed"
    cur.loc[5, "error"] = "MemoryError"
    write_csv(cur, r)
    res, msg = check_files(r, b)
    assert not res.ok and len(res.regressions) == 1
    assert "no score now (failed MemoryError)" in res.regressions[0] and "check: FAILED" in msg


def test_update_refuses_an_empty_results_file(files):
    r, b = files
    before = b.read_bytes()
    write_csv(baseline().iloc[0:0], r)
    with pytest.raises(ValueError, match=f"results {r} has no rows; refusing to replace baseline {b}"):
        check_files(r, b, update=True)
    assert b.read_bytes() == before


def test_update_refuses_a_partial_results_file(files):
    r, b = files
    before = b.read_bytes()
    write_csv(baseline().drop(index=[1, 6]), r)
    with pytest.raises(ValueError) as info:
        check_files(r, b, update=True)
    msg = str(info.value)
    assert "lack 2 of the baseline's 8 rows" in msg and "\n" not in msg
    assert "scene=A method=sas alpha_s=4" in msg and "scene=B method=fdl alpha_s=2" in msg
    assert b.read_bytes() == before


def test_update_refuses_duplicates(files):
    r, b = files
    write_csv(pd.concat([baseline(), baseline().iloc[[2]]]), r)
    with pytest.raises(ValueError, match="two rows"):
        check_files(r, b, update=True)


def test_update_of_a_new_baseline_or_with_more_rows_is_allowed(tmp_path, files):
    r, b = files
    write_csv(baseline().drop(index=[1, 6]), r)
    new = tmp_path / "ci" / "baseline.csv"
    res, msg = check_files(r, new, update=True)  # no baseline yet: any non-empty results start one
    assert res is None and "(6 rows)" in msg and new.is_file()
    more = pd.concat([baseline(), baseline().iloc[[0]].assign(method="new")])
    write_csv(more, r)
    res, msg = check_files(r, b, update=True)
    assert res is None and "(9 rows)" in msg
    assert check_files(r, b)[0].ok
