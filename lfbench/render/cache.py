"""The render cache: its folder, the key a light field is stored under, and loading or replacing an entry.

A light field is stored (``LightField.save``, atomic) under ``$LFBENCH_CACHE``
or ``~/.cache/lfbench`` (:func:`cache_root`), keyed by a hash of the scene's
XML, sidecar and texture bytes, the render parameters and the
Mitsuba/Dr.Jit/lfbench versions (:func:`cache_key`); references are added to
a cached light field when a later call asks for new ones.  An entry that
cannot be read (a truncated ``.npy``, a broken ``lightfield.json``), whose
arrays differ from the sha256 its ``lightfield.json`` lists
(:func:`lfbench.core.folder.verify_folder`), or that belongs to another key
is moved aside into ``<cache root>/quarantine/lightfields/`` with one
:class:`CacheEntryWarning` (:func:`lfbench.core.checked.quarantine`) and
rendered again.  A cached reference made under another seed rule
(:data:`lfbench.render.renderer.REFERENCE_SEED_RULE`) is dropped on load and
rendered again when asked for (the views are kept).
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

from lfbench.core.checked import CacheEntryWarning, quarantine
from lfbench.core.folder import verify_folder
from lfbench.core.lightfield import META_FILE, LightField, load
from lfbench.render.arguments import check_focus, resolve_grid
from lfbench.render.camera import check_camera_blur
from lfbench.render.quality import PILOT_SPP_VIEW, SAMPLER, RenderQuality, check_quality
from lfbench.render.renderer import RENDER_VERSION, REFERENCE_SEED_RULE, versions
from lfbench.render.scene import Scene, resolve_scene


__all__ = ["CacheEntryWarning", "cache_key", "check_replaceable", "has_reference", "hash_key", "key_spec",
           "load_cached"]


def cache_key(scene, *, views=None, size=None, preset=None, focus=None, camera_blur: float = 0.0,
              quality: RenderQuality = RenderQuality()) -> str:
    """The hash a light field is cached under (scene bytes, render parameters, versions).

    Takes the grid and sampling arguments of
    :func:`lfbench.render.grid.render_lightfield` (its ``options.quality`` as
    `quality`); of the quality, only what the views depend on enters the key.
    A camera blur above 0 enters it too (the key of the blurred light field,
    which is derived from the sharp render's entry); at 0 the key is the
    sharp render's, with no blur entry.
    """
    quality = check_quality(quality, "cache_key")
    camera_blur = check_camera_blur(camera_blur)
    scene = resolve_scene(scene)
    views, size = resolve_grid(scene, views, size, preset)
    return hash_key(key_spec(scene, views, size, check_focus(focus), quality), camera_blur)


def key_spec(scene: Scene, views: int, size: int, focus, quality: RenderQuality) -> dict:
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
        **versions(),
    }


def hash_key(spec: dict, camera_blur: float = 0.0) -> str:
    """The key of :func:`key_spec`'s render taken through `camera_blur` (absent at 0: the sharp render's key)."""
    if camera_blur > 0:
        spec = {**spec, "camera_blur_px": camera_blur}
    return hashlib.sha256(json.dumps(spec, sort_keys=True).encode()).hexdigest()


def load_cached(folder: Path, key: str) -> LightField | None:
    """The light field cached in `folder`, or None: absent, or bad and moved aside (render again).

    `folder` is ``<cache root>/lightfields/<name>``.  An entry that cannot be
    read (``load`` raises ValueError, OSError or EOFError: a truncated
    ``.npy``, a broken ``lightfield.json``), whose arrays differ from their
    listed sha256, or whose ``cache_key`` is not `key`, is moved to
    ``<cache root>/quarantine/lightfields/<name>`` with one
    :class:`CacheEntryWarning`; the new render is saved in its place.
    References made under another seed rule
    (:data:`~lfbench.render.renderer.REFERENCE_SEED_RULE`) are dropped.
    """
    if not (folder / META_FILE).is_file():
        return None
    try:
        lf = load(folder)
    except (ValueError, OSError, EOFError) as e:
        quarantine(folder, f"cannot be read: {e}", root=folder.parent.parent, stacklevel=4)
        return None
    problem = verify_folder(folder)
    if problem is None and lf.meta.get("cache_key") != key:
        problem = f"holds another light field (cache_key {lf.meta.get('cache_key')!r})"
    if problem is not None:
        quarantine(folder, problem, root=folder.parent.parent, stacklevel=4)
        return None
    lf.references = [r for r in lf.references if r.meta.get("seed_rule") == REFERENCE_SEED_RULE]
    return lf


def check_replaceable(folder: Path) -> None:
    """FileExistsError, before anything renders, when ``LightField.save`` could not replace `folder`.

    ``atomic_dir`` replaces an existing folder only when it is empty or holds
    ``lightfield.json`` (lfbench's mark), so a user's folder is never deleted.
    """
    if not os.path.lexists(folder):
        return
    if not folder.is_dir() or (any(folder.iterdir()) and not (folder / META_FILE).exists()):
        raise FileExistsError(f"cache entry {folder} exists but is not a light field folder (no {META_FILE}); "
                              "remove it to render it again")


def has_reference(lf: LightField, ref, target_db: float) -> bool:
    """Whether `lf` holds the reference ``ref = (d_F, rho_A)`` or ``(d_F, rho_A, lens)`` (its lens's key among
    the stored references' ``meta["lens"]``) rendered to at least `target_db` two-seed PSNR."""
    r = lf.reference(ref[0], ref[1], lens=ref[2] if len(ref) == 3 else None)
    return r is not None and float(r.meta.get("target_db", -1)) >= target_db
