"""FDL (methods/fdl/) against hostile input, and what every method owes a constant light field.

A constant light field refocuses to the same constant at any focus, aperture and viewpoint
(every view sees the same value everywhere).  FDL must give it back within 1e-5 relative
(it gives it back exactly: the constant is removed before the solve and added after it).
"""

from __future__ import annotations

import dataclasses
import math
import re
import tracemalloc

import numpy as np
import pytest

import lfbench
from lfbench.ops.aperture import Aperture
from lfbench_methods import fdl
from lfbench_methods.fdl import memory
from lfbench_methods.fdl.solve import gram_of


# ------------------------------------------------------------- constant fields
@pytest.mark.parametrize("color_space", ["linear", "srgb"])
@pytest.mark.parametrize("n", [3, 5])
@pytest.mark.parametrize("level", [0.0, 1e-3, 0.25, 1.0, (0.1, 0.5, 0.9)], ids=["0", "1e-3", "0.25", "1", "rgb"])
def test_constant_field_comes_back_unchanged(n, level, color_space):
    c = np.broadcast_to(np.asarray(level, np.float32), (3,))
    lf = lfbench.LightField(np.broadcast_to(c, (n, n, 24, 24, 3)).copy())
    reach = (n - 1) / 2 + 0.5
    for layers in (dict(disparity_range=(-1.0, 1.0), n_layers=6), dict(layers=(0.4, 0.9))):  # no layer at d = 0
        state = fdl.FDL().prepare(lf, None, fdl.FDLParams(color_space=color_space, **layers))
        for focus in (-1.0, 0.0, 0.37):
            for radius in (0.0, 0.5, 1.0, reach):
                img = fdl.render_layers(state, focus=focus, radius=radius, centre=lf.view_coords[lf.centre_index])
                assert np.abs(img - c).max() <= 1e-5 * c.max(), (layers, focus, radius, np.abs(img - c).max())
    img = lfbench.refocus(lf, "fdl", focus=0.2, aperture=1.0, disparity_range=(-1.0, 1.0), n_layers=6,
                          color_space=color_space, lambdas=fdl.TOOLBOX_LAMBDAS)
    assert np.abs(img - c).max() <= 1e-5 * c.max()


def test_constant_field_off_centre_and_with_shaped_apertures():
    c = np.float32(0.6)
    lf = lfbench.LightField(np.full((5, 5, 20, 28, 3), c, np.float32))
    for ap in (Aperture("square", rotation=0.3), Aperture("polygon", blades=5)):
        img = lfbench.refocus(lf, "fdl", focus=-0.5, aperture=1.5, centre=(1.5, 2.5), disparity_range=(-1.0, 1.0),
                              aperture_shape=ap.shape, blades=ap.blades, rotation=ap.rotation)
        assert np.abs(img - c).max() <= 1e-5 * c


# ------------------------------------------------------------- parameter bounds
@pytest.mark.parametrize(
    "kw, name",
    [
        (dict(n_layers=10**6), "n_layers"),
        (dict(n_layers=True), "n_layers"),
        (dict(layers=tuple(np.linspace(-1, 1, 300))), "layers"),
        (dict(layers=("0.5",)), "layers"),
        (dict(layers=(True,)), "layers"),
        (dict(disparity_range=(True, 1.0)), "disparity_range"),
        (dict(disparity_range=(-math.inf, 1.0)), "disparity_range"),
        (dict(lambdas=(1e300, 0.0)), "lambdas"),
        (dict(lambdas=(1.0, math.inf)), "lambdas"),
        (dict(lambdas=("1", "0")), "lambdas"),
        (dict(layer_source=None), "layer_source"),
        (dict(layer_source="VIEWS"), "layer_source"),
        (dict(pad=10**6), "pad"),
        (dict(pad=2.0), "pad"),
        (dict(max_block_bytes=2**60), "max_block_bytes"),
        (dict(workers=10**6), "workers"),
        (dict(aperture_shape="polygon", blades=10**9), "blades"),
        (dict(aperture_shape="polygon", blades=True), "blades"),
        (dict(rotation="0"), "rotation"),
        (dict(rotation=math.nan), "rotation"),
    ],
)
def test_parameters_are_bounded_and_named(kw, name):
    with pytest.raises(ValueError, match=name):
        fdl.FDLParams(**kw)


@pytest.mark.parametrize(
    "kw, source",
    [(dict(layers=(0.0, 1e6)), "layers"), (dict(disparity_range=(-1e9, 1e9)), "disparity_range")],
)
def test_layers_that_leave_the_image_are_refused(kw, source):
    lf = lfbench.LightField(np.zeros((3, 3, 16, 16, 3), np.float32))
    with pytest.raises(ValueError, match=rf"fdl: {source} .* more than the 16x16 image"):
        lfbench.refocus(lf, "fdl", focus=0.0, aperture=1.0, **kw)
    far = lfbench.LightField(np.zeros((3, 3, 16, 16, 3), np.float32), disparity=np.full((16, 16), 40.0, np.float32))
    with pytest.raises(ValueError, match="the request's disparity"):
        fdl.layer_disparities(far, fdl.FDLParams(layer_source="disparity"), far.centre_disparity)


def test_calibrated_layers_that_leave_the_image_are_refused():
    """Black views leave the calibration's layers at their start, linspace(0, 10) px at the farthest view:
    more than an 8x8 image.  The same rule as for layers given by the caller."""
    lf = lfbench.LightField(np.zeros((3, 3, 8, 8, 3), np.float32))
    with pytest.raises(ValueError, match=r"fdl: the calibration from the views \[0.0, 10.0\] .* more than the 8x8 image"):
        lfbench.refocus(lf, "fdl", focus=0.0, aperture=1.0)


def test_build_inputs_are_checked():
    views = np.zeros((3, 3, 8, 8, 3), np.float32)
    coords = lfbench.LightField(views).view_coords
    p = fdl.FDLParams()
    bad = views.copy()
    bad[1, 1, 2, 2, 0] = np.nan
    for args, match in [
        ((bad, coords, [0.0]), "views contain NaN"),
        ((views[0], coords, [0.0]), r"views must have shape \(S, T, H, W, C\)"),
        ((views, coords[:2], [0.0]), "view_coords"),
        ((views, coords, []), "disparities"),
        ((views, coords, [0.0, np.inf]), "disparities"),
        ((views, coords, np.zeros(fdl.MAX_LAYERS + 1)), "disparities"),
    ]:
        with pytest.raises(ValueError, match=match):
            fdl.build_layers(*args, p)
    state = fdl.build_layers(views, coords, [0.0], p)
    for kw, match in [(dict(focus=math.nan, radius=1.0, centre=(1, 1)), "focus"),
                      (dict(focus=0.0, radius=-1.0, centre=(1, 1)), "radius"),
                      (dict(focus=0.0, radius=1.0, centre=(1, math.inf)), "centre")]:
        with pytest.raises(ValueError, match=match):
            fdl.render_layers(state, **kw)


def test_memory_is_checked_before_anything_is_allocated(monkeypatch):
    """working_memory_bytes against the available memory, before the spectra exist."""
    lf = lfbench.LightField(np.random.default_rng(0).random((5, 5, 64, 64, 3)).astype(np.float32))
    p = fdl.FDLParams(disparity_range=(-1.0, 1.0))
    need = fdl.working_memory_bytes(5, 5, 64, 64, 20, 3, p)
    monkeypatch.setattr(memory, "available_bytes", lambda: need - 1)
    tracemalloc.start()
    try:
        with pytest.raises(ValueError, match=r"fdl: 20 layers .* need about .* GiB of working memory"):
            lfbench.refocus(lf, "fdl", focus=0.0, aperture=1.0, disparity_range=(-1.0, 1.0))
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < need / 20, (peak, need)
    monkeypatch.setattr(memory, "available_bytes", lambda: need)
    assert lfbench.refocus(lf, "fdl", focus=0.0, aperture=1.0, disparity_range=(-1.0, 1.0)).shape == (64, 64, 3)


def test_calibration_checks_the_builds_memory_first(monkeypatch):
    """The calibration needs less than the build after it, whose estimate it checks before its own spectra exist."""
    lf = lfbench.LightField(np.random.default_rng(0).random((5, 5, 64, 64, 3)).astype(np.float32))
    need = fdl.working_memory_bytes(5, 5, 64, 64, 20, 3, fdl.FDLParams())
    monkeypatch.setattr(memory, "available_bytes", lambda: need - 1)
    tracemalloc.start()
    try:
        with pytest.raises(ValueError, match=r"fdl: 20 layers .* need about .* GiB of working memory"):
            fdl.calibrate_layers(lf.views, lf.view_coords, fdl.FDLParams())
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < need / 20, (peak, need)


def test_aperture_rasters_are_bounded():
    with pytest.raises(ValueError, match="samples wide"):
        Aperture().coverage(1e6)
    for bad in (math.nan, -1.0, "2", True):
        with pytest.raises(ValueError, match="radius"):
            Aperture().kernel(bad)
    with pytest.raises(ValueError, match="supersample"):
        Aperture().coverage(2.0, supersample=0)


# ------------------------------------------------------------- the smallest block
@pytest.mark.parametrize("kw, block", [
    (dict(), "128 frequencies of the calibration's fit"),  # calibrated layers
    (dict(disparity_range=(-1.0, 1.0)), "one row of the half spectrum (33 frequencies) per worker of the solve"),
    (dict(layers=(0.0,)), "one view padded to 64x64 px and transformed"),  # one layer: the FFT's view is largest
])
def test_a_block_below_the_smallest_is_refused_before_any_work(kw, block, monkeypatch):
    """max_block_bytes below FDL's smallest block (memory.min_block_bytes) is one ValueError at the start of
    prepare, naming the bound and the block that sets it; at the bound the render is the one of large blocks.

    The 5x5 views of 32^2 (frame 64 x 64, 33 columns of the half spectrum): one row per worker of the solve
    with 20 layers (2 x 33 x 10200 bytes) is more than one padded view (99840 bytes), which is more than a
    row with one layer; the calibration's 128 frequencies (128 x 33600 bytes) are the most.  At the bound the
    blocked render equals the one of the default 256 MiB blocks."""
    from lfbench.evaluate.bench import two_plane_lightfield

    lf = two_plane_lightfield(5, 32)
    p = fdl.FDLParams(**kw)
    coords = lf.view_coords.reshape(-1, 2)
    gram = gram_of(coords - coords.mean(axis=0), 5, 5)
    assert gram == "real"
    need, why = fdl.min_block_bytes(lf.views.shape, len(p.layers or ()) or p.n_layers, p, gram, calibrates=not kw)
    assert why == block
    with monkeypatch.context() as m:
        def no_work(*args, **kwargs):
            raise AssertionError("work began before max_block_bytes was checked")

        m.setattr(fdl, "layer_disparities", no_work)
        m.setattr(fdl, "build_layers", no_work)
        for small in (1, 1000, need - 1):
            with pytest.raises(ValueError, match=rf"^fdl: max_block_bytes={small} is below {need}, the smallest "
                                                 rf"block .*: {re.escape(block)} .*; pass max_block_bytes >= {need}$"):
                lfbench.refocus(lf, "fdl", focus=0.5, aperture=1.0, max_block_bytes=small, **kw)
    fdl.check_blocks(lf, dataclasses.replace(p, max_block_bytes=need))  # the bound itself is accepted
    if kw:  # (the calibration, seconds long, blocks only its numpy reference: not run twice here)
        got = lfbench.refocus(lf, "fdl", focus=0.5, aperture=1.0, max_block_bytes=need, **kw)
        expected = lfbench.refocus(lf, "fdl", focus=0.5, aperture=1.0, **kw)
        assert np.abs(got - expected).max() <= 1e-5 * np.abs(expected).max()


def test_build_and_calibration_called_directly_check_the_smallest_block():
    lf = lfbench.LightField(np.random.default_rng(0).random((3, 3, 16, 16, 3)).astype(np.float32))
    small = fdl.FDLParams(max_block_bytes=1000)
    with pytest.raises(ValueError, match=r"^fdl: max_block_bytes=1000 is below \d+, .* per worker of the solve"):
        fdl.build_layers(lf.views, lf.view_coords, np.linspace(-1, 1, 8), small)
    with pytest.raises(ValueError, match=r"^fdl: max_block_bytes=1000 is below \d+, .* calibration's fit"):
        fdl.calibrate_layers(lf.views, lf.view_coords, small)
