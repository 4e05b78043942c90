"""``spatio_angular_pyramid``: the printed multi-scale filter without its spatio-angular kernels (Eq. 10)."""

from __future__ import annotations

import numpy as np
import pytest

import lfbench
from tests.conftest import plane_lightfield

pytestmark = pytest.mark.filterwarnings("ignore::lfbench.FocusOutsideRangeWarning")


def test_at_level_0_it_is_shift_and_sum():
    """|d - d_F| = 0.7 < 2: every bin at level 0, one tap per view inside the aperture, so Eq. 11's sums are
    the shifted views' and Eq. 12 returns their mean - shift-and-sum, to float32 rounding."""
    lf = plane_lightfield(5, 5, 48, 48, d=1.0, seed=3)
    sas = lfbench.refocus(lf, "sas", focus=0.3, aperture=2.0)
    assert np.abs(lfbench.refocus(lf, "spatio_angular_pyramid", focus=0.3, aperture=2.0) - sas).max() < 1e-6


def test_above_level_0_it_blurs_and_the_kernels_change_the_image():
    """|d - d_F| = 3 (level 1): the pyramid's box and linear upsampling blur the copies (the image is neither
    shift-and-sum nor the printed filter with its kernels), and it keeps the plane's mean colour."""
    lf = plane_lightfield(5, 5, 48, 48, d=3.0, seed=3)
    sas = lfbench.refocus(lf, "sas", focus=0.0, aperture=2.0)
    pyr = lfbench.refocus(lf, "spatio_angular_pyramid", focus=0.0, aperture=2.0)
    ms = lfbench.refocus(lf, "spatio_angular_paper_ms", focus=0.0, aperture=2.0)
    inner = (slice(8, -8), slice(8, -8))
    assert np.abs(pyr - sas)[inner].max() > 1e-3
    assert np.abs(pyr - ms)[inner].max() > 1e-3
    assert abs(pyr[inner].mean() - sas[inner].mean()) < 2e-3
    assert pyr[inner].std() < sas[inner].std()  # blurred
