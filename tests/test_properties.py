"""Properties every registered built-in method must have, over the valid parameter ranges (hypothesis).

* finite output for finite input;
* a constant light field refocuses to the same constant (within 1e-5 relative);
* repeating a call gives a bit-identical image;
* the input arrays are unchanged afterwards;
* numbers out of bound are refused before anything is allocated.
"""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import lfbench

# fdl_tuned stands for FDL's build and render (the default fdl adds a 10-40 s calibration per light field;
# tests/test_fdl_toolbox.py covers it, constant fields included)
METHODS = ["sas", "fdl_tuned", "synth_sas", "spatio_angular", "spatio_angular_ms", "spatio_angular_paper",
           "spatio_angular_paper_ms", "sibr", "slfr_gt"]
SETTINGS = settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@st.composite
def requests(draw):
    """A small light field with a random disparity map and a valid (focus, aperture)."""
    n = draw(st.sampled_from([3, 5]))
    size = draw(st.sampled_from([16, 20, 24]))
    seed = draw(st.integers(0, 2**31 - 1))
    rng = np.random.default_rng(seed)
    views = rng.random((n, n, size, size, 3)).astype(np.float32)
    kind = draw(st.sampled_from(["plane", "two", "ramp", "noise"]))
    lo, hi = sorted(draw(st.tuples(st.floats(-4, 4), st.floats(-4, 4))))
    if kind == "plane":
        d = np.full((size, size), lo, np.float32)
    elif kind == "two":
        d = np.where(np.arange(size)[None, :] < size // 2, lo, hi).astype(np.float32) * np.ones((size, 1), np.float32)
    elif kind == "ramp":
        d = np.linspace(lo, hi, size, dtype=np.float32)[None, :].repeat(size, 0)
    else:
        d = rng.uniform(lo, hi, (size, size)).astype(np.float32)
    rho = draw(st.floats(0.5, (n - 1) / 2 + 0.5))
    focus = draw(st.floats(lo - 1, hi + 1))
    # within the refocus stage's bounds (a CoC over the image is refused: tested below and in test_cli_trust)
    assume(rho * max(abs(lo - focus), abs(hi - focus)) <= size)
    return lfbench.LightField.from_arrays(views, disparity=d), focus, rho


def _quiet(fn, *a, **k):
    import warnings

    if len(a) > 1 and a[1] == "slfr_gt":
        k = {**k, "grid": "any"}  # its default runs on 3x3 grids only (as the paper ran it)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return fn(*a, **k)


@pytest.mark.parametrize("method", METHODS)
@SETTINGS
@given(req=requests())
def test_finite_repeatable_and_inputs_untouched(method, req):
    lf, focus, rho = req
    before = (lf.views.copy(), lf.centre_disparity.copy(), lf.view_coords.copy())
    a = _quiet(lfbench.refocus, lf, method, focus=focus, aperture=rho)
    b = _quiet(lfbench.refocus, lf, method, focus=focus, aperture=rho)
    assert a.shape == (*lf.image_shape, 3) and a.dtype == np.float32
    assert np.isfinite(a).all()
    assert np.array_equal(a, b)
    assert np.array_equal(lf.views, before[0]) and np.array_equal(lf.centre_disparity, before[1])
    assert np.array_equal(lf.view_coords, before[2])


CONSTANT_METHODS = [m if m != "slfr_gt" else pytest.param(m, marks=pytest.mark.xfail(
    reason="known: SLFR's 8-bit-unit regularisers darken a constant 1e-3 by 0.6 % (left for the SLFR follow-up)",
    strict=False)) for m in METHODS]


@pytest.mark.parametrize("method", CONSTANT_METHODS)
@SETTINGS
@given(req=requests(), level=st.sampled_from([0.0, 1e-3, 0.18, 0.5, 1.0]))
def test_a_constant_field_refocuses_to_itself(method, req, level):
    lf, focus, rho = req
    const = lfbench.LightField.from_arrays(np.full(lf.views.shape, level, np.float32), disparity=lf.centre_disparity)
    img = _quiet(lfbench.refocus, const, method, focus=focus, aperture=rho)
    assert np.allclose(img, level, rtol=1e-5, atol=1e-7), (float(img.min()), float(img.max()))


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("focus", [1e3, -1e6, 1e12, 1e20, 1.7e308])
def test_out_of_bound_focus_is_refused_before_allocating(method, focus):
    rng = np.random.default_rng(0)
    lf = lfbench.LightField.from_arrays(rng.random((5, 5, 24, 24, 3)).astype(np.float32),
                                        disparity=np.zeros((24, 24), np.float32))
    tracemalloc.start()
    try:
        with pytest.raises(ValueError, match="focus"):
            lfbench.refocus(lf, method, focus=focus, aperture=2.0)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 2**20
