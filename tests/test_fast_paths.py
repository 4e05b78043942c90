"""OpenCV fast paths of the building blocks against their scipy/numpy references (within 1e-4)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.ndimage import convolve1d

from lfbench.ops.masked_blur import conv1d


@pytest.mark.parametrize("n", [1, 3, 5, 9, 17, 4])
@pytest.mark.parametrize("axis", [0, 1])
def test_conv1d_equals_scipy_convolve1d(n, axis):
    rng = np.random.default_rng(n + 10 * axis)
    M = rng.random((37, 29, 4)).astype(np.float32)
    k = rng.random(n).astype(np.float32)
    a = conv1d(M, k, axis)
    b = convolve1d(M, k, axis=axis, mode="constant")
    assert a.shape == M.shape and a.dtype == np.float32
    assert np.abs(a - b).max() <= 1e-6 * max(1.0, float(np.abs(b).max()))


def test_conv1d_is_a_convolution_not_a_correlation():
    """An asymmetric kernel on an impulse: the kernel appears unreversed, centred on the impulse."""
    M = np.zeros((9, 9, 4), np.float32)
    M[4, 4] = 1.0
    k = np.array([1.0, 2.0, 3.0], np.float32)
    out = conv1d(M, k, 1)[4, :, 0]
    assert out.tolist() == [0, 0, 0, 1, 2, 3, 0, 0, 0]
