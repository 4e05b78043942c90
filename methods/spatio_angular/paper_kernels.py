"""Eq. 10 as printed, for ``spatio_angular_paper``: each view's kernel ``h^d_{ij}`` on whole pixels.

Eq. 10 (Alain & Smolic 2021)::

    h^d_{ij}(k, l) = C_{rho_C}(k, l) / |C_{rho_C}|   if |k - i| <= |d - d_F|  &  |l - j| <= |d - d_F|
                   = 0                               otherwise

How each symbol is read (the printed condition mixes pixel indices k, l and
camera indices i, j, so it needs a reading):

* The kernel is applied where view ``o = (i - i_r, j - j_r)`` holds its copy
  of a point: after Eq. 9 a point ``q`` of disparity d sits at ``q - o Delta``
  in shifted view o (``Delta = d - d_F``, lfbench's sign).  ``(k, l)`` are
  whole-pixel offsets ``u`` from that copy, and ``(i, j)`` in the condition
  stands for the copy itself: the condition is ``|u_y| <= |Delta|`` and
  ``|u_x| <= |Delta|`` -- a square window of half-width ``|Delta|`` around the
  copy, boundary included, as printed.  (``spatio_angular`` reads it as the
  lattice cell, half-width ``|Delta| / 2``; with the printed half-width the
  windows of neighbouring views overlap, so a pixel of the CoC is claimed by
  about four views; Eq. 11's denominator divides that out.)
* ``C_{rho_C}`` is the disk of radius ``rho_C = rho_A |Delta|`` (Eq. 6) around
  the point itself, i.e. centred ``+o Delta`` from the copy; its membership is
  tested at pixel centres (the text defines h on pixels; no supersampling, no
  sub-pixel placement of the window).
* ``|C_{rho_C}|`` is the disk's area, ``pi rho_C^2``, as printed (not the
  number of its pixels).  Only its ratio between disparity bins matters:
  Eq. 12 divides numerator by denominator.

Every view of the light field takes part (Eq. 11 sums over all i, j); a view
whose window misses the disk gets no kernel.
"""

from __future__ import annotations

import math

import numpy as np

from lfbench.ops.defocus import coc_radius
from lfbench.ops.masked_blur import LayerKernels, SeparableGroup

_FULL_WINDOW_KEY = (0.0, 0.0, 0.0, 0.0)  # every view whose whole window lies in the disk has the same kernel


def window_meets_aperture(offsets: np.ndarray, aperture: float) -> np.ndarray:
    """Bool per view: can its window (``o + [-1, 1]^2`` in aperture units, half-width |Delta|) meet the disk of radius rho_A?

    Views that fail get no kernel at any disparity (Eq. 10 is zero outside the
    disk), so they need not be shifted at all.
    """
    o = np.abs(np.asarray(offsets, np.float64))
    gap = np.maximum(o - 1.0, 0.0)
    return np.hypot(gap[..., 0], gap[..., 1]) <= float(aperture) * (1 + 1e-9)


def paper_kernels(offsets: np.ndarray, delta: float, aperture: float) -> LayerKernels:
    """Eq. 10 as printed for every row of ``offsets`` (N, 2) at ``delta = d - d_F`` (px per view, signed).

    Returns one ``(2h+1)^2`` kernel per view, ``h = floor(|Delta|)`` (the window
    on whole pixels), None for a view with no tap inside the disk.  A view whose
    whole window lies in the disk has the separable form ``ones x ones / |C|``
    (all such views share it, so :func:`lfbench.ops.masked_blur.blur_sparse`
    sums them before one convolution).
    """
    offsets = np.asarray(offsets, np.float64).reshape(-1, 2)
    ad = abs(float(delta))
    if ad <= 0:
        raise ValueError("paper_kernels needs delta != 0 (in-focus points are not blurred)")
    h = int(math.floor(ad + 1e-9))  # |k - i| <= |d - d_F| on whole pixels
    u = np.arange(-h, h + 1, dtype=np.float64)
    rho_c = float(coc_radius(delta, aperture))  # Eq. 6
    area = math.pi * rho_c * rho_c  # |C_{rho_C}|, the disk's area
    r2 = (rho_c * (1 + 1e-9) + 1e-9) ** 2  # boundary included
    ones = np.ones(2 * h + 1)
    kernels: list = []
    groups: list = []
    for oy, ox in offsets:
        # C_{rho_C}: the disk around the point, which is +o Delta from view o's copy
        inside = ((u[:, None] - oy * delta) ** 2 + (u[None, :] - ox * delta) ** 2) <= r2
        if not inside.any():
            kernels.append(None)
            groups.append(None)
            continue
        kernels.append(inside / area)
        groups.append(SeparableGroup(_FULL_WINDOW_KEY, 1.0 / area, ones, ones) if inside.all() else None)
    return LayerKernels(kernels, groups)


def paper_coc_disk(delta: float, aperture: float) -> np.ndarray:
    """The whole CoC ``C_{rho_C} / |C_{rho_C}|`` of ``delta = d - d_F`` (its level's) for a single view
    (``sibr_paper``): the disk of radius ``rho_C = rho_A |Delta|`` (Eq. 6) tested at pixel centres, boundary
    included, divided by its area ``pi rho_C^2`` - the reading of :func:`paper_kernels` without the window."""
    ad = abs(float(delta))
    if ad <= 0:
        raise ValueError("paper_coc_disk needs delta != 0 (in-focus points are not blurred)")
    rho_c = float(coc_radius(delta, aperture))
    h = int(math.floor(rho_c + 1e-9))
    u = np.arange(-h, h + 1, dtype=np.float64)
    inside = (u[:, None] ** 2 + u[None, :] ** 2) <= (rho_c * (1 + 1e-9) + 1e-9) ** 2
    return inside / (math.pi * rho_c * rho_c)


def point_kernels(offsets: np.ndarray, aperture: float) -> LayerKernels:
    """No spatio-angular kernel: one tap of weight 1 for every view whose position lies in the aperture disk
    (``|o| <= rho_A``, boundary included, as ``sas`` takes its views), None for the others - Eq. 11's sums
    are then the shifted views' bin masks and colours as they are (``spatio_angular_pyramid``)."""
    offsets = np.asarray(offsets, np.float64).reshape(-1, 2)
    inside = np.hypot(offsets[:, 0], offsets[:, 1]) <= float(aperture) * (1 + 1e-9)
    one = np.ones((1, 1))
    return LayerKernels([one if i else None for i in inside], [None] * len(inside))
