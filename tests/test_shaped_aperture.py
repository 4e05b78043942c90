"""The ring and mask apertures: area, kernel, Fourier transform, and their agreement with the disk.

Tolerances are measured: a disk rasterised by pixel centres on a 201 x 201 mask
matches the analytic disk to 8.5e-4 in area (relative), 3.8e-3 in the L1 distance
of the radius-12 px kernels (each sums to 1), and 4.3e-4 in the transform at
|f| <= 1 cycle per radius; the tests allow about 2.5x / 5x / 7x that.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from lfbench.ops.aperture import Aperture, MaskPixels


def _disk_image(n: int) -> np.ndarray:
    c = (np.arange(n) + 0.5 - n / 2)
    return (c[:, None] ** 2 + c[None, :] ** 2 <= (n / 2) ** 2).astype(float)


@pytest.mark.parametrize("inner", [0.0, 0.3, 0.7])
def test_ring_area_kernel_and_hole(inner):
    ap = Aperture("ring", inner=inner)
    assert ap.area(5.0) == pytest.approx(math.pi * (1 - inner ** 2) * 25.0)
    k = ap.kernel(10.0, supersample=8)
    assert k.sum() == pytest.approx(1.0)
    h = k.shape[0] // 2
    # A pixel wholly inside the hole: its corners are within inner * radius.
    yy, xx = np.mgrid[-h:h + 1, -h:h + 1]
    hole = np.hypot(np.abs(yy) + 0.5, np.abs(xx) + 0.5) < inner * 10.0
    assert (k[hole] == 0).all()
    # Kernel mass matches the area (coverage sums to the area in px^2).
    cov = ap.coverage(10.0, supersample=16)
    assert cov.sum() == pytest.approx(ap.area(10.0), rel=2e-3)
    assert ap.fourier(0.0, 0.0, 10.0) == pytest.approx(1.0)


def test_ring_with_no_hole_is_the_disk():
    ring, disk = Aperture("ring", inner=0.0), Aperture("disk")
    for r in (0.3, 2.5, 7.0):
        np.testing.assert_array_equal(ring.kernel(r), disk.kernel(r))
    f = np.random.default_rng(0).uniform(-0.5, 0.5, (200, 2))
    np.testing.assert_allclose(ring.fourier(f[:, 0], f[:, 1], 3.0), disk.fourier(f[:, 0], f[:, 1], 3.0), atol=1e-15)


def test_ring_fourier_matches_numeric_transform():
    """Same comparison as tests/test_aperture_fourier.py: DFT of the coverage times the pixel sinc."""
    ap, radius = Aperture("ring", inner=0.5), 20.0
    cov = ap.coverage(radius, supersample=16, half=30)
    m = np.arange(-30, 31)
    f = np.random.default_rng(1).uniform(-0.08, 0.08, (40, 2))
    ey = np.exp(-2j * np.pi * f[:, 0, None] * m[None, :])
    ex = np.exp(-2j * np.pi * f[:, 1, None] * m[None, :])
    num = np.einsum("nr,rc,nc->n", ey, cov, ex) / cov.sum()
    ana = ap.fourier(f[:, 0], f[:, 1], radius) * np.sinc(f[:, 0]) * np.sinc(f[:, 1])
    assert np.abs(num - ana).max() < 2e-3
    # The hole matters: the disk's transform is far from the ring's.
    assert np.abs(Aperture().fourier(f[:, 0], f[:, 1], radius) - ap.fourier(f[:, 0], f[:, 1], radius)).max() > 0.1


def test_mask_of_a_rasterised_disk_is_the_disk():
    mask, disk = Aperture("mask", mask=_disk_image(201)), Aperture("disk")
    assert mask.area(1.0) == pytest.approx(math.pi, rel=2e-3)
    assert mask.fourier(0.0, 0.0, 4.0) == pytest.approx(1.0)
    km, kd = mask.kernel(12.0), disk.kernel(12.0)
    assert km.shape == kd.shape and km.sum() == pytest.approx(1.0)
    assert np.abs(km - kd).sum() < 2e-2
    f = np.random.default_rng(3).uniform(-1.0, 1.0, (300, 2))  # cycles per radius
    err = np.abs(mask.fourier(f[:, 0], f[:, 1], 1.0) - disk.fourier(f[:, 0], f[:, 1], 1.0)).max()
    assert err < 3e-3


def test_mask_orientation_and_rotation():
    """Rows point down: a mask lit in its top half passes light at dy < 0 only; rotation turns it."""
    img = np.zeros((20, 20))
    img[:10, :] = 1.0
    top = Aperture("mask", mask=img)
    assert top.contains(-0.5, 0.0, 1.0) and not top.contains(0.5, 0.0, 1.0)
    # Rotation turns a mask as it turns a polygon: pi/2 takes the triangle's top vertex to +dx.
    tri = Aperture("polygon", blades=3, rotation=math.pi / 2)
    assert tri.contains(0.0, 0.99, 1.0) and not tri.contains(0.0, -0.99, 1.0)
    turned = Aperture("mask", mask=img, rotation=math.pi / 2)
    assert turned.contains(0.0, 0.5, 1.0) and not turned.contains(0.0, -0.5, 1.0)
    # Its transform is that of the half square: compare with a direct DFT of a fine coverage.
    f = np.array([[0.3, 0.0], [0.0, 0.4], [0.2, -0.25]])
    cov = top.coverage(40.0, supersample=8, half=45)
    m = np.arange(-45, 46)
    ey = np.exp(-2j * np.pi * f[:, 0, None] / 40 * m[None, :])
    ex = np.exp(-2j * np.pi * f[:, 1, None] / 40 * m[None, :])
    num = np.einsum("nr,rc,nc->n", ey, cov, ex) / cov.sum() / (np.sinc(f[:, 0] / 40) * np.sinc(f[:, 1] / 40))
    np.testing.assert_allclose(top.fourier(f[:, 0], f[:, 1], 1.0), num, atol=3e-3)


def test_mask_from_an_image_file(tmp_path):
    import imageio.v3 as iio

    img = (_disk_image(64) * 255).astype(np.uint8)
    iio.imwrite(tmp_path / "disk.png", img)
    a, b = Aperture("mask", mask=str(tmp_path / "disk.png")), Aperture("mask", mask=img / 255.0)
    assert a == b and hash(a) == hash(b)
    assert a != Aperture("mask", mask=_disk_image(65))


@pytest.mark.parametrize("kwargs, words", [
    ({"shape": "ring", "inner": 1.0}, "inner"),
    ({"shape": "ring", "inner": -0.1}, "inner"),
    ({"shape": "ring", "inner": True}, "inner"),
    ({"shape": "disk", "inner": 0.5}, "inner"),
    ({"shape": "mask"}, "mask"),
    ({"shape": "disk", "mask": np.ones((3, 3))}, "mask"),
    ({"shape": "mask", "mask": np.ones(5)}, "mask"),
    ({"shape": "mask", "mask": np.zeros((4, 4))}, "mask"),
    ({"shape": "mask", "mask": np.full((4, 4), 2.0)}, "mask"),
    ({"shape": "mask", "mask": np.ones((1, 1))}, "mask"),
    ({"shape": "mask", "mask": "/nonexistent/mask.png"}, "mask"),
])
def test_bad_parameters_name_themselves(kwargs, words):
    with pytest.raises(ValueError, match=words) as e:
        Aperture(**kwargs)
    assert "\n" not in str(e.value)


def test_mask_pixels_scale_puts_farthest_lit_centre_at_one():
    px = MaskPixels.of(_disk_image(10))
    c = (np.arange(10) + 0.5 - 5) * px.pitch
    d = np.hypot(c[:, None], c[None, :])[px.weights > 0]
    assert d.max() == pytest.approx(1.0)
