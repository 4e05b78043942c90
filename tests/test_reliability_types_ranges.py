"""Types checked once in the library, and the valid range of every metric's scores.

* ``refocus`` refuses bool, str, complex and None for focus, aperture and centre, validates a
  disparity it is given whatever the method reads, and refuses a method's complex image;
* a plugin's ``int`` / ``float`` parameters refuse bool and str (``make_params``, every registry);
* a score outside its metric's ``valid_range`` fails ``lfbench check`` (exit 1), ``lfbench report``
  (one line, exit 2) and the case that produced it; NaN (a skipped row) stays allowed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd
import pytest

import lfbench
from lfbench.cli import main
from lfbench.core.plugins import ParameterError
from lfbench.evaluate.check import compare
from lfbench.evaluate.metric_registry import FINITE, METRICS, out_of_range_rows, register_metric, require_in_range
from lfbench.evaluate.results import read_results, write_results
from lfbench.refocusing.registry import METHODS, register_method
from lfbench.refocusing.request import MethodError

from .conftest import plane_lightfield
from .test_runner import plugins, tiny_suite  # noqa: F401  (registers the runner's test methods)


@pytest.fixture
def lf():
    return lfbench.LightField.from_arrays(np.random.default_rng(0).random((3, 3, 16, 16, 3), dtype=np.float32),
                                          disparity=np.zeros((16, 16), np.float32))


# ------------------------------------------------------------------ request types
@pytest.mark.parametrize("name, value", [
    ("focus", "0.5"), ("focus", True), ("focus", np.bool_(False)), ("focus", 0.5 + 0j), ("focus", None),
    ("aperture", "1"), ("aperture", True), ("aperture", 1 + 0j), ("aperture", None),
])
def test_focus_and_aperture_must_be_real_numbers(lf, name, value):
    kwargs = {"focus": 0.0, "aperture": 1.0, name: value}
    with pytest.raises(ValueError) as e:
        lfbench.refocus(lf, "sas", **kwargs)
    msg = str(e.value)
    assert msg.startswith(f"{name} must be a number") and repr(value) in msg and "\n" not in msg


def test_numpy_and_int_numbers_still_pass(lf):
    out = lfbench.refocus(lf, "sas", focus=np.float32(0.0), aperture=np.int64(1))
    assert out.shape == (16, 16, 3)
    lfbench.refocus(lf, "sas", focus=0, aperture=1, centre=np.array([1, 1]))


@pytest.mark.parametrize("centre", [(True, 1), ("1", "1"), (1, 1 + 0j), (None, 1), "11"])
def test_centre_coordinates_must_be_real_numbers(lf, centre):
    with pytest.raises(ValueError, match="centre must be a pair"):
        lfbench.refocus(lf, "sas", focus=0.0, aperture=1.0, centre=centre)


@pytest.mark.parametrize("disparity, match", [
    (np.full((16, 16), np.nan, np.float32), "disparity: .*NaN"),
    (np.full((3, 3, 16, 16), np.inf, np.float32), "disparity: .*Inf"),
    (np.zeros((16, 16), np.complex64), "disparity must hold real floating-point values.*complex64"),
    (np.zeros((16, 16), np.int64), "disparity must hold real floating-point values.*int64"),
    (np.zeros((16, 16), bool), "disparity must hold real floating-point values.*bool"),
    (np.zeros((15, 16), np.float32), r"disparity must have shape \(16, 16\) or \(3, 3, 16, 16\), got \(15, 16\)"),
    (np.full((16, 16), 1e300), "disparity \\(as float32\\)"),
    ("gt", "disparity must be an array"),
])
def test_a_given_disparity_is_checked_even_when_the_method_reads_none(lf, disparity, match):
    assert METHODS.get("sas").needs.value == "none"
    with pytest.raises(ValueError, match=match):
        lfbench.refocus(lf, "sas", focus=0.0, aperture=1.0, disparity=disparity)


def test_a_method_returning_complex_values_fails_naming_it(lf):
    def complex_image(lf, request, params):
        return lf.centre.astype(np.complex64) * (1 + 1j)

    register_method("t_complex_out", needs="none", summary="test: complex image")(complex_image)
    try:
        with pytest.raises(MethodError, match="method 't_complex_out' returned complex values"):
            lfbench.refocus(lf, "t_complex_out", focus=0.0, aperture=1.0)
    finally:
        METHODS.unregister("t_complex_out")


# ------------------------------------------------------------------ typed parameters
@dataclass(frozen=True)
class _TypedParams:
    gain: float = 1.0
    taps: int = 3


def _typed(lf, request, params):
    return lf.centre * params.gain


@pytest.mark.parametrize("kwargs, match", [
    (dict(gain=True), "parameter gain must be a real number, got True"),
    (dict(gain="2"), "parameter gain must be a real number, got '2'"),
    (dict(gain=None), "parameter gain must be a real number, got None"),
    (dict(taps=False), "parameter taps must be an integer, got False"),
    (dict(taps="3"), "parameter taps must be an integer, got '3'"),
    (dict(taps=3.0), "parameter taps must be an integer, got 3.0"),
])
def test_number_fields_of_a_plugin_refuse_bool_and_str(lf, kwargs, match):
    register_method("t_typed", params=_TypedParams, needs="none", summary="test: typed params")(_typed)
    try:
        with pytest.raises(ParameterError, match=f"method 't_typed': {match}"):
            lfbench.refocus(lf, "t_typed", focus=0.0, aperture=1.0, **kwargs)
        lfbench.refocus(lf, "t_typed", focus=0.0, aperture=1.0, gain=2, taps=np.int32(5))  # an int is a real number
    finally:
        METHODS.unregister("t_typed")


@pytest.mark.parametrize("value", [True, "6"])
def test_fdl_blades_refuse_bool_and_str_with_a_disk(value):
    with pytest.raises(ParameterError, match="blades must be an integer"):
        METHODS.get("fdl").make_params(blades=value)


# ------------------------------------------------------------------ metric ranges
def test_builtin_metrics_declare_their_ranges():
    ranges = {n: METRICS.get(n).valid_range for n in METRICS.names()}
    assert ranges["psnr"] == (0.0, math.inf) and ranges["ssim"] == (-1.0, 1.0)
    assert ranges["flip"] == (0.0, 1.0) and ranges["max_error"] == (0.0, 1.0)
    assert ranges["psnr_edges"] == (0.0, math.inf) and ranges["ssim_in_focus"] == (-1.0, 1.0)
    spec = METRICS.get("psnr")
    assert spec.admits(math.inf) and spec.admits(math.nan) and not spec.admits(-0.5)
    assert METRICS.get("ssim").admits(1 + 1e-15) and not METRICS.get("ssim").admits(1.01)


def test_a_plugin_metric_defaults_to_any_finite_value_and_bad_ranges_are_refused():
    register_metric("t_default_range", higher_is_better=True, summary="x")(lambda i, r, c: 0.0)
    try:
        spec = METRICS.get("t_default_range")
        assert spec.valid_range == FINITE and spec.range_text() == "any finite value"
        assert spec.admits(-1e300) and not spec.admits(math.inf) and not spec.admits(-math.inf)
    finally:
        METRICS.unregister("t_default_range")
    for bad in ((1, 0), (0, math.nan), (True, 1), "01", (0, 1, 2), None):
        with pytest.raises(ValueError, match="valid_range must be"):
            register_metric("t_bad_range_decl", higher_is_better=True, summary="x", valid_range=bad)


def _rows():
    base = {"suite": "s", "preset": "p", "method": "sas", "alpha_s": 2, "disparity": "none", "reference": "thin_lens",
            "seconds": 0.5, "status": "ok", "error": "", "psnr_pixels": 100, "ssim_pixels": 100}
    rows = [{**base, "scene": s, "psnr": p, "ssim": 0.9} for s, p in (("a", 30.0), ("b", 28.0))]
    rows.append({**base, "scene": "c", "psnr": math.nan, "ssim": math.nan, "status": "skipped", "error": "no gt"})
    return pd.DataFrame(rows)


def test_check_fails_on_an_out_of_range_score_naming_the_row(tmp_path, capsys):
    base, bad = tmp_path / "baseline.csv", tmp_path / "bad.csv"
    write_results(_rows(), base)
    assert main(["check", str(base), "--baseline", str(base)]) == 0  # NaN of the skipped row is allowed
    df = _rows()
    df.loc[df["scene"] == "b", "ssim"] = 5.0
    write_results(df, bad)
    capsys.readouterr()
    assert main(["check", str(bad), "--baseline", str(base)]) == 1
    out = capsys.readouterr().out
    line = next(s for s in out.splitlines() if "ssim=5" in s)
    for part in ("scene=b", "method=sas", "alpha_s=2", "ssim=5", "[-1, 1]"):
        assert part in line
    assert "OUT OF RANGE" in out and "check: FAILED" in out
    res = compare(read_results(bad), read_results(base))
    assert not res.ok and not res.regressions and len(res.out_of_range) == 1  # SSIM 5 is "better": only the range fails
    with pytest.raises(ValueError, match="ssim=5 is outside the valid range"):
        from lfbench.evaluate.check import check_files

        check_files(bad, tmp_path / "new_baseline.csv", update=True)


def test_report_refuses_an_out_of_range_score_in_one_line(tmp_path, capsys):
    df = _rows()
    require_in_range(df)  # valid rows (and a skipped one) pass
    df.loc[df["scene"] == "a", "psnr"] = -3.0
    csv = tmp_path / "run" / "results.csv"
    csv.parent.mkdir()
    write_results(df, csv)
    assert main(["report", str(csv), "--out", str(tmp_path / "rep")]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "scene=a" in err and "method=sas" in err and "psnr=-3" in err and "[0, +Inf]" in err
    assert len(out_of_range_rows(df)) == 1


def test_a_metric_giving_out_of_range_scores_fails_its_cases(tmp_path):
    from lfbench.evaluate.runner import run_suite

    METRICS.load_plugins()
    register_metric("t_over_one", higher_is_better=False, summary="test: always 5", valid_range=(0.0, 1.0))(
        lambda image, reference, context: 5.0)
    try:
        df = run_suite(tiny_suite(tmp_path, methods=("t_mean",)), out=tmp_path / "out", progress=False)
    finally:
        METRICS.unregister("t_over_one")
    assert len(df) and (df["status"] == "failed").all()
    err = df["error"].iloc[0]
    assert err.startswith("score out of range:") and "t_over_one=5" in err and "method=t_mean" in err
    assert "scene=" in err and "alpha_s=" in err and "[0, 1]" in err
    assert df["psnr"].isna().all()  # nothing of the failed case is written as a score
    from lfbench.evaluate.runfolder import RunFolder

    assert not any(RunFolder(tmp_path / "out").case_image(k).exists() for k in df["case_key"])  # nor its image


def test_plane_lightfield_refocus_unchanged():
    lf = plane_lightfield(5, 5, 16, 16, d=0.0)
    np.testing.assert_array_equal(lfbench.refocus(lf, "sas", focus=0.0, aperture=2.0),
                                  lfbench.refocus(lf, "sas", focus=np.float64(0.0), aperture=2))
