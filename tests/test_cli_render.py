"""`lfbench scenes`, `lfbench render`, `lfbench doctor`: output, and one-line errors with exit 2."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

import lfbench
from lfbench.cli import build_parser, main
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


@pytest.mark.render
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
        (["planes", "--camera-blur", "x"], "--camera-blur"),
        (["planes", "--camera-blur", "-1"], "--camera-blur must be a Gaussian sigma"),
        (["planes", "--out", "/proc/lfbench-out"], "--out"),
    ],
)
def test_bad_arguments_one_line_exit_2(capsys, tmp_path, args, needle):
    code, out, err = run(capsys, "render", *args, "--cache", str(tmp_path))
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("lfbench render: error:") and needle in lines[0], err
    assert "Traceback" not in err


def _one_line_error(err, *needles):
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("lfbench render: error:"), err
    for n in needles:
        assert n in lines[0], (n, err)
    assert "Traceback" not in err
    return lines[0]


def test_bad_paths_name_their_argument(capsys, tmp_path):
    cache = ["--cache", str(tmp_path / "c")]
    code, _, err = run(capsys, "render", "planes", "--cache", "/proc/lfbench-nope")
    assert code == 2 and "--out" not in _one_line_error(err, "--cache-dir '/proc/lfbench-nope'")
    code, _, err = run(capsys, "render", str(tmp_path), *cache)  # a folder as SCENE
    assert code == 2
    _one_line_error(err, "SCENE", "is not a file")
    before = set(os.listdir("/"))
    code, _, err = run(capsys, "render", "planes", "--out", "/", *cache)
    assert code == 2
    _one_line_error(err, "--out '/'", "root")
    assert set(os.listdir("/")) == before  # no '/..partial-*' left behind
    full = tmp_path / "full"
    full.mkdir()
    (full / "keep.txt").write_text("mine")
    code, _, err = run(capsys, "render", "planes", "--out", str(full), *cache)
    assert code == 2 and (full / "keep.txt").read_text() == "mine"
    _one_line_error(err, "--out", "lightfield.json")


def test_grid_too_big_is_one_line(capsys, tmp_path):
    code, _, err = run(capsys, "render", "planes", "--views", "65", "--size", "8192",
                       "--cache", str(tmp_path))
    assert code == 2
    _one_line_error(err, "--views 65", "--size 8192", "GiB")


def test_mitsuba_runtime_error_is_one_line(capsys, tmp_path, monkeypatch):
    import lfbench.render.grid as R

    def fail(*args, **kwargs):
        try:
            raise RuntimeError("[Scene] out of memory\n  while allocating 12 GiB")
        except RuntimeError as inner:
            raise RuntimeError("drjit.custom(<_RenderOp>): error while performing a custom op.\n(see above)") from inner

    monkeypatch.setattr(R, "render_lightfield", fail)
    code, _, err = run(capsys, "render", "planes", "--size", "8", "--cache", str(tmp_path))
    assert code == 2
    _one_line_error(err, "Mitsuba", "while allocating 12 GiB")


@pytest.mark.parametrize("argv", [["--ref", "-0.5,2"], ["--ref=-0.5,2"], ["--ref", "-.5,2"]])
def test_negative_reference_focus_is_accepted(argv):
    args = build_parser().parse_args(["render", "planes", *argv, "--ref", "0,1"])
    assert [float(v) for v in args.ref[0].split(",")] == [-0.5, 2.0] and args.ref[1] == "0,1"


@pytest.mark.parametrize("text", ["-0.5", "-1e-3", "-.5"])
def test_negative_focus_is_a_value_the_library_refuses(capsys, tmp_path, text):
    args = build_parser().parse_args(["render", "planes", "--focus", text, "--ref", "0,1"])
    assert args.focus == text and args.ref == ["0,1"]
    code, _, err = run(capsys, "render", "planes", "--focus", text, "--cache", str(tmp_path))
    assert code == 2
    _one_line_error(err, f"--focus must be a finite depth > 0 (scene units from the camera plane), got {float(text)!r}")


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


@pytest.mark.render
def test_mitsuba_rejects_valid_xml_with_one_line(capsys, tmp_path):
    # Well-formed XML that Mitsuba cannot load (unknown plugin).
    xml = tmp_path / "odd.xml"
    xml.write_text("<scene version='3.0.0'><shape type='no_such_plugin'/></scene>")
    code, _, err = run(capsys, "render", str(xml), "--views", "2", "--size", "8", "--cache", str(tmp_path),
                       "--quiet")
    assert code == 2
    assert "Mitsuba cannot load it" in err.strip().splitlines()[-1]
    assert "Traceback" not in err


@pytest.mark.render
def test_render_user_file_prints_where_it_went(capsys, tmp_path):
    xml = write_scene(tmp_path / "mine.xml", [(2.0, 0.3, "checker")], background=(4.0, 3.0, "noise"))
    out = tmp_path / "out"
    code, stdout, _ = run(capsys, "render", str(xml), "--views", "2", "--size", "16", "--out", str(out),
                          "--cache", str(tmp_path / "c"), "--quiet", "--ref", "0,0.5", "--ref", "-0.2,0.5")
    assert code == 0
    assert f"light field: {out}" in stdout
    lf = lfbench.load(out)
    assert lf.views.shape == (2, 2, 16, 16, 3) and lf.meta["scene_params"]["source"] == "bounding box"
    assert lf.reference(0.0, 0.5) is not None and lf.reference(-0.2, 0.5) is not None
    d0, d1 = lf.disparity_range()
    assert f"disparity {d0:.2f}..{d1:.2f} px/view" in stdout
    code, stdout, _ = run(capsys, "render", str(xml), "--views", "2", "--size", "16", "--cache", str(tmp_path / "c"),
                          "--quiet", "--ref", "0,0.5", "--ref=-0.2,0.5")
    assert code == 0 and "cached" in stdout


def test_console_script_entry_point(tmp_path):
    # The same path through a real process: one line on stderr, exit status 2.
    r = subprocess.run([sys.executable, "-m", "lfbench", "render", "planes", "--size", "0"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2
    assert r.stderr.strip().splitlines() == ["lfbench render: error: --size must be >= 1, got 0"]


@pytest.mark.render
def test_scene_without_integrator_through_the_cli(tmp_path):
    """A real process renders a scene with no <integrator> and no sidecar (a None integrator would crash Mitsuba)."""
    xml = write_scene(tmp_path / "bare.xml", [(2.0, 0.5, "checker")], integrator=False)
    r = subprocess.run([sys.executable, "-m", "lfbench", "render", str(xml), "--views", "2", "--size", "16",
                        "--cache", str(tmp_path / "c"), "--quiet"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, (r.returncode, r.stderr[-2000:])
    assert "bare: 2x2 views of 16x16" in r.stdout
