"""Aperture.fourier against a numeric transform of Aperture.coverage (no shared code path).

The numeric side is the DFT of the supersampled per-pixel coverage of a
radius-20 px shape, divided by its sum.  Pixel integration multiplies the
continuous transform by sinc(fy) sinc(fx), which the comparison applies; with
that the two agree to <= 7e-4 at |f| <= 0.08 cycles/px (measured for all the
shapes below with supersample=16), so 2e-3 is the tolerance.  A transform
with the wrong sign of f fails this for odd polygons (error 0.1 to 0.4).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from lfbench.ops.aperture import Aperture, jinc

SHAPES = [
    Aperture("disk"),
    Aperture("square"),
    Aperture("square", rotation=0.3),
    Aperture("polygon", blades=3, rotation=1.0),
    Aperture("polygon", blades=5, rotation=0.2),
    Aperture("polygon", blades=6),
]


def _numeric(ap: Aperture, f: np.ndarray, radius: float) -> np.ndarray:
    cov = ap.coverage(radius, supersample=16, half=int(math.ceil(radius * 1.5)))
    h = (cov.shape[0] - 1) // 2
    m = np.arange(-h, h + 1)
    ey = np.exp(-2j * np.pi * f[:, 0, None] * m[None, :])  # (n, rows)
    ex = np.exp(-2j * np.pi * f[:, 1, None] * m[None, :])
    return np.einsum("nr,rc,nc->n", ey, cov, ex) / cov.sum()


@pytest.mark.parametrize("ap", SHAPES, ids=lambda a: f"{a.shape}{a.blades if a.shape == 'polygon' else ''}-{a.rotation}")
def test_fourier_matches_numeric_transform(ap):
    radius = 20.0
    f = np.random.default_rng(1).uniform(-0.08, 0.08, (40, 2))
    num = _numeric(ap, f, radius)
    ana = ap.fourier(f[:, 0], f[:, 1], radius) * np.sinc(f[:, 0]) * np.sinc(f[:, 1])
    assert np.abs(num - ana).max() < 2e-3


def test_odd_polygon_orientation_is_seen():
    """The numeric comparison can fail: the mirrored transform of a triangle is far off."""
    ap = Aperture("polygon", blades=3)
    f = np.random.default_rng(2).uniform(-0.08, 0.08, (40, 2))
    num = _numeric(ap, f, 20.0)
    wrong = ap.fourier(-f[:, 0], -f[:, 1], 20.0) * np.sinc(f[:, 0]) * np.sinc(f[:, 1])
    assert np.abs(num - wrong).max() > 0.05


@pytest.mark.parametrize("ap", SHAPES, ids=lambda a: a.shape)
def test_fourier_is_one_at_origin_and_continuous(ap):
    assert ap.fourier(0.0, 0.0, 3.0) == pytest.approx(1.0)
    # Across the small-argument switch (series vs closed form) the value is continuous.
    t = np.array([0.9999e-3, 1.0001e-3, 0.9999e-2, 1.0001e-2]) / (2 * np.pi)
    v = ap.fourier(t * 0.6, t * 0.8, 1.0)
    assert np.all(np.isfinite(v))
    assert abs(v[0] - v[1]) < 1e-7 and abs(v[2] - v[3]) < 1e-6
    assert np.all(ap.fourier(np.zeros(3), np.zeros(3), 0.0) == 1)


def test_fourier_disk_first_zero():
    # jinc's first zero: 2 pi r q = 3.8317 (first zero of J1).
    q = 3.8317059702 / (2 * np.pi)
    assert abs(Aperture("disk").fourier(q, 0.0, 1.0)) < 1e-9


def test_fourier_rejects_bad_radius():
    with pytest.raises(ValueError, match="radius"):
        Aperture().fourier(0.1, 0.1, -1.0)
    with pytest.raises(ValueError, match="radius"):
        Aperture().fourier(0.1, 0.1, float("nan"))


def test_jinc_float32_path_agrees_with_float64():
    """FDL's float32 evaluation of the disk transform stays float32 and matches float64 to
    float32 rounding, across both series switches (|2 pi q| = 1e-4 and 1e-3) and the first zero."""
    q = np.concatenate([[0.0], np.geomspace(1e-7, 3.0, 4001), np.array([1e-4, 1e-3]) / (2 * np.pi)])
    j64 = jinc(q)
    j32 = jinc(q.astype(np.float32))
    assert j32.dtype == np.float32 and j64.dtype == np.float64
    assert j64[0] == 1.0 and j32[0] == 1.0
    assert np.abs(j32 - j64).max() < 1e-6
    assert abs(jinc(3.8317059702 / (2 * np.pi))) < 1e-9  # first zero of J1
