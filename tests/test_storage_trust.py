"""Hostile storage: corrupt light-field folders, killed writers, permissions, output folders."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import lfbench
from lfbench.core import atomic
from lfbench.core.atomic import atomic_file, remove_orphans
from lfbench.core.outdir import MARKER, claim_output_dir, safe_name
from tests.conftest import plane_lightfield

REPO = Path(__file__).resolve().parents[1]


# --------------------------------------------------------------- corrupt folders
@pytest.fixture
def lf_dir(tmp_path):
    """A valid saved light field with every optional part: geometry, disparity, depth (with misses), a reference."""
    lf = plane_lightfield(3, 3, 6, 6, d=0.5, geometry=dict(baseline=0.02, focal_px=50.0, focus_distance=3.0))
    z = np.full((3, 3, 6, 6), 2.0, np.float32)
    z[:, :, 0, 0] = np.inf
    lf = lfbench.LightField(lf.views, geometry=lf.geometry, disparity=lf.disparity, depth=z)
    lf.add_reference(0.5, 1.0, np.random.default_rng(0).random((6, 6, 3)))
    return lf.save(tmp_path / "lf")


def _edit_json(folder: Path, edit) -> None:
    path = folder / "lightfield.json"
    doc = json.loads(path.read_text())
    edit(doc)
    path.write_text(json.dumps(doc))


def _refused(folder: Path, *needles: str, exc=ValueError) -> str:
    with pytest.raises(exc) as info:
        lfbench.load(folder)
    assert type(info.value) is exc
    msg = str(info.value)
    assert "\n" not in msg and str(folder) in msg, msg
    for n in needles:
        assert n in msg, (n, msg)
    # raised by lfbench with the file named, not escaping from numpy or json
    raised_in = Path(str(info.traceback[-1].path))
    assert raised_in.parent == REPO / "lfbench" / "core" and raised_in.name in ("folder.py", "lightfield.py"), raised_in
    return msg


def test_the_fixture_loads(lf_dir):
    lf = lfbench.load(lf_dir)
    assert np.isinf(lf.depth).any() and lf.references and lf.geometry is not None


@pytest.mark.parametrize(
    "content, needle",
    [
        (b"", "empty (0 bytes)"),
        ("truncate", "truncated"),
        ("huge", "truncated"),  # a header promising terabytes must not be allocated
        (b"not an npy file at all", "not a readable .npy"),
        ("npz", "views.npy of shape (3,)"),  # read as the compressed form it is, then refused by its shape
        ("object", "not a readable .npy"),
    ],
)
def test_broken_npy_names_file_and_field(lf_dir, content, needle):
    path = lf_dir / "views.npy"
    good = path.read_bytes()
    if content == "truncate":
        content = good[: len(good) // 2]
    elif content == "huge":
        hdr = {"descr": "<f4", "fortran_order": False, "shape": (100000, 100000, 100, 3)}
        with open(path, "wb") as f:
            np.lib.format.write_array_header_1_0(f, hdr)
            f.write(b"\0" * 64)
        content = None
    elif content == "npz":
        np.savez(lf_dir / "x.npz", a=np.zeros(3))
        content = (lf_dir / "x.npz").read_bytes()
    elif content == "object":
        np.save(path, np.array([{"a": 1}], dtype=object), allow_pickle=True)
        content = None
    if content is not None:
        path.write_bytes(content)
    _refused(lf_dir, "arrays.views -> views.npy", needle)


@pytest.mark.parametrize("text, needle", [("{not json", "not valid JSON"), (b"\xff\xfe{}", "not UTF-8"),
                                          ("[1, 2]", "expected a JSON object"), ("[" * 100000, "not valid JSON")])
def test_lightfield_json_that_is_not_json(lf_dir, text, needle):
    p = lf_dir / "lightfield.json"
    p.write_bytes(text if isinstance(text, bytes) else text.encode())
    _refused(lf_dir, needle)


@pytest.mark.parametrize(
    "edit, needles",
    [
        (lambda d: d.update(arrays=["views.npy"]), ["arrays: expected an object"]),
        (lambda d: d["arrays"].pop("views"), ['no "views"']),
        (lambda d: d["arrays"].update(views=3), ["arrays.views: expected a file name"]),
        (lambda d: d["arrays"].update(extra="views.npy"), ["arrays.extra: unknown array"]),
        (lambda d: d.update(geometry=[1, 2, 3]), ["geometry: expected an object"]),
        (lambda d: d.update(geometry="big"), ["geometry: expected an object"]),
        (lambda d: d["geometry"].pop("focal_px"), ["geometry: missing focal_px"]),
        (lambda d: d["geometry"].update(baseline="0.1"), ["geometry: baseline must be a number"]),
        (lambda d: d["geometry"].update(baseline=-1), ["geometry: baseline must be a finite number > 0"]),
        (lambda d: d.update(references={"0": {}}), ["references: expected a list"]),
        (lambda d: d["references"].append(5), ["references[1]: expected an object"]),
        (lambda d: d["references"][0].pop("focus"), ["references[0]: missing focus"]),
        (lambda d: d["references"][0].pop("aperture"), ["references[0]: missing aperture"]),
        (lambda d: d["references"][0].pop("file"), ["references[0]: missing file"]),
        (lambda d: d["references"][0].update(focus="near"), ["references[0].focus: expected a finite number"]),
        (lambda d: d["references"][0].update(focus=True), ["references[0].focus: expected a finite number"]),
        (lambda d: d["references"][0].update(aperture=float("nan")), ["references[0].aperture: expected a finite"]),
        (lambda d: d["references"][0].update(aperture=float("inf")), ["references[0].aperture: expected a finite"]),
        (lambda d: d["references"][0].update(file=None), ["references[0].file: expected a file name"]),
        (lambda d: d["references"][0].update(meta=[1]), ["references[0].meta: expected an object"]),
        (lambda d: d.update(meta="x"), ["meta: expected an object"]),
        (lambda d: d.update(version="1"), ["version: expected an integer"]),
        (lambda d: d.update(shape=[3, 3, 6, 6]), ["shape: expected a list of 5 integers"]),
        (lambda d: d.update(shape=[3, 3, 6, 7, 3]), ["shape [3, 3, 6, 7, 3] disagrees with arrays.views", "(3, 3, 6, 6, 3)"]),
    ],
)
def test_lightfield_json_of_the_wrong_structure(lf_dir, edit, needles):
    _edit_json(lf_dir, edit)
    _refused(lf_dir, "lightfield.json", *needles)


@pytest.mark.parametrize("field", ["views", "reference"])
@pytest.mark.parametrize("where", ["../../x.npy", "/etc/passwd", "symlink"])
def test_files_outside_the_folder_are_refused(lf_dir, tmp_path, field, where):
    outside = tmp_path / "x.npy"  # == lf_dir / "../x.npy": a valid array a plain load would accept
    np.save(outside, np.load(lf_dir / ("views.npy" if field == "views" else "reference_000.npy")))
    (tmp_path / "sub").mkdir()
    lf_dir2 = tmp_path / "sub" / "lf"
    lf_dir.rename(lf_dir2)  # now ../../x.npy from lf_dir2 is tmp_path/x.npy
    rel = where
    if where == "symlink":
        rel = "link.npy"
        (lf_dir2 / rel).symlink_to(outside)

    def edit(d):
        if field == "views":
            d["arrays"]["views"] = rel
        else:
            d["references"][0]["file"] = rel

    _edit_json(lf_dir2, edit)
    label = f"arrays.views -> {rel}" if field == "views" else f"references[0].file -> {rel}"
    _refused(lf_dir2, label, "points outside the folder")


def test_symlink_inside_the_folder_is_fine(lf_dir):
    (lf_dir / "views.npy").rename(lf_dir / "data.npy")
    (lf_dir / "views.npy").symlink_to("data.npy")
    assert lfbench.load(lf_dir).views.shape == (3, 3, 6, 6, 3)


def test_missing_array_file_is_file_not_found(lf_dir):
    (lf_dir / "disparity.npy").unlink()
    _refused(lf_dir, "arrays.disparity -> disparity.npy does not exist", exc=FileNotFoundError)


def _put(folder: Path, name: str, a) -> None:
    np.save(folder / name, np.asarray(a), allow_pickle=False)


def _coords(S=3, T=3):
    return np.stack(np.meshgrid(np.arange(S, dtype=float), np.arange(T, dtype=float), indexing="ij"), -1)


@pytest.mark.parametrize(
    "name, make, needles",
    [
        ("views.npy", lambda: np.zeros((3, 3, 6, 6)), ["arrays.views -> views.npy", "shape (S, T, H, W, 3)"]),
        ("views.npy", lambda: np.zeros((3, 3, 6, 6, 3), np.uint8), ["arrays.views", "floating-point"]),
        ("views.npy", lambda: np.full((3, 3, 6, 6, 3), np.inf, np.float32), ["arrays.views", "NaN or Inf"]),
        ("views.npy", lambda: np.array(["a"] * 5), ["arrays.views", "shape (S, T, H, W, 3)"]),
        ("disparity.npy", lambda: np.zeros((6, 5), np.float32), ["arrays.disparity -> disparity.npy", "must have shape"]),
        ("disparity.npy", lambda: np.full((6, 6), np.nan, np.float32), ["arrays.disparity", "NaN or Inf"]),
        ("disparity.npy", lambda: np.full((6, 6), np.inf, np.float32), ["arrays.disparity", "NaN or Inf"]),
        ("disparity.npy", lambda: np.zeros((6, 6), bool), ["arrays.disparity", "must be numeric"]),
        ("depth.npy", lambda: np.ones((3, 6, 6), np.float32), ["arrays.depth -> depth.npy", "must have shape"]),
        ("depth.npy", lambda: np.full((6, 6), np.nan, np.float32), ["arrays.depth", "> 0"]),
        ("depth.npy", lambda: np.full((6, 6), -np.inf, np.float32), ["arrays.depth", "> 0"]),
        ("view_coords.npy", lambda: np.where(_coords() == 1, np.nan, _coords()), ["arrays.view_coords", "NaN"]),
        ("view_coords.npy", lambda: _coords()[::-1], ["arrays.view_coords", "grid order"]),
        ("view_coords.npy", lambda: _coords()[:, ::-1], ["arrays.view_coords", "larger column coordinate"]),
        ("view_coords.npy", lambda: np.zeros((3, 3, 2)), ["arrays.view_coords", "grid order"]),
        ("view_coords.npy", lambda: np.zeros((3, 3)), ["arrays.view_coords", "must have shape (3, 3, 2)"]),
        ("reference_000.npy", lambda: np.zeros((6, 6), np.float32), ["references[0].file -> reference_000.npy",
                                                                       "must have shape (6, 6, 3)"]),
        ("reference_000.npy", lambda: np.full((6, 6, 3), np.nan, np.float32), ["references[0].file", "NaN or Inf"]),
        ("reference_000.npy", lambda: np.zeros((6, 6, 3), np.int16), ["references[0].file", "floating-point"]),
    ],
)
def test_bad_arrays_name_file_and_field(lf_dir, name, make, needles):
    _put(lf_dir, name, make())
    if name == "views.npy":  # keep the recorded shape out of the way: the array itself is at fault
        _edit_json(lf_dir, lambda d: d.pop("shape"))
    _refused(lf_dir, *needles)


def test_load_and_the_api_share_one_validator(lf_dir):
    """The constructor's message for a bad array is the one load gives, with the file named."""
    bad = np.full((3, 3, 6, 6), np.nan, np.float32)
    with pytest.raises(ValueError) as api:
        lfbench.LightField(np.zeros((3, 3, 6, 6, 3)), disparity=bad)
    _put(lf_dir, "disparity.npy", bad)
    assert str(api.value) in _refused(lf_dir, "arrays.disparity")
    coords = _coords()
    coords[1, 1] = np.nan
    with pytest.raises(ValueError, match="view_coords contain NaN"):
        lfbench.LightField(np.zeros((3, 3, 6, 6, 3)), view_coords=coords)
    with pytest.raises(ValueError, match="reference focus must be a finite number"):
        lfbench.LightField(np.zeros((3, 3, 6, 6, 3)),
                           references=[lfbench.Reference(np.nan, 1.0, np.zeros((6, 6, 3), np.float32))])
    with pytest.raises(ValueError, match=r"reference image must have shape \(6, 6, 3\)"):
        lfbench.LightField(np.zeros((3, 3, 6, 6, 3)),
                           references=[lfbench.Reference(0.0, 1.0, np.zeros((5, 6, 3), np.float32))])
    with pytest.raises(ValueError, match="reference focus"):
        lfbench.LightField(np.zeros((3, 3, 6, 6, 3))).add_reference(np.inf, 1.0, np.zeros((6, 6, 3)))


def test_irregular_view_positions_in_grid_order_are_kept(tmp_path):
    """Non-grid viewpoints (jittered, unevenly spaced) are valid; only leaving the row/column order is not."""
    rng = np.random.default_rng(1)
    jitter = _coords(4, 4) + rng.uniform(-0.2, 0.2, (4, 4, 2))
    uneven = np.stack(np.meshgrid([0.0, 1.0, 2.5], [0.0, 1.2, 2.0], indexing="ij"), -1)
    for coords in (jitter, uneven):
        S, T = coords.shape[:2]
        lf = lfbench.LightField(rng.random((S, T, 4, 4, 3)), view_coords=coords)
        back = lfbench.load(lf.save(tmp_path / f"lf{S}"))
        np.testing.assert_array_equal(back.view_coords, coords)


# ------------------------------------------------------------------- atomic writes
@pytest.fixture
def umask():
    """os.umask, with the process umask restored afterwards."""
    old = os.umask(0o022)
    yield os.umask
    os.umask(old)


@pytest.mark.skipif(os.name == "nt", reason="POSIX permissions")
@pytest.mark.parametrize("mask, fmode, dmode", [(0o022, 0o644, 0o755), (0o077, 0o600, 0o700), (0o002, 0o664, 0o775)],
                         ids=["022", "077", "002"])
def test_written_files_follow_the_umask(tmp_path, umask, mask, fmode, dmode):
    umask(mask)
    with atomic_file(tmp_path / "r.csv") as f:
        f.write("x\n")
    plane_lightfield(3, 3, 4, 4).save(tmp_path / "lf")
    assert (tmp_path / "r.csv").stat().st_mode & 0o777 == fmode
    assert (tmp_path / "lf").stat().st_mode & 0o777 == dmode
    for p in (tmp_path / "lf").iterdir():
        assert p.stat().st_mode & 0o777 == fmode, p


def test_every_file_is_fsynced_before_the_rename(tmp_path, monkeypatch):
    events = []
    real_fsync, real_rename = os.fsync, os.rename

    def fsync(fd):
        events.append(("fsync", os.fstat(fd).st_ino))
        real_fsync(fd)

    def rename(src, dst):
        events.append(("rename", Path(dst)))
        real_rename(src, dst)

    monkeypatch.setattr(os, "fsync", fsync)
    monkeypatch.setattr(os, "rename", rename)
    lf = plane_lightfield(3, 3, 4, 4)
    lf.add_reference(0.0, 1.0, np.zeros((4, 4, 3)))
    target = lf.save(tmp_path / "lf")
    done = events.index(("rename", target))
    synced = {ino for kind, ino in events[:done] if kind == "fsync"}
    files = {p.stat().st_ino for p in target.iterdir()}
    assert files <= synced, "a file was renamed into place before it reached the disk"
    assert target.stat().st_ino in synced  # the folder itself
    after = {ino for kind, ino in events[done:] if kind == "fsync"}
    assert tmp_path.stat().st_ino in after  # the parent, so the rename itself is durable


def test_a_failed_swap_puts_the_old_folder_back(tmp_path, monkeypatch):
    a = plane_lightfield(3, 3, 4, 4)
    a.save(tmp_path / "lf")
    real = os.rename

    def rename(src, dst):
        if ".partial-" in Path(src).name:
            raise OSError("disk full")
        real(src, dst)

    monkeypatch.setattr(os, "rename", rename)
    with pytest.raises(OSError, match="disk full"):
        plane_lightfield(3, 3, 4, 4, seed=2).save(tmp_path / "lf")
    np.testing.assert_array_equal(lfbench.load(tmp_path / "lf").views, a.views)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["lf"]


_SLOW_WRITER = """
import sys, time
from pathlib import Path
from lfbench.core.atomic import atomic_dir, atomic_file
kind, target = sys.argv[1], Path(sys.argv[2])
if kind == "file":
    with atomic_file(target) as f:
        f.write("half of a results file")
        f.flush()
        print("writing", flush=True)
        time.sleep(120)
else:
    with atomic_dir(target, marker="lightfield.json") as tmp:
        (tmp / "views.npy").write_bytes(b"half")
        print("writing", flush=True)
        time.sleep(120)
"""


def _start_writer(kind: str, target: Path) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    p = subprocess.Popen([sys.executable, "-c", _SLOW_WRITER, kind, str(target)], stdout=subprocess.PIPE,
                         text=True, env=env)
    assert p.stdout.readline().strip() == "writing", "the writer did not start"
    return p


def _partials(folder: Path, name: str) -> list[Path]:
    return sorted(folder.glob(f".{name}.partial-*"))


@pytest.mark.skipif(os.name == "nt", reason="orphans are only cleaned on POSIX")
@pytest.mark.parametrize("kind", ["file", "dir"])
def test_orphan_of_a_killed_writer_is_cleaned_by_the_next_write(tmp_path, kind):
    p = _start_writer(kind, tmp_path / "target")
    try:
        orphans = _partials(tmp_path, "target")
        assert len(orphans) == 1 and str(p.pid) in orphans[0].name
    finally:
        p.kill()  # SIGKILL: no cleanup runs in the writer
        p.wait()
        p.stdout.close()
    assert _partials(tmp_path, "target") == orphans  # left behind
    if kind == "file":
        with atomic_file(tmp_path / "other.txt") as f:
            f.write("x")
    else:
        plane_lightfield(3, 3, 4, 4).save(tmp_path / "other")
    assert _partials(tmp_path, "target") == []
    assert not (tmp_path / "target").exists()


@pytest.mark.skipif(os.name == "nt", reason="orphans are only cleaned on POSIX")
def test_a_live_writer_is_never_cleaned(tmp_path):
    p = _start_writer("file", tmp_path / "results.csv")
    try:
        with atomic_file(tmp_path / "other.txt") as f:
            f.write("x")
        assert remove_orphans(tmp_path) == []
        assert len(_partials(tmp_path, "results.csv")) == 1
    finally:
        p.kill()
        p.wait()
        p.stdout.close()
    removed = remove_orphans(tmp_path)  # gone now
    assert len(removed) == 1 and f"-{p.pid}-" in removed[0].name
    assert _partials(tmp_path, "results.csv") == []


@pytest.mark.skipif(os.name == "nt", reason="orphans are only cleaned on POSIX")
def test_entries_the_cleaner_cannot_vouch_for_are_kept(tmp_path):
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    host = atomic._HOST
    other_host = "0" * 8 if host != "0" * 8 else "1" * 8
    keep = [
        f".a.partial-{other_host}-{dead.pid}-0123abcd",  # another machine's writer (shared folder)
        ".a.partial-k3j2h1",  # tempfile's name: no pid to test
        f".b.old-{host}-{dead.pid}-0123abcd",  # b is missing: this is its only complete copy
        "notes.partial-x",
    ]
    gone = [f".a.partial-{host}-{dead.pid}-0123abcd", f".c.old-{host}-{dead.pid}-0123abcd"]
    (tmp_path / "c").mkdir()
    for n in keep + gone:
        (tmp_path / n).mkdir()
    removed = remove_orphans(tmp_path)
    assert sorted(q.name for q in removed) == sorted(gone)
    assert sorted(q.name for q in tmp_path.iterdir()) == sorted(keep + ["c"])


# ----------------------------------------------------------------- output folders
def test_claim_creates_and_marks_a_new_folder(tmp_path):
    out = claim_output_dir(tmp_path / "a" / "out")
    assert out == tmp_path / "a" / "out" and (out / MARKER).is_file()
    (out / "results.csv").write_text("x")
    assert claim_output_dir(out) == out  # resume: the marker says it is ours
    empty = tmp_path / "empty"
    empty.mkdir()
    assert (claim_output_dir(empty) / MARKER).is_file()


def test_claim_refuses_a_users_folder_unless_forced(tmp_path):
    user = tmp_path / "mine"
    user.mkdir()
    (user / "thesis.tex").write_text("keep")
    with pytest.raises(ValueError) as info:
        claim_output_dir(user, what="--cases")
    msg = str(info.value)
    assert "\n" not in msg and msg.startswith(f"--cases {user}") and "not written by lfbench" in msg
    assert sorted(p.name for p in user.iterdir()) == ["thesis.tex"]
    assert claim_output_dir(user, force=True) == user
    assert (user / MARKER).is_file() and (user / "thesis.tex").read_text() == "keep"
    claim_output_dir(user)  # marked now


def test_claim_refuses_root_home_and_files_even_forced(tmp_path, monkeypatch):
    home = tmp_path / "home"
    home.mkdir()
    monkeypatch.setenv("HOME", str(home))
    (tmp_path / "link").symlink_to(home)
    f = tmp_path / "file.txt"
    f.write_text("x")
    for path, why in ((Path(Path.cwd().anchor), "root"), (home, "home folder"), (tmp_path / "link", "home folder"),
                      (f, "not a folder")):
        for force in (False, True):
            with pytest.raises(ValueError, match=why) as info:
                claim_output_dir(path, force=force)
            assert str(info.value).startswith(f"--out {path}")
    assert list(home.iterdir()) == [] and f.read_text() == "x"


@pytest.mark.parametrize("name", ["ci", "paper", "hci", "planes", "sas_vs-fdl", "stanford.v2", "x" * 100])
def test_safe_names_pass_unchanged(name):
    assert safe_name(name, "suite") == name


@pytest.mark.parametrize("name", ["../x", "..", "a/b", "a\\b", ".hidden", "-rf", "", "x" * 101, "a\x00b", "a..b",
                                  "a\nb", 3, None])
def test_unsafe_names_are_refused(name):
    with pytest.raises(ValueError) as info:
        safe_name(name, "--preset")
    assert str(info.value).startswith("--preset") and "\n" not in str(info.value)
