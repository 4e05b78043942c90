"""lfbench.regions: in focus / background / foreground partition the image; the edge band lies at depth steps."""

import numpy as np
import pytest
from scipy import ndimage

import lfbench
from lfbench.core.regions import REGIONS, regions


def two_planes_and_patch(H=80, W=100):
    """Background d = -2 on the left, a plane at d_F = 0.3 on the right, a foreground patch d = +3."""
    d = np.full((H, W), -2.0)
    d[:, W // 2 :] = 0.3
    d[20:40, 10:30] = 3.0
    return d


def test_partition_and_edge_band():
    d = two_planes_and_patch()
    rho = 2.0
    r = lfbench.regions(d, focus=0.3, aperture=rho, edge_px=2)
    assert list(r) == list(REGIONS)
    count = r["in_focus"].astype(int) + r["background"] + r["foreground"]
    assert (count == 1).all()  # every pixel in exactly one of the three
    assert r["in_focus"][:, 50:].all() and not r["in_focus"][:, :50].any()
    assert r["foreground"][20:40, 10:30].all() and r["foreground"].sum() == 20 * 20
    # the steps: the column boundary at x = 49|50 and the patch's outline
    step = np.zeros(d.shape, bool)
    step[:, 49:51] = True
    patch = np.zeros(d.shape, bool)
    patch[20:40, 10:30] = True
    step |= patch ^ ndimage.binary_erosion(patch)  # inner outline
    step |= ndimage.binary_dilation(patch) & ~patch  # outer outline
    dist = ndimage.distance_transform_cdt(~step, metric="chessboard")
    edges = r["edges"]
    assert edges[step].all()  # at every step
    assert (dist[edges] <= 2).all()  # and nowhere farther than edge_px from one
    assert edges[dist <= 2].all()  # the whole band


def test_in_focus_tolerance_is_half_a_pixel_of_coc():
    d = np.array([[0.0, 0.24, 0.26, -0.26]])
    r = regions(d, focus=0.0, aperture=2.0)  # tolerance 1 / (2 * 2) = 0.25
    assert r["in_focus"].tolist() == [[True, True, False, False]]
    assert r["foreground"].tolist() == [[False, False, True, False]]
    assert r["background"].tolist() == [[False, False, False, True]]


def test_regions_do_not_change_with_subsampling():
    d = two_planes_and_patch()
    a = regions(d, focus=0.3, aperture=4.0)
    b = regions(2 * d, focus=0.6, aperture=2.0)  # alpha_s = 2: d and d_F double, rho_A halves
    for k in REGIONS:
        assert (a[k] == b[k]).all()


def test_a_smooth_ramp_has_no_edges():
    d = np.tile(np.linspace(-3, 3, 64), (32, 1))  # 0.095 px per pixel < the 0.25 tolerance
    assert not regions(d, focus=0.0, aperture=2.0)["edges"].any()


@pytest.mark.parametrize("kw,match", [
    ({"disparity": np.zeros(5), "focus": 0, "aperture": 1}, "2-D"),
    ({"disparity": np.full((3, 3), np.nan), "focus": 0, "aperture": 1}, "NaN"),
    ({"disparity": np.zeros((3, 3)), "focus": np.inf, "aperture": 1}, "focus"),
    ({"disparity": np.zeros((3, 3)), "focus": 0, "aperture": 0}, "aperture"),
    ({"disparity": np.zeros((3, 3)), "focus": 0, "aperture": 1, "edge_px": -1}, "edge_px"),
    ({"disparity": np.zeros((3, 3)), "focus": 0, "aperture": 1, "edge_px": 1.5}, "edge_px"),
])
def test_bad_input_names_the_argument(kw, match):
    d = kw.pop("disparity")
    with pytest.raises(ValueError, match=match):
        regions(d, **kw)
