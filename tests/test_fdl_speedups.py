"""FDL's compiled calibration fit (methods/fdl/calibration_kernel.py) against its numpy reference (``LFBENCH_JIT=0``)."""

from __future__ import annotations

import numpy as np
import pytest

from lfbench.evaluate.bench import ramp_lightfield, two_plane_lightfield
from lfbench.ops import jit

pytestmark = pytest.mark.skipif(jit.numba is None, reason="numba is not installed")


def _data(lf, n_layers: int = 20):
    from lfbench_methods import fdl
    from lfbench_methods.fdl import calibration

    coords = np.asarray(lf.view_coords, np.float64).reshape(-1, 2)
    pos = coords - coords.mean(axis=0)
    pos *= 2.0 / np.ptp(pos, axis=0).max()
    return calibration._calibration_data(lf.views, pos, fdl.FDLParams(n_layers=n_layers), fdl.TOOLBOX_CALIBRATION)


def test_sincos_is_the_float64_cosine_and_sine():
    """The branch-free sine and cosine of the compiled phases, over the phases a calibration meets (|x| <= 300)."""
    from lfbench_methods.fdl import calibration_kernel as ck

    x = np.concatenate([np.random.default_rng(0).uniform(-300, 300, 4000), np.arange(-8, 9) * np.pi / 4, [0.0]])
    cs = np.array([ck._sincos(float(v)) for v in x])
    assert np.abs(cs[:, 0] - np.cos(x)).max() <= 1e-12
    assert np.abs(cs[:, 1] - np.sin(x)).max() <= 1e-12


@pytest.mark.parametrize("make", [two_plane_lightfield, ramp_lightfield])
@pytest.mark.parametrize("gradient", [True, False])
def test_compiled_fit_equals_reference(make, gradient, reference):
    """Residual and gradient of Eq. 5 on a batch of 700 frequencies (not a multiple of the block) at layers
    spread over and beyond the scene: within float32 rounding of the reference's (measured 5e-8 and 2e-7)."""
    from lfbench_methods.fdl import calibration

    data = _data(make(5, 48, 2))
    assert data.grid is not None and data.real_gram
    ids = np.random.default_rng(1).choice(data.index.size, 700, replace=False)
    D = np.linspace(-3.0, 6.0, 20) + np.random.default_rng(2).normal(0, 0.1, 20)
    got = calibration._calibration_fit(data, D, ids, gradient)
    with reference:
        ref = calibration._calibration_fit(data, D, ids, gradient)
    assert abs(got[0] - ref[0]) <= 1e-5 * ref[0]
    if gradient:
        assert np.linalg.norm(got[1] - ref[1]) <= 1e-5 * np.linalg.norm(ref[1]), (got[1], ref[1])
    else:
        assert got[1] is None and ref[1] is None


def test_compiled_fit_hands_unfactorisable_grams_to_the_reference(reference):
    """A regulariser that makes every Gram indefinite: each frequency goes to the reference's LU, so both agree."""
    from dataclasses import replace

    from lfbench_methods.fdl import calibration, calibration_kernel

    data = _data(two_plane_lightfield(3, 24, 1), n_layers=4)
    data = replace(data, reg=data.reg - np.float32(1e4) * np.eye(4, dtype=np.float32))
    ids = np.arange(100)
    V = data.spectra[data.index[ids]]
    _, _, failed = calibration_kernel.fit_grid_real(V, (data.fy[ids], data.fx[ids]), data.grid, np.linspace(-1, 1, 4),
                                                    data.reg, True)
    assert failed.size == ids.size
    got = calibration._calibration_fit(data, np.linspace(-1, 1, 4), ids, True)
    with reference:
        ref = calibration._calibration_fit(data, np.linspace(-1, 1, 4), ids, True)
    assert abs(got[0] - ref[0]) <= 1e-6 * abs(ref[0])
    assert np.allclose(got[1], ref[1], rtol=1e-5, atol=1e-6 * np.abs(ref[1]).max())


@pytest.mark.parametrize("make", [two_plane_lightfield, ramp_lightfield])
def test_compiled_calibration_finds_the_references_layers(make, reference):
    """The whole calibration (toolbox settings, 5x5 views of 32 px, the planes or the ramp at +-2 px/view)
    on the compiled fit finds the reference's 20 layers within 0.05 px/view (measured: 4e-5 and 4e-6 px/view,
    the same 190 and 164 iterations)."""
    from lfbench_methods import fdl

    lf = make(5, 32, 2)
    got = fdl.calibrate_layers(lf.views, lf.view_coords, fdl.FDLParams())
    with reference:
        ref = fdl.calibrate_layers(lf.views, lf.view_coords, fdl.FDLParams())
    assert np.abs(got.disparities - ref.disparities).max() <= 0.05, (got.disparities, ref.disparities)
    assert np.ptp(ref.disparities) > 2.0  # the layers moved (the comparison is not of two starts)


def test_gram_rows_halve_only_exactly_symmetric_positions(reference):
    """gram_rows: positions with pos[n - 1 - i] == -pos[i] bit for bit give the first half of the rows (weight 2,
    the centre 1); positions 1e-12 off that get every row with weight 1.  The fit agrees with the reference
    on both (residual and gradient within float32 rounding, as test_compiled_fit_equals_reference)."""
    from lfbench_methods.fdl import calibration, calibration_kernel as ck

    rows, w = ck.gram_rows(np.array([-1.0, -0.5, 0.0, 0.5, 1.0]))
    assert rows.tolist() == [0, 1, 2] and w.tolist() == [2.0, 2.0, 1.0]
    rows, w = ck.gram_rows(np.array([-1.5, -0.5, 0.5, 1.5]))
    assert rows.tolist() == [0, 1] and w.tolist() == [2.0, 2.0]
    rows, w = ck.gram_rows(np.array([-1.0, 0.0, 1.0 + 1e-12]))
    assert rows.tolist() == [0, 1, 2] and w.tolist() == [1.0, 1.0, 1.0]
    data = _data(ramp_lightfield(5, 48, 2))
    ids = np.random.default_rng(3).choice(data.index.size, 300, replace=False)
    D = np.linspace(-4.0, 5.0, 20)
    u, t = data.grid
    for grid in ((u, t), (u * (1 + 1e-12 * np.arange(u.size)), t)):  # symmetric, then not exactly
        from dataclasses import replace

        d = replace(data, grid=grid)
        got = calibration._calibration_fit(d, D, ids, True)
        with reference:
            ref = calibration._calibration_fit(d, D, ids, True)
        assert abs(got[0] - ref[0]) <= 1e-5 * ref[0]
        assert np.linalg.norm(got[1] - ref[1]) <= 1e-5 * np.linalg.norm(ref[1])
