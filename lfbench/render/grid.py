"""Mitsuba 3 renderer of camera-grid light fields with ground truth and thin-lens references.

:func:`render_lightfield` is the entry point (paper Fig. 1 and Eq. 2); the
parts it puts together each have their module:

* :mod:`lfbench.render.renderer`: the camera grid in Mitsuba (pinhole views
  whose frustums coincide on ``Z = Z_F``, ground truth from one pixel-centre
  ray per pixel, thin-lens references, reference seeds);
* :mod:`lfbench.render.quality`: the noise-matched samples per pixel
  (:class:`RenderQuality`, the two-seed PSNR recorded as the noise floor);
* :mod:`lfbench.render.arguments`: the grid presets, the stated caps and
  every check made before anything renders (errors are
  :class:`RenderArgumentError` naming the argument, ``references[2]``);
* :mod:`lfbench.render.cache`: the cache folder, the key, and entries that
  cannot be used rendered again;
* :mod:`lfbench.render.camera`: the camera blur, applied to the cached sharp
  render.

What this module decides:

* ``focus`` places the grid's own focal plane ``Z_F``: None (the scene's),
  a depth, or ``"middle"`` (the depth whose disparity is the middle of the
  centre view's range: ``1/Z_F = (1/Z_min + 1/Z_max) / 2``), so that a
  protocol focus is ``d_F = 0`` and needs no resampling.
* Validation: every argument is checked before anything renders; the
  references' circle of confusion and focus at infinity need the centre
  view's disparity, found by casting its pixel-centre rays (or read from
  the cached light field), still before anything renders.  A grid that
  would not fit in the available memory (:func:`check_fits`) is refused.
* Bit stability: renders are the same image run to run except for one
  float32 ulp at the pixels whose samples straddle two of Dr.Jit's
  16384-lane blocks (every ``16384 / spp``-th pixel), summed by atomics in
  a varying order; what that does downstream is in reports/README.md
  ("Reproducibility, as measured").
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from lfbench.core.geometry import GridGeometry
from lfbench.core.lightfield import LightField
from lfbench.render.arguments import (
    MAX_PARALLAX,
    MAX_SEED,
    MAX_SIZE,
    MAX_SPP,
    MAX_TARGET_DB,
    MAX_VIEWS,
    PRESETS,
    GridPreset,
    check_fits,
    check_focal_plane,
    check_focus,
    check_reference_blur,
    check_references,
    estimate_bytes,
    resolve_grid,
)
from lfbench.render.cache import (
    CacheEntryWarning,
    cache_key,
    check_replaceable,
    has_reference,
    hash_key,
    key_spec,
    load_cached,
)
from lfbench.render.camera import blur_lightfield, check_camera_blur
from lfbench.render.errors import RenderArgumentError
from lfbench.render.locations import cache_root
from lfbench.render.quality import NoiseTargetWarning, RenderQuality, check_quality, sample_count
from lfbench.render.renderer import (
    DEFAULT_INTEGRATOR,
    REFERENCE_SEED_RULE,
    RENDER_VERSION,
    GridRenderer,
    centre_disparity,
    declared_transport,
    reference_seed,
    render_grid,
    render_reference,
)
from lfbench.render.scene import Scene, default_params, resolve_scene
from lfbench.render.transport import transport_of

__all__ = [
    "CacheEntryWarning", "DEFAULT_INTEGRATOR", "GridPreset", "MAX_PARALLAX", "MAX_SEED", "MAX_SIZE", "MAX_SPP",
    "MAX_TARGET_DB", "MAX_VIEWS", "NoiseTargetWarning", "PRESETS", "REFERENCE_SEED_RULE", "RENDER_VERSION",
    "RenderArgumentError", "RenderOptions", "RenderQuality", "cache_key", "cache_root", "check_fits", "check_focus",
    "check_references", "estimate_bytes", "reference_seed", "render_lightfield", "resolve_grid", "sample_count",
]


@dataclass(frozen=True)
class RenderOptions:
    """How a light field is rendered and kept, apart from what it shows (:func:`render_lightfield`).

    cache_dir : path, optional
        Cache folder (:func:`cache_root`: else ``$LFBENCH_CACHE``, else
        ``~/.cache/lfbench``).
    progress : bool
        Show a progress bar over the views.
    quality : RenderQuality
        Noise targets, spp caps and seed.

    Checked by :func:`render_lightfield` before anything renders, with its
    other arguments.
    """

    cache_dir: str | os.PathLike | None = None
    progress: bool = True
    quality: RenderQuality = RenderQuality()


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


def _plan(scene, views, size, preset, focus, references, camera_blur, quality) -> _Plan:
    """Check every argument of :func:`render_lightfield` that describes the light field and needs no rendering."""
    scene = resolve_scene(scene)
    views, size = resolve_grid(scene, views, size, preset)
    focus = check_focus(focus)
    refs = check_references(references, views=views, size=size)
    quality = with_transport_caps(check_quality(quality, "render_lightfield"), scene.params)
    check_fits(views, size, references=len(refs))
    if scene.params is not None and focus != "middle":
        zf = scene.params.focus_distance if focus is None else focus
        check_focal_plane(focus, zf, GridGeometry(scene.params.baseline_at(size), scene.params.focal_px(size), zf), size)
    return _Plan(scene, views, size, focus, tuple(refs), quality, check_camera_blur(camera_blur))


def with_transport_caps(quality: RenderQuality, params) -> RenderQuality:
    """``quality`` with its spp caps raised to what the scene's transport needs (:mod:`lfbench.render.transport`):
    a glossy scene's views converge slowly; a scene without a transport keeps the caps it was given."""
    if params is None or not params.transport:
        return quality
    t = transport_of(params.transport)
    return replace(quality, view_spp_cap=min(MAX_SPP, quality.view_spp_cap * t.view_cap_factor))


def render_lightfield(
    scene,
    *,
    views: int | None = None,
    size: int | None = None,
    preset: str | None = None,
    focus=None,
    references=(),
    camera_blur: float = 0.0,
    options: RenderOptions = RenderOptions(),
) -> LightField:
    """Render (or load from the cache) the light field of `scene` on a views x views grid.

    Every argument is checked before anything renders (module docstring,
    "Validation"); a bad one raises :class:`RenderArgumentError` naming it.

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
    references : iterable of (d_F, rho_A) or (d_F, rho_A, lens)
        Thin-lens references, in units of the rendered grid, each usable by
        the refocus stage (:func:`check_references`): a pair is the paper's
        lens (Mitsuba's ``thinlens`` at the centre view); a triple's
        :class:`lfbench.core.lens.Lens` sets the aperture shape, a tilted
        focal plane ``d_F + g_x x + g_y y`` on the centre view's pixels and
        the viewpoint (:meth:`GridRenderer.lens_scene`), any radius.  A triple
        with the paper's lens is the pair.  Each is stored with its lens's key
        (``lf.reference(d_F, rho_A, lens=lens)``).
    camera_blur : float
        Standard deviation in px of the camera's Gaussian MTF applied to
        every view and reference (:mod:`lfbench.render.camera`; 0 .. 16).
        The cache holds the sharp render; the blurred light field is derived
        from it, with ``meta["camera_blur_px"]`` and a ``cache_key`` that
        includes the blur.
    options : RenderOptions
        The cache folder, the progress bar and the sampling
        (:class:`RenderQuality`).
    """
    t0 = time.perf_counter()
    if not isinstance(options, RenderOptions):
        raise TypeError(f"render_lightfield() options must be a RenderOptions, got {type(options).__name__}")
    plan = _plan(scene, views, size, preset, focus, references, camera_blur, options.quality)
    quality = plan.quality
    progress = options.progress
    if not isinstance(progress, (bool, np.bool_)):
        raise RenderArgumentError("progress", f" must be True or False, got {progress!r}")
    root = cache_root(options.cache_dir)
    scene = plan.scene
    spec = key_spec(scene, plan.views, plan.size, plan.focus, quality)  # the scene's bytes hashed once
    key = hash_key(spec)
    folder = root / "lightfields" / f"{scene.name}-{key[:16]}"
    lf = load_cached(folder, key)
    if lf is None:
        check_replaceable(folder)
    elif "max_depth" not in lf.meta:  # cached before the meta said what was rendered: the same files say it
        lf.meta.update(declared_transport(scene, scene.params))
    missing = [(k, r) for k, r in enumerate(plan.references)
               if lf is None or not has_reference(lf, r, quality.reference_target_db)]
    if lf is not None and not missing:
        lf.meta["cache_hit"] = True
        lf.meta["cache_folder"] = str(folder)
        return _with_camera_blur(lf, plan, spec)
    if lf is not None:
        check_reference_blur(missing, lf.geometry, lf.centre_disparity, plan.size)
    gr = _grid_renderer(scene, root / "textures", plan)
    if lf is None:
        check_reference_blur(missing, gr.geometry(), centre_disparity(gr), plan.size)
        lf = render_grid(gr, scene, plan.focus, key, quality, progress)
    for _, ref in missing:
        render_reference(gr, lf, ref, quality, lf.meta["scene_hash"])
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
    return blur_lightfield(lf, plan.camera_blur, cache_key=hash_key(spec, plan.camera_blur))


def _grid_renderer(scene: Scene, texdir: Path, plan: _Plan) -> GridRenderer:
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
        probe = GridRenderer(mi, base, params, size, params.focus_distance, views, scene.name)
        z, hit = probe.ground_truth()
        if not hit.any():
            raise ValueError(f"scene {scene.name!r}: the centre view hits nothing, cannot place focus='middle'")
        zf = 2.0 / (1.0 / float(z[hit].min()) + 1.0 / float(z[hit].max()))  # mid disparity, Eq. 2
    else:
        zf = focus
    check_focal_plane(focus, zf, GridGeometry(params.baseline_at(size), params.focal_px(size), zf), size)
    return GridRenderer(mi, base, params, size, zf, views, scene.name)
