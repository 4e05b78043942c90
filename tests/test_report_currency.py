"""Reports that say whether they are current: provenance.json records the bytes of every file a report used,
and `lfbench reports` names the reports whose files changed since (no rendering)."""

from __future__ import annotations

import importlib
import json
import shutil
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import pytest

from lfbench.cli import main
from lfbench.evaluate import provenance
from lfbench.evaluate.results import write_csv
from lfbench.evaluate.runfolder import REPOSITORY
from lfbench.report.currency import currency, report_folders, survey

PKG = "provfake_pkg"
HAS_GIT = shutil.which("git") is not None


@pytest.fixture
def fake(tmp_path, monkeypatch):
    """A repository root holding a package of which `method_a` imports `helper` and `lfbench`, and `unused` nothing."""
    repo = tmp_path / "repo"
    pkg = repo / PKG
    pkg.mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "helper.py").write_text("SCALE = 2\n")
    (pkg / "method_a.py").write_text(f"from {PKG}.helper import SCALE\nfrom lfbench.core import rules\n\n"
                                     "def run(x):\n    return SCALE * x\n")
    (pkg / "unused.py").write_text("VALUE = 1\n")
    (pkg / "plugin.py").write_text(f"import pathlib\npathlib.Path({str(tmp_path / 'ran')!r}).write_text('x')\nX = 1\n")
    (pkg / "user.py").write_text(f"from {PKG}.plugin import X\n")
    monkeypatch.setattr(sys, "path", [*sys.path, str(repo)])
    importlib.invalidate_caches()
    yield repo
    for name in [m for m in sys.modules if m.split(".")[0] == PKG]:
        del sys.modules[name]


def _record(repo, folder, **kw):
    folder.mkdir(parents=True, exist_ok=True)
    return provenance.record(folder, "demo", "lfbench run demo",
                             provenance.collect(modules=[f"{PKG}.method_a"], root=repo), **kw)


def _flip_last_byte(path: Path) -> None:
    data = bytearray(path.read_bytes())
    data[-1] ^= 1
    path.write_bytes(bytes(data))


def test_a_fresh_record_is_current_and_lists_the_import_closure_only(fake, tmp_path):
    path = _record(fake, tmp_path / "out")
    doc = json.loads(path.read_text())
    assert doc["format"] == provenance.FORMAT and doc["report"] == "demo"
    (step,) = doc["steps"]
    assert step["step"] == "run" and step["command"] == "lfbench run demo" and step["time"].endswith("Z")
    files = step["files"]
    assert {f"{PKG}/__init__.py", f"{PKG}/method_a.py", f"{PKG}/helper.py"} <= set(files)
    assert f"{PKG}/unused.py" not in files
    assert files[f"{PKG}/helper.py"] == provenance.file_hash(fake / PKG / "helper.py")
    assert "lfbench.core.rules" in step["outside_repository"]  # lfbench lies outside this root: named, not listed
    assert not any(f.startswith("lfbench/") or f.startswith("/") for f in files)
    assert provenance.status(tmp_path / "out", root=fake) == (True, [], [])


def test_collecting_runs_no_module_it_reads(fake, tmp_path):
    src = provenance.collect(modules=[f"{PKG}.user"], root=fake)  # user.py names plugin.X: plugin is read, not run
    assert {f"{PKG}/user.py", f"{PKG}/plugin.py"} <= set(src.files)
    assert not (tmp_path / "ran").exists() and f"{PKG}.plugin" not in sys.modules


def test_one_changed_byte_of_a_used_file_makes_it_stale_and_names_it(fake, tmp_path):
    _record(fake, tmp_path / "out")
    helper = fake / PKG / "helper.py"
    before = helper.read_bytes()
    _flip_last_byte(helper)
    assert provenance.status(tmp_path / "out", root=fake) == (False, [f"{PKG}/helper.py"], [])
    helper.write_bytes(before)
    assert provenance.status(tmp_path / "out", root=fake).current


def test_a_file_it_did_not_use_changes_nothing(fake, tmp_path):
    _record(fake, tmp_path / "out")
    _flip_last_byte(fake / PKG / "unused.py")
    (fake / PKG / "new_module.py").write_text("X = 1\n")
    assert provenance.status(tmp_path / "out", root=fake) == (True, [], [])


def test_a_missing_file_is_reported_apart_from_the_changed(fake, tmp_path):
    _record(fake, tmp_path / "out")
    (fake / PKG / "helper.py").unlink()
    _flip_last_byte(fake / PKG / "method_a.py")
    st = provenance.status(tmp_path / "out", root=fake)
    assert not st.current and st.changed == [f"{PKG}/method_a.py"] and st.missing == [f"{PKG}/helper.py"]


def _copy_listed(folder: Path, to: Path) -> None:
    """The files `folder`'s provenance lists, copied from the checkout into the root `to`."""
    for step in provenance.read(folder)["steps"]:
        for rel in step["files"]:
            (to / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(REPOSITORY / rel, to / rel)


def test_a_real_method_file_it_used_makes_it_stale_one_it_did_not_use_does_not(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    provenance.record(out, "r", "lfbench run r", provenance.collect(methods=["sas"]))
    files = provenance.read(out)["steps"][0]["files"]
    assert "methods/sas.py" in files and "lfbench/refocusing/request.py" in files
    assert not any(f.startswith("methods/fdl/") for f in files)
    copy = tmp_path / "checkout"
    _copy_listed(out, copy)
    shutil.copytree(REPOSITORY / "methods" / "fdl", copy / "methods" / "fdl")
    assert provenance.status(out, root=copy).current
    _flip_last_byte(copy / "methods" / "fdl" / "solve.py")
    assert provenance.status(out, root=copy).current
    _flip_last_byte(copy / "methods" / "sas.py")
    assert provenance.status(out, root=copy) == (False, ["methods/sas.py"], [])


def test_a_method_family_counts_every_module_of_its_package(tmp_path):
    src = provenance.collect(methods=["fdl_tuned"])
    package = {p.relative_to(REPOSITORY).as_posix() for p in (REPOSITORY / "methods" / "fdl").glob("*.py")}
    assert package and package <= set(src.files)
    assert "methods/sas.py" not in src.files


def test_a_suite_brings_its_file_scenes_reference_method_and_estimator():
    from lfbench.evaluate.suite import load_suite

    ci = load_suite("ci")
    methods, modules, extra = provenance.suite_inputs(ci, ["fdl"])
    assert methods == ["fdl", "sas"]  # the dense-SAS reference runs sas
    assert "lfbench.evaluate.runner" in modules and any(m.startswith("lfbench.estimate.estimators") for m in modules)
    rel = {Path(p).resolve().relative_to(REPOSITORY).as_posix() for p in extra}
    assert {"lfbench/evaluate/suites/ci.toml", "scenes/planes.xml", "scenes/planes.toml", "scenes/fence.xml"} <= rel
    paper = provenance.suite_inputs(load_suite("paper"), [])[2]
    assert REPOSITORY / "scenes" / "families" / "layers.toml" in [Path(p).resolve() for p in paper]
    bare = SimpleNamespace(references=("thin_lens",), disparity=("gt",), path=None, groups=(), estimator=None)
    assert provenance.suite_inputs(bare, ["fdl"])[:2] == (["fdl"], list(provenance.RUN_MODULES))


def test_steps_replace_their_own_name_only_and_a_run_step_is_inherited(fake, tmp_path):
    run_dir, stats_dir = tmp_path / "run", tmp_path / "stats"
    _record(fake, run_dir)
    provenance.record(run_dir, None, "lfbench report x", provenance.collect(extra_files=[fake / PKG / "unused.py"],
                                                                            root=fake))
    provenance.record(run_dir, "again", "lfbench run demo", provenance.collect(modules=[f"{PKG}.helper"], root=fake))
    doc = provenance.read(run_dir)
    assert [s["step"] for s in doc["steps"]] == ["report", "run"] and doc["report"] == "again"
    assert f"{PKG}/method_a.py" not in doc["steps"][1]["files"]  # the new run step replaced the old
    stats_dir.mkdir()
    provenance.record(stats_dir, "stats", "lfbench stats x", provenance.collect(root=fake), inputs_from=run_dir)
    steps = provenance.read(stats_dir)["steps"]
    assert [s["step"] for s in steps] == ["run", "stats"] and steps[0]["via"]  # the report step is not an input
    _flip_last_byte(fake / PKG / "helper.py")
    assert provenance.status(stats_dir, root=fake).changed == [f"{PKG}/helper.py"]


def test_a_provenance_json_that_is_not_lfbench_s_is_never_replaced(fake, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "provenance.json").write_text('{"mine": true}\n')
    with pytest.warns(RuntimeWarning, match="not lfbench's provenance"):
        assert _record(fake, out) is None
    assert (out / "provenance.json").read_text() == '{"mine": true}\n'
    assert sorted(p.name for p in out.iterdir()) == ["provenance.json"]


def test_a_file_edited_while_the_command_ran_is_recorded_as_stale(fake, tmp_path):
    sources = provenance.collect(modules=[f"{PKG}.method_a"], root=fake)
    _flip_last_byte(fake / PKG / "helper.py")
    (tmp_path / "out").mkdir()
    with pytest.warns(RuntimeWarning, match="changed while"):
        provenance.record(tmp_path / "out", "demo", "lfbench run demo", sources)
    assert provenance.status(tmp_path / "out", root=fake).changed == [f"{PKG}/helper.py"]


@pytest.mark.parametrize("files", [{"../outside.py": "0"}, {"/etc/passwd": "0"}])
def test_a_recorded_path_outside_the_repository_is_refused(tmp_path, files):
    doc = {"format": provenance.FORMAT, "report": "x", "steps": [{"step": "run", "files": files}]}
    (tmp_path / "provenance.json").write_text(json.dumps(doc))
    with pytest.raises(ValueError, match="not a path inside the repository"):
        provenance.status(tmp_path, root=tmp_path)


# ------------------------------------------------------------------------------------------ lfbench reports
def _git(repo: Path, *args: str) -> str:
    return subprocess.run(["git", "-C", str(repo), *args], check=True, capture_output=True, text=True).stdout.strip()


@pytest.fixture
def checkout(tmp_path):
    """A fake checkout: lfbench/__init__.py (what marks a repository root), two method files, a reports folder."""
    repo = tmp_path / "checkout"
    for rel, text in {"lfbench/__init__.py": "", "methods/m1.py": "A = 1\n", "methods/m2.py": "B = 2\n",
                      "scenes/s.toml": "[lightfield]\n"}.items():
        (repo / rel).parent.mkdir(parents=True, exist_ok=True)
        (repo / rel).write_text(text)
    (repo / "reports").mkdir()
    return repo


def _report(repo: Path, name: str, used: list[str]) -> Path:
    folder = repo / "reports" / name
    folder.mkdir(parents=True)
    (folder / "results.csv").write_text("a\n1\n")
    provenance.record(folder, name, f"lfbench run {name}", provenance.collect(extra_files=[repo / u for u in used],
                                                                              root=repo))
    return folder


def test_reports_prints_every_recorded_report_current_and_exits_0(checkout, capsys):
    _report(checkout, "one", ["methods/m1.py"])
    _report(checkout, "two", ["methods/m2.py", "scenes/s.toml"])
    (checkout / "reports" / "one" / "cases").mkdir()
    (checkout / "reports" / "one" / "cases" / "x.csv").write_text("a\n")  # a run's cache is not a report
    assert main(["reports", "--root", str(checkout / "reports")]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 3 and lines[-1] == "2 reports: 2 current, 0 stale, 0 unknown"
    for line, name in zip(lines, ("one", "two")):
        assert line.split()[0].endswith(f"reports/{name}") and " current (made at " in line


def test_reports_flags_the_one_whose_method_file_changed_and_exits_1(checkout, capsys):
    _report(checkout, "one", ["methods/m1.py"])
    _report(checkout, "two", ["methods/m2.py"])
    _flip_last_byte(checkout / "methods" / "m1.py")
    assert main(["reports", "--root", str(checkout / "reports"), "--verbose"]) == 1
    out = capsys.readouterr().out
    one = next(ln for ln in out.splitlines() if ln.split()[0].endswith("reports/one"))
    two = next(ln for ln in out.splitlines() if ln.split()[0].endswith("reports/two"))
    assert "stale (1 file changed: methods/m1.py;" in one and " current " in two
    assert "changed: methods/m1.py" in out and "step run: lfbench run one" in out
    assert out.splitlines()[-1] == "2 reports: 1 current, 1 stale, 0 unknown"


@pytest.mark.parametrize("make, expect", [(None, "no such folder"), ("file", "is not a folder"),
                                          ("empty", "no report folder below it")])
def test_a_bad_root_is_one_line_and_exit_2(tmp_path, capsys, make, expect):
    root = tmp_path / "r"
    if make == "file":
        root.write_text("x")
    elif make == "empty":
        (root / "sub").mkdir(parents=True)
        (root / "sub" / "notes.txt").write_text("x")
    assert main(["reports", "--root", str(root)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"--root {root}" in err and expect in err


def test_a_folder_without_provenance_is_unknown_and_says_so_without_git(checkout, capsys):
    old = checkout / "reports" / "old"
    old.mkdir()
    (old / "run.json").write_text(json.dumps({"suite": "old", "commit": "abc123def456+dirty"}))
    c = currency(old, repo=checkout)
    assert c.state == "unknown" and c.commits == ("abc123def456+dirty",)
    assert "no provenance.json: made at commit abc123def456+dirty per run.json" in c.summary()
    assert main(["reports", "--root", str(checkout / "reports")]) == 1
    assert "unknown (no provenance.json" in capsys.readouterr().out


@pytest.mark.skipif(not HAS_GIT, reason="git is not installed")
def test_a_folder_without_provenance_falls_back_to_run_json_s_commit_and_git(checkout):
    _git(checkout, "init", "-q")
    _git(checkout, "-c", "user.name=t", "-c", "user.email=t@t", "commit", "-q", "--allow-empty", "-m", "root")
    _git(checkout, "add", "-A")
    _git(checkout, "-c", "user.name=t", "-c", "user.email=t@t", "commit", "-q", "-m", "code")
    made = _git(checkout, "rev-parse", "--short=12", "HEAD")
    old = checkout / "reports" / "old"
    old.mkdir()
    (old / "run.json").write_text(json.dumps({"commit": made + "+dirty"}))
    assert currency(old, repo=checkout).changed == ()
    _flip_last_byte(checkout / "methods" / "m2.py")
    (checkout / "methods" / "README.md").write_text("docs\n")
    c = currency(old, repo=checkout)
    assert c.state == "unknown" and c.changed == ("methods/m2.py",)
    assert f"made at commit {made}+dirty per run.json" in c.summary() and "1 file changed since" in c.summary()
    bare = checkout / "reports" / "bare"  # no run.json: the last commit that touched the folder
    bare.mkdir()
    (bare / "bench.csv").write_text("a\n1\n")
    _git(checkout, "add", "reports/bare")
    _git(checkout, "-c", "user.name=t", "-c", "user.email=t@t", "commit", "-q", "-m", "bench")
    c = currency(bare, repo=checkout)
    assert "last committed at" in c.note and c.changed == ("methods/m2.py",)
    (old / "run.json").write_text(json.dumps({"commit": "0123456789ab"}))
    assert "not in this repository's history" in currency(old, repo=checkout).note
    entries = {e.folder.name: e for e in survey(checkout / "reports")}
    assert set(entries) == {"old", "bare"} and entries["bare"].tracked and entries["old"].tracked is False


def test_report_folders_are_those_with_results(tmp_path):
    for rel in ("a/run.json", "b/c/stats.csv", "d/results.csv.gz", "e/notes.md", ".hidden/x.csv", "a/cases/k.csv"):
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text("x")
    assert [p.relative_to(tmp_path).as_posix() for p in report_folders(tmp_path)] == ["a", "b/c", "d"]


# ---------------------------------------------------------------------------------------- the commands' hooks
def _baseline_rows():
    import pandas as pd

    return pd.DataFrame([{"suite": "ci", "preset": "hci", "scene": s, "method": m, "alpha_s": 2, "disparity": "gt",
                          "reference": "thin_lens", "psnr": 30.0, "ssim": 0.95, "seconds": 0.1, "status": "ok"}
                         for s in ("A", "B") for m in ("sas", "fdl")])


def test_check_update_records_the_baseline_s_methods_and_check_code(tmp_path, capsys):
    results, baseline = tmp_path / "run" / "results.csv", tmp_path / "ci" / "baseline.csv"
    results.parent.mkdir()
    write_csv(_baseline_rows(), results)
    assert main(["check", str(results), "--baseline", str(baseline), "--update"]) == 0
    (step,) = provenance.read(baseline.parent)["steps"]
    assert step["step"] == "check" and step["command"].startswith("lfbench check ")
    assert {"methods/sas.py", "methods/fdl/solve.py", "lfbench/evaluate/check.py", "lfbench/cli/check.py"} <= set(
        step["files"])
    provenance.record(results.parent, "ci", "lfbench run ci", provenance.collect(methods=["sas"]), step="run")
    assert main(["check", str(results), "--baseline", str(baseline), "--update"]) == 0
    steps = provenance.read(baseline.parent)["steps"]
    assert [s["step"] for s in steps] == ["run", "check"] and steps[0]["via"] == "run"
    assert "methods/fdl/solve.py" not in steps[1]["files"]  # the run's step says which methods ran
    assert provenance.status(baseline.parent).current
    assert main(["check", str(results), "--baseline", str(baseline)]) == 0  # a plain check records nothing
    assert provenance.read(baseline.parent)["steps"] == steps


def test_run_and_stats_record_their_steps(tmp_path, capsys):
    from lfbench.evaluate.bench import two_plane_lightfield

    folder = two_plane_lightfield(5, 32, 1, seed=3).save(tmp_path / "lf")
    suite = tmp_path / "mini.toml"
    suite.write_text('name = "mini"\nmethods = ["sas", "spatio_angular"]\ndisparity = ["gt"]\n'
                     'references = ["dense_sas"]\nrepeats = 1\nwarmup = 0\n[[groups]]\npreset = "hci"\n'
                     f'alpha_s = [2]\nscenes = [{{ lightfield = "{folder}", name = "p" }}]\n')
    out = tmp_path / "out"
    assert main(["run", str(suite), "--out", str(out), "--no-progress"]) == 0
    doc = provenance.read(out)
    assert [s["step"] for s in doc["steps"]] == ["run", "report"] and doc["report"] == "mini"
    run, report = doc["steps"]
    assert run["command"] == f"lfbench run {suite} --out {out} --no-progress"
    assert {"methods/sas.py", "methods/spatio_angular/masks.py", "lfbench/evaluate/runner.py"} <= set(run["files"])
    assert not any(f.startswith(("methods/fdl/", "lfbench/report/")) for f in run["files"])
    assert "mini.toml" in run["outside_repository"]  # the suite file lies outside the checkout
    assert {"lfbench/report/tables.py", "lfbench/cli/run.py"} <= set(report["files"])
    stats = tmp_path / "stats"
    assert main(["stats", str(out / "results.csv"), "--out", str(stats), "--resamples", "99"]) == 0
    steps = provenance.read(stats)["steps"]
    assert [s["step"] for s in steps] == ["run", "stats"] and "lfbench/report/stats.py" in steps[1]["files"]
    capsys.readouterr()
    assert main(["reports", "--root", str(tmp_path)]) == 0
    assert capsys.readouterr().out.splitlines()[-1] == "2 reports: 2 current, 0 stale, 0 unknown"


def test_bench_records_the_methods_it_timed(tmp_path, capsys):
    out = tmp_path / "bench"
    assert main(["bench", "--sizes", "3x3x32", "--methods", "sas", "--repeats", "1", "--no-memory", "--no-estimators",
                 "--no-progress", "--out", str(out)]) == 0
    (step,) = provenance.read(out)["steps"]
    assert step["step"] == "bench"
    assert {"methods/sas.py", "lfbench/evaluate/bench.py", "lfbench/report/bench.py"} <= set(step["files"])
    assert not any(f.startswith("methods/fdl/") for f in step["files"])
    assert provenance.status(out).current


@pytest.mark.skipif(not HAS_GIT, reason="git is not installed")
def test_an_input_git_ignores_is_named_not_listed(checkout):
    _git(checkout, "init", "-q")
    (checkout / ".gitignore").write_text("reports/*/results.csv\n")
    folder = _report(checkout, "big", ["methods/m1.py"])
    provenance.record(folder, None, "lfbench stats x", provenance.collect(
        extra_files=[folder / "results.csv", checkout / "methods" / "m2.py"], root=checkout))
    step = provenance.read(folder)["steps"][-1]
    assert set(step["files"]) == {"methods/m2.py"} and step["outside_repository"] == ["reports/big/results.csv"]
    (folder / "results.csv").unlink()  # a fresh clone has no such file: the report is current all the same
    assert provenance.status(folder).current
