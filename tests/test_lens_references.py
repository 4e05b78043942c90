"""Thin-lens references with a Lens: aperture shape, tilted focal plane, viewpoint; stored, looked up, checked.

One light field serves the renders: ``fence`` with baseline 0.08 on a 5x5 grid of 48 px (disparity
-0.70 .. 0.89 px/view), views and references noise-matched to a 40 dB two-seed PSNR.  "Noise" below
is a reference's own recorded floor: a two-seed PSNR p dB is an MSE of ``10^(-p/10)`` between two
renders, so one render carries half of it; a difference is judged by its MSE less that noise.
Measured with ``.venv/bin/python -m pytest -s tests/test_lens_references.py`` (llvm_ad_rgb, 2 cores,
~22 s, 17 of them the module's renders):

* hexagon (d_F = 0, rho_A = 2) against the disk: MSE 1.8x the two references' noise; the dense
  shift-and-sum with the hexagon (11 views) is 29e-5 (less noise) from the hexagon reference and
  45e-5 from the disk's, with the disk (13 views) 17e-5 from the disk's and 21e-5 from the hexagon's;
* rho_A = 0.01 at offset (1, -1) against view (c_i + 1, c_j - 1): MSE 1.0x the two images' noise
  (a pinhole at that camera); against the centre view and the mirrored view (c_i - 1, c_j + 1) >20x;
* tilt (0.02, 0) against the flat reference: 12x the noise; shift-and-sum with that tilt 48e-5 from
  the tilted reference, 107e-5 from the flat one;
* the tilted sensor at viewpoint (1, -2): the rays of one film point meet where the centre view's
  plane d_F + g_x x + g_y y says, to 2e-5 px/view (0.16 px/view off when the sensor is given the
  centre's plane unchanged; the film point 0.15 of the film width off when the principal-point
  offset's sign is flipped).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import lfbench
from lfbench.core.geometry import GridGeometry
from lfbench.core.lens import Lens, key_on_subgrid
from lfbench.refocusing.registry import METHODS
from lfbench.render.arguments import check_reference_blur, check_references
from lfbench.render.grid import RenderArgumentError, RenderOptions, RenderQuality, render_lightfield
from lfbench.render.renderer import reference_seed
from lfbench.render.scene import resolve_scene, with_params
from tests.test_render_trust import one_thread  # noqa: F401  (a fixture)

pytest.importorskip("mitsuba")

VIEWS, SIZE = 5, 48
QUALITY = RenderQuality(view_target_db=40.0, reference_target_db=40.0)
FOCUS, RHO = 0.0, 2.0
HEXAGON = Lens({"aperture_shape": "polygon", "blades": 6})
VIEWPOINT = Lens(offset=(1.0, -1.0))
TILTED = Lens(tilt=(0.02, 0.0))


def _scene():
    return with_params(resolve_scene("fence"), baseline=0.08)


def _mse(a, b) -> float:
    return float(np.mean((np.asarray(a, np.float64) - np.asarray(b, np.float64)) ** 2))


def _noise(db: float) -> float:
    """The noise MSE one render carries when two seeds give `db` (half their MSE)."""
    return 10 ** (-db / 10) / 2


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    """The light field with the disk reference first, then with every lens (the disk from the cache)."""
    options = RenderOptions(cache_dir=tmp_path_factory.mktemp("lenscache"), progress=False, quality=QUALITY)
    disk_only = render_lightfield(_scene(), views=VIEWS, size=SIZE, references=[(FOCUS, RHO)], options=options)
    refs = [(FOCUS, RHO), (FOCUS, RHO, HEXAGON), (FOCUS, 0.01, VIEWPOINT), (FOCUS, RHO, TILTED)]
    lf = render_lightfield(_scene(), views=VIEWS, size=SIZE, references=refs, options=options)
    again = render_lightfield(_scene(), views=VIEWS, size=SIZE, references=refs, options=options)
    return disk_only, lf, again


@pytest.mark.render
def test_cache_matches_on_the_lens(rendered):
    disk_only, lf, again = rendered
    assert lf.meta["cache_hit"] is False and again.meta["cache_hit"] is True  # the lenses were missing, then held
    np.testing.assert_array_equal(lf.reference(FOCUS, RHO).image, disk_only.reference(FOCUS, RHO).image)
    assert len(lf.references) == 4
    sensors = {r.meta["sensor"] for r in lf.references}
    assert sensors == {"thinlens", "shaped_thinlens", "tilted_thinlens"}
    assert lf.reference(FOCUS, RHO, lens=TILTED).meta["lens"] == {"tilt": [0.02, 0.0]}
    assert "lens" not in lf.reference(FOCUS, RHO).meta


@pytest.mark.render
def test_hexagon_reference_is_the_hexagonal_shift_and_sum(rendered):
    _, lf, _ = rendered
    disk, hexagon = lf.reference(FOCUS, RHO), lf.reference(FOCUS, RHO, lens=HEXAGON)
    noise = {"disk": _noise(disk.meta["noise_psnr"]), "hexagon": _noise(hexagon.meta["noise_psnr"])}
    ratio = _mse(disk.image, hexagon.image) / (noise["disk"] + noise["hexagon"])
    print(f"hexagon vs disk: {ratio:.2f} x the noise")
    assert ratio > 1.4  # measured 1.8; the same lens twice is 1.0

    def gap(img, ref, name):  # the MSE from a reference, less the reference's own noise
        return _mse(img, ref.image) - noise[name]

    sas_hex = lfbench.refocus(lf, "sas", focus=FOCUS, aperture=RHO, aperture_shape="polygon", blades=6)
    sas_disk = lfbench.refocus(lf, "sas", focus=FOCUS, aperture=RHO)
    got = {(s, r): gap(img, ref, r) for s, img in (("hexagon", sas_hex), ("disk", sas_disk))
           for r, ref in (("hexagon", hexagon), ("disk", disk))}
    print({k: f"{v * 1e5:.1f}e-5" for k, v in got.items()})
    assert got["hexagon", "hexagon"] < 0.8 * got["hexagon", "disk"]  # measured 29e-5 against 45e-5
    assert got["disk", "disk"] < 0.9 * got["disk", "hexagon"]  # measured 17e-5 against 21e-5


@pytest.mark.render
def test_tiny_aperture_at_a_viewpoint_is_that_view(rendered):
    _, lf, _ = rendered
    ref = lf.reference(FOCUS, 0.01, lens=VIEWPOINT)
    ci, cj = lf.centre_index
    floor = _noise(ref.meta["noise_psnr"]) + _noise(lf.meta["noise_psnr_views"])
    at = _mse(ref.image, lf.views[ci + 1, cj - 1]) / floor
    print(f"viewpoint (1, -1): {at:.2f} x the noise")
    assert at < 1.3  # measured 0.9: a pinhole at camera (c_i + 1, c_j - 1)
    for other in (lf.views[ci, cj], lf.views[ci - 1, cj + 1]):  # the centre, and the offset's sign flipped
        assert _mse(ref.image, other) > 20 * floor


@pytest.mark.render
def test_tilted_reference_differs_from_the_flat_one(rendered):
    _, lf, _ = rendered
    flat, tilted = lf.reference(FOCUS, RHO), lf.reference(FOCUS, RHO, lens=TILTED)
    ratio = _mse(flat.image, tilted.image) / (_noise(flat.meta["noise_psnr"]) + _noise(tilted.meta["noise_psnr"]))
    print(f"tilted vs flat: {ratio:.1f} x the noise")
    assert ratio > 3
    if "tilt" not in METHODS.get("sas").features:
        pytest.skip("sas does not declare the tilt feature yet")
    img = lfbench.refocus(lf, "sas", focus=FOCUS, aperture=RHO, tilt=TILTED.tilt)
    to_tilted = _mse(img, tilted.image) - _noise(tilted.meta["noise_psnr"])
    to_flat = _mse(img, flat.image) - _noise(flat.meta["noise_psnr"])
    print(f"tilted sas: {to_tilted * 1e5:.1f}e-5 from the tilted reference, {to_flat * 1e5:.1f}e-5 from the flat")
    assert to_tilted < 0.8 * to_flat


@pytest.mark.render
def test_lookup_subsample_and_folder_round_trip(rendered, tmp_path):
    _, lf, _ = rendered
    assert lf.reference(FOCUS, RHO, lens=Lens()) is lf.reference(FOCUS, RHO) is lf.reference(FOCUS, RHO, lens={})
    assert lf.reference(FOCUS, RHO, lens=HEXAGON) is not lf.reference(FOCUS, RHO)
    assert lf.reference(FOCUS, 0.01) is None  # only the viewpoint's lens has that radius
    assert lf.reference(FOCUS, RHO, lens=Lens({"aperture_shape": "polygon", "blades": 5})) is None

    sub = lf.subsample(2)
    for lens, rho in ((HEXAGON, RHO), (VIEWPOINT, 0.01), (TILTED, RHO)):
        s = sub.reference(FOCUS * 2, rho / 2, lens=lens.on_subgrid(2))
        assert s is not None and s.meta["lens"] == key_on_subgrid(lens.key(), 2) == lens.on_subgrid(2).key()
    assert sub.reference(FOCUS, 1.0, lens=TILTED) is None  # the full grid's tilt is not the sub-grid's
    assert sub.reference(0.0, 0.005, lens=Lens(offset=(0.5, -0.5))) is not None
    assert sub.reference(0.0, 1.0, lens=Lens(tilt=(0.04, 0.0))) is not None

    lf.save(tmp_path / "lf")
    back = lfbench.load(tmp_path / "lf")
    for r in lf.references:
        lens = r.meta.get("lens", {})
        got = back.reference(r.focus, r.aperture, lens=lens)
        assert got is not None and got.meta.get("lens", {}) == lens
        np.testing.assert_array_equal(got.image, r.image)


@pytest.mark.render
def test_default_lens_triple_is_the_pair(tmp_path, one_thread):  # noqa: F811
    """Bit for bit: the same image, seed and meta (but the time taken); the pair then hits the triple's cache."""
    tiny = dict(views=3, size=16)
    fast = RenderQuality(view_target_db=30.0, reference_target_db=30.0)

    def render(folder, refs):
        return render_lightfield("planes", **tiny, references=refs,
                                 options=RenderOptions(cache_dir=tmp_path / folder, progress=False, quality=fast))

    pair = render("pair", [(0.0, 1.0)]).reference(0.0, 1.0)
    triple_lf = render("triple", [(0.0, 1.0, Lens())])
    triple = triple_lf.reference(0.0, 1.0)
    np.testing.assert_array_equal(pair.image, triple.image)
    def drop(meta):
        return {k: v for k, v in meta.items() if k != "seconds"}

    assert drop(pair.meta) == drop(triple.meta) and "lens" not in triple.meta
    assert triple.meta["seed"] == reference_seed(triple_lf.meta["scene_hash"], 0.0, 1.0, 0)  # the seed before lenses
    assert render("triple", [(0.0, 1.0)]).meta["cache_hit"] is True
    assert reference_seed("x", 0.0, 1.0, 0, HEXAGON.key()) != reference_seed("x", 0.0, 1.0, 0)


@pytest.mark.render
def test_tilted_sensor_at_a_viewpoint_focuses_the_centre_views_plane():
    """Rays of one film point from the camera at (1, -2) meet where the centre view's disparity plane says."""
    from lfbench.render.mitsuba import mitsuba
    from lfbench.render.renderer import GridRenderer

    mi = mitsuba()
    params = _scene().resolved_params()
    base = mi.load_dict({"type": "scene", "shape": {"type": "sphere", "center": [0, 0, 5.0], "radius": 0.5}})
    gr = GridRenderer(mi, base, params, SIZE, params.focus_distance, VIEWS, "probe")
    g = gr.geometry()
    d0, tilt, offset = 0.3, (0.02, -0.015), (1.0, -2.0)
    scene, plugin = gr.lens_scene(Lens(tilt=tilt, offset=offset), 2.0 * g.baseline, d0)
    assert plugin == "tilted_thinlens"
    sensor = scene.sensors()[0]
    rng = np.random.default_rng(1)
    film = mi.Point2f(*rng.uniform(0.05, 0.95, (2, 64)).astype(np.float32))
    rays = [sensor.sample_ray(0.0, 0.5, film, mi.Point2f(*np.full((2, 64), a, np.float32)))[0] for a in (0.15, 0.8)]
    o = [np.stack([np.asarray(getattr(r.o, c), np.float64) for c in "xyz"], -1) for r in rays]
    d = [np.stack([np.asarray(getattr(r.d, c), np.float64) for c in "xyz"], -1) for r in rays]
    # the point nearest both rays (they meet: their gap is float32 rounding)
    w = o[0] - o[1]
    a, b, c = (d[0] * d[0]).sum(-1), (d[0] * d[1]).sum(-1), (d[1] * d[1]).sum(-1)
    t0 = (b * (d[1] * w).sum(-1) - c * (d[0] * w).sum(-1)) / (a * c - b * b)
    t1 = (a * (d[1] * w).sum(-1) - b * (d[0] * w).sum(-1)) / (a * c - b * b)
    p0, p1 = o[0] + t0[:, None] * d[0], o[1] + t1[:, None] * d[1]
    assert np.abs(p0 - p1).max() < 1e-4 * np.abs(p0).max()
    centre = gr.placement(*gr.c)[0]
    rel = p0 - centre  # camera frame of the centre camera: X left (world +x), Y up, Z along the axis
    x, y = -g.focal_px * rel[:, 0] / rel[:, 2], -g.focal_px * rel[:, 1] / rel[:, 2]  # its pixel offsets: right, down
    np.testing.assert_allclose(g.depth_to_disparity(rel[:, 2]), d0 + tilt[0] * x + tilt[1] * y, atol=2e-5)
    # and the point is seen where the film point is by the pinhole at camera (c_i + 1, c_j - 2)
    pos, ppx, ppy = gr.placement(gr.c[0] + offset[0], gr.c[1] + offset[1])
    rel_r = p0 - pos
    u = (-g.focal_px * rel_r[:, 0] / rel_r[:, 2]) / SIZE + 0.5 - ppx
    v = (-g.focal_px * rel_r[:, 1] / rel_r[:, 2]) / SIZE + 0.5 - ppy
    np.testing.assert_allclose(np.stack([u, v]), np.stack([np.asarray(film.x), np.asarray(film.y)]), atol=1e-5)


# ------------------------------------------------------------------ refused
@pytest.mark.parametrize("refs, needle", [
    ([(0.0, 1.0, {"aperture_shape": "polygon"})], r"references\[0\] must be .* lfbench Lens"),
    ([(0.0, 0.0, HEXAGON)], r"references\[0\] .* rho_A > 0"),
    ([(math.nan, 1.0, HEXAGON)], r"references\[0\] .* finite d_F"),
    ([(0.0, 1.0, Lens({"aperture_shape": "polygon", "blades": 2}))], r"references\[0\] lens: .*blades"),
    ([(0.0, 1.0, Lens({"aperture_shape": "mask", "mask": "/no/such/mask.png"}))], r"references\[0\] lens: .*mask"),
    ([(0.0, 1.0, Lens(offset=(3.0, 0.0)))], r"references\[0\] lens offset \(3, 0\) .* row offset must lie in \[-2, 2\]"),
    ([(0.0, 1.0, Lens(offset=(0.0, -2.5)))], r"references\[0\] lens offset .* column offset"),
    ([(0.0, 1.0, Lens(tilt=(1.0, 0.0), offset=(0.0, 1.0)))], r"references\[0\] lens: offset \(0, 1\).* < 1"),
    ([(0.0, 1.0, HEXAGON), (1e-9, 1.0, Lens({"aperture_shape": "polygon"}))], r"references\[1\] .* repeats references\[0\]"),
    ([(0.0, 1.0), (0.0, 1.0, Lens())], r"references\[1\] .* repeats references\[0\]"),
    ([(0.0, 3.0)], r"references\[0\] .* larger than the 5x5 grid"),
    ([(1.0, 1.0), (5.0, 1.0, Lens(offset=(2.0, 2.0)))], r"references\[1\] .* shifts the outermost view \(\|i - i_r\| = 4\)"),
    ([(3.0, 1.0), (3.0, 1.0, Lens(tilt=(0.8, 0.0)))], r"references\[1\] .* tilt \(0.8, 0\): focus d_F=9 px/view"),
], ids=["not-a-lens", "rho", "d_F", "aperture", "mask", "row", "column", "tilt-at-viewpoint", "same-lens",
        "default-is-pair", "reach-of-pair", "shift-from-viewpoint", "shift-of-corner"])
def test_bad_triples_are_refused_naming_them(refs, needle):
    with pytest.raises(RenderArgumentError, match=needle) as e:
        check_references(refs, views=5, size=16)
    assert "\n" not in str(e.value)


def test_what_a_physical_lens_may_do():
    """Any radius (below a view step, past the grid), a fractional viewpoint; the paper's lens comes back a pair."""
    refs = [(0.0, 0.01, HEXAGON), (0.0, 6.0, HEXAGON), (0.0, 1.0, Lens(offset=(0.5, -1.5))), (0.0, 1.0, TILTED),
            (0.0, 1.0, Lens())]
    assert check_references(refs, views=5, size=16) == refs[:4] + [(0.0, 1.0)]


def test_tilted_plane_past_infinity_is_refused_before_rendering():
    geometry = GridGeometry(0.1, 40.0, 4.0)  # disparity at infinity -1 px/view
    check_reference_blur([(0, (0.0, 1.0, Lens(tilt=(0.05, 0.0))))], geometry, None, 32)  # 0 -+ 0.8 at the edges
    with pytest.raises(RenderArgumentError, match=r"references\[0\] .*focus_slope_x"):
        check_reference_blur([(0, (0.0, 1.0, Lens(tilt=(0.07, 0.0))))], geometry, None, 32)  # -1.12 at the left
    disparity = np.zeros((32, 32), np.float32)
    with pytest.raises(RenderArgumentError, match=r"references\[0\] .*circle of confusion"):
        check_reference_blur([(0, (0.0, 50.0, Lens(tilt=(0.05, 0.0))))], geometry, disparity, 32)  # 50 x 0.775 px


def test_a_triple_may_ask_for_an_aperture_past_the_grid_or_below_one_view():
    """A thin lens has any radius: a triple (its lens named, the paper's included) is not held to the grid's
    reach, which a pair still is (above), so a suite can render the reference of a wide aperture."""
    wide = check_references([(0.0, 3.0, Lens()), (0.0, 0.4, Lens())], views=5, size=16)
    assert [tuple(r[:2]) for r in wide] == [(0.0, 3.0), (0.0, 0.4)]
