"""Seeded procedural scene families: ``FAMILY:SEED`` names a scene that is built, not written by hand.

A family is one TOML file in ``scenes/families/`` (table ``[family]``, :class:`Family`): what kind of
geometry it draws (:data:`KINDS`), how many objects, at which depths, with which textures, on which
camera grid, and the disparity range it aims for.  :func:`generate` turns a family and a seed into a
Mitsuba XML file and its sidecar TOML (the same text for the same seed, byte for byte: one random
generator seeded by the seed and the family's name, numbers written at fixed precision); every other
part of lfbench then sees an ordinary scene (:func:`lfbench.render.scene.family_scene`, through
:func:`lfbench.render.scene.resolve_scene`: the files are built into the cache's ``scenes/`` folder).

Geometry and frame are the built-in scenes' (``scenes/README.md``): unlit emissive surfaces with
textured radiance, path depth 1, cameras looking along +z from the plane z = 0, a textured background
behind everything so that no ray misses.  The camera grid's baseline is chosen from the drawn layout
so that the scene's disparity range (px per view step at the family's grid) has the drawn width, and
the focal plane sits in the middle of the range in inverse depth (``1/Z_F`` the mean of ``1/Z_near``
and ``1/Z_far``): ``d = b f (1/Z - 1/Z_F)`` then spans about ``[-w/2, w/2]``.  The sidecar's
``disparity_range`` is that prediction from the nearest and farthest surface drawn (an occluded
surface can leave the rendered range narrower); ``[generated]`` lists the layers drawn.
"""

from __future__ import annotations

import json
import math
import re
import tomllib
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lfbench.core.atomic import atomic_file
from lfbench.core.validate import did_you_mean
from lfbench.render.locations import scene_dir
from lfbench.render import materials
from lfbench.render.textures import TEXTURES
from lfbench.render.transport import check_category, transport_of

#: What a family draws in front of its background.
KINDS = ("layers", "clutter", "thin", "slanted", "mixed", "glossy", "transparent", "wires")
#: Kinds with surfaces that are lit, not emitters (:mod:`lfbench.render.materials`): their scenes have an
#: environment and a path depth above 1.
LIT_KINDS = ("glossy", "transparent")
NAME_RE = re.compile(r"^([a-z][a-z0-9_]*):([0-9]{1,9})$")
MAX_SEED = 999_999_999


@dataclass(frozen=True)
class Family:
    """One family's table (``scenes/families/NAME.toml``, ``[family]``); ranges are ``[low, high]``."""

    name: str
    purpose: str
    kind: str
    views: int
    size: int
    disparity_width: tuple[float, float]  # d_max - d_min, px per view step at (views, any render size: fixed_disparity)
    count: tuple[int, int]  # objects in front of the background
    depth: tuple[float, float]  # Z of the objects, scene units
    background: tuple[float, float]  # Z of the background
    textures: tuple[str, ...]
    fov: float = 40.0
    transport: str = ""  # lfbench.render.transport: "" = emission (path depth 1, as the Lambertian families)
    category: str = ""  # the hard case its scenes stand for (lfbench.render.transport.CATEGORIES)
    width_px: tuple[float, float] = (0.15, 0.8)  # the wires kind: a strand's width in px at `size`

    @classmethod
    def from_toml(cls, path: Path) -> "Family":
        try:
            doc = tomllib.loads(Path(path).read_text(encoding="utf-8"))
        except (OSError, tomllib.TOMLDecodeError) as e:
            raise ValueError(f"scene family {path}: cannot be read as TOML: {e}") from None
        t = doc.get("family")
        if not isinstance(t, dict):
            raise ValueError(f"scene family {path} has no [family] table")
        known = set(cls.__dataclass_fields__) - {"name"}
        optional = {"fov", "transport", "category", "width_px"}
        if set(t) - known or set(known) - set(t) - optional:
            raise ValueError(f"scene family {path}: expected the keys {sorted(known)} ({', '.join(sorted(optional))} "
                             f"optional), got {sorted(t)}")
        try:
            fam = cls(name=Path(path).stem, purpose=str(t["purpose"]), kind=str(t["kind"]), views=int(t["views"]),
                      size=int(t["size"]), disparity_width=_pair(t["disparity_width"], float),
                      count=_pair(t["count"], int), depth=_pair(t["depth"], float),
                      background=_pair(t["background"], float), textures=tuple(str(x) for x in t["textures"]),
                      fov=float(t.get("fov", 40.0)), transport=str(t.get("transport", "")),
                      category=str(t.get("category", "")), width_px=_pair(t.get("width_px", [0.15, 0.8]), float))
            fam.check()
        except (TypeError, ValueError) as e:
            raise ValueError(f"scene family {path}: {e}") from None
        return fam

    def check(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"kind must be one of {', '.join(KINDS)}, got {self.kind!r}")
        if self.views < 3 or self.views % 2 == 0 or not 16 <= self.size <= 4096:
            raise ValueError(f"views must be odd >= 3 and size 16..4096, got {self.views} and {self.size}")
        for name in ("disparity_width", "depth", "background"):
            lo, hi = getattr(self, name)
            if not 0 < lo <= hi:
                raise ValueError(f"{name} must be [low, high] with 0 < low <= high, got {[lo, hi]}")
        if not 1 <= self.count[0] <= self.count[1] <= 64:
            raise ValueError(f"count must be [low, high] with 1 <= low <= high <= 64, got {list(self.count)}")
        if self.depth[1] >= self.background[0]:
            raise ValueError(f"the objects' depths {list(self.depth)} must lie before the background's {list(self.background)}")
        if self.transport:
            transport_of(self.transport, "transport")
        check_category(self.category)
        if self.kind in LIT_KINDS and self.transport not in ("glossy", "transparent"):
            raise ValueError(f"kind {self.kind!r} draws lit surfaces: transport must be 'glossy' or 'transparent', "
                             f"got {self.transport or 'none'!r}")
        if not 0 < self.width_px[0] <= self.width_px[1]:
            raise ValueError(f"width_px must be [low, high] with 0 < low <= high, got {list(self.width_px)}")
        unknown = [x for x in self.textures if x not in TEXTURES]
        if not self.textures or unknown:
            raise ValueError(f"textures must name built-in textures ({', '.join(sorted(TEXTURES))}), got {unknown or '[]'}")


def _pair(v, kind) -> tuple:
    if not isinstance(v, list) or len(v) != 2:
        raise ValueError(f"expected [low, high], got {v!r}")
    return kind(v[0]), kind(v[1])


def family_dir() -> Path:
    return scene_dir() / "families"


def families() -> dict[str, Family]:
    """The families by name (``scenes/families/*.toml``)."""
    return {p.stem: Family.from_toml(p) for p in sorted(family_dir().glob("*.toml"))}


def parse_name(name: str) -> tuple[Family, int] | None:
    """``(family, seed)`` of ``FAMILY:SEED``; None when ``name`` does not have that form; ValueError for an
    unknown family."""
    m = NAME_RE.match(name) if isinstance(name, str) else None
    if m is None:
        return None
    known = families()
    if m[1] not in known:
        raise ValueError(f"unknown scene family {m[1]!r}{did_you_mean(m[1], known)}; families: {', '.join(known)}")
    return known[m[1]], int(m[2])


# ----------------------------------------------------------------- what a seed draws
@dataclass(frozen=True)
class Layer:
    """One surface drawn: its kind, its nearest and farthest depth, and its XML element."""

    kind: str
    near: float
    far: float
    xml: str


def _f(v: float) -> str:
    return f"{float(v):.6g}"


def _emitter(texture: str) -> str:
    return materials.emitter(texture)


def _rectangle(ident: str, half: tuple[float, float], at: tuple[float, float, float], texture: str,
               tilt: tuple[float, float] = (0.0, 0.0), surface: str | None = None) -> Layer:
    """A textured rectangle facing the cameras (Mitsuba's faces +z: turned by 180 degrees), tilted by
    ``tilt = (about y, about x)`` degrees, centred at ``at``."""
    hx, hy = half
    x, y, z = at
    ay, ax = tilt
    # the depth reach of the tilted rectangle's corners
    reach = abs(hx * math.sin(math.radians(ay))) + abs(hy * math.sin(math.radians(ax)))
    rot = "".join(f'<rotate {axis}="1" angle="{_f(a)}"/>' for axis, a in (("y", ay), ("x", ax)) if a)
    xml = (f'<shape type="rectangle" id="{ident}"><transform name="to_world"><scale x="{_f(hx)}" y="{_f(hy)}"/>'
           f'<rotate y="1" angle="180"/>{rot}<translate x="{_f(x)}" y="{_f(y)}" z="{_f(z)}"/></transform>'
           f'{surface or _emitter(texture)}</shape>')
    return Layer("slanted" if reach else "plane", z - reach, z + reach, xml)


def _sphere(ident: str, r: float, at, texture: str, surface: str | None = None) -> Layer:
    x, y, z = at
    xml = (f'<shape type="sphere" id="{ident}"><point name="center" x="{_f(x)}" y="{_f(y)}" z="{_f(z)}"/>'
           f'<float name="radius" value="{_f(r)}"/>{surface or _emitter(texture)}</shape>')
    return Layer("sphere", z - r, z + r, xml)


def _cube(ident: str, half: float, at, angles, texture: str, surface: str | None = None) -> Layer:
    x, y, z = at
    rot = "".join(f'<rotate {axis}="1" angle="{_f(a)}"/>' for axis, a in zip("xyz", angles))
    xml = (f'<shape type="cube" id="{ident}"><transform name="to_world"><scale value="{_f(half)}"/>{rot}'
           f'<translate x="{_f(x)}" y="{_f(y)}" z="{_f(z)}"/></transform>{surface or _emitter(texture)}</shape>')
    reach = half * math.sqrt(3)  # a bound: the cube turned any way lies within its circumsphere
    return Layer("cube", z - reach, z + reach, xml)


def _cylinder(ident: str, r: float, x: float, z: float, y_extent: float, texture: str) -> Layer:
    xml = (f'<shape type="cylinder" id="{ident}"><point name="p0" x="{_f(x)}" y="{_f(-y_extent)}" z="{_f(z)}"/>'
           f'<point name="p1" x="{_f(x)}" y="{_f(y_extent)}" z="{_f(z)}"/><float name="radius" value="{_f(r)}"/>'
           f'{_emitter(texture)}</shape>')
    return Layer("cylinder", z - r, z + r, xml)


class _Draw:
    """The random choices of one scene: a generator seeded by (seed, family name)."""

    def __init__(self, family: Family, seed: int):
        self.family = family
        self.rng = np.random.default_rng([int(seed), zlib.crc32(family.name.encode())])
        self.half_fov = math.tan(math.radians(family.fov) / 2)
        self.n = 0

    def uniform(self, lo: float, hi: float) -> float:
        return float(self.rng.uniform(lo, hi))

    def texture(self) -> str:
        return str(self.rng.choice(self.family.textures))

    def ident(self, what: str) -> str:
        self.n += 1
        return f"{what}{self.n}"

    def depth(self) -> float:
        lo, hi = self.family.depth
        return 1.0 / self.uniform(1.0 / hi, 1.0 / lo)  # uniform in inverse depth: in disparity

    def spot(self, margin: float) -> tuple[float, float, float, float]:
        """``(z, s, x, y)``: a depth, the half-width of the centre view's frame there, and a place inside
        that frame with ``margin`` of it kept free at the edges."""
        z = self.depth()
        s = z * self.half_fov
        e = s * (1.0 - margin)
        return z, s, self.uniform(-e, e), self.uniform(-e, e)


def _layers(d: _Draw, n: int) -> list[Layer]:
    out = []
    for _ in range(n):
        z, s, x, y = d.spot(0.2)
        out.append(_rectangle(d.ident("plane"), (d.uniform(0.12, 0.4) * s, d.uniform(0.12, 0.4) * s), (x, y, z),
                              d.texture()))
    return out


def _clutter(d: _Draw, n: int) -> list[Layer]:
    out = []
    for _ in range(n):
        z, s, x, y = d.spot(0.15)
        what = int(d.rng.integers(3))
        if what == 0:
            out.append(_sphere(d.ident("sphere"), d.uniform(0.15, 0.4) * s, (x, y, z), d.texture()))
        elif what == 1:
            angles = tuple(d.uniform(0, 90) for _ in range(3))
            out.append(_cube(d.ident("cube"), d.uniform(0.12, 0.3) * s, (x, y, z), angles, d.texture()))
        else:
            out.append(_cylinder(d.ident("cylinder"), d.uniform(0.06, 0.16) * s, x, z, 2.0 * s, d.texture()))
    return out


def _thin(d: _Draw, n: int) -> list[Layer]:
    """Bars 1.5-8 px wide at the family's size, across the whole frame, vertical, horizontal or diagonal."""
    out = []
    f_px = 0.5 * d.family.size / d.half_fov
    for _ in range(n):
        z, s, x, y = d.spot(0.05)
        width = d.uniform(1.5, 8.0) * z / f_px / 2  # half-width in scene units
        turn = float(d.rng.choice([0.0, 90.0, d.uniform(20.0, 70.0)]))
        # a long thin rectangle turned about the view axis (z), so that it stays fronto-parallel
        xml = (f'<shape type="rectangle" id="{d.ident("bar")}"><transform name="to_world">'
               f'<scale x="{_f(width)}" y="{_f(1.5 * s)}"/><rotate y="1" angle="180"/>'
               f'<rotate z="1" angle="{_f(turn)}"/><translate x="{_f(x)}" y="{_f(y)}" z="{_f(z)}"/></transform>'
               f'{_emitter(d.texture())}</shape>')
        out.append(Layer("bar", z, z, xml))
    return out


def _slanted(d: _Draw, n: int) -> list[Layer]:
    """Planes slanted by 25-70 degrees and curved surfaces (large spheres, cylinders) with continuous depth."""
    out = []
    for k in range(n):
        z, s, x, y = d.spot(0.3)
        if k % 2 == 0:
            tilt = (d.uniform(25, 70) * float(d.rng.choice([-1, 1])), d.uniform(0, 30) * float(d.rng.choice([-1, 1])))
            half = (d.uniform(0.5, 0.9) * s, d.uniform(0.5, 0.9) * s)
            # keep its near edge before the camera plane's 40 % and its far edge before the background
            near_room = 0.6 * z
            scale = min(1.0, near_room / max(1e-9, half[0] * abs(math.sin(math.radians(tilt[0])))
                                             + half[1] * abs(math.sin(math.radians(tilt[1])))))
            out.append(_rectangle(d.ident("slanted"), (half[0] * scale, half[1] * scale), (x, y, z), d.texture(), tilt))
        elif d.rng.random() < 0.5:
            out.append(_sphere(d.ident("sphere"), d.uniform(0.25, 0.45) * s, (x, y, z), d.texture()))
        else:
            out.append(_cylinder(d.ident("cylinder"), d.uniform(0.15, 0.3) * s, x, z, 2.0 * s, d.texture()))
    return out


_DRAW = {"layers": _layers, "clutter": _clutter, "thin": _thin, "slanted": _slanted}


def _mixed(d: _Draw, n: int) -> list[Layer]:
    kinds = ("layers", "clutter", "thin", "slanted")
    out: list[Layer] = []
    for k in range(n):
        out += _DRAW[kinds[int(d.rng.integers(len(kinds)))] if k else "thin"](d, 1)
    return out


_DRAW["mixed"] = _mixed


def _named(kind: str, layer: Layer) -> Layer:
    """``layer`` listed as ``kind`` (what it is made of: a mirror, a pane, gold) in the sidecar and `scenes show`."""
    return Layer(kind, layer.near, layer.far, layer.xml)


def _strand(ident: str, r: float, centre, angle: float, length: float, texture: str) -> Layer:
    """A round wire of radius ``r`` through ``centre`` (fronto-parallel), at ``angle`` degrees in the image."""
    x, y, z = centre
    ca, sa = math.cos(math.radians(angle)) * length / 2, math.sin(math.radians(angle)) * length / 2
    xml = (f'<shape type="cylinder" id="{ident}"><point name="p0" x="{_f(x - ca)}" y="{_f(y - sa)}" z="{_f(z)}"/>'
           f'<point name="p1" x="{_f(x + ca)}" y="{_f(y + sa)}" z="{_f(z)}"/><float name="radius" value="{_f(r)}"/>'
           f'{_emitter(texture)}</shape>')
    return Layer("wire", z - r, z + r, xml)


def _wires(d: _Draw, n: int) -> list[Layer]:
    """Strands thinner than a pixel (``width_px`` at the family's size), most in loose bundles like hair, at
    random depths and angles across the frame: every pixel they cross mixes them with what lies behind."""
    out = []
    f_px = 0.5 * d.family.size / d.half_fov
    while len(out) < n:
        z, s, x, y = d.spot(0.1)
        angle = d.uniform(0.0, 180.0)
        for _ in range(int(d.rng.integers(1, 6))):  # a bundle: nearly parallel strands a few px apart
            w_px = d.uniform(*d.family.width_px)
            off = d.uniform(-6.0, 6.0) * z / f_px
            cx = x - off * math.sin(math.radians(angle))
            cy = y + off * math.cos(math.radians(angle))
            out.append(_strand(d.ident("wire"), 0.5 * w_px * z / f_px, (cx, cy, z + d.uniform(-0.02, 0.02) * z),
                               angle + d.uniform(-4.0, 4.0), 3.0 * s, d.texture()))
    return out[:n]


def _glossy(d: _Draw, n: int) -> list[Layer]:
    """Textured emitter planes and glossy objects between them: rough gold, copper and aluminium spheres and
    cubes, rough plastic, rough glass spheres, and in about half the seeds a mirror (a slanted plane)."""
    out = _layers(d, max(1, n // 3))
    mirror = d.rng.random() < 0.5
    for k in range(n - len(out)):
        z, s, x, y = d.spot(0.2)
        what = "mirror" if (mirror and k == 0) else str(d.rng.choice(["conductor", "conductor", "plastic", "glass"]))
        if what == "mirror":
            tilt = (d.uniform(20.0, 35.0) * float(d.rng.choice([-1, 1])), d.uniform(-10.0, 10.0))
            half = (d.uniform(0.25, 0.4) * s, d.uniform(0.25, 0.4) * s)
            out.append(_named("mirror", _rectangle(d.ident("mirror"), half, (x, y, z), "", tilt, surface=materials.mirror())))
            continue
        if what == "conductor":
            surface = materials.rough_conductor(str(d.rng.choice(materials.CONDUCTORS)), d.uniform(0.05, 0.3))
        elif what == "plastic":
            surface = materials.rough_plastic([d.uniform(0.1, 0.8) for _ in range(3)], d.uniform(0.05, 0.2))
        else:
            surface = materials.rough_glass(d.uniform(0.01, 0.08))
        if what != "glass" and d.rng.random() < 0.4:
            angles = tuple(d.uniform(0, 90) for _ in range(3))
            out.append(_named(what, _cube(d.ident("cube"), d.uniform(0.12, 0.25) * s, (x, y, z), angles, "",
                                          surface=surface)))
        else:
            out.append(_named(what, _sphere(d.ident(what), d.uniform(0.15, 0.35) * s, (x, y, z), "", surface=surface)))
    return out


def _transparent(d: _Draw, n: int) -> list[Layer]:
    """Textured emitter planes behind one or two tinted glass panes (nearest of all, covering part of the
    frame) and, in about half the seeds, a gauze: a grid of wires under a pixel wide, 2-4 px apart."""
    out = _layers(d, n)
    near = min(layer.near for layer in out)
    lo = d.family.depth[0]
    for _ in range(int(d.rng.integers(1, 3))):
        z = d.uniform(0.7 * lo, max(0.7 * lo, min(0.95 * near, lo)))
        s = z * d.half_fov
        half = (d.uniform(0.35, 0.7) * s, d.uniform(0.35, 0.7) * s)
        at = (d.uniform(-0.4, 0.4) * s, d.uniform(-0.4, 0.4) * s, z)
        tint = [d.uniform(0.75, 1.0) for _ in range(3)]
        out.append(_named("pane", _rectangle(d.ident("pane"), half, at, "", (d.uniform(-15, 15), d.uniform(-15, 15)),
                                             surface=materials.pane(tint))))
    if d.rng.random() < 0.5:
        f_px = 0.5 * d.family.size / d.half_fov
        z = d.uniform(0.7 * lo, lo)
        s = z * d.half_fov
        pitch, width = d.uniform(2.0, 4.0) * z / f_px, d.uniform(0.3, 0.7) * z / f_px
        cx, cy, half = d.uniform(-0.3, 0.3) * s, d.uniform(-0.3, 0.3) * s, d.uniform(0.25, 0.45) * s
        texture = d.texture()
        for k in range(int(2 * half / pitch) + 1):
            t = -half + k * pitch
            for at, angle in (((cx + t, cy, z), 90.0), ((cx, cy + t, z), 0.0)):
                out.append(_named("gauze", _strand(d.ident("gauze"), width / 2, at, angle, 2 * half, texture)))
    return out


_DRAW.update({"wires": _wires, "glossy": _glossy, "transparent": _transparent})


@dataclass(frozen=True)
class Generated:
    """A family's scene for one seed: the two files' text and what it holds."""

    name: str  # FAMILY:SEED
    xml: str
    toml: str
    layers: tuple[Layer, ...]
    baseline: float
    focus_distance: float
    disparity_range: tuple[float, float]


def generate(family: Family, seed: int) -> Generated:
    """The XML and sidecar of ``family`` at ``seed`` (module docstring); deterministic."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= int(seed) <= MAX_SEED:
        raise ValueError(f"seed must be a whole number 0..{MAX_SEED}, got {seed!r}")
    d = _Draw(family, int(seed))
    n = int(d.rng.integers(family.count[0], family.count[1] + 1))
    layers = _DRAW[family.kind](d, n)
    zb = d.uniform(*family.background)
    grow = zb * d.half_fov * 1.6  # the background fills every view of the grid with room to spare
    layers.append(_rectangle("background", (grow, grow), (0.0, 0.0, zb), d.texture()))
    near = max(1e-3, min(layer.near for layer in layers))
    far = zb
    width = d.uniform(*family.disparity_width)
    f_px = 0.5 * family.size / d.half_fov
    inv_f = 0.5 * (1.0 / near + 1.0 / far)
    baseline = width / (f_px * (1.0 / near - 1.0 / far))
    z_f = 1.0 / inv_f
    d_lo, d_hi = baseline * f_px * (1.0 / far - inv_f), baseline * f_px * (1.0 / near - inv_f)
    name = f"{family.name}:{int(seed)}"
    body = "\n    ".join(layer.xml for layer in layers)
    depth = transport_of(family.transport).max_depth if family.transport else 1
    if family.kind in LIT_KINDS:  # emitters stay emitters (black BSDF); an environment lights the rest
        body = body.replace('<emitter type="area">', materials.BLACK + '<emitter type="area">')
        body += "\n    " + materials.environment(d.texture(), d.uniform(0.8, 1.5))
    note = family.purpose.replace("--", "-")  # an XML comment holds no "--"
    xml = (f'<scene version="3.0.0">\n    <!-- lfbench scene family {family.name!r}, seed {int(seed)} '
           f'(lfbench/render/families.py): {note} -->\n'
           f'    <default name="texdir" value="."/>\n'
           f'    <integrator type="path"><integer name="max_depth" value="{depth}"/></integrator>\n    {body}\n</scene>\n')
    kinds = ", ".join(f'["{layer.kind}", {_f(layer.near)}, {_f(layer.far)}]' for layer in layers)
    toml = (f"# Built by lfbench from the scene family {family.name!r} with seed {int(seed)}; do not edit.\n"
            f"[lightfield]\npurpose = {json.dumps(f'{family.purpose} (family {family.name}, seed {int(seed)})')}\n"
            f"views = {family.views}\nsize = {family.size}\nbaseline = {_f(baseline)}\n"
            f"focus_distance = {_f(z_f)}\nfov = {_f(family.fov)}\norigin = [0.0, 0.0, 0.0]\n"
            f"disparity_range = [{_f(d_lo)}, {_f(d_hi)}]\n"
            f"fixed_disparity = true  # these px-per-view disparities hold at every render size\n"
            + (f"transport = {json.dumps(family.transport)}\n" if family.transport else "")
            + (f"category = {json.dumps(family.category)}\n" if family.category else "") + "\n"
            f"[generated]\nfamily = {json.dumps(family.name)}\nseed = {int(seed)}\n"
            f"# [kind, nearest depth, farthest depth] of every surface drawn, the background last\n"
            f"layers = [{kinds}]\n")
    return Generated(name, xml, toml, tuple(layers), baseline, z_f, (d_lo, d_hi))


def generated(name: str) -> Generated:
    """:func:`generate` of ``FAMILY:SEED``; ValueError for any other name."""
    got = parse_name(name)
    if got is None:
        raise ValueError(f"a scene family's scene is named FAMILY:SEED (e.g. layers:3), got {name!r}")
    return generate(*got)


def build(name: str, out: str | Path, g: Generated | None = None) -> Path:
    """Write ``FAMILY_SEED.xml`` and ``.toml`` of scene ``name`` (``FAMILY:SEED``; ``g``: its
    :func:`generated`, if made already) into the folder ``out``; returns the XML's path.  Files already there
    with the same text are left alone; other files of those names are refused (never overwritten)."""
    g = generated(name) if g is None else g
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {str(out)!r} is not a folder")
    stem = name.replace(":", "_")
    files = {out / f"{stem}.xml": g.xml, out / f"{stem}.toml": g.toml}
    for path, text in files.items():
        if path.exists() and path.read_text(encoding="utf-8") != text:
            raise ValueError(f"{path} exists and is not scene {name} as this lfbench builds it; not overwritten")
    out.mkdir(parents=True, exist_ok=True)
    for path, text in files.items():
        if not path.exists():
            with atomic_file(path) as f:
                f.write(text)
    return out / f"{stem}.xml"
