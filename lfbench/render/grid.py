"""Mitsuba 3 renderer of camera-grid light fields with ground truth and thin-lens references.

What it renders (paper Fig. 1 and Eq. 2):

* An S x T grid of ``perspective`` pinhole cameras with parallel optical axes
  along +z, camera (i, j) at ``origin + (-(j - c_j) b, -(i - c_i) b, 0)``
  (image right is world -x in Mitsuba's frame, see :mod:`lfbench.render.scene`),
  with principal-point offsets so that every frustum coincides on the plane
  ``Z = Z_F``.  A camera moved by ``s`` to the image right and ``u`` up
  needs ``ppx = -f_px s / (W Z_F)`` and ``ppy = +f_px u / (H Z_F)``
  (Mitsuba's offsets are fractions of the film size).  The scene is loaded
  once; the sensor is moved through ``mi.traverse`` between views; every
  view has its own sampler seed.  A scene without ``<integrator>`` renders
  with ``path`` (recorded as ``meta["integrator"]``).  A grid that would not
  fit in the available memory (:func:`estimate_bytes`) is refused before
  anything renders.
* Ground truth per view from ONE pixel-centre ray per pixel
  (``sensor.sample_ray`` at ``((k + 0.5) / H, (l + 0.5) / W)``, then
  ``scene.ray_intersect``; no mixing across edges): z-depth along the
  optical axis (``p.z - origin.z``, not the ray length), ``inf`` for
  misses, and disparity by Eq. 2, ``d = b f_px / Z - b f_px / Z_F``
  (misses get the disparity at infinity, ``-b f_px / Z_F``).
* Thin-lens references of the centre view for requested ``(d_F, rho_A)``
  in units of the rendered grid: Mitsuba ``thinlens`` with aperture radius
  ``rho_A b`` and focus distance ``Z(d_F)`` from Eq. 2, same fov, centred
  on the centre camera (whose principal-point offset is zero).
* Noise floor: the centre view and every reference are rendered twice with
  different seeds; the PSNR between the two (data range 1, linear RGB) is
  the *two-seed PSNR* stored in the metadata (``noise_psnr_views``, and
  ``noise_psnr`` in each reference's meta).  The samples per pixel are
  chosen to reach a target two-seed PSNR rather than fixed: two pilot pairs
  (4 and 16 spp for views, 16 and 64 for references) measure how the noise
  falls with spp (variance ~ spp^-k, k clamped to [1, 2]); the extrapolated
  spp (times a 1.2 margin, capped) is rendered as a pair and measured, with
  one correction step if it fell short; a :class:`NoiseTargetWarning` says
  when the cap stops it (targets, caps and the seed: :class:`RenderQuality`).
  The stored image is the first of the final pair, so the recorded floor is
  measured, not extrapolated.  Sampler:
  ``multijitter`` (stratified), whose error falls much faster than
  independent sampling's for these smooth pixel/lens integrals.
* Bit stability: renders are the same image run to run except for one
  float32 ulp at the pixels whose samples straddle two of Dr.Jit's
  16384-lane blocks (every ``16384 / spp``-th pixel), summed by atomics in
  a varying order; what that does downstream is in reports/README.md
  ("Reproducibility, as measured").
* ``focus`` places the grid's own focal plane ``Z_F``: None (the scene's),
  a depth, or ``"middle"`` (the depth whose disparity is the middle of the
  centre view's range: ``1/Z_F = (1/Z_min + 1/Z_max) / 2``), so that a
  protocol focus is ``d_F = 0`` and needs no resampling.
* Reference seeds: a reference's sampler seed is a hash of the scene's
  content, its ``(d_F, rho_A)`` and the quality seed (:func:`reference_seed`),
  so a reference is the same image whatever the order it was asked in and
  whatever the cache already held.  Its meta records the rule
  (``seed_rule``, :data:`REFERENCE_SEED_RULE`); a cached reference made under
  another rule is dropped on load and rendered again when asked for (the
  views are kept).
* Validation: every argument is checked before anything renders
  (:func:`render_lightfield`): the grid and the sampling against stated
  caps (:data:`MAX_VIEWS`, :data:`MAX_SIZE`, :data:`MAX_SPP`,
  :data:`MAX_TARGET_DB`, :data:`MAX_SEED`) and the available memory
  (:func:`check_fits`), the focal plane (content at infinity moves at most
  :data:`MAX_PARALLAX` image widths between neighbouring views), and each
  reference against the rules that the refocus stage applies to a request
  (:mod:`lfbench.refocusing.request`): rho_A within the grid, the refocus shift
  ``|o| |d_F|`` and the circle of confusion ``rho_A |d - d_F|`` (over the
  centre view's disparity, found by casting its pixel-centre rays) at most
  ``max(H, W)`` px, and d_F before infinity.  A reference outside them could
  never be compared with a method.  Errors are :class:`RenderArgumentError`
  naming the argument (``references[2]``).
* Cache: a light field is stored (``LightField.save``, atomic) under
  ``$LFBENCH_CACHE`` or ``~/.cache/lfbench``, keyed by a hash of the scene's
  XML, sidecar and texture bytes, the render parameters and the
  Mitsuba/Dr.Jit/lfbench versions; references are added to a cached light
  field when a later call asks for new ones.  An entry that cannot be read
  (a truncated ``.npy``, a broken ``lightfield.json``) or that belongs to
  another key is rendered again and replaced atomically, with a
  :class:`CacheEntryWarning`.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import time
import warnings
from dataclasses import dataclass, fields, replace
from pathlib import Path
from types import MappingProxyType
from typing import NamedTuple

import numpy as np

from lfbench.core.imaging import psnr
from lfbench.core.memory import available_bytes as _available_bytes
from lfbench.core.geometry import GridGeometry, centre_index
from lfbench.core.lightfield import META_FILE, LightField, load
from lfbench.render.camera import CAMERA_BLUR_RULE, blur_lightfield, is_camera_blur
from lfbench.render.scene import Scene, default_params, resolve_scene

RENDER_VERSION = 1  # bump when the rendering changes what a cached light field's views contain
#: How a reference's sampler seed is made (:func:`reference_seed`); references without it in
#: their meta used the count of references already present (rule 1) and are rendered again.
REFERENCE_SEED_RULE = 2


@dataclass(frozen=True)
class GridPreset:
    """A camera grid of ``views`` x ``views`` cameras with ``size`` x ``size`` pixel views."""

    views: int
    size: int


#: The grid presets, the one table of them (read-only): ``PRESETS["hci"].views``.
PRESETS = MappingProxyType({
    "hci": GridPreset(views=9, size=512),  # HCI 4D benchmark-like 9x9 @ 512x512
    "stanford": GridPreset(views=17, size=512),  # Stanford (new) archive-like 17x17
    "stanford_full": GridPreset(views=17, size=1024),  # `lfbench render --full`
})

# Multi-jittered sampling: pixel-footprint and lens integrals are smooth
# almost everywhere, so its error falls faster than independent sampling's
# (measured on `planes` at 512 px, two-seed PSNR at 4/16/64 spp:
# independent 32.2/38.1/44.2 dB, multijitter 40.6/54.6/64.8 dB).
SAMPLER = "multijitter"
PILOT_SPP_VIEW = (4, 16)
PILOT_SPP_REFERENCE = (16, 64)
VIEW_SPP_CAP = 256
REFERENCE_SPP_CAP = 4096
_SPP_MARGIN = 1.2
_MAX_SAMPLES_PER_PASS = 1 << 24  # pixels * spp per Mitsuba call: bounds the wavefront's memory
DEFAULT_INTEGRATOR = "path"  # for a scene file without <integrator>
# Memory estimate (see estimate_bytes): bytes per grid pixel kept (views RGB +
# depth + disparity, float32 = 20 B) counted twice for the copies made while
# building and saving the light field, and bytes per pixel of ONE view that
# Mitsuba holds at a time (film, pixel-centre rays and their intersections).
_BYTES_PER_GRID_PIXEL = 2 * (3 + 1 + 1) * 4
_BYTES_PER_VIEW_PIXEL = 256
_BYTES_PER_REFERENCE_PIXEL = 2 * 3 * 4  # a reference image (RGB float32), counted twice as the views
# Stated caps of the render arguments, beyond any published light field (HCI 9x9, Stanford
# 17x17, Lytro 15x15, all <= 1024 px) and within what Mitsuba's float32 film coordinates
# and one run's time allow; memory is checked separately (check_fits).
MAX_VIEWS = 65
MAX_SIZE = 8192
MAX_SPP = 1 << 20
MAX_TARGET_DB = 150.0  # one float32 ulp of 1.0 is 6e-8, a two-seed PSNR of ~144 dB
MAX_SEED = 2**31 - 1
MAX_PARALLAX = 1000  # image widths that content at infinity may move between neighbouring views


class NoiseTargetWarning(UserWarning):
    """The spp cap stopped the renderer before the noise target was reached."""


class CacheEntryWarning(UserWarning):
    """A cache entry could not be used (unreadable, or another key's): it is rendered again."""


class RenderArgumentError(ValueError):
    """A bad argument of the render stage.

    ``argument`` names it as :func:`render_lightfield` takes it (``views``,
    ``focus``, ``references[2]``); the message is ``argument + detail``, so that
    the command line can name its own option instead (``--ref -1000,1``).
    """

    def __init__(self, argument: str, detail: str):
        super().__init__(f"{argument}{detail}")
        self.argument = argument
        self.detail = detail


class _NoiseTarget(NamedTuple):
    """Two-seed PSNR target of one kind of image, its pilot spp pair and its spp cap."""

    db: float
    pilot_spp: tuple[int, int]
    cap: int


@dataclass(frozen=True)
class RenderQuality:
    """How finely a light field is sampled: noise targets, spp caps and the seed.

    view_target_db, reference_target_db : float
        Two-seed PSNR (dB, data range 1, linear RGB) that choose the samples
        per pixel of the views and of each thin-lens reference.
        At most :data:`MAX_TARGET_DB`.
    view_spp_cap, reference_spp_cap : int
        The most samples per pixel either gets (1 .. :data:`MAX_SPP`); a
        :class:`NoiseTargetWarning` says when a cap stops short of its target.
    seed : int
        Base of every sampler seed (views, noise pairs, references), 0 ..
        :data:`MAX_SEED`.

    The views' fields are part of the cache key (:func:`cache_key`); the
    references' are not (a cached light field gains references later).
    """

    view_target_db: float = 45.0
    reference_target_db: float = 50.0
    view_spp_cap: int = VIEW_SPP_CAP
    reference_spp_cap: int = REFERENCE_SPP_CAP
    seed: int = 0

    def __post_init__(self):
        for name in ("view_target_db", "reference_target_db"):
            v = getattr(self, name)
            real = isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, (bool, np.bool_))
            if not (real and math.isfinite(v) and 0 < v <= MAX_TARGET_DB):
                raise RenderArgumentError(name, f" must be a finite number of dB in (0, {MAX_TARGET_DB:g}], got {v!r}")
        for name in ("view_spp_cap", "reference_spp_cap"):
            object.__setattr__(self, name, _check_int(name, getattr(self, name), 1, MAX_SPP))
        object.__setattr__(self, "seed", _check_int("seed", self.seed, 0, MAX_SEED))

    @property
    def view_target(self) -> _NoiseTarget:
        return _NoiseTarget(self.view_target_db, PILOT_SPP_VIEW, self.view_spp_cap)

    @property
    def reference_target(self) -> _NoiseTarget:
        return _NoiseTarget(self.reference_target_db, PILOT_SPP_REFERENCE, self.reference_spp_cap)


_QUALITY_FIELDS = tuple(f.name for f in fields(RenderQuality))


# -------------------------------------------------------------- utilities
def cache_root(cache_dir=None) -> Path:
    """``cache_dir``, else ``$LFBENCH_CACHE``, else ``~/.cache/lfbench``."""
    if cache_dir is not None:
        if not isinstance(cache_dir, (str, os.PathLike)) or not os.fspath(cache_dir):
            raise RenderArgumentError("cache_dir", f" must be a folder path, got {cache_dir!r}")
        return Path(cache_dir)
    env = os.environ.get("LFBENCH_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "lfbench"


def _spp_for(target_db: float, pilots, cap: int) -> int:
    """Extrapolate the two-seed PSNR on log(spp) from two pilot pairs.

    Noise variance ~ spp^-k; k is measured from the two pilots and clamped to
    [1, 2] (independent sampling: k = 1, +3 dB per doubling; multi-jitter on
    smooth integrands approaches k = 2), then ``spp = p2 * 10^((target -
    psnr2) / (10 k))`` times a 1.2 margin, capped.
    """
    (p1, db1), (p2, db2) = pilots
    if not math.isfinite(db2):
        return p2
    k = (db2 - db1) / (10 * math.log10(p2 / p1)) if math.isfinite(db1) else 2.0
    k = min(2.0, max(1.0, k))
    need = p2 * 10 ** ((target_db - db2) / (10 * k)) * _SPP_MARGIN
    # Never below the first pilot: the extrapolation does not hold beneath it
    # (1 spp multi-jitter is plain random sampling).
    return sample_count(int(min(cap, max(p1, math.ceil(need)))))


def sample_count(n: int) -> int:
    """The count Mitsuba's multijitter sampler really uses for `n`: a x b, a = floor(sqrt n)."""
    a = max(1, math.isqrt(int(n)))
    return a * math.ceil(n / a)


def _check_int(name, v, lo, hi):
    """`v` as an int in [lo, hi] (None passes through); RenderArgumentError naming `name` otherwise."""
    if v is None:
        return None
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
        raise RenderArgumentError(name, f" must be an integer, got {v!r}")
    if v < lo:
        raise RenderArgumentError(name, f" must be >= {lo}, got {v}")
    if v > hi:
        raise RenderArgumentError(name, f" must be <= {hi}, got {v}")
    return int(v)


def estimate_bytes(views: int, size: int, references: int = 0) -> int:
    """Rough peak memory of rendering a views x views grid of size x size views (and `references` images).

    Why: a huge grid would otherwise fail deep inside Mitsuba (or get the
    process killed) after minutes; this lets the caller refuse it up front.
    Measured (llvm_ad_rgb, `planes`, 3x3 views, 4 spp): peak RSS 602 MB at
    1024 px vs 203 MB at 64 px, i.e. ~400 MB for what this estimates at
    614 MB, so it errs on the safe side.
    """
    n = int(size) * int(size)
    return (int(views) * int(views) * n * _BYTES_PER_GRID_PIXEL + n * _BYTES_PER_VIEW_PIXEL
            + int(references) * n * _BYTES_PER_REFERENCE_PIXEL)


def available_bytes() -> int | None:
    """Memory available to a new allocation (:func:`lfbench.core.memory.available_bytes`); a name tests patch."""
    return _available_bytes()


def check_fits(views: int, size: int, names=("views", "size"), references: int = 0) -> None:
    """ValueError naming the arguments when the grid would not fit in the available memory."""
    avail = available_bytes()
    need = estimate_bytes(views, size, references)
    if avail is not None and need > avail:
        gib = 2.0**30
        refs = f" and {references} references" if references else ""
        raise RenderArgumentError(
            names[0],
            f" {views} and {names[1]} {size} need about {need / gib:.3g} GiB of memory "
            f"({views}x{views} views of {size}x{size} px with depth and disparity{refs}), but only "
            f"{avail / gib:.3g} GiB is available; use fewer views or a smaller size",
        )


def resolve_grid(scene, views=None, size=None, preset=None) -> tuple[int, int]:
    """(views, size) a render of `scene` would use: explicit, else `preset`'s, else the sidecar's, else 9, 512."""
    return _resolve_grid(resolve_scene(scene), views, size, preset)


# ---------------------------------------------------------------- renderer
class _GridRenderer:
    """One loaded scene with a movable perspective sensor (and thin-lens scenes on demand)."""

    def __init__(self, mi, base, params, size: int, focus_distance: float, views: int, name: str):
        self.mi = mi
        self.name = name
        self.base = base
        self.params = params
        self.size = size
        self.views = views
        self.f_px = params.focal_px(size)
        self.b = params.baseline
        self.zf = focus_distance
        self.origin = np.asarray(params.origin, dtype=np.float64)
        self.c = centre_index(views, views)
        # A scene file may omit <integrator> (Mitsuba then returns None, and a
        # None in load_dict crashes the process): use a plain path tracer, which
        # renders emitters seen directly and lit surfaces alike.
        integ = base.integrator()
        self.integrator = integ if integ is not None else {"type": DEFAULT_INTEGRATOR}
        self.integrator_source = "scene" if integ is not None else f"default ({DEFAULT_INTEGRATOR}: the scene has none)"
        self.scene = mi.load_dict(self._scene_dict(self._perspective()))
        self.traversed = mi.traverse(self.scene)
        self.view = None

    # Build the scene from the already-loaded objects (no reload of textures/meshes).
    def _scene_dict(self, sensor: dict) -> dict:
        d = {"type": "scene", "integrator": self.integrator}
        for k, s in enumerate(self.base.shapes()):
            d[f"shape_{k:04d}"] = s
        for k, e in enumerate(self.base.emitters()):
            if e.get_shape() is None:  # area emitters come with their shapes
                d[f"emitter_{k:04d}"] = e
        d["sensor"] = sensor
        return d

    def _film(self) -> dict:
        return {"type": "hdrfilm", "width": self.size, "height": self.size, "pixel_format": "rgb",
                "rfilter": {"type": "box"}}

    def _to_world(self, pos):
        pos = [float(v) for v in pos]
        return self.mi.ScalarTransform4f().look_at(origin=pos, target=[pos[0], pos[1], pos[2] + 1.0], up=[0, 1, 0])

    def _perspective(self) -> dict:
        return {"type": "perspective", "fov": float(self.params.fov), "fov_axis": "x",
                "near_clip": 1e-3, "far_clip": 1e7,
                "to_world": self._to_world(self.origin), "film": self._film(),
                "sampler": {"type": SAMPLER, "sample_count": 1}}

    def camera_offset(self, i: int, j: int) -> tuple[float, float]:
        """(right, up) displacement of camera (i, j) from the centre camera, scene units."""
        return (j - self.c[1]) * self.b, -(i - self.c[0]) * self.b

    def set_view(self, i: int, j: int) -> None:
        if self.view == (i, j):
            return
        s, u = self.camera_offset(i, j)
        pos = self.origin + np.array([-s, u, 0.0])  # image right = world -x
        p = self.traversed
        p["sensor.to_world"] = self._to_world(pos)
        p["sensor.principal_point_offset_x"] = -self.f_px * s / (self.size * self.zf)
        p["sensor.principal_point_offset_y"] = self.f_px * u / (self.size * self.zf)
        p.update()
        self.view = (i, j)

    def render(self, spp: int, seed: int, scene=None) -> np.ndarray:
        """Render with `spp` samples, split into passes that bound memory; seeds distinct per pass."""
        scene = self.scene if scene is None else scene
        # Full passes hold a square count (valid for multijitter as is); the
        # remainder is rounded up by sample_count, and weights use true counts.
        per_pass = max(1, math.isqrt(max(1, _MAX_SAMPLES_PER_PASS // (self.size * self.size))) ** 2)
        acc, done, k = None, 0, 0
        while done < spp:
            n = sample_count(min(per_pass, spp - done))
            img = np.asarray(self.mi.render(scene, spp=n, seed=(seed * 8192 + k) % (1 << 31)), dtype=np.float64)
            acc = img * n if acc is None else acc + img * n
            done += n
            k += 1
        return (acc / done).astype(np.float32)

    def ground_truth(self) -> tuple[np.ndarray, np.ndarray]:
        """z-depth (H, W) of the current view from one pixel-centre ray per pixel; inf for misses."""
        mi, dr = self.mi, _drjit()
        H = W = self.size
        if getattr(self, "_centres", None) is None:  # film positions of the pixel centres, made once
            k, l = np.meshgrid(np.arange(H), np.arange(W), indexing="ij")
            n = H * W
            self._centres = (
                mi.Point2f(((l.ravel() + 0.5) / W).astype(np.float32), ((k.ravel() + 0.5) / H).astype(np.float32)),
                mi.Point2f(dr.full(mi.Float, 0.5, n), dr.full(mi.Float, 0.5, n)),
            )
        sensor = self.scene.sensors()[0]
        ray, _ = sensor.sample_ray(0.0, 0.5, *self._centres)
        si = self.scene.ray_intersect(ray)
        hit = np.asarray(si.is_valid(), dtype=bool).reshape(H, W)
        z = np.asarray(si.p.z, dtype=np.float64).reshape(H, W) - self.origin[2]
        depth = np.where(hit, z, np.inf)
        if hit.any() and (depth[hit] <= 0).any():
            raise ValueError(f"scene {self.name!r}: its geometry reaches behind the camera plane (z-depth <= 0); "
                             "move the grid origin (the sidecar's `origin`)")
        return depth.astype(np.float32), hit

    def thinlens_scene(self, aperture_radius: float, focus_depth: float):
        sensor = {"type": "thinlens", "fov": float(self.params.fov), "fov_axis": "x",
                  "aperture_radius": float(aperture_radius), "focus_distance": float(focus_depth),
                  "near_clip": 1e-3, "far_clip": 1e7,
                  "to_world": self._to_world(self.origin), "film": self._film(),
                  "sampler": {"type": SAMPLER, "sample_count": 1}}
        return self.mi.load_dict(self._scene_dict(sensor))

    def geometry(self) -> GridGeometry:
        return GridGeometry(self.b, self.f_px, self.zf)


def _drjit():
    import drjit as dr

    return dr


def _noise_matched(render, target: _NoiseTarget, seed: int, what: str):
    """Render a pair at the spp that reaches `target.db` two-seed PSNR.

    Returns (image, spp, psnr, pilots); the image is the first of the final
    pair, the PSNR is measured on that pair.
    """
    cap = target.cap
    pilots = []
    for n, p in enumerate(target.pilot_spp):
        pilots.append((p, psnr(render(p, seed + 2 * n), render(p, seed + 2 * n + 1))))
    spp = _spp_for(target.db, pilots, cap)
    img = render(spp, seed + 10)
    got = psnr(img, render(spp, seed + 11))
    if got < target.db and spp < cap:
        # One correction from the last two measurements (the pilots can mislead
        # when the target lies far beyond them).
        pilots_final = [pilots[-1], (spp, got)] if spp > pilots[-1][0] else pilots
        spp2 = max(spp + 1, _spp_for(target.db, pilots_final, cap))
        spp2 = sample_count(min(cap, spp2))
        if spp2 > spp:
            spp = spp2
            img = render(spp, seed + 12)
            got = psnr(img, render(spp, seed + 13))
    if got < target.db:
        why = f"the cap of {cap} spp" if spp >= cap else "the extrapolation"
        warnings.warn(
            f"{what}: two-seed PSNR {got:.1f} dB at {spp} spp is below the target {target.db:.1f} dB "
            f"(stopped by {why}); raise the cap or lower the target",
            NoiseTargetWarning,
            stacklevel=3,
        )
    return img, spp, got, [{"spp": p, "psnr_db": db} for p, db in pilots]


def _versions():
    from lfbench import __version__
    from lfbench.render.mitsuba import info

    inf = info()
    return {"mitsuba_variant": inf.variant, "mitsuba_version": inf.mitsuba_version,
            "drjit_version": inf.drjit_version, "lfbench_version": __version__}


# ------------------------------------------------------------- validation
def _resolve_grid(scene: Scene, views, size, preset):
    """(views, size): explicit, else `preset`'s, else the sidecar's, else 9 and 512; each within the caps."""
    if preset is not None:
        if not isinstance(preset, str) or preset not in PRESETS:
            raise RenderArgumentError("preset", f" must be one of {sorted(PRESETS)}, got {preset!r}")
        views = PRESETS[preset].views if views is None else views
        size = PRESETS[preset].size if size is None else size
    views = _check_int("views", views, 2, MAX_VIEWS)
    size = _check_int("size", size, 1, MAX_SIZE)
    p = scene.params
    try:
        views = views if views is not None else _check_int("views", p.views if p else 9, 2, MAX_VIEWS)
        size = size if size is not None else _check_int("size", p.size if p else 512, 1, MAX_SIZE)
    except RenderArgumentError as e:  # the sidecar's value
        raise RenderArgumentError(e.argument, f" (from {scene.sidecar}){e.detail}") from None
    return views, size


def check_focus(focus):
    """The grid's focal plane as the renderer takes it: None, ``"middle"`` or a finite depth > 0 (a float).

    :class:`RenderArgumentError` naming ``focus`` otherwise.
    """
    if focus is None or (isinstance(focus, str) and focus == "middle"):
        return focus
    if isinstance(focus, bool) or not isinstance(focus, (int, float, np.floating, np.integer)):
        raise RenderArgumentError("focus", f" must be None, a depth > 0 or 'middle', got {focus!r}")
    focus = float(focus)
    if not (math.isfinite(focus) and focus > 0):
        raise RenderArgumentError("focus", f" must be a finite depth > 0 (scene units from the camera plane), got {focus!r}")
    return focus


def _check_focal_plane(focus, zf: float, geometry: GridGeometry, size: int) -> None:
    """Refuse a focal plane Z_F so near the cameras that content at infinity moves by more than
    :data:`MAX_PARALLAX` image widths between neighbouring views (``b f_px / Z_F``, Eq. 2 at Z = inf).

    Such a Z_F is a slip (a depth in the wrong unit, a tiny number): the
    disparities and principal-point offsets it gives grow without bound (and
    overflow Mitsuba's float32 near 0).  The bounding-box defaults of a flat
    scene give about 6 widths, the built-in scenes less than 0.1.
    """
    d_inf = geometry.bf / zf
    if not d_inf <= MAX_PARALLAX * size:
        where = "the scene's focus_distance" if focus is None else f"focus={focus!r}"
        raise RenderArgumentError(
            "focus", f": {where} places the focal plane at Z_F={zf:.4g}, where content at infinity moves by "
            f"{d_inf:.4g} px between neighbouring views, more than {MAX_PARALLAX} widths of the {size}x{size} image: "
            f"Z_F must be at least {geometry.bf / (MAX_PARALLAX * size):.4g} (b f_px / ({MAX_PARALLAX} size))")


def _reference_pair(r) -> tuple[float, float] | None:
    """``(d_F, rho_A)`` as floats when `r` is a pair of real numbers (not bools or text), else None."""
    try:
        items = tuple(r)
    except TypeError:
        return None
    real = (int, float, np.integer, np.floating)
    if isinstance(r, (str, bytes)) or len(items) != 2 or any(isinstance(v, bool) or not isinstance(v, real) for v in items):
        return None
    return float(items[0]), float(items[1])


def _same_reference(a, b, tol: float = 1e-6) -> bool:
    """Whether two (d_F, rho_A) pairs are one reference by :meth:`LightField.reference`'s tolerance."""
    return abs(a[0] - b[0]) <= tol * max(1.0, abs(b[0])) and abs(a[1] - b[1]) <= tol * max(1.0, b[1])


def check_references(references, *, views: int | None = None, size: int | None = None,
                     labels=None) -> list[tuple[float, float]]:
    """Thin-lens references as ``(d_F, rho_A)`` float pairs, every one usable.

    Each item must be a pair of real numbers with finite d_F and finite
    rho_A > 0, given once (within :meth:`LightField.reference`'s tolerance).
    With `views` (and `size`) the refocus stage's rules for a request at the
    centre view (:func:`lfbench.refocusing.request.make_request`) apply as well:
    rho_A at most the grid's reach, half a view step past the outermost views
    (``min(c, N - 1 - c) + 0.5`` for the centre index c), and a refocus shift
    ``|o| |d_F|`` of the outermost view (``|o| = max(c, N - 1 - c)``) of at
    most `size` px.  :class:`RenderArgumentError` naming ``references[k]``
    (or ``labels[k]``) otherwise.
    """
    if isinstance(references, (str, bytes)) or not hasattr(references, "__iter__"):
        raise RenderArgumentError("references", f" must be a list of (d_F, rho_A) pairs, got {references!r}")
    items = list(references)
    labels = list(labels) if labels is not None else [f"references[{k}]" for k in range(len(items))]
    out = []
    for k, r in enumerate(items):
        pair = _reference_pair(r)
        if pair is None:
            raise RenderArgumentError(labels[k], f" must be a (d_F, rho_A) pair of numbers, got {r!r}")
        f, a = pair
        if not math.isfinite(f) or not (math.isfinite(a) and a > 0):
            raise RenderArgumentError(labels[k], f" (d_F, rho_A) needs finite d_F and finite rho_A > 0, got {r!r}")
        for j, o in enumerate(out):
            if _same_reference(pair, o):
                raise RenderArgumentError(labels[k], f" (d_F={f:g}, rho_A={a:g}) repeats {labels[j]}; give each reference once")
        if views is not None:
            _check_reference_reach(labels[k], pair, views, size)
        out.append(pair)
    return out


def _check_reference_reach(label: str, ref: tuple[float, float], views: int, size: int | None) -> None:
    """rho_A within the grid and the refocus shift within the image (the rules of make_request)."""
    f, a = ref
    c = centre_index(views, views)[0]
    reach = min(c, views - 1 - c) + 0.5
    if a > reach + 1e-9:
        raise RenderArgumentError(label, f" (d_F={f:g}, rho_A={a:g}): rho_A is larger than the {views}x{views} grid "
                                         f"around its centre view: at most {reach:g} view steps are covered by views")
    far = max(c, views - 1 - c)
    if size is not None and far * abs(f) > size:
        raise RenderArgumentError(label, f" (d_F={f:g}, rho_A={a:g}): d_F shifts the outermost view (|i - i_r| = {far}) "
                                         f"by {far * abs(f):.3g} px, more than the {size}x{size} image: |d_F| must be at "
                                         f"most {size / far:.4g}")


def _check_reference_blur(refs, geometry: GridGeometry, disparity: np.ndarray | None, size: int) -> None:
    """Refuse references whose focus lies at or beyond infinity (no Z(d_F) by Eq. 2) or whose circle of
    confusion ``rho_A |d - d_F|`` (Eq. 6) over the centre view's disparity exceeds the `size` px image.

    `refs` holds ``(index, (d_F, rho_A))``; `disparity` is the centre view's map (misses at the
    disparity at infinity), the least that a method needing disparity is checked against
    (:func:`lfbench.refocusing.request._check_coc_bound`).
    """
    d_inf = geometry.disparity_at_infinity
    for k, (f, a) in refs:
        label = f"references[{k}]"
        if f <= d_inf:
            raise RenderArgumentError(label, f" (d_F={f:g}, rho_A={a:g}): the focus lies at or beyond infinity "
                                             f"(disparity at infinity {d_inf:.4g} px/view on this grid)")
        if disparity is None:
            continue
        lo, hi = float(np.min(disparity)), float(np.max(disparity))
        worst = a * max(abs(lo - f), abs(hi - f))
        if worst > size:
            raise RenderArgumentError(label, f" (d_F={f:g}, rho_A={a:g}): the centre view's disparity [{lo:.4g}, {hi:.4g}] "
                                             f"px/view gives a circle of confusion of {worst:.3g} px, more than the "
                                             f"{size}x{size} image: |d - d_F| must stay within {size / a:.4g} px/view")


def _check_quality_fields(changes: dict, caller: str) -> None:
    """TypeError for a keyword that is neither an argument of `caller` nor a :class:`RenderQuality` field."""
    for name in changes:
        if name not in _QUALITY_FIELDS:
            raise TypeError(f"{caller}() got an unexpected keyword argument {name!r}")


def _quality(quality, changes: dict, caller: str) -> RenderQuality:
    """`quality` with the keyword `changes` applied (each validated by RenderQuality)."""
    _check_quality_fields(changes, caller)
    if not isinstance(quality, RenderQuality):
        raise TypeError(f"{caller}() quality must be a RenderQuality, got {type(quality).__name__}")
    return replace(quality, **changes)


def cache_key(scene, *, views=None, size=None, preset=None, focus=None, quality: RenderQuality = RenderQuality(),
              camera_blur: float = 0.0, **quality_fields) -> str:
    """The hash a light field is cached under (scene bytes, render parameters, versions).

    Takes the grid and sampling arguments of :func:`render_lightfield` (quality
    fields as keywords too); of the quality, only what the views depend on
    enters the key.  A camera blur above 0 enters it too (the key of the
    blurred light field, which is derived from the sharp render's entry);
    at 0 the key is what it was before the blur existed.
    """
    quality = _quality(quality, quality_fields, "cache_key")
    camera_blur = _camera_blur(camera_blur)
    scene = resolve_scene(scene)
    views, size = _resolve_grid(scene, views, size, preset)
    return _hash_key(_key_spec(scene, views, size, check_focus(focus), quality), camera_blur)


def _key_spec(scene: Scene, views: int, size: int, focus, quality: RenderQuality) -> dict:
    """What the sharp render's cache key hashes (checked arguments): scene bytes, grid, sampling, versions."""
    return {
        "render_version": RENDER_VERSION,
        "scene_hash": scene.content_hash(),
        "params": scene.params.to_dict() if scene.params else "bounding-box defaults",
        "views": views,
        "size": size,
        "focus": focus,
        "view_target_db": float(quality.view_target_db),
        "view_spp_cap": int(quality.view_spp_cap),
        "pilot_spp_view": list(PILOT_SPP_VIEW),
        "sampler": SAMPLER,
        "seed": int(quality.seed),
        **_versions(),
    }


def _hash_key(spec: dict, camera_blur: float = 0.0) -> str:
    """The key of :func:`_key_spec`'s render taken through `camera_blur` (absent at 0: the sharp render's key)."""
    if camera_blur > 0:
        spec = {**spec, "camera_blur_px": camera_blur}
    return hashlib.sha256(json.dumps(spec, sort_keys=True).encode()).hexdigest()


def _camera_blur(value) -> float:
    if not is_camera_blur(value):
        raise RenderArgumentError("camera_blur", f" must be {CAMERA_BLUR_RULE}, got {value!r}")
    return float(value) + 0.0


def reference_seed(scene_hash: str, focus: float, aperture: float, seed: int) -> int:
    """The sampler seed of the thin-lens reference ``(d_F, rho_A)`` of a scene: a 31-bit int.

    The first four bytes of the sha256 of (:data:`REFERENCE_SEED_RULE`, the
    scene's content hash, d_F, rho_A, the quality seed), so that the same
    reference gets the same noise whatever was asked before it.
    """
    text = json.dumps([REFERENCE_SEED_RULE, str(scene_hash), float(focus) + 0.0, float(aperture) + 0.0, int(seed)])
    return int.from_bytes(hashlib.sha256(text.encode()).digest()[:4], "big") & MAX_SEED


# --------------------------------------------------------------------- API
@dataclass(frozen=True)
class _Plan:
    """A checked call of :func:`render_lightfield`: everything it renders or loads."""

    scene: Scene
    views: int
    size: int
    focus: object  # None, "middle" or a depth (check_focus)
    references: tuple
    quality: RenderQuality
    camera_blur: float = 0.0


def _plan(scene, views, size, preset, focus, references, quality: RenderQuality, quality_fields: dict,
          camera_blur=0.0) -> _Plan:
    """Check every argument that needs no rendering (:func:`render_lightfield` documents them).

    Eight parameters: the arguments of :func:`render_lightfield` that describe the light field, as it takes them.
    """
    _check_quality_fields(quality_fields, "render_lightfield")
    scene = resolve_scene(scene)
    views, size = _resolve_grid(scene, views, size, preset)
    focus = check_focus(focus)
    refs = check_references(references, views=views, size=size)
    quality = _quality(quality, quality_fields, "render_lightfield")
    check_fits(views, size, references=len(refs))
    if scene.params is not None and focus != "middle":
        zf = scene.params.focus_distance if focus is None else focus
        _check_focal_plane(focus, zf, GridGeometry(scene.params.baseline, scene.params.focal_px(size), zf), size)
    return _Plan(scene, views, size, focus, tuple(refs), quality, _camera_blur(camera_blur))


def render_lightfield(
    scene,
    *,
    views: int | None = None,
    size: int | None = None,
    preset: str | None = None,
    focus=None,
    references=(),
    cache_dir=None,
    progress: bool = True,
    quality: RenderQuality = RenderQuality(),
    camera_blur: float = 0.0,
    **quality_fields,
) -> LightField:
    """Render (or load from the cache) the light field of `scene` on a views x views grid.

    More than eight arguments because the grid and cache keywords are the
    public interface that the suites, the CLI and the tests pass one by one;
    everything about sampling is one :class:`RenderQuality`.  Every argument
    is checked before anything renders (module docstring, "Validation");
    a bad one raises :class:`RenderArgumentError` naming it.

    Parameters
    ----------
    scene : str, path or Scene
        A built-in scene name (``lfbench scenes``) or a path to a Mitsuba XML file.
    views, size : int, optional
        N for an N x N grid (2 .. :data:`MAX_VIEWS`) and H = W in pixels
        (1 .. :data:`MAX_SIZE`); default: `preset`'s, else the scene's
        sidecar, else 9 and 512.
    preset : {"hci", "stanford", "stanford_full"}, optional
        Grid presets (:data:`PRESETS`); explicit `views`/`size` override it.
    focus : None, float or "middle"
        Where the grid's own focal plane Z_F lies (see module docstring).
    references : iterable of (d_F, rho_A)
        Thin-lens references of the centre view, in units of the rendered
        grid, each usable by the refocus stage (:func:`check_references`).
    cache_dir : path, optional
        Cache folder (:func:`cache_root`).
    progress : bool
        Show a progress bar over the views.
    quality : RenderQuality
        Noise targets, spp caps and seed; its fields may also be given as
        keywords (``view_target_db=30.0`` is ``quality=replace(quality,
        view_target_db=30.0)``).
    camera_blur : float
        Standard deviation in px of the camera's Gaussian MTF applied to
        every view and reference (:mod:`lfbench.render.camera`; 0 .. 16).
        The cache holds the sharp render; the blurred light field is derived
        from it, with ``meta["camera_blur_px"]`` and a ``cache_key`` that
        includes the blur.
    """
    t0 = time.perf_counter()
    plan = _plan(scene, views, size, preset, focus, references, quality, quality_fields, camera_blur)
    quality = plan.quality
    if not isinstance(progress, (bool, np.bool_)):
        raise RenderArgumentError("progress", f" must be True or False, got {progress!r}")
    root = cache_root(cache_dir)
    scene = plan.scene
    spec = _key_spec(scene, plan.views, plan.size, plan.focus, quality)  # the scene's bytes hashed once
    key = _hash_key(spec)
    folder = root / "lightfields" / f"{scene.name}-{key[:16]}"
    lf = _load_cached(folder, key)
    if lf is None:
        _check_replaceable(folder)
    missing = [(k, r) for k, r in enumerate(plan.references)
               if lf is None or not _has_reference(lf, r, quality.reference_target_db)]
    if lf is not None and not missing:
        lf.meta["cache_hit"] = True
        lf.meta["cache_folder"] = str(folder)
        return _with_camera_blur(lf, plan, spec)
    if lf is not None:
        _check_reference_blur(missing, lf.geometry, lf.centre_disparity, plan.size)
    gr = _grid_renderer(scene, root / "textures", plan)
    if lf is None:
        _check_reference_blur(missing, gr.geometry(), _centre_disparity(gr), plan.size)
        lf = _render_grid(gr, scene, plan.focus, key, quality, progress)
    for _, (f_d, rho) in missing:
        _render_reference(gr, lf, (f_d, rho), quality, lf.meta["scene_hash"])
    lf.meta["render_seconds"] = lf.meta.get("render_seconds", 0.0) + (time.perf_counter() - t0)
    lf.save(folder)
    lf.meta["cache_hit"] = False
    lf.meta["cache_folder"] = str(folder)
    return _with_camera_blur(lf, plan, spec)


def _with_camera_blur(lf: LightField, plan: _Plan, spec: dict) -> LightField:
    """The light field as the plan's camera takes it: the sharp render through its Gaussian MTF (if any)."""
    if plan.camera_blur == 0.0:
        lf.meta["camera_blur_px"] = 0.0
        return lf
    return blur_lightfield(lf, plan.camera_blur, cache_key=_hash_key(spec, plan.camera_blur))


def _load_cached(folder: Path, key: str) -> LightField | None:
    """The light field cached in `folder`, or None: absent, unreadable or another key's (render again).

    An entry that cannot be read (``load`` raises ValueError, OSError or
    EOFError: a truncated ``.npy``, a broken ``lightfield.json``) or whose
    ``cache_key`` is not `key` gives a :class:`CacheEntryWarning`; the new
    render replaces it atomically (``LightField.save``).  References made
    under another seed rule (:data:`REFERENCE_SEED_RULE`) are dropped.
    """
    if not (folder / META_FILE).is_file():
        return None
    try:
        lf = load(folder)
    except (ValueError, OSError, EOFError) as e:
        warnings.warn(f"cache entry {folder} cannot be read ({e}); rendering it again", CacheEntryWarning, stacklevel=3)
        return None
    if lf.meta.get("cache_key") != key:
        warnings.warn(f"cache entry {folder} holds another light field (cache_key {lf.meta.get('cache_key')!r}); "
                      "rendering it again", CacheEntryWarning, stacklevel=3)
        return None
    lf.references = [r for r in lf.references if r.meta.get("seed_rule") == REFERENCE_SEED_RULE]
    return lf


def _check_replaceable(folder: Path) -> None:
    """FileExistsError, before anything renders, when ``LightField.save`` could not replace `folder`.

    ``atomic_dir`` replaces an existing folder only when it is empty or holds
    ``lightfield.json`` (lfbench's mark), so a user's folder is never deleted.
    """
    if not os.path.lexists(folder):
        return
    if not folder.is_dir() or (any(folder.iterdir()) and not (folder / META_FILE).exists()):
        raise FileExistsError(f"cache entry {folder} exists but is not a light field folder (no {META_FILE}); "
                              "remove it to render it again")


def _has_reference(lf: LightField, ref, target_db: float) -> bool:
    r = lf.reference(*ref)
    return r is not None and float(r.meta.get("target_db", -1)) >= target_db


def _grid_renderer(scene: Scene, texdir: Path, plan: _Plan) -> _GridRenderer:
    """The loaded scene with its camera grid, the focal plane Z_F placed as ``plan.focus`` says (and checked).

    ``"middle"``: ``1/Z_F = (1/Z_min + 1/Z_max) / 2`` over the centre view's
    hits at the scene's own Z_F (the middle disparity, Eq. 2).
    """
    from lfbench.render.mitsuba import mitsuba

    mi = mitsuba()
    views, size, focus = plan.views, plan.size, plan.focus
    base = scene.load(texdir)
    if scene.params is not None:
        params = scene.params
    else:
        try:
            params = default_params(*(list(v) for v in (base.bbox().min, base.bbox().max)), size=size)
        except ValueError as e:
            raise ValueError(f"scene {scene.path}: {e}") from None
    if focus is None:
        zf = params.focus_distance
    elif focus == "middle":
        probe = _GridRenderer(mi, base, params, size, params.focus_distance, views, scene.name)
        z, hit = probe.ground_truth()
        if not hit.any():
            raise ValueError(f"scene {scene.name!r}: the centre view hits nothing, cannot place focus='middle'")
        zf = 2.0 / (1.0 / float(z[hit].min()) + 1.0 / float(z[hit].max()))  # mid disparity, Eq. 2
    else:
        zf = focus
    _check_focal_plane(focus, zf, GridGeometry(params.baseline, params.focal_px(size), zf), size)
    return _GridRenderer(mi, base, params, size, zf, views, scene.name)


def _centre_disparity(gr: _GridRenderer) -> np.ndarray:
    """The centre view's disparity (Eq. 2, misses at infinity) as the light field will hold it: no rendering."""
    gr.set_view(*gr.c)
    z, _ = gr.ground_truth()
    return gr.geometry().depth_to_disparity(z).astype(np.float32)


def _render_views(gr: _GridRenderer, centre: np.ndarray, spp: int, base_seed: int, progress: bool, name: str):
    """Every view at `spp` (the centre view's image is given) and its ground-truth z-depth.

    View (i, j) gets seed ``base_seed + i T + j + 1``.  Returns the views
    ``(S, T, H, W, 3)``, the depth ``(S, T, H, W)`` (inf for misses) and the
    number of pixels that hit something.
    """
    from tqdm.auto import tqdm

    S = T = gr.views
    size = gr.size
    ci, cj = gr.c
    imgs = np.empty((S, T, size, size, 3), np.float32)
    depth = np.empty((S, T, size, size), np.float32)
    hits = 0
    with tqdm(total=S * T, desc=f"render {name} {S}x{T}@{size}", unit="view", disable=not progress) as bar:
        for i in range(S):
            for j in range(T):
                gr.set_view(i, j)
                if (i, j) == (ci, cj):
                    imgs[i, j] = centre  # first of the measured noise pair
                else:
                    imgs[i, j] = gr.render(spp, base_seed + i * T + j + 1)
                z, hit = gr.ground_truth()
                depth[i, j] = z
                hits += int(hit.sum())
                bar.update(1)
    return imgs, depth, hits


def _render_grid(gr: _GridRenderer, scene: Scene, focus, key: str, quality: RenderQuality, progress: bool) -> LightField:
    """The light field of the camera grid: views, depth, disparity (Eq. 2) and the metadata the cache keeps.

    Noise-matched spp from the centre view: the noisiest view is not special
    (antialiasing noise only), so every view uses the same count.  The noise
    pairs use seeds above ``base + S T`` (base = seed * 1_000_003), the views
    those below (:func:`_render_views`).
    """
    t_views = time.perf_counter()
    ci, cj = gr.c
    gr.set_view(ci, cj)
    n_views = gr.views * gr.views
    base_seed = quality.seed * 1_000_003
    centre, spp, got, pilot = _noise_matched(lambda n, s: gr.render(n, s), quality.view_target, base_seed + n_views + 1,
                                             f"scene {scene.name!r} views")
    imgs, depth, hits = _render_views(gr, centre, spp, base_seed, progress, scene.name)
    geom = gr.geometry()
    params = gr.params
    disparity = geom.depth_to_disparity(depth).astype(np.float32)  # Eq. 2; misses -> d at infinity
    hit_c = np.isfinite(depth[ci, cj])
    meta = {
        "scene": scene.name,
        "scene_purpose": scene.purpose,
        "scene_path": str(scene.path),
        "scene_hash": scene.content_hash(),
        "scene_params": params.to_dict(),
        "cache_key": key,
        "views": gr.views,
        "size": gr.size,
        "focus_spec": focus,
        "focus_distance": gr.zf,
        "fov_deg": params.fov,
        "grid_origin": list(map(float, params.origin)),
        "frame": "cameras look along +z, +y up, image right = world -x; camera (i,j) at origin + (-(j-cj) b, -(i-ci) b, 0)",
        "spp_views": spp,
        "noise_psnr_views": got,
        "noise_target_views": quality.view_target_db,
        "noise_pilot_views": pilot,
        "noise_psnr_definition": "PSNR (dB, data range 1, linear RGB) between the centre view rendered with two seeds",
        "seed": quality.seed,
        "hit_count": hits,
        "miss_count": int(depth.size - hits),
        "hit_fraction": hits / depth.size,
        "integrator": gr.integrator_source,
        "disparity_at_infinity": geom.disparity_at_infinity,
        "view_render_seconds": time.perf_counter() - t_views,
        "render_version": RENDER_VERSION,
        **_versions(),
    }
    lf = LightField(imgs, geometry=geom, disparity=disparity, depth=depth, meta=meta)
    # The centre view's range over the pixels that hit something, exactly what
    # LightField.disparity_range() returns (misses carry d at infinity and are
    # not part of the scene); None when every centre-view ray misses.
    lf.meta["disparity_range_centre"] = list(lf.disparity_range()) if hit_c.any() else None
    return lf


def _render_reference(gr: _GridRenderer, lf: LightField, ref: tuple[float, float], quality: RenderQuality,
                      scene_hash: str) -> None:
    """Thin-lens reference ``ref = (d_F, rho_A)``: aperture radius rho_A b, focus distance Z(d_F) by Eq. 2.

    Seeded by :func:`reference_seed` (recorded as ``seed`` with ``seed_rule``
    in its meta); the focus was checked to lie before infinity.
    """
    t = time.perf_counter()
    focus, aperture = ref
    geom = lf.geometry
    z_focus = float(geom.disparity_to_depth(focus))  # Eq. 2: Z = b f / (d_F + b f / Z_F)
    sc = gr.thinlens_scene(aperture * geom.baseline, z_focus)
    seed = reference_seed(scene_hash, focus, aperture, quality.seed)
    target = quality.reference_target
    img, spp, got, pilot = _noise_matched(lambda n, s: gr.render(n, s, scene=sc), target, seed,
                                          f"reference (d_F={focus}, rho_A={aperture})")
    lf.add_reference(focus, aperture, img, spp=spp, noise_psnr=got, target_db=target.db, pilot=pilot,
                     focus_depth=z_focus, aperture_radius=aperture * geom.baseline,
                     seconds=time.perf_counter() - t, sensor="thinlens", seed=seed, seed_rule=REFERENCE_SEED_RULE)
