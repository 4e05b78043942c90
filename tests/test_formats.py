"""Light fields in other tools' folder layouts (lfbench.core.formats): PFM, HCI, Stanford, PNG views, export.

Every format is written from arrays (no downloads) and read back; a textured plane at a known
disparity must come back with the right sign and orientation: refocusing at its disparity gives
the centre view.
"""

from __future__ import annotations

import math
import re

import imageio.v3 as iio
import numpy as np
import pytest

import lfbench
from lfbench.cli import main
from lfbench.core.formats import detect, load_folder
from lfbench.core.formats.export import export
from lfbench.core.formats.pfm import read_pfm, write_pfm
from lfbench.core.geometry import GridGeometry
from lfbench.core.imaging import srgb_encode

from .conftest import plane_lightfield

STEP8 = 1 / 255  # one 8-bit step in sRGB


def _plane(d=2.0, S=5, T=5, H=40, W=48, geometry=True):
    """A plane at integer disparity d (so that SAS at d is exact), with geometry that puts it there."""
    lf = plane_lightfield(S, T, H, W, d=d, seed=7)
    if not geometry:
        return lf
    g = GridGeometry(0.05, 700.0, 4.0)
    depth = g.disparity_to_depth(np.full((S, T, H, W), d))
    return lfbench.LightField(lf.views, geometry=g, disparity=lf.disparity, depth=depth.astype(np.float32),
                              meta={"scene": "plane"})


def _refocus_error(lf, d):
    img = lfbench.refocus(lf, "sas", focus=d, aperture=1.0)
    b = int(math.ceil(abs(d))) + 1  # the views' own border
    return float(np.abs(srgb_encode(img) - srgb_encode(lf.centre))[b:-b, b:-b].max())


# ------------------------------------------------------------------ PFM
def test_pfm_round_trip_and_orientation(tmp_path):
    a = np.arange(12, dtype=np.float32).reshape(3, 4) - 5.5
    write_pfm(tmp_path / "a.pfm", a)
    raw = (tmp_path / "a.pfm").read_bytes()
    assert raw.startswith(b"Pf\n4 3\n-1\n")
    body = np.frombuffer(raw[len(b"Pf\n4 3\n-1\n"):], "<f4").reshape(3, 4)
    assert (body[0] == a[-1]).all()  # rows bottom-up on disk
    assert (read_pfm(tmp_path / "a.pfm") == a).all()
    rgb = np.random.default_rng(0).random((5, 6, 3)).astype(np.float32)
    write_pfm(tmp_path / "c.pfm", rgb)
    assert (read_pfm(tmp_path / "c.pfm") == rgb).all()


def test_pfm_big_endian_and_scale(tmp_path):
    """Positive scale = big-endian (netpbm), samples times |scale| (as the HCI toolkit reads them)."""
    a = np.array([[1.0, 2.0], [3.0, 4.0]], np.float32)
    (tmp_path / "b.pfm").write_bytes(b"Pf\n# a comment\n2 2\n2.0\n" + a[::-1].astype(">f4").tobytes())
    assert (read_pfm(tmp_path / "b.pfm") == 2 * a).all()


@pytest.mark.parametrize("body,match", [
    (b"P6\n2 2\n255\n", "identifier"),
    (b"Pf\n2 x\n-1\n", "width height"),
    (b"Pf\n2 2\n0\n" + bytes(16), "non-zero"),
    (b"Pf\n2 2\n-1\n" + bytes(12), "3 samples|header says"),
])
def test_bad_pfm_names_the_file(tmp_path, body, match):
    (tmp_path / "x.pfm").write_bytes(body)
    with pytest.raises(ValueError, match=match) as e:
        read_pfm(tmp_path / "x.pfm")
    assert "x.pfm" in str(e.value)


# ------------------------------------------------------------------ HCI
def test_hci_export_round_trip(tmp_path):
    lf = _plane(d=2.0)
    export(lf, tmp_path / "hci", format="hci")
    assert (tmp_path / "hci" / "input_Cam000.png").is_file() and (tmp_path / "hci" / "input_Cam024.png").is_file()
    back = lfbench.load(tmp_path / "hci")
    assert back.meta["source_format"] == "hci" and back.grid_shape == (5, 5)
    assert back.geometry.bf == pytest.approx(lf.geometry.bf, rel=1e-9)
    assert back.geometry.focus_distance == pytest.approx(lf.geometry.focus_distance, rel=1e-9)
    assert np.allclose(back.disparity, lf.disparity) and np.allclose(back.depth, lf.depth[2, 2], rtol=1e-6)
    assert back.meta["depth_unit_in_file"] == "metres"
    # 8-bit sRGB: within half a step of the original, in sRGB
    assert np.abs(srgb_encode(back.views) - srgb_encode(lf.views)).max() <= 0.5 * STEP8 + 1e-6
    assert _refocus_error(back, 2.0) <= STEP8  # right sign and orientation: the plane comes back in focus
    assert _refocus_error(back, -2.0) > 20 * STEP8  # (and the wrong sign does not)


def _hand_written_hci(folder, S=3, T=3, H=24, W=32, d=1.0, depth_unit=1000.0):
    """An HCI folder written as the benchmark's toolkit describes it, not by our exporter.

    parameters.cfg with the benchmark's usual fields, and the disparity from the toolkit's
    depth_to_disp: beta / sensor * (1 / Z_mm - 1 / fd_mm) * ..., i.e. d = b f_mm W / s (1/Z - 1/Z_F)
    with b, Z in mm.
    """
    folder.mkdir()
    f_mm, s_mm, b_mm, fd_m = 100.0, 35.0, 90.0, 8.0
    beta = b_mm * f_mm * max(W, H)
    fd = fd_m * 1000.0
    z_mm = 1.0 / (d * s_mm / beta + 1.0 / fd)  # the depth of a plane at disparity d, in mm
    lf = plane_lightfield(S, T, H, W, d=d, seed=3)
    for k in range(S * T):
        iio.imwrite(folder / f"input_Cam{k:03d}.png", np.round(srgb_encode(np.clip(lf.views[k // T, k % T], 0, 1)) * 255).astype(np.uint8))
    (folder / "parameters.cfg").write_text(
        "[intrinsics]\nfocal_length_mm = 100\nimage_resolution_x_px = %d\nimage_resolution_y_px = %d\nsensor_size_mm = 35\n"
        "fstop = 100\n\n[extrinsics]\nnum_cams_x = %d\nnum_cams_y = %d\nbaseline_mm = 90\nfocus_distance_m = 8\n"
        "center_cam_x_m = 0\ncenter_cam_y_m = 0\ncenter_cam_z_m = 0\ncenter_cam_rx_rad = 0\ncenter_cam_ry_rad = 0\n"
        "center_cam_rz_rad = 0\n\n[meta]\ndisp_min = -2\ndisp_max = 2\nscene = handmade\n" % (W, H, T, S))
    disp = beta * fd / s_mm * (1.0 / z_mm - 1.0 / fd) / fd  # the toolkit's formula written out
    write_pfm(folder / "gt_disp_lowres.pfm", np.full((H, W), disp, np.float32))
    write_pfm(folder / "gt_depth_lowres.pfm", np.full((H, W), z_mm / 1000.0 * depth_unit, np.float32))
    return d


@pytest.mark.parametrize("unit,name", [(1.0, "metres"), (1000.0, "millimetres")])
def test_hci_geometry_agrees_with_the_toolkit_formula(tmp_path, unit, name):
    d = _hand_written_hci(tmp_path / "hci", depth_unit=unit)
    lf = lfbench.load(tmp_path / "hci")
    assert lf.meta["depth_unit_in_file"] == name
    assert np.allclose(lf.centre_disparity, d, atol=1e-4)  # the PFM, as written by the toolkit's formula
    assert np.allclose(lf.geometry.depth_to_disparity(lf.depth), d, atol=1e-4)  # our Eq. 2 on its geometry
    assert _refocus_error(lf, d) <= STEP8


def test_hci_per_view_disparity_and_errors(tmp_path):
    lf = _plane(d=1.0, S=3, T=3)
    export(lf, tmp_path / "hci", format="hci")
    assert (tmp_path / "hci" / "gt_disp_lowres_Cam008.pfm").is_file()
    assert lfbench.load(tmp_path / "hci").disparity.shape == (3, 3, 40, 48)
    (tmp_path / "hci" / "input_Cam004.png").unlink()
    with pytest.raises(ValueError, match="missing input_Cam004.png"):
        lfbench.load(tmp_path / "hci")
    export(lf, tmp_path / "h2", format="hci")
    write_pfm(tmp_path / "h2" / "gt_disp_lowres.pfm", np.zeros((10, 10), np.float32))
    with pytest.raises(ValueError, match=r"gt_disp_lowres.pfm: PFM of 10x10"):
        lfbench.load(tmp_path / "h2")


def test_hci_depth_units_are_read_against_the_centre_view_of_an_even_grid(tmp_path):
    """A 4x4 grid's centre view is (1, 1): its depth map is checked against that view's disparity."""
    lf = _plane(d=1.0, S=4, T=4)
    disparity = (1.0 + 0.25 * np.arange(16, dtype=np.float32)).reshape(4, 4, 1, 1) * np.ones((1, 1, 40, 48), np.float32)
    lf = lfbench.LightField(lf.views, geometry=lf.geometry, disparity=disparity,
                            depth=lf.geometry.disparity_to_depth(disparity).astype(np.float32))
    export(lf, tmp_path / "hci", format="hci")
    back = lfbench.load(tmp_path / "hci")
    assert back.centre_index == (1, 1) and back.meta["depth_unit_in_file"] == "metres"
    assert np.allclose(back.centre_disparity, 1.0 + 0.25 * 5) and np.allclose(back.depth, lf.depth[1, 1], rtol=1e-6)


# ----------------------------------------------------------- PNG folders
@pytest.mark.parametrize("pattern,start,desc", [
    ("{i}_{j}.png", 1, "R_C.png"),
    ("{i:02d}_{j:02d}.png", 0, "RR_CC.png"),
    ("{i:02d}{j:02d}.png", 5, "RRCC.png"),
    ("{i:03d}{j:03d}.png", 0, "RRCC.png"),
])
def test_png_layouts(tmp_path, pattern, start, desc):
    lf = _plane(d=1.0, S=3, T=3, geometry=False)
    for i in range(3):
        for j in range(3):
            iio.imwrite(tmp_path / pattern.format(i=i + start, j=j + start),
                        np.round(srgb_encode(np.clip(lf.views[i, j], 0, 1)) * 255).astype(np.uint8))
    det = detect(tmp_path)
    assert det.format == "png" and desc in det.description and f"rows from {start}" in det.description
    back = lfbench.load(tmp_path)
    assert back.grid_shape == (3, 3) and back.disparity is None
    assert "sRGB-decoded" in back.meta["transfer"]
    assert _refocus_error(back, 1.0) <= STEP8


def test_png_16_bit_and_linear(tmp_path):
    lf = _plane(d=1.0, S=3, T=3)
    export(lf, tmp_path / "p16", format="png", bits=16)
    back = lfbench.load(tmp_path / "p16")
    assert np.abs(srgb_encode(back.views) - srgb_encode(lf.views)).max() <= 0.5 / 65535 + 1e-6
    lin = load_folder(tmp_path / "p16", linear=True)  # the same files read as linear: the encoded values
    assert np.allclose(lin.views, srgb_encode(lf.views), atol=1 / 65535)


def test_png_folder_errors(tmp_path):
    a = np.zeros((8, 8, 3), np.uint8)
    for name in ("0_0.png", "0_1.png", "1_0.png"):
        iio.imwrite(tmp_path / name, a)
    with pytest.raises(ValueError, match="row 1, column 1 is missing"):
        lfbench.load(tmp_path)
    iio.imwrite(tmp_path / "1_1.png", np.zeros((8, 9, 3), np.uint8))
    with pytest.raises(ValueError, match="1_1.png: image size 9x8 differs"):
        lfbench.load(tmp_path)
    (tmp_path / "1_1.png").unlink()
    iio.imwrite(tmp_path / "1_3.png", a)
    with pytest.raises(ValueError, match="missing|consecutive"):
        lfbench.load(tmp_path)
    with pytest.raises(ValueError, match="not a light field folder"):
        lfbench.load(tmp_path / ".." / "nothing_here_empty" if False else _empty(tmp_path))


@pytest.mark.parametrize("layout", ["png", "hci", "stanford"])
@pytest.mark.parametrize("damage", ["empty", "signature only", "truncated", "text"])
def test_an_unreadable_view_is_one_value_error_naming_it(tmp_path, layout, damage):
    """Every reader of a view file: an empty, truncated or non-image file is a ValueError naming the file and
    saying a PNG was expected (OpenCV alone raises cv2.error on an empty buffer and returns None on the rest)."""
    lf = _plane(d=1.0, S=2, T=2, H=16, W=16, geometry=layout == "hci")
    if layout == "stanford":
        _stanford(tmp_path / "f", lf)
    else:
        export(lf, tmp_path / "f", format=layout)
    first = sorted(p for p in (tmp_path / "f").iterdir() if p.suffix == ".png")[0]
    good = first.read_bytes()
    first.write_bytes({"empty": b"", "signature only": good[:8], "truncated": good[: len(good) // 2],
                       "text": b"not an image\n"}[damage])
    with pytest.raises(ValueError, match=rf"^{re.escape(str(first))}: .*expected an 8- or 16-bit PNG image$"):
        lfbench.load(tmp_path / "f")


def _empty(tmp_path):
    p = tmp_path / "empty"
    p.mkdir()
    (p / "notes.txt").write_text("x")
    return p


# ---------------------------------------------------------- Stanford names
def _stanford(folder, lf, pitch=(4.2, -3.7), jitter=0.0, seed=0):
    rng = np.random.default_rng(seed)
    folder.mkdir()
    S, T = lf.grid_shape
    for i in range(S):
        for j in range(T):
            y = -800.0 + i * pitch[0] + jitter * rng.standard_normal()
            x = 1000.0 + j * pitch[1] + jitter * rng.standard_normal()
            iio.imwrite(folder / f"out_{i:02d}_{j:02d}_{y:.6f}_{x:.6f}_.png",
                        np.round(srgb_encode(np.clip(lf.views[i, j], 0, 1)) * 255).astype(np.uint8))


def test_stanford_names_grid_and_positions(tmp_path):
    lf = _plane(d=1.0, S=3, T=5, geometry=False)
    _stanford(tmp_path / "s", lf)
    back = lfbench.load(tmp_path / "s")
    assert back.meta["source_format"] == "stanford" and back.grid_shape == (3, 5)
    grid = np.stack(np.meshgrid(np.arange(3), np.arange(5), indexing="ij"), -1)
    assert np.allclose(back.view_coords, grid)  # x falls with the column here: the index sets the order
    assert _refocus_error(back, 1.0) <= STEP8
    _stanford(tmp_path / "j", lf, jitter=0.3)
    coords = lfbench.load(tmp_path / "j").view_coords
    assert not np.allclose(coords, grid) and np.abs(coords - grid).max() < 0.5  # true, irregular offsets kept


def test_stanford_positions_out_of_order_are_refused(tmp_path):
    _plane(d=1.0, S=2, T=3, geometry=False)
    folder = tmp_path / "s"
    folder.mkdir()
    xs = [0.0, 2.0, 1.0]  # column 2 sits between columns 0 and 1
    for i in range(2):
        for j in range(3):
            iio.imwrite(folder / f"out_{i:02d}_{j:02d}_{i * 3.0:.3f}_{xs[j]:.3f}.png", np.zeros((8, 8, 3), np.uint8))
    with pytest.raises(ValueError, match="do not move steadily along the columns"):
        lfbench.load(folder)


# ------------------------------------------------------------------ export
def test_export_refuses_what_it_cannot_write(tmp_path):
    with pytest.raises(ValueError, match="geometry"):
        export(_plane(geometry=False), tmp_path / "x", format="hci")
    user = tmp_path / "mine"
    user.mkdir()
    (user / "thesis.tex").write_text("keep me")
    with pytest.raises(Exception, match="mine"):
        export(_plane(), user, format="png")
    assert (user / "thesis.tex").read_text() == "keep me"


def test_cli_export_and_suite_over_an_hci_export(tmp_path, capsys):
    """`lfbench run` on an HCI export gives the original's dense_sas scores up to 8-bit quantisation."""
    from lfbench.evaluate.runner import run_suite
    from lfbench.evaluate.suite import parse_suite

    from lfbench.evaluate.bench import two_plane_lightfield

    two = two_plane_lightfield(5, 48, 1, seed=2)  # d = -1 and +1: the methods differ from the reference
    g = GridGeometry(0.05, 700.0, 4.0)
    lf = lfbench.LightField(two.views, geometry=g, disparity=two.disparity,
                            depth=g.disparity_to_depth(two.disparity).astype(np.float32))
    lf.save(tmp_path / "orig")
    assert main(["export", str(tmp_path / "orig"), str(tmp_path / "hci"), "--format", "hci"]) == 0
    assert "files (hci" in capsys.readouterr().out
    doc = {"name": "ext", "methods": ["sas", "spatio_angular"], "references": ["dense_sas", "thin_lens"],
           "disparity": ["gt"], "repeats": 1, "warmup": 0,
           "groups": [{"preset": "ext", "alpha_s": [2], "scenes": [{"lightfield": str(tmp_path / "orig"), "name": "orig"},
                                                                  {"lightfield": str(tmp_path / "h*")}]}]}
    df = run_suite(parse_suite(doc), out=tmp_path / "out", progress=False)
    ds = df[df["reference"] == "dense_sas"].set_index(["scene", "method"])["psnr"]
    for m in ("sas", "spatio_angular"):
        assert 20 < ds[("orig", m)] < 80
        assert abs(ds[("orig", m)] - ds[("hci", m)]) < 0.5  # 8-bit views (measured: see the note)
    tl = df[(df["reference"] == "thin_lens")]
    assert tl["psnr"].isna().all() and (tl["status"] == "skipped").all()  # no thin-lens truth in either folder


def test_suite_over_a_folder_without_ground_truth_takes_its_focus_from_the_estimate(tmp_path):
    """PNG views (no geometry, no disparity): d_F from the suite's estimate; GT rows skipped, estimated rows scored."""
    from lfbench.evaluate.runner import SetupError, run_suite
    from lfbench.evaluate.suite import parse_suite
    from lfbench.evaluate.runfolder import RunFolder
    from lfbench.report import build_reports

    lf = _plane(d=1.0, S=5, T=5, H=64, W=64, geometry=False)
    export(lf, tmp_path / "png", format="png")
    doc = {"name": "nogt", "methods": ["sas", "spatio_angular"], "references": ["dense_sas", "thin_lens"],
           "disparity": ["gt", "estimated"], "estimator": "plane_sweep", "repeats": 1, "warmup": 0,
           "groups": [{"preset": "png", "alpha_s": [2], "scenes": [{"lightfield": str(tmp_path / "png"), "name": "png"}]}]}
    df = run_suite(parse_suite(doc), out=tmp_path / "out", progress=False)
    assert set(df["d_range_source"]) == {"estimated:plane_sweep"}
    assert abs(float(df["focus_full"].iloc[0]) - 1.0) < 0.25  # the plane's disparity, from the estimate
    ok = df[(df["status"] == "ok") & (df["reference"] == "dense_sas")]
    assert set(ok["method"]) == {"sas", "spatio_angular"} and set(ok[ok["method"] == "spatio_angular"]["disparity"]) == {"estimated"}
    assert df[df["disparity"] == "gt"]["psnr"].isna().all()
    build_reports(df, tmp_path / "out", run=RunFolder(tmp_path / "out"))
    assert "Without ground truth (png)" in (tmp_path / "out" / "tables.md").read_text()
    doc["disparity"] = ["gt"]
    with pytest.raises(SetupError, match="add \"estimated\""):
        run_suite(parse_suite(doc), out=tmp_path / "out2", progress=False)


def test_a_reversed_axis_is_detected(tmp_path):
    """Rows written bottom-up (the classic mistake): the rows and columns disagree on the disparity's sign."""
    from lfbench.core.formats import OrientationWarning

    lf = _plane(d=1.5, S=5, T=5, H=64, W=64, geometry=False)
    export(lf, tmp_path / "ok", format="png")
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error", OrientationWarning)
        good = lfbench.load(tmp_path / "ok")
    assert good.meta["orientation_check"]["along_row"] == pytest.approx(1.5, abs=0.1)
    assert good.meta["orientation_check"]["along_column"] == pytest.approx(1.5, abs=0.1)
    flipped = lfbench.LightField(lf.views[::-1].copy())
    export(flipped, tmp_path / "flipped", format="png")
    with pytest.warns(OrientationWarning, match="reverse order"):
        lfbench.load(tmp_path / "flipped")
