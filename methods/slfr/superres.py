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

from .resample import downsample2, mirror2, shifted_slice, upsample2, warp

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
    """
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
