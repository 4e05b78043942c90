"""Scenes: built-in list and sidecars, ground-truth ranges, bounding-box defaults, hashing, bad files."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from lfbench.render.scene import (
    LightFieldParams,
    builtin_scenes,
    default_params,
    resolve_scene,
    scene_from_file,
)

REQUIRED = {"planes", "fence", "spheres", "slanted", "wide"}


def write_scene(path: Path, planes, *, background=None, integrator=True):
    """Write a scene of emissive rectangles [(z, half_size, texture[, x, y])] as XML via ElementTree.

    ``integrator=False`` writes no ``<integrator>`` (a user's minimal file).
    """
    root = ET.Element("scene", version="3.0.0")
    ET.SubElement(root, "default", name="texdir", value=".")
    if integrator:
        integ = ET.SubElement(root, "integrator", type="path")
        ET.SubElement(integ, "integer", name="max_depth", value="1")
    for z, half, tex, *xy in list(planes) + ([background] if background else []):
        x, y = xy if xy else (0.0, 0.0)
        sh = ET.SubElement(root, "shape", type="rectangle")
        tr = ET.SubElement(sh, "transform", name="to_world")
        ET.SubElement(tr, "scale", x=str(half), y=str(half))
        ET.SubElement(tr, "rotate", y="1", angle="180")  # emit towards the cameras (-z)
        ET.SubElement(tr, "translate", x=str(x), y=str(y), z=str(z))
        em = ET.SubElement(sh, "emitter", type="area")
        tx = ET.SubElement(em, "texture", type="bitmap", name="radiance")
        ET.SubElement(tx, "string", name="filename", value=f"$texdir/{tex}.png")
    ET.ElementTree(root).write(path)
    return path


def write_sidecar(path: Path, **kw):
    lines = ["[lightfield]"]
    for k, v in kw.items():
        lines.append(f"{k} = {v!r}" if not isinstance(v, str) else f'{k} = "{v}"')
    path.write_text("\n".join(lines).replace("(", "[").replace(")", "]") + "\n")
    return path


def test_builtin_scenes_have_purpose_and_params():
    scenes = builtin_scenes()
    assert REQUIRED <= set(scenes), f"missing built-in scenes: {REQUIRED - set(scenes)}"
    readme = (Path(scenes["planes"].path).parent / "README.md").read_text()
    for name, s in scenes.items():
        assert s.params is not None and s.params.source == "sidecar", name
        assert len(s.purpose) > 30, f"{name} needs a stated purpose"
        assert f"`{name}`" in readme, f"scenes/README.md does not describe {name}"
        assert s.path.is_file() and s.textures, name


def _gt_centre_range(scene, size):
    """Disparity range of the centre view from pixel-centre rays (no rendering)."""
    from lfbench.render.mitsuba import mitsuba
    from lfbench.render.renderer import GridRenderer

    mi = mitsuba()
    p = scene.params
    gr = GridRenderer(mi, scene.load(_texdir()), p, size, p.focus_distance, p.views, scene.name)
    gr.set_view(*gr.c)
    z, hit = gr.ground_truth()
    d = gr.geometry().depth_to_disparity(z)
    return float(d.min()), float(d.max()), hit


def _texdir():
    import tempfile

    d = Path(tempfile.gettempdir()) / "lfbench-test-textures"
    return d


@pytest.mark.render
@pytest.mark.parametrize("name", sorted(REQUIRED))
def test_sidecar_disparity_range_matches_ground_truth(name):
    # Disparity scales with the image size (f_px ~ size): check at 128 px, a quarter of 512.
    scene = builtin_scenes()[name]
    lo, hi, hit = _gt_centre_range(scene, 128)
    scale = 128 / scene.params.size
    e_lo, e_hi = (v * scale for v in scene.params.disparity_range)
    tol = 0.02 * (e_hi - e_lo)
    assert hit.all(), f"{name}: every scene needs a background (no misses)"
    assert abs(lo - e_lo) <= tol and abs(hi - e_hi) <= tol, (name, (lo, hi), (e_lo, e_hi))


def test_wide_scene_has_50px_between_neighbouring_views():
    p = builtin_scenes()["wide"].params
    lo, hi = p.disparity_range
    assert hi - lo >= 50.0
    # and it follows from the geometry: b f (1/Z_near - 1/Z_far) with Z in [1.5, 6]
    assert p.baseline * p.focal_px() * (1 / 1.5 - 1 / 6) == pytest.approx(hi - lo, rel=1e-3)


def test_default_params_dense_sampling_condition():
    p = default_params([-1, -1, 4], [1, 1, 10], size=256)
    f = p.focal_px()
    z_near = 4 - p.origin[2]
    z_far = 10 - p.origin[2]
    # Chai et al.: neighbouring views differ by <= 1 px over the depth range (equality here).
    assert p.baseline * f * (1 / z_near - 1 / z_far) == pytest.approx(1.0, rel=1e-9)
    assert p.origin[2] + p.focus_distance == pytest.approx(7.0)  # focal plane through the middle
    # the frustum covers the box's near face
    assert math.tan(math.radians(p.fov / 2)) * z_near == pytest.approx(1.0)
    assert p.disparity_range[1] - p.disparity_range[0] == pytest.approx(1.0)
    with pytest.raises(ValueError, match="bounding box"):
        default_params([0, 0, 0], [-1, -1, -1])


def test_hash_changes_with_xml_and_sidecar(tmp_path):
    xml = write_scene(tmp_path / "s.xml", [(2.0, 1.0, "noise")])
    s1 = scene_from_file(xml)
    assert s1.params is None and s1.textures == ("noise",)
    h1 = s1.content_hash()
    assert scene_from_file(xml).content_hash() == h1  # deterministic (textures included)
    write_scene(xml, [(2.5, 1.0, "noise")])
    h2 = scene_from_file(xml).content_hash()
    assert h2 != h1
    write_sidecar(tmp_path / "s.toml", purpose="t", views=3, size=32, baseline=0.01, focus_distance=2.0)
    s3 = scene_from_file(xml)
    assert s3.params.views == 3 and s3.content_hash() != h2
    write_scene(xml, [(2.5, 1.0, "checker")])
    assert scene_from_file(xml).content_hash() != s3.content_hash()


def test_resolve_scene_errors(tmp_path):
    with pytest.raises(ValueError, match="did you mean 'planes'"):
        resolve_scene("plane")
    with pytest.raises(FileNotFoundError, match="does not exist"):
        resolve_scene(str(tmp_path / "nope.xml"))
    bad = tmp_path / "bad.xml"
    bad.write_text("<scene version='3.0.0'><shape type='sphere'></scene>")
    with pytest.raises(ValueError, match="not well-formed XML"):
        resolve_scene(bad)
    notscene = tmp_path / "n.xml"
    notscene.write_text("<foo/>")
    with pytest.raises(ValueError, match="root element"):
        resolve_scene(notscene)
    tex = write_scene(tmp_path / "t.xml", [(2.0, 1.0, "nosuchtexture")])
    with pytest.raises(ValueError, match="unknown texture"):
        resolve_scene(tex)
    with pytest.raises(TypeError):
        resolve_scene(3)


def test_folder_as_scene_is_not_a_file(tmp_path, monkeypatch):
    with pytest.raises(ValueError, match="is not a file"):
        resolve_scene(str(tmp_path))
    # a local folder named without a slash is also a path, not an unknown built-in
    (tmp_path / "myscene").mkdir()
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ValueError, match="'myscene' is not a file"):
        resolve_scene("myscene")
    with pytest.raises(ValueError, match="unknown scene"):
        resolve_scene("nosuch")  # neither built-in nor on disk


def test_sidecar_validation(tmp_path):
    p = write_sidecar(tmp_path / "a.toml", views=1)
    with pytest.raises(ValueError, match="views must be >= 2"):
        LightFieldParams.from_toml(p)
    p = write_sidecar(tmp_path / "b.toml", baseline=-1.0)
    with pytest.raises(ValueError, match="baseline"):
        LightFieldParams.from_toml(p)
    p = write_sidecar(tmp_path / "c.toml", colour="red")
    with pytest.raises(ValueError, match="unknown keys"):
        LightFieldParams.from_toml(p)
    (tmp_path / "d.toml").write_text("[lightfield\n")
    with pytest.raises(ValueError, match="not valid TOML"):
        LightFieldParams.from_toml(tmp_path / "d.toml")
    assert np.isclose(LightFieldParams(size=512, fov=90.0).focal_px(), 256.0)


def test_hash_covers_files_the_xml_names(tmp_path):
    """A user's own bitmap or mesh is part of the scene hash (edit it -> new cache entry)."""
    import imageio.v3 as iio

    img = np.zeros((8, 8, 3), np.uint8)
    iio.imwrite(tmp_path / "mine.png", img)
    root = ET.Element("scene", version="3.0.0")
    sh = ET.SubElement(root, "shape", type="rectangle")
    em = ET.SubElement(sh, "emitter", type="area")
    tx = ET.SubElement(em, "texture", type="bitmap", name="radiance")
    ET.SubElement(tx, "string", name="filename", value="mine.png")
    ET.ElementTree(root).write(tmp_path / "u.xml")
    s = scene_from_file(tmp_path / "u.xml")
    assert s.files == ((tmp_path / "mine.png").resolve(),)
    h = s.content_hash()
    import shutil

    moved = tmp_path / "elsewhere" / "deeper"  # the same files in another folder: the same scene, the same key
    shutil.copytree(tmp_path, moved, ignore=shutil.ignore_patterns("elsewhere"))
    assert scene_from_file(moved / "u.xml").content_hash() == h
    iio.imwrite(tmp_path / "mine.png", img + 1)
    assert scene_from_file(tmp_path / "u.xml").content_hash() != h
