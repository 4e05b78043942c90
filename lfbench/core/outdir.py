"""Output folders that lfbench owns, and names that become path components.

``lfbench run|report|bench --out DIR`` writes many files into DIR and
replaces earlier ones.  :func:`claim_output_dir` makes sure DIR is lfbench's
to write: a new or empty folder, or one that holds the marker file
:data:`MARKER` from an earlier claim (a resumed run).  A folder of the user's
(non-empty, no marker), the file-system root, the home folder itself and
an existing file are refused, so a mistyped ``--out ~`` or ``--out .``
cannot scatter results among (or overwrite) someone's files.

:func:`safe_name` checks the suite names, presets and scene labels that
lfbench turns into file and folder names.
"""

from __future__ import annotations

import os
from pathlib import Path

MARKER = ".lfbench-output"
MAX_NAME = 100
_MARKER_TEXT = (
    "This folder holds output written by lfbench, which may add and replace files here.\n"
    "Delete this file to make lfbench refuse to write here again.\n"
)


def claim_output_dir(path: str | os.PathLike, *, force: bool = False, what: str = "--out") -> Path:
    """Create or accept `path` as an lfbench output folder and return it.

    Parameters
    ----------
    path : str or os.PathLike
        The folder; created (with its parents) when missing.
    force : bool
        Accept a non-empty folder without the marker (and mark it).  The root,
        the home folder and an existing file are refused even then.
    what : str
        The argument that gave `path`, named in errors (``--out``).

    Raises
    ------
    ValueError
        One line naming `what` and the folder, saying why it is refused.
    """
    if "\x00" in os.fspath(path):  # before any path call: those raise a bare "embedded null byte"
        raise ValueError(f"{what}: contains a NUL byte ({os.fspath(path)!r}), expected a folder name")
    folder = Path(path)
    where = f"{what} {folder}"
    try:
        real = folder.resolve()
    except (OSError, RuntimeError) as e:  # a symlink loop
        raise ValueError(f"{where}: cannot resolve the path ({e})") from None
    if real.parent == real:
        raise ValueError(f"{where}: refusing to write into the file-system root; choose a folder of its own")
    if real == _home():
        raise ValueError(f"{where}: refusing to write into your home folder itself; choose a folder inside it")
    if real.exists() and not real.is_dir():
        raise ValueError(f"{where}: exists and is not a folder")
    if real.is_dir() and not (real / MARKER).is_file():
        if _has_entries(real, where) and not force:
            raise ValueError(
                f"{where}: folder is not empty and was not written by lfbench (no {MARKER}); "
                "choose a new or empty folder, or pass --force to write into it anyway"
            )
    try:
        folder.mkdir(parents=True, exist_ok=True)
        marker = folder / MARKER
        if not marker.is_file():
            marker.write_text(_MARKER_TEXT, encoding="utf-8")
    except OSError as e:
        raise ValueError(f"{where}: cannot create the output folder ({e.strerror or e})") from None
    return folder


def _home() -> Path | None:
    try:
        return Path.home().resolve()
    except (KeyError, RuntimeError, OSError):  # no HOME and no passwd entry
        return None


def _has_entries(folder: Path, where: str) -> bool:
    try:
        with os.scandir(folder) as it:
            return next(it, None) is not None
    except OSError as e:
        raise ValueError(f"{where}: cannot list the folder ({e.strerror or e})") from None


def safe_name(text, what: str) -> str:
    """Return `text` unchanged when it is safe as one path component, else refuse it.

    Names are refused, never rewritten: two different suite names must not
    map to one folder.  Refused with a one-line ValueError naming `what`:
    anything but a non-empty string of at most :data:`MAX_NAME` characters,
    ``/``, ``\\``, ``..``, NUL or another control character anywhere, and a
    leading ``.`` (hidden files, ``..``) or ``-`` (read as an option by
    command-line tools).
    """
    if not isinstance(text, str):
        raise ValueError(f"{what} must be a string, got {type(text).__name__} {text!r}")
    problem = None
    if not text:
        problem = "is empty"
    elif len(text) > MAX_NAME:
        problem = f"is longer than {MAX_NAME} characters ({len(text)})"
    elif "/" in text or "\\" in text:
        problem = "contains a path separator (/ or \\)"
    elif ".." in text:
        problem = "contains '..'"
    elif any(ord(c) < 32 or ord(c) == 127 for c in text):
        problem = "contains NUL or another control character"
    elif text[0] in ".-":
        problem = f"starts with {text[0]!r}"
    if problem:
        raise ValueError(f"{what} {text!r} {problem}: it becomes a file or folder name")
    return text
