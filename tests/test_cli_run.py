"""`lfbench run / report / check / bench` through the command line (exit codes 0, 1, 2)."""

import pandas as pd
import pytest

from lfbench.cli import main
from lfbench.evaluate.results import read_results, write_csv, write_results

from .test_runner import make_lightfields, plugins  # noqa: F401  (registers the test methods)


def write_suite(tmp_path):
    f = make_lightfields(tmp_path)
    p = tmp_path / "tiny.toml"
    p.write_text(
        'name = "tiny"\nmethods = ["t_mean", "t_centre"]\nreferences = ["thin_lens"]\nrepeats = 1\n'
        '[[groups]]\npreset = "hci"\nalpha_s = [1, 2]\n'
        f'scenes = [{{ lightfield = "{f["twoplane"]}", name = "twoplane" }}, {{ lightfield = "{f["plane"]}", name = "plane" }}]\n')
    return p


def test_run_report_check_update(tmp_path, capsys):
    suite = write_suite(tmp_path)
    out = tmp_path / "out"
    assert main(["run", str(suite), "--out", str(out), "--no-progress"]) == 0
    assert "8 rows (8 ok" in capsys.readouterr().out
    csv = out / "results.csv"
    (out / "tables.md").unlink()
    assert main(["report", str(csv)]) == 0
    assert (out / "tables.md").is_file() and (out / "visual_twoplane_sheet1_none.png").is_file() and (out / "visual_twoplane_sheet2_gt.png").is_file()
    base = tmp_path / "baseline.csv"
    assert main(["check", str(csv), "--baseline", str(base), "--update"]) == 0
    assert main(["check", str(csv), "--baseline", str(base)]) == 0
    assert "check: OK" in capsys.readouterr().out
    long = pd.read_csv(csv)  # long form: one row per case, reference and metric
    assert {"metric", "value", "pixels"} <= set(long.columns)
    long.loc[(long["scene"] == "twoplane") & (long["metric"] == "psnr"), "value"] -= 0.2
    bad = tmp_path / "bad.csv"
    write_csv(long, bad)
    assert main(["check", str(bad), "--baseline", str(base)]) == 1
    text = capsys.readouterr().out
    assert "REGRESSED" in text and "-0.200" in text
    write_results(read_results(csv).iloc[1:], bad)
    assert main(["check", str(bad), "--baseline", str(base)]) == 1
    assert "MISSING" in capsys.readouterr().out


def test_bad_arguments_exit_2(tmp_path, capsys):
    assert main(["run", "no_such_suite"]) == 2
    assert "unknown suite" in capsys.readouterr().err
    assert main(["report", str(tmp_path / "none.csv")]) == 2
    (tmp_path / "x.csv").write_text("a,b\n1,2\n")
    assert main(["check", str(tmp_path / "x.csv"), "--baseline", str(tmp_path / "x.csv")]) == 2
    assert "missing columns" in capsys.readouterr().err
    suite = write_suite(tmp_path)
    assert main(["run", str(suite), "--out", str(tmp_path / "o"), "--repeats", "0"]) == 2
    assert main(["run", str(suite), "--out", str(tmp_path / "o"), "--methods", "nope"]) == 2
    assert main(["bench", "--sizes", "4x4x32"]) == 2
    with pytest.raises(SystemExit):
        main(["check", "a.csv"])  # --baseline is required (argparse: exit 2)


def test_bench_command(tmp_path, capsys):
    assert main(["bench", "--sizes", "3x3x32", "--methods", "t_mean", "--repeats", "3", "--out", str(tmp_path), "--no-progress", "--no-estimators"]) == 0
    assert (tmp_path / "bench.csv").is_file() and "t_mean" in (tmp_path / "bench.md").read_text()


def test_failed_cases_exit_1_and_bad_methods_write_nothing(tmp_path, capsys):
    import lfbench

    @lfbench.register_method("t_boom", needs="none")
    def _boom(lf, request, params):
        raise RuntimeError("planted failure")

    try:
        suite = write_suite(tmp_path)
        suite.write_text(suite.read_text().replace('methods = ["t_mean", "t_centre"]', 'methods = ["t_mean", "t_boom"]'))
        assert main(["run", str(suite), "--out", str(tmp_path / "out"), "--no-progress"]) == 1
        assert "planted failure" in capsys.readouterr().out
    finally:
        lfbench.METHODS.unregister("t_boom")
    assert main(["run", str(suite), "--out", str(tmp_path / "none"), "--methods", "nope"]) == 2
    assert not (tmp_path / "none").exists()


@pytest.mark.parametrize("flag", ["--out", "--cache-dir"])
def test_an_empty_folder_option_is_refused_before_any_work(tmp_path, capsys, monkeypatch, flag):
    monkeypatch.chdir(tmp_path)
    assert main(["run", "ci", flag, ""]) == 2
    err = capsys.readouterr().err
    assert f"{flag} is empty" in err and "\n" not in err.strip()
    assert list(tmp_path.iterdir()) == []  # nothing written, not even reports/ci
