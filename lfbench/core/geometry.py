"""Camera-grid geometry and the depth <-> disparity relation (paper Eq. 1-2).

Conventions (the same everywhere in lfbench, see README "Conventions"):

* Views are indexed ``[row, col] = [i, j]``; row 0 is the *top* row of the
  camera array (HCI's Cam000 is top-left).  Camera (i, j) sits at
  ``x = (j - c_j) * b`` (right is +x) and ``y = -(i - c_i) * b`` (up is +y).
* All cameras look along +z with parallel optical axes; their principal
  points are offset so that the frustums coincide on the plane ``z = Z_F``
  (the paper's *global focal plane*, Fig. 1).
* Disparity is in pixels per view step, ``d > 0`` for points *nearer* than
  the focal plane (HCI's sign).  A point at pixel ``(k0, l0)`` of the
  reference view ``(i_r, j_r)`` appears in view ``(i, j)`` at
  ``(k0 - (i - i_r) * d, l0 - (j - j_r) * d)``.

Eq. 2 of the paper, ``Z = b f_px / (d + b f_px / Z_F)``, then holds with this
sign: ``d = b f_px / Z - b f_px / Z_F`` is positive for ``Z < Z_F``.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

import numpy as np

_FIELDS = ("baseline", "focal_px", "focus_distance")


@dataclass(frozen=True)
class GridGeometry:
    """Metric geometry of a camera grid.

    Parameters
    ----------
    baseline : float
        Distance ``b`` between neighbouring cameras, in scene units.
    focal_px : float
        Focal length in pixels ``f_px`` (``f / pixel size``).
    focus_distance : float
        Distance ``Z_F`` of the plane where all frustums coincide.
    """

    baseline: float
    focal_px: float
    focus_distance: float

    def __post_init__(self):
        for name in _FIELDS:
            v = getattr(self, name)
            try:
                ok = math.isfinite(float(v)) and v > 0
            except (TypeError, ValueError):
                ok = False
            if not ok:
                raise ValueError(f"{name} must be a finite number > 0, got {v!r}")

    @property
    def bf(self) -> float:
        """``b * f_px``: disparity (px/view) of a point at unit depth, relative to infinity."""
        return self.baseline * self.focal_px

    @property
    def disparity_at_infinity(self) -> float:
        """Disparity of points at infinite depth: ``-b f_px / Z_F``."""
        return -self.bf / self.focus_distance

    def depth_to_disparity(self, depth):
        """Eq. 2 solved for d: ``d = b f_px / Z - b f_px / Z_F`` (inf depth -> d at infinity)."""
        z = np.asarray(depth, dtype=np.float64)
        with np.errstate(divide="ignore"):
            d = self.bf / z - self.bf / self.focus_distance
        return d

    def disparity_to_depth(self, disparity):
        """Eq. 2: ``Z = b f_px / (d + b f_px / Z_F)``; ``inf`` at or beyond d at infinity."""
        d = np.asarray(disparity, dtype=np.float64)
        denom = d + self.bf / self.focus_distance
        with np.errstate(divide="ignore", invalid="ignore"):
            z = np.where(denom > 0, self.bf / np.where(denom > 0, denom, 1.0), np.inf)
        return z

    def scaled(self, alpha: int) -> "GridGeometry":
        """The geometry of the grid subsampled by ``alpha`` (baseline times alpha)."""
        return GridGeometry(self.baseline * alpha, self.focal_px, self.focus_distance)

    def to_dict(self) -> dict:
        return {"baseline": self.baseline, "focal_px": self.focal_px, "focus_distance": self.focus_distance}

    @classmethod
    def from_dict(cls, d: dict) -> "GridGeometry":
        """The geometry :meth:`to_dict` wrote; anything else raises a ValueError naming the field."""
        if not isinstance(d, dict):
            raise ValueError(f"expected an object with {', '.join(_FIELDS)}, got {type(d).__name__} {d!r}")
        missing = [name for name in _FIELDS if name not in d]
        if missing:
            raise ValueError(f"missing {', '.join(missing)}")
        for name in _FIELDS:
            if isinstance(d[name], bool) or not isinstance(d[name], numbers.Real):
                raise ValueError(f"{name} must be a number, got {d[name]!r}")
        return cls(float(d["baseline"]), float(d["focal_px"]), float(d["focus_distance"]))


def centre_index(rows: int, cols: int) -> tuple[int, int]:
    """Index of the centre view; for even sizes the one above-left of the middle."""
    return (rows - 1) // 2, (cols - 1) // 2
