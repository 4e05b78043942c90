"""The Mitsuba renderer: geometry (Eq. 2 and measured shifts), thin-lens consistency, focus
placement, noise floors, misses, caching and a user's scene without sidecar.

Everything renders tiny light fields (<= 9x9 views of <= 128 px); the module shares one cache.
"""

from __future__ import annotations

import pickle

import numpy as np
import pytest

from lfbench.ops.aperture import Aperture
import lfbench
from lfbench.core.imaging import psnr
from lfbench.render.grid import (
    PRESETS,
    NoiseTargetWarning,
    RenderArgumentError,
    RenderOptions,
    RenderQuality,
    cache_key,
    check_fits,
    check_focus,
    check_references,
    estimate_bytes,
    render_lightfield,
)
from lfbench.render.scene import resolve_scene, with_params
from lfbench.ops.shift import shift_views
from tests.test_scenes import write_scene, write_sidecar


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("lfcache")


def opts(cache, **quality) -> RenderOptions:
    """Render options of these tests: the cache folder `cache`, no progress bar, `quality` fields."""
    return RenderOptions(cache_dir=cache, progress=False, quality=RenderQuality(**quality))


def _plane(tmp_path, z, name="plane", tex="gravel"):
    xml = write_scene(tmp_path / f"{name}.xml", [(z, 0.5 * z, tex)])  # covers the 40 degree fov
    write_sidecar(tmp_path / f"{name}.toml", purpose="test plane", views=3, size=128, baseline=0.02,
                  focus_distance=3.0, fov=40.0)
    return xml


@pytest.mark.render
@pytest.mark.parametrize("z", [2.0, 5.0])
def test_measured_shift_equals_ground_truth_disparity(tmp_path, cache, z):
    """A textured fronto-parallel plane: Eq. 2 ground truth and phase-correlation shifts agree.

    gravel is used because phase correlation of smooth textures is biased by the
    non-periodic image borders (a band-limited noise texture is 0.06 px off for
    d = 0.44; gravel is within 0.015 px of d at 128 px).
    """
    from skimage.registration import phase_cross_correlation

    lf = render_lightfield(_plane(tmp_path, z), options=opts(cache))
    g = lf.geometry
    d_eq2 = g.bf / z - g.bf / g.focus_distance  # Eq. 2 solved for d
    assert lf.meta["miss_count"] == 0
    # z-depth along the optical axis, also in the corners (the ray length there is ~7% longer)
    np.testing.assert_allclose(lf.depth, z, rtol=1e-5)
    np.testing.assert_allclose(lf.disparity, d_eq2, atol=1e-5)
    assert np.sign(d_eq2) == (1 if z < g.focus_distance else -1)  # d > 0 nearer than Z_F
    ci, cj = lf.centre_index
    ref = lf.views[ci, cj].mean(-1)
    for i, j in [(ci, cj + 1), (ci + 1, cj), (ci, cj - 1), (ci - 1, cj)]:
        # skimage returns the shift that registers the moving image onto the reference:
        # view(k, l) = centre(k + (i - ci) d, l + (j - cj) d), i.e. a centre point at
        # (k0, l0) appears at (k0 - (i - ci) d, l0 - (j - cj) d) (row 0 at the top).
        shift = phase_cross_correlation(ref, lf.views[i, j].mean(-1), upsample_factor=100)[0]
        np.testing.assert_allclose(shift, [(i - ci) * d_eq2, (j - cj) * d_eq2], atol=0.05)


@pytest.mark.render
def test_misses_are_marked(tmp_path, cache):
    xml = write_scene(tmp_path / "small.xml", [(2.0, 0.3, "noise")])  # no background
    write_sidecar(tmp_path / "small.toml", purpose="misses", views=2, size=32, baseline=0.01,
                  focus_distance=2.0)
    lf = render_lightfield(xml, options=opts(cache))
    miss = ~np.isfinite(lf.depth)
    assert miss.any() and (~miss).any()
    assert lf.meta["miss_count"] == int(miss.sum())
    np.testing.assert_allclose(lf.disparity[miss], lf.geometry.disparity_at_infinity, rtol=1e-6)
    assert np.isfinite(lf.disparity).all()
    assert lf.views[miss].max() == 0.0  # nothing emits there
    # The recorded centre range covers the hit pixels only, as LightField.disparity_range() does.
    ci, cj = lf.centre_index
    d_hit = lf.disparity[ci, cj][np.isfinite(lf.depth[ci, cj])]
    assert lf.meta["disparity_range_centre"] == pytest.approx([d_hit.min(), d_hit.max()])
    assert lf.meta["disparity_range_centre"] == pytest.approx(list(lf.disparity_range()))
    assert lf.disparity_range()[0] > lf.geometry.disparity_at_infinity + 0.1  # misses left out
    again = lfbench.load(lf.meta["cache_folder"])  # what was written says the same
    assert again.meta["disparity_range_centre"] == pytest.approx(list(again.disparity_range()))


@pytest.mark.render
def test_centre_view_that_hits_nothing_records_no_range(tmp_path, cache):
    xml = write_scene(tmp_path / "away.xml", [(2.0, 0.1, "noise", 50.0, 0.0)])  # far outside the fov
    write_sidecar(tmp_path / "away.toml", purpose="all misses", views=2, size=8, baseline=0.01,
                  focus_distance=2.0)
    lf = render_lightfield(xml, options=opts(cache))
    assert not np.isfinite(lf.depth).any() and lf.meta["miss_count"] == lf.depth.size
    assert lf.meta["disparity_range_centre"] is None


@pytest.mark.render
def test_scene_file_frame_image_right_is_world_minus_x(tmp_path, cache):
    """scenes/README.md: world +x (Mitsuba) is the image LEFT; a grid column to the right sees it shift left."""
    xml = write_scene(tmp_path / "side.xml", [(3.0, 0.2, "noise", 0.5, 0.3)])  # world x > 0, y > 0
    write_sidecar(tmp_path / "side.toml", purpose="frame", views=3, size=32, baseline=0.05,
                  focus_distance=100.0)
    lf = render_lightfield(xml, options=opts(cache, view_target_db=30.0))
    ci, cj = lf.centre_index
    rows, cols = np.nonzero(np.isfinite(lf.depth[ci, cj]))
    assert rows.size and cols.max() < 16 and rows.max() < 16  # top-left quadrant: world +x is left, +y is up
    # README convention: the next column's camera sits at README x + b, so the point moves left (d > 0 here)
    _, cols_right = np.nonzero(np.isfinite(lf.depth[ci, cj + 1]))
    assert cols_right.mean() < cols.mean()


@pytest.mark.render
def test_scene_without_integrator_renders_with_path(tmp_path, cache):
    """A user's XML with no <integrator> and no sidecar: rendered with the default path tracer (a None integrator would crash Mitsuba's load_dict)."""
    planes = [(2.0, 0.5, "checker")]
    bare = write_scene(tmp_path / "bare.xml", planes, integrator=False)
    lf = render_lightfield(bare, views=2, size=16, options=opts(cache))
    assert lf.meta["integrator"].startswith("default (path")
    assert lf.meta["scene_params"]["source"] == "bounding box"
    hit = np.isfinite(lf.depth)
    assert hit.any() and np.isfinite(lf.views).all() and lf.views[hit].mean() > 0.1
    # One emitter and nothing to bounce off: the default path tracer gives exactly what the
    # explicit path integrator gives (same seeds, same spp).
    explicit = write_scene(tmp_path / "explicit.xml", planes)
    ref = render_lightfield(explicit, views=2, size=16, options=opts(cache))
    assert ref.meta["integrator"] == "scene" and ref.meta["spp_views"] == lf.meta["spp_views"]
    np.testing.assert_allclose(lf.views, ref.views, atol=1e-6)


@pytest.mark.render
def test_grid_too_big_for_memory_is_refused_before_rendering(cache):
    with pytest.raises(ValueError, match=r"views 65 and size 8192 need about .* GiB"):
        render_lightfield("planes", views=65, size=8192, options=opts(cache))


def test_memory_estimate_and_check_fits(monkeypatch):
    # 20 B per grid pixel (views RGB + depth + disparity, float32) twice, plus 256 B per pixel of one view
    assert estimate_bytes(3, 10) == 9 * 100 * 40 + 100 * 256
    import lfbench.render.arguments as A

    monkeypatch.setattr(A, "available_bytes", lambda: 10**6)
    with pytest.raises(RenderArgumentError, match="^views 9 and size 512 need about") as e:
        check_fits(9, 512)
    assert e.value.argument == "views"
    # the command line names both of its options
    assert e.value.named_as({"views": "--views", "size": "--size"}).startswith("--views 9 and --size 512 need about")
    again = pickle.loads(pickle.dumps(e.value))  # e.g. raised on a Dask worker
    assert str(again) == str(e.value) and again.named_as({"size": "--size"}) == e.value.named_as({"size": "--size"})
    check_fits(2, 8)  # 2x2 @ 8 px: 26 kB
    monkeypatch.setattr(A, "available_bytes", lambda: None)  # unknown: no refusal
    check_fits(9, 512)


@pytest.mark.render
def test_thin_lens_consistency(cache):
    """Average of the views in the aperture disk vs Mitsuba's thin lens, region by region.

    planes with baseline 0.02 on a 9x9 grid of 96 px (disparity -0.55 .. 0.44 px/view),
    rho_A = 4 (49 views).  This render gives (llvm_ad_rgb):
    d_F = 0 (no resampling): 51.1 dB (limited by the reference's own noise, 48.8 dB two-seed).
    d_F = 0.4396 (the near plane, fractional shifts), 5 px border excluded:
    in focus bilinear 28.7 dB, Fourier 31.2 dB; defocused bilinear 44.2 dB, Fourier 42.7 dB.
    Bounds below: those values minus ~2.5 dB, so a geometry error (even 0.05 px/view
    misplacement) or a wrong sign fails them, while interpolation limits the in-focus region.
    """
    scene = with_params(resolve_scene("planes"), baseline=0.02)
    rho = 4.0
    size = 96
    lf0 = render_lightfield(scene, views=9, size=size, references=[(0.0, rho)],
                            options=opts(cache, reference_target_db=48.0))
    g = lf0.geometry
    d_near = g.bf * (1 / 2.0 - 1 / g.focus_distance)  # the near plane's disparity, Eq. 2
    lf = render_lightfield(scene, views=9, size=size, references=[(0.0, rho), (d_near, rho)],
                           options=opts(cache, reference_target_db=48.0))
    assert lf.meta["cache_hit"] is False and lf.meta["cache_key"] == lf0.meta["cache_key"]
    np.testing.assert_array_equal(lf.views, lf0.views)  # the views came from the cache
    for r in lf.references:
        assert r.meta["noise_psnr"] >= 48.0 and r.meta["spp"] > 0

    off = lf.view_offsets()
    inside = Aperture("disk").contains(off[..., 0], off[..., 1], rho)
    assert inside.sum() == 49
    avg = lf.views[inside].mean(0)
    assert psnr(avg, lf.reference(0.0, rho).image) >= 48.0  # 51.1 here

    ref = lf.reference(d_near, rho).image
    dc = lf.centre_disparity
    infocus = np.abs(dc - d_near) <= 1 / (2 * rho)  # Eq. 8
    assert 0.1 < infocus.mean() < 0.3
    m = 5
    crop = (slice(m, -m), slice(m, -m))
    inf_c, ref_c = infocus[crop], ref[crop]
    got = {}
    for interp in ("bilinear", "fourier"):
        img = shift_views(lf.views[inside][:, None], off[inside][:, None], d_near, interpolation=interp)[:, 0].mean(0)
        img = img[crop]
        got[interp] = (psnr(img[inf_c], ref_c[inf_c]), psnr(img[~inf_c], ref_c[~inf_c]))
    assert got["bilinear"][0] >= 26.0 and got["fourier"][0] >= 28.5, got  # 28.7 / 31.2 here
    assert got["fourier"][0] > got["bilinear"][0] + 1.0, got  # interpolation is the limit in focus
    assert got["bilinear"][1] >= 41.5 and got["fourier"][1] >= 40.0, got  # 44.2 / 42.7 here
    # the sharp in-focus region loses > 15 dB to resampling against the d_F = 0 case
    assert psnr(avg, lf.reference(0.0, rho).image) > got["fourier"][0] + 15


@pytest.mark.render
def test_focus_placement(cache):
    scene = resolve_scene("planes")
    kw = dict(views=3, size=32, options=opts(cache, view_target_db=30.0))  # noise is not tested here
    lf = render_lightfield(scene, focus=2.0, **kw)
    assert lf.geometry.focus_distance == 2.0
    near = np.abs(lf.depth - 2.0) < 1e-4  # the near plane lies at depth 2
    assert near.any()
    np.testing.assert_allclose(lf.disparity[near], 0.0, atol=1e-4)
    mid = render_lightfield(scene, focus="middle", **kw)
    lo, hi = mid.disparity_range()
    assert lo == pytest.approx(-hi, abs=1e-4) and hi > 0
    z = mid.depth[mid.centre_index]
    assert mid.geometry.focus_distance == pytest.approx(2 / (1 / z.min() + 1 / z.max()), rel=1e-5)
    # refocusing the grid moves every disparity by the same constant (d is affine in 1/Z)
    base = render_lightfield(scene, **kw)
    shift = base.centre_disparity - mid.centre_disparity
    np.testing.assert_allclose(shift, shift.mean(), atol=1e-4)


@pytest.mark.render
def test_noise_floor_recorded_meets_target_and_is_real(cache):
    scene = resolve_scene("planes")
    kw = dict(views=2, size=64)
    a = render_lightfield(scene, **kw, options=opts(cache, view_target_db=45.0))
    m = a.meta
    assert m["noise_psnr_views"] >= 45.0 and m["spp_views"] >= 4
    assert len(m["noise_pilot_views"]) == 2
    # An independent render with another seed reproduces the recorded two-seed PSNR.
    b = render_lightfield(scene, **kw, options=opts(cache, view_target_db=45.0, seed=1))
    # (its pilots choose a similar but not always equal spp, e.g. 48 vs 56)
    assert 0.6 < b.meta["spp_views"] / m["spp_views"] < 1.6
    assert abs(psnr(a.centre, b.centre) - m["noise_psnr_views"]) < 2.0
    # A cap that is too low is recorded and warned about, not hidden.
    with pytest.warns(NoiseTargetWarning, match="cap"):
        c = render_lightfield(scene, **kw, options=opts(cache, view_target_db=60.0, view_spp_cap=4))
    assert c.meta["spp_views"] == 4 and c.meta["noise_psnr_views"] < 60.0


@pytest.mark.render
def test_cache_hit_is_identical_and_key_tracks_the_xml(tmp_path, cache, monkeypatch):
    xml = _plane(tmp_path, 2.5, name="cached", tex="checker")
    kw = dict(views=2, size=24, options=opts(cache))
    a = render_lightfield(xml, **kw)
    assert a.meta["cache_hit"] is False
    import lfbench.render.grid as R

    def boom(*args, **kwargs):
        raise AssertionError("a cache hit must not render")

    monkeypatch.setattr(R, "GridRenderer", boom)
    b = render_lightfield(xml, **kw)
    assert b.meta["cache_hit"] is True
    np.testing.assert_array_equal(a.views, b.views)
    np.testing.assert_array_equal(a.disparity, b.disparity)
    monkeypatch.undo()
    k1 = cache_key(xml, views=2, size=24)
    assert k1 == a.meta["cache_key"]
    # the views' sampling is in the key; the references' is not
    assert cache_key(xml, views=2, size=24, quality=RenderQuality(seed=1)) != k1
    assert cache_key(xml, views=2, size=24, quality=RenderQuality(view_target_db=40.0)) != k1
    assert cache_key(xml, views=2, size=24, quality=RenderQuality(reference_target_db=20.0, reference_spp_cap=8)) == k1
    write_scene(xml, [(2.6, 1.5, "checker")])
    assert cache_key(xml, views=2, size=24) != k1
    assert cache_key(xml, views=3, size=24) != cache_key(xml, views=2, size=24)
    c = render_lightfield(xml, **kw)
    assert c.meta["cache_hit"] is False and c.meta["cache_key"] != k1


@pytest.mark.render
def test_user_xml_without_sidecar_uses_bounding_box_defaults(tmp_path, cache):
    xml = write_scene(tmp_path / "mine.xml", [(3.0, 0.4, "astronaut", 0.3, 0.2)],
                      background=(5.0, 1.0, "noise"))
    lf = render_lightfield(xml, views=3, size=48, options=opts(cache))
    p = lf.meta["scene_params"]
    assert p["source"] == "bounding box"
    assert p["origin"][2] + p["focus_distance"] == pytest.approx(4.0)  # through the box's middle
    hit = np.isfinite(lf.depth)
    d = lf.disparity[hit]
    # Chai et al.: neighbouring views differ by at most 1 px over the depth range
    assert d.max() - d.min() <= 1.0 + 1e-4
    assert d.max() - d.min() > 0.3
    # The frustum covers the box's near face, so it sees past the edges of a background
    # of the same size further back: those rays miss and are marked.
    assert lf.meta["miss_count"] == int((~hit).sum()) > 0


@pytest.mark.render
def test_bad_arguments(cache):
    for kw, match in [
        (dict(views=1), "views must be >= 2"),
        (dict(views=2.5), "views must be an integer"),
        (dict(size=0), "size must be >= 1"),
        (dict(focus=-1.0), "focus"),
        (dict(focus="near"), "focus"),
        (dict(preset="imax"), "preset"),
        (dict(references=[(0.0, -1.0)]), "rho_A"),
        (dict(references=[1.0]), "pair"),
        (dict(camera_blur=-1.0), "camera_blur"),
    ]:
        with pytest.raises(ValueError, match=match):
            render_lightfield("planes", options=opts(cache), **kw)
    with pytest.raises(ValueError, match="unknown scene"):
        render_lightfield("no-such-scene", options=opts(cache))
    with pytest.raises(TypeError, match="use_cach"):
        render_lightfield("planes", options=opts(cache), use_cach=False)
    with pytest.raises(TypeError, match="options must be a RenderOptions"):
        render_lightfield("planes", options={"cache_dir": cache})


def test_render_arguments_checked_without_mitsuba():
    """The checks render_lightfield applies before loading anything, called directly."""
    assert check_focus(None) is None and check_focus("middle") == "middle"
    assert check_focus(2) == 2.0 and isinstance(check_focus(2), float)
    for bad in (-1.0, 0, float("inf"), "near", True):
        with pytest.raises(ValueError, match="focus"):
            check_focus(bad)
    assert check_references([(0, 1), (np.float32(-0.5), 2)]) == [(0.0, 1.0), (-0.5, 2.0)]
    for bad, match in (([(0.0, 0.0)], "rho_A"), ([(float("nan"), 1.0)], "d_F"), ([1.0], "pair"), ([(1, 2, 3)], "pair"),
                       ([("-0.5", 2)], "pair of numbers"), ([(0, 1), (0.0, 1.0)], r"references\[1\] .* repeats references\[0\]")):
        with pytest.raises(ValueError, match=match):
            check_references(bad)
    q = RenderQuality(view_spp_cap=np.int64(16))
    assert type(q.view_spp_cap) is int and q.view_target.cap == 16 and q.reference_target.db == 50.0
    for kw, name in ((dict(view_target_db=float("nan")), "view_target_db"), (dict(reference_target_db=0), "reference_target_db"),
                     (dict(view_spp_cap=0), "view_spp_cap"), (dict(reference_spp_cap=2.0), "reference_spp_cap")):
        with pytest.raises(ValueError, match=name):
            RenderQuality(**kw)


def test_grid_presets():
    """The one table of grid presets: HCI 9x9 @ 512, Stanford 17x17 @ 512 and @ 1024, read-only."""
    assert {k: (p.views, p.size) for k, p in PRESETS.items()} == {
        "hci": (9, 512), "stanford": (17, 512), "stanford_full": (17, 1024)}
    with pytest.raises(TypeError):
        PRESETS["mine"] = PRESETS["hci"]
