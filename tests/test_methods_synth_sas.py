"""synth_sas: shift-and-sum over a grid densified by view synthesis, against sas on the full grid."""

from __future__ import annotations

import tracemalloc
import warnings

import numpy as np
import pytest

import lfbench
from lfbench.core.imaging import psnr
from lfbench.evaluate.bench import ramp_lightfield, two_plane_lightfield
from lfbench.ops import jit
from lfbench.ops.view_synthesis import SourceView, bilinear_sample, surrounding_views, synthesise_view

CROP = slice(8, -8)  # synthesised views clamp at the frame where the real ones see past it


@pytest.fixture(scope="module")
def two_plane():
    """A textured square at d = +1 over a background at d = -1 (full grid), and the grid subsampled by 2."""
    full = two_plane_lightfield(9, 128, 1)
    return full, full.subsample(2)


def _scores(full, sub, focus_full, **params):
    """PSNR of synth_sas and of sas on the sparse grid against sas on the full 9x9 grid (rho_A 4 = 2 sparse)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", lfbench.FocusOutsideRangeWarning)
        ref = lfbench.refocus(full, "sas", focus=focus_full, aperture=4.0)
        synth = lfbench.refocus(sub, "synth_sas", focus=2 * focus_full, aperture=2.0, **params)
        sparse = lfbench.refocus(sub, "sas", focus=2 * focus_full, aperture=2.0)
    return psnr(synth[CROP, CROP], ref[CROP, CROP]), psnr(sparse[CROP, CROP], ref[CROP, CROP])


@pytest.mark.parametrize("focus_full", [0.0, 0.3, -1.0])
def test_matches_sas_on_the_full_grid_and_beats_sparse_sas(two_plane, focus_full):
    full, sub = two_plane
    synth, sparse = _scores(full, sub, focus_full)
    # Measured: 185-187 dB (every synthesis shift is an integer here: exact but for float rounding);
    # sas on the sparse grid 37-42 dB (the aliased copies of both planes).
    assert synth >= 35
    assert synth >= 60
    assert synth >= sparse + 15


def test_the_visibility_test_is_what_handles_the_occlusion(two_plane):
    full, sub = two_plane
    synth, _ = _scores(full, sub, 0.3)
    blind, _ = _scores(full, sub, 0.3, visibility_tolerance=100.0)  # every source counted everywhere
    # Measured: 185 dB vs 47 dB (the occluder's colour blended into the disoccluded background).
    assert blind < synth - 20


def test_off_grid_refocus_position(two_plane):
    full, sub = two_plane
    ref = lfbench.refocus(full, "sas", focus=0.3, aperture=2.0, centre=(3, 4))
    got = lfbench.refocus(sub, "synth_sas", focus=0.6, aperture=1.0, centre=(1.5, 2), disparity=2 * full.disparity[3, 4])
    sparse = lfbench.refocus(sub, "sas", focus=0.6, aperture=1.0, centre=(1.5, 2))
    # Measured: 188 dB vs 31 dB.
    assert psnr(got[CROP, CROP], ref[CROP, CROP]) >= 60 > psnr(sparse[CROP, CROP], ref[CROP, CROP]) + 15


def test_synthesised_view_is_the_missing_view(two_plane):
    """The view half-way between sparse views (1, 0) and (1, 1) is view (2, 1) of the full grid."""
    full, sub = two_plane
    p = np.array([1.0, 0.5])
    sources = [SourceView(sub.views[q], sub.disparity[q], tuple(p - q), w) for q, w in surrounding_views(p, sub.grid_shape)]
    assert len(sources) == 2
    view = synthesise_view(2 * full.disparity[2, 1], sources, tolerance=0.5)
    assert np.abs(view[CROP, CROP] - full.views[2, 1][CROP, CROP]).max() < 1e-5


def test_surrounding_views_and_bilinear_sample():
    assert surrounding_views((2, 3), (5, 5)) == [((2, 3), 1.0)]
    assert surrounding_views((4, 4), (5, 5)) == [((4, 4), 1.0)]
    four = dict(surrounding_views((1.25, 2.5), (5, 5)))
    assert four == pytest.approx({(1, 2): 0.375, (1, 3): 0.375, (2, 2): 0.125, (2, 3): 0.125})
    with pytest.raises(ValueError, match="outside the 5x5 grid"):
        surrounding_views((4.5, 0), (5, 5))
    img = np.arange(12, dtype=np.float32).reshape(3, 4)  # I(y, x) = 4 y + x: bilinear is exact inside
    got = bilinear_sample(img, np.array([[0.5, 1.75, -3.0]]), np.array([[2.25, 0.0, 9.0]]))
    assert got == pytest.approx(np.array([[4.25, 7.0, 3.0]]))  # the last one clamped to the corner (0, 3)


def test_density_one_is_sas():
    lf = two_plane_lightfield(5, 48, 1)  # no disparity_scale in meta: taken as dense
    a = lfbench.refocus(lf, "synth_sas", focus=0.3, aperture=2.0)
    b = lfbench.refocus(lf, "sas", focus=0.3, aperture=2.0)
    assert np.allclose(a, b, atol=1e-6)
    c = lfbench.refocus(lf, "synth_sas", focus=0.3, aperture=2.0, density=2)
    assert np.abs(c - b).max() > 1e-3  # an explicit density synthesises


def test_constant_field_comes_back_constant():
    rng = np.random.default_rng(3)
    disp = rng.uniform(-3, 3, (5, 5, 40, 40)).astype(np.float32)
    lf = lfbench.LightField.from_arrays(np.full((5, 5, 40, 40, 3), 0.37, np.float32), disparity=disp)
    for density, focus in ((2, 0.0), (3, 1.3)):
        img = lfbench.refocus(lf, "synth_sas", focus=focus, aperture=2.0, density=density)
        assert np.abs(img / 0.37 - 1).max() < 1e-5


def test_finite_on_random_input():
    rng = np.random.default_rng(4)
    lf = lfbench.LightField.from_arrays(rng.random((3, 3, 32, 32, 3), dtype=np.float32),
                                        disparity=rng.normal(0, 4, (32, 32)).astype(np.float32))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", lfbench.FocusOutsideRangeWarning)
        img = lfbench.refocus(lf, "synth_sas", focus=-2.7, aperture=1.5, density=4, aperture_shape="polygon", blades=5)
    assert img.shape == (32, 32, 3) and img.dtype == np.float32 and np.isfinite(img).all()
    assert 0 <= img.min() and img.max() <= 1  # a mean of bilinear samples of [0, 1] images


def _peak_bytes(lf, **params) -> int:
    tracemalloc.start()
    try:
        lfbench.refocus(lf, "synth_sas", focus=0.6, aperture=2.0, **params)
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def test_memory_does_not_grow_with_the_dense_grid():
    lf = two_plane_lightfield(9, 64, 1).subsample(2)
    lfbench.refocus(lf, "synth_sas", focus=0.6, aperture=1.0)  # imports and caches out of the measurement
    view_bytes = 64 * 64 * 3 * 4
    at2, at4 = _peak_bytes(lf, density=2), _peak_bytes(lf, density=4)  # 49 and 197 lattice views in the aperture
    # Measured: 28 and 31 views' worth (one synthesis's buffers, the input views' own disparity maps);
    # storing the lattice views would add 49 and 197.
    assert at4 < 1.3 * at2
    assert at4 < 197 * view_bytes / 4


@pytest.mark.parametrize("params, field", [
    ({"density": 0}, "density"), ({"density": 1.5}, "density"), ({"density": True}, "density"),
    ({"density": 17}, "density"), ({"visibility_tolerance": 0}, "visibility_tolerance"),
    ({"visibility_tolerance": float("nan")}, "visibility_tolerance"), ({"interpolation": "cubic"}, "interpolation"),
    ({"border": "wrap"}, "border"), ({"aperture_shape": "star"}, "aperture_shape"),
])
def test_refuses_bad_parameters(params, field):
    lf = two_plane_lightfield(3, 24, 1)
    with pytest.raises(ValueError, match=field):
        lfbench.refocus(lf, "synth_sas", focus=0.0, aperture=1.0, **params)


def test_refuses_what_it_cannot_work_on():
    lf = two_plane_lightfield(3, 24, 1)
    jittered = np.stack(np.meshgrid(np.arange(3.0), np.arange(3.0), indexing="ij"), axis=-1)
    jittered[1, 2, 1] += 0.3
    odd = lfbench.LightField(lf.views, disparity=lf.disparity, view_coords=jittered)
    with pytest.raises(ValueError, match="view_coords"):
        lfbench.refocus(odd, "synth_sas", focus=0.0, aperture=1.0)
    bad_meta = lfbench.LightField(lf.views, disparity=lf.disparity, meta={"disparity_scale": 2.5})
    with pytest.raises(ValueError, match="density"):
        lfbench.refocus(bad_meta, "synth_sas", focus=0.0, aperture=1.0)
    with pytest.raises(ValueError, match="disparity"):
        lfbench.refocus(lfbench.LightField(lf.views), "synth_sas", focus=0.0, aperture=1.0)


@pytest.mark.skipif(not jit.enabled(), reason="the compiled kernels need numba (and LFBENCH_JIT != 0)")
@pytest.mark.parametrize("scene, kwargs", [
    ("two_plane", {"focus": 0.6, "aperture": 2.0}),  # integer synthesis shifts, an occlusion edge
    ("ramp", {"focus": 0.41, "aperture": 2.0}),  # fractional shifts everywhere
    ("two_plane", {"focus": -0.3, "aperture": 1.0, "centre": (1.5, 2.0)}),  # off-grid: the own maps warped too
    ("ramp", {"focus": 1.1, "aperture": 2.0, "density": 3, "visibility_tolerance": 0.05}),  # holes of every source
])
def test_compiled_equals_the_numpy_reference(scene, kwargs, reference, monkeypatch):
    """The compiled synthesis on threads gives what the numpy references on one thread give, to the last bit."""
    full = two_plane_lightfield(9, 48, 1)
    lf = full.subsample(2) if scene == "two_plane" else ramp_lightfield(5, 48, 1)
    if "centre" in kwargs:  # sparse (1.5, 2) is full (3, 4): its map, in px per sparse view step
        kwargs = {**kwargs, "disparity": 2 * full.disparity[3, 4]}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", lfbench.FocusOutsideRangeWarning)
        with reference:
            ref = lfbench.refocus(lf, "synth_sas", **kwargs)
        monkeypatch.setattr(jit, "threads", lambda: 3)  # more threads than views in a batch
        got = lfbench.refocus(lf, "synth_sas", **kwargs)
    assert np.array_equal(got, ref)
