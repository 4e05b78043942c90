"""The compressed light-field folder (lfbench.core.folder.write_folder(..., compress=True)): lossless, read back
as the .npy folders are, sha256-checked, and refused with one ValueError naming the file when damaged.

Arrays that deflate by 20 % or more (a smooth field, a disparity map of two values) become .npz, the others
(float32 noise: every mantissa bit random, zlib saves about 8 %) stay .npy.
"""

from __future__ import annotations

import json
import zipfile

import numpy as np
import pytest

import lfbench
from lfbench.core.fields import Reference
from lfbench.core.folder import MIN_SAVING, deflates, read_folder, verify_folder, write_folder
from lfbench.core.geometry import GridGeometry

S, T, H, W = 3, 3, 24, 32


def _arrays(noisy: bool):
    rng = np.random.default_rng(3)
    y, x = np.mgrid[:H, :W]
    smooth = np.broadcast_to((np.sin(x / 5.0) * np.cos(y / 7.0) * 0.25 + 0.5)[..., None], (S, T, H, W, 3))
    views = rng.random((S, T, H, W, 3), dtype=np.float32) if noisy else np.round(smooth * 255).astype(np.float32) / 255
    disparity = np.where(x > W / 2, 1.5, -0.5).astype(np.float32)
    coords = np.stack(np.meshgrid(np.arange(S), np.arange(T), indexing="ij"), -1).astype(np.float64)
    return {"views": np.ascontiguousarray(views), "view_coords": coords,
            "disparity": np.broadcast_to(disparity, (S, T, H, W)).copy()}


@pytest.mark.parametrize("noisy", [False, True])
def test_compressed_folder_round_trips_bit_for_bit(tmp_path, noisy):
    arrays = _arrays(noisy)
    refs = [Reference(0.5, 1.0, arrays["views"][1, 1] * 0.5, {"renderer": "test"})]
    g = GridGeometry(0.05, 300.0, 2.0)
    plain = write_folder(tmp_path / "plain", arrays, refs, g, {"scene": "x"})
    packed = write_folder(tmp_path / "packed", arrays, refs, g, {"scene": "x"}, compress=True)
    doc = json.loads((packed / "lightfield.json").read_text())
    want_views = "views.npy" if noisy else "views.npz"
    assert doc["arrays"] == {"views": want_views, "view_coords": "view_coords.npz", "disparity": "disparity.npz"}
    assert doc["version"] == 2 and json.loads((plain / "lightfield.json").read_text())["version"] == 1
    assert sorted(doc["sha256"]) == sorted([*doc["arrays"].values(), doc["references"][0]["file"]])
    for folder in (plain, packed):
        back = read_folder(folder)
        for name, a in arrays.items():
            assert back.arrays[name].dtype == a.dtype and np.array_equal(back.arrays[name], a)
        assert np.array_equal(back.references[0].image, refs[0].image)
        assert verify_folder(folder) is None
    size = lambda f: f.stat().st_size  # noqa: E731
    assert size(packed / "disparity.npz") < 0.1 * size(plain / "disparity.npy")  # two values: always deflated
    if noisy:  # stored as they were
        assert (packed / "views.npy").read_bytes() == (plain / "views.npy").read_bytes()
    else:
        assert size(packed / "views.npz") < 0.5 * size(plain / "views.npy")
    lf = lfbench.load(packed)
    assert np.array_equal(lf.views, arrays["views"]) and lf.geometry == g
    with zipfile.ZipFile(packed / "disparity.npz") as z:  # an ordinary .npz: numpy reads it by the array's name
        assert z.namelist() == ["disparity.npy"]
    assert np.array_equal(np.load(packed / "disparity.npz")["disparity"], arrays["disparity"])


def test_deflates_measures_the_saving():
    rng = np.random.default_rng(0)
    assert not deflates(rng.random(2**16, dtype=np.float32))  # zlib saves ~8 % of uniform float32
    assert deflates(np.zeros(2**16, np.float32)) and not deflates(np.zeros(0, np.float32))
    # float16 mantissas packed into float32: half the bytes are zero, the rest random
    half = rng.random(2**16).astype(np.float16).astype(np.float32)
    assert deflates(half) and MIN_SAVING == 0.2


def test_an_altered_compressed_array_is_caught(tmp_path):
    arrays = _arrays(False)
    folder = write_folder(tmp_path / "lf", arrays, [], None, {}, compress=True)
    path = folder / "views.npz"
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0xFF
    path.write_bytes(bytes(data))
    assert "views.npz is altered or truncated" in verify_folder(folder)
    with pytest.raises(ValueError, match=r"arrays.views -> views.npz is not readable .*expected a .npz archive of one "
                                         r"\.npy array"):
        lfbench.load(folder)  # the deflated stream's CRC (or the stream itself) fails as it is read


@pytest.mark.parametrize("damage, match", [
    ("truncated", "not readable"),
    ("two members", r"holds 2 member\(s\)"),
    ("a text member", r"holds 1 member\(s\) \['notes.txt'\]"),
    ("short header", "truncated"),
    ("bomb", "claims"),
])
def test_damaged_npz_is_one_value_error_naming_the_file(tmp_path, damage, match):
    arrays = _arrays(False)
    folder = write_folder(tmp_path / "lf", arrays, [], None, {}, compress=True)
    path = folder / "disparity.npz"
    if damage == "truncated":
        path.write_bytes(path.read_bytes()[:-40])
    else:
        path.unlink()
        with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
            if damage == "two members":
                z.writestr("disparity.npy", b"")
                z.writestr("extra.npy", b"")
            elif damage == "a text member":
                z.writestr("notes.txt", "x")
            elif damage == "short header":  # a header promising 10^6 values, 4 bytes of data
                z.writestr("disparity.npy", _npy_header((1000, 1000)) + b"\0" * 4)
            else:  # a member that says it inflates to 10 GB
                z.writestr("disparity.npy", b"\0" * 64)
        if damage == "bomb":
            _claim_size(path, 10**10)
    with pytest.raises(ValueError, match=rf"arrays.disparity -> disparity.npz .*{match}") as e:
        lfbench.load(folder)
    assert "\n" not in str(e.value)


def _npy_header(shape) -> bytes:
    import io

    f = io.BytesIO()
    np.lib.format.write_array_header_1_0(f, {"descr": "<f4", "fortran_order": False, "shape": shape})
    return f.getvalue()


def _claim_size(path, size: int) -> None:
    """Rewrite the uncompressed size in the zip's central directory (what zipfile trusts) to `size`."""
    data = bytearray(path.read_bytes())
    at = data.rfind(b"PK\x01\x02")
    data[at + 24 : at + 28] = (0xFFFFFFFF if size >= 2**32 else size).to_bytes(4, "little")
    if size >= 2**32:  # zip64: the real size goes in the extra field
        name_len = int.from_bytes(data[at + 28 : at + 30], "little")
        extra = b"\x01\x00\x08\x00" + size.to_bytes(8, "little")
        data[at + 30 : at + 32] = len(extra).to_bytes(2, "little")
        data[at + 46 + name_len : at + 46 + name_len] = extra
        end = data.rfind(b"PK\x05\x06")
        cd_size = int.from_bytes(data[end + 12 : end + 16], "little") + len(extra)
        data[end + 12 : end + 16] = cd_size.to_bytes(4, "little")
    path.write_bytes(bytes(data))


def test_old_uncompressed_folders_read_unchanged(tmp_path):
    arrays = _arrays(False)
    folder = write_folder(tmp_path / "lf", arrays, [], None, {})
    assert sorted(p.name for p in folder.iterdir()) == ["disparity.npy", "lightfield.json", "view_coords.npy", "views.npy"]
    assert np.array_equal(lfbench.load(folder).views, arrays["views"])
    with pytest.raises(ValueError, match="compress must be True or False"):
        write_folder(tmp_path / "x", arrays, [], None, {}, compress="yes")
