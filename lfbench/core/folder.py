"""The lfbench light-field folder: ``lightfield.json`` and lossless ``.npy`` arrays, written and read.

A folder holds ``lightfield.json`` (the format id :data:`FORMAT`, its
:data:`FORMAT_VERSION`, the shape of the views, the geometry, the file of
each array and reference, the metadata) beside one ``.npy`` file per array
(``views``, ``view_coords`` and, where known, ``disparity`` and ``depth``)
and per reference image.  :func:`write_folder` writes it atomically;
:func:`read_folder` reads it back and refuses, with one ValueError
(FileNotFoundError for a missing file) naming the file, the field and what
was expected, anything that is not such a folder: malformed JSON, a field of
the wrong type, a file outside the folder (``..``, absolute, or a symlink
out of it), an unreadable or truncated ``.npy``.

``lightfield.json`` also lists the sha256 of each ``.npy`` file it names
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
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lfbench.core.atomic import atomic_dir, write_json
from lfbench.core.checked import check_npy_size, digest_file
from lfbench.core.fields import Reference
from lfbench.core.geometry import GridGeometry

FORMAT = "lfbench.lightfield"  # the on-disk format id (not a module path: it never changes with the code layout)
FORMAT_VERSION = 1
META_FILE = "lightfield.json"
ARRAY_NAMES = ("views", "view_coords", "disparity", "depth")


def write_folder(folder: str | Path, arrays: dict, references: list[Reference], geometry: GridGeometry | None,
                 meta: dict) -> Path:
    """Write `arrays` (name -> array, ``views`` among them), the reference images and ``lightfield.json``
    to `folder` atomically (see module docstring); returns `folder`."""
    folder = Path(folder)
    with atomic_dir(folder, marker=META_FILE) as tmp:
        hashes = {}
        for name, a in arrays.items():
            np.save(tmp / f"{name}.npy", a, allow_pickle=False)
            hashes[f"{name}.npy"] = digest_file(tmp / f"{name}.npy")
        refs = []
        for n, r in enumerate(references):
            fname = f"reference_{n:03d}.npy"
            np.save(tmp / fname, r.image, allow_pickle=False)
            hashes[fname] = digest_file(tmp / fname)
            refs.append({"focus": r.focus, "aperture": r.aperture, "file": fname, "meta": r.meta})
        doc = {
            "format": FORMAT,
            "version": FORMAT_VERSION,
            "shape": list(arrays["views"].shape),
            "geometry": geometry.to_dict() if geometry else None,
            "arrays": {name: f"{name}.npy" for name in arrays},
            "references": refs,
            "meta": meta,
            "sha256": hashes,
        }
        write_json(tmp / META_FILE, doc)
    return folder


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
            check_npy_size(f, path.stat().st_size)
            a = np.load(f, allow_pickle=False)
    except (ValueError, OSError, EOFError, pickle.UnpicklingError) as e:
        raise ValueError(f"{where}: {label} is not a readable .npy file ({e})") from None
    if not isinstance(a, np.ndarray):
        raise ValueError(f"{where}: {label} is a .npz archive, expected a .npy array")
    return a


def _is_int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _json_type(v) -> str:
    names = {dict: "an object", list: "a list", str: "a string", bool: "a boolean", type(None): "null"}
    return names.get(type(v), "a number")
