"""sibr_scatter - the classical scattering bokeh renderer users compare single-image bokeh against.

The "classical renderer" of BokehMe (Peng, Cao, Xian & Lin, "BokehMe: When Neural Rendering Meets
Classical Rendering", CVPR 2022; ``classical_renderer/scatter.py`` in its public repository), written
here from its description: every pixel p of the centre view is scattered over its circle of confusion
and the sums are normalised,

    r(p) = rho_A |D(p) - d_F|                                  (the CoC radius, px: Eq. 6 of Alain & Smolic)
    w(p, q) = (0.5 + 0.5 tanh(4 (r(p) - |q - p|))) / (r(p)^2 + 0.2)
    I(q) = sum_p w(p, q) I(p) / sum_p w(p, q)

- a soft disk (the tanh falls from 1 to 0 over about half a pixel at the rim) whose weight is the
inverse of its area, so that a small, sharp CoC is not washed out by a large one in front of or behind
it.  There is no depth ordering and no occlusion test: a defocused foreground spreads over the
in-focus background and the background's blur leaks over the foreground's edge, the classic artefacts
of single-image scattering (BokehMe's neural part is what repairs them; it is not reproduced).

Tilt-shift (``tilt=(g_x, g_y)``): r(p) = rho_A |D(p) - d_F(p)| with the tilted plane's
d_F(p) = d_0 + g_x x + g_y y at that pixel (:meth:`lfbench.refocusing.request.Request.focus_map`).

Only the centre view is used (a single-image method: ``needs="centre"``), so any aperture radius is a CoC
like any other (``wide_aperture``: past the grid, or rho_A < 1); run with ground-truth or
estimated disparity like ``sibr``.  Compiled (numba, threads over bands of output rows: each band
gathers the pixels whose window reaches it, so no two threads write one pixel); ``LFBENCH_JIT=0`` runs
the numpy reference, window offset by window offset (the tests hold the two together).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from lfbench import register_method
from lfbench.core.validate import number
from lfbench.ops import jit
from lfbench.ops.composite import all_in_focus_image

SHARPNESS = 4.0  # the tanh's slope at the rim, 1/px (BokehMe)
AREA_BIAS = 0.2  # added to r^2 in the weight's denominator, px^2 (BokehMe)


@dataclass(frozen=True)
class SIBRScatterParams:
    """Parameters of ``sibr_scatter``.

    Attributes
    ----------
    max_radius_px : float in [1, 256]
        Largest CoC radius scattered, px (default 64); larger radii are clipped to it (the cost of a
        pixel grows with the square of its radius).
    """

    max_radius_px: float = 64.0

    def __post_init__(self):
        number("max_radius_px", self.max_radius_px, 1.0, 256.0)


def coc_radii(D: np.ndarray, focus, aperture: float, max_radius: float) -> np.ndarray:
    """r(p) = rho_A |D(p) - d_F(p)| px, clipped to ``max_radius`` (float32); ``focus`` a number or a map of D's shape."""
    d_F = float(focus) if np.ndim(focus) == 0 else np.asarray(focus, np.float64)
    return np.minimum(float(aperture) * np.abs(np.asarray(D, np.float64) - d_F), max_radius).astype(np.float32)


def weight(r, dist):
    """BokehMe's soft-disk weight of a pixel of CoC radius ``r`` at distance ``dist`` (numpy or scalar)."""
    return (0.5 + 0.5 * np.tanh(SHARPNESS * (r - dist))) / (r * r + AREA_BIAS)


@jit.compiled
def _scatter_band(image, radii, reach, band, out):
    """Every pixel whose window (half-side ``reach[p]``) meets the rows ``band = (r0, r1)`` scattered into
    ``out`` (H, W, 4: colour sums and the weight), those rows only."""
    H, W = radii.shape
    r0, r1 = band
    top = 0
    for y in range(H):
        for x in range(W):
            top = max(top, reach[y, x])
    for y in range(max(0, r0 - top), min(H, r1 + top)):
        for x in range(W):
            r = radii[y, x]
            h = reach[y, x]
            norm = 1.0 / (r * r + AREA_BIAS)
            for qy in range(max(r0, y - h), min(r1, y + h + 1)):
                dy = qy - y
                for qx in range(max(0, x - h), min(W, x + h + 1)):
                    dx = qx - x
                    w = (0.5 + 0.5 * math.tanh(SHARPNESS * (r - math.sqrt(dy * dy + dx * dx)))) * norm
                    out[qy, qx, 0] += w * image[y, x, 0]
                    out[qy, qx, 1] += w * image[y, x, 1]
                    out[qy, qx, 2] += w * image[y, x, 2]
                    out[qy, qx, 3] += w


def _reach(radii: np.ndarray) -> np.ndarray:
    """Half-side of each pixel's window: where the weight's tanh has fallen below 1e-6 of its peak
    (``r + 1.75`` px: tanh(4 x 1.75) = 1 - 2e-6)."""
    return np.ceil(radii + 1.75).astype(np.int64)


def scatter(image: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """Sum of ``w(p, q) (I(p), 1)`` over p for every q: (H, W, 4) float64 (compiled, or the numpy reference)."""
    H, W = radii.shape
    reach = _reach(radii)
    if jit.enabled():
        out = np.zeros((H, W, 4), np.float64)
        parts = min(jit.threads(), max(1, H // 16))
        bounds = np.linspace(0, H, parts + 1).round().astype(np.int64)
        img = np.ascontiguousarray(image, np.float32)
        jit.map_threads(lambda k: _scatter_band(img, radii, reach, (int(bounds[k]), int(bounds[k + 1])), out),
                        list(range(parts)))
        return out
    return _scatter_numpy(image, radii, reach)


def _scatter_numpy(image: np.ndarray, radii: np.ndarray, reach: np.ndarray) -> np.ndarray:
    """The reference: one window offset (dy, dx) at a time, every pixel that reaches that far at once."""
    H, W = radii.shape
    top = int(reach.max(initial=0))
    src = np.concatenate([np.asarray(image, np.float64), np.ones((H, W, 1))], axis=2)
    out = np.zeros((H, W, 4), np.float64)
    r = radii.astype(np.float64)
    for dy in range(-top, top + 1):
        for dx in range(-top, top + 1):
            w = np.where(np.maximum(abs(dy), abs(dx)) <= reach, weight(r, math.hypot(dy, dx)), 0.0)
            ys, yd = slice(max(0, -dy), min(H, H - dy)), slice(max(0, dy), min(H, H + dy))
            xs, xd = slice(max(0, -dx), min(W, W - dx)), slice(max(0, dx), min(W, W + dx))
            out[yd, xd] += w[ys, xs, None] * src[ys, xs]
    return out


@register_method("sibr_scatter", params=SIBRScatterParams, needs="centre", features=("tilt", "wide_aperture"),
                 summary="classical scattering bokeh (BokehMe's classical renderer, CVPR 2022) on the centre view")
def sibr_scatter(lf, request, params):
    centre = all_in_focus_image(lf, request.centre)
    focus = request.focus_map(lf.image_shape) if request.tilted else request.focus  # d_F(p)
    radii = coc_radii(request.disparity, focus, request.aperture, params.max_radius_px)
    sums = scatter(centre, radii)
    return (sums[..., :3] / sums[..., 3:]).astype(np.float32)  # every pixel reaches itself: the weight is > 0
