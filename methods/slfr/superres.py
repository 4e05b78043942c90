"""The bokeh-regularised super-resolution of ``slfr`` (``Lightfield_SR.m``, ``L2SD.m`` and helpers).

From ``YingqianWang/Selective-LF-Refocusing``, per colour channel (here all
three at once), in 8-bit units, at ``SPF = 2`` times the views' resolution:

* start: the views upsampled (``imresize(., 2)``, bicubic), each shifted by
  Eq. 9 at 2x (``I(x - 2 o d_F)``) and averaged: shift-and-sum at 2x
  (``Lightfield_SR.m``);
* focus weights (``L2SD.m``): ``eta = |D - d_F| / (max D - min D)`` on the
  2x-upsampled disparity, ``W_b = 1 / (1 + exp(-a (eta - b)))`` (bokeh
  weight) and ``W = 1 - W_b`` (fidelity weight), a = 15, b = 0.3
  (``Demo_run.m``);
* ``NoI`` = 10 steepest-descent steps (``Demo_run.m``) of size beta = 0.1
  (``Lightfield_SR.m``)::

      X <- X - beta [ (1 - W_b) G(X) + lambda_b W_b (X - B) + lambda_BTV BTV(X) ]

  with ``G`` the gradient of the weighted L2 fidelity to every view
  (``L2GradientBackProject.m``: ``sum_k warp_{-k}(up(W_k (down(warp_k(X)) -
  y_k)))``, ``W_k`` the fidelity weight moved and shrunk like the view),
  ``B`` the bokeh image upsampled, lambda_b = 5 (``Demo_run.m``) and the
  bilateral-TV gradient ``BTV`` (``Gradient_BTV.m``, alpha = 0.7, P = 3,
  lambda_BTV = 0.2, ``Lightfield_SR.m``).

The point-spread function of ``Lightfield_SR.m`` (a 3x3 Gaussian of sigma
0.1) has side weights ``exp(-50)``: the identity in double precision, so it
is not applied.  ``sign()`` in the BTV gradient counts differences under
1e-3 gray levels as 0: those are the float32 rounding of the resampling,
which ``sign`` would turn into full-size steps (in the authors' Matlab the
8-bit inputs keep such differences exact zeros on flat regions).
"""

from __future__ import annotations

import numpy as np
from scipy.special import expit

from lfbench.ops import jit

from . import kernels
from .resample import (band_of, downsample2, downsample_matrix, mirror2, shifted_slice, upsample2, upsample_matrix, warp,
                       warp_matrix)

SPF = 2  # Lightfield_SR.m: spf = 2 (sampling factor)
STEP = 0.1  # Lightfield_SR.m: beta = 0.1
BTV_WEIGHT = 0.2  # Lightfield_SR.m: lambda_BTV = 0.2
BTV_DECAY = 0.7  # L2SD.m: Gradient_BTV(X, 0.7, 3)
BTV_REACH = 3
_SIGN_DEAD_ZONE = np.float32(1e-3)  # gray levels (8-bit units)


def _sign(a: np.ndarray) -> np.ndarray:
    s = np.sign(a)
    s[np.abs(a) <= _SIGN_DEAD_ZONE] = 0
    return s


def btv_gradient(X: np.ndarray) -> np.ndarray:
    """``Gradient_BTV(X, 0.7, 3)``: sum over shifts (l, m), m in [0, 3], l in [-3, 3], l + m >= 0, of
    ``alpha^(|l|+|m|) [s - S_{-l,-m} s]`` with ``s = sign(X - S_{l,m} X)`` and ``S_{l,m} X (y, x) = X(y + m, x + l)``."""
    out = np.zeros_like(X)
    margin = BTV_REACH + 2
    Xp = mirror2(X, margin)  # the shifts are whole pixels: slices of one mirrored copy
    for m in range(0, BTV_REACH + 1):
        for l in range(-BTV_REACH, BTV_REACH + 1):
            if l + m < 0 or (l == 0 and m == 0):  # (0, 0) adds sign(0) = 0
                continue
            s = _sign(X - shifted_slice(Xp, margin, X.shape[:2], m, l))
            s *= np.float32(BTV_DECAY ** (abs(l) + abs(m)))
            out += s
            out -= warp(s, -m, -l)
    return out


def focus_weights(D_hr: np.ndarray, focus: float, decay: float, threshold: float) -> tuple[np.ndarray, np.ndarray]:
    """``(W, W_b)`` of ``L2SD.m``: fidelity and bokeh weights from the 2x disparity (sum 1)."""
    span = float(D_hr.max() - D_hr.min())
    eta = np.abs(D_hr - focus) / max(span, 1e-12)  # "Step 1 in w_b calculation"
    W_b = expit(decay * (eta - threshold)).astype(np.float32)  # "Step 2"
    return (1 - W_b).astype(np.float32), W_b


def super_resolve(views, offsets, focus, D, bokeh_image, settings) -> np.ndarray:
    """The 2x refocused image: ``views`` (N, H, W, 3) and ``bokeh_image`` (H, W, 3) in 8-bit units, ``offsets`` (N, 2),
    ``D`` the centre's (H, W) disparity; ``settings`` has ``iterations``, ``decay``, ``threshold``, ``bokeh_weight``.

    Six arguments for the six inputs of ``L2SD.m``'s problem; its knobs come grouped in ``settings``.
    Compiled (:func:`super_resolve_banded`) where :func:`lfbench.ops.jit.enabled`; this numpy form is the reference.
    """
    if jit.enabled():
        return super_resolve_banded(views, offsets, focus, (D, bokeh_image), settings)
    shifts = [SPF * np.asarray(o, np.float64) * float(focus) for o in offsets]  # Eq. 9 at 2x: 2 o d_F
    # start: shift-and-sum of the bicubic 2x views (Lightfield_SR.m)
    X = np.mean([warp(upsample2(y), -s[0], -s[1]) for y, s in zip(views, shifts)], axis=0).astype(np.float32)
    B = upsample2(bokeh_image)
    W, W_b = focus_weights(upsample2(np.asarray(D, np.float32)), focus, settings.decay, settings.threshold)
    W_views = [downsample2(warp(W, s[0], s[1]))[..., None] for s in shifts]  # W moved and shrunk like each view
    for _ in range(settings.iterations):
        grad = np.zeros_like(X)
        for y, s, w in zip(views, shifts, W_views):  # L2GradientBackProject.m
            residual = w * (downsample2(warp(X, s[0], s[1])) - y)
            grad += warp(upsample2(residual), -s[0], -s[1])
        X = X - np.float32(STEP) * (
            (1 - W_b)[..., None] * grad
            + np.float32(settings.bokeh_weight) * W_b[..., None] * (X - B)
            + np.float32(BTV_WEIGHT) * btv_gradient(X)
        )
    return X


# ------------------------------------------------------------------ the same steps with separable operators
def view_operators(offsets, focus: float, size: tuple[int, int]) -> dict:
    """The 1-D operators of every view offset, as :func:`lfbench_methods.slfr.resample.band_of` bands.

    For a view at ``o``, ``s = 2 o d_F``; along y (``n = H``)::

        ("down", o_y) = downsample_matrix(2n) @ warp_matrix(2n, s_y)       downsample2(warp(X, s)) along y
        ("up", o_y)   = warp_matrix(2n, -s_y) @ upsample_matrix(n)         warp(upsample2(r), -s) along y

    and likewise along x (keys ``"down_x"``, ``"up_x"``); ``("up", 0)`` at ``s = 0`` is plain :func:`upsample2`.
    """
    ops = {}
    for axis, n in ((0, size[0]), (1, size[1])):
        tag = "" if axis == 0 else "_x"
        for o in sorted({float(v) for v in np.asarray(offsets)[:, axis]} | {0.0}):
            s = SPF * o * float(focus)
            ops["down" + tag, o] = band_of(downsample_matrix(2 * n) @ warp_matrix(2 * n, s))
            ops["up" + tag, o] = band_of(warp_matrix(2 * n, -s) @ upsample_matrix(n))
    return ops


def separable(a: np.ndarray, ops: dict, keys: tuple) -> np.ndarray:
    """``a`` (H, W, C) through the y operator ``ops[keys[0]]`` and the x operator ``ops[keys[1]]``."""
    H, W, C = a.shape
    t = kernels.apply_band(np.ascontiguousarray(a, np.float32).reshape(H, W * C), ops[keys[0]])
    t = kernels.apply_band(kernels.transpose_pixels(t, C), ops[keys[1]])
    return kernels.transpose_pixels(t, C).reshape(-1, t.shape[0], C)


def _by_row_offset(offsets) -> dict:
    """``{o_y: [(k, o_x), ...]}``: the views grouped by their row offset, in their order."""
    groups: dict = {}
    for k, o in enumerate(np.asarray(offsets, np.float64)):
        groups.setdefault(float(o[0]), []).append((k, float(o[1])))
    return groups


def back_project(residuals: list, offsets, ops: dict, shape: tuple) -> np.ndarray:
    """``sum_k warp(upsample2(r_k), -s_k)`` (flat ``(2H, 2W C)``) from the x-major residuals ``r_k (W, H C)``.

    Grouped by row offset: ``sum_{o_y} U_y(o_y) [sum_{o_x} U_x(o_x) r_k]`` (the x sums transposed back between).
    """
    H, W, C = shape
    out = np.zeros((2 * H, 2 * W * C), np.float32)
    for oy, members in _by_row_offset(offsets).items():
        q = np.zeros((2 * W, H * C), np.float32)
        for k, ox in members:
            kernels.apply_band(residuals[k], ops["up_x", ox], out=q)
        kernels.apply_band(kernels.transpose_pixels(q, C), ops["up", oy], out=out)
    return out


def forward_residuals(X: np.ndarray, offsets, ops: dict, data: tuple) -> list:
    """``W_k (downsample2(warp(X, s_k)) - y_k)`` of every view, x-major ``(W, H C)``; ``data = (y_k, W_k)`` x-major."""
    ys, ws = data
    H2, W2, C = X.shape
    flat = X.reshape(H2, W2 * C)
    out = [None] * len(ys)
    for oy, members in _by_row_offset(offsets).items():
        t = kernels.transpose_pixels(kernels.apply_band(flat, ops["down", oy]), C)  # (2W, H C)
        for k, ox in members:
            out[k] = kernels.weighted_residual(kernels.apply_band(t, ops["down_x", ox]), ys[k], ws[k])
    return out


def btv_shifts() -> tuple:
    """``(m, l, alpha^(|l|+|m|))`` of :func:`btv_gradient`'s shifts, in its order."""
    sh = [(m, l) for m in range(BTV_REACH + 1) for l in range(-BTV_REACH, BTV_REACH + 1)
          if not (l + m < 0 or (l == 0 and m == 0))]
    return (np.array([m for m, _ in sh], np.int64), np.array([l for _, l in sh], np.int64),
            np.array([BTV_DECAY ** (abs(l) + abs(m)) for m, l in sh], np.float32))


def super_resolve_banded(views, offsets, focus, maps, settings) -> np.ndarray:
    """:func:`super_resolve` with the warps and resizes as separable banded operators (:func:`view_operators`),
    ``maps = (D, bokeh_image)``: the same steps; float32 rounding apart, the same result."""
    D, bokeh_image = maps
    views = np.asarray(views, np.float32)
    N, H, W, C = views.shape
    ops = view_operators(offsets, focus, (H, W))
    ys = [kernels.transpose_pixels(v.reshape(H, W * C), C) for v in views]  # x-major (W, H C)
    X = back_project(ys, offsets, ops, (H, W, C)).reshape(2 * H, 2 * W, C) / np.float32(N)  # shift-and-sum at 2x
    B = separable(bokeh_image, ops, (("up", 0.0), ("up_x", 0.0)))
    D_hr = separable(np.asarray(D, np.float32)[..., None], ops, (("up", 0.0), ("up_x", 0.0)))[..., 0]
    W_f, W_b = focus_weights(D_hr, focus, settings.decay, settings.threshold)
    ws = []
    for o in np.asarray(offsets, np.float64):  # W moved and shrunk like each view, x-major, over the channels
        w = separable(W_f[..., None], ops, (("down", float(o[0])), ("down_x", float(o[1]))))[..., 0]
        ws.append(np.ascontiguousarray(np.repeat(w.T[:, :, None], C, axis=2)).reshape(W, H * C))
    rep = lambda a: np.ascontiguousarray(np.repeat(a[..., None], C, axis=2)).reshape(2 * H, 2 * W * C)
    fixed = (rep((1 - W_b).astype(np.float32)), rep(np.float32(settings.bokeh_weight) * W_b),
             B.reshape(2 * H, 2 * W * C))
    coef = btv_shifts() + (_SIGN_DEAD_ZONE, np.float32(STEP), np.float32(BTV_WEIGHT))
    for _ in range(settings.iterations):
        grad = back_project(forward_residuals(X, offsets, ops, (ys, ws)), offsets, ops, (H, W, C))
        X = kernels.btv_step(X, (grad,) + fixed, coef)
    return X
