"""FDL's compiled solve (methods/fdl/solve.py) and render (methods/fdl/render.py) against their numpy references (``LFBENCH_JIT=0``)."""

from __future__ import annotations

import numpy as np
import pytest

from lfbench.ops import jit

pytestmark = pytest.mark.skipif(jit.numba is None, reason="numba is not installed")


def _small_real_layer_system(lambdas, *, n_layers: int, seed: int):
    """FDL's Eq. 2 system (real Gram) for 3x3 random views of 24^2 px padded by 4: (system, spectra, frame)."""
    from lfbench_methods import fdl
    from lfbench_methods.fdl import solve, spectra

    S = T = 3
    views = np.random.default_rng(seed).random((S * T, 24, 24, 3), np.float32)
    frame = spectra.Frame.padded(24, 24, 4)
    spec = spectra.view_spectra(views, frame, np.zeros(3, np.float32), fdl.FDLTunedParams())
    u = np.array([[i - 1.0, j - 1.0] for i in range(S) for j in range(T)])
    return solve.layer_system(np.linspace(-1, 1, n_layers), u, (S, T), frame, lambdas), spec, frame


def test_fdl_compiled_solve_falls_back_where_the_gram_is_not_positive_definite():
    """Frequencies whose Gram does not factorise are solved by the reference's LU (exactly), the rest by Cholesky."""
    from lfbench_methods.fdl import solve

    # the toolbox's lambdas: well conditioned, so both solves agree closely
    system, spec, frame = _small_real_layer_system((1.0, 0.1), n_layers=5, seed=3)
    assert system.gram == "real"
    ref = np.zeros((frame.Hp, frame.Wr, 5, 3), np.complex64)
    got = np.zeros_like(ref)
    solve.solve_rows_real(system, spec, ref, 0, system.n_rows)
    solve.solve_rows_real_compiled(system, spec, got, 0, system.n_rows)
    assert np.abs(got - ref).max() <= 1e-5 * np.abs(ref).max()
    # a Gram that is not positive definite at two frequencies of rows 2 and 5: those rows go to LU
    bad = np.zeros((system.n_rows, frame.Wr, 5))
    bad[2, 3, 1] = bad[5, 0, 0] = -1e6
    gamma = system.gamma
    object.__setattr__(system, "gamma", lambda a, b: gamma(a, b) + bad[a:b])
    ref_bad = np.zeros_like(ref)
    got_bad = np.zeros_like(ref)
    solve.solve_rows_real(system, spec, ref_bad, 0, system.n_rows)
    solve.solve_rows_real_compiled(system, spec, got_bad, 0, system.n_rows)
    rows = [2, 5, frame.Hp - 2, frame.Hp - 5]  # and their mirrors
    assert np.array_equal(got_bad[rows], ref_bad[rows])
    others = np.setdiff1d(np.arange(frame.Hp), rows)
    assert np.array_equal(got_bad[others], got[others])


@pytest.mark.parametrize("lambdas", [(1e-6, 0.0), (0.01, 0.01), (1.0, 0.1)])
def test_fdl_compiled_solve_is_as_accurate_as_the_reference_when_ill_conditioned(lambdas):
    """Near-singular Grams (a ridge of 1e-6) amplify float32 rounding of A^H V; both solves then differ from
    each other, so each is held to a float64 solve: the compiled one within 1.5x of the reference's error."""
    from lfbench_methods.fdl import solve

    K = 5
    system, spec, frame = _small_real_layer_system(lambdas, n_layers=K, seed=5)
    ref = np.zeros((frame.Hp, frame.Wr, K, 3), np.complex64)
    got = np.zeros_like(ref)
    solve.solve_rows_real(system, spec, ref, 0, system.n_rows)
    solve.solve_rows_real_compiled(system, spec, got, 0, system.n_rows)
    truth = np.zeros(ref.shape, np.complex128)
    for i in range(system.n_rows):
        G = system.Gy[i, None] * system.Gx[None]
        G.reshape(frame.Wr, K * K)[:, :: K + 1] += system.gamma(i, i + 1)[0]
        for ys in {i, (-i) % frame.Hp}:
            r = (system.EyH[ys, None].astype(np.complex128) * system.ExH[None]) @ spec[ys].astype(np.complex128)
            truth[ys] = np.linalg.solve(G, r.real) + 1j * np.linalg.solve(G, r.imag)

    def err(x):  # on the sum over layers, what a refocus through the whole aperture sees
        return float(np.abs((x - truth).sum(axis=2)).max())

    assert err(got) <= 1.5 * err(ref) + 1e-6 * np.abs(truth.sum(axis=2)).max()


_RENDER_SIZES = [((18, 23), 3), ((21, 26), 1), ((26, 19), 3), ((19, 19), 1)]


@pytest.mark.parametrize("size,channels", _RENDER_SIZES)
def test_fdl_compiled_render_equals_reference(size, channels, reference):
    """Eq. 4's layer sum for a disk (the jinc on half the rows, the compiled sum) against the batched product,
    within float32 rounding of a reordered sum (the reference's BLAS may sum in another order; measured: RGB
    bit-identical, grey 1.2e-7): odd and even padded heights (the row fold), grey and RGB, a focus on a
    layer (weight 1), and a centre off the origin (the reference runs there on both paths)."""
    from lfbench_methods import fdl

    rng = np.random.default_rng(3)
    S = T = 3
    H, W = size
    views = rng.random((S, T, H, W, channels), dtype=np.float32)
    coords = np.stack(np.meshgrid(np.arange(S), np.arange(T), indexing="ij"), -1).astype(np.float64)
    p = fdl.FDLTunedParams(pad=3)
    d = np.linspace(-1.0, 1.0, 6)
    state = fdl.build_layers(views, coords, d, p)
    for focus, radius, centre in [(0.37, 1.0, state.origin), (d[2], 0.8, state.origin), (0.1, 1.0, state.origin + 0.5)]:
        got = fdl.render_layers(state, focus=focus, radius=radius, centre=centre)
        with reference:
            ref = fdl.render_layers(state, focus=focus, radius=radius, centre=centre)
        assert np.abs(got - ref).max() <= 1e-6, focus
        assert got.shape == (H, W, channels) and np.abs(ref).max() > 0.1


def test_fdl_padded_heights_of_both_parities_are_tested():
    """The render test above must see an odd and an even padded height (the row fold differs)."""
    from lfbench_methods.fdl import spectra

    heights = {spectra.Frame.padded(h, w, 3).Hp % 2 for (h, w), _ in _RENDER_SIZES}
    assert heights == {0, 1}
