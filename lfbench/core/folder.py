"""The lfbench light-field folder: ``lightfield.json`` and lossless ``.npy`` (or compressed ``.npz``) arrays.

A folder holds ``lightfield.json`` (the format id :data:`FORMAT`, its
version, the shape of the views, the geometry, the file of
each array and reference, the metadata) beside one file per array
(``views``, ``view_coords`` and, where known, ``disparity`` and ``depth``)
and per reference image.  :func:`write_folder` writes it atomically;
:func:`read_folder` reads it back and refuses, with one ValueError
(FileNotFoundError for a missing file) naming the file, the field and what
was expected, anything that is not such a folder: malformed JSON, a field of
the wrong type, a file outside the folder (``..``, absolute, or a symlink
out of it), an unreadable or truncated ``.npy`` or ``.npz``.

Each array file is a ``.npy`` (version 1 of the format), or with
``write_folder(..., compress=True)`` a ``.npz`` archive holding that one
``.npy`` deflated (zlib level :data:`COMPRESS_LEVEL`, what
``np.savez_compressed`` writes; ``np.load(path)[name]`` reads it) wherever
that saves at least :data:`MIN_SAVING` of the array's bytes: lossless, and
version 2 of the format, since a reader of version 1 takes every file for a
``.npy``.  :func:`read_folder` tells the two forms apart by their bytes, so
folders written before read as they did.  Why the saving decides, per array
(judged on its first :data:`SAMPLE_BYTES`): disparity and depth (a few
distinct values) deflate to 2-4 % of their size, but rendered float32 views
to 39 % (``layers:1``, large flat regions) or 78-90 % (``spheres``,
``planes``, ``glossy:1``, ``clutter:1001``: noise and texture in every
mantissa), where deflating would cost a write 6x as long and a read 3x as
long for 10-20 % (9x9 views of 256^2 of ``layers:1``: 106 MB in 0.7 s
uncompressed, 26 MB in 4.5 s compressed; read 0.3 s and 0.9 s).

``lightfield.json`` also lists the sha256 of each array file it names
(``"sha256": {file: hex}``, the folder's form of the rule of
:mod:`lfbench.core.checked`; the folder is written in one atomic step, so
the hashes and the arrays appear together).  :func:`read_folder` does not
check them - a folder someone edits by hand is theirs to load -;
:func:`verify_folder` does, for the render cache.  A folder written before
the hashes has no ``sha256`` field and verifies as legacy (nothing to
compare).  The arrays' own checks
are the :class:`~lfbench.core.model.LightField` constructor's
(:mod:`lfbench.core.fields`); :func:`lfbench.core.lightfield.load` builds the
light field and names the file of an array it refuses.
"""

from __future__ import annotations

import json
import math
import pickle
import zipfile
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lfbench.core.atomic import atomic_dir, write_json
from lfbench.core.checked import check_npy_size, digest_file
from lfbench.core.fields import Reference
from lfbench.core.geometry import GridGeometry

FORMAT = "lfbench.lightfield"  # the on-disk format id (not a module path: it never changes with the code layout)
FORMAT_VERSION = 2  # the newest version read and written: 1, .npy arrays; 2, .npy or compressed .npz arrays
META_FILE = "lightfield.json"
ARRAY_NAMES = ("views", "view_coords", "disparity", "depth")
#: zlib level of a compressed folder's arrays: np.savez_compressed's (zipfile's default).  Level 1 writes
#: 9x9 float32 views of 256^2 about 1.4x faster and 10 % larger (measured 0.426 vs 0.389 of their size).
COMPRESS_LEVEL = 6
#: The smallest fraction of an array's bytes that deflating must save for a compressed folder to store it
#: as ``.npz`` (else ``.npy``, read faster and memory-mappable).
MIN_SAVING = 0.2
#: Bytes of an array (its first, in C order) deflated to judge whether it deflates by MIN_SAVING.
SAMPLE_BYTES = 4 * 2**20
#: The largest ratio of a deflated stream's output to its input (deflate's limit is 1032:1): an archive
#: member that claims more is refused before its array is allocated.
_DEFLATE_MAX_RATIO = 1100


def write_folder(folder: str | Path, arrays: dict, references: list[Reference], geometry: GridGeometry | None,
                 meta: dict, *, compress: bool = False) -> Path:
    """Write `arrays` (name -> array, ``views`` among them), the reference images and ``lightfield.json``
    to `folder` atomically (see module docstring); returns `folder`.

    ``compress=True`` writes each array and reference that deflates by at least :data:`MIN_SAVING`
    (:func:`deflates`) as a ``.npz`` holding its one ``.npy``, deflated (lossless; version 2 of the format
    where any is), the others as ``.npy`` (version 1).
    """
    if not isinstance(compress, (bool, np.bool_)):
        raise ValueError(f"compress must be True or False, got {compress!r}")
    folder = Path(folder)
    with atomic_dir(folder, marker=META_FILE) as tmp:
        hashes = {}
        files = {name: _write_array(tmp, name, a, compress) for name, a in arrays.items()}
        refs = []
        for n, r in enumerate(references):
            fname = _write_array(tmp, f"reference_{n:03d}", r.image, compress)
            refs.append({"focus": r.focus, "aperture": r.aperture, "file": fname, "meta": r.meta})
        for fname in [*files.values(), *(r["file"] for r in refs)]:
            hashes[fname] = digest_file(tmp / fname)
        doc = {
            "format": FORMAT,
            "version": 2 if any(f.endswith(".npz") for f in hashes) else 1,
            "shape": list(arrays["views"].shape),
            "geometry": geometry.to_dict() if geometry else None,
            "arrays": files,
            "references": refs,
            "meta": meta,
            "sha256": hashes,
        }
        write_json(tmp / META_FILE, doc)
    return folder


def deflates(a: np.ndarray) -> bool:
    """Whether deflating `a` at :data:`COMPRESS_LEVEL` saves at least :data:`MIN_SAVING` of its bytes, judged on
    its first :data:`SAMPLE_BYTES` in C order (``len(zlib(sample)) <= (1 - MIN_SAVING) len(sample)``)."""
    sample = np.ascontiguousarray(a).reshape(-1).view(np.uint8)[:SAMPLE_BYTES]
    return sample.size > 0 and len(zlib.compress(sample.tobytes(), COMPRESS_LEVEL)) <= (1 - MIN_SAVING) * sample.size


def _write_array(folder: Path, name: str, a: np.ndarray, compress: bool) -> str:
    """`a` as ``name.npy`` in `folder`, or with `compress` where it :func:`deflates`, as ``name.npz`` holding
    ``name.npy`` deflated at :data:`COMPRESS_LEVEL`; returns the file's name."""
    if not (compress and deflates(a)):
        np.save(folder / f"{name}.npy", a, allow_pickle=False)
        return f"{name}.npy"
    with (zipfile.ZipFile(folder / f"{name}.npz", "w", zipfile.ZIP_DEFLATED, compresslevel=COMPRESS_LEVEL) as z,
          z.open(f"{name}.npy", "w", force_zip64=True) as member):
        np.lib.format.write_array(member, np.ascontiguousarray(a), allow_pickle=False)
    return f"{name}.npz"


def verify_folder(folder: str | Path) -> str | None:
    """The first array file of a saved light field whose bytes differ from the sha256 its ``lightfield.json``
    lists, as a sentence; None when all match or it lists none (a legacy folder; see module docstring).

    Call it on a folder :func:`read_folder` has read: a missing or malformed ``lightfield.json`` is its error.
    """
    folder = Path(folder)
    try:
        hashes = json.loads((folder / META_FILE).read_text(encoding="utf-8")).get("sha256")
    except (OSError, ValueError, AttributeError) as e:
        return f"{META_FILE} cannot be read ({e})"
    if hashes is None:
        return None
    if not isinstance(hashes, dict):
        return f"{META_FILE}: sha256: expected an object mapping files to their sha256"
    for rel, want in hashes.items():
        path = folder / str(rel)
        try:
            got = digest_file(path) if path.resolve().is_relative_to(folder.resolve()) else None
        except OSError as e:
            return f"{rel} cannot be read ({e})"
        if got != want:
            return f"{rel} is altered or truncated (its sha256 differs from the one {META_FILE} lists)"
    return None


@dataclass(frozen=True)
class SavedFolder:
    """What :func:`read_folder` read: the arrays by name, the references, geometry and metadata.

    ``where`` names ``lightfield.json`` and ``labels`` the entry of each
    field (``"arrays.views -> views.npy"``, ``"references[0].file -> ..."``)
    for the messages about a field the light field refuses.
    """

    where: str
    labels: dict
    arrays: dict  # array name -> np.ndarray
    references: list  # of Reference
    geometry: GridGeometry | None
    meta: dict


@dataclass(frozen=True)
class _Doc:
    """The checked contents of a ``lightfield.json``."""

    shape: tuple[int, ...] | None
    geometry: GridGeometry | None
    arrays: dict  # array name -> file name relative to the folder
    references: list  # of (focus, aperture, file name, meta)
    meta: dict


def read_folder(folder: str | Path) -> SavedFolder:
    """The arrays, references and metadata of a folder :func:`write_folder` wrote (see module docstring)."""
    folder = Path(folder)
    meta_path = folder / META_FILE
    where = f"light field {meta_path}"
    doc = _read_doc(meta_path, where)
    labels = {name: f"arrays.{name} -> {rel}" for name, rel in doc.arrays.items()}
    labels.update({f"references[{n}]": f"references[{n}].file -> {r[2]}" for n, r in enumerate(doc.references)})
    arrays = {name: _read_npy(folder, where, labels[name], rel) for name, rel in doc.arrays.items()}
    refs = [
        Reference(focus, aperture, _read_npy(folder, where, labels[f"references[{n}]"], rel), meta)
        for n, (focus, aperture, rel, meta) in enumerate(doc.references)
    ]
    views = arrays["views"]
    if doc.shape is not None and doc.shape != views.shape:
        raise ValueError(f"{where}: shape {list(doc.shape)} disagrees with {labels['views']} of shape {views.shape}")
    return SavedFolder(where, labels, arrays, refs, doc.geometry, doc.meta)


def _read_doc(meta_path: Path, where: str) -> _Doc:
    """Parse and check ``lightfield.json`` (the layout :meth:`LightField.save` writes)."""
    try:
        doc = json.loads(meta_path.read_text(encoding="utf-8"))
    except UnicodeDecodeError as e:
        raise ValueError(f"{where}: not UTF-8 text ({e.reason} at byte {e.start})") from None
    except json.JSONDecodeError as e:
        raise ValueError(f"{where}: not valid JSON ({e.msg} at line {e.lineno} column {e.colno})") from None
    except RecursionError:
        raise ValueError(f"{where}: not valid JSON (nested too deeply)") from None
    if not isinstance(doc, dict):
        raise ValueError(f"{where}: expected a JSON object, got {_json_type(doc)}")
    if doc.get("format") != FORMAT:
        raise ValueError(f"{meta_path} is not an lfbench light field (format={doc.get('format')!r})")
    version = doc.get("version", 0)
    if isinstance(version, bool) or not isinstance(version, int):
        raise ValueError(f"{where}: version: expected an integer, got {version!r}")
    if version > FORMAT_VERSION:
        raise ValueError(f"{meta_path} has format version {version}, this lfbench reads <= {FORMAT_VERSION}")
    shape = doc.get("shape")
    if shape is not None:
        if not (isinstance(shape, list) and len(shape) == 5 and all(_is_int(s) and s >= 0 for s in shape)):
            raise ValueError(f"{where}: shape: expected a list of 5 integers (S, T, H, W, 3), got {shape!r}")
        shape = tuple(shape)
    geometry = doc.get("geometry")
    if geometry is not None:
        try:
            geometry = GridGeometry.from_dict(geometry)
        except ValueError as e:
            raise ValueError(f"{where}: geometry: {e}") from None
    meta = doc.get("meta", {})
    if not isinstance(meta, dict):
        raise ValueError(f"{where}: meta: expected an object, got {_json_type(meta)}")
    return _Doc(shape, geometry, _doc_arrays(doc, where), _doc_references(doc, where), meta)


def _doc_arrays(doc: dict, where: str) -> dict:
    arrays = doc.get("arrays")
    if not isinstance(arrays, dict):
        raise ValueError(f"{where}: arrays: expected an object mapping {list(ARRAY_NAMES)} to .npy files, "
                         f"got {_json_type(arrays)}")
    if "views" not in arrays:
        raise ValueError(f"{where}: arrays: no \"views\" entry")
    for name, rel in arrays.items():
        if name not in ARRAY_NAMES:
            raise ValueError(f"{where}: arrays.{name}: unknown array; expected one of {list(ARRAY_NAMES)}")
        if not isinstance(rel, str) or not rel:
            raise ValueError(f"{where}: arrays.{name}: expected a file name, got {rel!r}")
    return dict(arrays)


def _doc_references(doc: dict, where: str) -> list:
    refs = doc.get("references", [])
    if not isinstance(refs, list):
        raise ValueError(f"{where}: references: expected a list, got {_json_type(refs)}")
    out = []
    for n, r in enumerate(refs):
        field = f"references[{n}]"
        if not isinstance(r, dict):
            raise ValueError(f"{where}: {field}: expected an object with focus, aperture and file, got {_json_type(r)}")
        missing = [k for k in ("focus", "aperture", "file") if k not in r]
        if missing:
            raise ValueError(f"{where}: {field}: missing {', '.join(missing)}")
        values = []
        for k in ("focus", "aperture"):
            v = r[k]
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"{where}: {field}.{k}: expected a finite number, got {v!r}")
            values.append(float(v))
        if not isinstance(r["file"], str) or not r["file"]:
            raise ValueError(f"{where}: {field}.file: expected a file name, got {r['file']!r}")
        meta = r.get("meta", {})
        if not isinstance(meta, dict):
            raise ValueError(f"{where}: {field}.meta: expected an object, got {_json_type(meta)}")
        out.append((values[0], values[1], r["file"], meta))
    return out


def _read_npy(folder: Path, where: str, label: str, rel: str) -> np.ndarray:
    """Read the ``.npy`` file `rel` of `folder`, refusing paths that leave it and broken files."""
    if "\x00" in rel:  # before any path call: those raise a bare "embedded null byte"
        raise ValueError(f"{where}: {label} contains a NUL byte ({rel!r}), expected a file name in the folder")
    path = folder / rel
    try:
        inside = not Path(rel).is_absolute() and path.resolve().is_relative_to(folder.resolve())
    except (OSError, RuntimeError) as e:  # a symlink loop
        raise ValueError(f"{where}: {label} cannot be resolved ({e})") from None
    if not inside:
        raise ValueError(f"{where}: {label} points outside the folder")
    if path.is_dir():
        raise ValueError(f"{where}: {label} is a folder, expected a file (.npy)")
    if not path.is_file():
        raise FileNotFoundError(f"{where}: {label} does not exist")
    try:
        with open(path, "rb") as f:
            compressed = f.read(4) == b"PK\x03\x04"  # a zip archive: the .npz of a compressed folder
    except OSError as e:
        raise ValueError(f"{where}: {label} cannot be read ({e})") from None
    if compressed:
        return _read_npz(path, where, label)
    try:
        with open(path, "rb") as f:
            check_npy_size(f, path.stat().st_size)
            a = np.load(f, allow_pickle=False)
    except (ValueError, OSError, EOFError, pickle.UnpicklingError) as e:
        raise ValueError(f"{where}: {label} is not a readable .npy file ({e})") from None
    if not isinstance(a, np.ndarray):
        raise ValueError(f"{where}: {label} is not a .npy array or a .npz archive of one")
    return a


def _read_npz(path: Path, where: str, label: str) -> np.ndarray:
    """The one array of the ``.npz`` `path` (what :func:`_write_array` writes), checked as it is read.

    Refused, naming `label`: an archive that is not one ``.npy`` member, a member whose header promises more
    bytes than the member holds or that claims to inflate past deflate's limit (before anything of the
    promised size is allocated), bytes after the array, and a damaged stream (zipfile's CRC check, which
    reading the member to its end triggers) or a corrupt one (zlib.error).
    """
    problem = "expected a .npz archive of one .npy array (a compressed lfbench folder's)"
    try:
        with zipfile.ZipFile(path) as z:
            members = z.infolist()
            if len(members) != 1 or not members[0].filename.endswith(".npy"):
                names = [m.filename for m in members][:4]
                raise ValueError(f"it holds {len(members)} member(s) {names}")
            info = members[0]
            if info.file_size > _DEFLATE_MAX_RATIO * max(info.compress_size, 1) + 1024:
                raise ValueError(f"its member claims {info.file_size} bytes from {info.compress_size} deflated ones")
            with z.open(info) as member:
                check_npy_size(member, info.file_size)  # its header against the member's size (seeks back)
                a = np.lib.format.read_array(member, allow_pickle=False)
                if member.read(1):
                    raise ValueError("bytes follow the array")
    except (ValueError, OSError, EOFError, zlib.error, zipfile.BadZipFile, zipfile.LargeZipFile, NotImplementedError) as e:
        raise ValueError(f"{where}: {label} is not readable ({e}): {problem}") from None
    return a


def _is_int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _json_type(v) -> str:
    names = {dict: "an object", list: "a list", str: "a string", bool: "a boolean", type(None): "null"}
    return names.get(type(v), "a number")
