"""Aperture shapes: which views an aperture admits and its rasterised kernel.

The paper claims its filter works "for any target aperture shape".  An
:class:`Aperture` is a unit shape (circumradius 1) scaled by a radius:

* ``disk`` (default) - the circular aperture of the paper's experiments;
* ``polygon`` - a regular polygon with ``blades`` sides (a diaphragm), one
  vertex pointing up at ``rotation = 0``;
* ``square`` - axis-aligned, half-width = radius;
* ``ring`` - an annulus (catadioptric bokeh), outer radius = radius, inner
  radius ``inner * radius`` with ``inner`` in [0, 1); ``inner = 0`` is the disk;
* ``mask`` - a 2D transmittance image (an array with values in [0, 1], or an
  image file read as greyscale / full scale); see :class:`MaskPixels` for how
  its pixels map onto the unit shape.

Coordinates are (dy, dx) with dy pointing *down* (image rows), in any unit
(view steps for view selection, pixels for kernels).
"""

from __future__ import annotations

import math
import hashlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lfbench.core.validate import choice

SHAPES = ("disk", "polygon", "square")  # the shapes a method's parameters name (aperture_shape, blades, rotation)
ALL_SHAPES = SHAPES + ("ring", "mask")  # also those with a parameter of their own (inner, mask)
MAX_MASK_SIDE = 1024  # pixels per side of a mask (fourier costs one term per lit pixel and frequency)
MAX_BLADES = 64  # a diaphragm has 5-16; each blade is one pass over the points (contains, fourier)
_MAX_RASTER_SIDE = 4096  # samples per axis of a coverage raster (16.8 M points, ~130 MB per float64 array)


@dataclass(frozen=True)
class MaskPixels:
    """A mask normalised to the unit shape: transmittance `weights` on a square pixel grid.

    Convention: the image's centre is the aperture's centre, rows point down
    (dy) and columns right (dx); pixels are square, and the scale puts the
    centre of the lit pixel (weight > 0) farthest from the centre at radius 1.
    So the image's bounding square maps onto [-s, s]^2 with
    ``s = max(rows, cols) * pitch / 2``, and a disk rasterised by pixel centres
    is the unit disk up to its rasterisation.  `pitch` is one pixel's side in
    units of the circumradius.
    """

    weights: np.ndarray  # (rows, cols) float64 in [0, 1], read-only
    pitch: float

    @classmethod
    def of(cls, mask) -> "MaskPixels":
        """Normalise an array or image path; ValueError naming ``mask`` for anything else."""
        if isinstance(mask, (str, Path)):
            w = read_mask_image(mask)
        else:
            w = np.asarray(mask)
            if w.dtype == bool:
                w = w.astype(np.float64)
            if w.ndim != 2 or not np.issubdtype(w.dtype, np.number) or np.iscomplexobj(w):
                raise ValueError(f"aperture mask must be a 2D real array or an image path, got {w.dtype} of shape {w.shape}")
            w = w.astype(np.float64)
        rows, cols = w.shape
        if not (1 <= rows <= MAX_MASK_SIDE and 1 <= cols <= MAX_MASK_SIDE):
            raise ValueError(f"aperture mask must have 1 to {MAX_MASK_SIDE} pixels per side, got shape {w.shape}")
        if not np.isfinite(w).all() or w.min() < 0 or w.max() > 1:
            raise ValueError(f"aperture mask values must be finite and in [0, 1], got range [{np.nanmin(w):g}, {np.nanmax(w):g}]")
        cy, cx = pixel_centres(w.shape, 1.0)
        lit = w > 0
        far = float(np.sqrt(cy[:, None] ** 2 + cx[None, :] ** 2)[lit].max()) if lit.any() else 0.0
        if far == 0:
            raise ValueError(f"aperture mask of shape {w.shape} needs a lit pixel (value > 0) off its centre, got "
                             f"{int(lit.sum())} lit pixel(s)")
        w.setflags(write=False)
        return cls(w, 1.0 / far)

    def digest(self) -> str:
        """sha256 of the weights, their shape and the pitch: what makes two masks equal."""
        h = hashlib.sha256(repr((self.weights.shape, self.pitch)).encode())
        h.update(np.ascontiguousarray(self.weights).tobytes())
        return h.hexdigest()


def read_mask_image(path) -> np.ndarray:
    """An image file as greyscale transmittance in [0, 1] (integer images divided by their dtype's maximum)."""
    import imageio.v3 as iio

    try:
        a = np.asarray(iio.imread(Path(path)))
    except (OSError, ValueError) as e:
        raise ValueError(f"aperture mask {str(path)!r} could not be read as an image: {e}") from None
    if a.ndim == 3:
        a = a[..., :3].mean(axis=-1) if a.shape[-1] >= 3 else a[..., 0]
    if np.issubdtype(np.asarray(a).dtype, np.integer):
        return a.astype(np.float64) / np.iinfo(a.dtype).max
    return a.astype(np.float64)


def pixel_centres(shape, pitch: float) -> tuple[np.ndarray, np.ndarray]:
    """Centres (y up, x right) of the rows and columns of a centred pixel grid of `shape` and `pitch`."""
    rows, cols = shape
    return (rows / 2 - 0.5 - np.arange(rows)) * pitch, (np.arange(cols) + 0.5 - cols / 2) * pitch


@dataclass(frozen=True)
class Aperture:
    shape: str = "disk"
    blades: int = 6
    rotation: float = 0.0  # radians, clockwise on screen (y up): pi/2 turns the top vertex to +dx
    inner: float = 0.0  # ring only: inner radius / outer radius, in [0, 1)
    mask: object = field(default=None, compare=False, repr=False)  # mask only: 2D array or image path
    pixels: MaskPixels | None = field(default=None, init=False, compare=False, repr=False)
    mask_digest: str = field(default="", init=False)

    def __post_init__(self):
        choice("aperture shape", self.shape, ALL_SHAPES)
        real = (int, float, np.integer, np.floating)
        if self.shape == "ring":
            if isinstance(self.inner, (bool, np.bool_)) or not isinstance(self.inner, real) or not 0 <= self.inner < 1:
                raise ValueError(f"a ring aperture needs inner (inner radius / outer radius) in [0, 1), got {self.inner!r}")
        elif self.inner != 0:
            raise ValueError(f"inner applies to the ring aperture only, got inner={self.inner!r} for shape {self.shape!r}")
        if self.shape == "mask":
            if self.mask is None:
                raise ValueError("a mask aperture needs mask (a 2D array in [0, 1] or an image path), got None")
            px = MaskPixels.of(self.mask)
            object.__setattr__(self, "pixels", px)
            object.__setattr__(self, "mask_digest", px.digest())
        elif self.mask is not None:
            raise ValueError(f"mask applies to the mask aperture only, got a mask for shape {self.shape!r}")
        if self.shape == "polygon" and (isinstance(self.blades, (bool, np.bool_)) or not isinstance(self.blades, (int, np.integer))
                                        or not 3 <= self.blades <= MAX_BLADES):
            raise ValueError(f"a polygon aperture needs blades in [3, {MAX_BLADES}], got {self.blades!r}")
        if isinstance(self.rotation, (bool, np.bool_)) or not isinstance(self.rotation, real) or not math.isfinite(self.rotation):
            raise ValueError(f"aperture rotation must be a finite number of radians, got {self.rotation!r}")

    @classmethod
    def of(cls, params) -> "Aperture":
        """The aperture a method's parameters name (``aperture_shape``, ``blades``, ``rotation``, and ``inner``,
        ``mask`` where the parameters have them: the ring's inner fraction, the mask's image path, ``""`` for none)."""
        mask = getattr(params, "mask", "")
        return cls(params.aperture_shape, blades=params.blades, rotation=params.rotation,
                   inner=getattr(params, "inner", 0.0), mask=mask if mask != "" else None)

    @classmethod
    def of_lens(cls, lens) -> "Aperture":
        """The aperture of a :class:`lfbench.core.lens.Lens` (its fields named as a method's parameters:
        ``aperture_shape`` the shape, a ``mask`` of ``""`` none); the aperture's ValueError when they make none."""
        p = lens.aperture_params()
        mask = p["mask"]
        return cls(p["aperture_shape"], blades=p["blades"], rotation=p["rotation"], inner=p["inner"],
                   mask=None if isinstance(mask, str) and mask == "" else mask)

    def contains(self, dy, dx, radius: float, *, eps: float = 1e-9) -> np.ndarray:
        """Whether points (dy, dx) lie inside the shape of `radius` (boundary included)."""
        dy = np.asarray(dy, dtype=np.float64)
        dx = np.asarray(dx, dtype=np.float64)
        r = float(radius) * (1 + eps) + eps
        if self.shape == "disk":
            return dy * dy + dx * dx <= r * r
        if self.shape == "ring":
            q = dy * dy + dx * dx
            r_in = max(float(radius) * self.inner * (1 - eps) - eps, 0.0)
            return (q <= r * r) & (q >= r_in * r_in)
        c, s = math.cos(self.rotation), math.sin(self.rotation)
        # The points turned by +rotation (counter-clockwise, y up) into the shape's own frame: the shape turns clockwise.
        x = c * dx - s * (-dy)
        y = s * dx + c * (-dy)
        if self.shape == "mask":
            return self._mask_weights(x, y, float(radius)) > 0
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
        if self.shape == "ring":
            return math.pi * r * r * (1 - self.inner * self.inner)
        if self.shape == "mask":
            return float(self.pixels.weights.sum()) * (self.pixels.pitch * r) ** 2
        n = int(self.blades)
        return 0.5 * n * r * r * math.sin(2 * math.pi / n)

    def transmittance(self, dy, dx, radius: float) -> np.ndarray:
        """Fraction of light passed at points (dy, dx): a mask's pixel value, else 1 inside and 0 outside."""
        if self.shape != "mask":
            return self.contains(dy, dx, radius).astype(np.float64)
        dy = np.asarray(dy, dtype=np.float64)
        dx = np.asarray(dx, dtype=np.float64)
        c, s = math.cos(self.rotation), math.sin(self.rotation)
        return self._mask_weights(c * dx + s * dy, s * dx - c * dy, float(radius))

    def _mask_weights(self, x: np.ndarray, y: np.ndarray, radius: float) -> np.ndarray:
        """The mask pixel's weight under each point (x right, y up, shape frame); 0 outside the image."""
        w = self.pixels.weights
        rows, cols = w.shape
        p = self.pixels.pitch * radius
        if p == 0:
            return np.zeros(np.broadcast(x, y).shape)
        j = np.floor(x / p + cols / 2).astype(np.int64)
        i = np.floor(rows / 2 - y / p).astype(np.int64)
        ok = (i >= 0) & (i < rows) & (j >= 0) & (j < cols)
        return np.where(ok, w[np.clip(i, 0, rows - 1), np.clip(j, 0, cols - 1)], 0.0)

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
        inside = self.transmittance(dy, dx, radius)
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
        * polygon: the edge sum of the divergence theorem, Taylor-expanded near 0;
        * ring (inner fraction a): ``(jinc(r q) - a^2 jinc(a r q)) / (1 - a^2)``, the
          outer disk's transform less the hole's, each weighted by its area;
        * mask: the exact transform of its pixels (square cells of side p):
          ``sum_pixels w p^2 sinc(p ky) sinc(p kx) exp(-2 pi i k.c) / area``.
        """
        fy = np.asarray(fy, dtype=np.float64)
        fx = np.asarray(fx, dtype=np.float64)
        r = _radius(radius)
        shape = np.broadcast(fy, fx).shape
        if r == 0:
            return np.ones(shape, dtype=np.complex128)
        if self.shape == "disk":
            return jinc(r * np.hypot(fy, fx)).astype(np.complex128)
        if self.shape == "ring":
            q, a = r * np.hypot(fy, fx), float(self.inner)
            return ((jinc(q) - a * a * jinc(a * q)) / (1 - a * a)).astype(np.complex128)
        c, s = math.cos(self.rotation), math.sin(self.rotation)
        # Shape frame (x, y) = M (dx, dy) with M = [[c, s], [s, -c]] (see contains);
        # M is symmetric and orthogonal, so f . p = (M f) . (x, y).
        kx = c * fx + s * fy
        ky = s * fx - c * fy
        if self.shape == "square":
            return (np.sinc(2 * r * kx) * np.sinc(2 * r * ky)).astype(np.complex128)
        if self.shape == "mask":
            return _mask_fourier(self.pixels, r * kx, r * ky)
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


def _mask_fourier(px: MaskPixels, kx: np.ndarray, ky: np.ndarray, *, chunk: int = 4096) -> np.ndarray:
    """Normalised FT of the unit mask at shape-frame frequencies (kx, ky), a direct sum over its pixels.

    Separable per pixel row and column: ``sum_ij w_ij Ey_i Ex_j`` with
    ``Ey_i = exp(-2 pi i ky y_i)`` and ``Ex_j = exp(-2 pi i kx x_j)``, in chunks of
    `chunk` frequencies (one (chunk, rows) @ (rows, cols) product each).
    """
    kx, ky = np.broadcast_arrays(np.asarray(kx, dtype=np.float64), np.asarray(ky, dtype=np.float64))
    shape = kx.shape
    kx, ky = kx.ravel(), ky.ravel()
    w, p = px.weights, px.pitch
    cy, cx = pixel_centres(w.shape, p)
    out = np.empty(kx.size, dtype=np.complex128)
    for a in range(0, kx.size, chunk):
        fy, fx = ky[a:a + chunk, None], kx[a:a + chunk, None]
        ey = np.exp(-2j * np.pi * fy * cy[None, :])
        ex = np.exp(-2j * np.pi * fx * cx[None, :])
        out[a:a + chunk] = np.einsum("nj,nj->n", ey @ w, ex)
    cell = np.sinc(p * kx) * np.sinc(p * ky)
    return (out * cell / w.sum()).reshape(shape)
