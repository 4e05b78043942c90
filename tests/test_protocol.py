"""The protocol's arithmetic (lfbench.core.rules), the evaluated case's Setting and the run folder."""

from __future__ import annotations

import json

import numpy as np
import pytest

import lfbench
from lfbench.core import rules
from lfbench.evaluate.protocol import Setting
from lfbench.evaluate.runfolder import REPOSITORY, RunFolder, portable_path
from tests.conftest import plane_lightfield


# ------------------------------------------------------------------ rules, by hand
def test_grid_aperture_and_eq8_threshold():
    assert rules.grid_aperture(9) == 4.0 and rules.grid_aperture(9, 5) == 2.0 and rules.grid_aperture(17) == 8.0
    assert rules.in_focus_threshold(4.0) == 0.125 and rules.in_focus_threshold(0.5) == 1.0


@pytest.mark.parametrize("n, alpha_s, kept", [(9, 1, list(range(9))), (9, 2, [0, 2, 4, 6, 8]), (9, 3, [1, 4, 7]),
                                              (9, 4, [0, 4, 8]), (9, 5, [4]), (4, 2, [1, 3]), (17, 8, [0, 8, 16])])
def test_subgrid_keeps_the_views_counted_from_the_centre(n, alpha_s, kept):
    assert rules.subgrid_indices(n, alpha_s).tolist() == kept
    assert rules.subgrid_views(n, alpha_s) == len(kept)


def test_largest_subsampling_keeps_two_views():
    assert rules.largest_subsampling(9, 9) == 4 and rules.largest_subsampling(5, 5) == 2
    assert rules.largest_subsampling(4, 4) == 2  # 4 views, centre 1: alpha_s 2 keeps views 1 and 3
    assert rules.largest_subsampling(17, 9) == 4 and rules.largest_subsampling(1, 1) == 1


def test_alpha_s_problem():
    assert rules.alpha_s_problem(2) is None and rules.alpha_s_problem(np.int64(3)) is None
    for bad in (0, -1, 1.5, True, "2"):
        assert "integer >= 1" in rules.alpha_s_problem(bad)


def test_request_bounds_by_hand():
    o = rules.centre_offsets(5, 5)
    assert o[0, 0].tolist() == [-2, -2] and o[2, 2].tolist() == [0, 0]
    assert rules.aperture_reach(o) == 2.5 and rules.aperture_reach(rules.centre_offsets(4, 6)) == 1.5
    assert rules.reach_problem(2.5, o, "the grid") is None
    assert "at most 2.5 is covered" in rules.reach_problem(2.6, o, "the grid")
    assert rules.shift_problem(10.0, o, (20, 20)) is None  # 2 x 10 px = the image
    assert "more than the 20x20 image" in rules.shift_problem(10.5, o, (20, 20))
    assert rules.coc_problem((-1.0, 3.0), 1.0, 5.0, (10, 10)) is None  # rho_A max|d - d_F| = 5 x 2 px: the image
    assert "circle of confusion of 15 px" in rules.coc_problem((-2.0, 3.0), 1.0, 5.0, (10, 10))


def test_refocus_and_the_renderer_refuse_a_wide_aperture_with_one_sentence():
    from lfbench.render.arguments import check_references
    from lfbench.render.errors import RenderArgumentError

    sentence = rules.reach_problem(2.0, rules.centre_offsets(3, 3), "the 3x3 grid")
    lf = plane_lightfield(S=3, T=3, H=16, W=16)
    with pytest.raises(ValueError) as request_error:
        lfbench.refocus(lf, "sas", focus=0.0, aperture=2.0)
    with pytest.raises(RenderArgumentError) as render_error:
        check_references([(0.0, 2.0)], views=3, size=64)
    assert "rho_A=2 view steps is larger than the 3x3 grid" in sentence
    for e in (request_error.value, render_error.value):
        assert "is larger than the 3x3 grid" in str(e) and "at most 1.5 is covered by views" in str(e)


# ------------------------------------------------------------------ the Setting of a case
def test_setting_on_a_subgrid():
    s = Setting.of_grid((9, 9), 0.41)
    assert (s.full_aperture, s.grid, s.focus, s.aperture) == (4.0, (9, 9), 0.41, 4.0)
    t = s.on_grid(2)
    assert t.grid == (5, 5) and t.focus == 0.82 and t.aperture == 2.0 and t.alpha_s == 2
    assert t.threshold == s.threshold == 0.125  # Eq. 8's band on the full grid, whatever the sub-grid
    assert s.on_grid(4).grid == (3, 3) and s.on_grid(4).aperture == 1.0
    with pytest.raises(ValueError, match="1x1 grid has no aperture"):
        Setting.of_grid((1, 1), 0.0)


@pytest.mark.parametrize("alpha_s", [1, 2, 3, 4])
def test_setting_agrees_with_the_subsampled_light_field(alpha_s):
    lf = plane_lightfield(S=9, T=9, H=12, W=12, d=0.5)
    sub = lf.subsample(alpha_s)
    s = Setting.of_grid(lf.grid_shape, 0.3).on_grid(alpha_s)
    assert sub.grid_shape == s.grid
    assert float(sub.centre_disparity.mean()) == pytest.approx(0.5 * alpha_s)  # disparities scale like the focus
    assert list(sub.meta.get("source_rows", range(9))) == rules.subgrid_indices(9, alpha_s).tolist()


# ------------------------------------------------------------------ the run folder
def test_run_folder_paths_and_records(tmp_path):
    run = RunFolder(tmp_path / "out")
    assert run.results == tmp_path / "out" / "results.csv" and run.run_info.name == "run.json"
    assert run.case_record("k").parent == run.cases and run.reference_image("s", "thin_lens").parent.name == "refs"
    assert run.estimate("hci", "fence", 2, "flow").name == "hci-fence-a2-flow.npz"
    run.create_cases()
    assert (run.cases / ".gitignore").read_text().strip().endswith("*")
    assert run.read_record("k") is None
    run.case_record("k").write_text("{not json")
    assert run.read_record("k") is None  # unreadable: computed again
    run.case_record("k").write_text("[1, 2]")
    assert run.read_record("k") is None  # not a record
    run.case_record("k").write_text(json.dumps({"status": "ok"}))
    assert run.read_record("k") == {"status": "ok"}


def test_portable_paths_carry_no_machine_path(tmp_path, monkeypatch):
    assert portable_path(REPOSITORY / "lfbench" / "evaluate" / "suites" / "paper.toml") == "lfbench/evaluate/suites/paper.toml"
    monkeypatch.chdir(tmp_path)
    (tmp_path / "mine").mkdir()
    assert portable_path(tmp_path / "mine" / "s.toml") == "mine/s.toml"
    assert portable_path("/somewhere/else/s.toml") == "s.toml"
    assert portable_path(None) is None
