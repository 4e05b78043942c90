"""The speed benchmark: its light field is geometrically right, its output complete (no timing asserts)."""

import numpy as np
import pandas as pd
import pytest

from lfbench.evaluate.bench import parse_size, run_bench, two_plane_lightfield
from lfbench.report.bench import FDL_TARGETS, fdl_target_line, render_markdown
from lfbench.refocusing.registry import METHODS, register_method

CALLS = []


class _TwoPhase:
    """Test plugin with prepare/render so that phases are timed apart."""

    def prepare(self, lf, request, params):
        CALLS.append("prepare")
        return lf.centre.copy()

    def render(self, state, request, params):
        CALLS.append("render")
        return state


@pytest.fixture(autouse=True, scope="module")
def plugin():
    METHODS.load_plugins()
    register_method("t_bench2", needs="none")(_TwoPhase)
    yield
    METHODS.unregister("t_bench2")


def test_two_plane_geometry():
    lf = two_plane_lightfield(5, 32, 2, seed=1)
    c = lf.centre_index
    d = lf.centre_disparity
    assert set(np.unique(d)) == {-2.0, 2.0}
    # a point at (k, l) of the centre view at disparity d sits at (k - (i - c) d, l - (j - c) d) in view (i, j)
    for k, l in ((16, 16), (3, 4)):
        dd = int(d[k, l])
        i, j = c[0] + 1, c[1] - 1
        np.testing.assert_array_equal(lf.views[i, j][k - dd, l + dd], lf.centre[k, l])


def test_parse_size():
    c = parse_size("3x3x64@4")
    assert (c.views, c.size, c.alpha_s, c.aperture) == (3, 64, 4, 1.0)
    for bad in ("5x5", "4x4x64", "5x3x64", "5x5x8", "axbxc"):
        with pytest.raises(ValueError, match="--sizes"):
            parse_size(bad)


def test_run_bench_rows_and_markdown():
    cases = [parse_size("3x3x32@2"), parse_size("5x5x32")]
    CALLS.clear()
    df = run_bench(cases, ["t_bench2"], repeats=3, progress=False, memory=False)
    assert len(df) == 2 and (df["status"] == "ok").all()
    assert CALLS.count("prepare") == 2 * (1 + 3)  # one warm-up + 3 repeats per case
    assert (df["repeats"] == 3).all() and (df["threads"] >= 1).all() and df["machine"].str.len().gt(0).all()
    assert (df["seconds"] >= df["render_seconds"]).all()
    md = render_markdown(df, cases)
    assert "t_bench2" in md and "3x3x32@2" in md and "FDL target" in md
    with pytest.raises(ValueError, match="repeats"):
        run_bench(cases, ["t_bench2"], repeats=0)
    # a method slower than slow_seconds on its warm-up is timed by one more run, and says so
    CALLS.clear()
    df = run_bench(cases, ["t_bench2", "sas"], repeats=3, progress=False, memory=False, slow_seconds=0.0)
    assert CALLS.count("prepare") == 2 * (1 + 1) and (df["repeats"] == 1).all() and (df["spread"] == 0).all()
    assert len(df) == 4


def test_fdl_target_line():
    df = pd.DataFrame([{"method": "fdl", "shape": FDL_TARGETS["case"], "status": "ok", "case": "x",
                        "prepare_seconds": 0.4, "render_seconds": 0.04}])
    assert ": PASS" in fdl_target_line(df)
    df.loc[0, "render_seconds"] = 0.2
    assert ": FAIL" in fdl_target_line(df)
    assert "MISSING" in fdl_target_line(df.assign(method="sas"))
    assert "`fdl_tuned`" in fdl_target_line(df, "fdl_tuned")


def test_filter_targets_apply_at_their_own_shape():
    from lfbench.report.bench import filter_target_lines

    df = pd.DataFrame([{"method": "spatio_angular", "shape": "5x5x512", "status": "ok", "case": "hci a=2", "seconds": 0.25},
                       {"method": "spatio_angular_ms", "shape": "5x5x512", "status": "ok", "case": "hci a=2", "seconds": 0.2},
                       {"method": "spatio_angular", "shape": "9x9x512", "status": "ok", "case": "stanford a=2", "seconds": 1.0}])
    lines = filter_target_lines(df)
    assert len(lines) == 2  # 9x9x512 (--quick) has no target: the paper's is at 1024 px
    assert "PASS" in lines[0] and "0.3 s" in lines[0] and "FAIL" in lines[1]


def test_estimator_bench_report(tmp_path):
    from lfbench.estimate.bench import bench_estimators
    from lfbench.report.bench import write_estimator_bench

    rows = bench_estimators(views=3, size=64, repeats=1)
    md = write_estimator_bench(rows, tmp_path / "estimators.md").read_text()
    assert "| flow |" in md and "| plane_sweep |" in md and "BadPix 0.07" in md


def test_paper_sizes_by_default_and_quick_at_512():
    from lfbench.evaluate.bench import PAPER_CASES, QUICK_CASES

    assert [(c.views, c.size) for c in PAPER_CASES] == [(5, 512), (3, 512), (9, 1024), (5, 1024), (3, 1024), (5, 512)]
    assert [c.size for c in QUICK_CASES] == [512] * 6 and [c.views for c in QUICK_CASES] == [5, 3, 9, 5, 3, 5]
    assert [c.scene for c in PAPER_CASES] == ["two_plane"] * 5 + ["ramp"]


def test_ramp_light_field_is_consistent_with_its_disparity():
    """Each view of the ramp shows the centre's point k at k - o d(k): warping the views back by their
    disparity gives the centre view again (away from the borders and the steepest interpolation)."""
    import cv2

    from lfbench.evaluate.bench import ramp_lightfield

    lf = ramp_lightfield(3, 96, 2)
    D = lf.disparity[1, 1]
    assert D.min() == pytest.approx(-4) and D.max() == pytest.approx(4)
    yy, xx = np.mgrid[0:96, 0:96].astype(np.float32)
    centre = lf.views[1, 1]
    for i, j in ((0, 0), (2, 1), (1, 2)):
        # the centre's point k sits at k - o d(k) in view (i, j)
        back = cv2.remap(lf.views[i, j], xx - (j - 1) * D, yy - (i - 1) * D, cv2.INTER_LINEAR)
        err = np.abs(back - centre)[12:-12, 12:-12]
        assert np.median(err) < 0.02 < np.median(np.abs(lf.views[i, j] - centre)[12:-12, 12:-12])


def test_fit_exponent_recovers_a_power_law():
    from lfbench.evaluate.bench import fit_exponent

    x = np.array([1e4, 4e4, 1.6e5, 6.4e5])
    assert fit_exponent(x, 3e-7 * x**1.0) == pytest.approx(1.0)
    assert fit_exponent(x, 2e-9 * x**1.5) == pytest.approx(1.5)
    assert np.isnan(fit_exponent([1.0], [2.0]))


def test_peak_memory_and_scaling_report(tmp_path):
    from lfbench.evaluate.bench import SCALING_AXES, run_bench
    from lfbench.report.bench import write_scaling

    df = run_bench([parse_size("5x5x64@2")], ["sas"], repeats=1, progress=False)
    # sas holds one (64, 64, 3) float32 accumulator at least: more than 40 KiB, far less than the light field
    assert 0.04 < df["peak_mib"].iloc[0] < 25 * 64 * 64 * 3 * 4 / 2**20
    rows = []
    for axis, cases in SCALING_AXES.items():
        for k, c in enumerate(cases):
            rows.append({"axis": axis, "x": 2.0**k, "case": c.name, "method": "m", "seconds": 0.01 * 2.0**k,
                         "status": "ok", "machine": "test"})
    paths = write_scaling(pd.DataFrame(rows), tmp_path)
    text = (tmp_path / "scaling.md").read_text()
    assert "| m | 1.00 | 1.00 | 1.00 |" in text and [p.name for p in paths] == ["scaling.csv", "scaling.md", "scaling.png"]


def test_a_drjit_row_times_the_method_on_its_drjit_backend():
    from lfbench.evaluate.bench import BenchOptions, bench_entry

    label, spec, params = bench_entry("sas+drjit")
    assert (label, spec.name, params.backend) == ("sas+drjit", "sas", "drjit")
    assert bench_entry("sas")[2].backend == "numpy"
    with pytest.raises(ValueError, match="'fdl_tuned' has no Dr.Jit backend"):
        bench_entry("fdl_tuned+drjit")
    df = run_bench([parse_size("3x3x48@2")], ["sas", "sas+drjit"], options=BenchOptions(repeats=1, progress=False,
                                                                                         memory=False))
    assert list(df["method"]) == ["sas", "sas+drjit"] and (df["status"] == "ok").all()


def test_bench_options_are_checked_when_made():
    from lfbench.evaluate.bench import BenchOptions

    with pytest.raises(ValueError, match="--repeats must be an integer in"):
        BenchOptions(repeats=0)
    with pytest.raises(ValueError, match="--focus must be a finite number"):
        BenchOptions(focus=float("nan"))
    with pytest.raises(ValueError, match=r"\[-64, 64\]"):
        BenchOptions(focus=100.0)
    with pytest.raises(TypeError, match="not both"):
        run_bench([parse_size("3x3x48@2")], ["sas"], options=BenchOptions(), repeats=1)


def test_every_row_carries_the_yardstick_of_its_case():
    """The mean of the views, timed in the same run: each case's rows share it, and bench.md divides by it."""
    from lfbench.evaluate.bench import BenchOptions

    cases = [parse_size("3x3x48@2"), parse_size("5x5x32@2")]
    df = run_bench(cases, ["sas"], options=BenchOptions(repeats=3, progress=False, memory=False))
    assert (df["yardstick_seconds"] > 0).all() and (df["min_seconds"] <= df["seconds"]).all()
    assert df.groupby("case")["yardstick_seconds"].nunique().eq(1).all()
    md = render_markdown(df, cases)
    r = df[df["case"] == "3x3x48@2"].iloc[0]
    assert "Ratio to the yardstick" in md and f"{r['min_seconds'] / r['yardstick_seconds']:.1f}x" in md


def test_ratio_targets_pass_fail_and_say_how_far_over():
    from lfbench.report.bench import ratio_target_lines

    rows = [{"method": "spatio_angular", "case": "hci a=2 ramp", "status": "ok", "seconds": 0.12, "min_seconds": 0.11,
             "yardstick_seconds": 0.005, "render_seconds": 0.0},
            {"method": "sas", "case": "stanford a=2", "status": "ok", "seconds": 0.1, "min_seconds": 0.1,
             "yardstick_seconds": 0.05, "render_seconds": 0.0},
            {"method": "spatio_angular_ms", "case": "stanford a=2", "status": "ok", "seconds": 0.25, "min_seconds": 0.2,
             "yardstick_seconds": 0.05, "render_seconds": 0.0},
            {"method": "fdl", "case": "hci a=2", "status": "ok", "seconds": 3.0, "min_seconds": 3.0,
             "yardstick_seconds": 0.005, "render_seconds": 0.02}]
    lines = ratio_target_lines(pd.DataFrame(rows))
    assert "- `spatio_angular` on hci a=2 ramp: 22.0x the yardstick, target <= 20x: **FAIL**, 1.10x over" in lines
    assert "- `spatio_angular_ms` on stanford a=2: 2.5x sas (medians), target <= 3x: **PASS**" in lines
    assert "- `fdl` render on hci a=2: 4.0x the yardstick (median render), target <= 5x: **PASS**" in lines
    assert not any("sibr" in line for line in lines)  # no row, no verdict


def test_every_default_bench_row_builds_its_parameters():
    """`lfbench bench` with no --methods: every row's parameters build (a registered variant whose defaults rule
    the Dr.Jit pass out gets no +drjit row), and the ablation's parameter variants are left to --methods."""
    from lfbench.evaluate.bench import bench_entry, default_methods

    names = default_methods()
    assert names and not any("." in n for n in names)
    for n in names:
        bench_entry(n)
    assert "spatio_angular+drjit" in names
    with pytest.raises(ValueError, match="no Dr.Jit backend"):
        bench_entry("spatio_angular.centre_masks+drjit")
