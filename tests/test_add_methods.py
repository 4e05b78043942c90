"""`lfbench run SUITE --add-methods NAME ...`: more methods under the suite's name, resumable into its run folder."""

from __future__ import annotations

import dataclasses
import json

import pytest

from lfbench.cli import main
from lfbench.evaluate.results import read_results
from lfbench.evaluate.runner import RunOptions, run_suite
from lfbench.evaluate.suite import with_methods

from . import test_runner
from .test_cli_run import write_suite
from .test_runner import plugins, tiny_suite  # noqa: F401  (registers the test methods)


def test_added_methods_resume_a_run_of_the_suite_and_keep_its_name(tmp_path, capsys):
    suite = write_suite(tmp_path)  # methods t_mean, t_centre
    out = tmp_path / "out"
    assert main(["run", str(suite), "--out", str(out), "--no-progress"]) == 0
    base = tmp_path / "baseline.csv"
    assert main(["check", str(out / "results.csv"), "--baseline", str(base), "--update"]) == 0
    before = {p.name: p.stat().st_mtime_ns for p in (out / "cases").glob("*.json")}
    test_runner.CALLS.clear()
    capsys.readouterr()
    assert main(["run", str(suite), "--add-methods", "t_broken", "t_mean", "--out", str(out), "--no-progress"]) == 1
    assert set(test_runner.CALLS) == {"t_broken"}  # only the added method's cases ran; t_mean is the suite's own
    after = {p.name: p.stat().st_mtime_ns for p in (out / "cases").glob("*.json")}
    assert {k: after[k] for k in before} == before and len(after) == len(before) + 4
    df = read_results(out / "results.csv")
    assert set(df["suite"]) == {"tiny"} and set(df["method"]) == {"t_mean", "t_centre", "t_broken"}
    assert json.loads((out / "run.json").read_text())["added_methods"] == ["t_broken", "t_mean"]
    capsys.readouterr()
    assert main(["check", str(out / "results.csv"), "--baseline", str(base)]) == 0
    text = capsys.readouterr().out
    assert "check: OK" in text and "compared 8 rows: 0 regressed, 0 missing" in text and "4 new" in text
    new_lines = [ln for ln in text[text.index("new (not in baseline):"):].splitlines()[1:] if ln.startswith("  ")]
    assert len(new_lines) == 4 and all("t_broken" in ln for ln in new_lines)


def test_an_unknown_added_method_fails_before_any_work(tmp_path, capsys):
    suite = write_suite(tmp_path)
    assert main(["run", str(suite), "--add-methods", "t_meen", "--out", str(tmp_path / "o"), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "--add-methods: unknown method 't_meen'" in err and "did you mean 't_mean'?" in err
    assert "LFBENCH_METHODS_PATH" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()


def test_added_methods_with_only_some_of_the_suites(tmp_path):
    suite = tiny_suite(tmp_path, methods=("t_mean", "t_centre"))
    df = run_suite(suite, out=tmp_path / "o", progress=False, methods=["t_centre"], add_methods=["t_broken"])
    assert set(df["method"]) == {"t_centre", "t_broken"} and set(df["suite"]) == {"tiny"}


def test_with_methods(tmp_path):
    suite = tiny_suite(tmp_path, methods=("t_mean",))
    more = with_methods(suite, ["t_centre", "t_mean", "t_centre"])
    assert more.methods == ("t_mean", "t_centre") and more.name == suite.name and more.groups == suite.groups
    assert with_methods(suite, []) is suite
    every = dataclasses.replace(suite, methods=None)
    assert with_methods(every, ["t_centre"]) is every  # no `methods`: every registered method runs already


@pytest.mark.parametrize("bad", ["t_mean", [""], [3]])
def test_the_option_is_checked(bad):
    with pytest.raises(ValueError, match="--add-methods must be a list of method names"):
        RunOptions(add_methods=bad)
