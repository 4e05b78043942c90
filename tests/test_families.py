"""Seeded scene families (lfbench/render/families.py): deterministic builds, distinct seeds, valid scenes, predicted
disparity ranges that a render confirms, and the command line."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from lfbench.render import families as fam
from lfbench.render.scene import LightFieldParams, resolve_scene, scene_from_file

FAMILIES = sorted(fam.families())


def test_every_kind_has_an_hci_like_and_a_stanford_like_family():
    got = fam.families()
    assert {f.kind for f in got.values()} == set(fam.KINDS)
    ordinary = {n: f for n, f in got.items() if not f.category}  # the hard-case families are HCI-like only
    for kind in set(fam.KINDS) - set(fam.LIT_KINDS) - {"wires"}:
        grids = {(f.views, f.size) for f in ordinary.values() if f.kind == kind}
        assert grids == {(9, 512), (17, 512)}, kind
    narrow = [f.disparity_width[1] for f in ordinary.values() if f.views == 17]
    wide = [f.disparity_width[0] for f in ordinary.values() if f.views == 9]
    assert max(narrow) <= min(wide)  # the Stanford-like sets' baselines are the narrower


@pytest.mark.parametrize("name", FAMILIES)
def test_one_seed_builds_the_same_bytes_and_two_seeds_differ(name, tmp_path):
    a = fam.build(f"{name}:7", tmp_path / "a")
    b = fam.build(f"{name}:7", tmp_path / "b")
    c = fam.build(f"{name}:8", tmp_path / "c")
    for suffix in (".xml", ".toml"):
        assert a.with_suffix(suffix).read_bytes() == b.with_suffix(suffix).read_bytes()
    assert a.read_bytes() != c.read_bytes()
    fam.build(f"{name}:7", tmp_path / "a")  # the same files again: left alone, no error


@pytest.mark.parametrize("name", FAMILIES)
def test_seeds_give_valid_scenes_on_the_familys_grid_and_disparity_width(name, tmp_path):
    family = fam.families()[name]
    for seed in range(6):
        path = fam.build(f"{name}:{seed}", tmp_path)
        scene = scene_from_file(path)  # well-formed XML, known textures, a valid sidecar
        p = scene.params
        assert isinstance(p, LightFieldParams) and (p.views, p.size) == (family.views, family.size)
        lo, hi = p.disparity_range
        assert family.disparity_width[0] - 1e-3 <= hi - lo <= family.disparity_width[1] + 1e-3
        assert lo < 0 < hi and abs(lo + hi) < 1e-3  # the focal plane in the middle, in inverse depth
        g = fam.generate(family, seed)
        assert len(g.layers) - 1 >= family.count[0] and g.layers[-1].near >= family.background[0]


@pytest.mark.render
@pytest.mark.parametrize("name", ["layers:2", "clutter:2", "thin:2", "slanted:2", "narrow_mixed:2"])
def test_a_render_shows_the_predicted_disparity_range(name, tmp_path):
    """The sidecar predicts the range from the nearest and farthest surface drawn, in px per view at ANY render
    size (``fixed_disparity``: the baseline scales inversely with the size); the rendered ground truth at 48 px
    (and at 32 px for one of them; 3x3 grids) lies inside it and spans most of it, where a scene without the flag would give
    2/3 of the 48-px disparities at 32 px."""
    pytest.importorskip("mitsuba")
    from lfbench.render.grid import RenderOptions, render_lightfield

    scene = resolve_scene(name)
    assert scene.params.fixed_disparity
    lo, hi = scene.params.disparity_range
    for size in (48, 32) if name == "layers:2" else (48,):
        lf = render_lightfield(scene, views=3, size=size, options=RenderOptions(cache_dir=tmp_path, progress=False))
        D = lf.disparity[1, 1] if lf.disparity.ndim == 4 else lf.disparity
        assert lo - 0.02 <= float(D.min()) and float(D.max()) <= hi + 0.02, size
        assert float(D.max() - D.min()) >= 0.5 * (hi - lo), size


def test_family_names_resolve_anywhere_a_scene_name_does(tmp_path, monkeypatch):
    monkeypatch.setenv("LFBENCH_CACHE", str(tmp_path))
    scene = resolve_scene("layers:11")
    assert scene.name == "layers:11" and scene.path.is_file() and str(tmp_path) in str(scene.path)
    assert resolve_scene("layers:11").content_hash() == scene.content_hash()
    assert resolve_scene("layers:12").content_hash() != scene.content_hash()


def test_bad_family_names_are_one_line_errors(tmp_path):
    with pytest.raises(ValueError, match="unknown scene family 'layer'.*did you mean 'layers'"):
        resolve_scene("layer:3")
    with pytest.raises(ValueError, match="FAMILY:SEED"):
        fam.build("layers", tmp_path)
    with pytest.raises(ValueError, match="seed must be"):
        fam.generate(fam.families()["layers"], -1)


def test_build_never_overwrites_another_file(tmp_path):
    (tmp_path / "layers_3.xml").write_text("<scene version='3.0.0'/>")
    with pytest.raises(ValueError, match="not overwritten"):
        fam.build("layers:3", tmp_path)
    assert (tmp_path / "layers_3.xml").read_text() == "<scene version='3.0.0'/>"


def test_a_suite_names_a_family_scene(tmp_path):
    from lfbench.evaluate.suite import load_suite

    text = ('name = "t"\nmethods = ["sas"]\nreferences = ["dense_sas"]\n[[groups]]\npreset = "hci"\nsize = 32\n'
            'views = 3\nalpha_s = [1]\nscenes = ["layers:4", "planes"]\n')
    (tmp_path / "t.toml").write_text(text)
    suite = load_suite(tmp_path / "t.toml")
    kinds = [(s.name, s.kind) for s in suite.groups[0].scenes]
    assert kinds == [("layers:4", "family"), ("planes", "builtin")]
    (tmp_path / "u.toml").write_text(text.replace("layers:4", "lyers:4"))
    with pytest.raises(ValueError, match="unknown scene family 'lyers'"):
        load_suite(tmp_path / "u.toml")


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "lfbench", *args], capture_output=True, text=True, timeout=120)


def test_command_line_lists_shows_and_builds(tmp_path):
    out = _cli("scenes", "list")
    assert out.returncode == 0 and "planes" in out.stdout and "narrow_thin:SEED" in out.stdout
    shown = _cli("scenes", "show", "thin:5")
    assert shown.returncode == 0 and "disparity  [" in shown.stdout and "bar" in shown.stdout, shown.stderr
    built = _cli("scenes", "build", "thin:5", "--out", str(tmp_path))
    assert built.returncode == 0 and (tmp_path / "thin_5.xml").is_file() and (tmp_path / "thin_5.toml").is_file()
    again = _cli("scenes", "build", "thin:6", "--out", str(tmp_path / "thin_5.xml"))
    assert again.returncode != 0 and len(again.stderr.strip().splitlines()) == 1 and "not a folder" in again.stderr
    assert np.isfinite(len(out.stdout))
