"""Numerical stability of every method: float32 against a reference, apertures that hold one view, bad values.

1. **float32 against a reference** (relative: ``max |a - b| / max |b| <= 1e-4``) on small analytic light
   fields (3x3 views of 40 px: a slanted plane with every disparity bin occupied, and a square in front of a
   background, lfbench.evaluate.bench), at a fractional focus (every shift interpolates).  A LightField
   stores its views as float32 and every method's numpy path casts float64 views to float32 on entry
   (fed float64 views past that store, their images come out bit for bit the same), except slfr's, which
   keeps part of its work in float64 then.  So "the reference path in float64" is, per method:

   * ``sas`` (numpy and Dr.Jit backends), and ``synth_sas`` at density 1 (no lattice position between the
     views: shift-and-sum of the input views): Eq. 9 + mean written here in float64 (bilinear, edge border),
     independent of lfbench.ops.shift (``vs-float64-eq9``);
   * ``slfr``, ``slfr_gt``: their numpy path (``LFBENCH_JIT=0``) on float64 views and disparity
     (``vs-numpy-ref-float64-views``; checked to differ from the same path on float32 views);
   * every other method: its numpy reference path (``LFBENCH_JIT=0``; float32 inside,
     ``vs-numpy-ref``), and for the Dr.Jit backends the numpy backend on that path.

2. **An aperture that holds one view** (rho_A below half a view step): what each method defines.
   Shift-and-sum (``sas``; ``synth_sas`` below one lattice step) averages the views inside the aperture:
   the centre view itself.  The filters (``sibr``, ``spatio_angular*``) blur each pixel by its circle of
   confusion rho_A |d - d_F| (Eq. 6): where every pixel is in focus (Eq. 8, at most half a pixel) the
   centre view, and elsewhere the centre view at every in-focus pixel away from defocused ones.  ``slfr``
   super-resolves from its 3x3 views whatever rho_A; rho_A enters its bokeh only, which is the centre view
   when every CoC is at most half a pixel, so its image no longer depends on rho_A there.  FDL's aperture is
   continuous (Eq. 4): its image tends to the model's pinhole view as rho_A -> 0, quadratically (the
   aperture's transform is 1 - O(rho_A^2)), not to the input centre view.  The thin-lens reference of such
   an aperture matches the pinhole centre view within the renderer's measured two-seed noise floors
   (``render``).

3. **Bad values**: NaN/Inf in views or disparity maps is one ValueError naming the argument, the view, the
   pixel and the value, before any work; a disparity whose circle of confusion leaves the image is refused
   naming its farthest pixel and value; finite extreme disparities give a finite image or a clear error.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import re
import warnings

import numpy as np
import pytest

import lfbench
from lfbench.evaluate.bench import ramp_lightfield, two_plane_lightfield
from lfbench.ops import drjit_sum
from lfbench.refocusing.registry import METHODS
from lfbench.refocusing.request import MethodError, make_request, run_method

REL_TOL = 1e-4
FOCUS = 0.41  # px per view step: fractional, so that every shift interpolates
APERTURE = 1.5  # the whole 3x3 grid, corners included
DRJIT = any(v == "ok" for v in drjit_sum.variants().values())
needs_drjit = pytest.mark.skipif(not DRJIT, reason="no Dr.Jit backend works here")
_FIELDS: dict = {}


def field(name: str) -> lfbench.LightField:
    """One of the small analytic light fields, made once."""
    if name not in _FIELDS:
        make = {"ramp": ramp_lightfield, "two_plane": two_plane_lightfield}[name]
        _FIELDS[name] = make(3, 40)
    return _FIELDS[name]


def rel_diff(a, b) -> float:
    return float(np.abs(np.asarray(a, np.float64) - b).max() / np.abs(b).max())


# ------------------------------------------------------------------ references
def shift64(img: np.ndarray, dy: float, dx: float) -> np.ndarray:
    """Eq. 9's ``J(k, l) = I(k + dy, l + dx)`` in float64: bilinear, samples outside take the nearest edge pixel."""
    def taps(n: int, offset: float):
        p = np.arange(n) + offset
        p0 = np.floor(p)
        return np.clip(p0, 0, n - 1).astype(int), np.clip(p0 + 1, 0, n - 1).astype(int), p - p0

    img = np.asarray(img, np.float64)
    ya, yb, fy = taps(img.shape[0], dy)
    xa, xb, fx = taps(img.shape[1], dx)
    rows = img[ya] * (1 - fy)[:, None, None] + img[yb] * fy[:, None, None]
    return rows[:, xa] * (1 - fx)[None, :, None] + rows[:, xb] * fx[None, :, None]


def sas64(lf: lfbench.LightField, focus: float, aperture: float) -> np.ndarray:
    """Shift-and-sum in float64: the mean over the views whose position lies in the disk of radius rho_A."""
    o = lf.view_offsets()
    inside = np.hypot(o[..., 0], o[..., 1]) <= aperture + 1e-9
    acc = np.zeros((*lf.image_shape, 3))
    for i, j in np.argwhere(inside):
        acc += shift64(lf.views[i, j], -o[i, j, 0] * focus, -o[i, j, 1] * focus)
    return acc / inside.sum()


def with_float64_views(lf: lfbench.LightField) -> lfbench.LightField:
    """`lf` with its views in float64 (set past the constructor, which stores float32)."""
    lf64 = copy.copy(lf)
    lf64.views = lf.views.astype(np.float64)
    return lf64


def run(method: str, lf, params: dict, *, monkeypatch, float64=False, jit=True):
    """The method's image at FOCUS and APERTURE through :func:`run_method`: compiled, or on the numpy references
    (``jit=False``), on the views and disparity in float64 with ``float64``."""
    spec = METHODS.get(method)
    p = spec.make_params(**params)
    req = make_request(lf, spec, focus=FOCUS, aperture=APERTURE)
    if float64:
        lf = with_float64_views(lf)
        if req.disparity is not None:
            req = dataclasses.replace(req, disparity=req.disparity.astype(np.float64))
    with monkeypatch.context() as m:
        if jit:
            m.delenv("LFBENCH_JIT", raising=False)
        else:
            m.setenv("LFBENCH_JIT", "0")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return run_method(spec, lf, req, p).image


DR = {"backend": "drjit", "mask_interpolation": "nearest"}
CASES = [  # (method, params, reference); reference: "float64-eq9", "numpy-ref", "numpy-ref-float64-views"
    ("sas", {}, "float64-eq9"),
    ("sas", {"backend": "drjit"}, "float64-eq9"),
    ("synth_sas", {"density": 1}, "float64-eq9"),  # no lattice between the views: shift-and-sum of the input views
    ("synth_sas", {"density": 2}, "numpy-ref"),
    ("fdl", {}, "numpy-ref"),
    ("fdl_tuned", {}, "numpy-ref"),
    ("slfr", {}, "numpy-ref-float64-views"),
    ("slfr_gt", {}, "numpy-ref-float64-views"),
    ("sibr", {}, "numpy-ref"),
    ("sibr_paper", {}, "numpy-ref"),
    ("sibr_scatter", {}, "numpy-ref"),
    ("spatio_angular_pyramid", {}, "numpy-ref"),
    ("spatio_angular_paper", {}, "numpy-ref"),
    ("spatio_angular_paper_ms", {}, "numpy-ref"),
    ("spatio_angular", {}, "numpy-ref"),
    ("spatio_angular_matting", {}, "numpy-ref"),
    ("spatio_angular.binary_alpha", {}, "numpy-ref"),
    ("spatio_angular.one_denominator", {}, "numpy-ref"),
    ("spatio_angular.centre_masks", {}, "numpy-ref"),
    ("spatio_angular.nearest_read", {}, "numpy-ref"),
    ("spatio_angular", DR, "numpy-ref"),
    ("spatio_angular_ms", {"max_cell_px": 0.6}, "numpy-ref"),  # bins on levels 1 and 2 (3 px keeps all on 0)
    ("spatio_angular_ms", {"max_cell_px": 0.6, **DR}, "numpy-ref"),
]
SLOW_REFERENCE = {"fdl"}  # its calibration's numpy reference takes ~9 s: one field only
# slfr's 10 steepest-descent steps: the bilateral-TV term's sign() (dead zone 1e-3 gray levels) flips where the
# compiled separable operators and the numpy warps round apart, and each flip moves pixels by a full BTV step;
# the difference grows with the steps (slfr_gt here: 2.4e-7 after 1, 1.1e-5 after 4, 1.35e-4 after 10,
# 2.6e-4 after 20; 3.2e-7 with the BTV term off), the same on 1 to 8 threads.
XFAIL = {(method, "ramp"): pytest.mark.xfail(
    strict=True, raises=AssertionError,
    reason=f"float32 rounding amplified by the BTV sign() over 10 steps: measured max rel. difference {measured} "
           "against the numpy reference (ramp field, d_F = 0.41, rho_A = 1.5)")
    for method, measured in (("slfr", "1.06e-4"), ("slfr_gt", "1.35e-4"))}


def _case_params():
    out = []
    for method, params, reference in CASES:
        marks = [needs_drjit] if params.get("backend") == "drjit" else []
        variant = "drjit" if params.get("backend") == "drjit" else "numpy" if method == "sas" else "compiled"
        for name in ("ramp",) if method in SLOW_REFERENCE else ("ramp", "two_plane"):
            extra = [XFAIL[method, name]] if (method, name) in XFAIL else []
            out.append(pytest.param(method, params, reference, name, marks=marks + extra,
                                    id=f"{method}-{variant}-vs-{reference}-{name}"))
    return out


def test_every_builtin_method_has_a_reference_case():
    builtin = {s.name for s in METHODS.specs() if s.source.startswith("builtin")}
    assert builtin and builtin <= {c[0] for c in CASES}


@pytest.mark.parametrize("method, params, reference, name", _case_params())
def test_float32_result_agrees_with_its_reference(method, params, reference, name, monkeypatch):
    lf = field(name)
    got = run(method, lf, params, monkeypatch=monkeypatch)
    if reference == "float64-eq9":
        want = sas64(lf, FOCUS, APERTURE)
    else:
        ref_params = {**params, "backend": "numpy"} if params.get("backend") == "drjit" else params
        float64 = reference == "numpy-ref-float64-views"
        want = run(method, lf, ref_params, float64=float64, jit=False, monkeypatch=monkeypatch)
        if float64:  # float64 reaches this path: not the float32 run under another name
            assert not np.array_equal(want, run(method, lf, ref_params, jit=False, monkeypatch=monkeypatch))
    assert got.dtype == np.float32 and np.isfinite(got).all()
    assert np.abs(want).max() > 0.1  # not an empty image on both paths
    assert rel_diff(got, want) <= REL_TOL


def test_the_float64_shift_is_eq9():
    """The reference itself: a whole-pixel shift moves the image, half a pixel averages two neighbours."""
    img = np.random.default_rng(0).random((6, 7, 3))
    assert np.array_equal(shift64(img, 2, -1)[:4, 1:], img[2:, :6])
    np.testing.assert_allclose(shift64(img, 0, 0.5)[:, :6], (img[:, :6] + img[:, 1:]) / 2, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(shift64(img, -3, 0)[:3], np.broadcast_to(img[0], (3, 7, 3)))  # edge border


# ------------------------------------------------------------------ an aperture that holds one view
@pytest.mark.parametrize("backend", ["numpy", pytest.param("drjit", marks=needs_drjit)])
@pytest.mark.parametrize("aperture", [0.05, 0.3, 0.49])
@pytest.mark.parametrize("focus", [FOCUS, -3.7])
def test_sas_with_one_view_in_the_aperture_returns_that_view(backend, aperture, focus):
    lf = field("two_plane")
    img = lfbench.refocus(lf, "sas", focus=focus, aperture=aperture, backend=backend)
    assert np.abs(img - lf.centre).max() <= 1e-6
    side = lfbench.refocus(lf, "sas", focus=focus, aperture=aperture, centre=(0.0, 1.0), backend=backend)
    assert np.abs(side - lf.views[0, 1]).max() <= 1e-6  # the view at an off-centre refocus position


@pytest.mark.parametrize("density, aperture", [(2, 0.45), (3, 0.3)])
def test_synth_sas_with_one_lattice_position_in_the_aperture_returns_the_centre_view(density, aperture):
    """The lattice has 1 / density view steps: below one step only the centre, an input view, is in the aperture."""
    lf = field("ramp")
    img = lfbench.refocus(lf, "synth_sas", focus=FOCUS, aperture=aperture, density=density)
    assert np.abs(img - lf.centre).max() <= 1e-6


FILTERS = ["sibr", "spatio_angular", "spatio_angular_ms", "spatio_angular_paper", "spatio_angular_paper_ms"]


@pytest.mark.parametrize("method", FILTERS)
@pytest.mark.parametrize("name", ["ramp", "two_plane"])
def test_filters_with_every_pixel_in_focus_return_the_centre_view(method, name):
    """rho_A below half a view step and rho_A max|d - d_F| < 1/2: Eq. 8 puts every pixel in focus (off its boundary,
    where the filters' threshold and this CoC may round apart)."""
    lf = field(name)
    d = lf.centre_disparity
    aperture = 0.49 / float(np.abs(d - FOCUS).max())
    assert aperture < 0.5
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        img = lfbench.refocus(lf, method, focus=FOCUS, aperture=aperture)
    assert np.abs(img - lf.centre).max() <= 1e-6


@pytest.mark.parametrize("method", FILTERS)
@pytest.mark.parametrize("focus", [1.0, -1.0])  # the square, then the background, in focus
def test_filters_with_one_view_keep_in_focus_pixels_and_blur_the_rest(method, focus):
    from scipy.ndimage import binary_erosion

    lf, aperture = field("two_plane"), 0.45
    d = lf.centre_disparity
    coc = aperture * np.abs(d - focus)
    assert coc.max() > 0.5  # something is defocused
    img = lfbench.refocus(lf, method, focus=focus, aperture=aperture)
    margin = math.ceil(coc.max()) + 2  # the kernels' reach, and a bilinear read
    core = binary_erosion(coc <= 0.5, iterations=margin)
    assert core.sum() > 100
    assert np.abs(img - lf.centre)[core].max() <= 1e-6
    assert np.abs(img - lf.centre)[coc > 0.5].max() > 1e-3


@pytest.mark.parametrize("method", ["slfr", "slfr_gt"])
def test_slfr_with_every_coc_below_half_a_pixel_does_not_depend_on_the_aperture(method):
    """rho_A enters slfr's bokeh only, and a bokeh whose every CoC is under half a pixel is the centre view."""
    from lfbench_methods.slfr.bokeh import bokeh

    lf = field("ramp")
    top = 0.49 / float(np.abs(lf.centre_disparity - FOCUS).max())
    for aperture in (top / 10, top):
        np.testing.assert_allclose(bokeh(lf.centre, lf.centre_disparity, FOCUS, aperture), lf.centre, rtol=1e-6, atol=0)
    a, b = (lfbench.refocus(lf, method, focus=FOCUS, aperture=r) for r in (top / 10, top))
    assert rel_diff(a, b) <= REL_TOL


@pytest.mark.parametrize("method", ["fdl", "fdl_tuned"])
def test_fdl_tends_to_its_pinhole_view_quadratically_in_the_aperture(method):
    """Eq. 4 at rho_A -> 0: the disk's transform is 1 - O((rho_A |d_F - d_k| |w|)^2), so the distance to the
    radius-0 render falls by 4 when rho_A halves, and at rho_A = 1e-3 it is float32 rounding."""
    from lfbench_methods import fdl

    lf = field("ramp")
    spec = METHODS.get(method)
    params = spec.make_params()
    impl = spec.impl()
    state = impl.prepare(lf, make_request(lf, spec, focus=FOCUS, aperture=1.0), params)
    pinhole = fdl.render_layers(state, focus=FOCUS, radius=0.0, centre=lf.view_coords[lf.centre_index])
    dist = {}
    for aperture in (1e-3, 4e-3, 8e-3):
        img = impl.render(state, make_request(lf, spec, focus=FOCUS, aperture=aperture), params)
        dist[aperture] = rel_diff(img, pinhole)
    assert dist[1e-3] <= 1e-5
    assert 3.0 <= dist[8e-3] / dist[4e-3] <= 5.0


# ------------------------------------------------------------------ bad values
def _views(S=3, T=3, H=20, W=24, seed=0):
    return np.random.default_rng(seed).random((S, T, H, W, 3)).astype(np.float32)


@pytest.mark.parametrize("value, text", [(np.nan, "NaN"), (np.inf, "+Inf"), (-np.inf, "-Inf")])
def test_nonfinite_views_name_the_view_pixel_and_value(value, text):
    views = _views()
    views[2, 1, 17, 5, 1] = value
    views[2, 2, 0, 0, 0] = value  # a later one: the first in row-major order is named
    with pytest.raises(ValueError, match=rf"^views: view \(2, 1\) has {re.escape(text)} at pixel \(17, 5\), channel 1; "
                                         r"2 of 12960 values are NaN or Inf"):
        lfbench.LightField.from_arrays(views)


def test_first_nonfinite_is_exact_where_its_one_pass_sum_overflows():
    from lfbench.core.validate import first_nonfinite

    big = np.full((2, 3, 4), 3e38, np.float32)  # finite, and its float32 sum is +Inf
    assert first_nonfinite(big) is None
    big[1, 0, 2], big[1, 2, 0] = -np.inf, np.nan
    assert first_nonfinite(big) == (1, 0, 2)
    assert first_nonfinite(np.arange(4)) is None  # integers are finite


@pytest.mark.parametrize("shape, where", [((3, 3, 20, 24), r"view \(0, 2\)"), ((20, 24), r"the centre view's map")])
def test_nonfinite_disparity_names_the_view_pixel_and_value(shape, where):
    d = np.zeros(shape, np.float32)
    d[..., 11, 23] = np.nan
    if len(shape) == 4:
        d[:, :2] = 0.0
        d[1:] = 0.0  # view (0, 2) holds the only NaN
    with pytest.raises(ValueError, match=rf"^disparity: {where} has NaN at pixel \(11, 23\); "):
        lfbench.LightField.from_arrays(_views(), disparity=d)


def test_bad_depth_names_the_view_pixel_and_value():
    depth = np.full((3, 3, 20, 24), 2.0, np.float32)
    depth[1, 1] = np.inf  # misses are allowed
    depth[2, 0, 3, 4] = -1.0
    with pytest.raises(ValueError, match=r"depth must be > 0 \(inf for misses\): view \(2, 0\) has -1 at pixel \(3, 4\)"):
        lfbench.LightField(_views(), depth=depth)
    depth[2, 0, 3, 4] = np.nan
    with pytest.raises(ValueError, match=r"view \(2, 0\) has NaN at pixel \(3, 4\)"):
        lfbench.LightField(_views(), depth=depth)


def test_nonfinite_reference_image_names_the_pixel():
    img = np.zeros((20, 24, 3), np.float32)
    img[5, 6, 2] = np.inf
    with pytest.raises(ValueError, match=r"^references\[0\]: the reference image has \+Inf at pixel \(5, 6\), channel 2"):
        lfbench.LightField(_views(), references=[lfbench.Reference(0.0, 1.0, img)])


def test_loading_nonfinite_views_names_the_file_view_and_pixel(tmp_path):
    folder = lfbench.LightField.from_arrays(_views()).save(tmp_path / "lf")
    bad = np.load(folder / "views.npy")
    bad[0, 1, 2, 3, 0] = np.nan
    np.save(folder / "views.npy", bad)
    with pytest.raises(ValueError, match=r"views.*: views: view \(0, 1\) has NaN at pixel \(2, 3\), channel 0") as e:
        lfbench.load(folder)
    assert str(folder) in str(e.value) and "\n" not in str(e.value)


@pytest.fixture
def spy():
    """A method that needs every view's disparity and records whether it ran."""
    calls = []

    @lfbench.register_method("_stability_spy", needs="all")
    def _spy(lf, request, params):
        calls.append(1)
        return lf.centre.copy()

    yield calls
    lfbench.METHODS.unregister("_stability_spy")


def test_refocus_refuses_nonfinite_values_before_any_work(spy):
    views = _views()
    lf = lfbench.LightField.from_arrays(views, disparity=np.zeros((3, 3, 20, 24), np.float32))
    d = np.zeros((3, 3, 20, 24), np.float32)
    d[1, 2, 7, 8] = -np.inf
    with pytest.raises(ValueError, match=r"^disparity: view \(1, 2\) has -Inf at pixel \(7, 8\); "):
        lfbench.refocus(lf, "_stability_spy", focus=0.0, aperture=1.0, disparity=d)
    with pytest.raises(ValueError, match=r"^disparity: the refocus view's map has -Inf at pixel \(7, 8\); "):
        lfbench.refocus(lf, "sibr", focus=0.0, aperture=1.0, disparity=d[1, 2])
    lf.disparity[0, 0, 1, 2] = np.nan  # arrays written after the light field was made
    with pytest.raises(ValueError, match=r"^the light field's disparity: view \(0, 0\) has NaN at pixel \(1, 2\)"):
        lfbench.refocus(lf, "_stability_spy", focus=0.0, aperture=1.0)
    lf.views[2, 2, 19, 23, 2] = np.nan
    for method in ("_stability_spy", "sas"):
        with pytest.raises(ValueError, match=r"^views: view \(2, 2\) has NaN at pixel \(19, 23\), channel 2; "):
            lfbench.refocus(lf, method, focus=0.0, aperture=1.0)
    assert spy == []


def _extreme_lightfield(d_abs: float, H: int = 48) -> lfbench.LightField:
    """3x3 random views of 48 px with the left half of every disparity map at -d_abs, the right at +d_abs."""
    d = np.full((H, H), -d_abs, np.float32)
    d[:, H // 2:] = d_abs
    return lfbench.LightField.from_arrays(_views(3, 3, H, H, seed=3), disparity=np.broadcast_to(d, (3, 3, H, H)).copy())


def test_a_circle_of_confusion_beyond_the_image_names_its_farthest_pixel(spy):
    """rho_A |d - d_F| = 50 px on a 48 px image: refused for every method that reads the disparity."""
    lf = _extreme_lightfield(50.0)
    for method in ("_stability_spy", "sibr", "spatio_angular", "synth_sas", "slfr_gt", "fdl_tuned"):
        where = r"view \(0, 0\)" if method == "_stability_spy" else "the refocus view's map"
        with pytest.raises(ValueError, match=rf"circle of confusion of 50 px, more than the 48x48 image.*; "
                                             rf"the farthest is d=-50 px/view at pixel \(0, 0\) of {where}$"):
            lfbench.refocus(lf, method, focus=0.0, aperture=1.0)
    assert spy == []
    img = lfbench.refocus(lf, "sas", focus=0.0, aperture=1.0)  # reads no disparity: its copies are defined
    assert np.isfinite(img).all()


@pytest.mark.parametrize("method", sorted({c[0] for c in CASES}))
@pytest.mark.parametrize("d_abs, focus, aperture", [(50.0, 0.0, 0.9), (30.0, -16.0, 1.0)])
def test_extreme_valid_disparities_give_a_finite_image_or_a_clear_error(method, d_abs, focus, aperture):
    """CoC up to 45 and 46 px on a 48 px image, shifts up to 16 px/view: never a crash or a NaN image."""
    lf = _extreme_lightfield(d_abs)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            img = lfbench.refocus(lf, method, focus=focus, aperture=aperture)
    except MethodError as e:  # a crash, or NaN/Inf returned
        pytest.fail(f"{method}: {e}")
    except (ValueError, NotImplementedError) as e:
        assert str(e) and "\n" not in str(e)
        return
    assert img.shape == (48, 48, 3) and np.isfinite(img).all()


# ------------------------------------------------------------------ the thin-lens reference of a one-view aperture
@pytest.mark.render
def test_thin_lens_reference_of_a_one_view_aperture_matches_the_pinhole_view_to_the_noise_floor(tmp_path):
    """planes, 3x3 views of 32 px (|d| <= 0.1 px/view): rho_A = 0.45 holds the centre view only, its CoC is under
    0.05 px.  Two renders with independent noise of two-seed PSNRs P_v (views) and P_r (reference) differ by
    the MSE (10^(-P_v/10) + 10^(-P_r/10)) / 2: the PSNR of that MSE is the floor the reference must reach."""
    from lfbench.core.imaging import psnr
    from lfbench.ops.shift import sample_shifted
    from lfbench.render.grid import RenderOptions, render_lightfield

    focus, aperture = 0.0, 0.45
    lf = render_lightfield("planes", views=3, size=32, references=[(focus, aperture)],
                           options=RenderOptions(cache_dir=tmp_path, progress=False))
    lo, hi = lf.disparity_range()
    assert aperture * max(abs(lo - focus), abs(hi - focus)) < 0.05
    ref = lf.reference(focus, aperture)
    p_views, p_ref = lf.meta["noise_psnr_views"], ref.meta["noise_psnr"]
    floor = -10 * math.log10((10 ** (-p_views / 10) + 10 ** (-p_ref / 10)) / 2)
    assert psnr(ref.image, lf.centre) >= floor - 1.0
    img = lfbench.refocus(lf, "sas", focus=focus, aperture=aperture)
    assert psnr(ref.image, img) >= floor - 1.0
    # the comparison sees a tenth of a pixel: the centre view moved by 0.1 px falls far below the floor
    assert psnr(ref.image, sample_shifted(lf.centre, 0.1, 0.0)) < floor - 5.0
