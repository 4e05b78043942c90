"""FDL's compiled solve (methods/fdl/solve.py) and render (methods/fdl/render.py) against their numpy references (``LFBENCH_JIT=0``)."""

from __future__ import annotations

import numpy as np
import pytest

from lfbench.ops import jit

pytestmark = pytest.mark.skipif(jit.numba is None, reason="numba is not installed")


def _small_real_layer_system(lambdas, *, n_layers: int, seed: int, grid=(3, 3)):
    """FDL's Eq. 2 system (real Gram) for S x T random views of 24^2 px padded by 4: (system, spectra, frame)."""
    from lfbench_methods import fdl
    from lfbench_methods.fdl import solve, spectra

    S, T = grid
    views = np.random.default_rng(seed).random((S * T, 24, 24, 3), np.float32)
    frame = spectra.Frame.padded(24, 24, 4)
    spec = spectra.view_spectra(views, frame, np.zeros(3, np.float32), fdl.FDLTunedParams())
    u = np.array([[i - (S - 1) / 2, j - (T - 1) / 2] for i in range(S) for j in range(T)])
    return solve.layer_system(np.linspace(-1, 1, n_layers), u, (S, T), frame, lambdas), spec, frame


def test_fdl_view_pairs_of_a_grid_and_of_views_that_do_not_pair():
    """view_pairs: on a 3x4 grid centred on the origin, opp and flip map each view to the view at -pos and at
    (-u, t), half holds one view of each pair and there is no centre; a 3x3 grid has its centre; shifted
    positions and a repeated view do not pair."""
    from lfbench_methods.fdl import solve

    pos = np.array([[i - 1.0, j - 1.5] for i in range(3) for j in range(4)])
    half, opp, flip, centre = solve.view_pairs(pos)
    assert np.array_equal(pos[opp], -pos) and np.array_equal(pos[flip], pos * [-1, 1]) and centre == -1
    assert half.size == 6 and np.union1d(half, opp[half]).size == 12
    pos3 = np.array([[i - 1.0, j - 1.0] for i in range(3) for j in range(3)])
    assert solve.view_pairs(pos3)[3] == 4 and solve.view_pairs(pos3)[0].size == 4
    assert solve.view_pairs(pos + [0.1, 0.0]) is None
    assert solve.view_pairs(np.vstack([pos3, pos3[:1]])) is None


@pytest.mark.parametrize("paired", [True, False])
def test_fdl_compiled_solve_falls_back_where_the_gram_is_not_positive_definite(paired):
    """Frequencies whose Gram does not factorise are solved by the reference's LU (exactly), the rest by Cholesky:
    with A^H V over pairs of opposite views (the views pair about the origin) and view by view."""
    import dataclasses

    from lfbench_methods.fdl import solve

    # the toolbox's lambdas: well conditioned, so both solves agree closely
    system, spec, frame = _small_real_layer_system((1.0, 0.1), n_layers=5, seed=3)
    assert system.gram == "real" and system.pairs is not None
    if not paired:
        system = dataclasses.replace(system, pairs=None)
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


@pytest.mark.parametrize("paired,grid", [(True, (3, 3)), (True, (2, 4)), (False, (3, 3))])
@pytest.mark.parametrize("lambdas", [(1e-6, 0.0), (0.01, 0.01), (1.0, 0.1)])
def test_fdl_compiled_solve_is_as_accurate_as_the_reference_when_ill_conditioned(lambdas, paired, grid):
    """Near-singular Grams (a ridge of 1e-6) amplify float32 rounding of A^H V; both solves then differ from
    each other, so each is held to a float64 solve: the compiled one within 1.5x of the reference's error
    (A^H V over pairs of opposite views, with and without a view on the origin, and view by view)."""
    import dataclasses

    from lfbench_methods.fdl import solve

    K = 5
    system, spec, frame = _small_real_layer_system(lambdas, n_layers=K, seed=5, grid=grid)
    assert system.gram == "real" and system.pairs is not None
    if not paired:
        system = dataclasses.replace(system, pairs=None)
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


# JINC_STEP for each compiled path at these sizes: 1/64 puts the largest jinc argument within fewer Hermite nodes
# than there are folded frequencies (the fused kernel; interpolation error h^4 / 384 (2 pi)^4 / 8 = 3e-8),
# 1e-12 needs more (the jinc of every layer tabulated first)
_JINC_STEPS = {"hermite": 1 / 64, "table": 1e-12}


@pytest.mark.parametrize("path", sorted(_JINC_STEPS))
@pytest.mark.parametrize("size,channels", _RENDER_SIZES)
def test_fdl_compiled_render_equals_reference(size, channels, path, reference, monkeypatch):
    """Eq. 4's layer sum for a disk (the jinc on half the rows, the compiled sum) against the batched product,
    within float32 rounding of a reordered sum (the reference's BLAS may sum in another order; measured: RGB
    bit-identical, grey 1.2e-7) and of the Hermite jinc: odd and even padded heights (the row fold), grey
    and RGB, a focus on a layer (weight 1), and a centre off the origin (the reference runs there on both
    paths); both compiled paths (the jinc from a Hermite table in the sum, or tabulated per layer first)."""
    from lfbench_methods import fdl
    from lfbench_methods.fdl import render

    monkeypatch.setattr(render, "JINC_STEP", _JINC_STEPS[path])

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


def test_fdl_compiled_render_at_the_default_jinc_step_equals_reference(reference):
    """At the default JINC_STEP and a frame large enough for the fused Hermite kernel (asserted), RGB and an
    aperture whose layers' jinc arguments reach far along the table, the image within 1e-6 of the reference."""
    from lfbench_methods import fdl
    from lfbench_methods.fdl import render, spectra

    rng = np.random.default_rng(4)
    H, W = 44, 51
    views = rng.random((3, 3, H, W, 3), dtype=np.float32)
    coords = np.stack(np.meshgrid(np.arange(3), np.arange(3), indexing="ij"), -1).astype(np.float64)
    d = np.linspace(-1.0, 1.0, 6)
    state = fdl.build_layers(views, coords, d, fdl.FDLTunedParams(pad=3))
    focus, radius = 0.3, 1.5
    f = spectra.Frame.padded(H, W, 3)
    nodes = np.ceil(np.hypot(0.5, 0.5) * np.abs(focus - d).max() * radius / render.JINC_STEP) + 2
    assert nodes <= (f.Hp // 2 + 1) * f.Wr  # the fused kernel runs
    got = fdl.render_layers(state, focus=focus, radius=radius, centre=state.origin)
    with reference:
        ref = fdl.render_layers(state, focus=focus, radius=radius, centre=state.origin)
    assert np.abs(got - ref).max() <= 1e-6 and np.abs(ref).max() > 0.1


@pytest.mark.parametrize("pad,window,color_space,block", [(3, "hann", "linear", 256 * 2**20), (25, "hann", "srgb", 1),
                                                          (4, "none", "linear", 30000)])
def test_fdl_compiled_view_spectra_equal_reference(pad, window, color_space, block, reference):
    """V of Eq. 1 by the compiled pad-and-window pass and the contiguous rfft2 against np.pad and the strided
    rfft2: equal to float32 rounding of the transforms (measured: bit-identical), with a pad wider than the
    image (np.pad's repeated reflection), sRGB, no window, and chunks of one view and of several."""
    from lfbench_methods import fdl
    from lfbench_methods.fdl import spectra

    views = np.random.default_rng(6).random((5, 12, 17, 3), dtype=np.float32)
    frame = spectra.Frame.padded(12, 17, pad)
    params = fdl.FDLTunedParams(pad=pad, window=window, color_space=color_space, max_block_bytes=block)
    mean = spectra.view_mean(views, color_space)
    got = spectra.view_spectra(views, frame, mean, params)
    with reference:
        ref = spectra.view_spectra(views, frame, mean, params)
    assert got.shape == ref.shape == (frame.Hp, frame.Wr, 5, 3)
    assert np.abs(got - ref).max() <= 1e-6 * np.abs(ref).max()


def test_fdl_real_gram_factors_are_the_complex_ones_real_part():
    """On positions symmetric about the origin, layer_system sums only the cosines of the Gram factors: the same
    float64 values, bit for bit, as the real part of the complex sums; positions that are not symmetric keep
    the complex factors ("complex" Gram)."""
    from lfbench_methods.fdl import solve, spectra

    frame = spectra.Frame.padded(20, 22, 3)
    d = np.linspace(-1.5, 2.0, 6)
    pos = np.array([[i - 1.0, j - 1.5] for i in range(3) for j in range(4)])
    system = solve.layer_system(d, pos, (3, 4), frame, (1.0, 0.1))
    assert system.gram == "real" and system.Gy.dtype == np.float64
    assert np.array_equal(system.Gy, solve._gram_axis(system.fy, np.array([-1.0, 0.0, 1.0]), d).real)
    assert np.array_equal(system.Gx, solve._gram_axis(system.fx, np.array([-1.5, -0.5, 0.5, 1.5]), d).real)
    assert solve.symmetric_about_zero(np.array([1.0, -1.0, 0.0])) and not solve.symmetric_about_zero(np.array([-1.0, 1.1]))
    shifted = solve.layer_system(d, pos + [0.25, 0.0], (3, 4), frame, (1.0, 0.1))
    assert shifted.gram == "complex" and np.iscomplexobj(shifted.Gy)
