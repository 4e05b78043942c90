"""Checked cache entries: written with their sha256, verified on read, moved aside when bad.

The rule, for every cache entry lfbench reads back (a run's case records and images, its reference
arrays and pictures, the disparity estimates of the render cache, the rendered light fields):

* A single-file entry ``F`` has its sha256 in the sidecar ``F.sha256``, one line in the format of
  ``sha256sum`` (``<64 hex digits>  <name>``), so ``sha256sum -c F.sha256`` checks it by hand.
  A light-field folder (:mod:`lfbench.core.folder`) is the one exception in form, not in rule: it is
  written in one atomic step, so its ``lightfield.json`` lists the sha256 of each of its arrays.
* Order of the writes (:func:`write_bytes`): the old sidecar is removed, the entry is written
  atomically (:func:`lfbench.core.atomic.atomic_file`), then its sidecar, atomically.  Two files
  cannot be renamed into place in one step, so a crash between them leaves an entry without a
  sidecar - a legacy entry, accepted when it parses - and never an entry beside a wrong hash.
* Reading (:func:`read_entry`): an entry whose bytes do not match its sidecar, whose sidecar is not
  a sha256 line, or that does not parse, is *bad*: it gives one :class:`CacheEntryWarning` naming it,
  is moved aside (:func:`quarantine`: into ``quarantine/`` at the top of its cache, never deleted,
  never over another file) and reads as absent, so the caller computes it again.
* An entry without a sidecar was written by an lfbench from before this rule: accepted when it
  parses, healed as above when it does not.  Its hash is not written afterwards: a hash would vouch
  for bytes this version did not write.

Nothing is unpickled: arrays are read with ``allow_pickle=False`` (:func:`parse_npy`, :func:`parse_npz`).
"""

from __future__ import annotations

import hashlib
import io
import json
import math
import os
import pickle
import re
import warnings
import zipfile
import zlib
from pathlib import Path
from typing import Callable

import numpy as np

from lfbench.core.atomic import atomic_file, write_json as write_json_unchecked

HASH_SUFFIX = ".sha256"
QUARANTINE = "quarantine"
_LINE = re.compile(r"^([0-9a-f]{64}) [ *](.+)\n?$")
_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
#: What a parser raises for bytes that are not the entry it expects (a bug elsewhere still propagates).
PARSE_ERRORS = (ValueError, KeyError, TypeError, IndexError, EOFError, OSError, MemoryError, zipfile.BadZipFile,
                pickle.UnpicklingError)


class CacheEntryWarning(UserWarning):
    """A cache entry could not be used (unreadable, altered, or another key's): moved aside and computed again."""


class BadEntry(ValueError):
    """An entry that fails its check; the message says why."""


# ---------------------------------------------------------------------- hashes
def digest_bytes(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def digest_file(path: str | os.PathLike) -> str:
    """The sha256 of a file's bytes, read in blocks (a light field's views need not fit twice in memory)."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 22), b""):
            h.update(block)
    return h.hexdigest()


def sidecar(path: str | os.PathLike) -> Path:
    """Where the sha256 of the entry `path` is kept: ``<name>.sha256`` beside it."""
    path = Path(path)
    return path.with_name(path.name + HASH_SUFFIX)


def write_hash(path: str | os.PathLike, hexdigest: str | None = None) -> None:
    """Write the sidecar of `path` (its sha256, or `hexdigest` of the bytes just written), atomically."""
    path = Path(path)
    hexdigest = hexdigest or digest_file(path)
    with atomic_file(sidecar(path), "w", encoding="utf-8") as f:
        f.write(f"{hexdigest}  {path.name}\n")


def recorded_hash(path: str | os.PathLike) -> str | None:
    """The sha256 the sidecar of `path` records; None without a sidecar (a legacy entry); BadEntry for a broken one."""
    side = sidecar(path)
    try:
        text = side.read_text(encoding="utf-8")
    except FileNotFoundError:
        return None
    except (OSError, UnicodeDecodeError) as e:
        raise BadEntry(f"its sidecar {side.name} cannot be read ({e})") from None
    m = _LINE.match(text)
    if not m:
        raise BadEntry(f"its sidecar {side.name} is not a sha256 line")
    return m.group(1)


def check_bytes(path: str | os.PathLike, data: bytes) -> bool:
    """Whether `data` (the bytes of `path`) carry a recorded hash; BadEntry when they do not match it."""
    want = recorded_hash(path)
    if want is None:
        return False
    got = digest_bytes(data)
    if got != want:
        raise BadEntry(f"altered or truncated: its sha256 is {got[:12]}..., its sidecar says {want[:12]}...")
    return True


# ---------------------------------------------------------------------- writing
def write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write `data` to `path` atomically, then its sidecar (see the module docstring for the order)."""
    path = Path(path)
    try:
        sidecar(path).unlink()
    except FileNotFoundError:
        pass
    with atomic_file(path, "wb") as f:
        f.write(data)
    write_hash(path, digest_bytes(data))


def write_json(path: str | os.PathLike, obj) -> None:
    """Write `obj` as :func:`lfbench.core.atomic.write_json` does, then its sidecar."""
    path = Path(path)
    try:
        sidecar(path).unlink()
    except FileNotFoundError:
        pass
    write_json_unchecked(path, obj)
    write_hash(path)


def write_npy(path: str | os.PathLike, array: np.ndarray) -> None:
    """Write one array as ``.npy`` (no pickles), then its sidecar."""
    buf = io.BytesIO()
    np.save(buf, np.asarray(array), allow_pickle=False)
    write_bytes(path, buf.getvalue())


def write_npz(path: str | os.PathLike, arrays: dict, *, compressed: bool = False) -> None:
    """Write named arrays as ``.npz`` (no pickles), then its sidecar."""
    buf = io.BytesIO()
    (np.savez_compressed if compressed else np.savez)(buf, **arrays)
    write_bytes(path, buf.getvalue())


# ---------------------------------------------------------------------- reading
def read_entry(path: str | os.PathLike, parse: Callable[[bytes], object], *, root: str | os.PathLike | None = None):
    """The entry at `path` as `parse` reads its bytes, or None when absent or bad (then it was moved aside).

    `parse` raises one of :data:`PARSE_ERRORS` for bytes it refuses.  A bad entry (module docstring)
    is moved into ``quarantine/`` under `root` (the top of its cache; its own folder without one)
    with one :class:`CacheEntryWarning`.
    """
    path = Path(path)
    if not path.is_file():
        return None
    try:
        data = path.read_bytes()
        check_bytes(path, data)
        return parse(data)
    except PARSE_ERRORS as e:
        quarantine(path, f"{e}" if isinstance(e, BadEntry) else f"unreadable ({type(e).__name__}: {e})", root=root)
        return None


def quarantine(path: str | os.PathLike, reason: str, *, root: str | os.PathLike | None = None,
               stacklevel: int = 3) -> Path | None:
    """Move the bad entry `path` (a file or a folder) and its sidecar aside, warn once; returns where it went.

    It goes to ``<root>/quarantine/<its path under root>`` (``.1``, ``.2``, ... appended when that is
    taken: nothing is overwritten).  When it cannot be moved (a read-only cache) it stays, the warning
    says so, and the caller still computes it again.
    """
    path = Path(path)
    base = Path(root) if root is not None else path.parent
    try:
        rel = path.relative_to(base)
    except ValueError:
        base, rel = path.parent, Path(path.name)
    dest = _free_name(base / QUARANTINE / rel)
    try:
        dest.parent.mkdir(parents=True, exist_ok=True)
        os.rename(path, dest)
    except OSError as e:
        warnings.warn(f"cache entry {path} is bad ({reason}) and cannot be moved aside ({e}); it will be recomputed",
                      CacheEntryWarning, stacklevel=stacklevel)
        return None
    side = sidecar(path)
    if side.is_file():
        try:
            os.rename(side, _free_name(sidecar(dest)))
        except OSError:
            pass
    warnings.warn(f"cache entry {path} is bad ({reason}); moved aside to {dest}, it will be recomputed",
                  CacheEntryWarning, stacklevel=stacklevel)
    return dest


def _free_name(path: Path) -> Path:
    if not os.path.lexists(path):
        return path
    n = 1
    while os.path.lexists(path.with_name(f"{path.name}.{n}")):
        n += 1
    return path.with_name(f"{path.name}.{n}")


# ---------------------------------------------------------------------- parsers
def parse_json(data: bytes):
    """JSON text (UTF-8) to its value."""
    try:
        return json.loads(data.decode("utf-8"))
    except RecursionError:
        raise ValueError("not valid JSON (nested too deeply)") from None


def parse_json_object(data: bytes) -> dict:
    """JSON text that must hold an object."""
    doc = parse_json(data)
    if not isinstance(doc, dict):
        raise ValueError(f"expected a JSON object, got {type(doc).__name__}")
    return doc


def check_npy_size(f, size: int) -> None:
    """Refuse an empty or truncated ``.npy`` (open file `f` of `size` bytes) before numpy allocates what its
    header promises; `f` is left at its start."""
    if size == 0:
        raise ValueError("the file is empty (0 bytes)")
    if f.read(6) != np.lib.format.MAGIC_PREFIX:
        f.seek(0)
        return  # not .npy: np.load says what it is (e.g. a .npz archive)
    f.seek(0)
    version = np.lib.format.read_magic(f)
    if version == (1, 0):
        shape, _, dtype = np.lib.format.read_array_header_1_0(f)
    elif version == (2, 0):
        shape, _, dtype = np.lib.format.read_array_header_2_0(f)
    else:
        f.seek(0)
        return
    need = f.tell() + math.prod(shape) * dtype.itemsize
    if size < need:
        raise ValueError(f"truncated: {size} bytes, its header promises {need}")
    f.seek(0)


def parse_npy(data: bytes) -> np.ndarray:
    """``.npy`` bytes to the array (no pickles; an empty, truncated or other file raises ValueError)."""
    f = io.BytesIO(data)
    check_npy_size(f, len(data))
    a = np.load(f, allow_pickle=False)
    if not isinstance(a, np.ndarray):
        raise ValueError("a .npz archive, expected a .npy array")
    return a


def parse_npz(data: bytes) -> dict:
    """``.npz`` bytes to {name: array} (no pickles)."""
    if not data:
        raise ValueError("the file is empty (0 bytes)")
    with np.load(io.BytesIO(data), allow_pickle=False) as z:
        if not isinstance(z, np.lib.npyio.NpzFile):
            raise ValueError("a .npy array, expected a .npz archive")
        return {name: z[name] for name in z.files}


def parse_png(data: bytes) -> bytes:
    """PNG bytes, returned as they are once their chunks are whole: the signature, every chunk's length and
    CRC, and the closing IEND (an empty, truncated or altered PNG raises ValueError; nothing is decoded)."""
    if not data:
        raise ValueError("the file is empty (0 bytes)")
    if not data.startswith(_PNG_SIGNATURE):
        raise ValueError("not a PNG file (no PNG signature)")
    pos = len(_PNG_SIGNATURE)
    while pos + 12 <= len(data):
        n = int.from_bytes(data[pos:pos + 4], "big")
        kind = data[pos + 4:pos + 8]
        end = pos + 12 + n
        if end > len(data):
            raise ValueError(f"truncated in its {kind!r} chunk")
        if zlib.crc32(data[pos + 4:end - 4]) != int.from_bytes(data[end - 4:end], "big"):
            raise ValueError(f"its {kind!r} chunk fails its CRC")
        if kind == b"IEND":
            return data
        pos = end
    raise ValueError("truncated (no IEND chunk)")
