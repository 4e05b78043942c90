"""The camera blur (a Gaussian MTF of every rendered image) and the spectral statistic that sets it.

Analytic: the blur's transfer function is the stated MTF at every sigma, it
commutes with an integer-shift shift-and-sum, it leaves the ground truth alone;
a 1/f^2 image's fitted variance is ~0 and rises by sigma^2 under the blur.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.ndimage import gaussian_filter

import lfbench
from lfbench.evaluate.bench import two_plane_lightfield
from lfbench.evaluate.spectrum import matching_blur, sharpness
from lfbench.render.camera import MAX_CAMERA_BLUR, blur_lightfield, check_camera_blur, gaussian_mtf


@pytest.mark.parametrize("sigma", [0.25, 0.7, 1.5])
def test_transfer_function_is_the_gaussian_mtf(sigma):
    """The DFT of the blurred impulse equals exp(-2 pi^2 sigma^2 |w|^2) (a sampled kernel fails at 0.25 px)."""
    n = 256
    d = np.zeros((n, n), np.float32)
    d[n // 2, n // 2] = 1.0
    h = gaussian_mtf(d, sigma).astype(np.float64)
    H = np.abs(np.fft.fft2(np.fft.ifftshift(h)))
    f = np.hypot(np.fft.fftfreq(n)[:, None], np.fft.fftfreq(n)[None, :])
    want = np.exp(-2 * np.pi ** 2 * sigma ** 2 * f ** 2)
    assert np.abs(H - want).max() < 2e-3
    assert h.sum() == pytest.approx(1.0, abs=1e-4)


def test_sampled_kernel_would_not_be_the_mtf():
    """Why the blur is applied in frequency: scipy's sampled Gaussian at 0.25 px is nearly an identity."""
    n = 64
    d = np.zeros((n, n))
    d[n // 2, n // 2] = 1.0
    sampled = gaussian_filter(d, 0.25)
    assert sampled[n // 2, n // 2] > 0.99  # the MTF's impulse response keeps far less at the centre
    assert gaussian_mtf(d, 0.25)[n // 2, n // 2] < 0.85


def test_wide_blur_matches_sampled_gaussian_and_keeps_constants():
    rng = np.random.default_rng(1)
    img = rng.random((96, 80, 3)).astype(np.float32)
    ref = gaussian_filter(img.astype(np.float64), (2.0, 2.0, 0), mode="reflect", truncate=6.0)
    assert np.abs(gaussian_mtf(img, 2.0) - ref).max() < 1e-5
    const = np.full((40, 50, 3), 0.37, np.float32)
    assert np.abs(gaussian_mtf(const, 1.1) - 0.37).max() < 1e-6
    out = gaussian_mtf(img, 0.0)
    assert np.array_equal(out, img) and out is not img


@pytest.mark.parametrize("bad", [-0.1, math.nan, math.inf, True, "1", None, MAX_CAMERA_BLUR + 1])
def test_bad_blur_is_refused_by_name(bad):
    with pytest.raises(ValueError, match="camera_blur must be a Gaussian sigma in px"):
        check_camera_blur(bad)


def test_blur_commutes_with_integer_shift_and_sum():
    """dense_sas of the blurred views = the blurred dense_sas of the sharp ones (integer shifts, interior)."""
    lf = two_plane_lightfield(5, 64)
    sigma = 0.9
    blurred = blur_lightfield(lf, sigma, cache_key="k")
    a = lfbench.refocus(blurred, "sas", focus=1.0, aperture=2.0)
    b = gaussian_mtf(lfbench.refocus(lf, "sas", focus=1.0, aperture=2.0), sigma)
    m = 12  # away from the borders (shifts of 2 px, mirrored borders)
    assert np.abs(a - b)[m:-m, m:-m].max() < 1e-5


def test_blurred_lightfield_keeps_ground_truth_and_records_itself():
    lf = two_plane_lightfield(3, 32)
    lf.add_reference(0.0, 1.0, lf.centre.copy(), seed=3)
    lf.meta["cache_key"] = "sharp"
    out = blur_lightfield(lf, 0.7, cache_key="blurred")
    assert np.array_equal(out.disparity, lf.disparity)
    assert out.meta["camera_blur_px"] == 0.7
    assert (out.meta["cache_key"], out.meta["sharp_cache_key"]) == ("blurred", "sharp")
    assert np.allclose(out.references[0].image, gaussian_mtf(lf.centre, 0.7))
    assert out.references[0].meta["camera_blur_px"] == 0.7 and out.references[0].meta["seed"] == 3
    assert np.array_equal(out.views[1, 2], gaussian_mtf(lf.views[1, 2], 0.7))
    assert not np.array_equal(out.views, lf.views)  # the sharp light field is untouched
    assert blur_lightfield(lf, 0.0) is lf


def _one_over_f(n=256, seed=0):
    """A random-phase image with power exactly 1/f^2 (the natural-image law), scaled into [0.1, 0.9]."""
    rng = np.random.default_rng(seed)
    f = np.hypot(np.fft.fftfreq(n)[:, None], np.fft.fftfreq(n)[None, :])
    amp = np.where(f > 0, 1.0 / np.maximum(f, 1e-9), 0.0)
    img = np.real(np.fft.ifft2(amp * np.exp(2j * np.pi * rng.random((n, n)))))
    return 0.1 + 0.8 * (img - img.min()) / np.ptp(img)


def test_sharpness_fit_on_a_one_over_f_image():
    """Power 1/f^2: slope ~2 and effective variance ~0; the blur adds sigma^2 to it (within the fit's noise)."""
    img = _one_over_f()
    s0 = sharpness(img, encoded=True)
    assert s0.slope == pytest.approx(2.0, abs=0.15)
    assert abs(s0.s2) < 0.03
    for sigma in (0.5, 0.8):
        s = sharpness(gaussian_mtf(img, sigma), encoded=True)
        assert s.s2 - s0.s2 == pytest.approx(sigma ** 2, abs=0.06)
    assert sharpness(gaussian_mtf(img, 1.0), encoded=True).high_fraction < s0.high_fraction / 10


def test_matching_blur_rule():
    assert matching_blur([0.05, 0.07, 0.5], [0.1, 0.2, 0.3]) == pytest.approx(math.sqrt(0.2 - 0.07))
    assert matching_blur([0.4], [0.1, 0.2]) == 0.0  # sharper photos: no blur, never a negative variance
    with pytest.raises(ValueError):
        matching_blur([], [0.1])
    with pytest.raises(ValueError, match="no sharpness"):
        sharpness(np.full((32, 32), 0.5), encoded=True)


@pytest.mark.render
def test_render_with_camera_blur_derives_from_the_one_sharp_render(tmp_path):
    from lfbench.render.grid import RenderArgumentError, RenderOptions, cache_key, render_lightfield
    from tests.test_scenes import write_scene, write_sidecar

    xml = write_scene(tmp_path / "plane.xml", [(3.0, 1.5, "gravel")])
    write_sidecar(tmp_path / "plane.toml", purpose="test plane", views=3, size=48, baseline=0.02,
                  focus_distance=3.0, fov=40.0)
    cache = tmp_path / "cache"
    options = RenderOptions(cache_dir=cache, progress=False)
    sharp = render_lightfield(xml, references=[(0.0, 1.0)], options=options)
    blurred = render_lightfield(xml, references=[(0.0, 1.0)], camera_blur=0.7, options=options)
    assert blurred.meta["cache_hit"] and len(list((cache / "lightfields").iterdir())) == 1
    assert np.array_equal(blurred.views[0, 1], gaussian_mtf(sharp.views[0, 1], 0.7))
    assert np.array_equal(blurred.references[0].image, gaussian_mtf(sharp.references[0].image, 0.7))
    assert np.array_equal(blurred.disparity, sharp.disparity)
    assert sharp.meta["camera_blur_px"] == 0.0 and blurred.meta["camera_blur_px"] == 0.7
    assert sharp.meta["cache_key"] == cache_key(xml) == cache_key(xml, camera_blur=0.0)
    assert blurred.meta["cache_key"] == cache_key(xml, camera_blur=0.7) != sharp.meta["cache_key"]
    with pytest.raises(RenderArgumentError, match="^camera_blur must be"):
        render_lightfield(xml, camera_blur=-1.0, options=options)


def test_scene_key_takes_the_blur_and_keeps_sharp_keys(tmp_path):
    from dataclasses import replace

    from lfbench.evaluate.runner import scene_key
    from lfbench.evaluate.suite import load_suite

    suite = load_suite("sharpness")
    sc = suite.groups[0].scenes[0]
    k0, k07 = scene_key(suite, 0, sc), scene_key(suite, 1, sc)
    assert k0 != k07
    # a group at blur 0 has the key it had before the blur existed: no camera_blur entry at all
    g = suite.groups[0]
    assert scene_key(replace(suite, groups=(replace(g, camera_blur=0.0),)), 0, sc) == k0


def test_sharpness_report_ranks_methods_per_blur(tmp_path):
    import pandas as pd

    from lfbench.report.sharpness import write_sharpness

    rows = []
    # SAS wins when sharp content is blurred away, the filter wins on sharp content: the ranking flips
    table = {("sas", 0.0): 40.0, ("spatio_angular_paper", 0.0): 43.0, ("sas", 1.5): 50.0,
             ("spatio_angular_paper", 1.5): 47.0}
    for (m, b), v in table.items():
        for scene in ("a", "b"):
            rows.append({"suite": "s", "preset": f"hci-blur{b:g}", "render_preset": "hci", "camera_blur": b,
                         "scene": scene, "method": m, "alpha_s": 2, "disparity": "none" if m == "sas" else "gt",
                         "reference": "thin_lens", "psnr": v, "ssim": 0.9, "seconds": 0.1, "status": "ok"})
    paths = write_sharpness(pd.DataFrame(rows), tmp_path)
    text = (tmp_path / "sharpness.md").read_text()
    assert [p.name for p in paths] == ["sharpness.md", "sharpness.png"]
    assert "| SAS (`sas`) | 40.00 (2) | 50.00 (1) |" in text
    assert "| Ours (paper) - GT (`spatio_angular_paper`) | 43.00 (1) | 47.00 (2) |" in text
    assert "Median s2 of the photographs" in text
    assert write_sharpness(pd.DataFrame(rows).query("camera_blur == 0"), tmp_path / "one") == []
    # the paper report's claims.md reads a sharpness run beside it and says at which blur each claim holds
    from lfbench.report import _sibling_sharpness, build_reports

    df = pd.DataFrame(rows)
    (tmp_path / "reports" / "sharpness").mkdir(parents=True)
    df.to_csv(tmp_path / "reports" / "sharpness" / "results.csv", index=False)
    main = df[df["camera_blur"] == 0].assign(preset="hci")
    build_reports(main, tmp_path / "reports" / "paper")
    claims = (tmp_path / "reports" / "paper" / "claims.md").read_text()
    assert "## At other camera blurs" in claims
    # 43 > 40 sharp; 47 < 50 blurred: on the means (one scene: no interval, so INCONCLUSIVE over scenes)
    assert ("| `sparsest` | paper | hci, alpha_s=2, thin_lens | INCONCLUSIVE (means: PASS) | INCONCLUSIVE (means: FAIL) |"
            in claims)
    assert _sibling_sharpness(tmp_path / "reports" / "sharpness") is None
