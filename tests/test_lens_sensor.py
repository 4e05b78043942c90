"""The shaped thin-lens sensor against Mitsuba's thinlens, and the bokeh of its shapes.

Measured with ``.venv/bin/python -m pytest tests/test_lens_sensor.py`` (llvm_ad_rgb):
with a disk the two sensors give the same image from the same seed (max difference 0),
and across seeds the shaped sensor differs from thinlens by the noise floor of
thinlens against itself (ratio ~1.0); the test allows 1.25 and 1e-5 at the same seed.
The bokeh's correlation with the aperture's raster against its point reflection:
triangle 0.93 / 0.66, pentagon (rotation 0.4) 0.88 / 0.81, half mask 0.94 / -0.13.
The whole file runs in ~5 s on 2 cores.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from lfbench.ops.aperture import Aperture

mitsuba = pytest.importorskip("mitsuba")


@pytest.fixture(scope="module")
def mi():
    from lfbench.render.lens_sensor import register

    try:
        return register()
    except RuntimeError as e:  # no Mitsuba variant lfbench can use
        pytest.skip(str(e))


def _quad(mi, z, half, radiance, shift=(0.0, 0.0)):
    """An emitting square facing the camera (area emitters are one-sided: turn +z towards -z)."""
    to_world = mi.ScalarTransform4f().translate([shift[0], shift[1], z]).rotate([0, 1, 0], 180).scale(half)
    return {"type": "rectangle", "to_world": to_world, "emitter": {"type": "area", "radiance": radiance}}


def _render(mi, objects, sensor, seed):
    scene = mi.load_dict({"type": "scene", "integrator": {"type": "path", "max_depth": 2}, "sensor": sensor, **objects})
    return np.asarray(mi.render(scene, seed=seed), dtype=np.float64)[..., 0]


def _sensor(mi, aperture, *, spp, focus, radius, size=32):
    from lfbench.render.lens_sensor import sensor_dict

    props = dict(fov=40.0, fov_axis="x", aperture_radius=radius, focus_distance=focus,
                 near_clip=1e-3, far_clip=1e4,
                 to_world=mi.ScalarTransform4f().look_at(origin=[0, 0, 0], target=[0, 0, 1], up=[0, 1, 0]),
                 film={"type": "hdrfilm", "width": size, "height": size, "rfilter": {"type": "box"}},
                 sampler={"type": "independent", "sample_count": spp})
    return {"type": "thinlens", **props} if aperture is None else sensor_dict(aperture, **props)


def test_disk_renders_as_thinlens(mi):
    def checker(scale, lo):
        return {"type": "checkerboard", "color0": lo, "color1": 1.0, "to_uv": mi.ScalarTransform4f().scale([scale, scale, 1])}

    objects = {"back": _quad(mi, 6.0, 3.0, checker(8, 0.1)), "front": _quad(mi, 1.5, 0.25, checker(3, 0.4), (0.2, 0.1))}
    kw = dict(spp=32, focus=3.0, radius=0.15)
    thin = [_render(mi, objects, _sensor(mi, None, **kw), s) for s in (1, 2)]
    disk = [_render(mi, objects, _sensor(mi, Aperture(), **kw), s) for s in (1, 2)]
    wider = _render(mi, objects, _sensor(mi, Aperture(), **{**kw, "radius": 0.3}), 2)

    def rms(a, b):
        return float(np.sqrt(np.mean((a - b) ** 2)))

    floor = rms(thin[0], thin[1])
    assert floor > 0
    assert np.abs(disk[0] - thin[0]).max() < 1e-5  # same samples, same rays
    assert rms(disk[0], thin[1]) < 1.25 * floor and rms(disk[1], thin[0]) < 1.25 * floor
    assert rms(wider, thin[0]) > 1.5 * floor  # a different aperture is seen above the floor


def _bokeh(mi, aperture, spp=512):
    """A small bright sphere far behind the focal plane: its image is the aperture's shape."""
    objects = {"point": {"type": "sphere", "center": [0, 0, 10.0], "radius": 0.4,
                         "emitter": {"type": "area", "radiance": {"type": "rgb", "value": 1.0}}}}
    return _render(mi, objects, _sensor(mi, aperture, spp=spp, focus=1.0, radius=0.3), 3)


def test_ring_bokeh_has_a_dark_centre(mi):
    ring, disk = _bokeh(mi, Aperture("ring", inner=0.6)), _bokeh(mi, Aperture())
    n = ring.shape[0]
    c = (np.arange(n) + 0.5 - n / 2)
    r = np.hypot(c[:, None], c[None, :])
    # CoC radius on the film: R (1 - Z_F / Z) over the half-width tan(fov/2) Z_F, times n/2 px.
    coc = 0.3 * (1 - 1 / 10) / math.tan(math.radians(20)) * n / 2
    centre, band = r < 0.35 * coc, (r > 0.75 * coc) & (r < 0.95 * coc)
    assert ring[band].mean() > 0
    assert ring[centre].mean() < 0.05 * ring[band].mean()
    assert disk[centre].mean() > 0.5 * disk[band].mean()
    # The sensor's weight is 1 (the mean over the aperture, as thinlens): the bokeh keeps its energy.
    assert ring.sum() == pytest.approx(disk.sum(), rel=0.1)


def test_shaped_bokeh_is_the_aperture_kernel(mi):
    """Behind the focal plane the bokeh is the shape as Aperture draws it (dy down), not its mirror."""
    cases = [Aperture("polygon", blades=3), Aperture("polygon", blades=5, rotation=0.4)]
    half = np.zeros((16, 16))
    half[:8, 4:12] = 1.0
    cases.append(Aperture("mask", mask=half))
    for ap in cases:
        img = _bokeh(mi, ap, spp=256)
        n = img.shape[0]
        coc = 0.3 * 0.9 / math.tan(math.radians(20)) * n / 2
        k = _raster(ap, coc, n)
        good = np.corrcoef(img.ravel(), k.ravel())[0, 1]
        bad = np.corrcoef(img.ravel(), k[::-1, ::-1].ravel())[0, 1]
        assert good > 0.8 and good > bad + 0.05, (ap.shape, good, bad)


def _raster(ap, radius, n, s=8):
    """Transmittance of `ap` of `radius` px averaged over each pixel of an n x n image centred between pixels."""
    c = (np.arange(n * s) + 0.5) / s - n / 2
    t = ap.transmittance(c[:, None], c[None, :], radius)
    return t.reshape(n, s, n, s).mean(axis=(1, 3))
