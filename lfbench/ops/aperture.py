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

from lfbench.core.validate import choice

SHAPES = ("disk", "polygon", "square")
MAX_BLADES = 64  # a diaphragm has 5-16; each blade is one pass over the points (contains, fourier)
_MAX_RASTER_SIDE = 4096  # samples per axis of a coverage raster (16.8 M points, ~130 MB per float64 array)


@dataclass(frozen=True)
class Aperture:
    shape: str = "disk"
    blades: int = 6
    rotation: float = 0.0  # radians, counter-clockwise

    def __post_init__(self):
        choice("aperture shape", self.shape, SHAPES)
        if self.shape == "polygon" and (isinstance(self.blades, (bool, np.bool_)) or not isinstance(self.blades, (int, np.integer))
                                        or not 3 <= self.blades <= MAX_BLADES):
            raise ValueError(f"a polygon aperture needs blades in [3, {MAX_BLADES}], got {self.blades!r}")
        real = (int, float, np.integer, np.floating)
        if isinstance(self.rotation, (bool, np.bool_)) or not isinstance(self.rotation, real) or not math.isfinite(self.rotation):
            raise ValueError(f"aperture rotation must be a finite number of radians, got {self.rotation!r}")

    @classmethod
    def of(cls, params) -> "Aperture":
        """The aperture a method's parameters name (``aperture_shape``, ``blades``, ``rotation``)."""
        return cls(params.aperture_shape, blades=params.blades, rotation=params.rotation)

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
        radius = _radius(radius)
        if isinstance(supersample, bool) or not isinstance(supersample, (int, np.integer)) or supersample < 1:
            raise ValueError(f"supersample must be an integer >= 1, got {supersample!r}")
        h = int(math.ceil(radius)) if half is None else int(half)
        n = 2 * h + 1
        if h < 0 or n * supersample > _MAX_RASTER_SIDE:
            raise ValueError(f"the raster of radius {radius:g} (half {h}) at supersample {supersample} would be "
                             f"{n * supersample} samples wide; at most {_MAX_RASTER_SIDE}")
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
        if _radius(radius) < 0.5:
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

        * disk: ``2 J1(2 pi r q) / (2 pi r q)`` with ``q = |f|`` (:func:`jinc`);
        * square (half-width r): ``sinc(2 r ky) sinc(2 r kx)`` in the shape's frame;
        * polygon: the edge sum of the divergence theorem, Taylor-expanded near 0.
        """
        fy = np.asarray(fy, dtype=np.float64)
        fx = np.asarray(fx, dtype=np.float64)
        r = _radius(radius)
        shape = np.broadcast(fy, fx).shape
        if r == 0:
            return np.ones(shape, dtype=np.complex128)
        if self.shape == "disk":
            return jinc(r * np.hypot(fy, fx)).astype(np.complex128)
        c, s = math.cos(self.rotation), math.sin(self.rotation)
        # Shape frame (x, y) = M (dx, dy) with M = [[c, s], [s, -c]] (see contains);
        # M is symmetric and orthogonal, so f . p = (M f) . (x, y).
        kx = c * fx + s * fy
        ky = s * fx - c * fy
        if self.shape == "square":
            return (np.sinc(2 * r * kx) * np.sinc(2 * r * ky)).astype(np.complex128)
        return _polygon_fourier(_polygon_vertices(int(self.blades)), r * kx, r * ky)


def _radius(radius) -> float:
    """`radius` as a float, finite and >= 0; ValueError naming it otherwise."""
    real = (int, float, np.integer, np.floating)
    if isinstance(radius, (bool, np.bool_)) or not isinstance(radius, real) or not (math.isfinite(radius) and radius >= 0):
        raise ValueError(f"radius must be finite and >= 0, got {radius!r}")
    return float(radius)


# |z| below which jinc uses the series 1 - z^2/8: the omitted z^4/192 (5e-19 at 1e-4,
# 5e-15 at 1e-3) is below the dtype's rounding, where the quotient 2 J1(z) / z loses digits.
_JINC_SERIES_BELOW = {np.float32: 1e-3, np.float64: 1e-4}


def jinc(q) -> np.ndarray:
    """``2 J1(2 pi q) / (2 pi q)``, 1 at q = 0: the normalised Fourier transform of the unit disk.

    The one disk transform of lfbench: :meth:`Aperture.fourier` evaluates it at
    ``radius * |f|`` in float64; FDL (:mod:`methods.fdl`) passes float32 spectra
    and gets float32 back, once per layer of every render.  Other input is
    computed in float64.
    """
    from scipy.special import j1

    q = np.asarray(q)
    if q.dtype != np.float32:
        q = q.astype(np.float64)
    t = q.dtype.type
    z = t(2 * np.pi) * q
    small = np.abs(z) < _JINC_SERIES_BELOW[t]
    zs = np.where(small, t(1), z)
    # Series 1 - z^2/8 + z^4/192 near 0 (the quotient loses digits there).
    return np.where(small, t(1) - z * z / 8, 2 * j1(zs) / zs)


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
