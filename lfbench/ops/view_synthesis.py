"""Disparity-based view synthesis: the view at any grid position from the input views around it.

Reconstructing the dense light field before refocusing is the direct route
against angular aliasing that Alain & Smolic 2021 cite (Sec. 1, ref. [15]);
Sec. 3 names disparity warping for a refocus position that is no camera.

Sign convention (README "Conventions"): a point at pixel ``x`` of view ``q``
with disparity ``d`` (px per view step, d > 0 nearer) appears in the view at
position ``p`` at ``x - (p - q) d``.  Synthesis of the view at ``p``:

1. its own disparity ``d_p`` is the reference map forward-warped to ``p``
   with a z-buffer (:func:`lfbench.ops.forward_warp.warp_disparity`: the
   nearest surface wins, disocclusions take the farther neighbour, i.e. the
   background);
2. each source view ``q`` (the 1, 2 or 4 input views around ``p``,
   :func:`surrounding_views`) is sampled where it sees the surface of pixel
   ``x``: ``y = x + (p - q) d_p(x)`` (bilinear).  Sampling the source at the
   target's disparity rather than splatting its pixels keeps sub-pixel
   positions and leaves no rounding cracks;
3. ``q`` sees that surface where its own disparity at ``y`` matches,
   ``|D_q(y) - d_p(x)| <= tolerance``, and ``y`` lies in its frame; else an
   occluder (or the frame border) hides it from ``q``;
4. the sources that see it are blended with bilinear weights by distance;
   a pixel no source sees (a hole of every source) takes the source whose
   disparity at ``y`` is closest to ``d_p(x)``.

Steps 2-4 run as one compiled pass over the target's rows
(:mod:`lfbench.ops.splat`) when :func:`lfbench.ops.jit.enabled`; the numpy
form here (:func:`synthesise_view_reference`) is the reference, equal to it
to the last bit (tested).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from lfbench.ops import jit, splat


@dataclass(frozen=True)
class SourceView:
    """One input view that a synthesised view is sampled from.

    Attributes
    ----------
    image : ndarray (H, W, C)
        The view's pixels.
    disparity : ndarray (H, W)
        The view's own disparity map (px per view step), for the visibility test.
    offset : (float, float)
        ``p - q``: the synthesised position minus this view's, in view steps.
    weight : float
        Blending weight (> 0), by distance (:func:`surrounding_views`).
    """

    image: np.ndarray
    disparity: np.ndarray
    offset: tuple[float, float]
    weight: float


def surrounding_views(position, grid_shape: tuple[int, int]) -> list[tuple[tuple[int, int], float]]:
    """The input views around ``position`` (grid index units) with bilinear weights, those > 0 only.

    One view where ``position`` is a view, the 2 ends of its segment on a row
    or column of views, else the 4 corners of its cell; the weights sum to 1.
    """
    S, T = grid_shape
    pos = [float(v) for v in position]
    if not all(math.isfinite(v) for v in pos) or not (0 <= pos[0] <= S - 1 and 0 <= pos[1] <= T - 1):
        raise ValueError(f"position {tuple(position)} lies outside the {S}x{T} grid of views")
    axes = []
    for v, n in zip(pos, (S, T)):
        lo = min(int(math.floor(v)), n - 1)
        f = v - lo
        axes.append([(lo, 1.0 - f), (lo + 1, f)] if f > 0 else [(lo, 1.0)])
    return [((i, j), wi * wj) for i, wi in axes[0] for j, wj in axes[1] if wi * wj > 0]


@dataclass(frozen=True)
class BilinearTaps:
    """Where bilinear sampling at ``(y, x)`` reads an ``(H, W)`` frame, computed once for any number of images.

    Coordinates are clamped to the frame (edge pixels); ``index`` is the flat
    index of each top-left tap, ``step_y``/``step_x`` lead to the taps below
    and to the right (0 on an axis of one pixel), ``fy``/``fx`` the float32
    fractions.  Build with :func:`bilinear_taps`.
    """

    shape: tuple[int, ...]  # the shape of the result: that of y and x broadcast
    frame: tuple[int, int]
    index: np.ndarray
    step_y: int
    step_x: int
    fy: np.ndarray
    fx: np.ndarray

    def sample(self, img: np.ndarray) -> np.ndarray:
        """``J = I(y, x)`` for ``img`` of shape ``(H, W)`` or ``(H, W, C)``; float32, of the same layout."""
        img = np.asarray(img, dtype=np.float32)
        if img.ndim == 2:
            return self.sample_planes(img[None])[0]
        return np.ascontiguousarray(np.moveaxis(self.sample_planes(np.moveaxis(img, -1, 0)), 0, -1))

    def sample_planes(self, planes: np.ndarray) -> np.ndarray:
        """``J_c = I_c(y, x)`` for channel-first ``planes`` ``(C, H, W)``: ``(C, *shape)`` float32."""
        if planes.shape[1:] != self.frame:
            raise ValueError(f"the taps were built for a {self.frame} frame, got planes of shape {planes.shape}")
        out = np.empty((planes.shape[0], *self.shape), np.float32)
        i00, sy, sx = self.index, self.step_y, self.step_x
        for c, plane in enumerate(planes):
            f = np.ascontiguousarray(plane, dtype=np.float32).ravel()  # one channel at a time: 1-D takes gather fastest
            top = f.take(i00)
            top += (f.take(i00 + sx) - top) * self.fx
            bottom = f.take(i00 + sy)
            bottom += (f.take(i00 + sy + sx) - bottom) * self.fx
            out[c] = top + (bottom - top) * self.fy
        return out


def bilinear_taps(frame: tuple[int, int], y, x) -> BilinearTaps:
    """The :class:`BilinearTaps` of sampling an ``(H, W)`` frame at ``(y, x)`` (arrays that broadcast)."""
    H, W = frame
    y, x = np.broadcast_arrays(np.asarray(y, np.float32), np.asarray(x, np.float32))
    y = np.clip(y, 0, H - 1)
    x = np.clip(x, 0, W - 1)
    y0 = np.minimum(y.astype(np.intp), max(H - 2, 0))  # truncation is floor: y >= 0
    x0 = np.minimum(x.astype(np.intp), max(W - 2, 0))
    return BilinearTaps(y.shape, (H, W), y0 * W + x0, W if H > 1 else 0, 1 if W > 1 else 0,
                        y - y0.astype(np.float32), x - x0.astype(np.float32))


def bilinear_sample(img: np.ndarray, y, x) -> np.ndarray:
    """``J[k, l] = I(y[k, l], x[k, l])``, bilinear, coordinates clamped to the frame (edge pixels); float32.

    ``img`` is ``(H, W)`` or ``(H, W, C)``; ``y`` and ``x`` broadcast to one
    shape, which the result has (plus ``C``).
    """
    img = np.asarray(img)
    return bilinear_taps(img.shape[:2], y, x).sample(img)


def synthesise_view(target_disparity: np.ndarray, sources: list[SourceView], *, tolerance: float) -> np.ndarray:
    """The view whose disparity is ``target_disparity``, blended from ``sources`` (steps 2-4 above).

    ``tolerance`` (px per view step, > 0) is how far a source's own disparity
    may differ from the target's for the source to see the target's surface.
    Returns float32 ``(H, W, C)``.  Compiled (:func:`lfbench.ops.splat.blend_views`, RGB)
    when :func:`lfbench.ops.jit.enabled` and C = 3, else :func:`synthesise_view_reference`; the two are equal.
    """
    if not sources:
        raise ValueError("synthesise_view needs at least one source view")
    if not jit.enabled() or any(np.ndim(s.image) != 3 or np.shape(s.image)[2] != 3 for s in sources):
        return synthesise_view_reference(target_disparity, sources, tolerance=tolerance)
    return splat.blend_views(target_disparity, [s.image for s in sources], [s.disparity for s in sources],
                             ([s.offset for s in sources], [s.weight for s in sources], tolerance))


def synthesise_view_reference(target_disparity: np.ndarray, sources: list[SourceView], *,
                              tolerance: float) -> np.ndarray:
    """:func:`synthesise_view` in numpy: steps 2-4 above, a few full-frame passes per source (the reference)."""
    if not sources:
        raise ValueError("synthesise_view needs at least one source view")
    d = np.asarray(target_disparity, dtype=np.float32)
    H, W = d.shape
    gy = np.arange(H, dtype=np.float32)[:, None]
    gx = np.arange(W, dtype=np.float32)[None, :]
    colours, errors, weights = [], [], []
    for s in sources:
        # a point of disparity d at x in the view at p sits at y = x + (p - q) d in view q
        y = gy + np.float32(s.offset[0]) * d
        x = gx + np.float32(s.offset[1]) * d
        taps = bilinear_taps((H, W), y, x)
        colours.append(taps.sample_planes(np.moveaxis(np.asarray(s.image), -1, 0)))  # (C, H, W)
        err = np.abs(taps.sample_planes(np.asarray(s.disparity)[None])[0] - d)
        in_frame = (y >= 0) & (y <= H - 1) & (x >= 0) & (x <= W - 1)
        errors.append(err)
        weights.append(np.where(in_frame & (err <= tolerance), np.float32(s.weight), np.float32(0)))  # sees it
    colours, errors, weights = np.stack(colours), np.stack(errors), np.stack(weights)
    den = weights.sum(axis=0)
    seen = den > 0
    out = np.einsum("khw,kchw->chw", weights, colours) / np.where(seen, den, np.float32(1))  # blend by distance
    if not seen.all():  # holes of every source: the source whose disparity comes closest
        k, l = np.nonzero(~seen)
        out[:, k, l] = colours[errors[:, k, l].argmin(axis=0), :, k, l].T
    return np.ascontiguousarray(np.moveaxis(out, 0, -1))
