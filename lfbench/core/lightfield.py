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
  explicit so that non-grid viewpoints fit later without a new model.
"""

from __future__ import annotations

import json

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lfbench.core.atomic import atomic_dir, write_json
from lfbench.core.geometry import GridGeometry, centre_index

FORMAT = "lfbench.core.lightfield"
FORMAT_VERSION = 1
META_FILE = "lightfield.json"


@dataclass(frozen=True)
class Reference:
    """A reference refocused image of the centre view (e.g. Mitsuba thin lens)."""

    focus: float  # d_F, px per view step of the owning light field
    aperture: float  # rho_A, in view steps of the owning light field
    image: np.ndarray  # (H, W, 3) float32
    meta: dict = field(default_factory=dict)


def _check_image_stack(name: str, a, ndim: int, shape_hint: str) -> np.ndarray:
    a = np.asarray(a)
    if a.ndim != ndim:
        raise ValueError(f"{name} must have shape {shape_hint}, got shape {a.shape} ({a.dtype})")
    if not np.issubdtype(a.dtype, np.number):
        raise ValueError(f"{name} must be numeric, got dtype {a.dtype}")
    return a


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
        views = _check_image_stack("views", views, 5, "(S, T, H, W, 3)")
        if not np.issubdtype(views.dtype, np.floating):
            raise ValueError(
                f"views must be floating-point linear RGB, got dtype {views.dtype}; "
                "convert 8-bit images with skimage.util.img_as_float and linearise sRGB first"
            )
        if views.shape[-1] != 3:
            raise ValueError(f"views must have 3 colour channels in the last axis, got shape {views.shape}")
        if min(views.shape[:4]) < 1:
            raise ValueError(f"views must not be empty, got shape {views.shape}")
        views = np.ascontiguousarray(views, dtype=np.float32)
        if not np.isfinite(views).all():
            raise ValueError("views contain NaN or Inf values")
        S, T, H, W, _ = views.shape
        self.views = views
        self.geometry = geometry
        if disparity is not None:
            disparity = np.asarray(disparity, dtype=np.float32)
            if disparity.shape not in ((S, T, H, W), (H, W)):
                raise ValueError(
                    f"disparity must have shape (S, T, H, W)={(S, T, H, W)} or (H, W)={(H, W)}, "
                    f"got {disparity.shape}"
                )
            if not np.isfinite(disparity).all():
                raise ValueError("disparity contains NaN or Inf values")
        if depth is not None:
            depth = np.asarray(depth, dtype=np.float32)
            if depth.shape not in ((S, T, H, W), (H, W)):
                raise ValueError(f"depth must have shape {(S, T, H, W)} or {(H, W)}, got {depth.shape}")
            if np.isnan(depth).any() or (depth <= 0).any():
                raise ValueError("depth must be > 0 (inf for misses), got NaN or non-positive values")
        self._disparity = disparity
        self._depth = depth
        if view_coords is None:
            ii, jj = np.meshgrid(np.arange(S, dtype=np.float64), np.arange(T, dtype=np.float64), indexing="ij")
            view_coords = np.stack([ii, jj], axis=-1)
        view_coords = np.asarray(view_coords, dtype=np.float64)
        if view_coords.shape != (S, T, 2):
            raise ValueError(f"view_coords must have shape {(S, T, 2)}, got {view_coords.shape}")
        self.view_coords = view_coords
        self.references: list[Reference] = list(references or [])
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
            z = np.asarray(depth, dtype=np.float64)
            if np.isnan(z).any() or (z <= 0).any():
                raise ValueError("depth must be > 0 (inf for misses), got NaN or non-positive values")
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
        image = np.asarray(image, dtype=np.float32)
        if image.shape != (*self.image_shape, 3):
            raise ValueError(f"reference image must have shape {(*self.image_shape, 3)}, got {image.shape}")
        if not np.isfinite(image).all():
            raise ValueError("reference image contains NaN or Inf values")
        old = self.reference(focus, aperture)
        self.references = [r for r in self.references if r is not old]
        self.references.append(Reference(float(focus), float(aperture), image, dict(meta)))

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


def load(folder: str | Path) -> LightField:
    """Load a light field written by :meth:`LightField.save`."""
    folder = Path(folder)
    meta_path = folder / META_FILE
    if not meta_path.is_file():
        raise FileNotFoundError(f"{folder} is not a light field folder (no {META_FILE})")
    doc = json.loads(meta_path.read_text())
    if doc.get("format") != FORMAT:
        raise ValueError(f"{meta_path} is not an lfbench light field (format={doc.get('format')!r})")
    if doc.get("version", 0) > FORMAT_VERSION:
        raise ValueError(f"{meta_path} has format version {doc['version']}, this lfbench reads <= {FORMAT_VERSION}")
    arrays = {name: np.load(folder / fname, allow_pickle=False) for name, fname in doc["arrays"].items()}
    refs = [
        Reference(float(r["focus"]), float(r["aperture"]), np.load(folder / r["file"], allow_pickle=False), r.get("meta", {}))
        for r in doc.get("references", [])
    ]
    geometry = GridGeometry.from_dict(doc["geometry"]) if doc.get("geometry") else None
    return LightField(
        arrays["views"],
        geometry=geometry,
        disparity=arrays.get("disparity"),
        depth=arrays.get("depth"),
        view_coords=arrays.get("view_coords"),
        references=refs,
        meta=doc.get("meta", {}),
    )


