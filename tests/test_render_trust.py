"""The renderer against hostile input: every argument refused before anything renders,
order-independent reference seeds, and cache entries that cannot be used rendered again.

Light fields are tiny (3x3 views of 16 px of the built-in `planes`, whose disparity at
that size is -0.046 .. 0.037 px/view, -0.073 at infinity).
"""

from __future__ import annotations

import json
import math
import warnings
from dataclasses import fields
from pathlib import Path

import numpy as np
import pytest

import lfbench
import lfbench.render.grid as R
from lfbench.cli import main
from lfbench.render.grid import CacheEntryWarning, RenderArgumentError, RenderOptions, RenderQuality, render_lightfield

TINY = dict(views=3, size=16)
FAST = RenderQuality(view_target_db=30.0, reference_target_db=30.0)


def opts(cache, quality: RenderQuality = RenderQuality()) -> RenderOptions:
    """Render options of these tests: the cache folder `cache`, no progress bar."""
    return RenderOptions(cache_dir=cache, progress=False, quality=quality)


def _no_rendering(monkeypatch):
    """Make any scene loading or rendering fail the test."""

    def boom(*args, **kwargs):
        raise AssertionError("rendered before every argument was checked")

    monkeypatch.setattr(R, "GridRenderer", boom)
    monkeypatch.setattr(R, "render_grid", boom)


@pytest.fixture
def one_thread():
    """Dr.Jit on one thread: multi-threaded sums run in a varying order (last-ulp differences)."""
    from lfbench.render.mitsuba import mitsuba

    mitsuba()
    import drjit as dr

    n = dr.thread_count()
    dr.set_thread_count(1)
    yield
    dr.set_thread_count(n)


# ------------------------------------------------------------ refused up front
@pytest.mark.parametrize(
    "argv, needle",
    [
        (["--ref", "-1000,1"], "--ref -1000,1 (d_F=-1000, rho_A=1): focus d_F=-1000 px/view shifts the outermost view"),
        (["--views", "3", "--ref", "0,5"], "--ref 0,5 (d_F=0, rho_A=5): rho_A=5 view steps is larger than the 3x3 grid"),
        (["--views", "3", "--size", "16", "--ref", "17,1"], "--ref 17,1 (d_F=17, rho_A=1): focus d_F=17 px/view shifts"),
        (["--ref", "0,1", "--ref", "0,1.0"], "--ref 0,1.0 (d_F=0, rho_A=1) repeats --ref 0,1"),
        (["--ref", "inf,1"], "--ref inf,1 (d_F, rho_A) needs finite d_F"),
        (["--views", "66"], "--views must be <= 65"),
        (["--size", "100000"], "--size must be <= 8192"),
        (["--focus", "1e-300"], "--focus: focus=1e-300 places the focal plane"),
        (["--views", "65", "--size", "8192"], "--views 65 and --size 8192 need about"),
        (["--camera-blur", "-1"], "--camera-blur must be a Gaussian sigma"),
    ],
    ids=["shift", "reach", "shift-small", "duplicate", "infinite", "views-cap", "size-cap", "focal-plane", "memory",
         "blur"],
)
def test_cli_refuses_before_rendering(capsys, tmp_path, monkeypatch, argv, needle):
    _no_rendering(monkeypatch)
    code = main(["render", "planes", *argv, "--cache", str(tmp_path), "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and err[0].startswith("lfbench render: error:"), err
    assert needle in err[0], err[0]
    assert not (tmp_path / "lightfields").exists()


@pytest.mark.parametrize(
    "kw, argument",
    [
        (dict(references=[(0.0, 1.0), (-1000.0, 1.0)]), "references[1]"),  # |o| |d_F| = 1000 px > 16 px
        (dict(references=[(0.0, 1.6)]), "references[0]"),  # the 3x3 grid reaches 1.5 view steps
        (dict(references=[(0.0, 1.0), (1e-9, 1.0)]), "references[1]"),  # the same reference twice
        (dict(references=[(True, 1.0)]), "references[0]"),
        (dict(references=[("0", 1.0)]), "references[0]"),
        (dict(references=[(0.0, math.inf)]), "references[0]"),
        (dict(references="0,1"), "references"),
        (dict(views=10**9), "views"),
        (dict(size=10**9), "size"),
        (dict(views=65, size=8192), "views"),  # beyond the memory (check_fits)
        (dict(focus=1e-300), "focus"),  # content at infinity moving 1e301 px per view step
        (dict(view_spp_cap=2**40), "view_spp_cap"),
        (dict(reference_spp_cap=0), "reference_spp_cap"),
        (dict(view_target_db=1e6), "view_target_db"),
        (dict(reference_target_db=math.inf), "reference_target_db"),
        (dict(seed=-1), "seed"),
        (dict(seed=2**40), "seed"),
        (dict(seed=1.5), "seed"),
        (dict(cache_dir=5), "cache_dir"),
        (dict(progress="yes"), "progress"),
        (dict(preset=["hci"]), "preset"),
    ],
)
def test_library_refuses_before_rendering(tmp_path, monkeypatch, kw, argument):
    _no_rendering(monkeypatch)
    quality = {k: v for k, v in kw.items() if k in {f.name for f in fields(RenderQuality)}}
    options = {k: v for k, v in kw.items() if k in {f.name for f in fields(RenderOptions)}}
    args = {**TINY, **{k: v for k, v in kw.items() if k not in quality and k not in options}}
    with pytest.raises(RenderArgumentError) as e:
        render_lightfield("planes", **args, options=RenderOptions(**{"cache_dir": tmp_path, "progress": False, **options},
                                                                  quality=RenderQuality(**quality)))
    assert e.value.argument == argument and str(e.value).startswith(argument), str(e.value)
    assert "\n" not in str(e.value)


def test_quality_must_be_render_quality(tmp_path, monkeypatch):
    _no_rendering(monkeypatch)
    with pytest.raises(TypeError, match="quality must be a RenderQuality"):
        render_lightfield("planes", **TINY, options=RenderOptions(cache_dir=tmp_path, quality={"seed": 1}))
    assert RenderQuality(seed=np.int64(7)).seed == 7


@pytest.mark.render
def test_blur_and_infinity_refused_after_ray_casting_only(tmp_path, monkeypatch):
    """The circle of confusion and the focus at infinity need the scene's geometry: the centre
    view's pixel-centre rays are cast, nothing is rendered (on a fresh and on a cached light field)."""

    def no_render(self, *args, **kwargs):
        raise AssertionError("rendered a reference that can never be used")

    monkeypatch.setattr(R.GridRenderer, "render", no_render)
    # d_F = 15 passes the shift bound (15 px <= 16 px) but blurs by 1.5 * 15.07 px > 16 px
    with pytest.raises(RenderArgumentError, match=r"references\[1\] .* circle of confusion of 22.6 px"):
        render_lightfield("planes", **TINY, references=[(0.0, 1.0), (15.0, 1.5)], options=opts(tmp_path))
    with pytest.raises(RenderArgumentError, match=r"references\[0\] .* at or beyond infinity"):
        render_lightfield("planes", **TINY, references=[(-1.0, 1.0)], options=opts(tmp_path))
    monkeypatch.undo()
    lf = render_lightfield("planes", **TINY, options=opts(tmp_path, FAST))
    _no_rendering(monkeypatch)  # the cached light field's disparity decides; no scene is loaded
    with pytest.raises(RenderArgumentError, match=r"references\[0\] .* circle of confusion"):
        render_lightfield("planes", **TINY, references=[(15.0, 1.5)], options=opts(tmp_path, FAST))
    assert lf.meta["cache_hit"] is False


@pytest.mark.render
def test_cli_names_the_reference_refused_after_ray_casting(capsys, tmp_path):
    code = main(["render", "planes", "--views", "3", "--size", "16", "--ref", "0,1", "--ref", "15,1.5",
                 "--cache", str(tmp_path), "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "--ref 15,1.5 (d_F=15, rho_A=1.5): the centre view's disparity" in err[0], err


# --------------------------------------------------------------- reference seeds
@pytest.mark.render
def test_reference_is_the_same_image_in_any_order(tmp_path, one_thread):
    """A then B, B then A, and A now with B in a later call (from the cache): identical images."""
    a, b = (0.0, 1.0), (0.03, 1.0)
    ab = render_lightfield("planes", **TINY, references=[a, b], options=opts(tmp_path / "ab", FAST))
    ba = render_lightfield("planes", **TINY, references=[b, a], options=opts(tmp_path / "ba", FAST))
    render_lightfield("planes", **TINY, references=[b], options=opts(tmp_path / "b_then_a", FAST))
    later = render_lightfield("planes", **TINY, references=[a, b], options=opts(tmp_path / "b_then_a", FAST))
    assert later.meta["cache_hit"] is False  # a was missing
    for ref in (a, b):
        img = ab.reference(*ref).image
        np.testing.assert_array_equal(ba.reference(*ref).image, img)
        np.testing.assert_array_equal(later.reference(*ref).image, img)
        seeds = {lf.reference(*ref).meta["seed"] for lf in (ab, ba, later)}
        assert seeds == {R.reference_seed(ab.meta["scene_hash"], *ref, 0)}
    assert ab.reference(*a).meta["seed"] != ab.reference(*b).meta["seed"]
    assert ab.reference(*a).meta["seed_rule"] == R.REFERENCE_SEED_RULE
    assert R.reference_seed("x", -0.0, 1.0, 0) == R.reference_seed("x", 0.0, 1.0, 0) != R.reference_seed("x", 0.0, 1.0, 1)


@pytest.mark.render
def test_references_of_the_old_seed_rule_are_rendered_again_not_mixed(tmp_path, one_thread, monkeypatch):
    a, b = (0.0, 1.0), (0.03, 1.0)
    fresh = render_lightfield("planes", **TINY, references=[a], options=opts(tmp_path / "fresh", FAST))
    old = render_lightfield("planes", **TINY, references=[a, b], options=opts(tmp_path / "old", FAST))
    folder = old.meta["cache_folder"]
    doc_path = f"{folder}/lightfield.json"
    doc = json.loads(open(doc_path).read())
    for r in doc["references"]:  # what the count-based rule wrote: no seed_rule
        del r["meta"]["seed_rule"], r["meta"]["seed"]
    open(doc_path, "w").write(json.dumps(doc))

    def boom(*args, **kwargs):
        raise AssertionError("the views are cached: only the reference renders again")

    monkeypatch.setattr(R, "render_grid", boom)
    lf = render_lightfield("planes", **TINY, references=[a], options=opts(tmp_path / "old", FAST))
    assert [(r.focus, r.aperture) for r in lf.references] == [a]  # b (old rule, not asked for) is dropped
    assert lf.reference(*a).meta["seed_rule"] == R.REFERENCE_SEED_RULE
    np.testing.assert_array_equal(lf.reference(*a).image, fresh.reference(*a).image)
    np.testing.assert_array_equal(lf.views, old.views)
    assert [(r.focus, r.aperture) for r in lfbench.load(folder).references] == [a]


# --------------------------------------------------------------------- the cache
def _corrupt_views(folder):
    p = folder / "views.npy"
    p.write_bytes(p.read_bytes()[:200])


def _corrupt_json(folder):
    (folder / "lightfield.json").write_text('{"format": "lfbench.lightfield", "shape": [3, 3')


def _corrupt_reference(folder):
    p = folder / "reference_000.npy"
    p.write_bytes(p.read_bytes()[:-7])


def _other_key(folder):
    doc = json.loads((folder / "lightfield.json").read_text())
    doc["meta"]["cache_key"] = "0" * 64  # e.g. an entry copied from another grid
    (folder / "lightfield.json").write_text(json.dumps(doc))


@pytest.mark.render
@pytest.mark.parametrize("corrupt", [_corrupt_views, _corrupt_json, _corrupt_reference, _other_key])
def test_unusable_cache_entry_is_rendered_again(tmp_path, one_thread, corrupt):
    kw = dict(**TINY, references=[(0.0, 1.0)], options=opts(tmp_path, FAST))
    good = render_lightfield("planes", **kw)
    folder = Path(good.meta["cache_folder"])
    corrupt(folder)
    with pytest.warns(CacheEntryWarning, match=str(folder)):
        again = render_lightfield("planes", **kw)
    assert again.meta["cache_hit"] is False
    np.testing.assert_array_equal(again.views, good.views)
    np.testing.assert_array_equal(again.reference(0.0, 1.0).image, good.reference(0.0, 1.0).image)
    with warnings.catch_warnings():
        warnings.simplefilter("error", CacheEntryWarning)
        hit = render_lightfield("planes", **kw)  # replaced in place: a clean entry, loaded
    assert hit.meta["cache_hit"] is True
    assert sorted(p.name for p in folder.parent.iterdir()) == [folder.name]  # no .partial / .old left


@pytest.mark.render
def test_cache_folder_that_is_no_light_field_is_refused_before_rendering(tmp_path, monkeypatch):
    """atomic_dir never replaces a folder without lightfield.json: say so before rendering, not after."""
    key = R.cache_key("planes", views=3, size=16)
    folder = tmp_path / "lightfields" / f"planes-{key[:16]}"
    folder.mkdir(parents=True)
    (folder / "views.npy").write_bytes(b"left behind")
    _no_rendering(monkeypatch)
    with pytest.raises(FileExistsError, match="not a light field folder"):
        render_lightfield("planes", **TINY, options=opts(tmp_path))
    assert (folder / "views.npy").read_bytes() == b"left behind"
