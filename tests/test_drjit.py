"""Shift-and-sum in one Dr.Jit kernel (lfbench.ops.drjit_sum, sas backend="drjit") and the filter's one pass
(lfbench.ops.drjit_layers, spatio_angular backend="drjit") against the numpy path.

On this machine the kernels run on Dr.Jit's LLVM backend (the CPU; .ci/bootstrap installs the
libLLVM it needs); the CUDA test runs only where a GPU is present.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import lfbench
from lfbench.ops import drjit_sum
from lfbench.ops.shift import sample_shifted
from tests.conftest import plane_lightfield


def _numpy_mean(views, shifts, interpolation, border):
    acc = np.zeros(views.shape[1:], np.float64)
    for v, (dy, dx) in zip(views, shifts):
        img = v[..., 0] if v.shape[-1] == 1 else v
        s = sample_shifted(img, dy, dx, interpolation=interpolation, border=border)
        acc += s[..., None] if v.shape[-1] == 1 else s
    return acc / len(views)


def test_the_llvm_backend_works_here():
    assert drjit_sum.variants()["llvm"] == "ok"


@pytest.mark.parametrize("interpolation", drjit_sum.INTERPOLATIONS)
@pytest.mark.parametrize("border", drjit_sum.BORDERS)
@pytest.mark.parametrize("shape", [(5, 37, 29, 3), (9, 20, 33, 1)])
def test_shift_mean_equals_the_numpy_shifts(interpolation, border, shape):
    """Random shifts, integer and half-integer ones (nearest's tie goes up) and one past the image."""
    rng = np.random.default_rng(sum(shape))
    views = rng.random(shape, dtype=np.float32)
    shifts = rng.uniform(-4, 4, (shape[0], 2))
    shifts[0], shifts[1], shifts[2] = (0, 0), (2, -1), (0.5, -1.5)
    shifts[3] = (shape[1] + 3.25, -0.75)  # every tap of this view is outside: edge clamps, zero drops it
    got = drjit_sum.shift_mean(views, np.arange(shape[0]), shifts, interpolation=interpolation, border=border)
    want = _numpy_mean(views, shifts, interpolation, border)
    assert got.dtype == np.float32 and got.shape == shape[1:]
    assert np.abs(got - want).max() <= 1e-5
    assert np.abs(want).max() > 0.1


def test_shift_mean_takes_the_named_views_only():
    rng = np.random.default_rng(4)
    views = rng.random((6, 16, 12, 3), dtype=np.float32)
    shifts = np.array([(0.3, 1.2), (-2.0, 0.0)])
    got = drjit_sum.shift_mean(views, [4, 1], shifts)
    want = _numpy_mean(views[[4, 1]], shifts, "bilinear", "edge")
    assert np.abs(got - want).max() <= 1e-6
    with pytest.raises(ValueError, match="index and shifts"):
        drjit_sum.shift_mean(views, [6], shifts[:1])
    with pytest.raises(ValueError, match="index and shifts"):
        drjit_sum.shift_mean(views, [0, 1], shifts[:1])


def test_one_compiled_kernel_serves_any_number_of_views():
    """The shifts and the view count are data: a second call with other values reuses the compiled kernel."""
    import drjit as dr

    views = np.random.default_rng(5).random((9, 24, 20, 3), dtype=np.float32)
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    try:
        drjit_sum.shift_mean(views, np.arange(9), np.full((9, 2), 0.37))
        dr.kernel_history()  # the first call's kernels (compiled or cached), cleared
        drjit_sum.shift_mean(views, np.arange(5), np.full((5, 2), -1.61))
        jit = [k for k in dr.kernel_history() if str(k["type"]).endswith("JIT")]
    finally:
        dr.set_flag(dr.JitFlag.KernelHistory, False)
    assert len(jit) == 1 and jit[0]["cache_hit"]


@pytest.mark.parametrize("changes", [dict(), dict(interpolation="nearest"), dict(border="zero"),
                                     dict(aperture_shape="polygon", blades=5, rotation=0.3)])
@pytest.mark.parametrize("focus", [0.0, 0.41, -1.3])
def test_sas_on_drjit_equals_sas_on_numpy(changes, focus):
    lf = plane_lightfield(S=5, T=5, H=40, W=44, d=0.9)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        want = lfbench.refocus(lf, "sas", focus=focus, aperture=2.0, **changes)
        got = lfbench.refocus(lf, "sas", focus=focus, aperture=2.0, backend="drjit", **changes)
    assert got.dtype == np.float32 and np.abs(got - want).max() <= 1e-4


def test_sas_drjit_refuses_what_it_does_not_compute():
    lf = plane_lightfield(S=3, T=3, H=16, W=16)
    with pytest.raises(ValueError, match="backend='drjit' computes interpolation bilinear or nearest"):
        lfbench.refocus(lf, "sas", focus=0.0, aperture=1.0, backend="drjit", interpolation="fourier")
    with pytest.raises(ValueError, match="border"):
        lfbench.refocus(lf, "sas", focus=0.0, aperture=1.0, backend="drjit", border="reflect")
    with pytest.raises(ValueError, match="backend"):
        lfbench.refocus(lf, "sas", focus=0.0, aperture=1.0, backend="opencl")


def test_a_backend_that_does_not_work_is_named(monkeypatch):
    monkeypatch.setenv(drjit_sum.ENV, "metal")
    with pytest.raises(ValueError, match="LFBENCH_DRJIT must be one of llvm, cuda"):
        drjit_sum.backend()
    if drjit_sum.variants()["cuda"] != "ok":
        monkeypatch.setenv(drjit_sum.ENV, "cuda")
        with pytest.raises(ValueError, match="LFBENCH_DRJIT=cuda: .*CUDA"):
            drjit_sum.backend()
    monkeypatch.setenv(drjit_sum.ENV, "llvm")
    assert drjit_sum.backend() == "llvm"


def test_sas_on_cuda_equals_numpy(monkeypatch):
    state = drjit_sum.variants()["cuda"]
    if state != "ok":
        pytest.skip(f"no CUDA GPU for Dr.Jit's CUDA backend ({state})")
    monkeypatch.setenv(drjit_sum.ENV, "cuda")
    lf = plane_lightfield(S=5, T=5, H=40, W=44, d=0.9)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        want = lfbench.refocus(lf, "sas", focus=0.41, aperture=2.0)
        got = lfbench.refocus(lf, "sas", focus=0.41, aperture=2.0, backend="drjit")
    assert np.abs(got - want).max() <= 1e-4


# ---------------------------------------------------------------- the filter's one pass on Dr.Jit
def _filter_fields():
    from lfbench.evaluate.bench import ramp_lightfield, two_plane_lightfield

    return {"two planes": two_plane_lightfield(5, 96, 2), "ramp": ramp_lightfield(5, 96, 2)}


@pytest.mark.parametrize("method", ["spatio_angular", "spatio_angular_ms"])
@pytest.mark.parametrize("field", ["two planes", "ramp"])
def test_filter_on_drjit_equals_numpy(method, field):
    """DISPBLUR's one pass on Dr.Jit's LLVM backend (lfbench.ops.drjit_layers) against the numba pass."""
    lf = _filter_fields()[field]
    extra = {"max_cell_px": 1.5} if method == "spatio_angular_ms" else {}  # levels above 0 too (numpy there)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        want = lfbench.refocus(lf, method, focus=0.41, aperture=2.0, **extra)
        got = lfbench.refocus(lf, method, focus=0.41, aperture=2.0, backend="drjit", **extra)
    assert np.abs(got - want).max() <= 1e-4
    assert np.abs(got - lfbench.refocus(lf, "sas", focus=0.41, aperture=2.0)).max() > 0.01  # a filtered image


def test_filter_on_drjit_needs_the_own_binary_masks():
    lf = plane_lightfield(S=3, T=3, H=24, W=24, d=0.5)
    with pytest.raises(ValueError, match="backend='drjit' .* masks='warped' and mask_interpolation='nearest'"):
        lfbench.refocus(lf, "spatio_angular", focus=0.0, aperture=1.0, backend="drjit", masks="centre")
    with pytest.raises(ValueError, match="backend"):
        lfbench.refocus(lf, "spatio_angular", focus=0.0, aperture=1.0, backend="opencl")


def test_filter_on_cuda_equals_numpy(monkeypatch):
    state = drjit_sum.variants()["cuda"]
    if state != "ok":
        pytest.skip(f"no CUDA GPU for Dr.Jit's CUDA backend ({state})")
    monkeypatch.setenv(drjit_sum.ENV, "cuda")
    lf = _filter_fields()["ramp"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        want = lfbench.refocus(lf, "spatio_angular", focus=0.41, aperture=2.0)
        got = lfbench.refocus(lf, "spatio_angular", focus=0.41, aperture=2.0, backend="drjit")
    assert np.abs(got - want).max() <= 1e-4
