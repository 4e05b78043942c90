"""The arguments of the renderer: grid presets, stated caps, and every check made before anything renders.

:func:`lfbench.render.grid.render_lightfield` checks the grid and the
sampling against stated caps (:data:`MAX_VIEWS`, :data:`MAX_SIZE`,
:data:`MAX_SPP`, :data:`MAX_TARGET_DB`, :data:`MAX_SEED`) and the available
memory (:func:`check_fits`), the focal plane (content at infinity moves at
most :data:`MAX_PARALLAX` image widths between neighbouring views), and each
reference against the rules that the refocus stage applies to a request
(:mod:`lfbench.core.rules`, the same functions and sentences as
:func:`lfbench.refocusing.request.make_request`): rho_A within the grid, the
refocus shift ``|o| |d_F|`` and the circle of confusion ``rho_A |d - d_F|``
(over the centre view's disparity, found by casting its pixel-centre rays)
at most ``max(H, W)`` px, and d_F before infinity.  A reference outside them
could never be compared with a method.  A reference with a
:class:`lfbench.core.lens.Lens` other than the paper's is held to the same
rules from the lens's viewpoint and over its tilted plane
``d_F(x, y) = d_F + g_x x + g_y y``, except rho_A: a physical thin lens has
any radius.  Errors are
:class:`~lfbench.render.errors.RenderArgumentError` naming the argument
(``references[2]``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from lfbench import Aperture
from lfbench.core import rules
from lfbench.core.geometry import GridGeometry, centre_index
from lfbench.core.lens import Lens, same_key
from lfbench.core.memory import available_bytes as _available_bytes
from lfbench.render.errors import RenderArgumentError
from lfbench.render.lens_sensor import tilted_focus, viewpoint_focus
from lfbench.render.scene import Scene, resolve_scene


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

# Stated caps of the render arguments, beyond any published light field (HCI 9x9, Stanford
# 17x17, Lytro 15x15, all <= 1024 px) and within what Mitsuba's float32 film coordinates
# and one run's time allow; memory is checked separately (check_fits).
MAX_VIEWS = 65
MAX_SIZE = 8192
MAX_SPP = 1 << 20
MAX_TARGET_DB = 150.0  # one float32 ulp of 1.0 is 6e-8, a two-seed PSNR of ~144 dB
MAX_SEED = 2**31 - 1
MAX_PARALLAX = 1000  # image widths that content at infinity may move between neighbouring views

# Memory estimate (see estimate_bytes): bytes per grid pixel kept (views RGB +
# depth + disparity, float32 = 20 B) counted twice for the copies made while
# building and saving the light field, and bytes per pixel of ONE view that
# Mitsuba holds at a time (film, pixel-centre rays and their intersections).
_BYTES_PER_GRID_PIXEL = 2 * (3 + 1 + 1) * 4
_BYTES_PER_VIEW_PIXEL = 256
_BYTES_PER_REFERENCE_PIXEL = 2 * 3 * 4  # a reference image (RGB float32), counted twice as the views


def check_int(name, v, lo, hi):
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


# ------------------------------------------------------------------ memory
def estimate_bytes(views: int, size: int, references: int = 0) -> int:
    """Rough peak memory of rendering a views x views grid of size x size views (and `references` images).

    Why: a huge grid would otherwise fail deep inside Mitsuba (or get the
    process killed) after minutes; this lets the caller refuse it up front.
    It errs on the safe side: a render's peak resident memory stays below it.
    """
    n = int(size) * int(size)
    return (int(views) * int(views) * n * _BYTES_PER_GRID_PIXEL + n * _BYTES_PER_VIEW_PIXEL
            + int(references) * n * _BYTES_PER_REFERENCE_PIXEL)


def available_bytes() -> int | None:
    """Memory available to a new allocation (:func:`lfbench.core.memory.available_bytes`); a name tests patch."""
    return _available_bytes()


def check_fits(views: int, size: int, references: int = 0) -> None:
    """RenderArgumentError naming ``views`` (and ``size``) when the grid would not fit in the available memory."""
    avail = available_bytes()
    need = estimate_bytes(views, size, references)
    if avail is not None and need > avail:
        gib = 2.0**30
        refs = f" and {references} references" if references else ""
        raise RenderArgumentError(
            "views",
            f" {views} and {{0}} {size} need about {need / gib:.3g} GiB of memory "
            f"({views}x{views} views of {size}x{size} px with depth and disparity{refs}), but only "
            f"{avail / gib:.3g} GiB is available; use fewer views or a smaller size",
            others=("size",),
        )


# -------------------------------------------------------------- the grid
def resolve_grid(scene, views=None, size=None, preset=None) -> tuple[int, int]:
    """(views, size) a render of `scene` uses: explicit, else `preset`'s, else the sidecar's, else 9 and 512.

    `scene` is a :class:`~lfbench.render.scene.Scene` or what
    :func:`~lfbench.render.scene.resolve_scene` takes; each value is checked
    against the caps.
    """
    scene: Scene = resolve_scene(scene)
    if preset is not None:
        if not isinstance(preset, str) or preset not in PRESETS:
            raise RenderArgumentError("preset", f" must be one of {sorted(PRESETS)}, got {preset!r}")
        views = PRESETS[preset].views if views is None else views
        size = PRESETS[preset].size if size is None else size
    views = check_int("views", views, 2, MAX_VIEWS)
    size = check_int("size", size, 1, MAX_SIZE)
    p = scene.params
    try:
        views = views if views is not None else check_int("views", p.views if p else 9, 2, MAX_VIEWS)
        size = size if size is not None else check_int("size", p.size if p else 512, 1, MAX_SIZE)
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
        raise RenderArgumentError("focus", f" must be a depth > 0, 'middle' or None (the scene's), got {focus!r}")
    focus = float(focus)
    if not (math.isfinite(focus) and focus > 0):
        raise RenderArgumentError("focus", f" must be a finite depth > 0 (scene units from the camera plane), got {focus!r}")
    return focus


def check_focal_plane(focus, zf: float, geometry: GridGeometry, size: int) -> None:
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


# ------------------------------------------------------------ references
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


def _reference_items(r) -> tuple | None:
    """``(d_F, rho_A)`` or ``(d_F, rho_A, lens)`` when `r` is a pair of real numbers or such a pair with a third
    item (checked by the caller), else None."""
    if isinstance(r, (str, bytes)):
        return None
    try:
        items = tuple(r)
    except TypeError:
        return None
    if len(items) == 3:
        pair = _reference_pair(items[:2])
        return None if pair is None else (*pair, items[2])
    return _reference_pair(items)


def reference_lens(ref) -> Lens:
    """The lens of a checked reference: the third item of a triple, the paper's :class:`Lens` for a pair."""
    return ref[2] if len(ref) == 3 else Lens()


def _same_reference(a, b, tol: float = 1e-6) -> bool:
    """Whether two references are one by :meth:`LightField.reference`'s tolerance: (d_F, rho_A) and lens key."""
    return (abs(a[0] - b[0]) <= tol * max(1.0, abs(b[0])) and abs(a[1] - b[1]) <= tol * max(1.0, b[1])
            and same_key(reference_lens(a).key(), reference_lens(b).key(), tol))


def _pair_text(ref) -> str:
    lens = reference_lens(ref)
    return f" (d_F={ref[0]:g}, rho_A={ref[1]:g}{'' if lens.is_default else ', ' + lens.label()})"


def _lens_problem(lens, views: int | None) -> str | None:
    """Why `lens` cannot be a reference's on a views x views grid (None when it can): not a Lens, an aperture
    its fields make none of, a viewpoint outside the grid's index range, a tilt that meets that camera."""
    if not isinstance(lens, Lens):
        return (f" must be a (d_F, rho_A) pair or a (d_F, rho_A, lens) triple whose lens is an lfbench Lens "
                f"(lfbench.core.lens.Lens), got a {type(lens).__name__} {lens!r} as its third item")
    try:
        lens.key()
        Aperture.of_lens(lens)
        viewpoint_focus(GridGeometry(1.0, 1.0, 1.0), (0.0, *lens.tilt), lens.offset)
    except ValueError as e:
        return f" lens: {e}"
    if views is not None:
        c = centre_index(views, views)
        for axis, o, ci in zip(("row", "column"), lens.offset, c):
            if not -ci <= o <= views - 1 - ci:
                return (f" lens offset ({lens.offset[0]:g}, {lens.offset[1]:g}) puts the viewpoint outside the "
                        f"{views}x{views} grid: its {axis} offset must lie in [{-ci}, {views - 1 - ci}]")
    return None


def check_references(references, *, views: int | None = None, size: int | None = None) -> list[tuple]:
    """Thin-lens references as ``(d_F, rho_A)`` float pairs or ``(d_F, rho_A, lens)`` triples, every one usable.

    Each item must be a pair of real numbers with finite d_F and finite
    rho_A > 0, or such a pair and a :class:`lfbench.core.lens.Lens` whose
    aperture fields make an :class:`~lfbench.ops.aperture.Aperture` and
    whose viewpoint lies within the grid's index range; a triple with the
    paper's lens (``lens.is_default``) is returned as its pair.  Each is
    given once (within :meth:`LightField.reference`'s tolerance, lens key
    included).  With `views` (and `size`) the refocus stage's rules for a
    request apply as well (:func:`lfbench.core.rules.reach_problem` and, with
    `size`, :func:`~lfbench.core.rules.shift_problem` over the offsets of the
    views from the lens's viewpoint and the largest ``|d_F(x, y)|`` of a
    tilted plane, :func:`~lfbench.core.rules.focus_plane`): rho_A at most the
    grid's reach, half a view step past the outermost views, for a pair only
    (a triple names its lens, and a physical thin lens has any radius: rho_A
    < 1 or past the grid, for the methods that fill it), and a refocus shift of
    the outermost view of at most `size` px.  :class:`RenderArgumentError`
    naming ``references[k]`` otherwise.
    """
    if isinstance(references, (str, bytes)) or not hasattr(references, "__iter__"):
        raise RenderArgumentError("references", f" must be a list of (d_F, rho_A) pairs or (d_F, rho_A, lens) "
                                                f"triples, got {references!r}")
    items = list(references)
    offsets = rules.centre_offsets(views, views) if views is not None else None
    out = []
    for k, r in enumerate(items):
        label = f"references[{k}]"
        ref = _reference_items(r)
        if ref is None:
            raise RenderArgumentError(label, f" must be a (d_F, rho_A) pair of numbers or a (d_F, rho_A, lens) "
                                             f"triple, got {r!r}")
        f, a = ref[0], ref[1]
        if not math.isfinite(f) or not (math.isfinite(a) and a > 0):
            raise RenderArgumentError(label, f" (d_F, rho_A) needs finite d_F and finite rho_A > 0, got {r!r}")
        with_lens = len(ref) == 3
        if with_lens:
            problem = _lens_problem(ref[2], views)
            if problem is not None:
                raise RenderArgumentError(label, problem)
            ref = (f, a) if ref[2].is_default else ref
        for j, o in enumerate(out):
            if _same_reference(ref, o):
                raise RenderArgumentError(label, f"{_pair_text(ref)} repeats {{0}}; give each reference once",
                                          others=(f"references[{j}]",))
        if offsets is not None:
            problem = _grid_problem(ref, offsets, views, size, reach=not with_lens)
            if problem is not None:
                raise RenderArgumentError(label, f"{_pair_text(ref)}: {problem}")
        out.append(ref)
    return out


def _grid_problem(ref, offsets: np.ndarray, views: int, size: int | None, *, reach: bool = True) -> str | None:
    """The refocus stage's rules for reference `ref` on the grid whose views are at `offsets` from its centre
    (`reach`: also rho_A within the grid's reach)."""
    f, a = ref[0], ref[1]
    lens = reference_lens(ref)
    if reach:
        problem = rules.reach_problem(a, offsets, f"the {views}x{views} grid around its centre view")
        if problem is not None:
            return problem
    if size is None:
        return None
    plane = rules.focus_plane(f, lens.tilt, (size, size))
    far = float(plane.flat[np.argmax(np.abs(plane))])  # the largest |d_F| over the image (a corner when tilted)
    problem = rules.shift_problem(far, offsets - np.asarray(lens.offset), (size, size))
    return problem if problem is None or not lens.tilted else f"tilt ({lens.tilt[0]:g}, {lens.tilt[1]:g}): {problem}"


def check_reference_blur(refs, geometry: GridGeometry, disparity: np.ndarray | None, size: int) -> None:
    """Refuse references whose focus lies at or beyond infinity (no Z(d_F) by Eq. 2) or whose circle of
    confusion ``rho_A |d - d_F(x, y)|`` (Eq. 6) over the centre view's disparity exceeds the `size` px image.

    `refs` holds ``(index, ref)`` of checked references (:func:`check_references`); `disparity` is the
    centre view's map (misses at the disparity at infinity), the least that a method needing disparity is
    checked against (:func:`lfbench.core.rules.coc_problem`, the request's rule and sentence).  A tilted
    plane (:func:`lfbench.core.rules.focus_plane` on the centre view's pixels) must stay before infinity
    over the film of the lens's camera (:func:`lfbench.render.lens_sensor.tilted_focus` of
    :func:`~lfbench.render.lens_sensor.viewpoint_focus`, the plane the sensor is given).
    """
    d_inf = geometry.disparity_at_infinity
    for k, ref in refs:
        label = f"references[{k}]"
        f, a = ref[0], ref[1]
        lens = reference_lens(ref)
        if f <= d_inf:
            raise RenderArgumentError(label, f"{_pair_text(ref)}: the focus lies at or beyond infinity "
                                             f"(disparity at infinity {d_inf:.4g} px/view on this grid)")
        if lens.tilted:
            film = tuple(o * d_inf for o in reversed(lens.offset))  # the camera's principal point: (o_j, o_i) d_inf
            try:
                tilted_focus(geometry, viewpoint_focus(geometry, (f, *lens.tilt), lens.offset), (size, size), film)
            except ValueError as e:
                raise RenderArgumentError(label, f"{_pair_text(ref)}: {e}") from None
        if disparity is None:
            continue
        if lens.tilted:  # |d - d_F(x, y)| pixel by pixel, as the request checks it
            rel = np.asarray(disparity, np.float64) - rules.focus_plane(f, lens.tilt, disparity.shape)
            problem = rules.coc_problem((float(rel.min()), float(rel.max())), 0.0, a, (size, size))
        else:
            problem = rules.coc_problem((float(np.min(disparity)), float(np.max(disparity))), f, a, (size, size))
        if problem is not None:
            raise RenderArgumentError(label, f"{_pair_text(ref)}: the centre view's {problem}")
