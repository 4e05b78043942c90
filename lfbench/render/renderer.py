"""The camera grid in Mitsuba 3: one loaded scene, a movable pinhole sensor, and what it renders.

* An S x T grid of ``perspective`` pinhole cameras with parallel optical axes
  along +z, camera (i, j) at ``origin + (-(j - c_j) b, -(i - c_i) b, 0)``
  (image right is world -x in Mitsuba's frame, see :mod:`lfbench.render.scene`),
  with principal-point offsets so that every frustum coincides on the plane
  ``Z = Z_F``.  A camera moved by ``s`` to the image right and ``u`` up
  needs ``ppx = -f_px s / (W Z_F)`` and ``ppy = +f_px u / (H Z_F)``
  (Mitsuba's offsets are fractions of the film size).  The scene is loaded
  once; the sensor is moved through ``mi.traverse`` between views; every
  view has its own sampler seed.  A scene without ``<integrator>`` renders
  with ``path`` (recorded as ``meta["integrator"]``).
* Ground truth per view from ONE pixel-centre ray per pixel
  (``sensor.sample_ray`` at ``((k + 0.5) / H, (l + 0.5) / W)``, then
  ``scene.ray_intersect``; no mixing across edges): z-depth along the
  optical axis (``p.z - origin.z``, not the ray length), ``inf`` for
  misses, and disparity by Eq. 2, ``d = b f_px / Z - b f_px / Z_F``
  (misses get the disparity at infinity, ``-b f_px / Z_F``).
* Thin-lens references of the centre view for ``(d_F, rho_A)`` in units of
  the rendered grid: Mitsuba ``thinlens`` with aperture radius ``rho_A b``
  and focus distance ``Z(d_F)`` from Eq. 2, same fov, centred on the centre
  camera (whose principal-point offset is zero).
* References with another :class:`lfbench.core.lens.Lens`
  (``(d_F, rho_A, lens)``): the same radius ``rho_A b``, through the lens's
  aperture (:mod:`lfbench.render.lens_sensor`: ``shaped_thinlens`` on the flat
  plane ``Z(d_F)``, ``tilted_thinlens`` on the plane whose disparity on the
  centre view's pixels is ``d_F + g_x x + g_y y``), placed as the grid's
  camera at index ``c + offset`` (fractional offsets too) with that camera's
  principal-point offsets (:meth:`GridRenderer.lens_scene`).
* Reference seeds: a reference's sampler seed is a hash of the scene's
  content, its ``(d_F, rho_A)``, its lens's key when the lens is not the
  paper's, and the quality seed (:func:`reference_seed`), so a reference is
  the same image whatever the order it was asked in and whatever the cache
  already held.  Its meta records the rule (``seed_rule``,
  :data:`REFERENCE_SEED_RULE`).
"""

from __future__ import annotations

import hashlib
import json
import math
import time
import xml.etree.ElementTree as ET

import numpy as np

from lfbench import Aperture
from lfbench.core.geometry import GridGeometry, centre_index
from lfbench.core.lens import Lens
from lfbench.core.lightfield import LightField
from lfbench.render.arguments import MAX_SEED, reference_lens
from lfbench.render.quality import SAMPLER, RenderQuality, noise_matched, sample_count
from lfbench.render.scene import Scene
from lfbench.render.transport import transport_of

RENDER_VERSION = 1  # bump when the rendering changes what a cached light field's views contain
#: How a reference's sampler seed is made (:func:`reference_seed`); a cached reference whose
#: meta has another ``seed_rule`` (or none) is rendered again.
REFERENCE_SEED_RULE = 2
DEFAULT_INTEGRATOR = "path"  # for a scene file without <integrator>
_MAX_SAMPLES_PER_PASS = 1 << 24  # pixels * spp per Mitsuba call: bounds the wavefront's memory


# ---------------------------------------------------------------- renderer
class GridRenderer:
    """One loaded scene with a movable perspective sensor (and thin-lens scenes on demand)."""

    def __init__(self, mi, base, params, size: int, focus_distance: float, views: int, name: str):
        self.mi = mi
        self.name = name
        self.base = base
        self.params = params
        self.size = size
        self.views = views
        self.f_px = params.focal_px(size)
        self.b = params.baseline_at(size)
        self.zf = focus_distance
        self.origin = np.asarray(params.origin, dtype=np.float64)
        self.c = centre_index(views, views)
        # A scene file may omit <integrator> (Mitsuba then returns None, and a
        # None in load_dict crashes the process): use a plain path tracer, which
        # renders emitters seen directly and lit surfaces alike.
        # A sidecar's `transport` decides instead (lfbench.render.transport): the depth its light needs.
        integ = base.integrator()
        if params.transport:
            t = transport_of(params.transport)
            self.integrator = t.integrator()
            self.integrator_source = f"transport {t.name}: path, max_depth {t.max_depth}"
        else:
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

    def placement(self, i: float, j: float) -> tuple[np.ndarray, float, float]:
        """Camera (i, j)'s world position and principal-point offsets ``(ppx, ppy)`` (module docstring);
        `i`, `j` may be fractional (a viewpoint between the grid's cameras)."""
        s, u = self.camera_offset(i, j)
        pos = self.origin + np.array([-s, u, 0.0])  # image right = world -x
        return pos, -self.f_px * s / (self.size * self.zf), self.f_px * u / (self.size * self.zf)

    def set_view(self, i: int, j: int) -> None:
        """Move the sensor to camera (i, j): its position and its principal-point offsets (module docstring)."""
        if self.view == (i, j):
            return
        pos, ppx, ppy = self.placement(i, j)
        p = self.traversed
        p["sensor.to_world"] = self._to_world(pos)
        p["sensor.principal_point_offset_x"] = ppx
        p["sensor.principal_point_offset_y"] = ppy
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
        mi, dr = self.mi, drjit()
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
        """The loaded scene seen by a ``thinlens`` sensor at the centre camera (a reference's)."""
        sensor = {"type": "thinlens", "fov": float(self.params.fov), "fov_axis": "x",
                  "aperture_radius": float(aperture_radius), "focus_distance": float(focus_depth),
                  "near_clip": 1e-3, "far_clip": 1e7,
                  "to_world": self._to_world(self.origin), "film": self._film(),
                  "sampler": {"type": SAMPLER, "sample_count": 1}}
        return self.mi.load_dict(self._scene_dict(sensor))

    def lens_scene(self, lens: Lens, aperture_radius: float, focus: float):
        """The loaded scene seen through `lens` (not the paper's) with `aperture_radius`, focused on `focus` = d_F.

        The sensor sits at the camera of grid index ``c + lens.offset`` with its principal-point offsets
        (:meth:`placement`), so that a pinhole there is that view.  Flat plane: ``shaped_thinlens`` at
        ``Z(d_F)`` (Eq. 2), the views' fov.  Tilted: ``tilted_thinlens`` on the world plane whose disparity
        on the centre view's pixels is ``d_F + g_x x + g_y y``, given to the sensor in its own camera's
        form (:func:`lfbench.render.lens_sensor.viewpoint_focus`: ``(D_0 + g x') / (1 - kappa)``,
        ``kappa = g_x o_j + g_y o_i``).  Returns the scene and the sensor's plugin name.
        """
        from lfbench.render import lens_sensor

        lens_sensor.register()
        pos, ppx, ppy = self.placement(self.c[0] + lens.offset[0], self.c[1] + lens.offset[1])
        props = {"aperture_radius": float(aperture_radius), "near_clip": 1e-3, "far_clip": 1e7,
                 "to_world": self._to_world(pos), "film": self._film(),
                 "sampler": {"type": SAMPLER, "sample_count": 1},
                 "principal_point_offset_x": float(ppx), "principal_point_offset_y": float(ppy)}
        aperture = Aperture.of_lens(lens)
        geom = self.geometry()
        if lens.tilted:
            plane = lens_sensor.viewpoint_focus(geom, (focus, *lens.tilt), lens.offset)
            sensor = lens_sensor.tilted_sensor_dict(aperture, geom, plane, **props)
        else:
            sensor = lens_sensor.sensor_dict(aperture, fov=float(self.params.fov), fov_axis="x",
                                             focus_distance=float(geom.disparity_to_depth(focus)), **props)
        return self.mi.load_dict(self._scene_dict(sensor)), sensor["type"]

    def geometry(self) -> GridGeometry:
        """The grid's geometry (baseline, focal length in px, Z_F) as the light field records it."""
        return GridGeometry(self.b, self.f_px, self.zf)


def declared_transport(scene: Scene, params) -> dict:
    """``transport``, ``max_depth`` and ``category`` as a rendered light field's meta records them: the sidecar's
    transport (:mod:`lfbench.render.transport`), else the scene file's ``<integrator>`` (its ``max_depth``; -1, the
    default path tracer's, without one), called ``emission`` at depth 1 (emitters seen directly, nothing else)
    and ``scene`` otherwise."""
    if params is not None and params.transport:
        t = transport_of(params.transport)
        return {"transport": t.name, "max_depth": t.max_depth, "category": params.category}
    depth = -1
    try:
        integ = ET.parse(scene.path).getroot().find("integrator")
    except (ET.ParseError, OSError):
        integ = None
    if integ is not None:
        el = integ.find("integer[@name='max_depth']")
        depth = int(el.get("value")) if el is not None else -1
    return {"transport": "emission" if depth == 1 else "scene", "max_depth": depth,
            "category": params.category if params is not None else ""}


def drjit():
    """The ``drjit`` module (imported on first use, after :func:`lfbench.render.mitsuba.mitsuba` set it up)."""
    import drjit as dr

    return dr


def versions() -> dict:
    """The Mitsuba variant and the Mitsuba, Dr.Jit and lfbench versions: recorded in the meta and the cache key."""
    from lfbench import __version__
    from lfbench.render.mitsuba import info

    inf = info()
    return {"mitsuba_variant": inf.variant, "mitsuba_version": inf.mitsuba_version,
            "drjit_version": inf.drjit_version, "lfbench_version": __version__}


def reference_seed(scene_hash: str, focus: float, aperture: float, seed: int, lens_key: dict | None = None) -> int:
    """The sampler seed of the thin-lens reference ``(d_F, rho_A)`` of a scene: a 31-bit int.

    The first four bytes of the sha256 of (:data:`REFERENCE_SEED_RULE`, the
    scene's content hash, d_F, rho_A, the quality seed, and the lens's key
    (:meth:`lfbench.core.lens.Lens.key`) when it is not the paper's ``{}``), so
    that the same reference gets the same noise whatever was asked before it,
    and a reference of the paper's lens keeps the seed it had before lenses.
    """
    items = [REFERENCE_SEED_RULE, str(scene_hash), float(focus) + 0.0, float(aperture) + 0.0, int(seed)]
    if lens_key:
        items.append(lens_key)
    text = json.dumps(items, sort_keys=True)
    return int.from_bytes(hashlib.sha256(text.encode()).digest()[:4], "big") & MAX_SEED


def centre_disparity(gr: GridRenderer) -> np.ndarray:
    """The centre view's disparity (Eq. 2, misses at infinity) as the light field will hold it: no rendering."""
    gr.set_view(*gr.c)
    z, _ = gr.ground_truth()
    return gr.geometry().depth_to_disparity(z).astype(np.float32)


def render_views(gr: GridRenderer, centre: np.ndarray, spp: int, base_seed: int, progress: bool, name: str):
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


def render_grid(gr: GridRenderer, scene: Scene, focus, key: str, quality: RenderQuality, progress: bool) -> LightField:
    """The light field of the camera grid: views, depth, disparity (Eq. 2) and the metadata the cache keeps.

    Noise-matched spp from the centre view: the noisiest view is not special
    (antialiasing noise only), so every view uses the same count.  The noise
    pairs use seeds above ``base + S T`` (base = seed * 1_000_003), the views
    those below (:func:`render_views`).
    """
    t_views = time.perf_counter()
    ci, cj = gr.c
    gr.set_view(ci, cj)
    n_views = gr.views * gr.views
    base_seed = quality.seed * 1_000_003
    centre, spp, got, pilot = noise_matched(lambda n, s: gr.render(n, s), quality.view_target, base_seed + n_views + 1,
                                            f"scene {scene.name!r} views")
    imgs, depth, hits = render_views(gr, centre, spp, base_seed, progress, scene.name)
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
        **declared_transport(scene, params),
        "disparity_at_infinity": geom.disparity_at_infinity,
        "view_render_seconds": time.perf_counter() - t_views,
        "render_version": RENDER_VERSION,
        **versions(),
    }
    lf = LightField(imgs, geometry=geom, disparity=disparity, depth=depth, meta=meta)
    # The centre view's range over the pixels that hit something, exactly what
    # LightField.disparity_range() returns (misses carry d at infinity and are
    # not part of the scene); None when every centre-view ray misses.
    lf.meta["disparity_range_centre"] = list(lf.disparity_range()) if hit_c.any() else None
    return lf


def render_reference(gr: GridRenderer, lf: LightField, ref: tuple, quality: RenderQuality, scene_hash: str) -> None:
    """Thin-lens reference ``ref = (d_F, rho_A)`` or ``(d_F, rho_A, lens)``: aperture radius rho_A b, focus
    distance Z(d_F) by Eq. 2 (on the optical axis of the lens's camera when tilted).

    The paper's lens (a pair, or ``lens.is_default``) renders with Mitsuba's
    ``thinlens`` at the centre camera, any other through
    :meth:`GridRenderer.lens_scene`; the meta records the sensor and the
    lens's key (``meta["lens"]``, absent for the paper's).  Seeded by
    :func:`reference_seed` (recorded as ``seed`` with ``seed_rule``); the
    focus was checked to lie before infinity.
    """
    t = time.perf_counter()
    focus, aperture = ref[0], ref[1]
    lens = reference_lens(ref)
    geom = lf.geometry
    z_focus = float(geom.disparity_to_depth(focus))  # Eq. 2: Z = b f / (d_F + b f / Z_F)
    key = lens.key()
    if key:
        sc, sensor = gr.lens_scene(lens, aperture * geom.baseline, focus)
        what = f"reference (d_F={focus}, rho_A={aperture}, {lens.label()})"
    else:
        sc, sensor = gr.thinlens_scene(aperture * geom.baseline, z_focus), "thinlens"
        what = f"reference (d_F={focus}, rho_A={aperture})"
    seed = reference_seed(scene_hash, focus, aperture, quality.seed, key)
    target = quality.reference_target
    img, spp, got, pilot = noise_matched(lambda n, s: gr.render(n, s, scene=sc), target, seed, what)
    lf.add_reference(focus, aperture, img, spp=spp, noise_psnr=got, target_db=target.db, pilot=pilot,
                     focus_depth=z_focus, aperture_radius=aperture * geom.baseline,
                     seconds=time.perf_counter() - t, sensor=sensor, seed=seed, seed_rule=REFERENCE_SEED_RULE,
                     lens=key)
