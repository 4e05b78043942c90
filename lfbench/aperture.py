"""Aperture shapes: which views an aperture admits and its rasterised kernel.

The paper claims its filter works "for any target aperture shape".  An
:class:`Aperture` is a unit shape (circumradius 1) scaled by a radius:

* ``disk`` (default) - the circular aperture of the paper's experiments;
* ``polygon`` - a regular polygon with ``blades`` sides (a diaphragm), one
  vertex pointing up at ``rotation = 0``;
* ``square`` - axis-aligned, half-width = radius.

Coordinates are (dy, dx) with dy pointing *down* (image rows), in any unit
(view steps for view selection, pixels for kernels).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

SHAPES = ("disk", "polygon", "square")


@dataclass(frozen=True)
class Aperture:
    shape: str = "disk"
    blades: int = 6
    rotation: float = 0.0  # radians, counter-clockwise

    def __post_init__(self):
        if self.shape not in SHAPES:
            raise ValueError(f"aperture shape must be one of {SHAPES}, got {self.shape!r}")
        if self.shape == "polygon" and (not isinstance(self.blades, (int, np.integer)) or self.blades < 3):
            raise ValueError(f"a polygon aperture needs blades >= 3, got {self.blades!r}")
        if not math.isfinite(self.rotation):
            raise ValueError(f"aperture rotation must be finite, got {self.rotation!r}")

    def contains(self, dy, dx, radius: float, *, eps: float = 1e-9) -> np.ndarray:
        """Whether points (dy, dx) lie inside the shape of `radius` (boundary included)."""
        dy = np.asarray(dy, dtype=np.float64)
        dx = np.asarray(dx, dtype=np.float64)
        r = float(radius) * (1 + eps) + eps
        if self.shape == "disk":
            return dy * dy + dx * dx <= r * r
        c, s = math.cos(self.rotation), math.sin(self.rotation)
        # Rotate the points by -rotation into the shape's own frame (y up).
        x = c * dx - s * (-dy)
        y = s * dx + c * (-dy)
        if self.shape == "square":
            return (np.abs(x) <= r) & (np.abs(y) <= r)
        n = int(self.blades)
        # Inside a regular n-gon with circumradius r and a vertex at +y: the
        # projection onto every edge normal is <= the apothem r cos(pi/n).
        inside = np.ones(np.broadcast(x, y).shape, dtype=bool)
        apothem = r * math.cos(math.pi / n)
        for k in range(n):
            a = math.pi / 2 + (2 * k + 1) * math.pi / n  # normal direction between vertices k and k+1
            inside &= x * math.cos(a) + y * math.sin(a) <= apothem
        return inside

    def area(self, radius: float) -> float:
        """Exact area of the shape of `radius`."""
        r = float(radius)
        if self.shape == "disk":
            return math.pi * r * r
        if self.shape == "square":
            return 4 * r * r
        n = int(self.blades)
        return 0.5 * n * r * r * math.sin(2 * math.pi / n)

    def coverage(self, radius: float, *, supersample: int = 8, half: int | None = None) -> np.ndarray:
        """Fraction of each pixel of a ``(2h+1, 2h+1)`` grid inside the shape (centred).

        ``h = ceil(radius)`` by default.  Supersampled so that kernel masses
        follow the shape's area rather than jumping pixel by pixel.
        """
        if radius < 0 or not math.isfinite(radius):
            raise ValueError(f"radius must be finite and >= 0, got {radius!r}")
        h = int(math.ceil(radius)) if half is None else int(half)
        n = 2 * h + 1
        if radius == 0:
            k = np.zeros((n, n))
            k[h, h] = 1.0
            return k
        s = int(supersample)
        sub = (np.arange(n * s) + 0.5) / s - 0.5 - h
        dy, dx = np.meshgrid(sub, sub, indexing="ij")
        inside = self.contains(dy, dx, radius).astype(np.float64)
        return inside.reshape(n, s, n, s).mean(axis=(1, 3))

    def kernel(self, radius: float, *, supersample: int = 8) -> np.ndarray:
        """The normalised blur kernel of the shape (sums to 1); a delta for radius < 1/2."""
        if radius < 0.5:
            return np.ones((1, 1))
        k = self.coverage(radius, supersample=supersample)
        return k / k.sum()
