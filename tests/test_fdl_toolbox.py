"""FDL run as its authors' toolbox runs it (methods/fdl/): defaults, calibration, the tuned preset.

The toolbox is LEPENDUM/FDL-Toolbox; line numbers below are those of its files
(``Demo/Demo_FDL_Simple.m``, ``Calibration/CalibrateFDL_UVD_cpu.m``).  The
calibration runs are the slow part of this file (a few seconds each on the
project's 2-core machine): one with the toolbox's settings, the others shortened.
"""

from __future__ import annotations

import importlib.util
import tracemalloc
import warnings
from pathlib import Path

import numpy as np
import pytest

import lfbench
from lfbench.core.imaging import psnr
from lfbench.evaluate.bench import two_plane_lightfield
from lfbench_methods import fdl
from lfbench_methods.fdl import calibration, layers

SHORT = fdl.CalibrationSettings(max_iterations=25)  # the toolbox's loop, stopped early: for checks that need any layers


# ------------------------------------------------------------- defaults
def test_defaults_are_the_toolbox_demos():
    p = fdl.FDLParams()
    assert p.n_layers == 20  # Demo_FDL_Simple.m:36 numLayers = 20
    assert p.layer_source == "views"  # Demo_FDL_Simple.m:70-74: layers from CalibrateFDL_UVD on the views
    assert p.lambdas == (1.0, 0.1)  # Demo_FDL_Simple.m:34-35 lambdaConstruct_L2 = 1, lambdaConstruct_2ndOrderView = 0.1
    assert p.lambdas == fdl.TOOLBOX_LAMBDAS
    assert p.pad == 15  # Demo_FDL_Simple.m:21-22 padSizeX = padSizeY = 15 (symmetric, line 19)
    assert p.window == "hann"  # Demo_FDL_Simple.m:20 Windowing = true; BorderParams.m:53 window 'hann'
    assert p.color_space == "linear"  # Demo_FDL_Simple.m:23 linearizeInput = true
    c = fdl.TOOLBOX_CALIBRATION
    assert c.lam == 1.0  # Demo_FDL_Simple.m:33 lambdaCalib = 1
    assert c.init == (0.0, 10.0)  # CalibrateFDL_UVD_cpu.m:197 D = linspace(0, 10, numDisp)
    assert c.max_iterations == 500  # CalibrateFDL_UVD_cpu.m:90 numIterMax
    assert c.low_freq_iterations == 20  # :84 numIterLowFreqs
    assert c.low_freq_threshold == 0.1  # :85 lowFreqThreshold
    assert c.stop_threshold == 1e-3  # :89 stopTh
    assert c.smooth == 10  # :91 numIterSmooth
    assert c.average == 10  # :86 numIterSigError
    assert c.batch == 4096  # :93 freqBlockSz
    assert c.momentum == 0.3  # :280 gradD = ... + .3*gradD
    assert c.step == 0.2  # :343 stepD = .2/(EpsgradD + sqrt(gradN2))


def test_calibration_regulariser_by_hand():
    """CalibrateFDL_UVD_cpu.m:149-162 for K = 4, 2, 1 layers and N = 25 views: lam N K / 4 L^T L with
    L = [1 0 0 0; -2 1 0 0; 1 -2 1 0; 0 1 -2 1; 0 0 1 -2; 0 0 0 1] (K = 4), [-2 1; 1 -2] (K = 2), 1 (K = 1)."""
    LtL = np.array([[6, -4, 1, 0], [-4, 6, -4, 1], [1, -4, 6, -4], [0, 1, -4, 6]], float)
    np.testing.assert_allclose(calibration._calibration_regulariser(4, 1.0, 25), 25.0 * LtL, rtol=1e-6)
    np.testing.assert_allclose(calibration._calibration_regulariser(2, 2.0, 25), 2.0 * 2 * 25 / 4 * np.array([[5, -4], [-4, 5]]), rtol=1e-6)
    np.testing.assert_allclose(calibration._calibration_regulariser(1, 1.0, 25), [[25 / 4]], rtol=1e-6)


# ------------------------------------------------------------- the tuned preset
def _golden_script():
    """tests/data/make_fdl_golden.py, which made the golden images and defines their light fields and cases."""
    path = Path(__file__).parent / "data" / "make_fdl_golden.py"
    spec = importlib.util.spec_from_file_location("make_fdl_golden", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


_GOLDEN_SCRIPT = _golden_script()
#: fdl's images at GOLDEN_COMMIT, at its defaults GOLDEN_PARAMS (made by tests/data/make_fdl_golden.py).
GOLDEN = Path(__file__).parent / "data" / "fdl_golden.npz"
GOLDEN_COMMIT = _GOLDEN_SCRIPT.GOLDEN_COMMIT
#: fdl_tuned's defaults at GOLDEN_COMMIT (TUNED_PARAMS until `lfbench tune fdl_lambdas` chose (1, 1e-4) on the dev scenes).
GOLDEN_PARAMS = {"layer_source": "disparity", "lambdas": (0.01, 0.01)}
GOLDEN_CASES = _GOLDEN_SCRIPT.GOLDEN_CASES
_golden_lightfields = _GOLDEN_SCRIPT.golden_lightfields

# (mean, pixel (H // 3, W // 2, green), mean |horizontal difference|) of each image above at GOLDEN_COMMIT
# (rounded to 9 digits; recorded with the first golden images, within 2e-7 of those of GOLDEN).
FINGERPRINTS = [
    (0.538759839, 0.786269307, 0.037643367), (0.539151837, 0.645690799, 0.036489173),
    (0.539191795, 0.771038771, 0.042837478), (0.538486404, 0.743364811, 0.019800296),
    (0.535537936, 0.773497343, 0.037796289), (0.538760942, 0.775616944, 0.037518721),
    (0.538793973, 0.776572108, 0.037564058), (0.538711874, 0.761117041, 0.035665493),
    (0.538798581, 0.782506466, 0.039470181), (0.527516581, 0.709236741, 0.02787684),
    (0.528222896, 0.572128534, 0.038948095), (0.527063132, 0.712170124, 0.01580359),
    (0.519850998, 0.727790415, 0.030630372), (0.518226462, 0.65861237, 0.036235358),
    (0.502742321, 0.462214828, 0.116225012), (0.502764231, 0.466625482, 0.116115318),
]


@pytest.fixture(scope="module")
def tuned_images():
    lfs = _golden_lightfields()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # FocusOutsideRangeWarning, DegenerateLayersWarning, as make_fdl_golden.py
        return [lfbench.refocus(lfs[name], "fdl_tuned", **{**GOLDEN_PARAMS, **kw}) for name, kw in GOLDEN_CASES]


def test_tuned_preset_matches_the_fingerprints_of_the_golden_commit(tuned_images):
    """Every path of GOLDEN_COMMIT's defaults (layer range from the request, the light field or
    disparity_range; explicit layers; sRGB; no window; other lambdas; shaped apertures; off-grid
    centres; a 4x3 grid without disparity) against fingerprints of their images."""
    for (name, kw), img, want in zip(GOLDEN_CASES, tuned_images, FINGERPRINTS):
        a = img.astype(np.float64)
        H, W = a.shape[:2]
        got = (a.mean(), a[H // 3, W // 2, 1], np.abs(np.diff(a, axis=1)).mean())
        np.testing.assert_allclose(got, want, rtol=1e-5, err_msg=f"{name} {kw}")


def test_tuned_preset_is_bit_identical_to_the_golden_commit(monkeypatch):
    """fdl_tuned with TUNED_PARAMS and each case's parameters gives GOLDEN_COMMIT's fdl images bit for bit, on
    the numpy solve that made them (LFBENCH_JIT=0, as make_fdl_golden.py; the compiled one is held to it in
    test_jit.py)."""
    monkeypatch.setenv("LFBENCH_JIT", "0")
    golden = np.load(GOLDEN)
    assert str(golden["commit"]) == GOLDEN_COMMIT and len(golden.files) == len(GOLDEN_CASES) + 1
    lfs = _golden_lightfields()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        images = [lfbench.refocus(lfs[name], "fdl_tuned", **{**GOLDEN_PARAMS, **kw}) for name, kw in GOLDEN_CASES]
    for i, img in enumerate(images):
        assert img.dtype == golden[f"case{i}"].dtype and np.array_equal(golden[f"case{i}"], img), GOLDEN_CASES[i]


# ------------------------------------------------------------- layer source
def test_default_layers_ignore_the_request_disparity(monkeypatch):
    """The calibration reads the views only (the toolbox's reads no depth map): whatever the
    request's disparity, the default layers and image are the same; the tuned preset follows it."""
    calls = []

    def calibrated(views, view_coords, params, settings=fdl.TOOLBOX_CALIBRATION):
        calls.append(views.shape)
        return fdl.Calibration(np.linspace(-1.0, 1.0, params.n_layers), 1, True, np.zeros(1))

    monkeypatch.setattr(layers, "calibrate_layers", calibrated)  # where layer_disparities looks it up
    lf = two_plane_lightfield(3, 24, 1)
    wild = np.full((24, 24), 3.0, np.float32)
    for d in (None, wild):
        np.testing.assert_array_equal(fdl.layer_disparities(lf, fdl.FDLParams(), d), np.linspace(-1.0, 1.0, 20))
    a = lfbench.refocus(lf, "fdl", focus=0.5, aperture=1.0)
    b = lfbench.refocus(lf, "fdl", focus=0.5, aperture=1.0, disparity=wild)
    assert np.array_equal(a, b) and len(calls) == 4
    tuned = fdl.FDLParams(**fdl.TUNED_PARAMS)
    np.testing.assert_array_equal(fdl.layer_disparities(lf, tuned, wild), [3.0])
    np.testing.assert_allclose(fdl.layer_disparities(lf, tuned, lf.centre_disparity), np.linspace(-1.0, 1.0, 20))
    own = fdl.layer_disparities(lf, tuned)  # no map: the views' own range (a coarse plane sweep), not the truth
    assert own[0] <= -1.0 and own[-1] >= 1.0 and not np.allclose(own, np.linspace(-1.0, 1.0, 20))
    assert len(calls) == 4


# ------------------------------------------------------------- calibration
def _reference_objective(V, fy, fx, pos, D, R):
    """Eq. 5 frequency by frequency in float64: (sum_w |A Z - V|^2 + Z^H R Z, sum_w |A Z - V|^2) at the solved Z."""
    total = residual = 0.0
    for f in range(V.shape[0]):
        A = np.exp(2j * np.pi * np.outer(fy[f] * pos[:, 0] + fx[f] * pos[:, 1], D))
        Z = np.linalg.solve(A.conj().T @ A + R, A.conj().T @ V[f])
        r = A @ Z - V[f]
        residual += float(np.vdot(r, r).real)
        total += float(np.vdot(r, r).real + np.vdot(Z, R @ Z).real)
    return total, residual


@pytest.mark.parametrize("path", ["real", "complex", "general"])
def test_calibration_gradient_is_the_objectives(path):
    """The gradient of the fit (4 pi sum p Im(r conj(A Z))) against central differences of Eq. 5
    computed independently in float64, on each path: a symmetric grid (real A^H A), a separable
    asymmetric grid (complex A^H A), any positions (A in full).  Measured relative error 4e-8 to 3e-7
    (float32 inside); the residual agrees to 2e-8."""
    ii, jj = np.meshgrid(np.arange(3.0), np.arange(3.0), indexing="ij")
    coords = {"real": np.stack([ii, jj], -1), "complex": np.stack([ii**1.3, jj**1.2], -1),
              "general": np.stack([ii, jj], -1) + np.random.default_rng(2).uniform(-0.2, 0.2, (3, 3, 2))}[path]
    lf = lfbench.LightField(two_plane_lightfield(3, 16, 1).views, view_coords=coords)
    params = fdl.FDLParams(n_layers=5)
    pos = coords.reshape(-1, 2) - coords.reshape(-1, 2).mean(axis=0)
    data = calibration._calibration_data(lf.views, pos, params, fdl.TOOLBOX_CALIBRATION)
    assert (data.grid is not None, data.real_gram) == {"real": (True, True), "complex": (True, False), "general": (False, False)}[path]
    ids = np.random.default_rng(1).choice(data.index.size, 64, replace=False)
    D = np.array([-1.3, -0.4, 0.2, 0.9, 1.7])
    res, grad = calibration._calibration_fit(data, D, ids, gradient=True)
    V = data.spectra[data.index[ids]].astype(np.complex128)
    fy, fx, R = data.fy[ids], data.fx[ids], data.reg.astype(np.float64)
    h = 1e-5
    fd = np.array([(_reference_objective(V, fy, fx, data.pos, D + h * e, R)[0]
                    - _reference_objective(V, fy, fx, data.pos, D - h * e, R)[0]) / (2 * h) for e in np.eye(D.size)])
    assert np.linalg.norm(grad - fd) <= 1e-5 * np.linalg.norm(fd), (grad, fd)
    np.testing.assert_allclose(res, _reference_objective(V, fy, fx, data.pos, D, R)[1], rtol=1e-6)


def test_calibration_finds_both_planes_without_disparity():
    """The toolbox's calibration, its settings unchanged, on a two-plane light field given without
    disparity (5x5 at 24 px, planes at -1 and +1 px/view): a layer at each plane.

    Measured: nearest layers 0.007 and 0.034 px/view from the planes (tolerance 0.1), 204
    iterations, converged; the layers spread around the planes from -1.65 to 1.24 px/view and the
    three the views do not pull in stay near their start (2.9 to 4.2).  They fit the views better
    than uniform layers over the true range at the same lambdas: the centre view comes back at
    29.3 dB against 27.8 dB (interior; the hard edges of the square and of the textures cap both).
    """
    full = two_plane_lightfield(5, 24, 1)
    lf = lfbench.LightField(full.views)
    state = fdl.FDL().prepare(lf, None, fdl.FDLParams())
    d = state.disparities
    assert np.all(np.diff(d) >= 0) and d.size == 20
    for plane in (-1.0, 1.0):
        assert np.abs(d - plane).min() <= 0.1, (plane, d.round(3))
    assert d.min() <= -1.0 and (d >= 1.0).any()  # the layers span the scene's range [-1, 1]
    uniform = fdl.build_layers(lf.views, lf.view_coords, np.linspace(-1.0, 1.0, 20), fdl.FDLParams())
    m = 6
    got, flat = (psnr(fdl.render_layers(s, focus=0.0, radius=0.0, centre=(2.0, 2.0))[m:-m, m:-m], lf.centre[m:-m, m:-m])
                 for s in (state, uniform))
    assert got >= 28.5 and got >= flat + 0.5, (got, flat)


def test_calibrated_layers_give_a_constant_back_exactly():
    """Wherever the calibration puts the layers, a constant light field comes back exactly (the
    construction removes it first); the calibration itself sees it with its windowed border."""
    level = np.array([0.1, 0.5, 0.9], np.float32)
    lf = lfbench.LightField(np.broadcast_to(level, (5, 5, 24, 24, 3)).copy())
    cal = fdl.calibrate_layers(lf.views, lf.view_coords, fdl.FDLParams(), SHORT)
    assert cal.iterations == 35 and not cal.converged  # 25, then the mean of 10 more
    state = fdl.build_layers(lf.views, lf.view_coords, cal.disparities, fdl.FDLParams())
    for focus in (-1.0, 0.0, 0.6):
        for radius in (0.0, 1.0, 2.5):
            img = fdl.render_layers(state, focus=focus, radius=radius, centre=(2.0, 2.0))
            assert np.abs(img - level).max() <= 1e-5 * level.max()


def test_black_views_leave_the_layers_where_they_start():
    """All-zero views: every gradient is 0, so the toolbox's loop would run its 500 + 10 iterations
    without moving D; the result is returned at once, in px per view step (positions of range 2:
    here 2 view steps, so the start linspace(0, 10) is linspace(0, 10) px/view)."""
    lf = lfbench.LightField(np.zeros((3, 3, 16, 16, 3), np.float32))
    cal = fdl.calibrate_layers(lf.views, lf.view_coords, fdl.FDLParams())
    np.testing.assert_allclose(cal.disparities, np.linspace(0.0, 10.0, 20))
    assert cal.iterations == 510 and not cal.converged
    wide = lfbench.LightField(np.zeros((5, 5, 16, 16, 3), np.float32))  # 4 view steps: half the disparity
    np.testing.assert_allclose(fdl.calibrate_layers(wide.views, wide.view_coords, fdl.FDLParams()).disparities, np.linspace(0.0, 5.0, 20))


def test_calibration_refuses_what_it_cannot_use():
    one = lfbench.LightField(np.random.default_rng(0).random((1, 1, 16, 16, 3)).astype(np.float32))
    with pytest.raises(ValueError, match="two or more positions"):
        fdl.calibrate_layers(one.views, one.view_coords, fdl.FDLParams())
    with pytest.raises(ValueError, match="two or more positions"):
        lfbench.refocus(one, "fdl", focus=0.0, aperture=0.5)
    two = np.random.default_rng(0).random((3, 3, 16, 16, 2)).astype(np.float32)
    with pytest.raises(ValueError, match="1 or 3 channels"):
        fdl.calibrate_layers(two, lfbench.LightField(two[..., :1].repeat(3, -1)).view_coords, fdl.FDLParams())


def test_calibration_memory_is_within_the_builds_estimate():
    """The calibration's traced peak (luma views, their spectra, one batch) stays under the build's
    working_memory_bytes, which it checks first.  Measured peak / estimate: 0.42 (25 iterations)."""
    lf = lfbench.LightField(np.random.default_rng(0).random((5, 5, 64, 64, 3)).astype(np.float32))
    p = fdl.FDLParams()
    tracemalloc.start()
    try:
        fdl.calibrate_layers(lf.views, lf.view_coords, p, SHORT)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak <= fdl.working_memory_bytes(5, 5, 64, 64, 20, 3, p)
