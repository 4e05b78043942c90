"""The tilted (Scheimpflug) thin-lens sensor: its plane, its flat case, a slanted plane in focus, its errors.

The slanted plane is built from Eq. 2 (``GridGeometry.disparity_to_depth``) at three pixels, not from the
sensor's formula, and its disparity over every pixel centre, from Mitsuba's own pinhole rays, is checked to
be d_0 + g_x x + g_y y (x right, y down): that ties the test to the project's conventions, not the sensor's.
Measured with ``.venv/bin/python -m pytest -s tests/test_tilted_lens.py`` (llvm_ad_rgb, 48 px, 64 spp,
rho_A = 3 views): with g_x = g_y = 0 the image is shaped_thinlens's at Z_0 from the same seed (max difference
0 for the disk, a pentagon and a ring); against a pinhole render of the slanted plane (same seed, so the same
film positions) the tilted sensor scores 67.7 dB (its left and right 8 columns identical, top and bottom
rows 65.9 dB), the untilted one focused at Z_0 13.4 dB on the left and right columns, and the sign of g_y
flipped 12.0 dB on the top and bottom rows.  Negating s_x or s_y inside the sensor drops the first to
12.1 / 15.1 dB.  The file runs in ~2 s on 2 cores.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from lfbench import Aperture, GridGeometry
from lfbench.core.imaging import psnr
from lfbench.render.lens_sensor import TiltedFocus, tilted_focus, tilted_sensor_dict

SIZE = 48
FOV = 40.0
GEOM = GridGeometry(0.1, 0.5 * SIZE / math.tan(math.radians(FOV) / 2), 4.0)  # b, f_px of the film, Z_F
FOCUS = (0.5, 0.025, -0.015)  # d_0, g_x, g_y: depth 2.1 .. 5.5 over the film's corners


def _plane_depth(plane: TiltedFocus, x, y, f_px):
    """Depth where the pinhole ray of pixel offset (x right, y down) meets `plane` (camera frame: X left, Y up)."""
    vx, vy = -np.asarray(x, float) / f_px, -np.asarray(y, float) / f_px
    return plane.depth / (1.0 - plane.slope_x * vx - plane.slope_y * vy)


def test_tilted_focus_is_the_disparity_plane():
    rng = np.random.default_rng(0)
    x, y = rng.uniform(-SIZE / 2, SIZE / 2, (2, 200))
    plane = tilted_focus(GEOM, FOCUS, (SIZE, SIZE))
    d = GEOM.depth_to_disparity(_plane_depth(plane, x, y, GEOM.focal_px))
    d0, gx, gy = FOCUS
    np.testing.assert_allclose(d, d0 + gx * x + gy * y, rtol=0, atol=1e-12)
    flat = tilted_focus(GEOM, (d0, 0.0, 0.0), (SIZE, SIZE))
    assert flat == TiltedFocus(float(GEOM.disparity_to_depth(d0)), 0.0, 0.0)


@pytest.mark.parametrize("focus, name", [
    ((0.5, math.nan, 0.0), "focus_slope_x"),
    ((0.5, 0.0, math.inf), "focus_slope_y"),
    ((math.nan, 0.0, 0.0), "focus_disparity"),
    ((-2.0, 0.0, 0.0), "focus_disparity"),  # beyond infinity: d_0 < -b f_px / Z_F = -1.65
    ((0.5, 0.1, 0.0), "focus_slope_x"),  # |g_x| W/2 = 2.4 > d_0 + b f_px / Z_F = 2.15: behind at the left edge
    ((0.5, 0.05, -0.05), "focus_slope_y"),  # 1.2 + 1.2 > 2.15 at a corner
])
def test_bad_focus_is_one_line_naming_it(focus, name):
    with pytest.raises(ValueError, match=name) as e:
        tilted_sensor_dict(Aperture(), GEOM, focus, aperture_radius=0.1,
                           film={"type": "hdrfilm", "width": SIZE, "height": SIZE})
    assert "\n" not in str(e.value)


def test_dict_refuses_what_it_sets():
    with pytest.raises(ValueError, match="fov"):
        tilted_sensor_dict(Aperture(), GEOM, FOCUS, aperture_radius=0.1, fov=30.0)
    with pytest.raises(ValueError, match="focus_distance"):
        tilted_sensor_dict(Aperture(), GEOM, FOCUS, aperture_radius=0.1, focus_distance=3.0)
    with pytest.raises(ValueError, match="aperture_radius"):
        tilted_sensor_dict(Aperture(), GEOM, FOCUS)


# ---------------------------------------------------------------- renders
@pytest.fixture(scope="module")
def mi():
    pytest.importorskip("mitsuba")
    from lfbench.render.lens_sensor import register

    try:
        return register()
    except RuntimeError as e:  # no Mitsuba variant lfbench can use
        pytest.skip(str(e))


def _props(mi, spp):
    return dict(near_clip=1e-3, far_clip=1e4,
                to_world=mi.ScalarTransform4f().look_at(origin=[0, 0, 0], target=[0, 0, 1], up=[0, 1, 0]),
                film={"type": "hdrfilm", "width": SIZE, "height": SIZE, "rfilter": {"type": "box"}},
                sampler={"type": "independent", "sample_count": spp})


def _render(mi, objects, sensor, seed):
    scene = mi.load_dict({"type": "scene", "integrator": {"type": "path", "max_depth": 2}, "sensor": sensor, **objects})
    return np.asarray(mi.render(scene, seed=seed), dtype=np.float64)[..., 0]


def _checker(mi, scale, lo=0.1):
    return {"type": "checkerboard", "color0": lo, "color1": 1.0, "to_uv": mi.ScalarTransform4f().scale([scale, scale, 1])}


def _emitter(to_world, radiance):
    return {"type": "rectangle", "to_world": to_world, "emitter": {"type": "area", "radiance": radiance}}


def test_flat_is_shaped_thinlens(mi):
    from lfbench.render.lens_sensor import sensor_dict

    turn = mi.ScalarTransform4f().rotate([0, 1, 0], 180)  # area emitters face +z: turn them towards the camera
    objects = {"back": _emitter(mi.ScalarTransform4f().translate([0, 0, 6.0]) @ turn @ mi.ScalarTransform4f().scale(3),
                                _checker(mi, 8)),
               "front": _emitter(mi.ScalarTransform4f().translate([0.2, 0.1, 1.5]) @ turn
                                 @ mi.ScalarTransform4f().scale(0.25), _checker(mi, 3, 0.4))}
    d0 = FOCUS[0]
    for ap in (Aperture(), Aperture("polygon", blades=5, rotation=0.3)):
        tilted = tilted_sensor_dict(ap, GEOM, (d0, 0.0, 0.0), aperture_radius=0.2, **_props(mi, 16))
        shaped = sensor_dict(ap, fov=tilted["fov"], fov_axis="x", aperture_radius=0.2,
                             focus_distance=float(GEOM.disparity_to_depth(d0)), **_props(mi, 16))
        a, b = _render(mi, objects, tilted, 5), _render(mi, objects, shaped, 5)
        assert np.abs(a - b).max() <= 1e-6, (ap.shape, np.abs(a - b).max())  # measured: 0 (the same float ops)
        slanted = _render(mi, objects, tilted_sensor_dict(ap, GEOM, FOCUS, aperture_radius=0.2, **_props(mi, 16)), 5)
        assert np.abs(slanted - b).max() > 0.05  # the slopes do change the image


def test_sensor_checks_a_plain_dict(mi):
    """A dictionary built by hand is checked by the sensor itself (Mitsuba wraps the ValueError it raises)."""
    good = tilted_sensor_dict(Aperture(), GEOM, FOCUS, aperture_radius=0.1, **_props(mi, 1))
    mi.load_dict(good)
    for change, name in (({"focus_slope_x": 0.1}, "focus_slope_x"), ({"focus_slope_y": math.nan}, "focus_slope_y"),
                         ({"focal_px": GEOM.focal_px * 1.01}, "focal_px"), ({"baseline": -1.0}, "baseline"),
                         ({"focus_distance": 3.0}, "focus_distance")):
        with pytest.raises(RuntimeError, match=name):
            mi.load_dict({**good, **change})
    with pytest.raises(RuntimeError, match="grid_focus_distance"):
        mi.load_dict({k: v for k, v in good.items() if k != "grid_focus_distance"})


def _slanted_plane(mi):
    """A checkered emitter on d_F(x, y) = FOCUS, through three points placed by Eq. 2 at pixel offsets."""
    d0, gx, gy = FOCUS
    f = GEOM.focal_px

    def point(x, y):  # image right is camera -X, image down is camera -Y
        z = float(GEOM.disparity_to_depth(d0 + gx * x + gy * y))
        return np.array([-x / f * z, -y / f * z, z])

    p0, p1, p2 = point(0, 0), point(10, 0), point(0, 10)
    n = np.cross(p1 - p0, p2 - p0)
    n = n / np.linalg.norm(n) * (1 if n[2] < 0 else -1)  # facing the camera
    to_world = mi.ScalarTransform4f().look_at(origin=p0.tolist(), target=(p0 + n).tolist(), up=[0, 1, 0])
    return {"plane": _emitter(to_world @ mi.ScalarTransform4f().scale(4.0), _checker(mi, 24))}


def _pinhole(mi, spp):
    return {"type": "perspective", "fov": FOV, "fov_axis": "x", **_props(mi, spp)}


def test_slanted_plane_is_the_focal_plane(mi):
    objects = _slanted_plane(mi)
    scene = mi.load_dict({"type": "scene", "sensor": _pinhole(mi, 1), **objects})
    k, l = np.meshgrid(np.arange(SIZE), np.arange(SIZE), indexing="ij")
    u = mi.Point2f(((l.ravel() + 0.5) / SIZE).astype(np.float32), ((k.ravel() + 0.5) / SIZE).astype(np.float32))
    ray, _ = scene.sensors()[0].sample_ray(0.0, 0.5, u, mi.Point2f(0.5, 0.5))
    si = scene.ray_intersect(ray)
    assert np.asarray(si.is_valid()).all()
    d = GEOM.depth_to_disparity(np.asarray(si.p.z, dtype=np.float64)).reshape(SIZE, SIZE)
    d0, gx, gy = FOCUS
    x, y = l + 0.5 - SIZE / 2, k + 0.5 - SIZE / 2  # pixel offsets from the centre: right, down
    np.testing.assert_allclose(d, d0 + gx * x + gy * y, atol=1e-4)


def test_slanted_plane_renders_sharp(mi):
    objects = _slanted_plane(mi)
    spp, seed, radius = 64, 3, 3.0 * GEOM.baseline  # rho_A = 3 views
    pin = _render(mi, objects, _pinhole(mi, spp), seed)

    def lens(focus):
        return _render(mi, objects, tilted_sensor_dict(Aperture(), GEOM, focus, aperture_radius=radius,
                                                       **_props(mi, spp)), seed)

    d0, gx, gy = FOCUS
    tilted, flat, flipped = lens(FOCUS), lens((d0, 0.0, 0.0)), lens((d0, gx, -gy))
    ends = np.s_[:, list(range(8)) + list(range(SIZE - 8, SIZE))]  # left and right 8 columns
    rows = np.s_[list(range(8)) + list(range(SIZE - 8, SIZE)), :]  # top and bottom 8 rows
    got = {name: (psnr(img, pin), psnr(img[ends], pin[ends]), psnr(img[rows], pin[rows]))
           for name, img in (("tilted", tilted), ("flat", flat), ("flipped g_y", flipped))}
    print(got)
    assert min(got["tilted"]) > 35.0
    assert got["flat"][1] < got["tilted"][1] - 10.0  # untilted, focused at the centre: its far ends blur
    assert got["flipped g_y"][2] < got["tilted"][2] - 10.0  # the sign of g_y: y grows down the rows
