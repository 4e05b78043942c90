"""Hostile input at the command line and the API: one-line errors with the right exit code, nothing written,
nothing crashed, no score silently corrupted.

Each parametrized case is one bad input of a class a benchmark must survive
(numbers out of bound, files that are not ours, broken plugins, bugs); the
expected exit codes follow ``lfbench/cli/__init__.py``: 2 for bad input or
environment, 1 for a method's failure or an internal error.
"""

from __future__ import annotations

import os
import sys
import tracemalloc

import numpy as np
import pytest

import lfbench
from lfbench.cli import main
from lfbench.refocusing.registry import METHODS, PATH_VARIABLE, register_method
from tests.conftest import plane_lightfield


@pytest.fixture
def lf_dir(tmp_path):
    return plane_lightfield(3, 3, 24, 24, d=0.5).save(tmp_path / "lf")


def _run(argv, capsys):
    """(exit code, stderr) of one command; argparse's own errors exit through SystemExit."""
    try:
        rc = main([str(a) for a in argv])
    except SystemExit as e:
        rc = e.code
    err = capsys.readouterr().err.strip()
    return rc, err


def _one_line(err: str) -> bool:
    return len(err.splitlines()) == 1 and "Traceback" not in err


# ----------------------------------------------------------- 1. numbers out of bound
HUGE = ["1e20", "1e12", "1e4", "-1e8", "1.7e308"]


@pytest.mark.parametrize("focus", HUGE)
@pytest.mark.parametrize("method", ["sas", "spatio_angular", "spatio_angular_ms", "sibr", "fdl"])
def test_huge_focus_is_refused_before_any_work(lf_dir, tmp_path, capsys, method, focus):
    out = tmp_path / "o.png"
    rc, err = _run(["refocus", lf_dir, "--method", method, "--focus", focus, "--aperture", "1", "--out", out], capsys)
    assert rc == 2 and _one_line(err) and "focus" in err, err
    assert not out.exists()


@pytest.mark.parametrize("value", [1e4, 1e8, 1e12, 1e20, -1e6])
def test_huge_disparity_is_refused_before_allocating(value):
    lf = plane_lightfield(3, 3, 24, 24, d=0.5)
    d = np.full((24, 24), value, np.float32)
    tracemalloc.start()
    try:
        with pytest.raises(ValueError, match="circle of confusion"):
            lfbench.refocus(lf, "spatio_angular", focus=0.0, aperture=1.0, disparity=d)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 5 * 2**20  # refused on the numbers, not after allocating


@pytest.mark.parametrize("argv, needle", [
    (["refocus", "{lf}", "--method", "sas", "--focus", "nan", "--aperture", "1", "--out", "{o}"], "focus"),
    (["refocus", "{lf}", "--method", "sas", "--focus", "0", "--aperture", "inf", "--out", "{o}"], "aperture"),
    (["refocus", "{lf}", "--method", "sas", "--focus", "0", "--aperture", "-1", "--out", "{o}"], "aperture"),
    (["refocus", "{lf}", "--method", "sas", "--focus", "0", "--aperture", "1e9", "--out", "{o}"], "aperture"),
    (["refocus", "{lf}", "--method", "sas", "--focus", "a", "--aperture", "1", "--out", "{o}"], "--focus"),
    (["refocus", "{lf}", "--method", "sas", "--focus", "0", "--aperture", "1", "--subsample", "0", "--out", "{o}"], "--subsample"),
    (["refocus", "{lf}", "--method", "sas", "--focus", "0", "--aperture", "1", "--subsample", "99", "--out", "{o}"], "subsample"),
    (["refocus", "{lf}", "--method", "spatio_angular", "--focus", "0", "--aperture", "1", "--param", "bin_px=1e-3", "--out", "{o}"], "bin_px"),
    (["refocus", "{lf}", "--method", "spatio_angular", "--focus", "0", "--aperture", "1", "--param", "supersample=17", "--out", "{o}"], "supersample"),
    (["refocus", "{lf}", "--method", "spatio_angular", "--focus", "0", "--aperture", "1", "--param", "nosuch=1", "--out", "{o}"], "nosuch"),
    (["refocus", "{lf}", "--method", "no_such_method", "--focus", "0", "--aperture", "1", "--out", "{o}"], "no_such_method"),
    (["refocus", "{lf}", "--method", "sas", "--focus", "0", "--aperture", "1", "--out", "{tmp}/o.jpg"], "--out"),
    (["refocus", "{tmp}/nothing", "--method", "sas", "--focus", "0", "--aperture", "1", "--out", "{o}"], "LF_DIR"),
    (["bench", "--sizes", "5x5x100000", "--out", "{tmp}/b"], "--sizes"),
    (["bench", "--sizes", "999x999x64", "--out", "{tmp}/b"], "--sizes"),
    (["bench", "--repeats", "1000000000", "--out", "{tmp}/b"], "--repeats"),
    (["bench", "--focus", "1e30", "--out", "{tmp}/b"], "--focus"),
    (["run", "ci", "--repeats", "0", "--out", "{tmp}/r"], "--repeats"),
    (["run", "ci", "--repeats", "99999999", "--out", "{tmp}/r"], "--repeats"),
    (["check", "{tmp}/x.csv", "--baseline", "{tmp}/y.csv", "--psnr-tol", "nan"], "--psnr-tol"),
    (["check", "{tmp}/x.csv", "--baseline", "{tmp}/y.csv", "--ssim-tol", "inf"], "--ssim-tol"),
    (["run", "no_such_suite"], "suite"),
    (["nosuchcommand"], "invalid choice"),
    (["refocus"], "required"),
])
def test_bad_arguments_are_one_line_exit_2(lf_dir, tmp_path, capsys, argv, needle):
    argv = [a.format(lf=lf_dir, o=tmp_path / "o.png", tmp=tmp_path) for a in argv]
    rc, err = _run(argv, capsys)
    assert rc == 2 and _one_line(err) and needle in err, err
    assert not (tmp_path / "o.png").exists()


def test_argparse_errors_are_one_line_exit_2(capsys):
    with pytest.raises(SystemExit) as e:
        main(["refocus", "x", "--focus", "1"])
    err = capsys.readouterr().err.strip()
    assert e.value.code == 2 and _one_line(err) and "required" in err and "usage:" not in err


# ----------------------------------------------------------- 2. read-only inputs
@pytest.fixture
def vandal():
    METHODS.load_plugins()

    @register_method("t_vandal", needs="centre", summary="test: writes into its input")
    def t_vandal(lf, request, params):
        lf.views[...] = 0.0
        return lf.views[0, 0]

    yield
    METHODS.unregister("t_vandal")


def test_a_method_cannot_write_into_its_inputs(vandal):
    lf = plane_lightfield(3, 3, 16, 16, d=0.5)
    before = lf.views.copy()
    with pytest.raises(ValueError, match="read-only"):
        lfbench.refocus(lf, "t_vandal", focus=0.0, aperture=1.0)
    assert np.array_equal(lf.views, before)
    # and every later method sees the light field unchanged
    assert np.array_equal(lfbench.refocus(lf, "sas", focus=0.0, aperture=1.0),
                          lfbench.refocus(plane_lightfield(3, 3, 16, 16, d=0.5), "sas", focus=0.0, aperture=1.0))


# ----------------------------------------------------------- 3. files that are not ours
@pytest.mark.parametrize("cmd", ["run", "bench", "report"])
def test_writing_commands_refuse_a_users_folder(tmp_path, capsys, cmd):
    mine = tmp_path / "my_thesis"
    mine.mkdir()
    (mine / "results.csv").write_text("precious\n")
    (mine / "tables.md").write_text("precious\n")
    if cmd == "run":
        argv = ["run", "ci", "--out", mine, "--no-progress"]
    elif cmd == "bench":
        argv = ["bench", "--sizes", "3x3x16", "--methods", "sas", "--repeats", "1", "--out", mine, "--no-progress"]
    else:
        argv = ["report", mine / "results.csv"]
    rc, err = _run(argv, capsys)
    assert rc == 2 and _one_line(err) and "not written by lfbench" in err, err
    assert (mine / "results.csv").read_text() == "precious\n" and (mine / "tables.md").read_text() == "precious\n"


@pytest.mark.parametrize("out", ["/", "~"])
def test_root_and_home_are_refused(capsys, out):
    rc, err = _run(["bench", "--sizes", "3x3x16", "--methods", "sas", "--out", os.path.expanduser(out)], capsys)
    assert rc == 2 and _one_line(err), err


def test_force_writes_into_a_users_folder(tmp_path, capsys):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep\n")
    rc, _ = _run(["bench", "--sizes", "3x3x16", "--methods", "sas", "--repeats", "1", "--out", mine, "--no-progress", "--force", "--no-estimators"], capsys)
    assert rc == 0 and (mine / "bench.md").is_file() and (mine / "notes.txt").read_text() == "keep\n"
    # marked now: a second run needs no --force
    rc, _ = _run(["bench", "--sizes", "3x3x16", "--methods", "sas", "--repeats", "1", "--out", mine, "--no-progress", "--no-estimators"], capsys)
    assert rc == 0


def test_suite_names_that_leave_the_folder_are_refused(tmp_path, capsys):
    p = tmp_path / "evil.toml"
    p.write_text('name = "../../escape"\n[[groups]]\npreset = "hci"\nalpha_s = [2]\nscenes = ["planes"]\n')
    rc, err = _run(["run", p, "--no-progress"], capsys)
    assert rc == 2 and _one_line(err) and "escape" in err
    assert not (tmp_path.parent.parent / "escape").exists()


# ----------------------------------------------------------- 5. environment errors are not results
def test_unwritable_cache_dir_stops_before_any_case(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    out = tmp_path / "out"
    rc, err = _run(["run", "ci", "--cache-dir", blocker / "sub", "--out", out, "--no-progress"], capsys)
    assert rc == 2 and _one_line(err) and "cache_dir" in err, err
    assert not list(out.glob("cases/*.json"))


# ----------------------------------------------------------- 8. plugins and bugs
def _plugin_dir(tmp_path, text):
    d = tmp_path / "plugins"
    d.mkdir()
    (d / "evil.py").write_text(text)
    return d


def test_plugin_calling_sys_exit_on_import_is_contained(tmp_path, monkeypatch, capsys):
    d = _plugin_dir(tmp_path, "import sys\nfrom lfbench import register_method\n"
                              "register_method('t_exit_import')(lambda lf, r, p: None)\nsys.exit(3)\n")
    monkeypatch.setenv(PATH_VARIABLE, str(d))
    try:
        with pytest.warns(RuntimeWarning, match="evil.py"):
            METHODS.load_plugins(force=True)
        assert "t_exit_import" not in METHODS  # what it registered before failing is taken back
        assert main(["methods"]) == 0
        assert "evil.py" in capsys.readouterr().out
    finally:
        METHODS.errors.pop(str(d / "evil.py"), None)
        METHODS.unregister("t_exit_import")


def test_method_calling_sys_exit_is_a_one_line_method_failure(lf_dir, tmp_path, capsys):
    METHODS.load_plugins()
    register_method("t_exit", needs="none")(lambda lf, r, p: sys.exit(0))
    try:
        rc, err = _run(["refocus", lf_dir, "--method", "t_exit", "--focus", "0", "--aperture", "1",
                        "--out", tmp_path / "o.npy"], capsys)
        assert rc == 1 and _one_line(err) and "t_exit" in err and "SystemExit" in err, err
    finally:
        METHODS.unregister("t_exit")


def test_a_method_returning_nan_is_a_one_line_method_failure(lf_dir, tmp_path, capsys):
    METHODS.load_plugins()
    register_method("t_nan", needs="none")(lambda lf, r, p: np.full((*lf.image_shape, 3), np.nan, np.float32))
    try:
        rc, err = _run(["refocus", lf_dir, "--method", "t_nan", "--focus", "0", "--aperture", "1",
                        "--out", tmp_path / "o.npy"], capsys)
        assert rc == 1 and _one_line(err) and "NaN" in err, err
        assert not (tmp_path / "o.npy").exists()
    finally:
        METHODS.unregister("t_nan")


@pytest.mark.parametrize("exc", [TypeError("bug"), KeyError("bug"), AttributeError("bug"), EOFError("bug")])
def test_library_bugs_are_internal_errors_exit_1(lf_dir, monkeypatch, capsys, exc):
    import lfbench.core.lightfield as L

    def boom(*a, **k):
        raise exc

    monkeypatch.setattr(L, "load", boom)
    monkeypatch.setattr(lfbench, "load", boom)
    monkeypatch.delenv("LFBENCH_DEBUG", raising=False)
    rc, err = _run(["refocus", lf_dir, "--method", "sas", "--focus", "0", "--aperture", "1", "--out", "/tmp/x.npy"], capsys)
    assert rc == 1 and _one_line(err) and "internal error" in err and type(exc).__name__ in err, err


def test_memory_error_is_one_line(lf_dir, monkeypatch, capsys):
    import lfbench.refocusing.request as R

    def boom(*a, **k):
        raise MemoryError()

    monkeypatch.setattr(R, "make_request", boom)
    rc, err = _run(["refocus", lf_dir, "--method", "sas", "--focus", "0", "--aperture", "1", "--out", "/tmp/x.npy"], capsys)
    assert rc == 2 and _one_line(err) and "out of memory" in err, err


def test_refocus_never_replaces_an_existing_file_without_force(lf_dir, tmp_path, capsys):
    out = tmp_path / "mine.png"
    out.write_bytes(b"my holiday photo")
    rc, err = _run(["refocus", lf_dir, "--method", "sas", "--focus", "0", "--aperture", "1", "--out", out], capsys)
    assert rc == 2 and _one_line(err) and "exists" in err and out.read_bytes() == b"my holiday photo"
    rc, _ = _run(["refocus", lf_dir, "--method", "sas", "--focus", "0", "--aperture", "1", "--out", out, "--force"], capsys)
    assert rc == 0 and out.read_bytes()[:4] == b"\x89PNG"
