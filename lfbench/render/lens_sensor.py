"""A thin-lens Mitsuba sensor whose aperture is any :class:`lfbench.ops.aperture.Aperture`.

``shaped_thinlens`` generates rays exactly as Mitsuba 3's ``thinlens``
(``src/sensors/thinlens.cpp``): the position sample is taken through the
inverse of ``perspective_projection(film size, crop size, crop offset, x_fov,
near_clip, far_clip)`` to a point on the near plane, scaled onto the focal
plane ``z = focus_distance``; the ray leaves the aperture point
``aperture_radius * a`` (camera frame, ``z = 0``) towards it, is moved to the
near plane and ends at the far plane.  Same properties: ``fov`` / ``fov_axis``
or ``focal_length`` (Mitsuba's ``parse_fov``), ``aperture_radius``,
``focus_distance`` (default ``far_clip``, as the projective cameras),
``near_clip``, ``far_clip``, ``to_world``, ``film``, ``sampler``.

The only difference is ``a``, the unit aperture point drawn from the 2D
aperture sample ``u`` with uniform density over the shape (per unit of
transmittance for a mask):

* disk: ``square_to_uniform_disk_concentric(u)``, thinlens's own map and
  its own lens point, so a disk renders the same rays from the same samples;
* ring (inner fraction q): the concentric disk point with its radius rho
  moved to ``sqrt(q^2 + rho^2 (1 - q^2))``, which keeps equal areas equal
  (``q = 0`` is the disk);
* polygon: a fan of ``blades`` equal triangles about the centre: ``u.x``
  picks triangle ``k = floor(n u.x)`` and, rescaled, with ``u.y`` gives a
  uniform point in it (``square_to_uniform_triangle``);
* square: ``2 u - 1``;
* mask: ``DiscreteDistribution2D`` over its pixel weights picks a pixel; the
  reused sample places the point uniformly inside it.

The shape's own point (x right, y up) is turned by ``rotation`` as
:meth:`Aperture.contains` turns it, giving the image offset (dy down,
dx right), and the lens point in the camera frame is ``(-dx, -dy)``: the
renderer's grid puts camera (i, j) at ``origin + (-(j - c_j) b, -(i - c_i) b,
0)`` (:mod:`lfbench.render.renderer`), so aperture offset (dy, dx) in view
steps is the grid camera at that offset, as shift-and-sum reads it.

Use
---
Nothing in lfbench renders with it yet.  A shaped reference would build the
sensor dictionary of ``GridRenderer.thinlens_scene`` with
:func:`sensor_dict` instead of ``{"type": "thinlens", ...}``, after
:func:`register` (once, with lfbench's variant set)::

    mi = register()
    sensor = sensor_dict(Aperture("ring", inner=0.5), fov=fov, fov_axis="x",
                         aperture_radius=rho_A * b, focus_distance=z_focus,
                         near_clip=1e-3, far_clip=1e7, to_world=..., film=..., sampler=...)

and record ``sensor="shaped_thinlens"`` with the aperture (shape, blades,
rotation, inner, mask digest) in the reference's meta and its cache key.
The aperture travels by a string key into :data:`APERTURES` (Mitsuba's
properties hold no Python objects); a plain dictionary or XML may name the
shape with ``shape``, ``blades``, ``rotation``, ``inner`` and ``mask`` (an
image path) instead.
"""

from __future__ import annotations

import math

import numpy as np

from lfbench import Aperture
from lfbench.render.mitsuba import mitsuba

__all__ = ["APERTURES", "PLUGIN", "aperture_key", "register", "sensor_dict"]

PLUGIN = "shaped_thinlens"
APERTURES: dict[str, Aperture] = {}  # aperture_key(aperture) -> aperture, for the sensor's "aperture" property
_CLASSES: dict[str, type] = {}  # variant -> the registered sensor class


def aperture_key(aperture: Aperture) -> str:
    """The string that names `aperture` in :data:`APERTURES` (stored there)."""
    if not isinstance(aperture, Aperture):
        raise ValueError(f"aperture must be an lfbench Aperture, got {type(aperture).__name__}")
    key = f"{aperture.shape}:{aperture.blades}:{aperture.rotation!r}:{aperture.inner!r}:{aperture.mask_digest}"
    APERTURES[key] = aperture
    return key


def sensor_dict(aperture: Aperture, **props) -> dict:
    """A Mitsuba sensor dictionary of type ``shaped_thinlens`` with `aperture` and thinlens's `props`."""
    if "aperture_radius" not in props:
        raise ValueError("a shaped_thinlens sensor needs aperture_radius (scene units), as thinlens does")
    return {"type": PLUGIN, "aperture": aperture_key(aperture), **props}


def register():
    """Register ``shaped_thinlens`` for lfbench's Mitsuba variant (once per variant) and return mitsuba."""
    mi = mitsuba()
    variant = mi.variant()
    if variant not in _CLASSES:
        cls = _sensor_class(mi)
        mi.register_sensor(PLUGIN, lambda props: cls(props))
        _CLASSES[variant] = cls
    return mi


def aperture_of(props) -> Aperture:
    """The aperture a sensor's properties name: ``aperture`` (a key of :data:`APERTURES`) or its fields."""
    if ("aperture" in props):
        key = str(props["aperture"])
        if key not in APERTURES:
            raise ValueError(f"shaped_thinlens aperture {key!r} is not a key of lens_sensor.APERTURES; "
                             "build the sensor with sensor_dict(aperture, ...)")
        return APERTURES[key]
    get = lambda name, default: props[name] if (name in props) else default  # noqa: E731
    return Aperture(str(get("shape", "disk")), blades=int(get("blades", 6)), rotation=float(get("rotation", 0.0)),
                    inner=float(get("inner", 0.0)), mask=get("mask", None))


def _sensor_class(mi):
    """The ``mi.Sensor`` subclass for the current variant (its base class is the variant's)."""
    import drjit as dr

    class ShapedThinLens(mi.Sensor):
        def __init__(self, props):
            mi.Sensor.__init__(self, props)
            film = self.film()
            size = film.size()
            self.x_fov = float(mi.parse_fov(props, size.x / size.y))
            self.aperture_radius = float(props["aperture_radius"])
            if not (math.isfinite(self.aperture_radius) and self.aperture_radius >= 0):
                raise ValueError(f"shaped_thinlens aperture_radius must be finite and >= 0, got {self.aperture_radius}")
            self.aperture_radius = max(self.aperture_radius, float(dr.epsilon(mi.Float)))  # thinlens's rule for 0
            self.near_clip = float(props["near_clip"]) if ("near_clip" in props) else 1e-2
            self.far_clip = float(props["far_clip"]) if ("far_clip" in props) else 1e4
            self.focus_distance = float(props["focus_distance"]) if ("focus_distance" in props) else self.far_clip
            self.aperture = aperture_of(props)
            self.warp = ApertureWarp(mi, self.aperture)
            camera_to_sample = mi.perspective_projection(film.size(), film.crop_size(), film.crop_offset(),
                                                         self.x_fov, self.near_clip, self.far_clip)
            self.sample_to_camera = camera_to_sample.inverse()
            res = film.crop_size()
            o = self.sample_to_camera @ mi.Point3f(0, 0, 0)
            self.dx = self.sample_to_camera @ mi.Point3f(1.0 / res.x, 0, 0) - o
            self.dy = self.sample_to_camera @ mi.Point3f(0, 1.0 / res.y, 0) - o
            self.m_needs_sample_3 = True

        def _rays(self, time, wavelength_sample, position_sample, aperture_sample, active):
            wavelengths, weight = self.sample_wavelengths(dr.zeros(mi.SurfaceInteraction3f), wavelength_sample, active)
            near_p = self.sample_to_camera @ mi.Point3f(position_sample.x, position_sample.y, 0.0)
            a = self.warp.sample(aperture_sample) * self.aperture_radius
            aperture_p = mi.Point3f(a.x, a.y, 0.0)
            f_dist = self.focus_distance / near_p.z
            d = dr.normalize(mi.Vector3f(near_p * f_dist - aperture_p))
            to_world = self.world_transform()
            ray = mi.RayDifferential3f()
            ray.time = time
            ray.wavelengths = wavelengths
            ray.o = to_world @ aperture_p
            ray.d = to_world @ d
            inv_z = dr.rcp(d.z)
            near_t, far_t = self.near_clip * inv_z, self.far_clip * inv_z
            ray.o += ray.d * near_t
            ray.maxt = far_t - near_t
            return ray, weight, near_p, f_dist, aperture_p

        def sample_ray(self, time, wavelength_sample, position_sample, aperture_sample, active=True):
            ray, weight, *_ = self._rays(time, wavelength_sample, position_sample, aperture_sample, active)
            return mi.Ray3f(ray), weight

        def sample_ray_differential(self, time, wavelength_sample, position_sample, aperture_sample, active=True):
            ray, weight, near_p, f_dist, aperture_p = self._rays(time, wavelength_sample, position_sample,
                                                                 aperture_sample, active)
            to_world = self.world_transform()
            ray.o_x = ray.o
            ray.o_y = ray.o
            ray.d_x = to_world @ dr.normalize(mi.Vector3f((near_p + self.dx) * f_dist - aperture_p))
            ray.d_y = to_world @ dr.normalize(mi.Vector3f((near_p + self.dy) * f_dist - aperture_p))
            ray.has_differentials = True
            return ray, weight

        def bbox(self):
            p = self.world_transform() @ mi.ScalarPoint3f(0, 0, 0)
            return mi.ScalarBoundingBox3f(p, p)

        def to_string(self):
            return (f"ShapedThinLens[aperture={self.aperture!r}, aperture_radius={self.aperture_radius}, "
                    f"focus_distance={self.focus_distance}, x_fov={self.x_fov}]")

    return ShapedThinLens


class ApertureWarp:
    """Uniform points on a unit :class:`Aperture` (camera frame, z = 0) from 2D samples in [0, 1)^2.

    The maps of the module docstring, in Dr.Jit arrays of the current variant.
    """

    def __init__(self, mi, aperture: Aperture):
        self.mi = mi
        self.aperture = aperture
        self.cos, self.sin = math.cos(aperture.rotation), math.sin(aperture.rotation)
        if aperture.shape == "polygon":
            n = int(aperture.blades)
            t = math.pi / 2 + 2 * math.pi * np.arange(n + 1) / n  # unit n-gon, vertex at +y, counter-clockwise
            self.vx, self.vy = mi.Float(np.cos(t).astype(np.float32)), mi.Float(np.sin(t).astype(np.float32))
        if aperture.shape == "mask":
            w = aperture.pixels.weights
            self.distribution = mi.DiscreteDistribution2D(np.ascontiguousarray(w, dtype=np.float32))
            self.rows, self.cols, self.pitch = w.shape[0], w.shape[1], aperture.pixels.pitch

    def shape_point(self, u):
        """The point of the unit shape (x right, y up, before rotation) that sample `u` maps to."""
        import drjit as dr

        mi, shape = self.mi, self.aperture.shape
        if shape == "disk":
            return mi.warp.square_to_uniform_disk_concentric(u)
        if shape == "ring":
            p = mi.warp.square_to_uniform_disk_concentric(u)
            q = float(self.aperture.inner)
            rho = dr.norm(p)
            scale = dr.select(rho > 0, dr.sqrt(q * q + rho * rho * (1 - q * q)) / dr.maximum(rho, 1e-30), 0.0)
            return p * scale
        if shape == "square":
            return mi.Point2f(2 * u.x - 1, 2 * u.y - 1)
        if shape == "polygon":
            n = int(self.aperture.blades)
            k = mi.UInt32(dr.minimum(dr.floor(u.x * n), n - 1))
            b = mi.warp.square_to_uniform_triangle(mi.Point2f(u.x * n - mi.Float(k), u.y))
            x = b.x * dr.gather(mi.Float, self.vx, k) + b.y * dr.gather(mi.Float, self.vx, k + 1)
            y = b.x * dr.gather(mi.Float, self.vy, k) + b.y * dr.gather(mi.Float, self.vy, k + 1)
            return mi.Point2f(x, y)
        idx, _, rest = self.distribution.sample(u)  # idx = (column, row)
        x = (mi.Float(idx.x) + rest.x - self.cols / 2) * self.pitch
        y = (self.rows / 2 - mi.Float(idx.y) - rest.y) * self.pitch
        return mi.Point2f(x, y)

    def sample(self, u):
        """The lens point ``(-dx, -dy)`` in the camera frame of sample `u` (unit radius)."""
        p = self.shape_point(u)
        if self.aperture.shape in ("disk", "ring"):
            return p  # symmetric under the mirror and turns: thinlens's own point, sample for sample
        dx = self.cos * p.x + self.sin * p.y  # the inverse of the turn in Aperture.contains (its own inverse)
        dy = self.sin * p.x - self.cos * p.y
        return self.mi.Point2f(-dx, -dy)
