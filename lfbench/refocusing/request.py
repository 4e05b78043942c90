"""One call to refocus a light field with any registered method.

``refocus(lf, method, focus=d_F, aperture=rho_A)`` validates the request once,
here, so that every method receives clean input: a bad argument raises a
clear error naming it, instead of a NaN image later.  Focus and aperture are
in units of *the given light field's* view spacing (a subsampled light field
has alpha_s-times larger disparities and an alpha_s-times smaller rho_A for
the same physical aperture).
"""

from __future__ import annotations

import contextvars
import time
import warnings
from dataclasses import dataclass

import numpy as np

from lfbench.core import rules
from lfbench.core.lightfield import LightField
from lfbench.core.validate import float_map_problem, is_real_number, nonfinite_problem, position_text, real_number
from lfbench.refocusing.registry import METHODS, MethodSpec, Needs


class MethodError(RuntimeError):
    """A method failed on a valid request (raised, crashed, or returned a wrong image); names the method."""


class FocusOutsideRangeWarning(UserWarning):
    """The requested focus lies outside the scene's disparity range (allowed)."""


@dataclass(frozen=True)
class Request:
    """What a method is asked to render.

    Attributes
    ----------
    focus : float
        Refocus disparity d_F (px per view step of the light field).
    aperture : float
        Aperture radius rho_A in view steps.
    centre : (float, float)
        Refocus position (i_r, j_r) in grid index units.
    offsets : ndarray (S, T, 2)
        ``(i - i_r, j - j_r)`` of every view: what Eq. 9 multiplies by d_F.
    disparity : ndarray or None
        ``(H, W)`` at the refocus position (needs="centre"), ``(S, T, H, W)``
        (needs="all"), or None (needs="none").
    tilt : (float, float)
        ``(g_x, g_y)``, px per view step per px: the focal plane is
        ``d_F(x, y) = focus + g_x x + g_y y`` (:meth:`focus_map`; pixel offsets
        from the image centre, y down, :func:`lfbench.core.rules.focus_plane`).
        ``(0, 0)`` (the paper's flat plane) unless the method declares the
        ``tilt`` feature.
    """

    focus: float
    aperture: float
    centre: tuple[float, float]
    offsets: np.ndarray
    disparity: np.ndarray | None
    tilt: tuple[float, float] = (0.0, 0.0)

    @property
    def tilted(self) -> bool:
        """Whether the focal plane is tilted (tilt-shift), so d_F varies across the image."""
        return self.tilt[0] != 0.0 or self.tilt[1] != 0.0

    def focus_map(self, image_shape: tuple[int, int]) -> np.ndarray:
        """d_F at every pixel of an ``(H, W)`` image, float32 (constant ``focus`` when not tilted)."""
        return rules.focus_plane(self.focus, self.tilt, image_shape)


#: Where a method's own disparity range (the disparities it searches or places layers at) may come from, as
#: the method says it with :func:`note_range_source`: its ``views`` (a calibration, a coarse search), its
#: ``params`` (an explicit range), or the ``request``'s disparity map.
RANGE_SOURCES = ("views", "params", "request")
_RANGE_NOTES: contextvars.ContextVar = contextvars.ContextVar("lfbench_range_notes", default=None)


def note_range_source(source: str) -> None:
    """Said by a method when it takes a disparity range: from its ``views``, its ``params`` or the ``request``'s
    disparity (:data:`RANGE_SOURCES`).  :func:`run_method` returns it as ``Result.range_source``; a method that
    says nothing reads no range but the request's map, if it has one."""
    if source not in RANGE_SOURCES:
        raise ValueError(f"range source must be one of {', '.join(RANGE_SOURCES)}, got {source!r}")
    notes = _RANGE_NOTES.get()
    if notes is not None and source not in notes:
        notes.append(source)


@dataclass(frozen=True)
class Result:
    image: np.ndarray
    seconds: float  # wall time of the method alone (prepare + render)
    prepare_seconds: float
    render_seconds: float
    #: where the method's own range came from: what it noted (:func:`note_range_source`, "+"-joined),
    #: else "request" when the request had a disparity map, else "none"
    range_source: str = "none"


def make_request(lf: LightField, spec: MethodSpec, *, focus: float, aperture: float,
                 centre: tuple[float, float] | None = None, disparity: np.ndarray | None = None,
                 tilt: tuple[float, float] | None = None) -> Request:
    """Validate arguments and resolve the disparity the method needs.

    Every argument is checked whether or not the method reads it: focus and aperture are finite real
    numbers (:func:`lfbench.core.validate.real_number`: no bool, str, complex or None), centre and tilt
    pairs of them, and a given disparity a finite real floating-point map of the views' size
    (:func:`lfbench.core.validate.float_map_problem`).  Every problem is a ValueError naming the argument.
    A tilted plane, or an aperture wider than the views reach, is refused for a method that does not
    declare the feature (:data:`lfbench.refocusing.registry.FEATURES`), naming the methods that do.
    """
    if not isinstance(lf, LightField):
        raise TypeError(f"lf must be a LightField, got {type(lf).__name__}")
    focus = real_number("focus", focus)
    aperture = real_number("aperture", aperture)
    if aperture <= 0:
        raise ValueError(f"aperture (rho_A) must be > 0 view steps, got {aperture}")
    tilt = (0.0, 0.0) if tilt is None else _real_pair("tilt", tilt, "(g_x, g_y)")
    if tilt != (0.0, 0.0) and "tilt" not in spec.features:
        raise ValueError(f"method {spec.name!r} cannot refocus on a tilted focal plane (tilt={tilt}); "
                         f"{_who_can('tilt')}")
    S, T = lf.grid_shape
    H, W = lf.image_shape
    if centre is None:
        c = tuple(float(x) for x in lf.view_coords[lf.centre_index])
    else:
        c = _real_pair("centre", centre, "(i_r, j_r)")
        lo, hi = lf.view_coords.reshape(-1, 2).min(0), lf.view_coords.reshape(-1, 2).max(0)
        if not (lo[0] <= c[0] <= hi[0] and lo[1] <= c[1] <= hi[1]):
            raise ValueError(f"centre {c} lies outside the grid of views ({lo.tolist()} to {hi.tolist()})")
    offsets = lf.view_offsets(c)
    reach = rules.reach_problem(aperture, offsets, f"the {S}x{T} grid around centre {c}")
    if reach and "wide_aperture" not in spec.features:
        raise ValueError(f"aperture: {reach} (method {spec.name!r} cannot fill a wider one; {_who_can('wide_aperture')})")
    problem = rules.empty_aperture_problem(aperture, offsets)
    if problem:
        raise ValueError(f"aperture: {problem}")
    plane = rules.focus_plane(focus, tilt, (H, W))
    far = float(plane.flat[np.argmax(np.abs(plane))])  # the largest |d_F| over the image (a corner when tilted)
    problem = rules.shift_problem(far, offsets, (H, W))
    if problem:
        raise ValueError(problem if tilt == (0.0, 0.0) else f"tilt={tilt}: {problem}")
    problem = nonfinite_problem("views", lf.views)  # a light field's views may have been written since it was made
    if problem:
        raise ValueError(problem)
    disparity = _given_disparity(lf, disparity)
    d = _resolve_disparity(lf, spec, disparity, c)
    if d is not None:
        rel = d - (plane if d.ndim == 2 else plane[None, None])  # d - d_F(x, y): what the CoC grows with
        problem = rules.coc_problem((float(np.min(rel)), float(np.max(rel))), 0.0, aperture, (H, W))
        if problem:
            where = _farthest(d, focus) if tilt == (0.0, 0.0) else f"tilt={tilt}"
            raise ValueError(f"{problem} (d - d_F relative to the focal plane); {where}")
    d_range = _scene_range(lf, disparity)
    if d_range is not None:
        dmin, dmax = d_range
        if not (dmin - 1e-6 <= focus <= dmax + 1e-6):
            warnings.warn(
                f"focus d_F={focus:g} lies outside the disparity range [{dmin:g}, {dmax:g}] of the scene",
                FocusOutsideRangeWarning,
                stacklevel=3,
            )
    return Request(focus=focus, aperture=aperture, centre=c, offsets=_read_only(offsets), disparity=_read_only(d),
                   tilt=tilt)


def _who_can(feature: str) -> str:
    """``"methods that can: a, b"`` for a refusal (:meth:`Registry.with_feature`)."""
    able = METHODS.with_feature(feature)
    return f"methods that can: {', '.join(able)}" if able else "no registered method can"


def _read_only(a):
    if a is None:
        return None
    a = np.array(a, copy=True)  # the method's own copy of what the caller passed, and it cannot write to it
    a.flags.writeable = False
    return a


def _scene_range(lf: LightField, disparity) -> tuple[float, float] | None:
    """(d_min, d_max) of the given disparity, else of the light field's (misses left out), else None."""
    if disparity is not None:
        return float(np.min(disparity)), float(np.max(disparity))
    if lf.centre_disparity is not None:
        return lf.disparity_range()
    return None


def _farthest(d: np.ndarray, focus: float) -> str:
    """Where the disparity map `d` lies farthest from the focus: ``"d=50 px/view at pixel (3, 40) of view (1, 1)"``."""
    index = np.unravel_index(int(np.argmax(np.abs(d - np.float32(focus)))), d.shape)
    owner, pixel = position_text(index, d.ndim, "the refocus view's map")
    return f"the farthest is d={float(d[index]):g} px/view at {pixel} of {owner}"


def _real_pair(name: str, value, what: str) -> tuple[float, float]:
    """``value`` as a pair of floats (``what`` names them): finite real numbers, else a ValueError naming `name`."""
    try:
        pair_ok = len(value) == 2
    except TypeError:
        pair_ok = False
    if not pair_ok or isinstance(value, (str, bytes)):
        raise ValueError(f"{name} must be a pair {what} of numbers, got {value!r}")
    for x in value:
        if not is_real_number(x):
            raise ValueError(f"{name} must be a pair {what} of real numbers, got {value!r} "
                             f"(holding {x!r}, a {type(x).__name__})")
    c = (float(value[0]) + 0.0, float(value[1]) + 0.0)  # + 0.0: -0.0 is 0.0
    if not all(np.isfinite(c)):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return c


def _given_disparity(lf: LightField, disparity) -> np.ndarray | None:
    """The disparity= argument as float32, checked whatever the method needs: None, or a finite real floating
    (H, W) or (S, T, H, W) map; anything else is a ValueError naming it."""
    if disparity is None:
        return None
    S, T = lf.grid_shape
    H, W = lf.image_shape
    problem = float_map_problem("disparity", disparity, [(H, W), (S, T, H, W)], single="the refocus view's map")
    if problem:
        if isinstance(disparity, str):
            problem += " (disparity sources such as 'gt' are chosen by the runner/CLI, not here)"
        raise ValueError(problem)
    with np.errstate(over="ignore"):
        d = np.asarray(disparity, dtype=np.float32)
    if d.dtype != np.asarray(disparity).dtype:  # float64 values beyond float32's range become Inf
        problem = nonfinite_problem("disparity (as float32)", d, single="the refocus view's map")
        if problem:
            raise ValueError(problem)
    return d


def _resolve_disparity(lf: LightField, spec: MethodSpec, disparity, centre) -> np.ndarray | None:
    if spec.needs is Needs.NONE:
        return None
    if disparity is None:
        if lf.centre_disparity is None and spec.needs is Needs.OPTIONAL:
            return None
        if lf.centre_disparity is None:
            raise ValueError(
                f"method {spec.name!r} needs disparity ({spec.needs.value}), but the light field has none "
                "and no disparity= was given"
            )
        d = lf.disparity if lf.disparity is not None else lf.centre_disparity
        problem = nonfinite_problem("the light field's disparity", d, single="the centre view's map")
        if problem:  # written since the light field was made
            raise ValueError(problem)
    else:  # checked by _given_disparity
        d = disparity
    if spec.needs is Needs.ALL:
        if d.ndim != 4:
            raise ValueError(f"method {spec.name!r} needs every view's disparity (S, T, H, W), got shape {d.shape}")
        return d
    # Needs.CENTRE and OPTIONAL: the map of the refocus view.
    if d.ndim == 4:
        i, j = centre
        hit = lf.view_index((i, j))
        if hit is None:
            raise ValueError(
                f"method {spec.name!r} needs the disparity at the refocus position {centre}, which is no view; "
                "pass disparity= as an (H, W) map"
            )
        d = d[hit]
    return d


def run_method(spec: MethodSpec, lf: LightField, request: Request, params) -> Result:
    """Run an already-validated request, timing the method alone.

    The method's own ValueError (a request it cannot serve) and
    NotImplementedError (a case it does not cover) pass through; any other
    failure, ``sys.exit`` included, becomes a :class:`MethodError` naming the
    method and, for a prepare/render class, the phase that failed
    (``prepare``, which includes creating the instance, or ``render``).
    """
    lf = lf.read_only()  # a method cannot corrupt the inputs of the methods run after it
    notes: list = []
    token = _RANGE_NOTES.set(notes)
    phase = ""
    try:
        if spec.two_phase:
            phase = " in prepare"
            impl = spec.impl()
            t0 = time.perf_counter()
            state = impl.prepare(lf, request, params)
            t1 = time.perf_counter()
            phase = " in render"
            image = impl.render(state, request, params)
            t2 = time.perf_counter()
        else:
            t0 = time.perf_counter()
            image = spec.impl(lf, request, params)
            t1 = t2 = time.perf_counter()
    except (KeyboardInterrupt, ValueError, NotImplementedError):
        raise
    except BaseException as e:
        raise MethodError(f"method {spec.name!r} ({spec.source}) failed{phase}: {type(e).__name__}: {e}") from e
    finally:
        _RANGE_NOTES.reset(token)
    image = _check_output(spec, lf, image)
    source = "+".join(notes) if notes else ("request" if request.disparity is not None else "none")
    return Result(image=image, seconds=t2 - t0, prepare_seconds=t1 - t0, render_seconds=t2 - t1, range_source=source)


def _check_output(spec: MethodSpec, lf: LightField, image) -> np.ndarray:
    """The method's image as float32 (H, W, 3); a :class:`MethodError` naming the method when it is not an array,
    complex (casting would drop the imaginary part), of another shape, or not finite."""
    try:
        raw = np.asarray(image)
        if np.iscomplexobj(raw):
            raise MethodError(f"method {spec.name!r} returned complex values (dtype {raw.dtype}); an image is real")
        image = raw.astype(np.float32, copy=False)
    except (TypeError, ValueError) as e:
        raise MethodError(f"method {spec.name!r} returned {type(image).__name__}, not an image array: {e}") from None
    want = (*lf.image_shape, 3)
    if image.shape != want:
        raise MethodError(f"method {spec.name!r} returned shape {image.shape}, expected {want}")
    if not np.isfinite(image).all():
        raise MethodError(f"method {spec.name!r} returned NaN or Inf values")
    return image


def refocus_timed(lf: LightField, method: str, *, focus: float, aperture: float,
                  centre: tuple[float, float] | None = None, disparity: np.ndarray | None = None,
                  tilt: tuple[float, float] | None = None, **params) -> Result:
    """Like :func:`refocus` but returns the image with the method's wall time."""
    spec = METHODS.get(method)
    p = spec.make_params(**params)
    request = make_request(lf, spec, focus=focus, aperture=aperture, centre=centre, disparity=disparity, tilt=tilt)
    return run_method(spec, lf, request, p)


def refocus(lf: LightField, method: str, *, focus: float, aperture: float,
            centre: tuple[float, float] | None = None, disparity: np.ndarray | None = None,
            tilt: tuple[float, float] | None = None, **params) -> np.ndarray:
    """Refocus `lf` with the registered `method`; returns float32 (H, W, 3).

    Parameters
    ----------
    focus : float
        d_F, px per view step of `lf`.
    aperture : float
        rho_A, aperture radius in view steps of `lf`.
    centre : (i_r, j_r), optional
        Refocus position in grid index units; default the centre view.
    disparity : ndarray, optional
        Overrides the light field's own disparity for methods that need one.
    tilt : (g_x, g_y), optional
        A tilted focal plane ``d_F(x, y) = focus + g_x x + g_y y`` (px per view step per px; x right and
        y down from the image centre, in px): tilt-shift refocusing, for the methods that declare it
        (``lfbench methods``).
    **params
        The method's parameters (see ``lfbench methods``).
    """
    return refocus_timed(lf, method, focus=focus, aperture=aperture, centre=centre, disparity=disparity, tilt=tilt,
                         **params).image
