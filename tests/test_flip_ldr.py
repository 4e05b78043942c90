"""lfbench's LDR-FLIP (lfbench.evaluate.metric_plugins.flip_ldr) against NVIDIA's flip-evaluator.

The outside numbers are made, in the test, by ``flip_evaluator.evaluate(reference, test, "LDR",
applyMagma=False)`` (pip package flip-evaluator 1.7, its C++ path; ``parameters={"ppd": p}`` for
other viewing conditions) on the same float32 images.  Both of lfbench's forms are held to it:

* the compiled one (numba; adds in the reference's order): maps within ``MAP_TOL_COMPILED`` (it gives
  the reference's float32 values but for a rare last bit), means within ``MEAN_TOL``;
* the numpy/OpenCV one (``LFBENCH_JIT=0``; OpenCV's order of the filter sums): maps within
  ``MAP_TOL_NUMPY``, means within ``MEAN_TOL``.
"""

from __future__ import annotations

import numpy as np
import pytest

from lfbench.evaluate.metric_plugins import flip_ldr as fl

flip_evaluator = pytest.importorskip("flip_evaluator")

MEAN_TOL = 1e-5
MAP_TOL_COMPILED = 1e-6
MAP_TOL_NUMPY = 5e-5


def reference_flip(reference, test, ppd=None):
    """(map (H, W), mean) of flip-evaluator."""
    kw = {} if ppd is None else {"parameters": {"ppd": float(ppd)}}
    m, mean, _ = flip_evaluator.evaluate(np.ascontiguousarray(reference, np.float32),
                                         np.ascontiguousarray(test, np.float32), "LDR", applyMagma=False, **kw)
    return m[..., 0], float(mean)


def _noisy(image, sigma, seed):
    rng = np.random.default_rng(seed)
    return np.clip(image + sigma * rng.standard_normal(image.shape), 0, 1).astype(np.float32)


def _gradient(h, w):
    y, x = np.mgrid[0:h, 0:w].astype(np.float32)
    return np.stack([x / (w - 1), 0.2 + 0.6 * y / (h - 1), 1 - 0.5 * (x + y) / (h + w - 2)], axis=-1)


def _edge(h, w, at):
    im = np.full((h, w, 3), 0.1, np.float32)
    im[:, at:] = (0.9, 0.7, 0.2)
    return im


def _astronaut(size=160):
    data = pytest.importorskip("skimage.data")
    return (data.astronaut()[60:60 + size, 180:180 + size] / 255.0).astype(np.float32)


def _pairs():
    """(name, reference, test) of varied content, sizes and shapes."""
    rng = np.random.default_rng(7)
    rand = rng.random((128, 128, 3), dtype=np.float32)
    grad = _gradient(96, 144)
    edge = _edge(64, 64, 30)
    moved = _edge(64, 64, 32)
    moved[:, 30:32] = 0.5
    photo = _astronaut()
    import cv2

    return [
        ("random_vs_random", rand, rng.random((128, 128, 3), dtype=np.float32)),
        ("random_noise", rand, _noisy(rand, 0.03, 1)),
        ("gradient_scaled", grad, np.clip(grad * 1.07, 0, 1)),
        ("gradient_noise", grad, _noisy(grad, 0.01, 2)),
        ("edge_moved", edge, moved),
        ("edge_noise", edge, _noisy(edge, 0.05, 3)),
        ("small_96", rand[:96, :96], _noisy(rand[:96, :96], 0.1, 4)),
        ("non_square_37x53", rand[:37, :53], _noisy(rand[:37, :53], 0.1, 5)),
        ("tiny_5x7", rand[:5, :7], _noisy(rand[:5, :7], 0.1, 6)),
        ("photo_blurred", photo, cv2.GaussianBlur(photo, (0, 0), 1.2)),
        ("photo_shifted", photo, np.roll(photo, (1, 2), axis=(0, 1))),
        ("photo_noise", photo, _noisy(photo, 0.02, 8)),
    ]


PAIRS = _pairs()


@pytest.fixture(params=["compiled", "numpy"])
def form(request, monkeypatch):
    """Each test runs on the compiled kernels and on the numpy references; yields the map tolerance."""
    if request.param == "compiled":
        if not fl.jit.enabled():
            pytest.skip("numba is not available or LFBENCH_JIT=0")
        return MAP_TOL_COMPILED
    monkeypatch.setenv("LFBENCH_JIT", "0")
    return MAP_TOL_NUMPY


@pytest.mark.parametrize("name,reference,test", PAIRS, ids=[p[0] for p in PAIRS])
def test_agrees_with_flip_evaluator(name, reference, test, form):
    m_ref, mean_ref = reference_flip(reference, test)
    m, mean = fl.flip_ldr(reference, test)
    assert m.shape == reference.shape[:2] and m.dtype == np.float32
    assert mean_ref > 1e-3  # every pair differs visibly, so the comparison is not of zeros
    assert abs(mean - mean_ref) <= MEAN_TOL, (name, mean, mean_ref)
    assert np.max(np.abs(m - m_ref)) <= form, (name, float(np.max(np.abs(m - m_ref))))


@pytest.mark.parametrize("ppd", [30.0, 120.0])
def test_agrees_at_other_viewing_distances(ppd, form):
    reference, test = PAIRS[-1][1], PAIRS[-1][2]
    m_ref, mean_ref = reference_flip(reference, test, ppd)
    m, mean = fl.flip_ldr(reference, test, ppd=ppd)
    assert abs(mean - mean_ref) <= MEAN_TOL and np.max(np.abs(m - m_ref)) <= form


def test_the_comparison_resolves_a_small_change_of_the_viewing_conditions():
    """Our map at 67 ppd against the reference's at 65 ppd: far outside the tolerances, so they bind."""
    reference, test = PAIRS[-1][1], PAIRS[-1][2]
    m_ref, mean_ref = reference_flip(reference, test, 65.0)
    m, mean = fl.flip_ldr(reference, test)
    assert abs(mean - mean_ref) > 100 * MEAN_TOL and np.max(np.abs(m - m_ref)) > 100 * MAP_TOL_NUMPY


def test_identical_images_give_zero(form):
    photo = _astronaut(96)
    m, mean = fl.flip_ldr(photo, photo)
    assert mean == 0.0 and not m.any()


def test_mean_is_the_references_float32_running_sum():
    """At 512 x 512 an exact mean already differs from flip-evaluator's by ~1e-6; the running sum does not."""
    rng = np.random.default_rng(11)
    a, b = rng.random((512, 512, 3), dtype=np.float32), rng.random((512, 512, 3), dtype=np.float32)
    m_ref, mean_ref = reference_flip(a, b)
    _, mean = fl.flip_ldr(a, b)
    assert abs(mean - mean_ref) <= 1e-7
    assert fl.mean_error(m_ref) == pytest.approx(mean_ref, abs=1e-7)


def test_float64_input_in_unit_range_is_taken_as_float32():
    """metrics.prepare hands float64 in [0, 1]; the result is that of its float32 copy."""
    photo = _astronaut(64).astype(np.float64)
    test = np.clip(photo + 0.01, 0, 1)
    assert fl.flip_ldr(photo, test)[1] == fl.flip_ldr(photo.astype(np.float32), test.astype(np.float32))[1]


def test_filter_taps():
    """The reference's radii at 67 ppd (CSF 10 px, features 9 px) and normalisations."""
    k_y, k_cx, k_cz1, k_cz2 = fl.spatial_kernels(fl.PPD)
    assert len(k_y) == 21 and fl.PPD == pytest.approx(67.0206, abs=1e-4)
    assert k_y.sum() == pytest.approx(1, abs=1e-6) and k_cx.sum() == pytest.approx(1, abs=1e-6)
    assert np.hypot(k_cz1.sum(), k_cz2.sum()) == pytest.approx(1, abs=1e-6)
    g, dg, ddg = fl.feature_kernels(fl.PPD)
    assert len(g) == 19 and g.sum() == pytest.approx(1, abs=1e-6)
    for k in (dg, ddg):
        assert k[k > 0].sum() == pytest.approx(1, abs=1e-6) and k[k < 0].sum() == pytest.approx(-1, abs=1e-6)


@pytest.mark.parametrize("reference,test,match", [
    (np.zeros((8, 8, 3)), np.zeros((8, 9, 3)), "same shape"),
    (np.zeros((8, 8)), np.zeros((8, 8)), r"\(H, W, 3\)"),
    (np.zeros((8, 8, 3)), np.full((8, 8, 3), 1.5), r"values in \[1.5, 1.5\]"),
    (np.zeros((8, 8, 3)), np.full((8, 8, 3), np.nan), "NaN"),
])
def test_bad_input_is_an_error_that_says_what_it_got(reference, test, match):
    with pytest.raises(ValueError, match=match):
        fl.flip_ldr(reference, test)


def test_the_flip_metric_gives_the_references_mean_on_prepared_images():
    from lfbench.evaluate import metrics

    rng = np.random.default_rng(5)
    linear = rng.random((70, 90, 3))
    blurred = 0.5 * (linear + np.roll(linear, 1, axis=1))
    got = metrics.score_all(linear, blurred, 3, names=["flip"])["flip"]["value"]
    _, want = reference_flip(metrics.prepare(linear, 3), metrics.prepare(blurred, 3))
    assert abs(got - want) <= MEAN_TOL
