"""View synthesis (lfbench.ops.view_synthesis): the compiled pass (lfbench.ops.splat) against the numpy reference,
and the blend's rules on cases whose answer is known by hand."""

from __future__ import annotations

import numpy as np
import pytest

from lfbench.ops import jit, splat
from lfbench.ops.forward_warp import warp_disparity
from lfbench.ops.view_synthesis import SourceView, surrounding_views, synthesise_view, synthesise_view_reference

needs_numba = pytest.mark.skipif(not jit.enabled(), reason="the compiled kernels need numba (and LFBENCH_JIT != 0)")


def _scene(seed: int, H: int = 40, W: int = 56):
    """A random textured background at d = -1.3 with a square at d = +2.1 (fractional: every sample interpolates),
    the centre's map and its 4 input views' own maps (forward-warped, z-buffered) for a position in a cell."""
    rng = np.random.default_rng(seed)
    D = np.full((H, W), -1.3)
    D[10:26, 14:34] = 2.1
    D += rng.normal(0, 0.05, (H, W))  # not piecewise constant: the visibility test sees noise
    p = np.array([1.4, 0.7])
    centre = np.array([1.0, 1.0])
    target = warp_disparity(D, p - centre, (0, 0))
    sources = [SourceView(rng.random((H, W, 3), dtype=np.float32),
                          warp_disparity(D, np.asarray(q) - centre, (0, 0)).astype(np.float32), tuple(p - np.asarray(q)), w)
               for q, w in surrounding_views(p, (3, 3))]
    return target, sources


@needs_numba
@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("tolerance", [0.05, 0.3, 100.0])
def test_compiled_synthesis_equals_reference(seed, tolerance):
    target, sources = _scene(seed)
    assert len(sources) == 4
    got = synthesise_view(target, sources, tolerance=tolerance)
    ref = synthesise_view_reference(target, sources, tolerance=tolerance)
    assert got.dtype == np.float32 and got.shape == ref.shape
    assert np.array_equal(got, ref)  # the same float32 operations in the same order: bit-identical


@needs_numba
def test_compiled_synthesis_equals_reference_through_occlusions_and_holes():
    """The square's z-buffered warp covers background (two centre pixels land on one target pixel, the nearer
    wins), its disocclusion is a hole of the warp, and with a tight tolerance some pixels no source sees."""
    target, sources = _scene(5)
    D = np.full(target.shape, -1.3)
    D[10:26, 14:34] = 2.1
    x = np.arange(target.shape[1])
    landed = np.rint(x + 0.3 * D[18])  # row 18 of the centre warped by the offset p - centre = (0.4, -0.3)
    assert len(np.unique(landed)) < len(x) and len(np.unique(landed)) < x.max() + 1  # collisions and cracks
    loose = synthesise_view_reference(target, sources, tolerance=100.0)
    for tol in (0.01, 0.05):
        ref = synthesise_view_reference(target, sources, tolerance=tol)
        assert (np.abs(ref - loose) > 1e-3).any(axis=-1).mean() > 0.1  # the visibility test and the holes' fallback act
        assert np.array_equal(synthesise_view(target, sources, tolerance=tol), ref)


@pytest.mark.parametrize("compiled", [False, True])
def test_blend_by_weight_where_seen_and_closest_source_in_holes(compiled):
    """Two constant sources, weights 0.25 and 0.75, the target's disparity 0 (no shift): where both see the surface
    the colour is 0.25 A + 0.75 B; where only A does, A; where neither does, the one whose disparity is closer
    (ties: the first)."""
    if compiled and not jit.enabled():
        pytest.skip("the compiled kernels need numba (and LFBENCH_JIT != 0)")
    H, W = 4, 6
    A, B = np.float32([0.2, 0.4, 0.6]), np.float32([1.0, 0.0, 0.5])
    dA, dB = np.zeros((H, W), np.float32), np.zeros((H, W), np.float32)
    dB[1] = 3.0  # row 1: B sees something else (|3 - 0| > tol)
    dA[2], dB[2] = 2.0, 5.0  # row 2: neither sees it, A is closer
    dA[3], dB[3] = 4.0, -4.0  # row 3: neither, a tie: the first source
    sources = [SourceView(np.broadcast_to(A, (H, W, 3)).copy(), dA, (0.0, 0.0), 0.25),
               SourceView(np.broadcast_to(B, (H, W, 3)).copy(), dB, (0.0, 0.0), 0.75)]
    run = synthesise_view if compiled else synthesise_view_reference
    out = run(np.zeros((H, W)), sources, tolerance=0.5)
    assert np.allclose(out[0], 0.25 * A + 0.75 * B, atol=1e-7)
    assert np.allclose(out[1], A) and np.allclose(out[2], A) and np.allclose(out[3], A)


@pytest.mark.parametrize("compiled", [False, True])
def test_sampling_outside_the_frame_is_no_sight(compiled):
    """A source that would see a pixel only from beyond its frame does not count: the other source's colour."""
    if compiled and not jit.enabled():
        pytest.skip("the compiled kernels need numba (and LFBENCH_JIT != 0)")
    H, W = 5, 8
    A, B = np.float32([0.1, 0.2, 0.3]), np.float32([0.9, 0.8, 0.7])
    d = np.full((H, W), 2.0, np.float32)
    sources = [SourceView(np.broadcast_to(A, (H, W, 3)).copy(), d, (0.0, 1.0), 0.5),   # y = x + 2: off the right
               SourceView(np.broadcast_to(B, (H, W, 3)).copy(), d, (0.0, -1.0), 0.5)]  # y = x - 2: off the left
    out = (synthesise_view if compiled else synthesise_view_reference)(d, sources, tolerance=0.5)
    assert np.allclose(out[:, 2:6], 0.5 * A + 0.5 * B)  # both inside
    assert np.allclose(out[:, :2], A) and np.allclose(out[:, 6:], B)


@needs_numba
def test_compiled_synthesis_refuses_mismatched_sources():
    target, sources = _scene(0)
    bad = [SourceView(s.image[:-1], s.disparity, s.offset, s.weight) for s in sources]
    with pytest.raises(ValueError, match="disparity"):
        splat.blend_views(target, [s.image for s in bad], [s.disparity for s in bad],
                          ([s.offset for s in bad], [s.weight for s in bad], 0.5))
    with pytest.raises(ValueError, match="as many"):
        splat.blend_views(target, [s.image for s in sources], [s.disparity for s in sources[:2]],
                          ([s.offset for s in sources], [s.weight for s in sources], 0.5))


def test_other_channel_counts_take_the_reference():
    """The compiled pass is RGB; a single-channel source goes through the reference (same result either way)."""
    target, sources = _scene(3)
    grey = [SourceView(s.image[..., :1], s.disparity, s.offset, s.weight) for s in sources]
    out = synthesise_view(target, grey, tolerance=0.3)
    assert out.shape == (*target.shape, 1)
    assert np.array_equal(out, synthesise_view_reference(target, grey, tolerance=0.3))
    assert np.array_equal(out[..., 0], synthesise_view(target, sources, tolerance=0.3)[..., 0])
