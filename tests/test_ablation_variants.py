"""The ablation variants (methods/spatio_angular/ablation.py): each is spatio_angular with one field set back."""

from __future__ import annotations

import numpy as np
import pytest

import lfbench
from lfbench.evaluate.bench import two_plane_lightfield
from lfbench import METHODS
from lfbench.report.ablation import FIXED_PAIRS, variant_pairs
from lfbench_methods.spatio_angular.ablation import ABLATIONS


@pytest.fixture(scope="module")
def lf():
    return two_plane_lightfield(5, 64, 2, seed=3)  # planes at -2 and +2 px/view


@pytest.mark.parametrize("name", sorted(ABLATIONS))
def test_a_variant_is_the_filter_with_its_one_field_set_back(lf, name):
    """Bit-identical to spatio_angular given that field explicitly, and different from the full filter: the
    switch reaches the image (focus half a px/view in front of the far plane: fractional shifts, the near
    plane a blurred foreground over it)."""
    field, value, _ = ABLATIONS[name]
    d_f = float(lf.disparity_range()[0]) + 0.5
    variant = lfbench.refocus(lf, name, focus=d_f, aperture=2.0)
    explicit = lfbench.refocus(lf, "spatio_angular", focus=d_f, aperture=2.0, **{field: value})
    full = lfbench.refocus(lf, "spatio_angular", focus=d_f, aperture=2.0)
    assert np.array_equal(variant, explicit)
    assert np.abs(variant - full).max() > 1e-4, name


def test_every_component_pairs_two_registered_methods():
    """The report's pairs: each registered variant with its base (found by the name's dot), the fixed ones."""
    pairs = variant_pairs(METHODS.names(), {s.name: s.summary for s in METHODS.specs()})
    assert all(what.startswith("spatio_angular without ") for what in pairs), pairs
    assert {v for _, (_, v) in pairs.items()} == set(ABLATIONS)
    for what, (with_it, without_it) in {**pairs, **FIXED_PAIRS}.items():
        assert METHODS.get(with_it) and METHODS.get(without_it), what
