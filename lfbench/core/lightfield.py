"""The light-field model: views, grid geometry, ground truth and references.

A :class:`LightField` is what every other part of lfbench passes around:
scene -> render -> **LightField** -> method -> score -> report.

* ``views``: float32 linear RGB, shape ``(S, T, H, W, 3)``, indexed
  ``[row, col]`` with row 0 at the top (see :mod:`lfbench.core.geometry`).
* ``disparity``: pixels per view step *of this grid*, ``d > 0`` nearer than
  the focal plane; either every view's ``(S, T, H, W)`` or the centre view's
  ``(H, W)`` only.
* ``depth``: z-depth along the optical axis (not ray length), ``inf`` for
  rays that hit nothing.
* ``references``: thin-lens images of the centre view keyed by
  ``(focus d_F, aperture rho_A)`` in this grid's units.
* ``view_coords``: ``(S, T, 2)`` camera positions in view steps as
  (row, col); a regular grid has ``view_coords[i, j] == (i, j)``.  Kept
  explicit so that non-grid viewpoints fit later without a new model; they
  may sit off the integer grid but keep their row and column order.

The constructor is the one validator of these arrays: :meth:`LightField.from_arrays`
and :func:`load` go through it, and :func:`load` adds the name of the file
that held a refused array.
"""

from __future__ import annotations

import json
import math
import numbers
import pickle

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lfbench.core.atomic import atomic_dir, write_json
from lfbench.core.geometry import GridGeometry, centre_index

FORMAT = "lfbench.lightfield"  # the on-disk format id (not a module path: it never changes with the code layout)
FORMAT_VERSION = 1
META_FILE = "lightfield.json"


def _frozen(a: np.ndarray | None) -> np.ndarray | None:
    """A read-only view of `a` (the array itself stays writable for its owner)."""
    if a is None:
        return None
    v = a.view()
    v.flags.writeable = False
    return v


@dataclass(frozen=True)
class Reference:
    """A reference refocused image of the centre view (e.g. Mitsuba thin lens)."""

    focus: float  # d_F, px per view step of the owning light field
    aperture: float  # rho_A, in view steps of the owning light field
    image: np.ndarray  # (H, W, 3) float32
    meta: dict = field(default_factory=dict)


class _FieldError(ValueError):
    """A bad value of one field of a light field.

    ``field`` is ``"views"``, ``"disparity"``, ``"depth"``, ``"view_coords"``,
    ``"geometry"`` or ``"references[n]"``: :func:`load` names the file that
    holds it; through the API the message alone names the argument.
    """

    def __init__(self, field: str, message: str):
        super().__init__(message)
        self.field = field


def _numeric(name: str, a) -> np.ndarray:
    a = np.asarray(a)
    if not np.issubdtype(a.dtype, np.number):
        raise _FieldError(name, f"{name} must be numeric, got dtype {a.dtype}")
    return a


def _check_views(views) -> np.ndarray:
    """``views`` as contiguous float32 ``(S, T, H, W, 3)``, finite."""
    views = np.asarray(views)
    if views.ndim != 5:
        raise _FieldError("views", f"views must have shape (S, T, H, W, 3), got shape {views.shape} ({views.dtype})")
    if not np.issubdtype(views.dtype, np.floating):
        raise _FieldError(
            "views",
            f"views must be floating-point linear RGB, got dtype {views.dtype}; "
            "convert 8-bit images with skimage.util.img_as_float and linearise sRGB first",
        )
    if views.shape[-1] != 3:
        raise _FieldError("views", f"views must have 3 colour channels in the last axis, got shape {views.shape}")
    if min(views.shape[:4]) < 1:
        raise _FieldError("views", f"views must not be empty, got shape {views.shape}")
    views = np.ascontiguousarray(views, dtype=np.float32)
    if not np.isfinite(views).all():
        raise _FieldError("views", "views contain NaN or Inf values")
    return views


def _check_disparity(disparity, stack: tuple[int, int, int, int]) -> np.ndarray:
    """Disparity as float32, every view's ``(S, T, H, W)`` or the centre's ``(H, W)``, finite."""
    S, T, H, W = stack
    disparity = _numeric("disparity", disparity).astype(np.float32, copy=False)
    if disparity.shape not in ((S, T, H, W), (H, W)):
        raise _FieldError(
            "disparity",
            f"disparity must have shape (S, T, H, W)={(S, T, H, W)} or (H, W)={(H, W)}, got {disparity.shape}",
        )
    if not np.isfinite(disparity).all():
        raise _FieldError("disparity", "disparity contains NaN or Inf values")
    return disparity


def _check_depth(depth, stack: tuple[int, int, int, int] | None) -> np.ndarray:
    """Depth as float32, > 0 with ``inf`` for misses; its shape is checked against `stack` when given."""
    depth = _numeric("depth", depth).astype(np.float32, copy=False)
    if stack is not None and depth.shape not in (stack, stack[2:]):
        raise _FieldError("depth", f"depth must have shape {stack} or {stack[2:]}, got {depth.shape}")
    if np.isnan(depth).any() or (depth <= 0).any():
        raise _FieldError("depth", "depth must be > 0 (inf for misses), got NaN or non-positive values")
    return depth


def _check_view_coords(view_coords, S: int, T: int) -> np.ndarray:
    """``(S, T, 2)`` float64 positions, finite and in grid order.

    Views may sit off the integer grid (jittered or irregular spacing, see
    the module docstring), but each must stay in its row and column: the row
    coordinate increases down every column of views and the column
    coordinate along every row, as the ``[row, col]`` index says.
    """
    if view_coords is None:
        ii, jj = np.meshgrid(np.arange(S, dtype=np.float64), np.arange(T, dtype=np.float64), indexing="ij")
        return np.stack([ii, jj], axis=-1)
    view_coords = _numeric("view_coords", view_coords).astype(np.float64, copy=False)
    if view_coords.shape != (S, T, 2):
        raise _FieldError("view_coords", f"view_coords must have shape {(S, T, 2)}, got {view_coords.shape}")
    if not np.isfinite(view_coords).all():
        raise _FieldError("view_coords", "view_coords contain NaN or Inf values")
    rows_back = np.diff(view_coords[..., 0], axis=0) <= 0
    cols_back = np.diff(view_coords[..., 1], axis=1) <= 0
    for back, step, axis in ((rows_back, (1, 0), "row"), (cols_back, (0, 1), "column")):
        if back.any():
            i, j = (int(x) for x in np.argwhere(back)[0])
            i2, j2 = i + step[0], j + step[1]
            raise _FieldError(
                "view_coords",
                f"view_coords leave the grid order: view {(i2, j2)} at {view_coords[i2, j2].tolist()} must have a "
                f"larger {axis} coordinate than view {(i, j)} at {view_coords[i, j].tolist()}",
            )
    return view_coords


def _check_reference(n: int, ref, image_shape: tuple[int, int]) -> None:
    """A :class:`Reference` with finite focus/aperture and a finite float ``(H, W, 3)`` image."""
    field = f"references[{n}]"
    if not isinstance(ref, Reference):
        raise _FieldError(field, f"{field} must be a Reference, got {type(ref).__name__}")
    for name in ("focus", "aperture"):
        v = getattr(ref, name)
        if isinstance(v, bool) or not isinstance(v, numbers.Real) or not math.isfinite(v):
            raise _FieldError(field, f"reference {name} must be a finite number, got {v!r}")
    image = ref.image
    if not isinstance(image, np.ndarray) or image.shape != (*image_shape, 3):
        got = image.shape if isinstance(image, np.ndarray) else type(image).__name__
        raise _FieldError(field, f"reference image must have shape {(*image_shape, 3)}, got {got}")
    if not np.issubdtype(image.dtype, np.floating):
        raise _FieldError(field, f"reference image must be floating-point linear RGB, got dtype {image.dtype}")
    if not np.isfinite(image).all():
        raise _FieldError(field, "reference image contains NaN or Inf values")
    if not isinstance(ref.meta, dict):
        raise _FieldError(field, f"reference meta must be a dict, got {type(ref.meta).__name__}")


class LightField:
    """A grid of sub-aperture views with optional geometry, ground truth and references."""

    def __init__(
        self,
        views: np.ndarray,
        *,
        geometry: GridGeometry | None = None,
        disparity: np.ndarray | None = None,
        depth: np.ndarray | None = None,
        view_coords: np.ndarray | None = None,
        references: list[Reference] | None = None,
        meta: dict | None = None,
    ):
        """Check and store the arrays (see the module docstring); bad ones raise ValueError naming them."""
        views = _check_views(views)
        S, T, H, W, _ = views.shape
        if geometry is not None and not isinstance(geometry, GridGeometry):
            raise _FieldError("geometry", f"geometry must be a GridGeometry or None, got {type(geometry).__name__}")
        self.views = views
        self.geometry = geometry
        self._disparity = None if disparity is None else _check_disparity(disparity, (S, T, H, W))
        self._depth = None if depth is None else _check_depth(depth, (S, T, H, W))
        self.view_coords = _check_view_coords(view_coords, S, T)
        self.references: list[Reference] = list(references or [])
        for n, ref in enumerate(self.references):
            _check_reference(n, ref, (H, W))
        self.meta: dict = dict(meta or {})

    # ------------------------------------------------------------------ build
    @classmethod
    def from_arrays(
        cls,
        views,
        *,
        disparity=None,
        depth=None,
        baseline: float | None = None,
        focal_px: float | None = None,
        focus_distance: float | None = None,
        meta: dict | None = None,
    ) -> "LightField":
        """Build a light field from arrays.

        Geometry (``baseline``, ``focal_px``, ``focus_distance``) is optional
        when ``disparity`` is given; with ``depth`` alone it is required and
        disparity follows from Eq. 2.
        """
        given = [v is not None for v in (baseline, focal_px, focus_distance)]
        geometry = None
        if all(given):
            geometry = GridGeometry(float(baseline), float(focal_px), float(focus_distance))
        elif any(given):
            missing = [n for n, g in zip(("baseline", "focal_px", "focus_distance"), given) if not g]
            raise ValueError(f"geometry needs baseline, focal_px and focus_distance together; missing {missing}")
        if depth is not None:
            # Refuse bad depth before Eq. 2 turns it into disparity; the
            # constructor checks it again with everything else.
            shape = np.shape(views)
            _check_depth(depth, tuple(shape[:4]) if len(shape) == 5 else None)
        if depth is not None and disparity is None:
            if geometry is None:
                raise ValueError("depth without disparity needs baseline, focal_px and focus_distance (Eq. 2)")
            disparity = geometry.depth_to_disparity(depth).astype(np.float32)
        return cls(views, geometry=geometry, disparity=disparity, depth=depth, meta=meta)

    # ------------------------------------------------------------ properties
    @property
    def grid_shape(self) -> tuple[int, int]:
        return self.views.shape[0], self.views.shape[1]

    @property
    def image_shape(self) -> tuple[int, int]:
        return self.views.shape[2], self.views.shape[3]

    @property
    def centre_index(self) -> tuple[int, int]:
        return centre_index(*self.grid_shape)

    @property
    def centre(self) -> np.ndarray:
        """The centre view ``(H, W, 3)``."""
        return self.views[self.centre_index]

    @property
    def disparity(self) -> np.ndarray | None:
        """Every view's disparity ``(S, T, H, W)``, or None if only the centre's is known."""
        d = self._disparity
        return d if d is not None and d.ndim == 4 else None

    @property
    def centre_disparity(self) -> np.ndarray | None:
        """The centre view's disparity ``(H, W)``, or None."""
        d = self._disparity
        if d is None:
            return None
        return d[self.centre_index] if d.ndim == 4 else d

    @property
    def depth(self) -> np.ndarray | None:
        return self._depth

    @property
    def disparity_scale(self) -> int:
        """How many original view steps one step of this grid spans (product of subsamplings)."""
        return int(self.meta.get("disparity_scale", 1))

    def disparity_range(self) -> tuple[float, float]:
        """(d_min, d_max) of the centre view's disparity, over pixels that hit something.

        Rays that miss (depth ``inf``) carry the disparity at infinity, which is
        not part of the scene's range.
        """
        d = self.centre_disparity
        if d is None:
            raise ValueError("this light field has no disparity")
        z = self._depth
        if z is not None:
            zc = z[self.centre_index] if z.ndim == 4 else z
            if np.isfinite(zc).any():
                d = d[np.isfinite(zc)]
        return float(d.min()), float(d.max())

    def view_offsets(self, centre: tuple[float, float] | None = None) -> np.ndarray:
        """``(S, T, 2)`` offsets (i - i_r, j - j_r) of every view from the refocus position."""
        if centre is None:
            c = self.view_coords[self.centre_index]
        else:
            c = np.asarray(centre, dtype=np.float64)
            if c.shape != (2,) or not np.isfinite(c).all():
                raise ValueError(f"centre must be a pair (i_r, j_r) of finite numbers, got {centre!r}")
        return self.view_coords - c

    def read_only(self) -> "LightField":
        """This light field with every array behind a read-only view (no copy): what a method receives.

        A method that writes into ``views``, the disparity, the depth,
        ``view_coords`` or a reference image raises ValueError instead of
        silently corrupting the scores of every method run after it.
        """
        import copy
        import dataclasses

        ro = copy.copy(self)
        ro.views = _frozen(self.views)
        ro._disparity = _frozen(self._disparity)
        ro._depth = _frozen(self._depth)
        ro.view_coords = _frozen(self.view_coords)
        ro.references = [dataclasses.replace(r, image=_frozen(r.image)) for r in self.references]
        ro.meta = copy.deepcopy(self.meta)
        return ro

    def view_index(self, position) -> tuple[int, int] | None:
        """``(i, j)`` of the view whose camera sits at grid position ``position`` (view steps), else None.

        Positions match to ``np.isclose`` (a subsampled grid's coordinates are
        exact multiples); the first match in row-major order wins.
        """
        hits = np.argwhere(np.all(np.isclose(self.view_coords, np.asarray(position, np.float64)), axis=-1))
        return (int(hits[0][0]), int(hits[0][1])) if len(hits) else None

    def reference(self, focus: float, aperture: float, *, tol: float = 1e-6) -> Reference | None:
        """The stored reference at (focus, aperture), or None."""
        for r in self.references:
            if abs(r.focus - focus) <= tol * max(1.0, abs(focus)) and abs(r.aperture - aperture) <= tol * max(1.0, aperture):
                return r
        return None

    def add_reference(self, focus: float, aperture: float, image, **meta) -> None:
        """Store `image` (converted to float32) as the reference at (focus, aperture), replacing one there."""
        ref = Reference(float(focus), float(aperture), np.asarray(image, dtype=np.float32), dict(meta))
        _check_reference(len(self.references), ref, self.image_shape)
        old = self.reference(focus, aperture)
        self.references = [r for r in self.references if r is not old]
        self.references.append(ref)

    # ------------------------------------------------------------- subsample
    def subsample(self, alpha_s: int) -> "LightField":
        """Keep views ``c + k * alpha_s`` counted from the centre view ``c`` on each axis.

        9 views: alpha 2 -> 0,2,4,6,8; alpha 3 -> 1,4,7; alpha 4 -> 0,4,8.
        One view step of the result spans ``alpha_s`` steps of this one, so
        disparities (and reference focus) are multiplied by ``alpha_s``,
        apertures divided by it, and the baseline multiplied.
        """
        if isinstance(alpha_s, bool) or not isinstance(alpha_s, (int, np.integer)) or alpha_s < 1:
            raise ValueError(f"alpha_s must be an integer >= 1, got {alpha_s!r}")
        alpha_s = int(alpha_s)
        S, T = self.grid_shape
        ci, cj = self.centre_index
        rows = np.arange(ci % alpha_s, S, alpha_s)
        cols = np.arange(cj % alpha_s, T, alpha_s)
        sel = np.ix_(rows, cols)
        d = self._disparity
        if d is not None:
            d = d[sel] * alpha_s if d.ndim == 4 else d * alpha_s
        z = self._depth
        if z is not None and z.ndim == 4:
            z = z[sel]
        coords = self.view_coords[sel]
        coords = (coords - coords[0, 0]) / alpha_s
        meta = dict(self.meta)
        src_rows = np.asarray(meta.get("source_rows", np.arange(S)))[rows]
        src_cols = np.asarray(meta.get("source_cols", np.arange(T)))[cols]
        meta.update(
            disparity_scale=self.disparity_scale * alpha_s,
            alpha_s=meta.get("alpha_s", 1) * alpha_s,
            source_rows=src_rows.tolist(),
            source_cols=src_cols.tolist(),
        )
        refs = [Reference(r.focus * alpha_s, r.aperture / alpha_s, r.image, dict(r.meta)) for r in self.references]
        return LightField(
            self.views[sel],
            geometry=self.geometry.scaled(alpha_s) if self.geometry else None,
            disparity=d,
            depth=z,
            view_coords=coords,
            references=refs,
            meta=meta,
        )

    # --------------------------------------------------------------- storage
    def save(self, folder: str | Path) -> Path:
        """Write to `folder` atomically (lossless .npy arrays plus lightfield.json)."""
        folder = Path(folder)
        with atomic_dir(folder, marker=META_FILE) as tmp:
            arrays = {"views": self.views, "view_coords": self.view_coords}
            if self._disparity is not None:
                arrays["disparity"] = self._disparity
            if self._depth is not None:
                arrays["depth"] = self._depth
            for name, a in arrays.items():
                np.save(tmp / f"{name}.npy", a, allow_pickle=False)
            refs = []
            for n, r in enumerate(self.references):
                fname = f"reference_{n:03d}.npy"
                np.save(tmp / fname, r.image, allow_pickle=False)
                refs.append({"focus": r.focus, "aperture": r.aperture, "file": fname, "meta": r.meta})
            doc = {
                "format": FORMAT,
                "version": FORMAT_VERSION,
                "shape": list(self.views.shape),
                "geometry": self.geometry.to_dict() if self.geometry else None,
                "arrays": {name: f"{name}.npy" for name in arrays},
                "references": refs,
                "meta": self.meta,
            }
            write_json(tmp / META_FILE, doc)
        return folder

    def __repr__(self) -> str:
        S, T, H, W, _ = self.views.shape
        disp = "none" if self._disparity is None else ("all views" if self._disparity.ndim == 4 else "centre")
        return (
            f"LightField({S}x{T} views of {H}x{W}, disparity={disp}, "
            f"references={len(self.references)}, geometry={self.geometry})"
        )


ARRAY_NAMES = ("views", "view_coords", "disparity", "depth")


@dataclass(frozen=True)
class _Doc:
    """The checked contents of a ``lightfield.json``."""

    shape: tuple[int, ...] | None
    geometry: GridGeometry | None
    arrays: dict  # array name -> file name relative to the folder
    references: list  # of (focus, aperture, file name, meta)
    meta: dict


def load(folder: str | Path, *, linear: bool = False) -> LightField:
    """Load a light field written by :meth:`LightField.save`, or a folder in another tool's layout.

    A folder without ``lightfield.json`` is read by :func:`lfbench.core.formats.load_folder`: the HCI
    4D benchmark's, the Stanford archive's gantry names, plain PNG views (``R_C.png``, ``RR_CC.png``,
    ``RRCC.png``); ``linear`` says that its PNGs hold linear values, not sRGB.

    Anything that is not such a folder raises one ValueError (FileNotFoundError
    for a missing file) naming the file, the field and what was expected:
    malformed JSON, a field of the wrong type, a file outside the folder
    (``..``, absolute, or a symlink out of it), an unreadable or truncated
    ``.npy``, or arrays the :class:`LightField` constructor refuses.
    """
    folder = Path(folder)
    meta_path = folder / META_FILE
    if not meta_path.is_file():
        if not folder.is_dir():
            raise FileNotFoundError(f"{folder} is not a light field folder (no {META_FILE})")
        from lfbench.core.formats import load_folder

        return load_folder(folder, linear=linear)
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
    try:
        return LightField(
            views,
            geometry=doc.geometry,
            disparity=arrays.get("disparity"),
            depth=arrays.get("depth"),
            view_coords=arrays.get("view_coords"),
            references=refs,
            meta=doc.meta,
        )
    except _FieldError as e:
        raise ValueError(f"{where}: {labels.get(e.field, e.field)}: {e}") from None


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
    path = folder / rel
    try:
        inside = not Path(rel).is_absolute() and path.resolve().is_relative_to(folder.resolve())
    except (OSError, RuntimeError) as e:  # a symlink loop
        raise ValueError(f"{where}: {label} cannot be resolved ({e})") from None
    if not inside or "\x00" in rel:
        raise ValueError(f"{where}: {label} points outside the folder")
    if not path.is_file():
        raise FileNotFoundError(f"{where}: {label} does not exist" + (" as a file" if path.exists() else ""))
    try:
        with open(path, "rb") as f:
            _check_npy_size(f, path.stat().st_size)
            a = np.load(f, allow_pickle=False)
    except (ValueError, OSError, EOFError, pickle.UnpicklingError) as e:
        raise ValueError(f"{where}: {label} is not a readable .npy file ({e})") from None
    if not isinstance(a, np.ndarray):
        raise ValueError(f"{where}: {label} is a .npz archive, expected a .npy array")
    return a


def _check_npy_size(f, size: int) -> None:
    """Refuse an empty or truncated ``.npy`` before numpy allocates what its header promises."""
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


def _is_int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _json_type(v) -> str:
    names = {dict: "an object", list: "a list", str: "a string", bool: "a boolean", type(None): "null"}
    return names.get(type(v), "a number")
