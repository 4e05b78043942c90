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

    def fourier(self, fy, fx, radius: float) -> np.ndarray:
        """Fourier transform of the normalised shape of `radius`, 1 at the origin.

        ``A(fy, fx) = (1 / area) * integral over the shape of exp(-2 pi i (fy dy + fx dx))``
        with (dy, dx) as in :meth:`contains` (dy down) and (fy, fx) in cycles per
        unit of `radius`.  Why analytic: FDL (:mod:`methods.fdl`) multiplies each
        disparity layer by this function at ``(d_F - d_k) rho_A omega``; a sampled
        and interpolated transform (as the FDL toolbox does) would add its own error.

        * disk: ``2 J1(2 pi r q) / (2 pi r q)`` with ``q = |f|`` (the jinc);
        * square (half-width r): ``sinc(2 r ky) sinc(2 r kx)`` in the shape's frame;
        * polygon: the edge sum of the divergence theorem, Taylor-expanded near 0.
        """
        fy = np.asarray(fy, dtype=np.float64)
        fx = np.asarray(fx, dtype=np.float64)
        r = float(radius)
        if r < 0 or not math.isfinite(r):
            raise ValueError(f"radius must be finite and >= 0, got {radius!r}")
        shape = np.broadcast(fy, fx).shape
        if r == 0:
            return np.ones(shape, dtype=np.complex128)
        if self.shape == "disk":
            return _jinc(r * np.hypot(fy, fx)).astype(np.complex128)
        c, s = math.cos(self.rotation), math.sin(self.rotation)
        # Shape frame (x, y) = M (dx, dy) with M = [[c, s], [s, -c]] (see contains);
        # M is symmetric and orthogonal, so f . p = (M f) . (x, y).
        kx = c * fx + s * fy
        ky = s * fx - c * fy
        if self.shape == "square":
            return (np.sinc(2 * r * kx) * np.sinc(2 * r * ky)).astype(np.complex128)
        return _polygon_fourier(_polygon_vertices(int(self.blades)), r * kx, r * ky)


def _jinc(q: np.ndarray) -> np.ndarray:
    """``2 J1(2 pi q) / (2 pi q)``, 1 at q = 0: the normalised FT of the unit disk."""
    from scipy.special import j1

    z = 2 * np.pi * np.asarray(q, dtype=np.float64)
    small = np.abs(z) < 1e-4
    zs = np.where(small, 1.0, z)
    # Series 1 - z^2/8 + z^4/192 near 0 (the quotient loses digits there).
    return np.where(small, 1 - z * z / 8, 2 * j1(zs) / zs)


def _polygon_vertices(n: int) -> np.ndarray:
    """Unit regular n-gon in its own frame (x right, y up), a vertex at +y, counter-clockwise."""
    t = math.pi / 2 + 2 * math.pi * np.arange(n) / n
    return np.stack([np.cos(t), np.sin(t)], axis=-1)


def _polygon_fourier(v: np.ndarray, kx: np.ndarray, ky: np.ndarray) -> np.ndarray:
    """Normalised FT ``(1/area) int_P exp(-2 pi i k.x) dx`` of the polygon with CCW vertices `v`.

    Divergence theorem with the field ``exp(-i w.x) w / |w|^2`` (w = 2 pi k):
    ``int_P exp(-i w.x) = (i / |w|^2) sum_edges (w x e) exp(-i w.m) sinc(w.e / 2)``
    for edge vector e, midpoint m and ``w x e = wx ey - wy ex`` (outward normal
    times length for a CCW polygon).  Below ``|w| = 1e-2`` the second-order
    Taylor series ``area - |w|^2 J / 4`` (J the polar moment; the first moment of
    a centred regular polygon is 0) replaces the cancelling sum.
    """
    a, b = v, np.roll(v, -1, axis=0)
    cross = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    area = 0.5 * cross.sum()
    # Polar moment of each triangle (0, a, b): cross/12 (|a|^2 + a.b + |b|^2).
    polar = (cross / 12 * ((a * a).sum(1) + (a * b).sum(1) + (b * b).sum(1))).sum()
    wx = 2 * np.pi * np.asarray(kx, dtype=np.float64)
    wy = 2 * np.pi * np.asarray(ky, dtype=np.float64)
    w2 = wx * wx + wy * wy
    small = w2 < 1e-4
    w2s = np.where(small, 1.0, w2)
    total = np.zeros(np.broadcast(wx, wy).shape, dtype=np.complex128)
    for (ax, ay), (bx, by) in zip(a, b):
        ex, ey = bx - ax, by - ay
        mx, my = (ax + bx) / 2, (ay + by) / 2
        t = (wx * ex + wy * ey) / 2
        total += (wx * ey - wy * ex) * np.exp(-1j * (wx * mx + wy * my)) * np.sinc(t / np.pi)
    exact = 1j * total / w2s
    series = area - w2 * polar / 4
    return np.where(small, series, exact) / area
