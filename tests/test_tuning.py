"""`lfbench tune`: tuners read dev scenes only, and their rules pick what they say on given scores."""

import json
import math

import pandas as pd
import pytest

from lfbench.cli import main
from lfbench.evaluate import tuning
from lfbench.evaluate.suite import builtin_suites, load_suite
from lfbench.evaluate.tuning import (TUNERS, TuneResult, choose_best, choose_max_cell, dev_scenes, require_dev,
                                     round_blur, write_record)


def _no_work(*args, **kwargs):
    raise AssertionError("a tuner started work before refusing its scenes")


@pytest.fixture
def no_work(monkeypatch):
    """Any run or render a tuner starts fails the test."""
    monkeypatch.setattr(tuning, "run_suite", _no_work)
    monkeypatch.setattr(tuning, "load_lightfield", _no_work)


def _test_scenes():
    """(scene, suite) of a few test suites' scenes."""
    out = []
    for suite in ("paper", "ci"):
        s = load_suite(suite)
        assert s.split == "test"
        out.append((s.scene_names()[0], suite))
    return out


def test_tuning_reads_dev_only(no_work):
    dev = dev_scenes()[0]
    for name, tuner in TUNERS.items():
        for i, (scene, suite) in enumerate(_test_scenes()):
            scenes = [scene] if i else [dev, scene]  # alone, or hidden behind a dev scene
            with pytest.raises(ValueError, match=rf"{scene!r} is a test scene .*{suite}"):
                tuner.fn(scenes, progress=False)
        with pytest.raises(ValueError, match="'layers:77777' is not a scene of any dev suite"):
            tuner.fn(["layers:77777"], progress=False)


def test_dev_suite_shares_no_scene_with_any_test_suite():
    dev, test = set(), set()
    for name in builtin_suites():
        s = load_suite(name)
        (dev if s.split == "dev" else test).update(s.scene_names())
    assert load_suite("dev").split == "dev" and dev
    assert not dev & test, sorted(dev & test)


def test_guard_accepts_dev_scenes():
    scenes = dev_scenes()
    assert require_dev(scenes) == scenes
    assert require_dev(scenes[:1] * 2) == scenes[:1]  # each once
    with pytest.raises(ValueError, match="scenes: expected at least one"):
        require_dev([])


def test_max_cell_rule_picks_the_smallest_bound_within_the_loss():
    losses = {2.0: 3.1, 3.0: 1.6, 4.0: 1.5, 5.0: 0.9, 6.0: 0.4, 8.0: 0.2}
    assert choose_max_cell(losses) == 4.0  # 1.5 dB exactly is within
    assert choose_max_cell({2.0: 1.0, 3.0: 2.0, 4.0: 0.5}) == 2.0  # the smallest that passes, not the first run
    assert choose_max_cell({2.0: math.nan, 3.0: 1.2}) == 3.0  # an unmeasured bound is not chosen
    assert choose_max_cell({2.0: 4.0, 8.0: 1.6}) is None


def test_best_rule_keeps_the_current_value_within_the_tie():
    cur, other = (0.01, 0.01), (1.0, 0.1)
    assert choose_best({other: 30.08, cur: 30.0}, cur) == cur
    assert choose_best({other: 30.2, cur: 30.0}, cur) == other
    assert choose_best({other: 30.2, (0.1, 0.1): 29.0}, cur) == other  # current not measured: the best
    assert choose_best({other: math.nan}, cur) is None


def test_blur_is_rounded_to_the_step():
    assert round_blur(0.2621) == 0.25 and round_blur(0.276) == 0.3 and round_blur(0.0) == 0.0


def test_current_values_are_candidates():
    """The tie rule can only keep the committed value if the grid holds it."""
    for name in ("max_cell_px", "fdl_lambdas"):
        t = TUNERS[name]
        assert any(tuning.TuneResult(name, "", c, t.current(), [], []).agrees for c in t.candidates), name


def test_max_cell_tuner_pairs_single_and_multi_scale(monkeypatch):
    """On made-up PSNRs (no rendering): the loss per bound is single minus multi-scale on the dev groups' alpha_s >= 4."""
    seen = []

    def fake_run(suite, *, out, options):
        seen.append(suite)
        c = suite.params["spatio_angular_ms"]["max_cell_px"]
        rows = []
        for g in suite.groups:
            for sc in g.scenes:
                for a in g.alpha_s:
                    rows.append(dict(preset=g.preset, scene=sc.name, alpha_s=a, method="spatio_angular",
                                     reference="dense_sas", psnr=40.0, status="ok"))
                    rows.append(dict(preset=g.preset, scene=sc.name, alpha_s=a, method="spatio_angular_ms",
                                     reference="dense_sas", psnr=40.0 - 6.0 / c, status="ok"))
        return pd.DataFrame(rows)

    monkeypatch.setattr(tuning, "run_suite", fake_run)
    r = tuning.tune_max_cell_px(progress=False)
    assert r.chosen == 4.0  # 6 / 4 = 1.5 dB, 6 / 3 = 2 dB
    assert {g.preset: g.alpha_s for g in seen[0].groups} == {"hci": (4,), "stanford": (4, 8)}
    assert seen[0].references == ("dense_sas",) and seen[0].repeats == 1
    assert set(r.scenes) == set(dev_scenes())


def test_record_refuses_a_file_it_did_not_write(tmp_path):
    r = TuneResult("camera_blur", "rule", 0.25, 0.25, [{"candidate": "x", "s2": 0.1}], ["layers:1001"])
    mine = write_record(r, tmp_path / "t.json")
    assert json.loads(mine.read_text())["agrees"] is True
    write_record(r, mine)  # its own record: replaced
    write_record(r, tmp_path / "t.md")
    write_record(r, tmp_path / "t.md")
    user = tmp_path / "notes.md"
    user.write_text("my notes")
    with pytest.raises(ValueError, match="--out .*notes.md: exists and was not written by `lfbench tune`"):
        write_record(r, user)
    assert user.read_text() == "my notes"


def test_cli_lists_and_refuses_in_one_line(capsys, no_work):
    assert main(["tune", "--list"]) == 0
    out = capsys.readouterr().out
    assert all(name in out for name in TUNERS)
    assert main(["tune", "camera_blur", "--scenes", "planes", "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "'planes' is a test scene" in err
    assert main(["tune", "max_cel_px"]) == 2
    assert "did you mean 'max_cell_px'" in capsys.readouterr().err
