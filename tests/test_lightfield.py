"""The light-field model: Eq. 2, subsampling, storage round trip, atomic writes, bad input."""

from __future__ import annotations

import os

import numpy as np
import pytest

import lfbench
from lfbench.core.atomic import atomic_dir
from lfbench.core.geometry import GridGeometry
from tests.conftest import plane_lightfield


def test_eq2_round_trip_and_sign():
    g = GridGeometry(baseline=0.05, focal_px=400.0, focus_distance=4.0)
    z = np.array([1.0, 2.0, 4.0, 8.0, np.inf])
    d = g.depth_to_disparity(z)
    # d > 0 nearer than the focal plane, 0 on it, -b f / Z_F at infinity.
    assert d[0] > d[1] > 0 and d[2] == 0 and d[3] < 0
    assert d[4] == pytest.approx(g.disparity_at_infinity)
    np.testing.assert_allclose(g.disparity_to_depth(d[:4]), z[:4], rtol=1e-12)
    # Eq. 2 literally: Z = b f / (d + b f / Z_F)
    np.testing.assert_allclose(z[:4], g.bf / (d[:4] + g.bf / g.focus_distance), rtol=1e-12)


@pytest.mark.parametrize(
    "n, alpha, rows",
    [(9, 2, [0, 2, 4, 6, 8]), (9, 3, [1, 4, 7]), (9, 4, [0, 4, 8]), (17, 8, [0, 8, 16]), (17, 3, [2, 5, 8, 11, 14])],
)
def test_subsample_indices_and_disparity_scale(n, alpha, rows):
    views = np.random.default_rng(0).random((n, n, 4, 4, 3)).astype(np.float32)
    views[..., 0] = np.arange(n)[:, None, None, None]  # red channel encodes the row
    lf = lfbench.LightField.from_arrays(
        views, disparity=np.full((n, n, 4, 4), 0.5), baseline=0.01, focal_px=100, focus_distance=2
    )
    lf.add_reference(0.25, 4.0, np.zeros((4, 4, 3)))
    sub = lf.subsample(alpha)
    assert sub.meta["source_rows"] == rows and sub.meta["source_cols"] == rows
    np.testing.assert_array_equal(sub.views[:, 0, 0, 0, 0], rows)
    assert np.all(sub.disparity == 0.5 * alpha)
    assert sub.disparity_scale == alpha and sub.meta["alpha_s"] == alpha
    assert sub.geometry.baseline == pytest.approx(0.01 * alpha)
    # The centre view is kept and stays the centre.
    np.testing.assert_array_equal(sub.centre, lf.centre)
    # View coordinates are unit-spaced in the new grid, references rescaled.
    assert np.allclose(np.diff(sub.view_coords[:, 0, 0]), 1)
    assert sub.reference(0.25 * alpha, 4.0 / alpha) is not None
    # Subsampling twice composes.
    if alpha == 2:
        sub2 = sub.subsample(2)
        assert sub2.meta["source_rows"] == [0, 4, 8] and sub2.disparity_scale == 4


def test_save_load_round_trip_is_exact(tmp_path):
    lf = plane_lightfield(3, 3, 8, 8, d=0.7, geometry=dict(baseline=0.02, focal_px=50.0, focus_distance=3.0))
    lf.add_reference(0.0, 1.0, np.random.default_rng(1).random((8, 8, 3)), spp=64, noise_psnr=51.2)
    lf.meta["scene"] = "plane"
    lf.save(tmp_path / "lf")
    back = lfbench.load(tmp_path / "lf")
    np.testing.assert_array_equal(back.views, lf.views)
    np.testing.assert_array_equal(back.disparity, lf.disparity)
    np.testing.assert_array_equal(back.references[0].image, lf.references[0].image)
    assert back.references[0].meta == {"spp": 64, "noise_psnr": 51.2}
    assert back.geometry == lf.geometry and back.meta == lf.meta
    np.testing.assert_array_equal(back.view_coords, lf.view_coords)


def test_interrupted_save_leaves_nothing_that_loads(tmp_path):
    target = tmp_path / "lf"
    with pytest.raises(RuntimeError):
        with atomic_dir(target) as tmp:
            (tmp / "views.npy").write_bytes(b"half")
            raise RuntimeError("interrupted")
    assert not target.exists()
    assert os.listdir(tmp_path) == []
    with pytest.raises(FileNotFoundError, match="not a light field"):
        lfbench.load(target)


def test_overwrite_keeps_old_until_new_is_complete(tmp_path):
    a = plane_lightfield(3, 3, 8, 8, d=0.5)
    a.save(tmp_path / "lf")
    b = plane_lightfield(3, 3, 8, 8, d=0.5, seed=3)
    with pytest.raises(RuntimeError):
        with atomic_dir(tmp_path / "lf", marker="lightfield.json"):
            raise RuntimeError
    np.testing.assert_array_equal(lfbench.load(tmp_path / "lf").views, a.views)
    b.save(tmp_path / "lf")
    np.testing.assert_array_equal(lfbench.load(tmp_path / "lf").views, b.views)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(views=np.zeros((3, 3, 4, 4))), r"shape \(S, T, H, W, 3\)"),
        (dict(views=np.zeros((3, 3, 4, 4, 4))), "3 colour channels"),
        (dict(views=np.full((3, 3, 4, 4, 3), np.nan)), "NaN"),
        (dict(views=np.zeros((3, 3, 4, 4, 3)), disparity=np.zeros((4, 5))), "disparity must have shape"),
        (dict(views=np.zeros((3, 3, 4, 4, 3)), baseline=1.0), "missing"),
        (dict(views=np.zeros((3, 3, 4, 4, 3)), depth=np.ones((4, 4))), "needs baseline"),
    ],
)
def test_bad_arrays_name_the_argument(kwargs, match):
    with pytest.raises(ValueError, match=match):
        lfbench.LightField.from_arrays(**kwargs)


def test_depth_only_gives_eq2_disparity():
    z = np.full((3, 3, 4, 4), 2.0)
    lf = lfbench.LightField.from_arrays(np.zeros((3, 3, 4, 4, 3)), depth=z, baseline=0.1, focal_px=100, focus_distance=4)
    assert np.allclose(lf.disparity, 0.1 * 100 / 2 - 0.1 * 100 / 4)


@pytest.mark.parametrize("alpha", [0, -1, 1.5, True])
def test_subsample_rejects_bad_alpha(alpha):
    with pytest.raises(ValueError, match="alpha_s"):
        plane_lightfield(3, 3, 4, 4).subsample(alpha)


def test_save_never_deletes_a_users_folder(tmp_path):
    user = tmp_path / "mine"
    user.mkdir()
    (user / "notes.txt").write_text("keep me")
    with pytest.raises(FileExistsError, match="not written by lfbench"):
        plane_lightfield(3, 3, 4, 4).save(user)
    assert (user / "notes.txt").read_text() == "keep me"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine"]  # no temp folder left behind


def test_failed_final_rename_leaves_no_temp_folder(tmp_path, monkeypatch):
    def boom(*a):
        raise OSError("disk full")

    monkeypatch.setattr(os, "rename", boom)
    with pytest.raises(OSError, match="disk full"):
        plane_lightfield(3, 3, 4, 4).save(tmp_path / "lf")
    assert list(tmp_path.iterdir()) == []


def test_disparity_range_ignores_misses():
    z = np.full((3, 3, 4, 4), 2.0, np.float32)
    z[:, :, 0, 0] = np.inf  # a ray that hit nothing carries d at infinity
    lf = lfbench.LightField.from_arrays(np.zeros((3, 3, 4, 4, 3)), depth=z, baseline=0.1, focal_px=100, focus_distance=4)
    assert lf.centre_disparity.min() == pytest.approx(-2.5)  # -b f / Z_F
    assert lf.disparity_range() == pytest.approx((2.5, 2.5))
    assert lf.subsample(2).disparity_range() == pytest.approx((5.0, 5.0))


@pytest.mark.parametrize("bad", [np.zeros((3, 3, 4, 4, 3), np.uint8), np.zeros((3, 3, 4, 4, 3), np.int32)])
def test_integer_views_are_refused(bad):
    with pytest.raises(ValueError, match="floating-point linear RGB"):
        lfbench.LightField.from_arrays(bad)


def test_zero_depth_is_named():
    with pytest.raises(ValueError, match="depth must be > 0"):
        lfbench.LightField.from_arrays(
            np.zeros((3, 3, 4, 4, 3)), depth=np.zeros((4, 4)), baseline=0.1, focal_px=100, focus_distance=4
        )


def test_the_format_id_on_disk_is_stable(tmp_path):
    """Saved light fields (and the render cache) say format "lfbench.lightfield"; moving code never changes it."""
    import json

    lf = lfbench.LightField.from_arrays(np.zeros((3, 3, 8, 8, 3), np.float32))
    lf.save(tmp_path / "lf")
    assert json.loads((tmp_path / "lf" / "lightfield.json").read_text())["format"] == "lfbench.lightfield"
