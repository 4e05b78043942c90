"""spatio_angular in groups of views (memory bound) gives the image of all views at once (Eq. 11 sums over views)."""

import numpy as np
import pytest

import lfbench
from lfbench.evaluate.bench import two_plane_lightfield
from lfbench_methods.spatio_angular import lfrefocus


@pytest.mark.parametrize("method", ["spatio_angular", "spatio_angular_ms"])
@pytest.mark.parametrize("views_per_group", [1, 4, 7])
@pytest.mark.parametrize("focus", [0.0, 0.41])
def test_groups_of_views_change_nothing(monkeypatch, method, views_per_group, focus):
    lf = two_plane_lightfield(7, 64, 3, seed=1)  # d = +-3 on a 7x7 grid
    args = dict(focus=focus, aperture=3.0)
    if method == "spatio_angular_ms":
        args["max_cell_px"] = 2.0  # coarse levels (the default bound keeps |Delta| <= 3.4 at level 0)
    whole = lfbench.refocus(lf, method, **args)
    monkeypatch.setattr(lfrefocus, "VIEW_GROUP_BYTES", views_per_group * 64 * 64 * lfrefocus.BYTES_PER_VIEW_PIXEL)
    grouped = lfbench.refocus(lf, method, **args)
    # the same terms, summed in another order: float32 rounding of up to 37 views' terms <= 1
    assert np.abs(grouped - whole).max() <= 37 * np.finfo(np.float32).eps
