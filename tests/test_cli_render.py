"""`lfbench scenes`, `lfbench render`, `lfbench doctor`: output, and one-line errors with exit 2."""

from __future__ import annotations

import subprocess
import sys

import pytest

import lfbench
from lfbench.cli import main
from tests.test_scenes import write_scene


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_scenes_lists_builtins(capsys):
    code, out, _ = run(capsys, "scenes")
    assert code == 0
    for name in ("planes", "fence", "spheres", "slanted", "wide"):
        assert name in out
    assert "Thin occluders" in out


def test_doctor(capsys):
    code, out, _ = run(capsys, "doctor")
    assert code == 0
    for key in ("variant", "llvm", "mitsuba", "drjit", "threads", lfbench.__version__):
        assert key in out


@pytest.mark.parametrize(
    "args, needle",
    [
        (["no_such_scene"], "unknown scene"),
        (["planes", "--views", "1"], "--views"),
        (["planes", "--views", "x"], "--views"),
        (["planes", "--size", "0"], "--size"),
        (["planes", "--size", "-3"], "--size"),
        (["planes", "--focus", "far"], "--focus"),
        (["planes", "--focus", "-2"], "--focus"),
        (["planes", "--preset", "imax"], "--preset"),
        (["planes", "--preset", "hci", "--full"], "--full"),
        (["planes", "--ref", "0"], "--ref"),
        (["planes", "--out", "/proc/lfbench-out"], "--out"),
    ],
)
def test_bad_arguments_one_line_exit_2(capsys, tmp_path, args, needle):
    code, out, err = run(capsys, "render", *args, "--cache", str(tmp_path))
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("lfbench render: error:") and needle in lines[0], err
    assert "Traceback" not in err


def test_malformed_and_missing_xml(capsys, tmp_path):
    bad = tmp_path / "bad.xml"
    bad.write_text("<scene version='3.0.0'><shape type='sphere'>")
    code, _, err = run(capsys, "render", str(bad), "--cache", str(tmp_path))
    assert code == 2 and "not well-formed XML" in err and len(err.strip().splitlines()) == 1
    code, _, err = run(capsys, "render", str(tmp_path / "missing.xml"), "--cache", str(tmp_path))
    assert code == 2 and "does not exist" in err and len(err.strip().splitlines()) == 1
    out_file = tmp_path / "afile"
    out_file.write_text("x")
    code, _, err = run(capsys, "render", "planes", "--out", str(out_file), "--cache", str(tmp_path))
    assert code == 2 and "--out" in err


def test_mitsuba_rejects_valid_xml_with_one_line(capsys, tmp_path):
    # Well-formed XML that Mitsuba cannot load (unknown plugin).
    xml = tmp_path / "odd.xml"
    xml.write_text("<scene version='3.0.0'><shape type='no_such_plugin'/></scene>")
    code, _, err = run(capsys, "render", str(xml), "--views", "2", "--size", "8", "--cache", str(tmp_path),
                       "--quiet")
    assert code == 2
    assert "Mitsuba cannot load it" in err.strip().splitlines()[-1]
    assert "Traceback" not in err


def test_render_user_file_prints_where_it_went(capsys, tmp_path):
    xml = write_scene(tmp_path / "mine.xml", [(2.0, 0.3, "checker")], background=(4.0, 3.0, "noise"))
    out = tmp_path / "out"
    code, stdout, _ = run(capsys, "render", str(xml), "--views", "2", "--size", "16", "--out", str(out),
                          "--cache", str(tmp_path / "c"), "--quiet", "--ref", "0,1")
    assert code == 0
    assert f"light field: {out}" in stdout
    lf = lfbench.load(out)
    assert lf.views.shape == (2, 2, 16, 16, 3) and lf.meta["scene_params"]["source"] == "bounding box"
    assert lf.reference(0.0, 1.0) is not None
    code, stdout, _ = run(capsys, "render", str(xml), "--views", "2", "--size", "16", "--cache", str(tmp_path / "c"),
                          "--quiet", "--ref", "0,1")
    assert code == 0 and "cached" in stdout


def test_console_script_entry_point(tmp_path):
    # The same path through a real process: one line on stderr, exit status 2.
    r = subprocess.run([sys.executable, "-m", "lfbench", "render", "planes", "--size", "0"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2
    assert r.stderr.strip().splitlines() == ["lfbench render: error: --size must be > 0, got 0"]
