"""Sub-pixel shifts (Eq. 9) and aperture shapes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lfbench.ops.aperture import Aperture
from lfbench.ops.shift import INTERPOLATIONS, sample_shifted


def smooth(H=64, W=64):
    y, x = np.mgrid[0:H, 0:W]
    return (np.sin(x / 5.0) * np.cos(y / 7.0)).astype(np.float32), y, x


@pytest.mark.parametrize("interp", INTERPOLATIONS)
def test_integer_shift_is_exact(interp):
    img = np.random.default_rng(0).random((16, 20, 3)).astype(np.float32)
    out = sample_shifted(img, 2, -3, interpolation=interp)
    np.testing.assert_array_equal(out[:-2, 3:], img[2:, :-3])


@pytest.mark.parametrize("interp, tol", [("bilinear", 0.01), ("bicubic", 1e-3), ("fourier", 0.03)])
def test_fractional_shift_samples_at_k_plus_dy(interp, tol):
    img, y, x = smooth()
    out = sample_shifted(img, 1.3, -2.7, interpolation=interp)
    truth = np.sin((x - 2.7) / 5.0) * np.cos((y + 1.3) / 7.0)
    assert np.abs(out - truth)[8:-8, 8:-8].max() < tol


def test_fourier_shift_is_exact_for_band_limited_periodic_content():
    H = W = 64
    y, x = np.mgrid[0:H, 0:W]
    img = np.cos(2 * np.pi * 3 * x / W) + np.sin(2 * np.pi * 5 * y / H)
    out = sample_shifted(img, 0.4, 0.25, interpolation="fourier", border="reflect")
    truth = np.cos(2 * np.pi * 3 * (x + 0.25) / W) + np.sin(2 * np.pi * 5 * (y + 0.4) / H)
    assert np.abs(out - truth)[12:-12, 12:-12].max() < 0.02


def test_border_policies():
    img = np.ones((8, 8), np.float32)
    assert np.all(sample_shifted(img, 0, 2.5, border="edge") == 1)
    z = sample_shifted(img, 0, 2.5, border="zero")
    assert np.all(z[:, -2:] == 0) and np.all(z[:, :5] == 1)


def test_bad_shift_arguments():
    with pytest.raises(ValueError, match="interpolation"):
        sample_shifted(np.zeros((4, 4)), 0.5, 0, interpolation="lanczos")
    with pytest.raises(ValueError, match="border"):
        sample_shifted(np.zeros((4, 4)), 0.5, 0, border="wrap")
    with pytest.raises(ValueError, match="finite"):
        sample_shifted(np.zeros((4, 4)), np.nan, 0)


@pytest.mark.parametrize("ap", [Aperture(), Aperture("square"), Aperture("polygon", blades=6), Aperture("polygon", blades=5, rotation=0.3)])
def test_coverage_mass_matches_area(ap):
    r = 7.3
    assert ap.coverage(r, supersample=16).sum() == pytest.approx(ap.area(r), rel=5e-3)
    assert ap.kernel(r).sum() == pytest.approx(1.0)


def test_polygon_vertex_points_up_and_contains():
    ap = Aperture("polygon", blades=6)
    assert ap.contains(-0.999, 0.0, 1.0)  # vertex up (dy < 0 is up)
    assert not ap.contains(0.0, 0.999, 1.0)  # flat side at the right: apothem cos(30deg)
    assert ap.contains(0.0, math.cos(math.pi / 6) - 1e-6, 1.0)


def test_bad_aperture():
    with pytest.raises(ValueError, match="shape"):
        Aperture("star")
    with pytest.raises(ValueError, match="blades"):
        Aperture("polygon", blades=2)


def test_shift_is_bounded_before_the_padded_copy():
    """A shift of 1e9 px would pad the image by 1e9 rows; up to 4 image sizes is allowed (and exact for edge)."""
    img = np.random.default_rng(0).random((8, 12, 3)).astype(np.float32)
    for dy, dx in ((1e9, 0.0), (0.0, -49.0), (math.nan, 0.0)):
        with pytest.raises(ValueError, match=r"sample_shifted: the shift \(dy, dx\)"):
            sample_shifted(img, dy, dx)
    far = sample_shifted(img, 0.0, -48.0)  # 4 x 12 px: every sample takes the left edge
    np.testing.assert_array_equal(far, np.broadcast_to(img[:, :1], img.shape))


@pytest.mark.parametrize("border", ["edge", "zero", "reflect"])
def test_opencv_bilinear_matches_the_numpy_reference(border):
    """The default backend (cv2.warpAffine) against the numpy taps: max abs diff <= 1e-4.

    OpenCV 4.x quantised the bilinear weights to 1/32 px (errors ~1e-2 on this texture): this test catches it.
    """
    from lfbench.ops.shift import sample_shifted

    rng = np.random.default_rng(7)
    img = rng.random((64, 80, 3)).astype(np.float32)
    for dy, dx in [*rng.uniform(-30, 30, (12, 2)), (0.5, 0.0), (0.0, -0.25), (0.41, 0.82)]:
        a = sample_shifted(img, dy, dx, border=border)
        b = sample_shifted(img, dy, dx, border=border, backend="numpy")
        assert np.abs(a - b).max() <= 1e-4, (dy, dx)
    gray = img[..., 0]
    assert np.abs(sample_shifted(gray, 0.3, -0.7, border=border)
                  - sample_shifted(gray, 0.3, -0.7, border=border, backend="numpy")).max() <= 1e-4
    with pytest.raises(ValueError, match="backend"):
        sample_shifted(img, 0.5, 0.5, backend="cuda")
