"""The fields of a light field and their checks: what the :class:`~lfbench.core.model.LightField` constructor refuses.

Each ``check_*`` returns the field as the model stores it (dtype, contiguity)
or raises :class:`FieldError` naming the field, so that the constructor
refuses a bad argument with a message that names it and
:func:`lfbench.core.lightfield.load` adds the file that held it.
:class:`Reference` is a thin-lens image of the centre view.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field

import numpy as np

from lfbench.core.validate import nonfinite_problem, position_text, value_text


def read_only_view(a: np.ndarray | None) -> np.ndarray | None:
    """A read-only view of `a` (the array itself stays writable for its owner)."""
    if a is None:
        return None
    v = a.view()
    v.flags.writeable = False
    return v


@dataclass(frozen=True)
class Reference:
    """A reference refocused image of the centre view (e.g. Mitsuba thin lens)."""

    focus: float  # d_F, px per view step of the owning light field
    aperture: float  # rho_A, in view steps of the owning light field
    image: np.ndarray  # (H, W, 3) float32
    meta: dict = field(default_factory=dict)


class FieldError(ValueError):
    """A bad value of one field of a light field.

    ``field`` is ``"views"``, ``"disparity"``, ``"depth"``, ``"view_coords"``,
    ``"geometry"`` or ``"references[n]"``: :func:`lfbench.core.lightfield.load` names the
    file that holds it; through the API the message alone names the argument.
    """

    def __init__(self, field: str, message: str):
        super().__init__(message)
        self.field = field


def _numeric(name: str, a) -> np.ndarray:
    a = np.asarray(a)
    if not np.issubdtype(a.dtype, np.number):
        raise FieldError(name, f"{name} must be numeric, got dtype {a.dtype}")
    return a


def check_views(views) -> np.ndarray:
    """``views`` as contiguous float32 ``(S, T, H, W, 3)``, finite."""
    views = np.asarray(views)
    if views.ndim != 5:
        raise FieldError("views", f"views must have shape (S, T, H, W, 3), got shape {views.shape} ({views.dtype})")
    if not np.issubdtype(views.dtype, np.floating):
        raise FieldError(
            "views",
            f"views must be floating-point linear RGB, got dtype {views.dtype}; "
            "convert 8-bit images with skimage.util.img_as_float and linearise sRGB first",
        )
    if views.shape[-1] != 3:
        raise FieldError("views", f"views must have 3 colour channels in the last axis, got shape {views.shape}")
    if min(views.shape[:4]) < 1:
        raise FieldError("views", f"views must not be empty, got shape {views.shape}")
    views = np.ascontiguousarray(views, dtype=np.float32)
    problem = nonfinite_problem("views", views)
    if problem:
        raise FieldError("views", problem)
    return views


def check_disparity(disparity, stack: tuple[int, int, int, int]) -> np.ndarray:
    """Disparity as float32, every view's ``(S, T, H, W)`` or the centre's ``(H, W)``, finite."""
    S, T, H, W = stack
    disparity = _numeric("disparity", disparity).astype(np.float32, copy=False)
    if disparity.shape not in ((S, T, H, W), (H, W)):
        raise FieldError(
            "disparity",
            f"disparity must have shape (S, T, H, W)={(S, T, H, W)} or (H, W)={(H, W)}, got {disparity.shape}",
        )
    problem = nonfinite_problem("disparity", disparity, single="the centre view's map")
    if problem:
        raise FieldError("disparity", problem)
    return disparity


def check_depth(depth, stack: tuple[int, int, int, int] | None) -> np.ndarray:
    """Depth as float32, > 0 with ``inf`` for misses; its shape is checked against `stack` when given."""
    depth = _numeric("depth", depth).astype(np.float32, copy=False)
    if stack is not None and depth.shape not in (stack, stack[2:]):
        raise FieldError("depth", f"depth must have shape {stack} or {stack[2:]}, got {depth.shape}")
    if depth.size and not depth.min() > 0:  # NaN propagates through the min
        index = tuple(int(i) for i in np.argwhere(~(depth > 0))[0])
        owner, pixel = position_text(index, depth.ndim, "the centre view's map")
        raise FieldError("depth", f"depth must be > 0 (inf for misses): {owner} has {value_text(depth[index])} "
                                  f"at {pixel}")
    return depth


def check_view_coords(view_coords, S: int, T: int) -> np.ndarray:
    """``(S, T, 2)`` float64 positions, finite and in grid order.

    Views may sit off the integer grid (jittered or irregular spacing, see
    :mod:`lfbench.core.model`), but each must stay in its row and column: the row
    coordinate increases down every column of views and the column
    coordinate along every row, as the ``[row, col]`` index says.
    """
    if view_coords is None:
        ii, jj = np.meshgrid(np.arange(S, dtype=np.float64), np.arange(T, dtype=np.float64), indexing="ij")
        return np.stack([ii, jj], axis=-1)
    view_coords = _numeric("view_coords", view_coords).astype(np.float64, copy=False)
    if view_coords.shape != (S, T, 2):
        raise FieldError("view_coords", f"view_coords must have shape {(S, T, 2)}, got {view_coords.shape}")
    if not np.isfinite(view_coords).all():
        raise FieldError("view_coords", "view_coords contain NaN or Inf values")
    rows_back = np.diff(view_coords[..., 0], axis=0) <= 0
    cols_back = np.diff(view_coords[..., 1], axis=1) <= 0
    for back, step, axis in ((rows_back, (1, 0), "row"), (cols_back, (0, 1), "column")):
        if back.any():
            i, j = (int(x) for x in np.argwhere(back)[0])
            i2, j2 = i + step[0], j + step[1]
            raise FieldError(
                "view_coords",
                f"view_coords leave the grid order: view {(i2, j2)} at {view_coords[i2, j2].tolist()} must have a "
                f"larger {axis} coordinate than view {(i, j)} at {view_coords[i, j].tolist()}",
            )
    return view_coords


def check_reference(n: int, ref, image_shape: tuple[int, int]) -> None:
    """A :class:`Reference` with finite focus/aperture and a finite float ``(H, W, 3)`` image."""
    field = f"references[{n}]"
    if not isinstance(ref, Reference):
        raise FieldError(field, f"{field} must be a Reference, got {type(ref).__name__}")
    for name in ("focus", "aperture"):
        v = getattr(ref, name)
        if isinstance(v, bool) or not isinstance(v, numbers.Real) or not math.isfinite(v):
            raise FieldError(field, f"reference {name} must be a finite number, got {v!r}")
    image = ref.image
    if not isinstance(image, np.ndarray) or image.shape != (*image_shape, 3):
        got = image.shape if isinstance(image, np.ndarray) else type(image).__name__
        raise FieldError(field, f"reference image must have shape {(*image_shape, 3)}, got {got}")
    if not np.issubdtype(image.dtype, np.floating):
        raise FieldError(field, f"reference image must be floating-point linear RGB, got dtype {image.dtype}")
    problem = nonfinite_problem(field, image, single="the reference image")
    if problem:
        raise FieldError(field, problem)
    if not isinstance(ref.meta, dict):
        raise FieldError(field, f"reference meta must be a dict, got {type(ref.meta).__name__}")
