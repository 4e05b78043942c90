"""The ring and mask apertures as method parameters (``inner``, ``mask``): which views shift-and-sum takes,
and the one-line errors of bad values."""

from __future__ import annotations

import numpy as np
import pytest

import lfbench
from lfbench.ops.aperture import Aperture
from lfbench.ops.params import LayeredParams, ShiftSumParams

S = T = 5  # offsets (i - 2, j - 2) in view steps around the centre view


def marker_lightfield() -> lfbench.LightField:
    """5x5 views of 8x8 px, view (i, j) black but for a 1 at pixel (i, j + 3): at focus 0 (no shift) the mean
    holds 1 / N at the pixel of every view summed and 0 elsewhere, so it names the views it took."""
    views = np.zeros((S, T, 8, 8, 3), np.float32)
    for i in range(S):
        for j in range(T):
            views[i, j, i, j + 3] = 1.0
    return lfbench.LightField.from_arrays(views)


def summed_views(img: np.ndarray) -> set[tuple[int, int]]:
    """The (i - 2, j - 2) offsets of the views whose marker is lit in a mean of `marker_lightfield`, checking that
    each took the same weight 1 / N and nothing else was added."""
    lit = img[:S, 3:3 + T, 0] > 0
    n = int(lit.sum())
    assert n > 0
    np.testing.assert_allclose(img[:S, 3:3 + T, 0][lit], 1.0 / n, rtol=1e-6)
    rest = img.copy()
    rest[:S, 3:3 + T] = 0
    assert not rest.any()
    return {(int(i) - 2, int(j) - 2) for i, j in np.argwhere(lit)}


def test_ring_takes_the_views_of_the_annulus():
    # rho_A = 2, inner 0.5: the views with 1 <= (i - 2)^2 + (j - 2)^2 <= 4, both circles included (boundary in)
    img = lfbench.refocus(marker_lightfield(), "sas", focus=0.0, aperture=2.0, aperture_shape="ring", inner=0.5)
    want = {(a, b) for a in range(-2, 3) for b in range(-2, 3) if 1 <= a * a + b * b <= 4}
    assert len(want) == 12
    assert summed_views(img) == want
    # inner 0.75: the hole's radius 1.5 drops the four neighbours and the four diagonals (radius sqrt 2)
    img = lfbench.refocus(marker_lightfield(), "sas", focus=0.0, aperture=2.0, aperture_shape="ring", inner=0.75)
    assert summed_views(img) == {(-2, 0), (2, 0), (0, -2), (0, 2)}


def write_mask(path, lit) -> str:
    import imageio.v3 as iio

    a = np.zeros((5, 5), np.uint8)
    for r, c in lit:
        a[r, c] = 255
    iio.imwrite(path, a)
    return str(path)


def test_mask_takes_the_views_under_its_lit_pixels(tmp_path):
    # MaskPixels: the image's centre is the aperture's, rows down; the lit pixels farthest from the centre
    # ((0, 2) and (2, 4), 2 pixels away) sit at radius 1, so at rho_A = 2 one pixel is one view step and
    # pixel (r, c) covers the view at offset (r - 2, c - 2).  An asymmetric "flag" shows orientation.
    lit = [(0, 2), (1, 2), (2, 2), (2, 3), (2, 4), (1, 1)]
    path = write_mask(tmp_path / "flag.png", lit)
    img = lfbench.refocus(marker_lightfield(), "sas", focus=0.0, aperture=2.0, aperture_shape="mask", mask=path)
    assert summed_views(img) == {(r - 2, c - 2) for r, c in lit}
    # rotation pi/2 takes the top to +dx, as it takes a triangle's top vertex (tests/test_shaped_aperture.py):
    # view (dy, dx) reads pixel (2 - dx, dy + 2), so the flag's up-stroke now points right
    turned = lfbench.refocus(marker_lightfield(), "sas", focus=0.0, aperture=2.0, aperture_shape="mask", mask=path,
                             rotation=float(np.pi / 2))
    assert summed_views(turned) == {(c - 2, 2 - r) for r, c in lit}


def test_aperture_of_reads_inner_and_mask(tmp_path):
    path = write_mask(tmp_path / "m.png", [(0, 2), (2, 2)])
    assert Aperture.of(ShiftSumParams(aperture_shape="ring", inner=0.25)) == Aperture("ring", inner=0.25)
    assert Aperture.of(LayeredParams(aperture_shape="ring", inner=0.25)).inner == 0.25
    ap = Aperture.of(ShiftSumParams(aperture_shape="mask", mask=path))
    assert ap.shape == "mask" and ap.pixels.weights.sum() == 2
    assert Aperture.of(ShiftSumParams()).mask is None  # "" is no mask


@pytest.mark.parametrize("kw, words", [
    (dict(aperture_shape="ring", inner=1.0), r"^inner must be a number in \[0, 1\)"),
    (dict(aperture_shape="ring", inner=-0.1), r"^inner must be a number in \[0, 1\)"),
    (dict(aperture_shape="ring", inner=float("nan")), r"^inner must be a number"),
    (dict(aperture_shape="ring", inner=True), r"^inner must be a number"),
    (dict(inner=0.5), r"^inner applies to aperture_shape='ring' only"),
    (dict(aperture_shape="mask"), r"^mask must name an image file"),
    (dict(aperture_shape="mask", mask=7), r"^mask must be an image path"),
    (dict(mask="bokeh.png"), r"^mask applies to aperture_shape='mask' only"),
    (dict(aperture_shape="mask", mask="/no/such/mask.png"), r"^mask: aperture mask '/no/such/mask.png' could not"),
    (dict(aperture_shape="star"), r"^aperture_shape must be one of"),
])
@pytest.mark.parametrize("method", ["sas", "sibr"])
def test_bad_inner_or_mask_is_one_line_naming_the_field(method, kw, words):
    lf = marker_lightfield()
    with pytest.raises(ValueError, match=words) as e:
        lfbench.refocus(lf, method, focus=0.0, aperture=1.0, disparity=np.zeros((8, 8), np.float32), **kw)
    assert "\n" not in str(e.value)


def test_a_black_mask_is_refused_naming_mask(tmp_path):
    path = write_mask(tmp_path / "black.png", [])
    with pytest.raises(ValueError, match=r"^mask: aperture mask of shape \(5, 5\) needs a lit pixel"):
        ShiftSumParams(aperture_shape="mask", mask=path)
