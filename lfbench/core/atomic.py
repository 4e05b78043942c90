"""Atomic writes: a file or folder appears complete or not at all.

Why: runs get interrupted (Ctrl-C, CI time-outs, ``kill -9``, power loss).
Everything lfbench writes goes to a temporary sibling first and is moved into
place with ``os.replace`` / ``os.rename``, which are atomic on one file
system, so a half-written light field or results file never loads as
complete.

* Durability: every file is fsynced before the rename, and the parent
  folder after it (where the platform can open a folder), so a completed
  write survives a crash of the machine, not only of the process.
* Permissions: temporaries are created with ``os.open(..., 0o666)`` and
  ``os.mkdir(..., 0o777)``, so the kernel applies the process umask (and a
  folder's default ACL) exactly as for any file the user creates: 0644 /
  0755 under umask 022.  ``tempfile.mkstemp``/``mkdtemp`` would give
  0600 / 0700 and make a shared cache or report unreadable to colleagues.
  Letting the kernel apply the umask also avoids reading it, which
  ``os.umask`` can only do by briefly changing it for every thread.
* Orphans: a temporary is named ``.<name>.partial-<host>-<pid>-<token>``
  (``<host>`` a short hash of the host name).  A process killed mid-write
  leaves it behind; the first write of a process into a folder removes the
  entries there whose writer ran on this host and is gone
  (:func:`remove_orphans`).  A live writer's entries, another host's (a
  shared network folder), and names of any other form are never touched.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import re
import secrets
import shutil
import socket
import threading
from pathlib import Path

_HOST = hashlib.sha1(socket.gethostname().encode("utf-8", "replace")).hexdigest()[:8]
_TEMP = re.compile(r"^\.(?P<name>.+)\.(?P<kind>partial|old)-(?P<host>[0-9a-f]{8})-(?P<pid>[0-9]+)-[0-9a-f]{8}$")
_cleaned: set[str] = set()
_cleaned_lock = threading.Lock()


@contextlib.contextmanager
def atomic_dir(target: str | os.PathLike, *, marker: str | None = None):
    """Yield a temporary folder that replaces `target` when the block succeeds.

    An existing `target` is replaced only if it is empty or holds `marker`
    (the file that says lfbench wrote it): a user's folder that happens to
    share the name is never deleted.
    """
    target = Path(target)
    if target.exists():
        if not target.is_dir():
            raise FileExistsError(f"{target} exists and is not a folder")
        if any(target.iterdir()) and not (marker and (target / marker).exists()):
            raise FileExistsError(
                f"{target} exists and is not empty" + (f" (no {marker}: not written by lfbench)" if marker else "")
                + "; choose another folder or remove it"
            )
    target.parent.mkdir(parents=True, exist_ok=True)
    _remove_orphans_once(target.parent)
    tmp = _create_temp(target, "partial", folder=True)
    try:
        yield tmp
        _fsync_tree(tmp)
        old = _swap_in(tmp, target)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    _fsync_dir(target.parent)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


@contextlib.contextmanager
def atomic_file(target: str | os.PathLike, mode: str = "w", **kwargs):
    """Yield an open temporary file that replaces `target` when the block succeeds."""
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    _remove_orphans_once(target.parent)
    tmp = _create_temp(target, "partial", folder=False)
    try:
        with open(tmp, mode, **kwargs) as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    _fsync_dir(target.parent)


def write_json(target: str | os.PathLike, obj) -> None:
    """Write `obj` as indented JSON, atomically."""
    with atomic_file(target, "w", encoding="utf-8") as f:
        json.dump(obj, f, indent=2, sort_keys=False, default=_json_default)
        f.write("\n")


def remove_orphans(folder: str | os.PathLike) -> list[Path]:
    """Remove the temporaries in `folder` left by writers on this host that are gone; return them.

    A ``.partial`` entry of a dead writer is removed.  An ``.old`` entry (the
    previous version of a folder moved aside by :func:`atomic_dir`) is
    removed only when the folder it belonged to exists again: otherwise the
    writer died between its two renames and the ``.old`` entry is the only
    complete copy.  Nothing is removed on Windows, where ``os.kill`` cannot
    test a process without ending it.
    """
    folder = Path(folder)
    if os.name == "nt":
        return []
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return []
    removed = []
    for entry in entries:
        m = _TEMP.match(entry.name)
        if not m or m["host"] != _HOST or _pid_alive(int(m["pid"])):
            continue
        if m["kind"] == "old" and not (folder / m["name"]).exists():
            continue
        path = Path(entry.path)
        if entry.is_dir(follow_symlinks=False):
            shutil.rmtree(path, ignore_errors=True)
        else:
            with contextlib.suppress(OSError):  # gone already, or another user's
                path.unlink()
        if not os.path.lexists(path):
            removed.append(path)
    return removed


def _remove_orphans_once(folder: Path) -> None:
    """:func:`remove_orphans` on the first write of this process into `folder`.

    Orphans are left by processes that are gone, so one pass per folder and
    process finds them all, and writing many files into one folder stays
    linear in their number.
    """
    key = os.path.abspath(folder)
    with _cleaned_lock:
        if key in _cleaned:
            return
        _cleaned.add(key)
    remove_orphans(folder)


def _swap_in(tmp: Path, target: Path) -> Path | None:
    """Rename `tmp` to `target`, moving an existing `target` aside first; return where it went.

    When the second rename fails the old folder is moved back, so `target`
    is never left missing.
    """
    old = None
    if target.exists():
        old = target.parent / _temp_name(target.name, "old")
        os.rename(target, old)
    try:
        os.rename(tmp, target)
    except BaseException:
        if old is not None:
            with contextlib.suppress(OSError):
                os.rename(old, target)
        raise
    return old


def _pid_alive(pid: int) -> bool:
    """Whether process `pid` exists (a process of another user counts; so does an unknown answer)."""
    if pid <= 0 or pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # PermissionError: it exists but is not ours
        return True
    return True


def _temp_name(name: str, kind: str) -> str:
    return f".{name}.{kind}-{_HOST}-{os.getpid()}-{secrets.token_hex(4)}"


def _create_temp(target: Path, kind: str, *, folder: bool) -> Path:
    """Create an empty temporary sibling of `target` with umask permissions (see module docstring)."""
    for _ in range(100):
        tmp = target.parent / _temp_name(target.name, kind)
        try:
            if folder:
                os.mkdir(tmp, 0o777)
            else:
                os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
        except FileExistsError:
            continue
        return tmp
    raise FileExistsError(f"cannot create a temporary file next to {target}")


def _fsync_tree(folder: Path) -> None:
    """fsync every regular file under `folder`, then every folder, deepest first."""
    for root, dirs, files in os.walk(folder, topdown=False):
        for name in files:
            path = os.path.join(root, name)
            if os.path.isfile(path) and not os.path.islink(path):
                fd = os.open(path, os.O_RDONLY)
                try:
                    os.fsync(fd)
                finally:
                    os.close(fd)
        _fsync_dir(root)


def _fsync_dir(folder: str | os.PathLike) -> None:
    """fsync a folder so that a rename in it is durable; a no-op where folders cannot be opened."""
    try:
        fd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:  # e.g. EINVAL on file systems without folder fsync
        pass
    finally:
        os.close(fd)


def _json_default(o):
    import numpy as np

    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"cannot write {type(o).__name__} as JSON")
