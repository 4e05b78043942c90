"""Mitsuba 3 renderer of camera-grid light fields with ground truth and thin-lens references.

What it renders (issue #2, paper Fig. 1 and Eq. 2):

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
  when the cap stops it.  The stored image is the first of the final pair,
  so the recorded floor is measured, not extrapolated.  Sampler:
  ``multijitter`` (stratified), whose error falls much faster than
  independent sampling's for these smooth pixel/lens integrals.
* ``focus`` places the grid's own focal plane ``Z_F``: None (the scene's),
  a depth, or ``"middle"`` (the depth whose disparity is the middle of the
  centre view's range: ``1/Z_F = (1/Z_min + 1/Z_max) / 2``), so that a
  protocol focus is ``d_F = 0`` and needs no resampling.
* Cache: a light field is stored (``LightField.save``, atomic) under
  ``$LFBENCH_CACHE`` or ``~/.cache/lfbench``, keyed by a hash of the scene's
  XML, sidecar and texture bytes, the render parameters and the
  Mitsuba/Dr.Jit/lfbench versions; references are added to a cached light
  field when a later call asks for new ones.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import time
import warnings
from pathlib import Path

import numpy as np

from lfbench.core.imaging import psnr
from lfbench.core.geometry import GridGeometry, centre_index
from lfbench.core.lightfield import LightField, load
from lfbench.render.scene import Scene, default_params, resolve_scene

RENDER_VERSION = 1  # bump when the rendering changes what a cached light field contains

PRESETS = {
    "hci": {"views": 9, "size": 512},  # HCI 4D benchmark-like 9x9 @ 512x512
    "stanford": {"views": 17, "size": 512},  # Stanford (new) archive-like 17x17
    "stanford_full": {"views": 17, "size": 1024},  # --full
}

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


class NoiseTargetWarning(UserWarning):
    """The spp cap stopped the renderer before the noise target was reached."""


# -------------------------------------------------------------- utilities
def cache_root(cache_dir=None) -> Path:
    """``cache_dir``, else ``$LFBENCH_CACHE``, else ``~/.cache/lfbench``."""
    if cache_dir is not None:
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


def _check_int(name, v, lo):
    if v is None:
        return None
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
        raise ValueError(f"{name} must be an integer, got {v!r}")
    if v < lo:
        raise ValueError(f"{name} must be >= {lo}, got {v}")
    return int(v)


def estimate_bytes(views: int, size: int) -> int:
    """Rough peak memory of rendering a views x views grid of size x size views.

    Why: a huge grid would otherwise fail deep inside Mitsuba (or get the
    process killed) after minutes; this lets the caller refuse it up front.
    Measured (llvm_ad_rgb, `planes`, 3x3 views, 4 spp): peak RSS 602 MB at
    1024 px vs 203 MB at 64 px, i.e. ~400 MB for what this estimates at
    614 MB, so it errs on the safe side.
    """
    n = int(size) * int(size)
    return int(views) * int(views) * n * _BYTES_PER_GRID_PIXEL + n * _BYTES_PER_VIEW_PIXEL


def available_bytes() -> int | None:
    """Memory available to a new allocation (Linux ``MemAvailable``), or None when unknown."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def check_fits(views: int, size: int, names=("views", "size")) -> None:
    """ValueError naming the arguments when the grid would not fit in the available memory."""
    avail = available_bytes()
    need = estimate_bytes(views, size)
    if avail is not None and need > avail:
        gib = 2.0**30
        raise ValueError(
            f"{names[0]} {views} and {names[1]} {size} need about {need / gib:.3g} GiB of memory "
            f"({views}x{views} views of {size}x{size} px with depth and disparity), but only "
            f"{avail / gib:.3g} GiB is available; use fewer views or a smaller size"
        )


def resolve_grid(scene, views=None, size=None, preset=None) -> tuple[int, int]:
    """(views, size) a render of `scene` would use: explicit, else `preset`'s, else the sidecar's, else 9, 512."""
    return _resolve_grid(resolve_scene(scene), views, size, preset)


# ---------------------------------------------------------------- renderer
class _GridRenderer:
    """One loaded scene with a movable perspective sensor (and thin-lens scenes on demand)."""

    def __init__(self, mi, base, params, size: int, focus_distance: float, views: int):
        self.mi = mi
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
            raise ValueError("scene geometry reaches behind the camera plane (z-depth <= 0); move the grid origin")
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


def _noise_matched(render, target_db: float, pilot_spp, cap: int, seed: int, what: str):
    """Render a pair at the spp that reaches `target_db` two-seed PSNR.

    Returns (image, spp, psnr, pilots); the image is the first of the final
    pair, the PSNR is measured on that pair.
    """
    pilots = []
    for n, p in enumerate(pilot_spp):
        pilots.append((p, psnr(render(p, seed + 2 * n), render(p, seed + 2 * n + 1))))
    spp = _spp_for(target_db, pilots, cap)
    img = render(spp, seed + 10)
    got = psnr(img, render(spp, seed + 11))
    if got < target_db and spp < cap:
        # One correction from the last two measurements (the pilots can mislead
        # when the target lies far beyond them).
        pilots_final = [pilots[-1], (spp, got)] if spp > pilots[-1][0] else pilots
        spp2 = max(spp + 1, _spp_for(target_db, pilots_final, cap))
        spp2 = sample_count(min(cap, spp2))
        if spp2 > spp:
            spp = spp2
            img = render(spp, seed + 12)
            got = psnr(img, render(spp, seed + 13))
    if got < target_db:
        why = f"the cap of {cap} spp" if spp >= cap else "the extrapolation"
        warnings.warn(
            f"{what}: two-seed PSNR {got:.1f} dB at {spp} spp is below the target {target_db:.1f} dB "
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


def _resolve_grid(scene: Scene, views, size, preset):
    if preset is not None:
        if preset not in PRESETS:
            raise ValueError(f"preset must be one of {sorted(PRESETS)}, got {preset!r}")
        views = PRESETS[preset]["views"] if views is None else views
        size = PRESETS[preset]["size"] if size is None else size
    views = _check_int("views", views, 2)
    size = _check_int("size", size, 1)
    p = scene.params
    views = views if views is not None else (p.views if p else 9)
    size = size if size is not None else (p.size if p else 512)
    return views, size


def _check_focus(focus):
    if focus is None or focus == "middle":
        return focus
    if isinstance(focus, bool) or not isinstance(focus, (int, float, np.floating, np.integer)):
        raise ValueError(f"focus must be None, a depth > 0 or 'middle', got {focus!r}")
    focus = float(focus)
    if not (math.isfinite(focus) and focus > 0):
        raise ValueError(f"focus must be a finite depth > 0 (scene units from the camera plane), got {focus!r}")
    return focus


def _check_references(references):
    out = []
    for r in references:
        try:
            f, a = (float(v) for v in r)
        except (TypeError, ValueError):
            raise ValueError(f"references must be (d_F, rho_A) pairs of numbers, got {r!r}") from None
        if not math.isfinite(f) or not (math.isfinite(a) and a > 0):
            raise ValueError(f"reference (d_F, rho_A) needs finite d_F and rho_A > 0, got {r!r}")
        if (f, a) not in out:
            out.append((f, a))
    return out


def cache_key(scene, *, views=None, size=None, preset=None, focus=None, view_target_db=45.0, seed=0,
              view_spp_cap=VIEW_SPP_CAP) -> str:
    """The hash a light field is cached under (scene bytes, render parameters, versions)."""
    scene = resolve_scene(scene)
    views, size = _resolve_grid(scene, views, size, preset)
    spec = {
        "render_version": RENDER_VERSION,
        "scene_hash": scene.content_hash(),
        "params": scene.params.to_dict() if scene.params else "bounding-box defaults",
        "views": views,
        "size": size,
        "focus": _check_focus(focus),
        "view_target_db": float(view_target_db),
        "view_spp_cap": int(view_spp_cap),
        "pilot_spp_view": list(PILOT_SPP_VIEW),
        "sampler": SAMPLER,
        "seed": int(seed),
        **_versions(),
    }
    return hashlib.sha256(json.dumps(spec, sort_keys=True).encode()).hexdigest()


# --------------------------------------------------------------------- API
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
    view_target_db: float = 45.0,
    reference_target_db: float = 50.0,
    seed: int = 0,
    view_spp_cap: int = VIEW_SPP_CAP,
    reference_spp_cap: int = REFERENCE_SPP_CAP,
    use_cache: bool = True,
) -> LightField:
    """Render (or load from the cache) the light field of `scene` on a views x views grid.

    Parameters
    ----------
    scene : str, path or Scene
        A built-in scene name (``lfbench scenes``) or a path to a Mitsuba XML file.
    views, size : int, optional
        N for an N x N grid (>= 2) and H = W in pixels; default: `preset`'s,
        else the scene's sidecar, else 9 and 512.
    preset : {"hci", "stanford", "stanford_full"}, optional
        Grid presets (:data:`PRESETS`); explicit `views`/`size` override it.
    focus : None, float or "middle"
        Where the grid's own focal plane Z_F lies (see module docstring).
    references : iterable of (d_F, rho_A)
        Thin-lens references of the centre view, in units of the rendered grid.
    view_target_db, reference_target_db : float
        Two-seed PSNR targets (data range 1) that choose the spp.
    """
    t0 = time.perf_counter()
    scene = resolve_scene(scene)
    views, size = _resolve_grid(scene, views, size, preset)
    focus = _check_focus(focus)
    refs = _check_references(references)
    for name, v in (("view_target_db", view_target_db), ("reference_target_db", reference_target_db)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ValueError(f"{name} must be a finite number of dB > 0, got {v!r}")
    view_spp_cap = _check_int("view_spp_cap", view_spp_cap, 1)
    reference_spp_cap = _check_int("reference_spp_cap", reference_spp_cap, 1)
    check_fits(views, size)

    root = cache_root(cache_dir)
    key = cache_key(scene, views=views, size=size, focus=focus, view_target_db=view_target_db, seed=seed,
                    view_spp_cap=view_spp_cap)
    folder = root / "lightfields" / f"{scene.name}-{key[:16]}"
    lf = None
    if use_cache and (folder / "lightfield.json").is_file():
        try:
            lf = load(folder)
        except (ValueError, OSError, KeyError):
            lf = None  # unreadable cache entry: render again
    missing = [r for r in refs if lf is None or not _has_reference(lf, r, reference_target_db)]
    if lf is not None and not missing:
        lf.meta["cache_hit"] = True
        lf.meta["cache_folder"] = str(folder)
        return lf

    from lfbench.render.mitsuba import mitsuba

    mi = mitsuba()
    base = scene.load(root / "textures")
    params = scene.params or default_params(*(list(v) for v in (base.bbox().min, base.bbox().max)), size=size)

    if focus is None:
        zf = params.focus_distance
    elif focus == "middle":
        probe = _GridRenderer(mi, base, params, size, params.focus_distance, views)
        z, hit = probe.ground_truth()
        if not hit.any():
            raise ValueError(f"scene {scene.name!r}: the centre view hits nothing, cannot place focus='middle'")
        zf = 2.0 / (1.0 / float(z[hit].min()) + 1.0 / float(z[hit].max()))  # mid disparity, Eq. 2
    else:
        zf = focus
    gr = _GridRenderer(mi, base, params, size, zf, views)

    if lf is None:
        lf = _render_grid(gr, scene, params, views, size, focus, key, seed, view_target_db, view_spp_cap, progress)
    for f_d, rho in missing:
        _render_reference(gr, lf, f_d, rho, reference_target_db, reference_spp_cap, seed)
    lf.meta["render_seconds"] = lf.meta.get("render_seconds", 0.0) + (time.perf_counter() - t0)
    if use_cache:
        lf.save(folder)
    lf.meta["cache_hit"] = False
    lf.meta["cache_folder"] = str(folder)
    return lf


def _has_reference(lf: LightField, ref, target_db: float) -> bool:
    r = lf.reference(*ref)
    return r is not None and float(r.meta.get("target_db", -1)) >= target_db


def _render_grid(gr: _GridRenderer, scene, params, views, size, focus, key, seed, target_db, cap, progress):
    from tqdm.auto import tqdm

    S = T = views
    ci, cj = gr.c
    geom = gr.geometry()
    t_views = time.perf_counter()
    # Noise-matched spp from the centre view: the noisiest view is not special
    # (antialiasing noise only), so every view uses the same count.
    gr.set_view(ci, cj)
    n_views = S * T
    # View (i, j) gets seed base + i T + j + 1; the noise pairs use seeds above base + S T.
    base_seed = seed * 1_000_003
    centre, spp, got, pilot = _noise_matched(lambda n, s: gr.render(n, s), target_db, PILOT_SPP_VIEW, cap,
                                             base_seed + n_views + 1, f"scene {scene.name!r} views")
    imgs = np.empty((S, T, size, size, 3), np.float32)
    depth = np.empty((S, T, size, size), np.float32)
    hits = 0
    with tqdm(total=n_views, desc=f"render {scene.name} {S}x{T}@{size}", unit="view", disable=not progress) as bar:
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
    disparity = geom.depth_to_disparity(depth).astype(np.float32)  # Eq. 2; misses -> d at infinity
    hit_c = np.isfinite(depth[ci, cj])
    meta = {
        "scene": scene.name,
        "scene_purpose": scene.purpose,
        "scene_path": str(scene.path),
        "scene_hash": scene.content_hash(),
        "scene_params": params.to_dict(),
        "cache_key": key,
        "views": views,
        "size": size,
        "focus_spec": focus,
        "focus_distance": gr.zf,
        "fov_deg": params.fov,
        "grid_origin": list(map(float, params.origin)),
        "frame": "cameras look along +z, +y up, image right = world -x; camera (i,j) at origin + (-(j-cj) b, -(i-ci) b, 0)",
        "spp_views": spp,
        "noise_psnr_views": got,
        "noise_target_views": target_db,
        "noise_pilot_views": pilot,
        "noise_psnr_definition": "PSNR (dB, data range 1, linear RGB) between the centre view rendered with two seeds",
        "seed": seed,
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


def _render_reference(gr: _GridRenderer, lf: LightField, focus: float, aperture: float, target_db, cap, seed):
    """Thin-lens reference: aperture radius rho_A b, focus distance Z(d_F) by Eq. 2."""
    t = time.perf_counter()
    geom = lf.geometry
    z_focus = float(geom.disparity_to_depth(focus))  # Eq. 2: Z = b f / (d_F + b f / Z_F)
    if not math.isfinite(z_focus):
        raise ValueError(f"reference focus d_F={focus} is at or beyond infinity (d_inf = {geom.disparity_at_infinity:.3f})")
    sc = gr.thinlens_scene(aperture * geom.baseline, z_focus)
    k = len(lf.references) + 1
    img, spp, got, pilot = _noise_matched(lambda n, s: gr.render(n, s, scene=sc), target_db, PILOT_SPP_REFERENCE,
                                          cap, seed * 1_000_003 + 500_000 + 100 * k, f"reference (d_F={focus}, rho_A={aperture})")
    lf.add_reference(focus, aperture, img, spp=spp, noise_psnr=got, target_db=target_db, pilot=pilot,
                     focus_depth=z_focus, aperture_radius=aperture * geom.baseline,
                     seconds=time.perf_counter() - t, sensor="thinlens")
