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
    # the multi-scale path's coarse levels need the shifted copies: its views cost more bytes each
    per_pixel = (lfrefocus.BYTES_PER_COPIED_VIEW_PIXEL if method == "spatio_angular_ms"
                 else lfrefocus.BYTES_PER_VIEW_PIXEL)
    monkeypatch.setattr(lfrefocus, "VIEW_GROUP_BYTES", views_per_group * 64 * 64 * per_pixel)
    calls = []
    shift = lfrefocus.shift_to_focus
    monkeypatch.setattr(lfrefocus, "shift_to_focus", lambda *a, **k: calls.append(1) or shift(*a, **k))
    grouped = lfbench.refocus(lf, method, **args)
    n_views = 49 - 4  # the 7x7 grid's corner views lie outside the disk of radius 3 (cells and all)
    assert len(calls) == -(-n_views // views_per_group)  # groups of the size asked for
    # the same terms, summed in another order: float32 rounding of up to 37 views' terms <= 1
    assert np.abs(grouped - whole).max() <= 37 * np.finfo(np.float32).eps
