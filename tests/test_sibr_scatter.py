"""``sibr_scatter``: BokehMe's classical scattering renderer, written from its formula (methods/sibr_scatter.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import lfbench
from lfbench.evaluate.bench import two_plane_lightfield

import lfbench_methods.sibr_scatter as sc

pytestmark = pytest.mark.filterwarnings("ignore::lfbench.FocusOutsideRangeWarning")


def _lf(image, d):
    """A 3x3 light field whose centre view is ``image`` at disparity ``d`` everywhere (the other views unused)."""
    views = np.broadcast_to(image, (3, 3, *image.shape)).astype(np.float32)
    return lfbench.LightField.from_arrays(views, disparity=np.full((3, 3, *image.shape[:2]), d, np.float32))


@pytest.mark.parametrize("r", [0.7, 2.0, 4.5])
def test_a_point_spreads_as_the_normalised_soft_disk(r):
    """Every pixel has radius r (constant disparity): a single bright pixel p gives at q the weight
    w(r, |q - p|) over the sum of the weights reaching q, which away from the border is the same sum
    for every q: the BokehMe formula itself, computed here apart."""
    img = np.zeros((41, 41, 3), np.float32)
    img[20, 20] = 1.0
    out = lfbench.refocus(_lf(img, 0.0), "sibr_scatter", focus=-r, aperture=1.0)[..., 0]
    h = int(math.ceil(r + 1.75))
    u = np.arange(-h, h + 1)
    dist = np.hypot(u[:, None], u[None, :])
    w = (0.5 + 0.5 * np.tanh(4 * (r - dist))) / (r * r + 0.2)
    want = w / w.sum()
    assert np.allclose(out[20 - h:21 + h, 20 - h:21 + h], want, atol=1e-6)
    assert np.abs(out).sum() == pytest.approx(1.0, abs=1e-4)


def test_a_constant_image_stays_constant_and_in_focus_is_nearly_untouched():
    rng = np.random.default_rng(0)
    flat = np.full((24, 24, 3), 0.3, np.float32)
    D = rng.uniform(-3, 3, (24, 24)).astype(np.float32)
    lf = lfbench.LightField.from_arrays(np.broadcast_to(flat, (3, 3, 24, 24, 3)).copy(),
                                        disparity=np.broadcast_to(D, (3, 3, 24, 24)).copy())
    assert np.allclose(lfbench.refocus(lf, "sibr_scatter", focus=0.2, aperture=1.0), 0.3, atol=1e-6)
    tex = rng.random((24, 24, 3)).astype(np.float32)
    sharp = lfbench.refocus(_lf(tex, 0.0), "sibr_scatter", focus=0.0, aperture=1.0)  # r = 0: w(1 px) / w(0) = 1.3e-3
    assert np.abs(sharp - tex).max() < 0.02


def test_compiled_equals_the_numpy_reference(monkeypatch):
    lf = two_plane_lightfield(5, 48, 1).subsample(2)
    fast = lfbench.refocus(lf, "sibr_scatter", focus=-2.0, aperture=1.0)
    monkeypatch.setattr(sc.jit, "enabled", lambda: False)
    ref = lfbench.refocus(lf, "sibr_scatter", focus=-2.0, aperture=1.0)
    assert np.abs(fast - ref).max() <= 1e-6
    assert not np.allclose(fast, lf.centre)  # it blurred something


def test_bad_radius_is_refused():
    with pytest.raises(ValueError, match="max_radius_px"):
        sc.SIBRScatterParams(max_radius_px=0.5)
