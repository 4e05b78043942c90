"""`lfbench methods` and `lfbench refocus` on light fields built from arrays (no rendering)."""

from __future__ import annotations

import numpy as np
import pytest

import lfbench
from lfbench.cli import main
from tests.conftest import plane_lightfield


@pytest.fixture
def lf_dir(tmp_path):
    lf = plane_lightfield(5, 5, 32, 32, d=1.0)
    return lf.save(tmp_path / "plane_lf")


def test_methods_lists_name_needs_params_source(capsys):
    assert main(["methods"]) == 0
    out = capsys.readouterr().out
    for name in ("sas", "spatio_angular", "spatio_angular_ms", "sibr"):
        assert name in out
    assert "needs: centre" in out and "needs: none" in out
    assert "--param interpolation=bilinear" in out
    assert "source: builtin" in out


def test_methods_lists_failed_plugins(tmp_path, monkeypatch, capsys):
    from lfbench.refocusing.registry import METHODS, PATH_VARIABLE

    (tmp_path / "kaputt.py").write_text("import not_a_module_xyz\n")
    monkeypatch.setenv(PATH_VARIABLE, str(tmp_path))
    try:
        with pytest.warns(RuntimeWarning):
            METHODS.load_plugins(force=True)
        assert main(["methods"]) == 0
        out = capsys.readouterr().out
        assert "failed to load" in out and "kaputt.py" in out and "not_a_module_xyz" in out
    finally:
        METHODS.errors.pop(str(tmp_path / "kaputt.py"), None)


@pytest.mark.parametrize("ext", [".npy", ".png", pytest.param(".exr", marks=pytest.mark.render)])
def test_refocus_writes_image_and_time(lf_dir, tmp_path, capsys, ext):
    out = tmp_path / f"img{ext}"
    rc = main(["refocus", str(lf_dir), "--method", "sas", "--focus", "1", "--aperture", "2", "--out", str(out)])
    assert rc == 0
    msg = capsys.readouterr().out
    assert "sas:" in msg and " s" in msg and str(out) in msg
    want = lfbench.refocus(lfbench.load(lf_dir), "sas", focus=1.0, aperture=2.0)
    if ext == ".npy":
        assert np.array_equal(np.load(out), want)
    elif ext == ".png":
        import imageio.v3 as iio

        png = iio.imread(out)
        assert png.dtype == np.uint8 and png.shape == (32, 32, 3)
        lin = (png / 255.0) ** 2.2  # close to the sRGB curve
        assert np.abs(lin - np.clip(want, 0, 1)).mean() < 0.03
    else:
        from lfbench.render.mitsuba import mitsuba

        exr = np.array(mitsuba().Bitmap(str(out)))
        assert np.array_equal(exr, want)
    assert not list(tmp_path.glob(".img*partial*"))  # atomic: no leftovers


def test_refocus_subsample_converts_units(lf_dir, tmp_path):
    out = tmp_path / "a2.npy"
    # stored units: d_F = 1, rho_A = 2  ->  on the alpha = 2 grid d_F = 2, rho_A = 1
    assert main(["refocus", str(lf_dir), "--method", "spatio_angular", "--focus", "1", "--aperture", "2",
                 "--subsample", "2", "--out", str(out)]) == 0
    sub = lfbench.load(lf_dir).subsample(2)
    want = lfbench.refocus(sub, "spatio_angular", focus=2.0, aperture=1.0)
    assert np.array_equal(np.load(out), want)
    # the plane is at d = 1 (stored units): in focus at every subsampling
    assert np.abs(np.load(out)[3:-3, 3:-3] - sub.centre[3:-3, 3:-3]).max() < 1e-5


@pytest.mark.filterwarnings("ignore::lfbench.FocusOutsideRangeWarning")
def test_refocus_params_are_typed(lf_dir, tmp_path):
    out = tmp_path / "p.npy"
    assert main(["refocus", str(lf_dir), "--method", "spatio_angular", "--focus", "0", "--aperture", "2",
                 "--param", "bin_px=0.5", "--param", "aperture_shape=polygon", "--param", "blades=5",
                 "--out", str(out)]) == 0
    want = lfbench.refocus(lfbench.load(lf_dir), "spatio_angular", focus=0.0, aperture=2.0,
                           bin_px=0.5, aperture_shape="polygon", blades=5)
    assert np.array_equal(np.load(out), want)


@pytest.mark.parametrize(
    "extra,needle",
    [
        (["--disparity", "estimated:flw"], "did you mean 'flow'"),
        (["--disparity", "guess"], "--disparity must be gt, none or estimated"),
        (["--disparity", "estimated", "--estimator-param", "radius=-3"], "radius"),
        (["--disparity", "none"], "needs disparity"),
        (["--param", "bin_pix=1"], "did you mean 'bin_px'"),
        (["--param", "blades=many"], "expected an integer"),
        (["--param", "bin_px=wide"], "expected a number"),
        (["--method", "fdl", "--param", "layers=abc"], "expected a comma-separated list of numbers or none"),
        (["--method", "fdl", "--param", "lambdas=1,x"], "expected a comma-separated list of numbers"),
        (["--subsample", "3"], "--subsample 3 leaves a 1x1 grid"),
        (["--param", "bin_px"], "KEY=VALUE"),
        (["--param", "bin_px=0"], "bin_px"),
        (["--aperture", "9", "--method", "sas"], "cannot fill a wider one; methods that can: sibr, sibr_scatter, spatio_angular"),
        (["--aperture", "0"], "aperture"),
        (["--method", "spatio_angulr"], "did you mean 'spatio_angular'"),
        (["--subsample", "0"], "--subsample"),
    ],
)
def test_refocus_errors_exit_2(lf_dir, tmp_path, capsys, extra, needle):
    out = tmp_path / "bad.png"
    argv = ["refocus", str(lf_dir), "--method", "spatio_angular", "--focus", "1", "--aperture", "2", "--out", str(out)]
    # later options win in argparse
    rc = main(argv + extra)
    assert rc == 2
    err = capsys.readouterr().err
    assert needle in err and err.startswith("lfbench refocus: error:")
    assert not out.exists()


def test_refocus_bad_paths(tmp_path, lf_dir, capsys):
    assert main(["refocus", str(tmp_path / "nope"), "--method", "sas", "--focus", "1", "--aperture", "1",
                 "--out", str(tmp_path / "x.png")]) == 2
    assert main(["refocus", str(lf_dir), "--method", "sas", "--focus", "1", "--aperture", "1",
                 "--out", str(tmp_path / "x.jpg")]) == 2
    err = capsys.readouterr().err
    assert "not a folder" in err and ".png, .exr, .npy" in err


def test_refocus_without_stored_disparity(tmp_path, capsys):
    lf = lfbench.LightField.from_arrays(plane_lightfield(3, 3, 16, 16, d=0.5).views)
    d = lf.save(tmp_path / "nodisp")
    assert main(["refocus", str(d), "--method", "sibr", "--focus", "0", "--aperture", "1",
                 "--out", str(tmp_path / "x.npy")]) == 2
    assert "stores no ground truth disparity" in capsys.readouterr().err
    assert main(["refocus", str(d), "--method", "sas", "--focus", "0", "--aperture", "1",
                 "--out", str(tmp_path / "x.npy")]) == 0


def test_a_documented_limit_is_a_user_error(lf_dir, tmp_path, capsys):
    """SLFR runs on 3x3 grids: on a 5x5 light field that is the user's to change (exit 2, the reason), not a bug."""
    assert main(["refocus", str(lf_dir), "--method", "slfr", "--focus", "0", "--aperture", "1",
                 "--out", str(tmp_path / "o.png")]) == 2
    err = capsys.readouterr().err
    assert "3x3 grid" in err and "internal error" not in err
    assert not (tmp_path / "o.png").exists()


def test_without_ground_truth_the_method_sees_none(lf_dir, tmp_path, monkeypatch):
    """--disparity none / estimated: the method gets the light field without its disparity, as in the runner."""
    from lfbench.refocusing import request as req

    seen = []
    real = req.run_method

    def spy(spec, lf, request, params):
        seen.append(lf.disparity is None)
        return real(spec, lf, request, params)

    monkeypatch.setattr(req, "run_method", spy)
    for source, hidden in (("none", True), ("gt", False)):
        assert main(["refocus", str(lf_dir), "--method", "sas", "--focus", "0", "--aperture", "1",
                     "--disparity", source, "--out", str(tmp_path / f"{source}.png")]) == 0
        assert seen[-1] is hidden
