"""Many bad inputs at every command: each ends in at most one line of error with exit 2 (or, where the
value is valid after all, a normal run) - never a traceback, never "internal error", never Mitsuba.

The conftest guard makes any case that reaches Mitsuba fail, so a command that validates late (after
starting to render) is caught here too.  The list is generated: each option of each command gets every
value of :data:`BAD`.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from lfbench.cli import main
from tests.conftest import plane_lightfield

BAD = ["", " ", "nan", "inf", "-inf", "-1", "0", "1e308", "1e20", "-1e20", "abc", "1,2", "0x10", "1e-320", "../x", "/"]


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    t = tmp_path_factory.mktemp("hostile")
    lf = plane_lightfield(3, 3, 16, 16, d=0.5)
    lf_dir = lf.save(t / "lf")
    (t / "empty").mkdir()
    (t / "afile.txt").write_text("not a light field\n")
    (t / "bad.csv").write_text("a,b\n1,2\n")
    (t / "bad.toml").write_text("name = [\n")
    return {"lf": str(lf_dir), "tmp": t}


def _cases():
    out = []
    refocus = ["refocus", "{lf}", "--method", "sas", "--focus", "0", "--aperture", "1", "--out", "{tmp}/r.npy"]
    for opt, v in itertools.product(["--focus", "--aperture", "--subsample", "--disparity", "--out", "--method"], BAD):
        argv = list(refocus)
        if opt in argv:
            argv[argv.index(opt) + 1] = v
        else:
            argv += [opt, v]
        out.append(argv)
    for v in BAD:
        out.append(["refocus", v, "--method", "sas", "--focus", "0", "--aperture", "1", "--out", "{tmp}/r.npy"])
        for param in ("bin_px", "supersample", "blades", "rotation", "max_cell_px", "masks", "interpolation"):
            out.append(refocus[:4] + ["spatio_angular_ms"] + refocus[5:] + ["--param", f"{param}={v}"])
        for param in ("n_layers", "lambdas", "pad"):
            out.append(refocus[:4] + ["fdl"] + refocus[5:] + ["--param", f"{param}={v}"])
    for v in ("{tmp}/empty", "{tmp}/afile.txt", "{tmp}/nothing"):
        out.append(["refocus", v, "--method", "sas", "--focus", "0", "--aperture", "1", "--out", "{tmp}/r.npy"])
    render = ["render", "planes", "--views", "3", "--size", "16", "--cache", "{tmp}/cache", "--quiet"]
    for opt, v in itertools.product(["--views", "--size", "--focus", "--ref", "--preset", "--out", "--cache", "--camera-blur"], BAD):
        argv = list(render)
        if opt in argv:
            argv[argv.index(opt) + 1] = v
        else:
            argv += [opt, v]
        out.append(argv + ["--ref", "1e9,1"])  # an impossible reference: refused before rendering, whatever else
    for v in BAD + ["{tmp}/afile.txt", "{tmp}/empty"]:
        out.append(["render", v, "--views", "3", "--size", "16", "--ref", "1e9,1"])
    for opt, v in itertools.product(["--repeats", "--methods", "--out", "--cache-dir"], BAD):
        out.append(["run", "{tmp}/bad.toml", opt, v, "--no-progress"])
        out.append(["run", "ci", opt, v, "--no-progress", "--methods", "no_such_method"] if opt != "--methods" else
                   ["run", "ci", opt, v, "--no-progress"])
    for v in BAD + ["{tmp}/bad.csv", "{tmp}/afile.txt", "{tmp}/empty", "{tmp}/bad.toml"]:
        out.append(["report", v])
        out.append(["check", v, "--baseline", "{tmp}/bad.csv"])
        out.append(["check", "{tmp}/bad.csv", "--baseline", v])
        out.append(["run", v, "--no-progress"])
    for opt, v in itertools.product(["--sizes", "--methods", "--repeats", "--focus", "--out"], BAD):
        argv = ["bench", "--sizes", "3x3x1", "--methods", "sas", "--repeats", "1", "--out", "{tmp}/bench", "--no-progress"]
        if opt in argv:
            argv[argv.index(opt) + 1] = v
        else:
            argv += [opt, v]
        out.append(argv)
    for v in BAD + ["{tmp}/afile.txt", "{tmp}/empty", "{tmp}/nothing"]:
        out.append(["export", v, "{tmp}/exp_out", "--format", "png"])
        out.append(["export", "{lf}", "{tmp}/exp_hci", "--format", v])
        out.append(["export", "{lf}", "{tmp}/exp_bits", "--format", "png", "--bits", v])
        out.append(["run", "ci", "--workers", v, "--no-progress", "--out", "{tmp}/w"])
        out.append(["run", "ci", "--scheduler", v, "--workers", "2", "--no-progress", "--out", "{tmp}/w"])
    out.append(["export", "{lf}", "{tmp}/exp16", "--format", "hci", "--bits", "16"])
    for v in ("", "/", "{tmp}/afile.txt", "{tmp}"):  # OUT: nothing, the root, a file, a folder of someone else's
        out.append(["export", "{lf}", v, "--format", "png"])
    out.append(["metrics"])
    for opt, v in itertools.product(["--psnr-tol", "--ssim-tol"], BAD):
        out.append(["check", "{tmp}/bad.csv", "--baseline", "{tmp}/bad.csv", opt, v])
    return out


CASES = _cases()


@pytest.mark.parametrize("argv", CASES, ids=[" ".join(a)[:80] for a in CASES])
def test_bad_input_is_one_line_never_a_crash(world, capsys, argv):
    argv = [a.format(**world) for a in argv]
    try:
        rc = main(argv)
    except SystemExit as e:  # argparse
        rc = e.code
    captured = capsys.readouterr()
    err = captured.err.strip()
    assert "Traceback" not in err and "internal error" not in err, err
    assert len(err.splitlines()) <= 1, err
    assert rc in (0, 2), (rc, err)
    if rc == 2:
        assert err, "exit 2 without a message"


def test_the_list_is_long():
    assert len(CASES) >= 250


def test_constant_light_fields_and_tiny_grids_through_the_api():
    """API edge cases: 2x2 and 1xN grids, 1 px images, a zero light field."""
    import lfbench

    lf = lfbench.LightField.from_arrays(np.zeros((2, 2, 8, 8, 3), np.float32), disparity=np.zeros((8, 8), np.float32))
    for m in ("sas", "fdl", "spatio_angular", "spatio_angular_ms", "sibr"):
        try:
            img = lfbench.refocus(lf, m, focus=0.0, aperture=0.5)
        except ValueError as e:  # refused with a message: fine
            assert str(e)
        else:
            assert np.isfinite(img).all() and img.shape == (8, 8, 3)
