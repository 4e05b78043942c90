"""The one-pass DISPBLUR of :mod:`lfbench.ops.layer_pass` written once in Dr.Jit (its LLVM backend on the CPU,
CUDA on a GPU).

Eq. 11, for every listed (bin, view) pair at once:
``I^n(x + move + u) += h(u) I(x)`` and ``I^d(x + move + u) += h(u)`` over the pair's pixels x (the view's
own alpha_d, binary) and the non-zero taps u of its kernel.  One lane per (pair, pixel); each lane loops
over its kernel's non-zero taps (a symbolic loop, so the compiled kernel is reused for any number of pairs, taps
or bins) and adds into the side's sums with ``scatter_reduce``.  The lanes' pairs and pixels are listed
on the numpy side (the pairs' pixel lists concatenated); everything after that runs on the device.

The sums are those of the numba pass to float32 rounding (the additions arrive in another order; tested
<= 1e-4 on whole refocuses).  The backend is :func:`lfbench.ops.drjit_sum.backend`'s.
"""

from __future__ import annotations

import numpy as np

from lfbench.ops import drjit_sum


def scatter_pairs(views: np.ndarray, pixels: list, jobs: np.ndarray, kern: np.ndarray):
    """The two sides' sums of every pair of ``jobs`` (int64 columns view, side, dy, dx, k0, nk: the pair's
    view, side, move and where its dense kernel starts in ``kern``, flat float32, and its side), each with its
    pixels ``pixels[j]`` (flat indices into the view).

    ``views`` (N, H, W, 3) float32.  Returns ``(num_bg, den_bg, num_fg, den_fg)``: (H, W, 3) and (H, W)
    float32 arrays to add to the level's sums.
    """
    N, H, W, _ = views.shape
    counts = np.array([len(p) for p in pixels], np.int64)
    lane_job = np.repeat(np.arange(len(jobs), dtype=np.uint32), counts)
    lane_pix = np.concatenate(pixels).astype(np.int32) if len(pixels) else np.zeros(0, np.int32)
    # each pair's non-zero taps (offsets from the kernel's centre and weights), so a lane loops over those only
    ty, tx, tw, t0 = [], [], [], [0]
    for j in jobs:
        nk = int(j[5])
        k = kern[j[4]:j[4] + nk * nk].reshape(nk, nk)
        u, v = np.nonzero(k)
        ty.append(u - nk // 2)
        tx.append(v - nk // 2)
        tw.append(k[u, v])
        t0.append(t0[-1] + len(u))
    m = drjit_sum.array_module(drjit_sum.backend())
    table = (m.Int32(jobs[:, 0].astype(np.int32)), m.Int32(jobs[:, 1].astype(np.int32)),
             m.Int32(jobs[:, 2].astype(np.int32)), m.Int32(jobs[:, 3].astype(np.int32)),
             m.Int32(np.array(t0[:-1], np.int32)), m.Int32(np.array(t0[1:], np.int32)))
    taps = (m.Int32(np.concatenate(ty).astype(np.int32)), m.Int32(np.concatenate(tx).astype(np.int32)),
            m.Float(np.concatenate(tw).astype(np.float32)))
    lanes = (m.UInt32(lane_job), m.Int32(lane_pix))
    num, den = _kernel(m, (m.Float(views.reshape(-1)), taps), table, lanes, (H, W))
    num = np.asarray(num, dtype=np.float32).reshape(2, H, W, 3)
    den = np.asarray(den, dtype=np.float32).reshape(2, H, W)
    return num[0], den[0], num[1], den[1]


def _kernel(m, data, table, lanes, shape):
    """Trace the lanes' loop over their taps (module docstring) and evaluate the sums."""
    import drjit as dr

    H, W = shape
    views, (ty, tx, tw) = data
    view_of, side_of, dy_of, dx_of, t0_of, t1_of = table
    job, p = lanes
    n, side = dr.gather(m.Int32, view_of, job), dr.gather(m.Int32, side_of, job)
    y = p // W
    y0, x0 = y + dr.gather(m.Int32, dy_of, job), p - y * W + dr.gather(m.Int32, dx_of, job)
    read = (y0 >= 0) & (y0 < H) & (x0 >= 0) & (x0 < W)  # a pixel moved outside the image is not read
    at = m.UInt32((n * (H * W) + p) * 3)
    value = tuple(dr.gather(m.Float, views, at + c, active=read) for c in range(3))
    base = dr.select(side > 0, H * W, 0)
    num = dr.zeros(m.Float, 2 * H * W * 3)
    den = dr.zeros(m.Float, 2 * H * W)
    end = dr.select(read, dr.gather(m.Int32, t1_of, job), 0)

    def body(t):
        tap = m.UInt32(t)
        w = dr.gather(m.Float, tw, tap)
        yy, xx = y0 + dr.gather(m.Int32, ty, tap), x0 + dr.gather(m.Int32, tx, tap)
        ok = (yy >= 0) & (yy < H) & (xx >= 0) & (xx < W)
        q = m.UInt32(base + yy * W + xx)
        for c in range(3):
            dr.scatter_reduce(dr.ReduceOp.Add, num, w * value[c], q * 3 + c, active=ok)
        dr.scatter_reduce(dr.ReduceOp.Add, den, w, q, active=ok)
        return (t + 1,)

    dr.while_loop(state=(dr.gather(m.Int32, t0_of, job),), cond=lambda t: t < end, body=body)
    dr.eval(num, den)
    return num, den
