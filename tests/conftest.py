"""Shared fixtures: small light fields built from arrays (no rendering), and the `render` marker's guard.

Tests that use Mitsuba (render a light field, a reference, or only load it)
carry ``@pytest.mark.render``, so that ``pytest -m "not render"`` runs the
rest quickly.  The guard below makes a test without the marker fail the
moment it reaches Mitsuba, so the marker cannot be forgotten.
"""

from __future__ import annotations

import numpy as np
import pytest

import lfbench


def plane_lightfield(S=5, T=5, H=48, W=48, d=1.5, seed=0, geometry=None):
    """A fronto-parallel textured plane at disparity `d`, views made by exact integer/fractional shifts.

    The texture is band-limited (smooth noise) so that Fourier shifts are exact.
    """
    rng = np.random.default_rng(seed)
    pad = int(np.ceil(abs(d) * max(S, T))) + 8
    big = rng.random((H + 2 * pad, W + 2 * pad, 3))
    F = np.fft.fft2(big, axes=(0, 1))
    fy = np.fft.fftfreq(big.shape[0])[:, None, None]
    fx = np.fft.fftfreq(big.shape[1])[None, :, None]
    F *= np.exp(-((fy**2 + fx**2) / (2 * 0.08**2)))
    tex = np.real(np.fft.ifft2(F, axes=(0, 1)))
    tex = (tex - tex.min()) / (tex.max() - tex.min())
    ci, cj = (S - 1) // 2, (T - 1) // 2
    views = np.empty((S, T, H, W, 3), np.float32)
    Fy = np.fft.fftfreq(tex.shape[0])[:, None, None]
    Fx = np.fft.fftfreq(tex.shape[1])[None, :, None]
    Ft = np.fft.fft2(tex, axes=(0, 1))
    for i in range(S):
        for j in range(T):
            # point at (k0, l0) in the centre view appears at k0 - (i - ci) d in view i
            sy, sx = -(i - ci) * d, -(j - cj) * d
            shifted = np.real(np.fft.ifft2(Ft * np.exp(-2j * np.pi * (Fy * sy + Fx * sx)), axes=(0, 1)))
            views[i, j] = shifted[pad : pad + H, pad : pad + W]
    disp = np.full((S, T, H, W), d, np.float32)
    return lfbench.LightField.from_arrays(views, disparity=disp, **(geometry or {}))


@pytest.fixture
def plane_lf():
    return plane_lightfield()


@pytest.fixture
def reference(monkeypatch):
    """``with reference:`` runs the block on the numpy references of the compiled kernels (``LFBENCH_JIT=0``)."""

    class _Switch:
        def __enter__(self):
            monkeypatch.setenv("LFBENCH_JIT", "0")

        def __exit__(self, *exc):
            monkeypatch.delenv("LFBENCH_JIT", raising=False)

    return _Switch()


@pytest.fixture(autouse=True)
def _mitsuba_needs_render_marker(request, monkeypatch):
    if request.node.get_closest_marker("render") is not None:
        return
    import lfbench.render.mitsuba as M

    def refuse(*args, **kwargs):
        raise RuntimeError(f"{request.node.nodeid} uses Mitsuba: mark it @pytest.mark.render")

    monkeypatch.setattr(M, "mitsuba", refuse)
