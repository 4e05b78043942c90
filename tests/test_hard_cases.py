"""Hard cases: what a scene states it needs rendered (lfbench/render/transport.py), the hard-case families
(glossy, transparent, wires, textureless, wide), sensor noise on the views (lfbench/evaluate/sensor.py),
and the hard suite that holds five scenes or more per category."""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET
from dataclasses import replace

import numpy as np
import pytest

from lfbench.core.lightfield import LightField
from lfbench.evaluate.sensor import SensorNoise, noisy, parse_sensor_noise
from lfbench.evaluate.suite import SuiteError, load_suite, parse_suite
from lfbench.render import families as fam
from lfbench.render.scene import LightFieldParams, builtin_scenes, resolve_scene, scene_from_file
from lfbench.render.transport import CATEGORIES, TRANSPORTS

HARD_FAMILIES = [n for n, f in fam.families().items() if f.category]


# ------------------------------------------------------------------ what a scene states
def test_a_sidecar_without_transport_or_category_keeps_its_cache_identity():
    """Scenes written before the fields existed hash as they did: to_dict leaves the empty fields out."""
    p = LightFieldParams()
    assert "transport" not in p.to_dict() and "category" not in p.to_dict()
    q = replace(p, transport="glossy", category="glossy")
    assert q.to_dict()["transport"] == "glossy" and q.to_dict()["category"] == "glossy"


@pytest.mark.parametrize("field, value", [("transport", "volumetric"), ("category", "shiny")])
def test_unknown_transport_or_category_is_refused_naming_the_known_ones(field, value):
    with pytest.raises(ValueError, match=f"{field} must be one of .*got '{value}'"):
        LightFieldParams(**{field: value})


def test_every_builtin_scene_states_its_transport():
    for name, scene in builtin_scenes().items():
        assert scene.params.transport == "emission", name
        assert scene.params.category in CATEGORIES, name


def test_the_transports_path_depths_grow_with_what_light_does():
    depth = {n: t.max_depth for n, t in TRANSPORTS.items()}
    assert depth["emission"] == 1 and depth["direct"] == 2
    assert depth["glossy"] >= 3  # camera -> sphere -> its back -> the emitter behind
    assert depth["transparent"] >= 3  # camera -> pane -> what lies behind it
    assert all(t.integrator() == {"type": "path", "max_depth": t.max_depth} for t in TRANSPORTS.values())


# ------------------------------------------------------------------ the hard-case families
def test_the_hard_families_cover_the_scene_categories_the_suite_needs():
    cats = {fam.families()[n].category for n in HARD_FAMILIES}
    assert {"glossy", "transparent", "subpixel", "textureless", "wide"} <= cats


@pytest.mark.parametrize("name", HARD_FAMILIES)
def test_hard_family_scenes_state_transport_category_and_the_integrator_depth(name, tmp_path):
    family = fam.families()[name]
    for seed in range(1, 4):
        path = fam.build(f"{name}:{seed}", tmp_path)
        scene = resolve_scene(str(path))
        assert scene.params.category == family.category
        assert scene.params.transport == family.transport
        root = ET.parse(path).getroot()
        depth = int(root.find("integrator/integer[@name='max_depth']").get("value"))
        assert depth == (TRANSPORTS[family.transport].max_depth if family.transport else 1)
        lit = family.kind in fam.LIT_KINDS
        assert (root.find("emitter[@type='envmap']") is not None) == lit
        for shape in root.iter("shape"):  # in a lit scene an emitter reflects nothing
            if shape.find("emitter") is not None and lit:
                assert shape.find("bsdf/rgb[@name='reflectance']").get("value") == "0"


def test_glossy_scenes_hold_glossy_surfaces_and_some_seed_a_mirror(tmp_path):
    mirrors = 0
    for seed in range(1, 6):
        text = fam.generated(f"glossy:{seed}").xml
        assert re.search(r'type="(roughconductor|roughplastic|roughdielectric)"', text), seed
        mirrors += 'value="none"' in text
    assert mirrors >= 1  # the suite's glossy:1..5 include at least one mirror


def test_wires_are_thinner_than_a_pixel_at_the_familys_size():
    family = fam.families()["wires"]
    f_px = 0.5 * family.size / math.tan(math.radians(family.fov) / 2)
    for seed in range(1, 6):
        root = ET.fromstring(fam.generated(f"wires:{seed}").xml)
        for shape in root.iter("shape"):
            if shape.get("type") != "cylinder":
                continue
            r = float(shape.find("float[@name='radius']").get("value"))
            z = float(shape.find("point[@name='p0']").get("z"))
            assert 2 * r * f_px / z < 1.0, (seed, 2 * r * f_px / z)


def test_transparent_scenes_put_a_pane_before_everything_else_it_covers():
    for seed in range(1, 6):
        g = fam.generated(f"transparent:{seed}")
        assert 'type="thindielectric"' in g.xml
        panes = [lay for lay in g.layers if lay.kind == "pane"]
        others = [lay for lay in g.layers if lay.kind not in ("pane", "gauze")]
        assert panes and max(p.far for p in panes) <= min(o.near for o in others) + 0.5


def test_a_lit_kind_without_its_transport_is_refused(tmp_path):
    with pytest.raises(ValueError, match="kind 'glossy' draws lit surfaces: transport must be"):
        fam.Family("g", "p", "glossy", 9, 128, (2.0, 3.0), (1, 2), (1.5, 5.0), (6.0, 8.0), ("noise",)).check()


# ------------------------------------------------------------------ sensor noise
def _flat_lf(level: float, shape=(3, 3, 64, 64)) -> LightField:
    views = np.full(shape + (3,), level, np.float32)
    return LightField.from_arrays(views, disparity=np.zeros(shape[2:], np.float32))


@pytest.mark.parametrize("photons, gaussian", [(1000.0, 0.0), (0.0, 0.02), (200.0, 0.01)])
def test_sensor_noise_has_the_variance_of_its_model(photons, gaussian):
    """Poisson(N x) / N + Normal(0, s^2) on a flat image of radiance x has mean x and variance x / N + s^2."""
    x = 0.4
    noise = SensorNoise(photons, gaussian)
    out = noisy(_flat_lf(x), noise, "scene").views.astype(np.float64)
    want = (x / photons if photons else 0.0) + gaussian**2
    assert abs(out.mean() - x) < 4 * math.sqrt(want / out.size)
    assert abs(out.var() / want - 1) < 0.03
    assert abs(noise.psnr_expected(x) - 10 * math.log10(1 / want)) < 1e-9


def test_sensor_noise_is_seeded_by_the_scene_and_leaves_the_input_alone():
    lf = _flat_lf(0.3)
    lf.add_reference(0.0, 1.0, np.full((64, 64, 3), 0.3, np.float32))
    before = lf.views.copy()
    noise = SensorNoise(500.0, 0.01)
    a, b, c = noisy(lf, noise, "s1"), noisy(lf, noise, "s1"), noisy(lf, noise, "s2")
    assert np.array_equal(a.views, b.views) and not np.array_equal(a.views, c.views)
    assert np.array_equal(lf.views, before)  # the input light field is untouched
    assert np.array_equal(a.references[0].image, lf.references[0].image)  # the references stay clean
    assert np.array_equal(a.disparity, lf.disparity)
    assert a.meta["sensor_noise"]["photons"] == 500.0 and math.isfinite(a.meta["sensor_noise"]["centre_psnr_db"])


@pytest.mark.parametrize("value, match", [({}, "expected a table"), ({"shot": 1}, "expected a table"),
                                          ({"photons": -1}, "photons must be"), ({"photons": 0}, "above 0")])
def test_bad_sensor_noise_is_one_line(value, match):
    with pytest.raises(ValueError, match=match):
        parse_sensor_noise(value)


def _suite(**group) -> dict:
    return {"name": "t", "methods": ["sas"], "groups": [{"preset": "hci", "alpha_s": [2], "scenes": ["planes"], **group}]}


@pytest.mark.parametrize("group, key", [({"category": "shiny"}, "groups[0].category"),
                                        ({"sensor_noise": {"photons": "many"}}, "groups[0].sensor_noise")])
def test_a_suite_group_with_a_bad_category_or_noise_names_the_key(group, key):
    with pytest.raises(SuiteError, match=re.escape(key)):
        parse_suite(_suite(**group))


def test_a_noisy_groups_scenes_get_their_own_cache_keys():
    from lfbench.evaluate.protocol import scene_key

    s = parse_suite({"name": "t", "methods": ["sas"], "groups": [
        {"preset": "a", "render_preset": "hci", "alpha_s": [2], "scenes": ["planes"]},
        {"preset": "b", "render_preset": "hci", "alpha_s": [2], "scenes": ["planes"], "sensor_noise": {"photons": 100}}]})
    assert scene_key(s, 0, s.groups[0].scenes[0]) != scene_key(s, 1, s.groups[1].scenes[0])


# ------------------------------------------------------------------ the suite
def test_the_hard_suite_has_five_scenes_per_category_at_small_sizes():
    suite = load_suite("hard")
    per = {}
    for g in suite.groups:
        assert g.size is not None and g.size <= 256 and (g.views or 9) <= 9
        for sc in g.scenes:
            cat = g.category or resolve_scene(sc.source).params.category
            per.setdefault(cat, set()).add(sc.name)
    for cat in ("glossy", "transparent", "subpixel", "textureless", "noise", "wide", "focus_far"):
        assert len(per.get(cat, ())) >= 5, (cat, per.get(cat))


@pytest.mark.render
def test_a_glossy_scene_renders_with_its_transport_and_a_builtin_with_depth_one(tmp_path):
    pytest.importorskip("mitsuba")
    from lfbench.render.grid import RenderOptions, render_lightfield

    opts = RenderOptions(cache_dir=tmp_path, progress=False)
    lf = render_lightfield("glossy:3", views=3, size=32, options=opts)
    assert lf.meta["transport"] == "glossy" and lf.meta["max_depth"] == TRANSPORTS["glossy"].max_depth
    assert lf.meta["category"] == "glossy"
    assert np.isfinite(lf.views).all() and lf.views.max() > 0
    planes = render_lightfield("planes", views=3, size=32, options=opts)
    assert planes.meta["transport"] == "emission" and planes.meta["max_depth"] == 1


def test_renders_md_says_per_scene_what_was_rendered_and_what_it_cost(tmp_path):
    from lfbench.evaluate.runfolder import RunFolder
    from lfbench.evaluate.scene_prep import save_render_info
    from lfbench.report.renders import write_renders

    s = parse_suite(_suite(sensor_noise={"photons": 100, "gaussian": 0.02}, category="noise"))
    lf = _flat_lf(0.3)
    lf.add_reference(0.0, 1.0, np.zeros((64, 64, 3), np.float32), spp=1443, noise_psnr=50.8, seconds=31.7)
    lf.meta.update(spp_views=20, noise_psnr_views=46.3, transport="emission", max_depth=1, render_seconds=45.7)
    run = RunFolder(tmp_path / "run")
    save_render_info(run, s.groups[0], "planes", lf)
    save_render_info(run, s.groups[0], "saved", _flat_lf(0.3))  # a saved light field (no render meta): no record
    (path,) = write_renders(run, tmp_path)
    text = path.read_text()
    row = next(line for line in text.splitlines() if line.startswith("| hci | planes"))
    for cell in ("noise", "emission", "| 1 |", "3x3@64x64", "| 20 |", "46.3", "(0, 1): 1443, 50.8, 31.7", "45.7",
                 "photons=100,gaussian=0.02"):
        assert cell in row, cell
    assert "saved" not in text and "0.8 min" in text
    assert write_renders(RunFolder(tmp_path / "none"), tmp_path / "x") == []


def test_the_declared_transport_comes_from_the_sidecar_else_the_files_integrator(tmp_path):
    """What a light field's meta (and so every row) says was rendered; also what fills in a light field cached before
    the meta said it."""
    from lfbench.render.renderer import declared_transport

    glossy = resolve_scene("glossy:2")
    assert declared_transport(glossy, glossy.params) == {"transport": "glossy", "max_depth": 4, "category": "glossy"}
    layers = resolve_scene("layers:2")  # a Lambertian family: no transport stated, path depth 1 in its XML
    assert declared_transport(layers, layers.params)["transport"] == "emission"
    assert declared_transport(layers, layers.params)["max_depth"] == 1
    for depth, integrator, want in ((3, '<integrator type="path"><integer name="max_depth" value="3"/></integrator>',
                                     "scene"), (-1, "", "scene")):
        path = tmp_path / f"user{depth}.xml"
        path.write_text(f'<scene version="3.0.0">{integrator}<shape type="sphere"/></scene>')
        got = declared_transport(scene_from_file(path), None)
        assert got == {"transport": want, "max_depth": depth, "category": ""}
