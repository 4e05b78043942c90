"""The metric registry: built-ins, region scores, FLIP, the README plugin end to end, long-form results."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from lfbench.cli import main
from lfbench.evaluate import metric_registry, metrics
from lfbench.evaluate.check import compare
from lfbench.evaluate.metric_registry import METRICS, register_metric
from lfbench.core.regions import regions
from lfbench.evaluate.results import COLUMNS, read_results, to_long, to_wide, write_results

from .test_runner import plugins, tiny_suite  # noqa: F401  (registers the runner's test methods)

README = Path(__file__).resolve().parent.parent / "README.md"


def readme_metric_example() -> str:
    text = README.read_text()
    section = text[text.index("## Adding a metric"):]
    m = re.search(r"```python\n(.*?)```", section, re.S)
    assert m, "README has no metric example under 'Adding a metric'"
    return m.group(1)


def _pair(seed=0, H=48, W=64):
    rng = np.random.default_rng(seed)
    ref = rng.uniform(0.05, 0.9, (H, W, 3))
    return ref, ref.copy()


def test_builtins_are_registered_with_directions():
    names = METRICS.names()
    for n in ("psnr", "ssim", "max_error", "flip", "psnr_background", "ssim_edges"):
        assert n in names
    assert METRICS.get("psnr").higher_is_better and not METRICS.get("flip").higher_is_better
    assert METRICS.get("max_error").tolerance is None
    assert metric_registry.ordered_names()[:4] == ["psnr", "ssim", "max_error", "flip"]


def test_whole_image_scores_match_the_old_functions():
    ref, img = _pair()
    img[10:20, 10:30] += 0.05
    s = metrics.score_all(ref, img, 2)
    r, t = metrics.prepare(ref, 2), metrics.prepare(img, 2)
    assert s["psnr"]["value"] == pytest.approx(metrics.psnr(r, t), abs=1e-12)
    assert s["ssim"]["value"] == pytest.approx(metrics.ssim(r, t), abs=1e-12)
    assert s["max_error"]["value"] == pytest.approx(metrics.worst_error(ref, img, 2), abs=1e-12)
    assert s["psnr"]["pixels"] == (48 - 4) * (64 - 4)


def test_region_scores_see_only_their_region():
    """An error planted in the background alone: in focus and foreground are exact, background is not."""
    H, W = 60, 80
    d = np.full((H, W), -2.0)  # background
    d[:, 40:] = 0.0  # in focus
    d[5:25, 50:70] = 2.0  # foreground patch
    ref, img = _pair(1, H, W)
    img[:, :40] = np.clip(img[:, :40] * 1.1, 0, 1)
    s = metrics.score_all(ref, img, 3, truth=metrics.Truth(disparity=d, focus=0.0, aperture=1.0))
    assert math.isinf(s["psnr_in_focus"]["value"]) and math.isinf(s["psnr_foreground"]["value"])
    m = regions(d, focus=0.0, aperture=1.0)["background"][3:-3, 3:-3]
    r, t = metrics.prepare(ref, 3), metrics.prepare(img, 3)
    assert s["psnr_background"]["value"] == pytest.approx(metrics.psnr(r[m], t[m]), abs=1e-12)
    assert s["psnr_background"]["pixels"] == int(m.sum())
    assert s["psnr_background"]["value"] < s["psnr"]["value"] < math.inf
    assert s["ssim_in_focus"]["value"] > s["ssim_background"]["value"]
    assert s["ssim_foreground"]["value"] == pytest.approx(1.0, abs=1e-9)


def test_small_regions_and_missing_ground_truth_are_not_scored():
    ref, img = _pair(2)
    img += 0.01
    s = metrics.score_all(ref, img, 2)  # no disparity
    assert math.isnan(s["psnr_background"]["value"]) and s["psnr_background"]["pixels"] == 0
    d = np.zeros((48, 64))
    d[10:13, 10:13] = 3.0  # a 9-pixel foreground
    s = metrics.score_all(ref, img, 2, truth=metrics.Truth(disparity=d, focus=0.0, aperture=1.0))
    assert math.isnan(s["psnr_foreground"]["value"]) and s["psnr_foreground"]["pixels"] == 9
    assert math.isfinite(s["psnr_in_focus"]["value"])


def test_flip_is_zero_for_identical_images_and_grows_with_the_error():
    ref, img = _pair(3)
    rng = np.random.default_rng(0)
    f = [metrics.score_all(ref, np.clip(ref + a * rng.standard_normal(ref.shape), 0, 1), 0, names=["flip"])["flip"]["value"]
         for a in (0.0, 0.02, 0.1)]
    assert f[0] == 0.0 and 0 < f[1] < f[2] < 1


def test_bad_registrations_are_refused():
    with pytest.raises(ValueError, match="metric id"):
        register_metric("Bad-Name", higher_is_better=True, summary="x")
    for name in ("", 5, "a/b", "psnr ssim"):
        with pytest.raises(ValueError, match=r"metric id .* is not valid: it must be a non-empty string"):
            register_metric(name, higher_is_better=True, summary="x")
    with pytest.raises(ValueError, match="tolerance"):
        register_metric("ok_name", higher_is_better=True, summary="x", tolerance=-1)
    with pytest.raises(ValueError, match="higher_is_better"):
        register_metric("ok_name", higher_is_better=1, summary="x")
    with pytest.raises(ValueError, match="registered twice"):
        register_metric("psnr", higher_is_better=True, summary="again")(lambda i, r, c: 0.0)


def test_readme_metric_plugin_appears_everywhere(tmp_path, monkeypatch, capsys):
    """The README's plugin file: in `lfbench metrics`, the results, metrics.md and `lfbench check`."""
    code = readme_metric_example()
    assert len(code.strip().splitlines()) <= 16
    folder = tmp_path / "metric_plugins"
    folder.mkdir()
    (folder / "mae_background.py").write_text(code)
    monkeypatch.setenv(metric_registry.PATH_VARIABLE, str(folder))
    try:
        METRICS.load_plugins(force=True)
        assert main(["metrics"]) == 0
        assert "mae_background" in capsys.readouterr().out
        from lfbench.evaluate.runner import run_suite
        from lfbench.evaluate.runfolder import RunFolder
        from lfbench.report import build_reports

        out = tmp_path / "out"
        df = run_suite(tiny_suite(tmp_path), out=out, progress=False)
        build_reports(df, out, run=RunFolder(out))
        long = pd.read_csv(out / "results.csv")
        rows = long[long["metric"] == "mae_background"]
        assert len(rows) == len(df) and rows["value"].notna().any()
        assert "mae_background" in (out / "metrics.md").read_text()
        base = tmp_path / "baseline.csv"
        assert main(["check", str(out / "results.csv"), "--baseline", str(base), "--update"]) == 0
        worse = long.copy()
        sel = (worse["metric"] == "mae_background") & worse["value"].notna()
        worse.loc[sel, "value"] += 0.01  # lower is better: +0.01 is worse than its 0.002 tolerance
        bad = tmp_path / "bad.csv"
        worse.to_csv(bad, index=False)
        capsys.readouterr()
        assert main(["check", str(bad), "--baseline", str(base)]) == 1
        assert "mae_background" in capsys.readouterr().out
        better = long.copy()
        better.loc[sel, "value"] -= 0.01
        better.to_csv(bad, index=False)
        assert main(["check", str(bad), "--baseline", str(base)]) == 0
    finally:
        METRICS.unregister("mae_background")


def _wide_rows():
    base = {"suite": "s", "preset": "p", "method": "m", "alpha_s": 2, "disparity": "gt", "seconds": 0.5,
            "status": "ok", "error": ""}
    rows = []
    for scene, ref, p in (("a", "thin_lens", 30.0), ("a", "dense_sas", 31.0), ("b", "thin_lens", 28.5)):
        rows.append({**base, "scene": scene, "reference": ref, "psnr": p, "ssim": 0.9, "psnr_pixels": 100,
                     "ssim_pixels": 100, "psnr_background": p - 3, "psnr_background_pixels": 40})
    return pd.DataFrame(rows)


def test_long_and_wide_round_trip(tmp_path):
    wide = _wide_rows()
    long = to_long(wide)
    assert len(long) == 3 * 3 and set(long["metric"]) == {"psnr", "ssim", "psnr_background"}
    write_results(wide, tmp_path / "r.csv")
    back = read_results(tmp_path / "r.csv")
    for c in ("psnr", "ssim", "psnr_background", "psnr_background_pixels"):
        assert np.allclose(back[c].to_numpy(float), wide[c].to_numpy(float))
    assert list(back.columns[: len(COLUMNS)]) == COLUMNS
    assert len(to_wide(long)) == 3


def test_old_wide_results_are_read_and_compare_with_long(tmp_path):
    old = _wide_rows()[["suite", "preset", "scene", "method", "alpha_s", "disparity", "reference", "psnr", "ssim",
                        "seconds", "status"]]
    old["max_error"] = 0.1
    old.to_csv(tmp_path / "old.csv", index=False)
    df = read_results(tmp_path / "old.csv")
    assert df["psnr"].tolist() == [30.0, 31.0, 28.5]
    write_results(df, tmp_path / "new.csv")  # converted to the long form
    long = pd.read_csv(tmp_path / "new.csv")
    assert set(long["metric"]) == {"psnr", "ssim", "max_error"}
    assert compare(read_results(tmp_path / "new.csv"), df).ok


def test_long_results_with_a_repeated_metric_row_are_refused(tmp_path):
    long = to_long(_wide_rows())
    pd.concat([long, long.iloc[:1]]).to_csv(tmp_path / "dup.csv", index=False)
    with pytest.raises(ValueError, match="two rows"):
        read_results(tmp_path / "dup.csv")
