"""``sibr_paper``: the printed multi-scale filter on the centre view alone (Alain & Smolic 2021, Sec. 4's SIBR)."""

from __future__ import annotations

import numpy as np
import pytest

import lfbench
from lfbench.evaluate.bench import two_plane_lightfield
from tests.test_methods_spatio_angular import point_lightfield, refocus_quiet


@pytest.mark.parametrize("focus,radius", [(1.25, 2.0 * 1.25), (-1.25, 2.0 * 1.25), (1.0, 0.5)])
def test_a_point_is_the_whole_coc_of_its_loop_value_at_level_0(focus, radius):
    """rho_A = 2, the point at d = 0: at |d - d_F| = 1.25 the loop value is 1/(2 rho_A) + 1 = 1.25, level
    floor(log2 1.25) = 0, so the point spreads evenly (Eq. 11's normalisation) over the pixel-centre disk of
    radius rho_A 1.25 = 2.5 px and nowhere else; at |d - d_F| = 1 it is in the first bin, loop value 0.25,
    radius 0.5: it stays a point (the printed loop's first bin, as in spatio_angular_paper)."""
    lf = point_lightfield(S=5, d=0.0)
    img = refocus_quiet(lf, "sibr_paper", focus=focus, aperture=2.0)[..., 0]
    yy, xx = np.mgrid[:64, :64]
    inside = np.hypot(yy - 32, xx - 32) <= radius + 1e-9
    assert abs(img.sum() - 1) < 1e-5
    assert np.allclose(img[inside], 1.0 / inside.sum(), rtol=1e-5)
    assert (img[~inside] == 0).all()


def test_only_the_centre_view_is_read():
    lf = point_lightfield(S=5, d=0.0)
    views = np.full_like(lf.views, 0.5)
    views[2, 2] = lf.views[2, 2]
    other = lfbench.LightField.from_arrays(views, disparity=lf.disparity)
    a = refocus_quiet(lf, "sibr_paper", focus=3.0, aperture=2.0)
    assert np.array_equal(a, refocus_quiet(other, "sibr_paper", focus=3.0, aperture=2.0))


def test_unlike_sibr_it_changes_with_the_subsampling():
    """The level follows |d - d_F| on the grid the method sees (the paper's), not the CoC in pixels (lfbench's
    sibr): the same physical refocus on a 9x9 grid subsampled by 2 and by 4 gives two images, where sibr's are
    one; against dense SAS, the printed form scores below lfbench's at both."""
    lf = two_plane_lightfield(9, 96, 2)
    ref = lfbench.refocus(lf, "sas", focus=-2.0, aperture=4.0)
    out = {}
    for a in (2, 4):
        sub = lf.subsample(a)
        for m in ("sibr", "sibr_paper"):
            out[m, a] = refocus_quiet(sub, m, focus=-2.0 * a, aperture=4.0 / a)
    assert np.array_equal(out["sibr", 2], out["sibr", 4])
    assert not np.allclose(out["sibr_paper", 2], out["sibr_paper", 4], atol=1e-3)
    psnr = lambda img: 10 * np.log10(1 / np.mean((img.astype(np.float64) - ref) ** 2))  # noqa: E731
    for a in (2, 4):
        assert psnr(out["sibr_paper", a]) < psnr(out["sibr", a])
