"""Colour pipeline, crop and scores (analytic values)."""

import math

import numpy as np
import pytest

from lfbench.evaluate import metrics


def test_srgb_curve_known_values():
    x = np.array([0.0, 0.0031308, 0.18, 0.5, 1.0])
    # IEC 61966-2-1: 12.92 x below the knee, 1.055 x^(1/2.4) - 0.055 above
    want = [0.0, 0.0404500, 0.4613561, 0.7353570, 1.0]
    np.testing.assert_allclose(metrics.srgb_encode(x), want, atol=1e-6)
    # continuous at the knee
    k = 0.0031308
    assert abs(metrics.srgb_encode(np.array([k - 1e-9]))[0] - metrics.srgb_encode(np.array([k + 1e-9]))[0]) < 1e-6


def test_to_display_clips_and_rejects_bad_input():
    img = np.array([[[-0.5, 0.5, 2.0]]], np.float32)
    out = metrics.to_display(img)
    assert out[0, 0, 0] == 0.0 and out[0, 0, 2] == pytest.approx(1.0, abs=1e-12)
    with pytest.raises(ValueError, match=r"\(H, W, 3\)"):
        metrics.to_display(np.zeros((4, 4)))
    bad = np.zeros((4, 4, 3))
    bad[1, 1, 1] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        metrics.to_display(bad)


def test_psnr_of_a_constant_offset():
    ref = np.full((32, 32, 3), 0.5)
    # MSE = 0.01^2 -> PSNR = 10 log10(1 / 1e-4) = 40 dB with data_range = 1
    assert metrics.psnr(ref, ref + 0.01) == pytest.approx(40.0, abs=1e-9)
    assert metrics.psnr(ref, ref) == math.inf
    assert metrics.ssim(ref, ref) == pytest.approx(1.0)
    with pytest.raises(ValueError, match="same shape"):
        metrics.psnr(ref, ref[1:])


def test_ssim_drops_with_noise():
    rng = np.random.default_rng(0)
    ref = np.broadcast_to(np.linspace(0.2, 0.8, 48)[None, :, None], (48, 48, 3)).copy()
    s_small = metrics.ssim(ref, ref + rng.normal(0, 0.01, ref.shape))
    s_big = metrics.ssim(ref, ref + rng.normal(0, 0.1, ref.shape))
    assert s_big < s_small < 1.0 and s_big < 0.5


def test_border_crop_is_largest_coc_plus_shift():
    # rho_A = 4, d in [-1.3, 1.3], d_F = 0: CoC 5.2 px -> ceil 6 + 1
    assert metrics.border_crop(4.0, 0.0, (-1.3, 1.3)) == 7
    # same physical setup on a grid subsampled by 2: rho 2, d doubled -> same crop
    assert metrics.border_crop(2.0, 0.0, (-2.6, 2.6)) == 7
    # focus at the end of the range: CoC rho |d_min - d_F| plus the shift rho |d_F|
    assert metrics.border_crop(1.0, 2.0, (-2.0, 2.0)) == 4 + 2 + 1
    with pytest.raises(ValueError, match="aperture"):
        metrics.border_crop(0.0, 0.0, (0, 1))
    with pytest.raises(ValueError, match="disparity_range"):
        metrics.border_crop(1.0, 0.0, (1, 0))


def test_crop_and_score_use_the_same_pipeline():
    a = np.zeros((20, 20, 3))
    b = a.copy()
    b[:3] = 1.0  # differs only inside a 3 px border
    assert metrics.score(a, b, 3)[0] == math.inf
    assert metrics.score(a, b, 2)[0] < 20
    with pytest.raises(ValueError, match="leaves nothing"):
        metrics.crop(a, 10)


def test_worst_error_finds_the_one_bad_pixel():
    ref = np.full((24, 24, 3), 0.18, np.float32)
    test = ref.copy()
    test[10, 10, 1] = 1.0  # one channel of one pixel blown out
    want = metrics.srgb_encode(np.array(1.0)) - metrics.srgb_encode(np.array(0.18))
    assert metrics.worst_error(ref, test, 2) == pytest.approx(float(want), abs=1e-7)
    assert metrics.worst_error(ref, test, 11) == 0.0  # cropped away
    assert metrics.psnr(metrics.prepare(ref, 2), metrics.prepare(test, 2)) > 30  # the mean hides it
