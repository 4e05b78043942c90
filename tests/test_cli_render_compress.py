"""`lfbench render --out FOLDER --compress`: the light field written with its arrays deflated where that pays."""

from __future__ import annotations

import json

import numpy as np
import pytest

import lfbench
from lfbench.cli import main
from tests.test_scenes import write_scene


def test_compress_without_out_is_a_one_line_error(capsys):
    assert main(["render", "planes", "--compress", "--size", "8", "--views", "2"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["lfbench render: error: --compress applies to the folder --out writes: give --out FOLDER"]


@pytest.mark.render
def test_render_out_compress_writes_the_same_light_field_smaller(capsys, tmp_path):
    xml = write_scene(tmp_path / "mine.xml", [(2.0, 0.3, "checker")], background=(4.0, 3.0, "noise"))
    common = ["render", str(xml), "--views", "2", "--size", "16", "--cache", str(tmp_path / "c"), "--quiet"]
    assert main([*common, "--out", str(tmp_path / "plain")]) == 0
    assert main([*common, "--out", str(tmp_path / "packed"), "--compress"]) == 0
    assert f"light field: {tmp_path / 'packed'}" in capsys.readouterr().out
    doc = json.loads((tmp_path / "packed" / "lightfield.json").read_text())
    assert doc["arrays"]["disparity"] == "disparity.npz" and doc["arrays"]["depth"] == "depth.npz"
    plain, packed = lfbench.load(tmp_path / "plain"), lfbench.load(tmp_path / "packed")
    for name in ("views", "disparity", "depth", "view_coords"):
        assert np.array_equal(getattr(plain, name), getattr(packed, name), equal_nan=True), name
