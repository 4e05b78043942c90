"""FDL's aperture shapes beyond the disk: a ring and a mask image go through Eq. 4 as Aperture.fourier.

Analytic light field: one lit pixel on black, on the plane d0 = 1 (integer shifts: every view exact), one
FDL layer at d0 and a negligible ridge, refocused at d_F = d0 + 4 through rho_A = 2.  The refocused image is
then the aperture's footprint of radius |d_F - d0| rho_A = 8 px, unreflected (d_F - d0 > 0: the view at
offset p puts the point at (d_F - d0) p), normalised to sum 1.  The expected footprint is the shape's
rasterised coverage (:meth:`lfbench.Aperture.kernel`, 16x16 samples a pixel), independent of the Fourier
transform FDL multiplies by; both are compared after a Gaussian of 1.5 px, which removes the band limit's
ringing at the footprint's edge (FDL's image is the band-limited shape, the kernel its box-filtered one).

Measured relative L2 errors (this test's setting): disk 0.0112, ring (inner 0.5) 0.0163, the triangle mask
0.0178; the ring's and the mask's are larger by their longer edge per area (the ring 1.5x the disk's
perimeter over 0.75x its area).  The tolerance is the disk's own error, measured here, times 2; the ring
differs from the disk by 0.57 and the mask from its point reflection by 1.17.
"""

from __future__ import annotations

import imageio.v3 as iio
import numpy as np
import pytest
from scipy.ndimage import gaussian_filter

import lfbench
from lfbench.ops.aperture import Aperture

N, H, D0, FOCUS, RHO = 5, 48, 1, 5.0, 2.0
RADIUS = (FOCUS - D0) * RHO  # 8 px


@pytest.fixture(scope="module")
def point():
    c = (N - 1) // 2
    views = np.zeros((N, N, H, H, 3), np.float32)
    for i in range(N):
        for j in range(N):
            views[i, j, H // 2 - (i - c) * D0, H // 2 - (j - c) * D0] = 1.0  # at k - (v - o) d0
    return lfbench.LightField(views)


def _render(lf, **aperture):
    img = lfbench.refocus(lf, "fdl", focus=FOCUS, aperture=RHO, layers=(float(D0),), lambdas=(1e-4, 0.0), **aperture)
    return img[..., 0]


def _footprint(ap: Aperture) -> np.ndarray:
    k = ap.kernel(RADIUS, supersample=16)
    h = k.shape[0] // 2
    out = np.zeros((H, H))
    out[H // 2 - h : H // 2 + h + 1, H // 2 - h : H // 2 + h + 1] = k
    return out


def _error(img, expected) -> float:
    a, b = gaussian_filter(img.astype(np.float64), 1.5), gaussian_filter(expected, 1.5)
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


@pytest.fixture(scope="module")
def disk(point):
    img = _render(point)
    err = _error(img, _footprint(Aperture()))
    assert err < 0.015, err  # measured 0.0112
    return img, err


def test_ring_matches_its_footprint_and_differs_from_the_disk(point, disk):
    disk_img, tol = disk[0], 2 * disk[1]
    ring = _render(point, aperture_shape="ring", inner=0.5)
    expected = _footprint(Aperture("ring", inner=0.5))
    assert _error(ring, expected) <= tol
    assert _error(disk_img, expected) > 10 * tol  # the disk is not the ring's footprint (measured 0.5)
    r = np.hypot(*np.mgrid[:H, :H] - H // 2)
    hole, annulus = ring[r <= 0.35 * RADIUS], ring[(r >= 0.6 * RADIUS) & (r <= 0.9 * RADIUS)]
    assert np.abs(hole).max() < 0.1 * annulus.mean() < 0.1 * hole.size  # dark inside the inner radius (4 px)


def test_mask_image_matches_its_footprint_unreflected(point, disk, tmp_path):
    path = tmp_path / "triangle.png"
    iio.imwrite(path, np.tril(np.full((12, 12), 255, np.uint8)))  # lower-left half: not point-symmetric
    img = _render(point, aperture_shape="mask", mask=str(path))
    expected = _footprint(Aperture("mask", mask=str(path)))
    assert _error(img, expected) <= 2 * disk[1]
    assert _error(img, expected[::-1, ::-1]) > 0.5  # the point reflection (the other side of the focal plane)


@pytest.mark.parametrize("kw, name", [
    (dict(inner=0.5), "inner"),  # the disk has no inner radius
    (dict(aperture_shape="ring", inner=1.0), "inner"),
    (dict(aperture_shape="ring", inner="0.5"), "inner"),
    (dict(aperture_shape="ring", inner=True), "inner"),
    (dict(aperture_shape="mask"), "mask"),
    (dict(aperture_shape="mask", mask="no_such_mask.png"), "mask"),
    (dict(aperture_shape="mask", mask=np.ones((4, 4))), "mask"),
    (dict(mask="a.png"), "mask"),  # a mask for the disk
    (dict(aperture_shape="star"), "aperture_shape"),
])
def test_bad_aperture_fields_name_themselves(kw, name):
    from lfbench_methods import fdl

    with pytest.raises(ValueError, match=rf"^{name}\b") as e:
        fdl.FDLParams(**kw)
    assert "\n" not in str(e.value)
