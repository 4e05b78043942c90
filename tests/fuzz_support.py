"""Shared pieces of the fuzz suites (`test_fuzz_cli.py`, `test_fuzz_api.py`): hostile values, tiny inputs, a clock.

Every generated path is relative to the working folder the tests chdir into (``tmp_path/a/work``),
so ``..`` and ``../..`` stay inside ``tmp_path`` and a file written anywhere else is a finding.
"""

from __future__ import annotations

import signal
from contextlib import contextmanager
from pathlib import Path

import numpy as np

#: Text that no option should take for granted (NUL-free: a NUL byte has its own test in test_user_errors.py).
HOSTILE_TEXT = ("", " ", "-", "--", "=", "a=b", "=1", ",", "0", "-1", "1e309", "-1e309", "nan", "inf", "-inf",
                "1e-320", "9" * 400, "x" * 3000, "ünïcødé ☃", "\t", "\n", "..", "../..", "~", "$HOME", "%s%n",
                "C:\\con", "missing/none.csv", "folder", "junk.bin", "empty.txt", "bad.csv", "bad.toml",
                "garbage_lf", "bad.xml")
#: Numbers as text: valid, limits, and not numbers.
HOSTILE_NUMBERS = ("0", "1", "2", "3", "-1", "-0", "0.5", "-2.5", "1e9", "-1e9", "nan", "inf", "-inf", "1e309",
                   "9" * 40, "0x10", "1_0", " 1", "", "one", "1,2", "3.0")


class FuzzTimeout(BaseException):
    """An example ran past its limit (a hang): a BaseException so that no ``except Exception`` swallows it."""


@contextmanager
def time_limit(seconds: float):
    """Raise :class:`FuzzTimeout` in the main thread after `seconds` (SIGALRM; a hang becomes a finding)."""

    def on_alarm(signum, frame):
        raise FuzzTimeout(f"ran past {seconds} s")

    previous = signal.signal(signal.SIGALRM, on_alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def tiny_lightfield(seed: int = 0, reference: bool = False):
    """A 3x3x16x16 two-plane light field (d = -1 and +1) from arrays, optionally with a thin-lens reference."""
    from lfbench.evaluate.bench import two_plane_lightfield

    lf = two_plane_lightfield(3, 16, 1, seed=seed)
    if reference:
        inside = (lf.view_offsets() ** 2).sum(-1) <= 1 + 1e-9
        lf.add_reference(0.0, 1.0, lf.views[inside].mean(0), renderer="test")
    return lf


def write_garbage(work: Path) -> None:
    """The hostile files and folders HOSTILE_TEXT names: garbage bytes, an empty file, a folder, bad CSV/TOML/XML."""
    (work / "folder").mkdir(exist_ok=True)
    (work / "folder" / "x.txt").write_text("x")
    (work / "junk.bin").write_bytes(bytes(range(256)) * 4)
    (work / "empty.txt").write_bytes(b"")
    (work / "bad.csv").write_text("suite,scene,method\n1,2\n\"unterminated\n")
    (work / "bad.toml").write_text('name = "bad"\nmethods = [1, 2\n[[groups]]\n')
    (work / "bad.xml").write_text("<scene version='3.0.0'><shape type='nope'>")
    g = work / "garbage_lf"
    g.mkdir(exist_ok=True)
    (g / "lightfield.json").write_text('{"version": 99, "views": "nowhere"}')
    (g / "views.npy").write_bytes(b"\x93NUMPY garbage")
    (g / "0_0.png").write_bytes(b"\x89PNG\r\n\x1a\n not a png")


def files_under(root: Path) -> set[Path]:
    """Every file below `root` (folders are not counted: a folder made and left empty writes nothing)."""
    return {p for p in root.rglob("*") if p.is_file() or p.is_symlink()} if root.exists() else set()


def is_inside(path: Path, roots) -> bool:
    return any(path == r or r in path.parents for r in roots)


def finite_image(img, shape) -> bool:
    return (isinstance(img, np.ndarray) and img.dtype == np.float32 and img.shape == shape
            and bool(np.isfinite(img).all()))
