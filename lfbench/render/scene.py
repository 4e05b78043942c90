"""Scenes: a Mitsuba 3 XML file (no sensor) plus the light-field parameters of its camera grid.

A scene is

* a Mitsuba 3 XML file with geometry, textures and emitters; a sensor in it
  is ignored (the renderer builds its own camera grid), and
* light-field parameters in a sidecar TOML next to it (``name.xml`` ->
  ``name.toml``, table ``[lightfield]``), see :class:`LightFieldParams`.

A file without a sidecar (a user's own scene) gets defaults derived from its
bounding box (:func:`default_params`): the camera grid in front of it (on
the -z side, looking along +z), the focal plane through its middle and the
baseline from Chai et al.'s dense-sampling condition (neighbouring views
differ by at most 1 px of disparity over the scene's depth range).

Frame (Mitsuba's, right-handed): cameras look along +z with +y up, so the
*image right* is world -x.  Camera (i, j) sits at
``origin + (-(j - c_j) b, -(i - c_i) b, 0)``, i.e. one view step to the
right in the grid moves the camera by ``b`` to the image right, one row down
moves it down; ``(c_i, c_j)`` is the centre view, which sits at ``origin``.
Depth Z is measured along +z from the camera plane.  The README's camera-grid
frame (x to the image right, y up, as the viewer sees it) is
``x = -(X - origin_x)``, ``y = Y - origin_y``, ``z = Z - origin_z`` for a
world point ``(X, Y, Z)`` of a scene file (``scenes/README.md``).

Textures: a scene XML may reference ``$texdir/NAME.png``; lfbench writes
those files at render time from :data:`lfbench.render.textures.TEXTURES`
(scikit-image's bundled photographs and procedural patterns, no downloads)
into the cache and passes ``texdir`` to Mitsuba.  Their bytes are part of
the scene hash.

Generated scenes: ``FAMILY:SEED`` names a scene of a seeded scene family
(:mod:`lfbench.render.families`, :func:`family_scene`), built into the cache.
"""

from __future__ import annotations

import hashlib
import math
import os
import re
import tomllib
import xml.etree.ElementTree as ET
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from lfbench.core.validate import did_you_mean
from lfbench.render import families
from lfbench.render.locations import cache_root, scene_dir
from lfbench.render.textures import TEXTURES, texture_png
from lfbench.render.transport import check_category, transport_of

DEFAULT_VIEWS = 9
DEFAULT_SIZE = 512
DEFAULT_FOV = 40.0  # degrees, horizontal (= vertical: views are square)
_TEX_RE = re.compile(r"\$texdir/([A-Za-z0-9_]+)\.png")


# --------------------------------------------------------------- parameters
@dataclass(frozen=True)
class LightFieldParams:
    """Camera-grid parameters of a scene (the sidecar's ``[lightfield]`` table).

    Disparities in ``disparity_range`` are in px per view step at the
    default ``views`` x ``views`` grid and ``size`` (they scale with size).
    With ``fixed_disparity`` (the scene families') they hold at every render
    size instead: the baseline is ``baseline * size / render size``
    (:meth:`baseline_at`), so a smaller render keeps the px-per-view range of
    the data set it stands in for.  ``transport`` and ``category``: what the
    renderer needs to render and which hard case the scene stands for
    (:mod:`lfbench.render.transport`).
    """

    views: int = DEFAULT_VIEWS
    size: int = DEFAULT_SIZE
    baseline: float = 0.01  # b, scene units between neighbouring cameras
    focus_distance: float = 3.0  # Z_F, from the camera plane along +z
    fov: float = DEFAULT_FOV  # degrees, horizontal
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)  # centre camera position
    disparity_range: tuple[float, float] | None = None  # expected (d_min, d_max), informational
    purpose: str = ""
    fixed_disparity: bool = False  # True: the px-per-view disparities hold at any render size (baseline_at)
    transport: str = ""  # lfbench.render.transport.TRANSPORTS: the integrator and spp caps; "" = the file's own
    category: str = ""  # lfbench.render.transport.CATEGORIES: the hard case the scene stands for; "" = none
    source: str = "sidecar"  # "sidecar" | "bounding box"

    def __post_init__(self):
        for name in ("views", "size"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int):
                raise ValueError(f"{name} must be an integer, got {v!r}")
        if self.views < 2:
            raise ValueError(f"views must be >= 2, got {self.views}")
        if self.size < 1:
            raise ValueError(f"size must be > 0, got {self.size}")
        for name in ("baseline", "focus_distance"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {v!r}")
        if not isinstance(self.fixed_disparity, bool):
            raise ValueError(f"fixed_disparity must be true or false, got {self.fixed_disparity!r}")
        if self.transport:
            transport_of(self.transport)
        check_category(self.category)
        if not (0 < self.fov < 180):
            raise ValueError(f"fov must be in (0, 180) degrees, got {self.fov!r}")
        if len(self.origin) != 3 or not all(math.isfinite(float(v)) for v in self.origin):
            raise ValueError(f"origin must be three finite numbers, got {self.origin!r}")

    def baseline_at(self, size: int) -> float:
        """The camera spacing of a render at ``size`` px: ``baseline``, scaled by ``self.size / size`` when
        the disparities are fixed in px per view (``fixed_disparity``)."""
        return self.baseline * self.size / size if self.fixed_disparity else self.baseline

    def focal_px(self, size: int | None = None) -> float:
        """f_px = (W / 2) / tan(fov / 2)."""
        w = self.size if size is None else size
        return 0.5 * w / math.tan(math.radians(self.fov) / 2)

    @classmethod
    def from_toml(cls, path: Path) -> "LightFieldParams":
        try:
            doc = tomllib.loads(Path(path).read_text(encoding="utf-8"))
        except tomllib.TOMLDecodeError as e:
            raise ValueError(f"scene sidecar {path} is not valid TOML: {e}") from None
        t = doc.get("lightfield")
        if not isinstance(t, dict):
            raise ValueError(f"scene sidecar {path} has no [lightfield] table")
        known = {f for f in cls.__dataclass_fields__ if f != "source"}
        extra = set(t) - known
        if extra:
            raise ValueError(f"scene sidecar {path}: unknown keys {sorted(extra)}; known: {sorted(known)}")
        kw = dict(t)
        for k in ("baseline", "focus_distance", "fov"):
            if k in kw and isinstance(kw[k], int) and not isinstance(kw[k], bool):
                kw[k] = float(kw[k])
        if "origin" in kw:
            kw["origin"] = tuple(float(v) for v in kw["origin"])
        if "disparity_range" in kw:
            kw["disparity_range"] = tuple(float(v) for v in kw["disparity_range"])
        try:
            return cls(**kw, source="sidecar")
        except (TypeError, ValueError) as e:
            raise ValueError(f"scene sidecar {path}: {e}") from None

    def to_dict(self) -> dict:
        d = asdict(self)
        # absent when off or empty: the render cache keys of scenes without them stay as they were
        for name, off in (("fixed_disparity", False), ("transport", ""), ("category", "")):
            if d[name] == off:
                del d[name]
        return d


def default_params(bbox_min, bbox_max, *, views: int = DEFAULT_VIEWS, size: int = DEFAULT_SIZE,
                   fov: float = DEFAULT_FOV) -> LightFieldParams:
    """Light-field parameters for a scene that has none, from its bounding box.

    * The grid looks along +z at the box's (x, y) centre, from a distance ``D``
      in front of its near face (z_min) so that a ``fov`` frustum covers the
      larger of its x/y extents: ``D = max(ext_x, ext_y) / 2 / tan(fov / 2)``.
    * Focal plane through the middle: ``Z_F = D + ext_z / 2``.
    * Baseline from the dense-sampling condition (Chai et al. 2000): the
      disparity range between neighbouring views is at most 1 px at ``size``,
      ``b f_px (1/Z_near - 1/Z_far) = 1`` with ``Z_near = D``,
      ``Z_far = D + ext_z``; a flat box (``ext_z < 1% of D``) uses
      ``ext_z = 1% of D`` so the baseline stays finite.
    """
    lo = np.asarray(bbox_min, dtype=np.float64)
    hi = np.asarray(bbox_max, dtype=np.float64)
    if lo.shape != (3,) or hi.shape != (3,) or not (np.isfinite(lo).all() and np.isfinite(hi).all()) or (hi < lo).any():
        raise ValueError(f"scene has no valid bounding box (min={lo.tolist()}, max={hi.tolist()}): does it contain shapes?")
    ext = hi - lo
    half = max(ext[0], ext[1], 1e-6) / 2
    D = half / math.tan(math.radians(fov) / 2)
    ext_z = max(ext[2], 0.01 * D)
    z_near, z_far = D, D + ext_z
    f_px = 0.5 * size / math.tan(math.radians(fov) / 2)
    b = 1.0 / (f_px * (1.0 / z_near - 1.0 / z_far))
    zf = D + ext_z / 2
    centre = (lo + hi) / 2
    origin = (float(centre[0]), float(centre[1]), float(lo[2] - D))
    d_rng = (b * f_px * (1 / z_far - 1 / zf), b * f_px * (1 / z_near - 1 / zf))
    return LightFieldParams(views=views, size=size, baseline=float(b), focus_distance=float(zf), fov=float(fov),
                            origin=origin, disparity_range=d_rng,
                            purpose="user scene (light-field parameters from its bounding box)",
                            source="bounding box")


# -------------------------------------------------------------------- scene
@dataclass(frozen=True)
class Scene:
    """A scene file with its (optional) sidecar; ``params`` None means bounding-box defaults."""

    name: str
    path: Path
    sidecar: Path | None = None
    params: LightFieldParams | None = None
    textures: tuple[str, ...] = field(default=())
    builtin: bool = False
    files: tuple[Path, ...] = field(default=())  # other files the XML names (meshes, bitmaps), hashed too

    @property
    def purpose(self) -> str:
        return self.params.purpose if self.params else "user scene (light-field parameters from its bounding box)"

    def content_hash(self) -> str:
        """sha256 over the XML bytes, the sidecar bytes and every texture's PNG bytes."""
        h = hashlib.sha256()
        h.update(b"xml\0" + self.path.read_bytes())
        if self.sidecar is not None:
            h.update(b"toml\0" + self.sidecar.read_bytes())
        for name in self.textures:
            h.update(f"tex\0{name}\0".encode() + hashlib.sha256(texture_png(name)).digest())
        for f in self.files:  # named as the XML names it (relative to the scene's folder): no machine's absolute path
            name = os.path.relpath(f, self.path.parent)
            h.update(f"file\0{name}\0".encode() + (hashlib.sha256(f.read_bytes()).digest() if f.is_file() else b"missing"))
        return h.hexdigest()

    def write_textures(self, texdir: Path) -> Path:
        """Write the textures the XML references into `texdir` (skipped when present and equal)."""
        texdir = Path(texdir)
        texdir.mkdir(parents=True, exist_ok=True)
        from lfbench.core.atomic import atomic_file

        for name in self.textures:
            data = texture_png(name)
            target = texdir / f"{name}.png"
            if not (target.is_file() and target.read_bytes() == data):
                with atomic_file(target, "wb") as f:
                    f.write(data)
        return texdir

    def load(self, texdir: Path | None = None):
        """Load the XML with Mitsuba (variant chosen by lfbench); returns the ``mi.Scene``."""
        from lfbench.render.mitsuba import mitsuba

        mi = mitsuba()
        kwargs = {}
        if self.textures:
            if texdir is None:
                raise ValueError(f"scene {self.name!r} references textures: pass texdir")
            kwargs["texdir"] = str(self.write_textures(texdir))
        try:
            return mi.load_file(str(self.path), **kwargs)
        except Exception as e:  # Mitsuba raises RuntimeError with a long message
            msg = str(e).strip().splitlines()
            raise ValueError(f"scene {self.path}: Mitsuba cannot load it: {msg[-1] if msg else e}") from None

    def resolved_params(self, mi_scene=None, texdir: Path | None = None) -> LightFieldParams:
        """The sidecar's parameters, or bounding-box defaults (loading the scene if needed)."""
        if self.params is not None:
            return self.params
        if mi_scene is None:
            mi_scene = self.load(texdir)
        bb = mi_scene.bbox()
        try:
            return default_params(list(bb.min), list(bb.max))
        except ValueError as e:
            raise ValueError(f"scene {self.path}: {e}") from None


def _check_xml(path: Path) -> tuple[tuple[str, ...], tuple[Path, ...]]:
    """Parse `path` as XML (malformed -> ValueError); list the built-in textures and other files it names."""
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as e:
        raise ValueError(f"scene {path} is not well-formed XML: {e}") from None
    except OSError as e:
        raise ValueError(f"scene {path} cannot be read: {e}") from None
    if root.tag != "scene":
        raise ValueError(f"scene {path}: root element must be <scene>, got <{root.tag}>")
    names = []
    files = []
    for el in root.iter():
        for v in el.attrib.values():
            for m in _TEX_RE.finditer(v):
                if m.group(1) not in names:
                    names.append(m.group(1))
        if el.tag == "string" and el.get("name") == "filename" and "$" not in el.get("value", "$"):
            f = (path.parent / el.get("value")).resolve()
            if f not in files:
                files.append(f)
    for n in names:
        if n not in TEXTURES:
            raise ValueError(f"scene {path} references unknown texture $texdir/{n}.png; known: {sorted(TEXTURES)}")
    return tuple(names), tuple(files)


def scene_from_file(path: str | os.PathLike, *, builtin: bool = False) -> Scene:
    """A scene from an XML path; its sidecar is the ``.toml`` of the same stem, if present."""
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"scene file {str(path)!r} is not a file (it is a folder); give a Mitsuba 3 XML file")
    if not path.exists():
        raise FileNotFoundError(f"scene file {str(path)!r} does not exist")
    if not path.is_file():
        raise ValueError(f"scene file {str(path)!r} is not a file; give a Mitsuba 3 XML file")
    textures, files = _check_xml(path)
    sidecar = path.with_suffix(".toml")
    params = LightFieldParams.from_toml(sidecar) if sidecar.is_file() else None
    return Scene(name=path.stem, path=path.resolve(), sidecar=sidecar.resolve() if params else None,
                 params=params, textures=textures, builtin=builtin, files=files)


def builtin_scenes() -> dict[str, Scene]:
    """The built-in scenes by name (``scenes/*.xml`` with their sidecars)."""
    return {p.stem: scene_from_file(p, builtin=True) for p in sorted(scene_dir().glob("*.xml"))}


def resolve_scene(scene) -> Scene:
    """A :class:`Scene` from a Scene, a built-in name, ``FAMILY:SEED`` (:func:`family_scene`) or a path to an XML file."""
    if isinstance(scene, Scene):
        return scene
    if not isinstance(scene, (str, os.PathLike)):
        raise TypeError(f"scene must be a built-in name or a path to an XML file, got {type(scene).__name__}")
    s = os.fspath(scene)
    looks_like_path = s.endswith(".xml") or os.sep in s or "/" in s
    if not looks_like_path and families.NAME_RE.match(s):
        return family_scene(s)
    if not looks_like_path:
        scenes = builtin_scenes()
        if s in scenes:
            return scenes[s]
        if os.path.exists(s):  # a local file or folder without a slash: say what is wrong with it
            return scene_from_file(s)
        hint = did_you_mean(s, scenes)
        raise ValueError(f"unknown scene {s!r}{hint}; built-in scenes: {', '.join(scenes)}; or FAMILY:SEED of a scene "
                         f"family ({', '.join(families.families())}); or give a path to an XML file")
    return scene_from_file(s)


def family_scene(name: str, cache_dir=None) -> Scene:
    """The scene ``FAMILY:SEED`` of a seeded scene family (:mod:`lfbench.render.families`), its files built
    into the cache's ``scenes/FAMILY/<hash of their text>/`` (the same bytes for the same seed) and named by
    its ``FAMILY:SEED``."""
    g = families.generated(name)
    # one folder per content: another lfbench's build of the same name lands beside it, nothing is overwritten
    digest = hashlib.sha256((g.xml + "\0" + g.toml).encode()).hexdigest()[:16]
    path = families.build(name, cache_root(cache_dir) / "scenes" / name.split(":")[0] / digest, g)
    return replace(scene_from_file(path), name=name)


def with_params(scene: Scene, **changes) -> Scene:
    """A copy of `scene` with some light-field parameters changed (validated)."""
    return replace(scene, params=replace(scene.resolved_params(), **changes))
