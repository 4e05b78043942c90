"""Light fields in and out: :class:`LightField`, :func:`load` of any light-field folder, the lfbench format.

The parts live in one module each, in the order they import one another:

* :mod:`lfbench.core.fields`: :class:`Reference` and the checks of every
  array of a light field;
* :mod:`lfbench.core.folder`: the lfbench folder (``lightfield.json`` and
  ``.npy`` arrays), written by :meth:`LightField.save`;
* :mod:`lfbench.core.model`: the :class:`LightField` class;
* :mod:`lfbench.core.formats`: other tools' folders (HCI, Stanford, PNG
  views), read as a :class:`LightField`;
* this module: :func:`load`, which reads either kind of folder, and the
  names the rest of lfbench imports from here.
"""

from __future__ import annotations

from pathlib import Path

from lfbench.core.fields import FieldError, Reference
from lfbench.core.folder import ARRAY_NAMES, FORMAT, FORMAT_VERSION, META_FILE, read_folder
from lfbench.core.formats import load_folder
from lfbench.core.model import LightField

__all__ = ["ARRAY_NAMES", "FORMAT", "FORMAT_VERSION", "META_FILE", "LightField", "Reference", "load"]


def load(folder: str | Path, *, linear: bool = False) -> LightField:
    """Load a light field written by :meth:`LightField.save`, or a folder in another tool's layout.

    A folder without ``lightfield.json`` is read by :func:`lfbench.core.formats.load_folder`: the HCI
    4D benchmark's, the Stanford archive's gantry names, plain PNG views (``R_C.png``, ``RR_CC.png``,
    ``RRCC.png``); ``linear`` says that its PNGs hold linear values, not sRGB.

    Anything that is not such a folder raises one ValueError (FileNotFoundError
    for a missing file, NotADirectoryError for a file given as the folder,
    IsADirectoryError for a folder where a PFM file belongs) naming the file, the
    field and what was expected: a path with a NUL byte,
    malformed JSON, a field of the wrong type, a file outside the folder
    (``..``, absolute, or a symlink out of it), an unreadable or truncated
    ``.npy`` (:func:`lfbench.core.folder.read_folder`), or arrays the
    :class:`LightField` constructor refuses.
    """
    if "\x00" in str(folder):
        raise ValueError(f"{str(folder)!r}: contains a NUL byte, expected the path of a light field folder")
    folder = Path(folder)
    if not (folder / META_FILE).is_file():
        if folder.exists() and not folder.is_dir():
            hint = f": give its folder, {folder.parent}" if folder.name == META_FILE else ""
            raise NotADirectoryError(f"{folder} is not a light field folder: it is a file{hint}")
        if not folder.is_dir():
            raise FileNotFoundError(f"{folder} is not a light field folder: it does not exist")
        return load_folder(folder, linear=linear)
    saved = read_folder(folder)
    try:
        return LightField(
            saved.arrays["views"],
            geometry=saved.geometry,
            disparity=saved.arrays.get("disparity"),
            depth=saved.arrays.get("depth"),
            view_coords=saved.arrays.get("view_coords"),
            references=saved.references,
            meta=saved.meta,
        )
    except FieldError as e:
        raise ValueError(f"{saved.where}: {saved.labels.get(e.field, e.field)}: {e}") from None
