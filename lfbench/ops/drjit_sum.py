"""Shift-and-sum (Eq. 9, then the mean) written once in Dr.Jit: one compiled pass over every view.

    J(k, l) = 1/N sum_n I_n(k + dy_n, l + dx_n)

is what :func:`lfbench.ops.shift.sample_shifted` summed over N views computes, here as one kernel:
each output pixel loops over the views (a symbolic loop: the kernel is traced once per image size,
channel count, interpolation and border, and the shifts are data, so a new focus or grid reuses
the compiled code), gathers its taps from the stacked views and accumulates in float32.  Dr.Jit
compiles it for its LLVM backend (vectorised, on all cores: the CPU) or its CUDA backend (a GPU);
:func:`variants` says which work on this machine, :func:`backend` picks one (``LFBENCH_DRJIT``:
``llvm`` or ``cuda`` to choose; default CUDA where a GPU works, else LLVM).

Interpolation and border as :mod:`lfbench.ops.shift`: ``bilinear`` (2 taps per axis, weights
``1 - f, f`` of the fractional offset f) or ``nearest`` (the tap at ``floor(offset) + (f >= 0.5)``),
with the ``edge`` border (taps clamped to the image) or ``zero`` (taps outside contribute 0).  The
integer part and the float32 weights of each view's shift are computed in float64 here, as the numpy
path computes them; the sums differ from it by float32 rounding (tests: <= 1e-4).
"""

from __future__ import annotations

import functools
import math
import os

import numpy as np

from lfbench.core.llvm import point_drjit_at_llvm, user_llvm_problem

INTERPOLATIONS = ("bilinear", "nearest")
BORDERS = ("edge", "zero")
VARIANTS = ("llvm", "cuda")
ENV = "LFBENCH_DRJIT"


def array_module(variant: str):
    """The Dr.Jit array module of `variant` (``drjit.llvm`` or ``drjit.cuda``), usable here, or an ImportError
    (naming ``DRJIT_LIBLLVM_PATH`` when it is set to no usable libLLVM: checked before Dr.Jit is imported)."""
    problem = user_llvm_problem() if variant == "llvm" else None
    if problem:
        raise ImportError(problem)
    point_drjit_at_llvm()
    import drjit as dr

    kind = dr.JitBackend.LLVM if variant == "llvm" else dr.JitBackend.CUDA
    if not dr.has_backend(kind):
        raise ImportError(f"Dr.Jit's {variant.upper()} backend does not initialise on this machine"
                          + (" (it needs libLLVM >= 16)" if variant == "llvm" else " (no usable CUDA GPU)"))
    if variant == "llvm":
        import drjit.llvm as m
    else:
        import drjit.cuda as m
    return m


@functools.lru_cache(maxsize=1)
def variants() -> dict[str, str]:
    """``{variant: "ok" or why it does not work}`` for Dr.Jit's LLVM (CPU) and CUDA (GPU) backends
    (probed once per process: a refocus does not start the backends again)."""
    out = {}
    for v in VARIANTS:
        try:
            array_module(v)
            out[v] = "ok"
        except Exception as e:  # ImportError, RuntimeError from a backend that fails to start
            out[v] = f"{type(e).__name__}: {e}"
    return out


def backend() -> str:
    """The variant the Dr.Jit kernels run on: ``LFBENCH_DRJIT`` if set, else CUDA where it works, else LLVM."""
    forced = os.environ.get(ENV)
    if forced is not None and forced not in VARIANTS:
        raise ValueError(f"{ENV} must be one of {', '.join(VARIANTS)}, got {forced!r}")
    found = variants()
    if forced is not None:
        if found[forced] != "ok":
            raise ValueError(f"{ENV}={forced}: {found[forced]}")
        return forced
    for v in ("cuda", "llvm"):
        if found[v] == "ok":
            return v
    raise ValueError(f"backend='drjit' needs a working Dr.Jit backend: {'; '.join(f'{k}: {e}' for k, e in found.items())}")


def check_options(interpolation: str, border: str) -> None:
    """Refuse what this kernel does not compute (one message, before any work)."""
    if interpolation not in INTERPOLATIONS or border not in BORDERS:
        raise ValueError(f"backend='drjit' computes interpolation {' or '.join(INTERPOLATIONS)} with border "
                         f"{' or '.join(BORDERS)}, got interpolation={interpolation!r}, border={border!r}")


def _taps(offset: float, interpolation: str) -> tuple[int, float, float]:
    """(first tap, its weight, the next tap's weight) of a shift along one axis, as lfbench.ops.shift has them."""
    base = math.floor(offset)
    frac = offset - base
    if interpolation == "nearest":
        return base + (1 if frac >= 0.5 else 0), 1.0, 0.0
    return base, float(np.float32(1.0 - frac)), float(np.float32(frac))


def shift_mean(views: np.ndarray, index: np.ndarray, shifts: np.ndarray, *, interpolation: str = "bilinear",
               border: str = "edge") -> np.ndarray:
    """The mean of the views ``views[index[n]]`` each sampled at ``(k + dy_n, l + dx_n)``; float32 (H, W, C).

    ``views`` is ``(V, H, W, C)`` float32 (one copy goes to Dr.Jit), ``index`` the N views taken,
    ``shifts`` their ``(dy, dx)`` in pixels, shape (N, 2).
    """
    check_options(interpolation, border)
    views = np.ascontiguousarray(views, dtype=np.float32)
    V, H, W, C = views.shape
    index = np.asarray(index, dtype=np.int64).reshape(-1)
    shifts = np.asarray(shifts, dtype=np.float64).reshape(-1, 2)
    if len(index) == 0 or len(index) != len(shifts) or index.min() < 0 or index.max() >= V:
        raise ValueError(f"index and shifts must name 1 or more of the {V} views, got {len(index)} and {len(shifts)}")
    ty = [_taps(dy, interpolation) for dy in shifts[:, 0]]
    tx = [_taps(dx, interpolation) for dx in shifts[:, 1]]
    m = array_module(backend())
    table = (m.UInt32(index.astype(np.uint32)),
             m.Int32(np.array([t[0] for t in ty], np.int32)), m.Float(np.array([t[1] for t in ty], np.float32)),
             m.Float(np.array([t[2] for t in ty], np.float32)),
             m.Int32(np.array([t[0] for t in tx], np.int32)), m.Float(np.array([t[1] for t in tx], np.float32)),
             m.Float(np.array([t[2] for t in tx], np.float32)))
    sums = _kernel(m, m.Float(views.reshape(-1)), table, (len(index), H, W, C, border == "zero"))
    out = np.stack([np.asarray(s, dtype=np.float32) for s in sums], -1).reshape(H, W, C)
    return out * np.float32(1.0 / len(index))


def _kernel(m, data, table, shape):
    """Trace the per-pixel loop over the views (module docstring) and evaluate it: one array per channel."""
    import drjit as dr

    n_views, H, W, C, zero = shape
    view_of, y0, wy0, wy1, x0, wx0, wx1 = table
    count = dr.opaque(m.UInt32, n_views)  # data, not a literal: one compiled kernel for every number of views
    pixel = dr.arange(m.UInt32, H * W)
    k, lc = m.Int32(pixel // W), m.Int32(pixel % W)

    def body(n, sums):
        v = dr.gather(m.UInt32, view_of, n)
        ry = k + dr.gather(m.Int32, y0, n)
        rx = lc + dr.gather(m.Int32, x0, n)
        weights = (dr.gather(m.Float, wy0, n), dr.gather(m.Float, wy1, n),
                   dr.gather(m.Float, wx0, n), dr.gather(m.Float, wx1, n))
        taps = []
        for dy, w_y in ((0, weights[0]), (1, weights[1])):
            for dx, w_x in ((0, weights[2]), (1, weights[3])):
                r, c = ry + dy, rx + dx
                inside = (r >= 0) & (r < H) & (c >= 0) & (c < W)
                r, c = dr.clip(r, 0, H - 1), dr.clip(c, 0, W - 1)
                at = (v * (H * W) + m.UInt32(r * W + c)) * C
                w = w_y * w_x
                taps.append((at, dr.select(inside, w, 0.0) if zero else w))
        sums = tuple(s + sum(w * dr.gather(m.Float, data, at + ch) for at, w in taps) for ch, s in enumerate(sums))
        return n + 1, sums

    _, sums = dr.while_loop(state=(m.UInt32(0), tuple(m.Float(0.0) for _ in range(C))),
                            cond=lambda n, sums: n < count, body=body)
    dr.eval(sums)
    return sums
