"""The protocol's arithmetic, each rule written once.

Every module that needs one of these numbers calls the function here: the
evaluated case (:class:`lfbench.evaluate.protocol.Case`), :func:`lfbench.refocus`
(which has no case), the renderer's reference checks and the methods.

* rho_A of a grid: ``(N - 1) / 2`` view steps for the smaller side N, the
  aperture of the whole camera array (the paper's protocol);
* Eq. 8: a point is in focus when ``|d - d_F| <= 1 / (2 rho_A)``, a circle of
  confusion of at most half a pixel;
* the sub-grid of ``alpha_s``: views ``c + k alpha_s`` counted from the
  centre view c; one view step of it spans alpha_s steps of the full grid, so
  disparities are multiplied by alpha_s and apertures divided by it;
* the bounds of a refocus request (Eq. 6, 9): the aperture may reach half a
  view step past the outermost views, the refocus shift and the circle of
  confusion may not exceed the image.  Each ``*_problem`` function returns
  the sentence that explains a violation (None when the values are fine), so
  that the request (``ValueError``) and the renderer (an error naming its
  argument) refuse with the same words.
"""

from __future__ import annotations

import numpy as np

from lfbench.core.geometry import centre_index

#: Slack on the aperture bounds: a rho_A computed in floating point from the same grid still fits it.
EPS = 1e-9


def grid_aperture(rows: int, cols: int | None = None) -> float:
    """rho_A = (N - 1) / 2 view steps, N the smaller side of the grid: the whole camera array's aperture."""
    n = rows if cols is None else min(rows, cols)
    return (int(n) - 1) / 2


def in_focus_threshold(aperture: float) -> float:
    """Eq. 8's threshold ``1 / (2 rho_A)``: ``|d - d_F|`` up to it blurs by at most half a pixel."""
    return 1.0 / (2.0 * float(aperture))


def alpha_s_problem(alpha_s) -> str | None:
    """Why `alpha_s` is no subsampling factor (a whole number >= 1), None when it is one."""
    if isinstance(alpha_s, bool) or not isinstance(alpha_s, (int, np.integer)) or alpha_s < 1:
        return f"must be an integer >= 1, got {alpha_s!r}"
    return None


def subgrid_indices(n: int, alpha_s: int) -> np.ndarray:
    """Indices kept on an axis of `n` views by subsampling with `alpha_s`: ``c + k alpha_s`` from the centre c.

    9 views: alpha_s 2 -> 0, 2, 4, 6, 8; alpha_s 3 -> 1, 4, 7; alpha_s 4 -> 0, 4, 8.
    """
    c = centre_index(n, n)[0]
    return np.arange(c % alpha_s, n, alpha_s)


def subgrid_views(n: int, alpha_s: int) -> int:
    """How many of `n` views an axis keeps with `alpha_s` (:func:`subgrid_indices`)."""
    return len(subgrid_indices(n, alpha_s))


def on_subgrid(focus: float, aperture: float, alpha_s: int) -> tuple[float, float]:
    """d_F and rho_A of the full grid in the view steps of its alpha_s sub-grid: ``(alpha_s d_F, rho_A / alpha_s)``."""
    return focus * alpha_s, aperture / alpha_s


def largest_subsampling(rows: int, cols: int) -> int:
    """The largest alpha_s that keeps at least 2 views on both axes (1 when none does)."""
    n = min(rows, cols)
    return max(a for a in range(1, max(n, 1) + 1) if a == 1 or subgrid_views(n, a) >= 2)


def centre_offsets(rows: int, cols: int) -> np.ndarray:
    """``(i - i_c, j - j_c)`` of every view of a rows x cols grid from its centre view, shape (rows, cols, 2)."""
    ci, cj = centre_index(rows, cols)
    i, j = np.meshgrid(np.arange(rows) - ci, np.arange(cols) - cj, indexing="ij")
    return np.stack([i, j], -1).astype(np.float64)


def aperture_reach(offsets: np.ndarray) -> float:
    """The largest rho_A that views cover around a position: to the nearest grid edge, plus half a view step."""
    o = np.asarray(offsets, dtype=np.float64).reshape(-1, 2)
    return float(np.minimum(-o.min(0), o.max(0)).min()) + 0.5


def reach_problem(aperture: float, offsets: np.ndarray, where: str) -> str | None:
    """Why an aperture of `aperture` view steps is too wide for views at `offsets` (``where`` names the grid)."""
    reach = aperture_reach(offsets)
    if aperture > reach + EPS:
        return f"rho_A={aperture:g} view steps is larger than {where}: at most {reach:g} is covered by views"
    return None


def empty_aperture_problem(aperture: float, offsets: np.ndarray) -> str | None:
    """Why no view lies inside an aperture of radius `aperture` (an off-grid position between views)."""
    nearest = float(np.sqrt((np.asarray(offsets, dtype=np.float64) ** 2).sum(-1)).min())
    if nearest > aperture + EPS:
        return f"no view lies inside the aperture (rho_A={aperture:g}): the nearest is {nearest:.3g} view steps away"
    return None


def shift_problem(focus: float, offsets: np.ndarray, image_shape: tuple[int, int]) -> str | None:
    """Why a refocus shift ``|o| |d_F|`` (Eq. 9) of the outermost view is too large: it leaves the image.

    Checked before any work, so that an absurd focus (1e20) is one error, not an allocation of
    terabytes or an integer overflow inside a method.
    """
    reach = float(np.abs(np.asarray(offsets, dtype=np.float64)).max(initial=0.0))
    limit = float(max(image_shape))
    if reach * abs(focus) > limit:
        return (f"focus d_F={focus:g} px/view shifts the outermost view (|i - i_r| = {reach:g}) by "
                f"{reach * abs(focus):.3g} px, more than the {image_shape[0]}x{image_shape[1]} image: "
                f"|d_F| must be at most {limit / max(reach, 1e-12):.4g}")
    return None


def focus_plane(focus: float, tilt: tuple[float, float], image_shape: tuple[int, int]) -> np.ndarray:
    """d_F(x, y) = d_0 + g_x x + g_y y on every pixel of an ``(H, W)`` image, float32.

    ``tilt = (g_x, g_y)`` in px per view step per px; ``x`` is the column offset (right) and ``y`` the row
    offset (*down*) of a pixel centre from the image centre: pixel ``(k, l)`` is at ``x = l + 1/2 - W/2``,
    ``y = k + 1/2 - H/2`` (the convention of :mod:`lfbench.render.lens_sensor`'s tilted reference).  A flat
    plane (``tilt = (0, 0)``) is the constant ``d_0``.
    """
    H, W = (int(n) for n in image_shape)
    gx, gy = (float(g) for g in tilt)
    if gx == 0.0 and gy == 0.0:
        return np.full((H, W), np.float32(focus), np.float32)
    y = np.arange(H, dtype=np.float64) + 0.5 - H / 2
    x = np.arange(W, dtype=np.float64) + 0.5 - W / 2
    return (float(focus) + gx * x[None, :] + gy * y[:, None]).astype(np.float32)


def coc_problem(d_range: tuple[float, float], focus: float, aperture: float,
                image_shape: tuple[int, int]) -> str | None:
    """Why a circle of confusion ``rho_A |d - d_F|`` (Eq. 6) over `d_range` is too large: wider than the image."""
    lo, hi = float(d_range[0]), float(d_range[1])
    worst = aperture * max(abs(lo - focus), abs(hi - focus))
    limit = float(max(image_shape))
    if worst > limit:
        return (f"disparity [{lo:.4g}, {hi:.4g}] px/view with focus d_F={focus:g} and aperture rho_A={aperture:g} "
                f"gives a circle of confusion of {worst:.3g} px, more than the {image_shape[0]}x{image_shape[1]} "
                f"image: |d - d_F| must stay within {limit / aperture:.4g} px/view")
    return None
