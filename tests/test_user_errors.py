"""A new user's mistakes are one-line user errors naming the file, argument or variable and what was expected.

Each is reproduced at the command line (exit 2, one line, no traceback; exit 1 for a method that fails on
valid input, as ``lfbench/cli/__init__.py`` documents) and through the Python API (a ValueError or an
OSError such as FileNotFoundError / IsADirectoryError): a folder where a file belongs, a truncated PFM, a NUL
byte in a path, a method whose ``prepare`` or ``render`` raises, a bad ``LFBENCH_VARIANT`` or
``DRJIT_LIBLLVM_PATH``.
"""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

import lfbench
from lfbench.cli import main
from lfbench.core.formats.export import export
from lfbench.core.formats.pfm import read_pfm, write_pfm
from lfbench.core.geometry import GridGeometry
from lfbench.refocusing.registry import METHODS, register_method
from lfbench.refocusing.request import MethodError
from tests.conftest import plane_lightfield

H = W = 24


def _run(argv, capsys):
    """(exit code, stderr) of one command; argparse's own errors exit through SystemExit."""
    try:
        rc = main([str(a) for a in argv])
    except SystemExit as e:
        rc = e.code
    return rc, capsys.readouterr().err.strip()


def _one_line(err: str) -> bool:
    return len(err.splitlines()) == 1 and "Traceback" not in err and "internal error" not in err


def _refocus(lf_dir, out, *extra):
    return ["refocus", lf_dir, "--method", "sas", "--focus", "2", "--aperture", "1", "--out", out, *extra]


@pytest.fixture
def lf_dir(tmp_path):
    return plane_lightfield(3, 3, H, W, d=2.0).save(tmp_path / "lf")


@pytest.fixture
def hci_dir(tmp_path):
    g = GridGeometry(0.05, 700.0, 4.0)
    lf = plane_lightfield(3, 3, H, W, d=2.0)
    lf = lfbench.LightField(lf.views, geometry=g, disparity=lf.disparity,
                            depth=g.disparity_to_depth(lf.disparity).astype(np.float32))
    export(lf, tmp_path / "hci", format="hci")
    return tmp_path / "hci"


# ----------------------------------------------------------- a folder where a file belongs
def test_a_pfm_that_is_a_folder_is_named(hci_dir, tmp_path, capsys):
    pfm = hci_dir / "gt_depth_lowres.pfm"
    pfm.unlink()
    pfm.mkdir()
    rc, err = _run(_refocus(hci_dir, tmp_path / "o.npy"), capsys)
    assert rc == 2 and _one_line(err), err
    assert f"{pfm}: is a folder, expected a file" in err and "does not exist" not in err, err
    with pytest.raises(IsADirectoryError, match="is a folder, expected a file"):
        lfbench.load(hci_dir)
    with pytest.raises(IsADirectoryError, match="is a folder, expected a file"):
        read_pfm(pfm)


def test_a_file_given_as_the_light_field_folder(lf_dir, tmp_path, capsys):
    rc, err = _run(_refocus(lf_dir / "lightfield.json", tmp_path / "o.npy"), capsys)
    assert rc == 2 and _one_line(err) and "LF_DIR" in err and "is a file, expected a light field folder" in err, err
    with pytest.raises(NotADirectoryError, match=f"give its folder, {lf_dir}"):
        lfbench.load(lf_dir / "lightfield.json")
    with pytest.raises(FileNotFoundError, match="is not a light field folder: it does not exist"):
        lfbench.load(tmp_path / "nowhere")
    rc, err = _run(["export", lf_dir / "views.npy", tmp_path / "x"], capsys)
    assert rc == 2 and _one_line(err) and "views.npy is not a light field folder: it is a file" in err, err
    assert not (tmp_path / "x").exists()


# ----------------------------------------------------------- a truncated PFM
@pytest.mark.parametrize("cut", [1, 3, 4, 100])
def test_a_truncated_pfm_says_what_the_header_promised(hci_dir, tmp_path, capsys, cut):
    pfm = hci_dir / "gt_disp_lowres_Cam004.pfm"
    data = pfm.read_bytes()
    pfm.write_bytes(data[:-cut])
    held = H * W * 4 - cut
    want = f"{pfm}: truncated PFM: header says {W} x {H} x 1 float32 ({H * W * 4} bytes), file holds {held} bytes"
    rc, err = _run(_refocus(hci_dir, tmp_path / "o.npy"), capsys)
    assert rc == 2 and _one_line(err) and want in err, err
    assert "multiple of element size" not in err
    with pytest.raises(ValueError, match="truncated PFM"):
        read_pfm(pfm)


def test_a_pfm_round_trips_and_refuses_trailing_bytes(tmp_path):
    a = np.arange(12, dtype=np.float32).reshape(3, 4)
    write_pfm(tmp_path / "a.pfm", a)
    assert np.array_equal(read_pfm(tmp_path / "a.pfm"), a)
    with open(tmp_path / "a.pfm", "ab") as f:
        f.write(b"\0\0")
    with pytest.raises(ValueError, match=r"trailing bytes: header says 4 x 3 x 1 float32 \(48 bytes\), file holds 50"):
        read_pfm(tmp_path / "a.pfm")


# ----------------------------------------------------------- a NUL byte in a path
@pytest.mark.parametrize("argv, name", [
    (["refocus", "{lf}", "--method", "sas", "--focus", "2", "--aperture", "1", "--out", "{tmp}/o\0.png"], "--out"),
    (["refocus", "{lf}\0", "--method", "sas", "--focus", "2", "--aperture", "1", "--out", "{tmp}/o.png"], "LF_DIR"),
    (["refocus", "{lf}", "--method", "sas", "--focus", "2", "--aperture", "1", "--param", "a=\0",
      "--out", "{tmp}/o.png"], "--param"),
    (["export", "{lf}", "{tmp}/x\0"], "OUT"),
    (["run", "ci", "--out", "{tmp}/r\0"], "--out"),
])
def test_a_nul_byte_in_an_argument_is_named(lf_dir, tmp_path, capsys, argv, name):
    argv = [a.format(lf=lf_dir, tmp=tmp_path) for a in argv]
    rc, err = _run(argv, capsys)
    assert rc == 2 and _one_line(err) and f"error: {name}: contains a NUL byte" in err, err
    assert "embedded null byte" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["lf"]  # nothing written


def test_a_nul_byte_in_an_api_path_is_named(lf_dir):
    with pytest.raises(ValueError, match="contains a NUL byte, expected the path of a light field folder"):
        lfbench.load(f"{lf_dir}\0")
    with pytest.raises(ValueError, match="contains a NUL byte, expected the path of a PFM file"):
        read_pfm("gt\0.pfm")


# ----------------------------------------------------------- a method that raises
def _two_phase(phase: str, exc: BaseException):
    class Failing:
        def prepare(self, lf, request, params):
            if phase == "prepare":
                raise exc
            return None

        def render(self, state, request, params):
            if phase == "render":
                raise exc
            return np.zeros((H, W, 3), np.float32)

    return Failing


@pytest.fixture
def failing_method():
    METHODS.load_plugins()
    names = []

    def make(phase, exc):
        name = f"t_user_errors_{phase}_{type(exc).__name__}"
        register_method(name, needs="none")(_two_phase(phase, exc))
        names.append(name)
        return name

    yield make
    for name in names:
        METHODS.unregister(name)


@pytest.mark.parametrize("phase", ["prepare", "render"])
def test_a_crashing_method_is_named_with_its_phase(lf_dir, tmp_path, capsys, failing_method, phase):
    name = failing_method(phase, RuntimeError("boom"))
    rc, err = _run(["refocus", lf_dir, "--method", name, "--focus", "2", "--aperture", "1", "--out",
                    tmp_path / "o.npy"], capsys)
    assert rc == 1 and _one_line(err) and f"method {name!r}" in err and f"failed in {phase}: RuntimeError: boom" in err
    with pytest.raises(MethodError, match=f"{name}.*failed in {phase}"):
        lfbench.refocus(lfbench.load(lf_dir), name, focus=2.0, aperture=1.0)


@pytest.mark.parametrize("exc", [ValueError("cannot serve this"), NotImplementedError("only 5x5 grids")])
@pytest.mark.parametrize("phase", ["prepare", "render"])
def test_a_method_refusing_a_request_is_named(lf_dir, tmp_path, capsys, failing_method, phase, exc):
    name = failing_method(phase, exc)
    rc, err = _run(["refocus", lf_dir, "--method", name, "--focus", "2", "--aperture", "1", "--out",
                    tmp_path / "o.npy"], capsys)
    assert rc == 2 and _one_line(err) and f"method {name!r} cannot refocus" in err and str(exc) in err, err
    with pytest.raises(type(exc), match=str(exc)):  # the API passes the method's own error through
        lfbench.refocus(lfbench.load(lf_dir), name, focus=2.0, aperture=1.0)


# ----------------------------------------------------------- the environment
@pytest.fixture
def fresh_mitsuba(monkeypatch):
    """lfbench's Mitsuba set-up not yet done in this process (the variant check runs again)."""
    import lfbench.render.mitsuba as M

    monkeypatch.setattr(M, "_INFO", None)


@pytest.mark.render
@pytest.mark.parametrize("value, hint", [("nonsense", ""), ("llvm_ad_rbg", "did you mean 'llvm_ad_rgb'")])
def test_a_bad_variant_names_the_variable(fresh_mitsuba, monkeypatch, capsys, value, hint):
    monkeypatch.setenv("LFBENCH_VARIANT", value)
    rc, err = _run(["doctor"], capsys)
    assert rc == 2 and _one_line(err), err
    assert f"LFBENCH_VARIANT={value!r} is not a variant of this Mitsuba" in err and "scalar_rgb" in err and hint in err


def _fake_library(path, head=b"\x7fELF\x02\x01\x01"):
    path.write_bytes(head + bytes(60))
    return path


@pytest.mark.render  # doctor asks for Mitsuba, though the check refuses the variable before importing it
@pytest.mark.parametrize("make, problem", [
    (lambda t: t / "nonexistent", "does not exist"),
    (lambda t: t, "is a folder"),
    (lambda t: _fake_library(t / "notes.txt", b"hello"), "is not a shared library"),
    (lambda t: _fake_library(t / "libLLVM-14.so"), "is libLLVM 14"),
])
def test_a_bad_libllvm_path_names_the_variable(fresh_mitsuba, tmp_path, monkeypatch, capsys, make, problem):
    path = make(tmp_path)
    monkeypatch.setenv("DRJIT_LIBLLVM_PATH", str(path))
    monkeypatch.delenv("LFBENCH_VARIANT", raising=False)
    rc, err = _run(["doctor"], capsys)
    assert rc == 2 and _one_line(err), err
    assert f"DRJIT_LIBLLVM_PATH={str(path)!r} {problem}" in err and "expected the path of a libLLVM >= 16" in err, err


def test_a_plausible_libllvm_path_passes_the_check(tmp_path, monkeypatch):
    from lfbench.core.llvm import user_llvm_problem

    monkeypatch.setenv("DRJIT_LIBLLVM_PATH", str(_fake_library(tmp_path / "libLLVM-19.so")))
    assert user_llvm_problem() is None
    monkeypatch.delenv("DRJIT_LIBLLVM_PATH")
    assert user_llvm_problem() is None


@pytest.mark.render
def test_a_bad_libllvm_path_does_not_stop_a_scalar_variant(tmp_path):
    """LFBENCH_VARIANT=scalar_rgb loads no libLLVM, so DRJIT_LIBLLVM_PATH is not checked for it (a new process:
    the variant is process-global)."""
    env = {**os.environ, "DRJIT_LIBLLVM_PATH": str(tmp_path / "nonexistent"), "LFBENCH_VARIANT": "scalar_rgb"}
    code = "from lfbench.render.mitsuba import info; print(info().variant)"
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and out.stdout.split() == ["scalar_rgb"], out.stderr


def test_a_nul_byte_or_a_folder_in_a_folders_json_names_the_entry(tmp_path):
    """A light field folder whose lightfield.json names an array with a NUL byte, or names a folder: the error
    names the file and the entry, not Python's bare "embedded null byte" or "does not exist"."""
    import json

    import numpy as np

    import lfbench

    folder = lfbench.LightField.from_arrays(np.random.rand(3, 3, 8, 8, 3).astype(np.float32)).save(tmp_path / "lf")
    meta_path = folder / "lightfield.json"
    meta = json.loads(meta_path.read_text())
    meta["arrays"]["views"] = "vie\x00ws.npy"
    meta_path.write_text(json.dumps(meta))
    with pytest.raises(ValueError, match="views.*NUL byte"):
        lfbench.load(folder)
    (folder / "adir").mkdir()
    meta["arrays"]["views"] = "adir"
    meta_path.write_text(json.dumps(meta))
    with pytest.raises(ValueError, match="is a folder, expected a file"):
        lfbench.load(folder)


def test_a_nul_byte_in_an_output_folder_is_named():
    from lfbench.core.outdir import claim_output_dir

    with pytest.raises(ValueError, match="--out: contains a NUL byte"):
        claim_output_dir("o\x00ut")
