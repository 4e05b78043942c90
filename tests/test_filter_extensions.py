"""The spatio-angular filter beyond the paper's protocol, against analytic answers: a tilted focal plane (the
plane stack, lfbench.ops.tilt), an aperture wider than the grid, rho_A < 1, and the ring and mask apertures.

The scenes are exact: a textured plane (a sum of sinusoids, evaluated where each view sees it), so the
answer for a fronto-parallel plane is the centre view convolved with the CoC kernel ``A(-u / Delta)`` of
radius rho_A |Delta| (Eq. 6), rasterised by :meth:`lfbench.Aperture.kernel` at 16 sub-samples.

Tolerances (:data:`FLOOR_DB`) are the filter's own error on the same plane within the grid through the
disk, measured: 67.2 / 68.2 dB at whole-pixel shifts (rho_A 2.5 / 2, d_F = -2; the CoC's edge rasterised
at the filter's 4 sub-samples against the reference's 16) and 58.4 / 50.7 dB at a fractional one (d_F =
1.2; the bilinear read of each copy), each less a margin: 55 and 48 dB.  The unblurred centre view scores
18-40 dB against these answers, a filter that leaves the CoC beyond the grid empty 35 dB.
"""

from __future__ import annotations

import dataclasses
import warnings

import cv2
import numpy as np
import pytest

import lfbench
from lfbench.core.rules import in_focus_threshold
from lfbench.ops.aperture import Aperture
from lfbench.ops.tilt import PlaneStack, focal_planes, plane_crops, refocus_on_planes, stack_margin
from lfbench.refocusing.registry import METHODS
from lfbench.refocusing.request import make_request, run_method
from lfbench_methods.spatio_angular.kernels import view_kernels
from lfbench_methods.spatio_angular.lfrefocus import refocus_with
from lfbench_methods.spatio_angular.shift import views_in_aperture
from tests.test_methods_spatio_angular import two_planes

FILTERS = ("spatio_angular", "spatio_angular_ms")
FLOOR_DB = {"whole-px": 55.0, "fractional": 48.0}
MARGIN = 12  # px left out at the border: the edge policy's replicated pixels are no part of the analytic answer


def texture(y, x):
    """A smooth colour texture at centred coordinates (y down, x right), px."""
    return np.stack([0.5 + 0.25 * np.sin(2 * np.pi * (0.063 * y + 0.041 * x)) + 0.15 * np.cos(2 * np.pi * (0.021 * y - 0.077 * x)),
                     0.5 + 0.3 * np.cos(2 * np.pi * (0.072 * x + 0.013 * y)),
                     0.5 + 0.3 * np.sin(2 * np.pi * (0.047 * y - 0.029 * x) + 1.0)], -1).astype(np.float32)


def plane_lf(S=5, H=64, W=64, d0=0.0, gx=0.0, gy=0.0):
    """A textured plane of disparity ``d(x, y) = d0 + gx x + gy y`` (centre-view position, px), exactly.

    View o shows at pixel p the centre's point k0 with ``p = k0 - o d(k0)``, linear in k0: the 2x2
    system is solved per pixel and the texture evaluated there (no resampling).
    """
    c = (S - 1) // 2
    PY, PX = np.meshgrid(np.arange(H) + 0.5 - H / 2, np.arange(W) + 0.5 - W / 2, indexing="ij")
    views = np.empty((S, S, H, W, 3), np.float32)
    disp = np.empty((S, S, H, W), np.float32)
    for i in range(S):
        for j in range(S):
            oy, ox = i - c, j - c
            inv = np.linalg.inv(np.array([[1 - oy * gy, -oy * gx], [-ox * gy, 1 - ox * gx]]))
            k0 = np.stack([PY + oy * d0, PX + ox * d0], -1) @ inv.T
            views[i, j] = texture(k0[..., 0], k0[..., 1])
            disp[i, j] = d0 + gx * k0[..., 1] + gy * k0[..., 0]
    return lfbench.LightField.from_arrays(views, disparity=disp)


def coc_blurred(H, W, delta, radius, shape=Aperture(), pad=24):
    """The analytic answer for a fronto-parallel plane: the texture convolved with the CoC ``A(-u / Delta)``."""
    PY, PX = np.meshgrid(np.arange(-pad, H + pad) + 0.5 - H / 2, np.arange(-pad, W + pad) + 0.5 - W / 2, indexing="ij")
    psf = shape.kernel(radius, supersample=16)  # A(v / r), rows down
    psf = psf[::-1, ::-1] if delta > 0 else psf  # copies at k0 - Delta a: point-reflected in front
    # filter2D correlates: out(x) = sum k(u) T(x + u) with k(u) = psf(-u)
    out = cv2.filter2D(texture(PY, PX), -1, np.ascontiguousarray(psf[::-1, ::-1]).astype(np.float32),
                       borderType=cv2.BORDER_REFLECT)
    return out[pad:pad + H, pad:pad + W]


def psnr(a, b, m=MARGIN):
    a, b = np.asarray(a, np.float64)[m:-m, m:-m], np.asarray(b, np.float64)[m:-m, m:-m]
    return 10 * np.log10(1.0 / np.mean((a - b) ** 2))


def run(lf, name, params=None, **kw):
    """``name`` on a request it is asked to serve with the tilt and wide-aperture features declared."""
    spec = dataclasses.replace(METHODS.get(name), features=frozenset({"tilt", "wide_aperture"}))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", lfbench.FocusOutsideRangeWarning)
        request = make_request(lf, spec, **kw)
    return run_method(spec, lf, request, spec.make_params(**(params or {}))).image, request


# ------------------------------------------------------------------ the plane stack (lfbench.ops.tilt)
def test_planes_and_strips_of_a_tilt_along_x():
    # d_F = 0.05 x on 64 columns: [lo, hi] spans 63 * 0.05 = 3.15; rho_A = 2 gives the band t = 1/4,
    # so K = ceil(3.15 / 0.25) + 1 = 14 planes, s = 3.15 / 13, and column l sits at u = 13 l / 63.
    fmap = lfbench.core.rules.focus_plane(0.0, (0.05, 0.0), (40, 64))
    planes = focal_planes(fmap, 2.0)
    assert len(planes) == 14 and np.allclose(np.diff(planes), 3.15 / 13, atol=1e-6)
    assert np.diff(planes).max() <= in_focus_threshold(2.0) < 3.15 / 12  # one plane fewer would not do
    stack = PlaneStack.of(fmap, 2.0)
    for k in range(14):
        # plane k weighs the columns with |13 l - 63 k| < 63, on every row: one strip across the image
        cols = [n for n in range(64) if abs(13 * n - 63 * k) < 63]
        assert stack.boxes(k) == [(0, 40, cols[0], cols[-1] + 1)]
        assert np.allclose(stack.weight(k)[:, cols], np.clip(1 - np.abs(13 * np.array(cols) / 63 - k), 0, 1), atol=1e-5)


def test_plane_weights_blend_to_the_focus_map():
    fmap = lfbench.core.rules.focus_plane(0.4, (0.03, -0.045), (50, 70))
    stack = PlaneStack.of(fmap, 1.5)
    w = np.stack([stack.weight(k) for k in range(len(stack.planes))])
    assert np.allclose(w.sum(0), 1, atol=1e-12) and (w >= 0).all()
    assert np.allclose(np.tensordot(stack.planes, w, axes=1), fmap, atol=1e-5)  # linear in d_F: sum w_k d_k = d_F(p)
    assert (np.abs(fmap[None] - stack.planes[:, None, None])[w > 0] <= in_focus_threshold(1.5) + 1e-6).all()
    for k in range(len(stack.planes)):  # disjoint boxes holding every pixel of non-zero weight
        cover = np.zeros(fmap.shape, int)
        for r0, r1, c0, c1 in stack.boxes(k, block=16):
            cover[r0:r1, c0:c1] += 1
        assert cover.max() == 1 and (cover[w[k] > 0] == 1).all()
    assert len(focal_planes(np.full((4, 4), 0.7), 2.0)) == 1


def test_stack_margin_keeps_each_strip_the_flat_refocus():
    # two planes with an occluding edge: every bin's mean disparity is the same on any crop, so a strip
    # refocused on its crop equals the whole image's flat refocus there if the margin covers every read
    lf = two_planes(S=5, H=64, d_near=0.8, d_far=-0.6)
    spec = METHODS.get("spatio_angular")
    params = spec.make_params()
    D = np.asarray(lf.centre_disparity, np.float64)
    req = dataclasses.replace(make_request(lf, spec, focus=0.1, aperture=2.0), tilt=(0.02, 0.0))
    stack = PlaneStack.of(req.focus_map(lf.image_shape), 2.0)
    reach = lambda f, dm: stack_margin(2.0, f, dm, 2.0)  # noqa: E731
    checked = 0
    for k in range(len(stack.planes)):
        flat_req = dataclasses.replace(req, focus=float(stack.planes[k]), tilt=(0.0, 0.0))
        whole = refocus_with(lf, flat_req, params, Aperture())
        for (r0, r1, c0, c1), crop in plane_crops(stack, k, D, reach):
            sub = dataclasses.replace(flat_req, disparity=D[crop[0]:crop[1], crop[2]:crop[3]])
            part = refocus_with(lfbench.ops.tilt.crop_lightfield(lf, crop), sub, params, Aperture())
            got = part[r0 - crop[0]:r1 - crop[0], c0 - crop[2]:c1 - crop[2]]
            assert np.abs(got - whole[r0:r1, c0:c1]).max() < 1e-6
            checked += 1
    assert checked == len(stack.planes) > 3


def test_untilted_stack_is_the_flat_refocus_exactly():
    lf = two_planes(S=5, H=48)
    spec = METHODS.get("spatio_angular")
    params = spec.make_params()
    req = make_request(lf, spec, focus=0.3, aperture=2.0)
    flat = refocus_with(lf, req, params, Aperture())
    assert np.array_equal(lfbench.refocus(lf, "spatio_angular", focus=0.3, aperture=2.0, tilt=(0.0, 0.0)), flat)
    stacked = refocus_on_planes(lf, req, lambda l, r: refocus_with(l, r, params, Aperture()),
                                lambda f, dm: stack_margin(2.0, f, dm, 2.0))
    assert np.array_equal(stacked, flat)
    stack = PlaneStack.of(req.focus_map(lf.image_shape), 2.0)  # a flat map: one plane of weight 1 everywhere
    assert len(stack.planes) == 1 and stack.boxes(0) == [(0, 48, 0, 48)] and (stack.weight(0) == 1).all()


# ------------------------------------------------------------------ a tilted focal plane
@pytest.mark.parametrize("name", FILTERS)
@pytest.mark.parametrize("tilt", [(0.09, 0.0), (0.06, -0.05)], ids=["x", "diagonal"])
def test_tilted_request_reproduces_a_tilted_plane(name, tilt):
    lf = plane_lf(5, 64, 64, 0.2, *tilt)
    tilted, _ = run(lf, name, focus=0.2, aperture=2.0, tilt=tilt)
    flat, _ = run(lf, name, focus=0.2, aperture=2.0)
    assert psnr(tilted, lf.centre, 1) > 50  # in focus everywhere: the centre view (measured 61.0, 66.6 dB)
    assert psnr(flat, lf.centre, 1) < 35  # the flat plane blurs all but a band of it (24.2, 25.7 dB)


def test_tilted_request_on_a_fronto_parallel_plane_blurs_by_column():
    # a plane at d = 0 refocused on d_F = 0.08 x: column x is blurred by the disk of radius rho_A |0.08 x|
    lf = plane_lf(5, 48, 64, 0.0)
    img, req = run(lf, "spatio_angular", focus=0.0, aperture=2.0, tilt=(0.08, 0.0))
    fmap = req.focus_map(lf.image_shape)[0]
    ref = np.empty_like(img)
    for l, dF in enumerate(fmap):
        r = 2.0 * abs(float(dF))
        ref[:, l] = lf.centre[:, l] if r <= 0.5 else coc_blurred(48, 64, -float(dF), r)[:, l]
    assert psnr(img, ref) > 45  # two CoC radii within 1/2 px blended, against the exact one (measured 53.0 dB)
    assert psnr(img, lf.centre) < 35  # 32.2 dB


# ------------------------------------------------------------------ wider than the grid, and rho_A < 1
def grid_offsets(n: int) -> np.ndarray:
    """(n^2, 2) offsets of an n x n grid around its centre view."""
    c = np.arange(n) - (n - 1) // 2
    return np.stack(np.meshgrid(c, c, indexing="ij"), -1).reshape(-1, 2).astype(float)


def tiled_kernels(offs, delta, rho, shape, grid=None):
    """The kernels of one bin moved to their copies (at -o Delta, whole pixels for an integer Delta) and added,
    on the raster of ``shape.coverage(rho |Delta|, supersample=4)`` (the same sub-samples), and their total."""
    ks = view_kernels(offs, delta, rho, shape, grid=grid)
    h = int(np.ceil(rho * abs(delta)))
    total = np.zeros((2 * (h + ks.half) + 1,) * 2)
    for o, k in zip(offs, ks.kernels):
        if k is not None:
            y, x = h + ks.half - np.asarray(o * delta, int) - k.shape[0] // 2
            total[y:y + k.shape[0], x:x + k.shape[1]] += k
    return total[ks.half:ks.half + 2 * h + 1, ks.half:ks.half + 2 * h + 1], total.sum()


def test_kernels_past_the_grid_tile_the_whole_coc():
    # 5x5 views, rho_A = 1.5 x the reach 2.5: the kernels of one bin sum to 1 and add up to the CoC disk's
    # raster on the same sub-samples; without the border views' extended cells only a square of it
    rho, delta = 3.75, 3.0
    disk = Aperture().coverage(rho * delta, supersample=4)
    for grid, covers in ((((-2.0, -2.0), (2.0, 2.0)), True), (None, False)):
        got, total = tiled_kernels(grid_offsets(5), delta, rho, Aperture(), grid)
        assert abs(total - 1) < 1e-9
        assert (np.abs(got - disk / disk.sum()).max() < 1e-9) == covers


@pytest.mark.parametrize("shape,rho,n", [
    (Aperture("ring", inner=0.44), 3.5, 7),  # hole radius 1.54: the cell of (0, +-2) has its corners in the ring
    (Aperture("mask", mask=np.pad(np.tri(7) * np.linspace(0.2, 1, 7), 1)), 2.5, 5),  # grey, asymmetric
], ids=["ring", "mask"])
def test_kernels_of_any_aperture_tile_its_coc(shape, rho, n):
    for delta in (4.0, -3.0):
        cov = shape.coverage(rho * abs(delta), supersample=4)
        cov = cov[::-1, ::-1] if delta > 0 else cov  # the copies fill k0 - Delta A
        got, total = tiled_kernels(grid_offsets(n), delta, rho, shape)
        assert abs(total - 1) < 1e-9 and np.abs(got - cov / cov.sum()).max() < 1e-9


@pytest.mark.parametrize("name", FILTERS)
@pytest.mark.parametrize("focus,floor", [(-2.0, "whole-px"), (1.2, "fractional")], ids=["whole-px", "fractional"])
def test_aperture_wider_than_the_grid_blurs_by_the_whole_coc(name, focus, floor):
    lf = plane_lf(5, 64, 64, 0.0)
    rho = 1.5 * lfbench.core.rules.aperture_reach(lf.view_offsets())
    img, _ = run(lf, name, focus=focus, aperture=rho)
    ref = coc_blurred(64, 64, -focus, rho * abs(focus))
    assert psnr(img, ref) > FLOOR_DB[floor]  # measured 81.6 and 60.5 dB
    assert psnr(lf.centre, ref) < 30


# measured 66.4, 66.9, 44.4 and 66.9 dB; the multi-scale filter at rho_A = 0.4 blurs its 2.8 px CoC at
# pyramid level 1, where the splat and the upsampling soften the rim over ~2 px (lfbench_methods.spatio_angular.multiscale)
@pytest.mark.parametrize("name,focus,rho,floor_db", [
    ("spatio_angular", 8.0, 0.4, FLOOR_DB["whole-px"]), ("spatio_angular", -3.0, 0.8, FLOOR_DB["whole-px"]),
    ("spatio_angular_ms", 7.0, 0.4, 40.0), ("spatio_angular_ms", -3.0, 0.8, FLOOR_DB["whole-px"]),
])
def test_small_aperture_blurs_by_the_coc(name, focus, rho, floor_db):
    lf = plane_lf(5, 64, 64, 0.0)
    img, req = run(lf, name, focus=focus, aperture=rho)
    if rho < 0.5:  # the centre view's cell holds the whole aperture: a single-image bokeh
        assert len(views_in_aperture(req, Aperture())) == 1
    ref = coc_blurred(64, 64, -focus, rho * abs(focus))
    assert psnr(img, ref) > floor_db and psnr(lf.centre, ref) < 40


# ------------------------------------------------------------------ ring and mask apertures
@pytest.mark.parametrize("focus,floor", [(-2.0, "whole-px"), (1.2, "fractional")], ids=["whole-px", "fractional"])
def test_ring_aperture_blurs_by_the_ring(focus, floor):
    lf = plane_lf(5, 64, 64, 0.0)
    img, _ = run(lf, "spatio_angular", params=dict(aperture_shape="ring", inner=0.5), focus=focus, aperture=2.0)
    ring = Aperture("ring", inner=0.5)
    ref = coc_blurred(64, 64, -focus, 2.0 * abs(focus), ring)
    assert psnr(img, ref) > FLOOR_DB[floor]  # measured 61.7 and 50.4 dB
    assert psnr(img, coc_blurred(64, 64, -focus, 2.0 * abs(focus))) < psnr(img, ref) - 6  # not the disk (40.4 dB at 1.2)


def test_mask_aperture_weighs_by_its_transmittance():
    # a non-convex mask with a half-transmitting arm, off-centre: the CoC is it, point-reflected in front
    m = np.zeros((9, 9))
    m[1:8, 1:3] = 1.0
    m[6:8, 1:8] = 0.5
    shape = Aperture("mask", mask=m)
    lf = plane_lf(5, 64, 64, 0.0)
    spec = METHODS.get("spatio_angular")
    for focus in (-3.0, 3.0):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", lfbench.FocusOutsideRangeWarning)
            req = make_request(lf, spec, focus=focus, aperture=2.0)
        img = refocus_with(lf, req, spec.make_params(), shape)
        ref = coc_blurred(64, 64, -focus, 2.0 * abs(focus), shape)
        assert psnr(img, ref) > FLOOR_DB["fractional"]  # measured 51.5 dB: the mask's many pixel edges rasterised
        assert psnr(img, coc_blurred(64, 64, focus, 2.0 * abs(focus), shape)) < psnr(img, ref) - 10  # reflected


@pytest.mark.parametrize("name", ["sibr", "sibr_scatter"])
def test_single_image_bokeh_fills_an_aperture_past_the_grid(name):
    """The single-image methods read the centre view alone, so an aperture past the grid is a CoC like any
    other (they declare ``wide_aperture``): the plane's blur by the whole CoC, to the accuracy of each
    method's own disk (SIBR's pyramid level, the scatter renderer's soft rim)."""
    assert "wide_aperture" in METHODS.get(name).features
    lf = plane_lf(5, 64, 64, 0.0)
    rho = 1.5 * lfbench.core.rules.aperture_reach(lf.view_offsets())
    with pytest.warns(lfbench.FocusOutsideRangeWarning):  # the plane is at d = 0
        img = lfbench.refocus(lf, name, focus=-1.0, aperture=rho)
    ref = coc_blurred(64, 64, 1.0, rho * 1.0)
    assert psnr(img, ref) > 50 and psnr(lf.centre, ref) < 30  # measured 62.0 and 63.0 dB (the centre view: 23.9)
