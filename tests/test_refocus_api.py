"""`lfbench.refocusing.request` validates once, for every method: bad input names the argument."""

from __future__ import annotations

import numpy as np
import pytest

import lfbench
from lfbench.refocusing.registry import NoParams
from tests.conftest import plane_lightfield


@pytest.fixture
def probe():
    """A method that records what it was asked, needing the centre disparity."""
    seen = {}

    @lfbench.register_method("_probe_centre", params=NoParams, needs="centre")
    def _probe(lf, request, params):
        seen["request"] = request
        return lf.centre

    yield seen
    lfbench.METHODS.unregister("_probe_centre")


def test_request_offsets_and_disparity(probe):
    lf = plane_lightfield(5, 5, 8, 8, d=1.0)
    out = lfbench.refocus(lf, "_probe_centre", focus=1.0, aperture=2.0)
    r = probe["request"]
    np.testing.assert_array_equal(out, lf.centre)
    assert r.centre == (2.0, 2.0) and r.offsets.shape == (5, 5, 2)
    np.testing.assert_array_equal(r.offsets[0, 0], (-2, -2))
    assert r.disparity.shape == (8, 8)  # the centre view's map, taken from the 4-D one


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(focus=np.nan, aperture=1.0), "focus must be finite"),
        (dict(focus="near", aperture=1.0), "focus must be a number"),
        (dict(focus=0.0, aperture=0.0), r"aperture \(rho_A\) must be > 0"),
        (dict(focus=0.0, aperture=-1.0), r"aperture \(rho_A\) must be > 0"),
        (dict(focus=0.0, aperture=3.0), "larger than the 5x5 grid"),
        (dict(focus=0.0, aperture=1.0, centre=(1, 1, 1)), "centre must be a pair"),
        (dict(focus=0.0, aperture=1.0, centre=(9, 9)), "outside the grid"),
        (dict(focus=0.0, aperture=0.5, centre=(0.5, 0.5)), "no view lies inside the aperture"),
        (dict(focus=0.0, aperture=1.0, disparity=np.zeros((3, 3))), "disparity must have shape"),
        (dict(focus=0.0, aperture=1.0, disparity="gt"), "disparity must be an array"),
        (dict(focus=0.0, aperture=1.0, disparity=np.full((8, 8), np.inf)), "NaN or Inf"),
    ],
)
def test_bad_requests(probe, kwargs, match):
    lf = plane_lightfield(5, 5, 8, 8, d=1.0)
    with pytest.raises(ValueError, match=match):
        lfbench.refocus(lf, "_probe_centre", **kwargs)


def test_missing_disparity_is_named(probe):
    lf = lfbench.LightField.from_arrays(np.zeros((3, 3, 4, 4, 3)))
    with pytest.raises(ValueError, match="needs disparity"):
        lfbench.refocus(lf, "_probe_centre", focus=0.0, aperture=1.0)


def test_focus_outside_range_warns_but_runs(probe):
    lf = plane_lightfield(3, 3, 8, 8, d=1.0)
    with pytest.warns(lfbench.FocusOutsideRangeWarning, match="outside the disparity range"):
        lfbench.refocus(lf, "_probe_centre", focus=5.0, aperture=1.0)


def test_unknown_method_and_parameter():
    lf = plane_lightfield(3, 3, 8, 8, d=1.0)
    with pytest.raises(KeyError, match="did you mean 'sas'"):
        lfbench.refocus(lf, "sass", focus=0.0, aperture=1.0)
    with pytest.raises(TypeError, match="did you mean 'interpolation'"):
        lfbench.refocus(lf, "sas", focus=0.0, aperture=1.0, interpolaton="nearest")


def test_nan_output_is_caught():
    @lfbench.register_method("_nan", needs="none")
    def _nan(lf, request, params):
        return np.full(lf.centre.shape, np.nan, np.float32)

    try:
        with pytest.raises(RuntimeError, match="NaN"):
            lfbench.refocus(plane_lightfield(3, 3, 4, 4), "_nan", focus=1.5, aperture=1.0)
    finally:
        lfbench.METHODS.unregister("_nan")
