"""Disparity-error sweeps: the perturbed ground truth (lfbench.evaluate.perturb), its labels in a suite, and the
sweep report (lfbench.report.sweep) end to end on saved two-plane light fields (no rendering)."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from lfbench.cli import main
from lfbench.evaluate.bench import two_plane_lightfield
from lfbench.evaluate.perturb import (LAYER_GAP, Perturbation, parse_label, perturb, perturbed_disparity,
                                      sweep_problem)
from lfbench.evaluate.suite import SuiteError, load_suite, parse_suite
from lfbench.report.sweep import sweep_table

from .test_runner import plugins, thin_lens_of  # noqa: F401  (registers the test methods)

KEY = "scene-key-1"


def _two_layers(n=1024):
    d = np.full((n, n), -1.5, np.float32)
    d[:, n // 2:] = 2.0
    return d


def test_noise_has_the_asked_sigma_in_subgrid_steps():
    d = _two_layers()
    for sigma, scale in ((0.25, 1), (0.25, 2), (1.0, 4)):
        e = perturbed_disparity(d, f"gt+noise:{sigma}", scale=scale, seed_key=KEY) - d
        assert e.std() == pytest.approx(sigma * scale, rel=0.01)
        assert abs(e.mean()) < 0.01 * sigma * scale
    # alpha_s scales the same draws: the error on the alpha_s = 4 grid is twice the alpha_s = 2 one
    e2 = perturbed_disparity(d, "gt+noise:0.1", scale=2, seed_key=KEY) - d
    e4 = perturbed_disparity(d, "gt+noise:0.1", scale=4, seed_key=KEY) - d
    np.testing.assert_allclose(e4, 2 * e2, atol=1e-5)


def test_level_zero_is_the_ground_truth_bit_for_bit():
    d = _two_layers(64)
    for label in ("gt+noise:0", "gt+outliers:0", "gt+outliers:0+noise:0.0"):
        p = perturbed_disparity(d, label, scale=2, seed_key=KEY)
        assert p.dtype == np.float32 and np.array_equal(p, d) and p is not d
    assert perturbed_disparity(None, "gt+noise:1", scale=1, seed_key=KEY) is None


def test_outliers_are_the_asked_fraction_on_another_layer():
    d = _two_layers()
    for rate in (0.01, 0.05, 0.2):
        p = perturbed_disparity(d, f"gt+outliers:{rate}", scale=1, seed_key=KEY)
        moved = p != d
        # 8 draws per pixel: a pixel stays on its own layer with probability 2^-8 (two equal layers)
        assert moved.mean() == pytest.approx(rate, rel=0.01)
        assert set(np.unique(p[moved])) <= {-1.5, 2.0}  # a value the map has: the other layer
        assert np.all(p[moved] != d[moved])
    ramp = np.tile(np.linspace(0, 4, 300, dtype=np.float32), (300, 1))
    p = perturbed_disparity(ramp, "gt+outliers:0.1", scale=1, seed_key=KEY)
    moved = p != ramp
    assert moved.mean() == pytest.approx(0.1, abs=0.002)
    assert p.min() >= 0 and p.max() <= 4
    assert np.all(np.abs(p[moved] - ramp[moved]) > LAYER_GAP * 4)  # a wrong layer, not a neighbour on the ramp


def test_draws_are_seeded_by_scene_and_kind_and_shared_by_the_levels():
    d = _two_layers(256)
    a = perturbed_disparity(d, "gt+noise:0.25", scale=2, seed_key=KEY)
    assert np.array_equal(a, perturbed_disparity(d, "gt+noise:0.25", scale=2, seed_key=KEY))
    assert not np.array_equal(a, perturbed_disparity(d, "gt+noise:0.25", scale=2, seed_key="another scene"))
    b = perturbed_disparity(d, "gt+noise:0.5", scale=2, seed_key=KEY)
    np.testing.assert_allclose(b - d, 2 * (a - d), atol=1e-5)  # common random numbers
    few = perturbed_disparity(d, "gt+outliers:0.01", scale=2, seed_key=KEY)
    many = perturbed_disparity(d, "gt+outliers:0.05", scale=2, seed_key=KEY)
    assert np.array_equal(few[few != d], many[few != d])  # the smaller rate's outliers are the larger one's
    both = perturbed_disparity(d, "gt+outliers:0.05+noise:0.25", scale=2, seed_key=KEY)
    np.testing.assert_allclose(both - many, a - d, atol=1e-5)  # outliers first, then the same noise
    stack = np.broadcast_to(d, (3, 3) + d.shape)
    p = perturb(stack, Perturbation(noise=0.1, outliers=0.05), scale=1, seed_key=KEY)
    assert p.shape == stack.shape and not np.array_equal(p[0, 0], p[1, 1])  # each view its own draws


@pytest.mark.parametrize("label, message", [
    ("gt+nois:0.1", "'nois:0.1' is not a perturbation"),
    ("gt+noise:-0.1", r"noise must be a number in \[0, 100\]"),
    ("gt+noise:abc", r"noise must be a number in \[0, 100\], got 'abc'"),
    ("gt+noise:nan", "noise must be a number"),
    ("gt+outliers:1.5", r"outliers must be a number in \[0, 1\]"),
    ("gt+noise:0.1+noise:0.2", "noise appears twice"),
    ("gt+", "'' is not a perturbation"),
])
def test_bad_labels_name_the_key_and_the_rule(label, message):
    with pytest.raises(ValueError, match=message):
        parse_label(label)
    doc = {"name": "t", "disparity": ["gt", label],
           "groups": [{"preset": "hci", "alpha_s": [2], "scenes": ["layers:21"]}]}
    with pytest.raises(SuiteError, match=rf"^suite: disparity: .*{message}.*expected gt\+noise:SIGMA") as e:
        parse_suite(doc)
    assert "\n" not in str(e.value)


def test_a_sweep_needs_gt_and_a_perturbed_source():
    assert sweep_problem(["gt", "gt+noise:0.1"], "s") is None and sweep_problem(["gt", "estimated"], None) is None
    doc = {"name": "t", "groups": [{"preset": "hci", "alpha_s": [2], "scenes": ["layers:21"]}]}
    for disparity, sweep, message in ((["gt+noise:0.1"], "s", "needs 'gt'"), (["gt"], "s", "needs 'gt'"),
                                      (["gt", "gt+noise:0.1"], "../up", "the sweep's name '../up' contains a path separator"),
                                      (["gt", "gt+noise:0.1"], 3, "expected the sweep's name")):
        with pytest.raises(SuiteError, match=f"^suite: sweep: .*{message}"):
            parse_suite({**doc, "disparity": disparity, "sweep": sweep})


def test_the_shipped_sweep_suite():
    s = load_suite("sweep_disparity_noise")
    assert s.sweep == "disparity_noise" and s.split == "test" and s.references == ("thin_lens",)
    levels = [parse_label(d) for d in s.disparity if d != "gt"]
    assert sorted(p.noise for p in levels if p.noise) == [0.05, 0.1, 0.25, 0.5, 1.0]
    assert sorted(p.outliers for p in levels if p.outliers) == [0.01, 0.05, 0.2]
    assert {"sas", "fdl", "spatio_angular", "spatio_angular_ms", "spatio_angular_paper", "spatio_angular_paper_ms",
            "sibr", "synth_sas"} == set(s.methods)
    others = set()
    for name in ("paper", "stats", "dev", "ci", "hard", "sharpness"):
        others |= set(load_suite(name).scene_names())
    assert not set(s.scene_names()) & others


def _write_sweep_suite(tmp_path, disparity):
    """Three saved two-plane light fields (5x5 of 40 px, d = -+1 px/view, exact thin-lens references) and a sweep
    suite over them: spatio_angular swept, sas the flat baseline, t_centre ground truth only."""
    scenes = []
    for k in range(3):
        lf = two_plane_lightfield(5, 40, 1, seed=10 + k)
        lf.add_reference(0.0, 2.0, thin_lens_of(lf, 2.0), renderer="test")
        scenes.append(f'{{ lightfield = "{lf.save(tmp_path / f"lf{k}")}", name = "tp{k}" }}')
    labels = ", ".join(f'"{d}"' for d in disparity)
    path = tmp_path / "tiny_sweep.toml"
    path.write_text(f'name = "tiny_sweep"\nsweep = "tiny"\nmethods = ["sas", "spatio_angular", "t_centre"]\n'
                    f'gt_only = ["t_centre"]\ndisparity = [{labels}]\nreferences = ["thin_lens"]\nrepeats = 1\n'
                    f'warmup = 0\n[[groups]]\npreset = "hci"\nalpha_s = [2]\nscenes = [{", ".join(scenes)}]\n')
    return path


def test_a_sweep_end_to_end_into_reports_sweeps(tmp_path, monkeypatch, capsys):
    path = _write_sweep_suite(tmp_path, ["gt", "gt+noise:0.25", "gt+noise:2.0", "gt+outliers:0.2"])
    monkeypatch.chdir(tmp_path)
    assert main(["run", str(path), "--no-progress"]) == 0
    out = tmp_path / "reports" / "sweeps" / "tiny"
    for name in ("results.csv", "run.json", "sweep.csv", "sweep.md", "sweep.png", "sweep_spatio_angular.png"):
        assert (out / name).is_file(), name
    assert not (out / "tables.md").exists()  # a sweep's report is its curves
    t = pd.read_csv(out / "sweep.csv")
    sa = t[t["method"] == "spatio_angular"].set_index("disparity")
    assert list(sa.index) == ["gt", "gt+noise:0.25", "gt+noise:2.0", "gt+outliers:0.2"]  # by axis and level
    assert (sa["n"] == 3).all() and sa.loc["gt", "diff"] == 0
    # disparity errors cost the filter: 2 px/view of noise (4 on the alpha_s = 2 grid) loses dB on every scene
    big = sa.loc["gt+noise:2.0"]
    assert big["diff"] < -1.0 and big["ci_high"] < 0 and math.isfinite(big["ci_low"])
    assert sa.loc["gt+noise:0.25", "diff"] > big["diff"]
    assert big["psnr"] == pytest.approx(big["base_psnr"] + big["diff"], abs=1e-3)  # every scene paired
    flat = t[t["method"] == "sas"]
    assert list(flat["disparity"]) == ["none"] and flat["n"].iloc[0] == 3  # run once per case
    assert list(t[t["method"] == "t_centre"]["disparity"]) == ["gt"]  # gt_only: not swept
    md = (out / "sweep.md").read_text()
    assert "Not swept (ground truth only" in md and "t_centre" in md and "sas" in md
    assert "| spatio_angular |" in md and "### Gaussian noise" in md and "### Wrong-layer outliers" in md


def test_a_bad_sweep_label_stops_the_run_before_any_work(tmp_path, monkeypatch, capsys):
    path = _write_sweep_suite(tmp_path, ["gt", "gt+noise:0.25", "gt+outliers:2"])
    monkeypatch.chdir(tmp_path)
    assert main(["run", str(path), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert "disparity: 'gt+outliers:2': outliers must be a number in [0, 1]" in err and "\n" not in err
    assert not (tmp_path / "reports").exists()


def test_sweep_table_pairs_scenes_and_leaves_out_saturated_rows():
    rows = []
    for s, (g, n) in enumerate([(40.0, 38.0), (41.0, 38.5), (39.0, 37.5), (42.0, 39.0)]):
        for label, v in (("gt", g), ("gt+noise:0.5", n)):
            rows.append({"preset": "hci", "alpha_s": 2, "reference": "thin_lens", "method": "m", "disparity": label,
                         "scene": f"s{s}", "focus": 0.0, "psnr": v, "status": "ok", "floor_db": 60.0})
    rows.append({**rows[0], "disparity": "gt+noise:0.5", "scene": "s9", "psnr": 80.0})  # no gt row, saturated
    t = sweep_table(pd.DataFrame(rows))
    r = t[t["disparity"] == "gt+noise:0.5"].iloc[0]
    assert r["n"] == 4 and r["diff"] == pytest.approx(-2.25) and r["ci_low"] < -2.25 < r["ci_high"] < 0
    assert t.attrs["saturated"] == 1
