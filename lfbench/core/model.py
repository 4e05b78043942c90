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
* ``references``: thin-lens images keyed by ``(focus d_F, aperture rho_A)``
  in this grid's units and their lens (``meta["lens"]``, a
  :meth:`lfbench.core.lens.Lens.key`; absent for the paper's lens: a disk, a
  flat focal plane, the centre view).
* ``view_coords``: ``(S, T, 2)`` camera positions in view steps as
  (row, col); a regular grid has ``view_coords[i, j] == (i, j)``.  Kept
  explicit so that viewpoints off a regular grid fit the same model: they
  may sit off the integer grid but keep their row and column order.

The constructor is the one validator of these arrays (:mod:`lfbench.core.fields`):
:meth:`LightField.from_arrays` and :func:`lfbench.core.lightfield.load` go
through it, and ``load`` adds the name of the file that held a refused array.
:meth:`LightField.save` writes the folder that ``load`` reads
(:mod:`lfbench.core.folder`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lfbench.core.fields import (
    FieldError,
    Reference,
    check_depth,
    check_disparity,
    check_reference,
    check_view_coords,
    check_views,
    read_only_view,
)
from lfbench.core.folder import write_folder
from lfbench.core.geometry import GridGeometry, centre_index
from lfbench.core.lens import key_on_subgrid, lens_key, same_key
from lfbench.core.rules import alpha_s_problem, subgrid_indices

__all__ = ["LightField", "Reference"]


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
        views = check_views(views)
        S, T, H, W, _ = views.shape
        if geometry is not None and not isinstance(geometry, GridGeometry):
            raise FieldError("geometry", f"geometry must be a GridGeometry or None, got {type(geometry).__name__}")
        self.views = views
        self.geometry = geometry
        self._disparity = None if disparity is None else check_disparity(disparity, (S, T, H, W))
        self._depth = None if depth is None else check_depth(depth, (S, T, H, W))
        self.view_coords = check_view_coords(view_coords, S, T)
        self.references: list[Reference] = list(references or [])
        for n, ref in enumerate(self.references):
            check_reference(n, ref, (H, W))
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
            check_depth(depth, tuple(shape[:4]) if len(shape) == 5 else None)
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
        ro.views = read_only_view(self.views)
        ro._disparity = read_only_view(self._disparity)
        ro._depth = read_only_view(self._depth)
        ro.view_coords = read_only_view(self.view_coords)
        ro.references = [dataclasses.replace(r, image=read_only_view(r.image)) for r in self.references]
        ro.meta = copy.deepcopy(self.meta)
        return ro

    def without_truth(self, *, keep_disparity: bool = False) -> "LightField":
        """This light field as a method may see it: its views, grid and geometry, none of its references (the
        images the methods are scored against) and - unless ``keep_disparity`` (a row labelled ground truth) -
        no disparity or depth, so that a method given an estimate or nothing cannot read the ground truth.
        No copy of the views; ``meta`` copied."""
        import copy

        out = copy.copy(self)
        out.references = []
        if not keep_disparity:
            out._disparity = out._depth = None
        out.meta = copy.deepcopy(self.meta)
        return out

    def view_index(self, position) -> tuple[int, int] | None:
        """``(i, j)`` of the view whose camera sits at grid position ``position`` (view steps), else None.

        Positions match to ``np.isclose`` (a subsampled grid's coordinates are
        exact multiples); the first match in row-major order wins.
        """
        hits = np.argwhere(np.all(np.isclose(self.view_coords, np.asarray(position, np.float64)), axis=-1))
        return (int(hits[0][0]), int(hits[0][1])) if len(hits) else None

    def reference(self, focus: float, aperture: float, *, lens=None, tol: float = 1e-6) -> Reference | None:
        """The stored reference at (focus, aperture) taken with `lens`, or None.

        `lens` is a :class:`lfbench.core.lens.Lens`, its key, or None for the paper's lens (a disk, a flat
        plane, the centre view); a reference's lens is its ``meta["lens"]`` (absent: the paper's).  Focus,
        aperture and the lens's numbers match within `tol` relative (at least `tol` absolute).
        """
        key = lens_key(lens)
        for r in self.references:
            if (abs(r.focus - focus) <= tol * max(1.0, abs(focus)) and abs(r.aperture - aperture) <= tol * max(1.0, aperture)
                    and same_key(r.meta.get("lens", {}), key, tol)):
                return r
        return None

    def add_reference(self, focus: float, aperture: float, image, **meta) -> None:
        """Store `image` (converted to float32) as the reference at (focus, aperture), replacing one there.

        ``lens=`` in `meta` (a :class:`lfbench.core.lens.Lens` or its key) is kept as ``meta["lens"]``, the key,
        and left out for the paper's lens, so that a reference with the default lens is one made before lenses
        existed; the reference replaced is the one at the same (focus, aperture) and lens.
        """
        meta = dict(meta)
        key = lens_key(meta.pop("lens", None))
        if key:
            meta["lens"] = key
        ref = Reference(float(focus), float(aperture), np.asarray(image, dtype=np.float32), meta)
        check_reference(len(self.references), ref, self.image_shape)
        old = self.reference(focus, aperture, lens=key)
        self.references = [r for r in self.references if r is not old]
        self.references.append(ref)

    # ------------------------------------------------------------- subsample
    def subsample(self, alpha_s: int) -> "LightField":
        """Keep views ``c + k * alpha_s`` counted from the centre view ``c`` on each axis
        (:func:`lfbench.core.rules.subgrid_indices`).

        One view step of the result spans ``alpha_s`` steps of this one, so
        disparities (and reference focus) are multiplied by ``alpha_s``,
        apertures divided by it, and the baseline multiplied; a reference's lens
        (``meta["lens"]``) has its tilt multiplied and its viewpoint offset divided
        (:func:`lfbench.core.lens.key_on_subgrid`).
        """
        problem = alpha_s_problem(alpha_s)
        if problem:
            raise ValueError(f"alpha_s {problem}")
        alpha_s = int(alpha_s)
        S, T = self.grid_shape
        rows = subgrid_indices(S, alpha_s)
        cols = subgrid_indices(T, alpha_s)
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
        refs = [Reference(r.focus * alpha_s, r.aperture / alpha_s, r.image, _meta_on_subgrid(r.meta, alpha_s))
                for r in self.references]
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
    def save(self, folder: str | Path, compress: bool = False) -> Path:
        """Write to `folder` atomically (lossless .npy arrays plus lightfield.json, :mod:`lfbench.core.folder`;
        with `compress`, each array deflated into an .npz where that saves 20 %)."""
        arrays = {"views": self.views, "view_coords": self.view_coords}
        if self._disparity is not None:
            arrays["disparity"] = self._disparity
        if self._depth is not None:
            arrays["depth"] = self._depth
        return write_folder(folder, arrays, self.references, self.geometry, self.meta, compress=compress)

    def __repr__(self) -> str:
        S, T, H, W, _ = self.views.shape
        disp = "none" if self._disparity is None else ("all views" if self._disparity.ndim == 4 else "centre")
        return (
            f"LightField({S}x{T} views of {H}x{W}, disparity={disp}, "
            f"references={len(self.references)}, geometry={self.geometry})"
        )


def _meta_on_subgrid(meta: dict, alpha_s: int) -> dict:
    """A reference's meta with its lens (if any) in the view steps of the alpha_s sub-grid."""
    out = dict(meta)
    if "lens" in out:
        out["lens"] = key_on_subgrid(out["lens"], alpha_s)
    return out
