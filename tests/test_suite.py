"""Suite files: the shipped ones load, bad ones fail with errors naming the key."""

import pytest

from lfbench.evaluate.suite import SuiteError, builtin_suites, load_suite, parse_suite


def _doc(**over):
    doc = {"name": "t", "groups": [{"preset": "hci", "alpha_s": [2, 4], "scenes": ["planes"]}]}
    doc.update(over)
    return doc


def test_shipped_suites_load():
    assert {"paper", "ci", "hard", "sharpness"} <= set(builtin_suites())
    paper = load_suite("paper")
    assert [g.preset for g in paper.groups] == ["hci", "stanford"]
    assert paper.groups[0].alpha_s == (2, 4) and paper.groups[1].alpha_s == (2, 4, 8)
    # the paper's comparison: its filter as printed beside the improved one, every baseline, GT and estimated
    assert {"spatio_angular_paper", "spatio_angular", "sas", "fdl", "sibr", "slfr"} <= set(paper.methods)
    assert paper.disparity == ("gt", "estimated") and paper.gt_only == ("slfr_gt", "fdl_tuned")
    assert set(paper.references) == {"dense_sas", "thin_lens"} and paper.repeats >= 3
    assert paper.groups[1].render_preset == "stanford"
    assert load_suite("paper", full=True).groups[1].render_preset == "stanford_full"
    ci = load_suite("ci")
    assert all(g.size and g.size <= 128 for g in ci.groups)
    hard = load_suite("hard")
    assert {g.focus for g in hard.groups} >= {"near", "far"}
    assert [g.camera_blur for g in paper.groups] == [0.0, 0.0]  # the spectral matching rule on the dev scenes (lfbench tune camera_blur)
    assert all(g.camera_blur == 0.0 for g in (*ci.groups, *hard.groups))
    sharp = load_suite("sharpness")
    assert [g.camera_blur for g in sharp.groups] == [0.0, 0.7, 1.5]
    assert {g.render_preset for g in sharp.groups} == {"hci"} and set(sharp.methods) == set(paper.methods)
    assert all(g.scenes == sharp.groups[0].scenes and g.alpha_s == (2, 4) for g in sharp.groups)


def test_shipped_scene_names_exist():
    scene = pytest.importorskip("lfbench.render.scene")
    names = set(scene.builtin_scenes())
    for s in ("paper", "ci", "hard"):
        for g in load_suite(s).groups:
            for sc in g.scenes:
                assert sc.kind != "builtin" or sc.name in names, (s, sc.name)


def test_defaults_and_scene_kinds(tmp_path):
    (tmp_path / "lf").mkdir()
    (tmp_path / "lf" / "lightfield.json").write_text("{}")
    (tmp_path / "my.xml").write_text("<scene/>")
    p = tmp_path / "s.toml"
    p.write_text('name = "x"\n[[groups]]\npreset = "hci"\nalpha_s = [2]\n'
                 'scenes = ["planes", "my.xml", { lightfield = "lf", name = "saved" }]\n')
    s = load_suite(p)
    kinds = [(sc.name, sc.kind) for sc in s.groups[0].scenes]
    assert kinds == [("planes", "builtin"), ("my", "file"), ("saved", "lightfield")]
    assert s.disparity == ("gt",) and s.crop is None and s.repeats == 3


@pytest.mark.parametrize("over, match", [
    ({"colour": 1}, "colour: unknown key"),
    ({"groups": []}, "groups: expected at least one"),
    ({"references": ["dense"]}, "unknown reference 'dense'"),
    ({"repeats": 0}, r"repeats: expected an integer in \[1, 1000\]"),
    ({"repeats": 10**9}, r"repeats: expected an integer in \[1, 1000\]"),
    ({"crop": -1}, r"crop: expected an integer in \[0, 4096\]"),
    ({"slow_seconds": float("inf")}, "slow_seconds: expected a finite number"),
    ({"name": "../escape"}, "name: the name '../escape' contains"),
    ({"groups": [{"preset": "../x", "alpha_s": [2], "scenes": ["planes"]}]}, r"groups\[0\].preset: the name '../x'"),
    ({"methods": []}, "methods: expected at least one"),
    ({"methods": ["sas"], "params": {"fdl": {"n_layers": 3}}}, r"params.fdl: method 'fdl' is not in"),
    ({"groups": [{"preset": "hci", "alpha_s": [3], "scenes": ["planes"]}]}, "does not divide the 9x9"),
    ({"groups": [{"preset": "hci", "alpha_s": [], "scenes": ["planes"]}]}, r"groups\[0\].alpha_s"),
    ({"groups": [{"preset": "hci", "alpha_s": [2], "scenes": []}]}, r"groups\[0\].scenes"),
    ({"groups": [{"preset": "hci", "alpha_s": [2], "scenes": ["planes"], "focus": "middel"}]}, "focus: expected one of"),
    ({"groups": [{"preset": "hci", "alpha_s": [2], "scenes": ["planes", "planes"]}]}, "appears twice"),
    ({"groups": [{"preset": "hci", "alpha_s": [2], "scenes": ["no/such.xml"]}]}, "does not exist"),
    ({"groups": [{"preset": "hci", "alpha_s": [2], "scenes": ["plane"]}]}, r"unknown built-in scene 'plane' \(did you mean 'planes'\?\)"),
    ({"groups": [{"preset": "hci", "alpha_s": [2], "scenes": [{"lightfield": "nowhere"}]}]}, "is not a folder"),
    ({"fractional_focus": {"group": 0, "scene": "nope", "focus": 0.4}}, "fractional_focus.scene"),
    ({"groups": [{"preset": "hci", "alpha_s": [2], "scenes": ["planes"], "camera_blur": -0.5}]},
     r"groups\[0\].camera_blur: expected a Gaussian sigma in px within \[0, 16\], got -0.5"),
    ({"groups": [{"preset": "hci", "alpha_s": [2], "scenes": ["planes"], "camera_blur": "soft"}]}, "camera_blur: expected"),
])
def test_bad_suites_name_the_key(over, match):
    with pytest.raises(SuiteError, match=match):
        parse_suite(_doc(**over))


def test_bad_files(tmp_path):
    with pytest.raises(SuiteError, match="unknown suite 'papr'"):
        load_suite("papr")
    with pytest.raises(FileNotFoundError):
        load_suite(tmp_path / "none.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("name = [\n")
    with pytest.raises(SuiteError, match="not valid TOML"):
        load_suite(bad)


def test_a_group_can_skip_methods(tmp_path):
    from lfbench.evaluate.runner import plan

    doc = {"name": "s", "methods": ["sas", "fdl"], "groups": [
        {"preset": "hci", "alpha_s": [2], "scenes": ["planes"]},
        {"preset": "stanford", "alpha_s": [2], "scenes": ["planes"], "skip_methods": ["fdl"]}]}
    cases = plan(parse_suite(doc))
    assert {(c.group, c.method) for c in cases} == {(0, "sas"), (0, "fdl"), (1, "sas")}
    with pytest.raises(SuiteError, match="skip_methods"):
        parse_suite({**doc, "groups": [{**doc["groups"][0], "skip_methods": ["nosuch"]}]})
