"""The protocol's extension axes (aperture shape, tilted plane, viewpoint, rho_A) from suite to score.

Suite keys and their errors, the case and scene keys of a lens, a viewpoint off a sub-grid, the crop, regions and
noise floor of a lens (analytic counts), and runs end to end: on a saved two-plane light field whose thin-lens
references are the exact means of the views inside each lens's aperture (integer shifts, d_F = 0), and on a
rendered 5x5 grid of 48 px with both references made with the lens.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest

import lfbench.render.lens_sensor  # noqa: F401  (imported unpatched: it binds the Mitsuba loader at import)
from lfbench.core import rules
from lfbench.core.lens import Lens
from lfbench.evaluate.bench import two_plane_lightfield
from lfbench.evaluate.protocol import SetupError, Setting, plan, scene_key
from lfbench.evaluate.results import read_results
from lfbench.evaluate.runner import run_suite
from lfbench.evaluate.scene_prep import reference_floor, scene_crop, scene_regions
from lfbench.evaluate.suite import SuiteError, load_suite, parse_suite
from lfbench.ops.aperture import Aperture
from lfbench.refocusing.registry import METHODS, register_method


def _doc(**group):
    return {"name": "x", "methods": ["fdl"], "groups": [{"preset": "hci", "views": 9, "size": 32, "alpha_s": [2],
                                                          "scenes": ["planes"], **group}]}


def test_lens_keys_parse_into_the_group(tmp_path):
    s = parse_suite(_doc(aperture={"aperture_shape": "polygon", "blades": 6}, viewpoint=[2, -2], aperture_radius=2.5))
    g = s.groups[0]
    assert g.lens == Lens({"aperture_shape": "polygon", "blades": 6}, (0.0, 0.0), (2.0, -2.0))
    assert g.aperture_radius == 2.5 and g.lens.label() == "polygon 6, view (+2, -2)"
    tilted = parse_suite(_doc(aperture={"aperture_shape": "ring", "inner": 0.5}, tilt=[0.01, 0])).groups[0]
    assert tilted.lens.label() == "ring 0.5, tilt (0.01, 0)"
    with pytest.raises(ValueError, match=r"groups\[0\]\.tilt: .*a tilt or a viewpoint, not both"):
        parse_suite(_doc(tilt=[0.01, 0], viewpoint=[2, -2]))
    default = parse_suite(_doc()).groups[0]
    assert default.lens.is_default and default.aperture_radius is None and default.disparity is None
    # a mask path is relative to the suite file
    import imageio.v3 as iio

    (tmp_path / "sub").mkdir()
    iio.imwrite(tmp_path / "sub" / "m.png", np.full((8, 8), 255, np.uint8))
    f = tmp_path / "s.toml"
    f.write_text('name = "m"\nmethods = ["fdl"]\n[[groups]]\npreset = "hci"\nviews = 9\nalpha_s = [2]\n'
                 'scenes = ["planes"]\naperture = { aperture_shape = "mask", mask = "sub/m.png" }\n')
    assert load_suite(f).groups[0].lens.aperture["mask"] == str((tmp_path / "sub" / "m.png").resolve())


@pytest.mark.parametrize("group, match", [
    ({"aperture": {"aperture_shape": "polygon", "blades": 2}}, r"groups\[0\]\.aperture: .*blades"),
    ({"aperture": {"shape": "ring"}}, r"groups\[0\]\.aperture: expected a table of some of aperture_shape"),
    ({"aperture": {"aperture_shape": "ring", "inner": 1.5}}, r"groups\[0\]\.aperture: .*inner"),
    ({"tilt": [0.01]}, r"groups\[0\]\.tilt: expected \[g_x, g_y\]"),
    ({"tilt": ["a", 0]}, r"groups\[0\]\.tilt"),
    ({"viewpoint": [1.5, 0]}, r"groups\[0\]\.viewpoint: expected \[di, dj\], whole"),
    ({"aperture_radius": 0}, r"groups\[0\]\.aperture_radius: expected rho_A"),
    ({"aperture_radius": True}, r"groups\[0\]\.aperture_radius"),
    ({"disparity": ["gt+noise:0.5"]}, r"groups\[0\]\.disparity: expected some of the suite's disparity"),
])
def test_bad_lens_keys_name_the_file_group_and_key(tmp_path, group, match):
    with pytest.raises(SuiteError, match=match) as e:
        parse_suite(_doc(**group), path=tmp_path / "bad.toml")
    assert str(e.value).startswith(str(tmp_path / "bad.toml")) and "\n" not in str(e.value)


def test_one_preset_label_one_lens_and_one_scene_name_per_folder(tmp_path):
    doc = _doc()
    doc["groups"].append({**doc["groups"][0], "focus": "near", "tilt": [0.01, 0.0]})
    with pytest.raises(SuiteError, match=r"preset 'hci' of groups\[0\] and groups\[1\] has two lenses"):
        parse_suite(doc)
    doc["groups"][1]["preset"] = "tilted"
    doc["groups"][1]["render_preset"] = "hci"
    assert parse_suite(doc).groups[1].lens.tilted
    folder = two_plane_lightfield(5, 16, 1).save(tmp_path / "lf")
    two = {"name": "t", "methods": ["fdl"], "groups": [
        {"preset": "a", "alpha_s": [1], "scenes": [{"lightfield": str(folder), "name": "one"}]},
        {"preset": "b", "alpha_s": [1], "scenes": [{"lightfield": str(folder), "name": "two"}]}]}
    with pytest.raises(SuiteError, match=r"groups\[1\]\.scenes: the light-field folder .* as 'one' and as 'two'"):
        parse_suite(two)


def test_case_and_scene_keys_follow_the_lens_and_radius():
    base = parse_suite(_doc())
    explicit = parse_suite(_doc(tilt=[0, 0], viewpoint=[0, 0], aperture={}))
    sc = base.groups[0].scenes[0]
    assert scene_key(base, 0, sc) == scene_key(explicit, 0, sc)  # the paper's lens keeps the scene's key
    keys = {}
    for name, g in {"paper": {}, "hexagon": {"aperture": {"aperture_shape": "polygon", "blades": 6}},
                    "ring": {"aperture": {"aperture_shape": "ring", "inner": 0.5}}, "tilt": {"tilt": [0.01, 0]},
                    "view": {"viewpoint": [2, -2]}, "radius": {"aperture_radius": 0.5}}.items():
        s = parse_suite(_doc(**g))
        keys[name] = ([c.key for c in plan(s)], scene_key(s, 0, sc), scene_key(s, 0, sc, with_lens=False))
        assert [c.key for c in plan(s)] == keys[name][0]  # stable: the same suite plans the same keys
    assert len({k[0][0] for k in keys.values()}) == len(keys)
    assert len({k[1] for k in keys.values()}) == len(keys)
    assert len({k[2] for k in keys.values()}) == 1  # the views are the same scene's


def test_a_viewpoint_off_a_subgrid_is_refused_before_any_work(tmp_path):
    s = parse_suite(_doc(viewpoint=[1, 0], alpha_s=[1, 2]))
    with pytest.raises(SetupError, match=r"groups\[0\] \(preset 'hci'\): viewpoint \(\+1, \+0\) is no view of the "
                                         r"alpha_s=2 sub-grid"):
        run_suite(s, out=tmp_path / "o", progress=False)
    assert not (tmp_path / "o").exists()
    with pytest.raises(SetupError, match="outside the 9x9 grid"):
        plan(parse_suite(_doc(viewpoint=[6, 0])))
    setting = Setting.of_grid((9, 9), 0.5, lens=Lens({}, (0.01, -0.02), (2.0, -2.0)), aperture=2.0)
    sub = setting.on_grid(2)
    assert sub.lens_on_grid == Lens({}, (0.02, -0.04), (1.0, -1.0)) and sub.view == (3, 1) and setting.view == (6, 2)
    assert (sub.focus, sub.aperture, sub.threshold) == (1.0, 1.0, 0.25)
    with pytest.raises(ValueError, match="alpha_s=4 sub-grid"):
        setting.on_grid(4)


def test_crop_regions_and_floor_of_a_lens():
    # tilted plane d_F(x, y) = g_x x over a flat map d = 0, rho_A = 2: in focus where |g_x x| <= 1/4
    g, W, rho = 0.01, 64, 2.0
    s = Setting.of_grid((9, 9), 0.0, lens=Lens({}, (g, 0.0)), aperture=rho)
    m = scene_regions(np.zeros((8, W)), s)
    x = np.arange(W) + 0.5 - W / 2
    assert (m["in_focus"][0] == (np.abs(g * x) <= 0.25)).all() and m["in_focus"][0].sum() == 50
    assert (m["foreground"][0] == (g * x < -0.25)).all() and not m["edges"].any()
    # crop: shift rho |d_F| at the corner (2 * 0.315 = 0.63) + CoC rho max|d - d_F| (0.63) -> ceil(1.26) + 1
    assert scene_crop(s, np.zeros((8, W)), (0.0, 0.0), (8, W)) == 3
    assert scene_crop(Setting.of_grid((9, 9), 0.0, aperture=rho), np.zeros((8, W)), (0, 0), (8, W)) == 1
    # dense SAS's floor: +10 log10 n for the n views inside a ring (inner 0.5) of radius 2 around view (+2, -2)
    lf = two_plane_lightfield(9, 16, 1)
    lf.meta["noise_psnr_views"] = 30.0
    ring = Setting.of_grid((9, 9), 0.0, lens=Lens({"aperture_shape": "ring", "inner": 0.5}, offset=(2, -2)),
                           aperture=2.0)
    assert reference_floor("dense_sas", lf, ring) == pytest.approx(30 + 10 * math.log10(12))
    assert reference_floor("dense_sas", lf, Setting.of_grid((9, 9), 0.0)) == pytest.approx(30 + 10 * math.log10(49))


@dataclass(frozen=True)
class _ShapedParams:
    aperture_shape: str = "disk"
    blades: int = 6
    rotation: float = 0.0
    inner: float = 0.0
    mask: str = ""


def _t_shaped(lf, request, params):
    """The mean of the views inside the request's aperture shape around its centre: exact at d_F = 0."""
    ap = Aperture(params.aperture_shape, blades=params.blades, rotation=params.rotation, inner=params.inner)
    o = request.offsets
    return lf.views[ap.contains(o[..., 0], o[..., 1], request.aperture)].mean(0)


def _t_disk(lf, request, params):
    o = request.offsets
    return lf.views[(o ** 2).sum(-1) <= request.aperture ** 2 + 1e-9].mean(0)


@pytest.fixture
def plugins():
    METHODS.load_plugins()
    register_method("t_shaped", params=_ShapedParams, needs="none", summary="test: shaped mean",
                    features=("tilt",))(_t_shaped)
    register_method("t_disk", needs="none", summary="test: disk mean")(_t_disk)
    yield
    for m in ("t_shaped", "t_disk"):
        METHODS.unregister(m)


def _thin_lens(lf, lens: Lens, rho: float):
    o = lf.view_offsets() - np.asarray(lens.offset)
    return lf.views[Aperture.of_lens(lens).contains(o[..., 0], o[..., 1], rho)].mean(0)


def test_saved_light_field_end_to_end(tmp_path, plugins):
    lf = two_plane_lightfield(5, 40, 1, seed=5)
    hexagon, view, tilt = Lens({"aperture_shape": "polygon", "blades": 6}), Lens(offset=(1, -1)), Lens(tilt=(0.01, 0))
    for lens, rho in ((hexagon, 2.0), (view, 1.0), (tilt, 2.0)):
        lf.add_reference(0.0, rho, _thin_lens(lf, lens, rho), lens=lens, renderer="test")
    folder = lf.save(tmp_path / "lf")
    scene = [{"lightfield": str(folder), "name": "twoplane"}]
    doc = {"name": "ext", "methods": ["t_shaped", "t_disk", "fdl"], "references": ["thin_lens"], "repeats": 1,
           "warmup": 0, "groups": [
               {"preset": "hexagon", "alpha_s": [1, 2], "aperture": {"aperture_shape": "polygon", "blades": 6},
                "scenes": scene, "skip_methods": ["fdl"]},
               {"preset": "view", "alpha_s": [1], "viewpoint": [1, -1], "aperture_radius": 1.0, "scenes": scene,
                "skip_methods": ["fdl"]},
               {"preset": "tilted", "alpha_s": [1], "tilt": [0.01, 0.0], "scenes": scene}]}
    df = run_suite(parse_suite(doc), out=tmp_path / "out", progress=False)
    assert set(read_results(tmp_path / "out" / "results.csv")["lens"]) == {
        "polygon 6", "view (+1, -1)", "tilt (0.01, 0)"}
    row = {(r.preset, r.method, r.alpha_s): r for r in df.itertuples()}
    assert row["hexagon", "t_shaped", 1].psnr > 80 and row["hexagon", "t_shaped", 2].status == "ok"
    assert row["hexagon", "t_disk", 1].status == "skipped"
    assert "method 't_disk' takes no aperture parameter aperture_shape" in row["hexagon", "t_disk", 1].error
    # the viewpoint's mean of 5 views is not the centre's: scored against the viewpoint's reference
    assert np.abs(_thin_lens(lf, view, 1.0) - _thin_lens(lf, Lens(), 1.0)).max() > 0.05
    assert row["view", "t_shaped", 1].psnr > 80 and row["view", "t_disk", 1].psnr > 80
    assert row["view", "t_shaped", 1].aperture_full == 1.0
    fdl = row["tilted", "fdl", 1]
    assert fdl.status == "skipped" and "method 'fdl' cannot refocus on a tilted focal plane" in fdl.error
    assert row["tilted", "t_shaped", 1].status == "ok"
    disk = _thin_lens(lf, Lens(), 2.0)
    assert np.abs(disk - _thin_lens(lf, hexagon, 2.0)).max() > 0.02  # the hexagon's reference is not the disk's


@pytest.mark.render
def test_rendered_extension_groups_end_to_end(tmp_path):
    """5x5 views of 48 px: a hexagon and a viewpoint group scored against references made with their lens."""
    pytest.importorskip("mitsuba")
    doc = {"name": "ext", "methods": ["sas", "fdl"], "references": ["dense_sas", "thin_lens"], "repeats": 1,
           "warmup": 0, "disparity": ["gt"], "groups": [
               {"preset": "hexagon", "render_preset": "hci", "views": 5, "size": 48, "alpha_s": [2],
                "aperture": {"aperture_shape": "polygon", "blades": 6}, "scenes": ["planes"], "skip_methods": ["fdl"]},
               {"preset": "view", "render_preset": "hci", "views": 5, "size": 48, "alpha_s": [1],
                "viewpoint": [1, -1], "aperture_radius": 1.0, "scenes": ["planes"], "skip_methods": ["fdl"]},
               {"preset": "tilted", "render_preset": "hci", "views": 5, "size": 48, "alpha_s": [2],
                "tilt": [0.005, 0.0], "scenes": ["planes"]}]}
    df = run_suite(parse_suite(doc), out=tmp_path / "out", progress=False, cache_dir=tmp_path / "cache")
    sas = df[df["method"] == "sas"].set_index(["preset", "reference"])
    assert (sas["status"] == "ok").all(), sas[["status", "error"]]
    assert sas.loc[("hexagon", "thin_lens"), "lens"] == "polygon 6"
    assert sas.loc[("view", "dense_sas"), "lens"] == "view (+1, -1)"
    assert sas.loc[("view", "dense_sas"), "psnr"] > 60  # alpha_s 1: the same views dense SAS sums
    assert (sas.xs("thin_lens", level="reference")["psnr"] > 20).all()
    fdl = df[(df["method"] == "fdl") & (df["preset"] == "tilted")]
    assert (fdl["status"] == "skipped").all() and fdl["error"].str.contains("tilted focal plane").all()
    assert rules.grid_aperture(5) == sas.loc[("hexagon", "thin_lens"), "aperture_full"]
