"""A run that fails before any case is recorded leaves no new `--out` folder (nor lfbench's marker) behind."""

from __future__ import annotations

import pytest

from lfbench.cli import main
from lfbench.core.outdir import MARKER
from lfbench.evaluate.runner import run_suite

from .test_cli_run import write_suite
from .test_runner import plugins, tiny_suite  # noqa: F401  (registers the test methods)


def _corrupt(folder):
    """Make a saved light field's views unreadable, so loading it fails after the suite is planned."""
    (folder / "views.npy").write_bytes(b"not an array")


def test_a_first_scene_that_cannot_load_leaves_no_new_folder(tmp_path, capsys):
    suite = write_suite(tmp_path)
    _corrupt(tmp_path / "lf_twoplane")
    out = tmp_path / "new" / "out"  # its parent is made for it too
    assert main(["run", str(suite), "--out", str(out), "--no-progress"]) == 2
    assert "could not be prepared" in capsys.readouterr().err
    assert not (tmp_path / "new").exists()


def test_a_folder_that_was_there_is_left_as_it_was(tmp_path):
    suite = tiny_suite(tmp_path)
    _corrupt(tmp_path / "lf_twoplane")
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(ValueError, match="could not be prepared"):
        run_suite(suite, out=empty, progress=False)
    assert empty.is_dir() and list(empty.iterdir()) == []
    mine = tmp_path / "mine"  # a folder of the user's, written into with force
    mine.mkdir()
    (mine / "notes.txt").write_text("keep")
    with pytest.raises(ValueError, match="could not be prepared"):
        run_suite(suite, out=mine, progress=False, force=True)
    assert sorted(p.name for p in mine.iterdir()) == ["notes.txt"]


def test_a_marked_folder_and_one_with_computed_cases_stay(tmp_path):
    suite = tiny_suite(tmp_path)
    _corrupt(tmp_path / "lf_plane")  # the second scene: the first one's cases are computed first
    out = tmp_path / "out"
    with pytest.raises(ValueError, match="could not be prepared"):
        run_suite(suite, out=out, progress=False)
    assert (out / MARKER).is_file() and len(list((out / "cases").glob("*.json"))) == 4  # resumable
    marked = tmp_path / "marked"
    marked.mkdir()
    (marked / MARKER).write_text("an earlier run's\n")
    _corrupt(tmp_path / "lf_twoplane")
    with pytest.raises(ValueError, match="could not be prepared"):
        run_suite(suite, out=marked, progress=False)
    assert (marked / MARKER).read_text() == "an earlier run's\n"
