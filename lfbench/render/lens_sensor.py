"""Thin-lens Mitsuba sensors whose aperture is any :class:`lfbench.ops.aperture.Aperture`.

Two plugins: ``shaped_thinlens`` (a focal plane facing the camera) and
``tilted_thinlens`` (a tilted focal plane, the Scheimpflug reference of
the tilt-shift refocusing the paper's Sec. 5 names as an extension, section
"Tilted focal plane" below).

``shaped_thinlens`` generates rays exactly as Mitsuba 3's ``thinlens``
(``src/sensors/thinlens.cpp``): the position sample is taken through the
inverse of ``perspective_projection(film size, crop size, crop offset, x_fov,
near_clip, far_clip)`` to a point on the near plane, scaled onto the focal
plane ``z = focus_distance``; the ray leaves the aperture point
``aperture_radius * a`` (camera frame, ``z = 0``) towards it, is moved to the
near plane and ends at the far plane.  Same properties: ``fov`` / ``fov_axis``
or ``focal_length`` (Mitsuba's ``parse_fov``), ``aperture_radius``,
``focus_distance`` (default ``far_clip``, as the projective cameras),
``near_clip``, ``far_clip``, ``to_world``, ``film``, ``sampler``, and
``perspective``'s ``principal_point_offset_x`` / ``_y`` (fractions of the
film size added to the position sample before the projection, as
``src/sensors/perspective.cpp`` adds them; default 0): the film shifted in
its plane, how the grid's off-centre views keep their frustums on ``Z_F``.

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

Tilted focal plane
------------------
``tilted_thinlens`` is ``shaped_thinlens`` with the plane of sharp focus
given as the benchmark asks a method for it: by its disparity on the centre
view's pixels,

    d_F(x, y) = d_0 + g_x x + g_y y        (px per view step),

with ``x`` the column offset (to the image right) and ``y`` the row offset
(*down*, the row index of ``(k, l)``) of a pixel from the image centre, in
pixels: pixel ``(k, l)`` of a W x H view is at ``x = l + 1/2 - W/2``,
``y = k + 1/2 - H/2``; ``g_x``, ``g_y`` are px per view step per px.  Depth
and disparity follow lfbench's Eq. 2 (:class:`lfbench.core.geometry.GridGeometry`
of the grid: baseline ``b``, focal length ``f_px``, grid focal plane ``Z_F``):
``d = b f_px / Z - b f_px / Z_F``, ``d > 0`` nearer than ``Z_F``.

In the camera frame (Mitsuba's: ``X_c`` to the image *left*, ``Y_c`` up,
``Z_c`` along the optical axis) a point at pixel ``(x, y)`` has
``x = -f_px X_c / Z_c``, ``y = -f_px Y_c / Z_c``; putting these and Eq. 2
into d_F(x, y), multiplied by ``Z_c / f_px``, gives a plane:

    Z_c = Z_0 + s_x X_c + s_y Y_c,   Z_0 = b f_px / (d_0 + b f_px / Z_F),
    s_x = Z_0 g_x / b,   s_y = Z_0 g_y / b

(:func:`tilted_focus`).  ``Z_0`` is the focus depth on the optical axis
(Eq. 2 of ``d_0``); ``g_x > 0`` brings the plane nearer towards the image
right (``-X_c``), ``g_y > 0`` nearer towards the image bottom (``-Y_c``).
For a film sample the pinhole ray ``t v`` (``v`` its near-plane point,
through the lens centre) meets the plane at

    P = v Z_0 / (v_z - s_x v_x - s_y v_y),

and the lens sample ``a`` (the unit aperture point times
``aperture_radius``, camera frame, ``z = 0``) gives the ray from ``a``
through ``P``: every ray of a film point meets at ``P``, which is what a thin
lens tilted to the Scheimpflug condition does.  With ``g_x = g_y = 0`` the
division is thinlens's ``focus_distance / v_z`` with ``focus_distance = Z_0``,
the same float operations, so the image is ``shaped_thinlens``'s bit for bit.
Two choices, made for the light field's sake: the aperture stays in the
camera plane ``z = 0`` (the plane of the grid's cameras, which a shift-and-sum
integrates over; a physical tilted lens tilts its pupil with it), and every
ray has weight 1 (each view counts the same in a shift-and-sum; no
``cos^4`` falloff of a tilted lens).

The plane must be in front of the camera over the whole film: with
``D(x, y) = d_F(x, y) + b f_px / Z_F``, the pinhole ray of pixel ``(x, y)``
meets it at depth ``b f_px / D``, so ``D > 0`` is needed at the four film
corners (``x = +-W/2``, ``y = +-H/2``; D is linear), i.e.
``|g_x| W/2 + |g_y| H/2 < d_0 + b f_px / Z_F`` (a film shifted by a principal
point offset has its corners at ``x = p_x W +- W/2``, ``y = p_y H +- H/2``).  A plane that reaches
infinity or passes behind the camera within the field of view is a
``ValueError`` naming ``focus_slope_x`` / ``focus_slope_y`` (``focus_disparity``
when it is already at or beyond infinity on the axis).  Properties:
``focus_disparity`` (d_0), ``focus_slope_x`` (g_x), ``focus_slope_y`` (g_y)
(slopes default 0), ``baseline``, ``focal_px``, ``grid_focus_distance``
(``b``, ``f_px``, ``Z_F``), and ``shaped_thinlens``'s, less
``focus_distance``.  ``focal_px`` must be the film's
``(W / 2) / tan(x_fov / 2)``; :func:`tilted_sensor_dict` sets ``fov`` from it.

Use
---
The renderer's references with a :class:`lfbench.core.lens.Lens` other than the
paper's (:func:`lfbench.render.renderer.render_reference`) take these sensors:
``shaped_thinlens`` for a flat focal plane, ``tilted_thinlens`` for a tilted
one, at the camera of the lens's viewpoint with that camera's principal-point
offsets, after :func:`register` (once, with lfbench's variant set)::

    mi = register()
    sensor = sensor_dict(Aperture("ring", inner=0.5), fov=fov, fov_axis="x",
                         aperture_radius=rho_A * b, focus_distance=z_focus,
                         near_clip=1e-3, far_clip=1e7, to_world=..., film=..., sampler=...)
    sensor = tilted_sensor_dict(Aperture(), lf.geometry, (d_0, g_x, g_y),
                                aperture_radius=rho_A * b, near_clip=1e-3, far_clip=1e7,
                                to_world=..., film=..., sampler=...)

The aperture travels by a string key into :data:`APERTURES` (Mitsuba's
properties hold no Python objects); a plain dictionary or XML may name the
shape with ``shape``, ``blades``, ``rotation``, ``inner`` and ``mask`` (an
image path) instead.  The method a tilted reference judges shifts view
``(i, j)`` by the pixel's own d_F:
``I_ij(k - (i - i_r) d_F(x, y), l - (j - j_r) d_F(x, y))``, which, summed over
the views, focuses exactly this plane (a point of it seen at ``(x, y)`` in the
centre view has disparity d_F(x, y)).  On an alpha_s sub-grid d_0, g_x and g_y
are all multiplied by alpha_s, as d_F is (:func:`lfbench.core.rules.on_subgrid`);
``b`` with them, so the plane stays.

The tilted plane seen from another camera
-----------------------------------------
A reference's tilted plane is given on the *centre* view's pixels; a camera of
the grid at ``o = (o_i, o_j)`` view steps from it (camera ``(i, j)`` at
``origin + (-(j - c_j) b, -(i - c_i) b, 0)``: its camera frame is the centre's
moved by ``X_r = X_c + o_j b``, ``Y_r = Y_c + o_i b``, ``Z`` unchanged) sees the
same world plane ``Z = Z_0 + s_x X_c + s_y Y_c`` as

    Z = Z_0 (1 - kappa) + s_x X_r + s_y Y_r,   kappa = g_x o_j + g_y o_i

(``s_x b o_j = Z_0 g_x o_j``, ``s_y b o_i = Z_0 g_y o_i``): the same slopes, the
axis depth scaled by ``1 - kappa``.  In the disparity form of
:func:`tilted_focus` (``D = d + b f_px / Z_F``, proportional to ``1 / Z``), that
camera's plane on its own centred pixel offsets ``x'``, ``y'`` is

    D'(x', y') = (D_0 + g_x x' + g_y y') / (1 - kappa),

i.e. ``d_0' = (d_0 + b f_px / Z_F) / (1 - kappa) - b f_px / Z_F`` and
``g' = g / (1 - kappa)`` (:func:`viewpoint_focus`); ``kappa < 1`` keeps the
plane in front of that camera on its axis.  The camera's film is shifted by its
principal-point offsets (``x' = x_r + p_x W``), so on the light field's pixels
of that view (``x_r``) the plane reads ``d = (d_0 + g_x x_r + g_y y_r) / (1 - kappa)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from lfbench import Aperture, GridGeometry
from lfbench.render import mitsuba as mitsuba_setup  # the module, read at each use: tests may replace its function

__all__ = ["APERTURES", "PLUGIN", "TILTED_PLUGIN", "TiltedFocus", "aperture_key", "film_shift", "register",
           "sensor_dict", "tilted_focus", "tilted_sensor_dict", "viewpoint_focus"]

PLUGIN = "shaped_thinlens"
TILTED_PLUGIN = "tilted_thinlens"
APERTURES: dict[str, Aperture] = {}  # aperture_key(aperture) -> aperture, for the sensor's "aperture" property
_CLASSES: dict[str, tuple[type, type]] = {}  # variant -> the registered sensor classes (shaped, tilted)
_FOCUS_NAMES = ("focus_disparity", "focus_slope_x", "focus_slope_y")
_GRID_NAMES = ("baseline", "focal_px", "grid_focus_distance")
_HDRFILM_SIZE = (768, 576)  # Mitsuba's hdrfilm width and height when a film dictionary gives none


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
        raise ValueError("a shaped_thinlens or tilted_thinlens sensor needs aperture_radius (scene units), as thinlens does")
    return {"type": PLUGIN, "aperture": aperture_key(aperture), **props}


@dataclass(frozen=True)
class TiltedFocus:
    """A focal plane in the camera frame: the points with ``Z_c = depth + slope_x X_c + slope_y Y_c``."""

    depth: float  # Z_0, on the optical axis
    slope_x: float  # s_x = Z_0 g_x / b
    slope_y: float  # s_y = Z_0 g_y / b


def tilted_focus(geometry: GridGeometry, focus, film_px: tuple[int, int],
                 film_shift: tuple[float, float] = (0.0, 0.0)) -> TiltedFocus:
    """The camera-frame plane of ``d_F(x, y) = d_0 + g_x x + g_y y`` (module docstring), checked in front.

    `focus` is ``(d_0, g_x, g_y)`` in the px per view step of `geometry`'s
    grid; `film_px` is the film's ``(W, H)`` in px and `film_shift` its centre
    ``(p_x W, p_y H)`` in px from the optical axis (its principal-point
    offsets), which moves the corners checked.  Raises a ``ValueError``
    naming the property when a value is not finite or the plane reaches
    infinity or passes behind the camera within the film.
    """
    try:
        values = [float(v) for v in focus]
    except (TypeError, ValueError):
        values = []
    if len(values) != 3:
        raise ValueError(f"focus must be (d_0, g_x, g_y), three numbers, got {focus!r}")
    for name, symbol, v in zip(_FOCUS_NAMES, ("d_0", "g_x", "g_y"), values):
        if not math.isfinite(v):
            raise ValueError(f"{name} ({symbol}) must be a finite number, got {v!r}")
    d0, gx, gy = values
    d_inf = geometry.disparity_at_infinity  # -b f_px / Z_F
    if not d0 > d_inf:
        raise ValueError(f"focus_disparity d_0 = {d0!r} puts the focal plane at or beyond infinity on the optical "
                         f"axis: it must be > -b f_px / Z_F = {d_inf!r}")
    w, h = (float(n) for n in film_px)
    px, py = (float(v) for v in film_shift)
    corners = [(px + sx * w / 2, py + sy * h / 2) for sx in (-1, 1) for sy in (-1, 1)]
    d, (x, y) = min((d0 + gx * cx + gy * cy, (cx, cy)) for cx, cy in corners)
    if not d > d_inf:
        raise ValueError(f"focus_slope_x, focus_slope_y (g_x = {gx!r}, g_y = {gy!r}): the focal plane reaches infinity "
                         f"or passes behind the camera within the field of view: d_F = {d!r} <= -b f_px / Z_F = {d_inf!r} at the film "
                         f"corner (x, y) = ({x:g}, {y:g}) px; keep |g_x| W/2 + |g_y| H/2 < d_0 + b f_px / Z_F = "
                         f"{d0 - d_inf!r}")
    z0 = float(geometry.disparity_to_depth(d0))  # Eq. 2
    return TiltedFocus(z0, z0 * gx / geometry.baseline, z0 * gy / geometry.baseline)


def tilted_sensor_dict(aperture: Aperture, geometry: GridGeometry, focus, **props) -> dict:
    """A Mitsuba sensor dictionary of type ``tilted_thinlens``: focal plane ``focus = (d_0, g_x, g_y)`` of the grid
    of `geometry`, its fov from ``geometry.focal_px`` and the film width; `props` as :func:`sensor_dict`'s,
    without ``fov``, ``fov_axis``, ``focal_length`` or ``focus_distance`` (checked here, one-line errors)."""
    if not isinstance(geometry, GridGeometry):
        raise ValueError(f"geometry must be an lfbench GridGeometry, got {type(geometry).__name__}")
    taken = [k for k in ("fov", "fov_axis", "focal_length", "focus_distance") if k in props]
    if taken:
        raise ValueError(f"tilted_thinlens takes its fov from geometry.focal_px and its focus from (d_0, g_x, g_y); "
                         f"drop {', '.join(taken)}")
    shaped = sensor_dict(aperture, **props)
    size = film_size(props.get("film"))
    tilted_focus(geometry, focus, size, film_shift(props, size))  # the sensor checks again; Mitsuba would wrap
    # its error in a traceback
    fov = math.degrees(2 * math.atan(0.5 * size[0] / geometry.focal_px))
    d0, gx, gy = (float(v) for v in focus)
    return {**shaped, "type": TILTED_PLUGIN, "fov": fov, "fov_axis": "x",
            "focus_disparity": d0, "focus_slope_x": gx, "focus_slope_y": gy, "baseline": geometry.baseline,
            "focal_px": geometry.focal_px, "grid_focus_distance": geometry.focus_distance}


def film_shift(props, size: tuple[int, int]) -> tuple[float, float]:
    """The film centre ``(p_x W, p_y H)`` in px of a sensor's principal-point offsets (`props`, default 0)."""
    get = lambda name: float(props[name]) if (name in props) else 0.0  # noqa: E731
    return get("principal_point_offset_x") * size[0], get("principal_point_offset_y") * size[1]


def viewpoint_focus(geometry: GridGeometry, focus, offset) -> tuple[float, float, float]:
    """``(d_0', g_x', g_y')`` of the camera at grid offset ``offset = (o_i, o_j)`` view steps for the world plane
    whose disparity on the centre view's pixels is ``focus = (d_0, g_x, g_y)`` (module docstring, "The tilted
    plane seen from another camera"):

        kappa = g_x o_j + g_y o_i,   d_0' + b f_px / Z_F = (d_0 + b f_px / Z_F) / (1 - kappa),   g' = g / (1 - kappa)

    The centre camera (``o = (0, 0)``) keeps `focus` as it is.  A ``ValueError`` naming ``offset`` when
    ``kappa >= 1`` (the plane meets that camera's axis at or behind it).
    """
    d0, gx, gy = (float(v) for v in focus)
    oi, oj = (float(v) for v in offset)
    if oi == 0.0 and oj == 0.0:
        return d0, gx, gy
    kappa = gx * oj + gy * oi
    if not kappa < 1.0:
        raise ValueError(f"offset ({oi:g}, {oj:g}): the tilted focal plane (g_x = {gx:g}, g_y = {gy:g}) meets the "
                         f"axis of that camera at or behind it (g_x o_j + g_y o_i = {kappa:.4g} must be < 1)")
    d_inf = geometry.disparity_at_infinity  # -b f_px / Z_F
    scale = 1.0 / (1.0 - kappa)
    return (d0 - d_inf) * scale + d_inf, gx * scale, gy * scale


def film_size(film) -> tuple[int, int]:
    """``(W, H)`` of a film: a loaded Mitsuba film, a dictionary (hdrfilm's 768 x 576 by default), or None."""
    if film is None or isinstance(film, dict):
        film = film or {}
        return int(film.get("width", _HDRFILM_SIZE[0])), int(film.get("height", _HDRFILM_SIZE[1]))
    size = film.size()
    return int(size.x), int(size.y)


def register():
    """Register ``shaped_thinlens`` and ``tilted_thinlens`` for lfbench's variant (once per variant); return mitsuba."""
    mi = mitsuba_setup.mitsuba()
    variant = mi.variant()
    if variant not in _CLASSES:
        shaped = _shaped_class(mi)
        tilted = _tilted_class(shaped)
        mi.register_sensor(PLUGIN, lambda props: shaped(props))
        mi.register_sensor(TILTED_PLUGIN, lambda props: tilted(props))
        _CLASSES[variant] = shaped, tilted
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


def _shaped_class(mi):
    """The ``shaped_thinlens`` ``mi.Sensor`` subclass for the current variant (its base class is the variant's)."""
    import drjit as dr

    class ShapedThinLens(mi.Sensor):
        plugin = PLUGIN

        def __init__(self, props):
            mi.Sensor.__init__(self, props)
            film = self.film()
            size = film.size()
            self.x_fov = float(mi.parse_fov(props, size.x / size.y))
            self.aperture_radius = float(props["aperture_radius"])
            if not (math.isfinite(self.aperture_radius) and self.aperture_radius >= 0):
                raise ValueError(f"{self.plugin} aperture_radius must be finite and >= 0, got {self.aperture_radius}")
            self.aperture_radius = max(self.aperture_radius, float(dr.epsilon(mi.Float)))  # thinlens's rule for 0
            self.principal_point = film_shift(props, (1, 1))  # fractions of the film size, as perspective's
            self.near_clip = float(props["near_clip"]) if ("near_clip" in props) else 1e-2
            self.far_clip = float(props["far_clip"]) if ("far_clip" in props) else 1e4
            self.focus_distance = self.focus_depth(props)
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

        def focus_depth(self, props):
            """The focus depth on the optical axis: ``focus_distance`` (default ``far_clip``)."""
            return float(props["focus_distance"]) if ("focus_distance" in props) else self.far_clip

        def focus_scale(self, p):
            """``t`` with ``t p`` on the focal plane, for the near-plane point `p` of a pinhole ray."""
            return self.focus_distance / p.z

        def _rays(self, time, wavelength_sample, position_sample, aperture_sample, active):
            wavelengths, weight = self.sample_wavelengths(dr.zeros(mi.SurfaceInteraction3f), wavelength_sample, active)
            px, py = self.principal_point
            if px != 0.0 or py != 0.0:  # perspective's film shift: added to the position sample
                position_sample = mi.Point2f(position_sample.x + px, position_sample.y + py)
            near_p = self.sample_to_camera @ mi.Point3f(position_sample.x, position_sample.y, 0.0)
            a = self.warp.sample(aperture_sample) * self.aperture_radius
            aperture_p = mi.Point3f(a.x, a.y, 0.0)
            d = dr.normalize(mi.Vector3f(near_p * self.focus_scale(near_p) - aperture_p))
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
            return ray, weight, near_p, aperture_p

        def sample_ray(self, time, wavelength_sample, position_sample, aperture_sample, active=True):
            ray, weight, *_ = self._rays(time, wavelength_sample, position_sample, aperture_sample, active)
            return mi.Ray3f(ray), weight

        def sample_ray_differential(self, time, wavelength_sample, position_sample, aperture_sample, active=True):
            ray, weight, near_p, aperture_p = self._rays(time, wavelength_sample, position_sample, aperture_sample,
                                                         active)
            to_world = self.world_transform()
            ray.o_x = ray.o
            ray.o_y = ray.o
            px, py = near_p + self.dx, near_p + self.dy  # the neighbouring pixels' pinhole rays, to the focal plane
            ray.d_x = to_world @ dr.normalize(mi.Vector3f(px * self.focus_scale(px) - aperture_p))
            ray.d_y = to_world @ dr.normalize(mi.Vector3f(py * self.focus_scale(py) - aperture_p))
            ray.has_differentials = True
            return ray, weight

        def bbox(self):
            p = self.world_transform() @ mi.ScalarPoint3f(0, 0, 0)
            return mi.ScalarBoundingBox3f(p, p)

        def to_string(self):
            return (f"ShapedThinLens[aperture={self.aperture!r}, aperture_radius={self.aperture_radius}, "
                    f"focus_distance={self.focus_distance}, x_fov={self.x_fov}]")

    return ShapedThinLens


def _tilted_class(shaped):
    """The ``tilted_thinlens`` sensor class: `shaped` (:func:`_shaped_class`) with the plane of :func:`tilted_focus`."""

    class TiltedThinLens(shaped):
        plugin = TILTED_PLUGIN

        def focus_depth(self, props):
            """Z_0 of the plane of ``focus_disparity``, ``focus_slope_x``, ``focus_slope_y`` (:func:`tilted_focus`)."""
            geometry = grid_geometry(props)
            focus = [props[n] if (n in props) else 0.0 for n in _FOCUS_NAMES]  # d_0 is there: grid_geometry checked
            size = film_size(self.film())
            self.plane = tilted_focus(geometry, focus, size, film_shift(props, size))
            f_film = 0.5 * self.film().size().x / math.tan(math.radians(self.x_fov) / 2)
            if not math.isclose(f_film, float(props["focal_px"]), rel_tol=1e-5):
                raise ValueError(f"tilted_thinlens focal_px = {float(props['focal_px'])!r} is not the film's "
                                 f"(W / 2) / tan(x_fov / 2) = {f_film!r}; give the fov of the grid's views")
            return self.plane.depth

        def focus_scale(self, p):
            """``t = Z_0 / (p_z - s_x p_x - s_y p_y)``: ``t p`` is on the tilted plane (module docstring)."""
            return self.plane.depth / (p.z - self.plane.slope_x * p.x - self.plane.slope_y * p.y)

        def to_string(self):
            return (f"TiltedThinLens[aperture={self.aperture!r}, aperture_radius={self.aperture_radius}, "
                    f"plane={self.plane}, x_fov={self.x_fov}]")

    return TiltedThinLens


def grid_geometry(props) -> GridGeometry:
    """The :class:`GridGeometry` of a ``tilted_thinlens``'s ``baseline``, ``focal_px``, ``grid_focus_distance``."""
    if "focus_distance" in props:
        raise ValueError("tilted_thinlens takes its focus from focus_disparity, focus_slope_x and focus_slope_y, "
                         "not focus_distance")
    missing = [n for n in (*_GRID_NAMES, _FOCUS_NAMES[0]) if n not in props]
    if missing:
        raise ValueError(f"tilted_thinlens needs {', '.join(missing)}; build it with tilted_sensor_dict")
    b, f, zf = (float(props[n]) for n in _GRID_NAMES)
    try:
        return GridGeometry(b, f, zf)
    except ValueError as e:
        raise ValueError(f"tilted_thinlens {str(e).replace('focus_distance', 'grid_focus_distance')}") from None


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
