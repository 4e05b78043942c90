"""A tilted focal plane for a method built on one flat plane: the plane stack.

A tilted request focuses on ``d_F(x, y) = d_0 + g_x x + g_y y``
(:func:`lfbench.core.rules.focus_plane`).  A method whose machinery assumes one
global d_F (whole-pixel shifts and one kernel per disparity bin, as the
spatio-angular filter's Eq. 9-11) refocuses it as a stack of flat planes:

* planes ``d_k = d_lo + k s``, ``k = 0 .. K-1``, covering ``[d_lo, d_hi]`` = [min, max]
  of d_F(x, y), ``K = ceil((d_hi - d_lo) / t) + 1`` so that the spacing
  ``s = (d_hi - d_lo) / (K - 1)`` is at most Eq. 8's in-focus band
  ``t = 1 / (2 rho_A)`` (:func:`lfbench.core.rules.in_focus_threshold`);
* each pixel's result is the linear blend of the two planes that bracket its
  d_F(p): with ``u = (d_F(p) - d_lo) / s`` and ``k = min(floor(u), K - 2)``,
  ``I(p) = (1 - (u - k)) I_k(p) + (u - k) I_{k+1}(p)`` (weights ``1 - |d_F(p) - d_k| / s``);
* plane k's image is computed only over the boxes where its weight is non-zero
  (:meth:`PlaneStack.boxes`: a strip across the image when the tilt is along one
  axis, a staircase of blocks otherwise), each grown by the margin the flat
  refocus can read from (:func:`stack_margin`), so the cost is the plane count
  times a strip, not the whole image.

Error bound.  A point on the tilted plane (d(p) = d_F(p)) is refocused only by
the two planes bracketing d_F(p), each within ``s <= t`` of it: its CoC there is
``rho_A |d(p) - d_k| <= rho_A t = 1/2`` px (Eq. 6), Eq. 8's in-focus criterion,
so in-focus points stay in focus (a layered method's alpha_F keeps them sharp).
A point off the plane gets the blend of two blurs whose CoC radii
``rho_A |d - d_k|`` differ by at most ``rho_A s <= 1/2`` px and bracket (or are
within ``rho_A s`` of) its true CoC radius ``rho_A |d - d_F(p)|``: the CoC is right to
half a pixel.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from lfbench.core.lightfield import LightField
from lfbench.core.rules import in_focus_threshold

#: Fewest rows (or columns) per block of a plane's boxes when the tilt has a component on both axes; a block
#: is also at least :data:`BLOCK_MARGINS` margins long, so that the margins do not outweigh the boxes.
BLOCK_PX = 32
BLOCK_MARGINS = 3
#: Pixels a flat refocus reads beyond the bounds of :func:`stack_margin`'s geometry: the bilinear read folded
#: into a kernel (1), the rounding of the whole-pixel shift (1) and of each copy's cell position (1).
SUPPORT_PX = 3


def focal_planes(focus_map: np.ndarray, aperture: float) -> np.ndarray:
    """(K,) float64 ``d_k``, ascending: the flat planes covering [min, max] of ``focus_map`` spaced by at most
    ``1 / (2 rho_A)`` (Eq. 8); one plane for a constant map."""
    d = np.asarray(focus_map, np.float64)
    if d.ndim != 2 or d.size == 0 or not np.isfinite(d).all():
        raise ValueError(f"focus_map must be a finite (H, W) map, got shape {np.shape(focus_map)}")
    if not (math.isfinite(float(aperture)) and float(aperture) > 0):
        raise ValueError(f"aperture (rho_A) must be a finite number > 0, got {aperture!r}")
    lo, hi = float(d.min()), float(d.max())
    if hi == lo:
        return np.array([lo])
    K = int(math.ceil((hi - lo) / in_focus_threshold(aperture) - 1e-9)) + 1
    return np.linspace(lo, hi, max(K, 2))


@dataclass(frozen=True)
class PlaneStack:
    """The planes of a focus map and each pixel's pair of them (module docstring)."""

    planes: np.ndarray  # (K,) d_k, ascending
    lower: np.ndarray  # (H, W) int64: k of the plane at or below d_F(p) (at most K - 2)
    upper_weight: np.ndarray  # (H, W) float64: u - k, the weight of plane k + 1
    axis: int  # 1 when d_F varies most along x (columns): the boxes are column strips; 0 along y

    @classmethod
    def of(cls, focus_map: np.ndarray, aperture: float) -> "PlaneStack":
        """The stack of ``focus_map`` (H, W) for an aperture ``rho_A`` (:func:`focal_planes`)."""
        planes = focal_planes(focus_map, aperture)
        d = np.asarray(focus_map, np.float64)
        H, W = d.shape
        gx = abs(float(d[0, -1] - d[0, 0])) / max(W - 1, 1)
        gy = abs(float(d[-1, 0] - d[0, 0])) / max(H - 1, 1)
        if len(planes) == 1:
            return cls(planes, np.zeros(d.shape, np.int64), np.zeros(d.shape), 1)
        s = (planes[-1] - planes[0]) / (len(planes) - 1)
        u = (d - planes[0]) / s
        k = np.clip(np.floor(u), 0, len(planes) - 2).astype(np.int64)
        return cls(planes, k, np.clip(u - k, 0.0, 1.0), 1 if gx >= gy else 0)

    def weight(self, k: int) -> np.ndarray:
        """(H, W) float64: plane k's weight at every pixel (0 where it does not bracket d_F(p)); the weights of
        all planes sum to 1."""
        w = np.zeros(self.lower.shape)
        below = self.lower == k
        w[below] = 1.0 - self.upper_weight[below]
        above = self.lower == k - 1
        w[above] = self.upper_weight[above]
        return w

    def boxes(self, k: int, block: int = BLOCK_PX) -> list[tuple[int, int, int, int]]:
        """``(r0, r1, c0, c1)`` boxes (exclusive ends), disjoint, that hold every pixel of non-zero weight of plane k.

        The support of a plane is a band across the image (d_F is linear); along the axis d_F varies most it
        is an interval on each line.  Lines are taken ``block`` at a time, each block's interval is the
        union of its lines', and neighbouring blocks with equal intervals are merged: a tilt along one axis
        gives one strip across the image.
        """
        support = self.weight(k) > 0
        if self.axis == 0:
            return [(c0, c1, r0, r1) for r0, r1, c0, c1 in _boxes_along_columns(support.T, block)]
        return _boxes_along_columns(support, block)


def _boxes_along_columns(support: np.ndarray, block: int) -> list[tuple[int, int, int, int]]:
    """:meth:`PlaneStack.boxes` for a support whose lines are its rows and whose intervals are columns."""
    H = support.shape[0]
    boxes: list[list[int]] = []
    for r0 in range(0, H, block):
        r1 = min(r0 + block, H)
        cols = np.flatnonzero(support[r0:r1].any(axis=0))
        if len(cols) == 0:
            continue
        c0, c1 = int(cols[0]), int(cols[-1]) + 1
        if boxes and boxes[-1][1] == r0 and boxes[-1][2:] == [c0, c1]:
            boxes[-1][1] = r1
        else:
            boxes.append([r0, r1, c0, c1])
    return [tuple(b) for b in boxes]


def stack_margin(o_max: float, focus: float, delta_max: float, aperture: float, support: float = SUPPORT_PX) -> int:
    """Pixels beyond a box that a flat refocus at ``d_k = focus`` reads for the box, when ``|o| <= o_max`` per axis
    for every view it uses and ``|d - d_k| <= delta_max`` for every pixel that can reach the box:

    ``m = ceil(o_max |d_k| + (rho_A + 2 o_max) delta_max + support)``

    - Eq. 9's shift reads view o at ``p - o d_k``; a point k0 of the centre view lies within its CoC
      ``rho_A |d - d_k|`` (Eq. 6) of every pixel it blurs (the kernels of the views tile the CoC), its
      copy in view o at ``k0 - o (d - d_k)``, and a view's own disparity (its alpha_d, forward-warped
      from the centre's) at a pixel comes from centre pixels within ``o_max delta_max`` of it; ``support``
      is what the kernels' rasterisation and reads add (:data:`SUPPORT_PX`).
    """
    return int(math.ceil(o_max * abs(focus) + (aperture + 2.0 * o_max) * delta_max + support))


def _grown(box, margin: int, shape: tuple[int, int], align: int) -> tuple[int, int, int, int]:
    """``box`` grown by ``margin`` px, its start rounded down to a multiple of ``align``, clipped to ``shape``."""
    r0, r1, c0, c1 = box
    H, W = shape
    r0, c0 = max(r0 - margin, 0), max(c0 - margin, 0)
    return (r0 - r0 % align, min(r1 + margin, H), c0 - c0 % align, min(c1 + margin, W))


def plane_crops(stack: PlaneStack, k: int, D: np.ndarray | None, reach, *, align: int = 1, block: int | None = None):
    """Plane k's boxes and the crops that refocus them: ``[(box, crop)]``.

    ``reach(d_k, delta_max)`` is the margin (:func:`stack_margin`); ``delta_max`` is max |D - d_k| over the
    crop the image-wide bound gives (every pixel that can reach the box lies in it), so a box far from
    the scene's extreme disparities gets the smaller margin its neighbourhood needs.  With no ``D``
    (a method given no disparity) ``delta_max`` is 0.  ``block``: lines per block of :meth:`PlaneStack.boxes`,
    by default :data:`BLOCK_PX` or :data:`BLOCK_MARGINS` image-wide margins, the longer.
    """
    d_k = float(stack.planes[k])
    shape = stack.lower.shape
    widest = reach(d_k, 0.0 if D is None else float(np.abs(D - d_k).max()))
    out = []
    for box in stack.boxes(k, max(BLOCK_PX, BLOCK_MARGINS * widest) if block is None else block):
        if D is None:
            out.append((box, _grown(box, reach(d_k, 0.0), shape, align)))
            continue
        wide = _grown(box, widest, shape, 1)
        local = D[wide[0]:wide[1], wide[2]:wide[3]]
        out.append((box, _grown(box, reach(d_k, float(np.abs(local - d_k).max())), shape, align)))
    return out


def crop_lightfield(lf: LightField, crop) -> LightField:
    """The views of ``lf`` over ``crop = (r0, r1, c0, c1)``, with its grid positions (a flat refocus of the crop
    is the whole image's over the pixels the margin protects)."""
    r0, r1, c0, c1 = crop
    return LightField(lf.views[:, :, r0:r1, c0:c1], view_coords=lf.view_coords)


def refocus_on_planes(lf: LightField, request, flat, reach, *, align: int = 1, block: int | None = None) -> np.ndarray:
    """The tilted request as a plane stack: ``flat(lf_crop, request_crop)`` refocuses a crop on one flat plane.

    ``request_crop`` is ``request`` with ``focus = d_k``, no tilt and its disparity cropped (a centre-view
    map, or none); ``reach(d_k, delta_max)`` the margin of a box (:func:`stack_margin`); crops start on
    multiples of ``align`` px (a pyramid's level grid); ``block`` as :func:`plane_crops`.  An untilted request is ``flat(lf, request)`` itself.
    Returns float32 (H, W, 3).
    """
    if not request.tilted:
        return np.asarray(flat(lf, request), np.float32)
    H, W = lf.image_shape
    stack = PlaneStack.of(request.focus_map((H, W)), request.aperture)
    D = None if request.disparity is None else np.asarray(request.disparity, np.float64)
    if D is not None and D.shape != (H, W):
        raise ValueError(f"the plane stack needs the refocus view's disparity (H, W) = {(H, W)}, got {D.shape}")
    out = np.zeros((H, W, 3), np.float64)
    for k in range(len(stack.planes)):
        w = stack.weight(k)
        for box, crop in plane_crops(stack, k, D, reach, align=align, block=block):
            sub = None if D is None else D[crop[0]:crop[1], crop[2]:crop[3]]
            req = dataclasses.replace(request, focus=float(stack.planes[k]), disparity=sub, tilt=(0.0, 0.0))
            img = np.asarray(flat(crop_lightfield(lf, crop), req), np.float64)
            r0, r1, c0, c1 = box
            rows, cols = slice(r0 - crop[0], r1 - crop[0]), slice(c0 - crop[2], c1 - crop[2])
            out[r0:r1, c0:c1] += w[r0:r1, c0:c1, None] * img[rows, cols]
    return out.astype(np.float32)
