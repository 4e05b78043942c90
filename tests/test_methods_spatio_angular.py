"""Analytic tests of the spatio-angular filter (Eq. 9-12) against shift-and-sum; one rendered case (lfbench.render.grid)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import lfbench
from lfbench.ops.composite import composite
from lfbench.ops.defocus import bin_codes, disparity_bins
from lfbench.ops.forward_warp import warp_disparity
from lfbench_methods.spatio_angular.kernels import view_kernels
from tests.conftest import plane_lightfield

METHODS = ("sas", "spatio_angular", "spatio_angular_ms", "sibr")


def psnr(a, b):
    return 10 * np.log10(1.0 / np.mean((np.asarray(a, np.float64) - b) ** 2))


def point_lightfield(S=5, H=64, d=0.0, k0=32, value=1.0):
    """A black plane at disparity d with one bright pixel at (k0, k0) of the centre view (integer d: exact)."""
    v = np.zeros((S, S, H, H, 3), np.float32)
    c = (S - 1) // 2
    for i in range(S):
        for j in range(S):
            v[i, j, round(k0 - (i - c) * d), round(k0 - (j - c) * d)] = value
    return lfbench.LightField.from_arrays(v, disparity=np.full((S, S, H, H), d, np.float32))


def refocus_quiet(lf, method, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", lfbench.FocusOutsideRangeWarning)
        return lfbench.refocus(lf, method, **kw)


def two_planes(S=5, H=64, d_near=0.8, d_far=-0.6, seed=0):
    """A near textured square (rows/cols 20..44 of the centre view) over a far textured plane.

    Both layers are exact band-limited shifts (conftest.plane_lightfield); the
    square's edge is area-antialiased, moved by its disparity in every view.
    """
    near = plane_lightfield(S, S, H, H, d_near, seed=seed).views
    far = plane_lightfield(S, S, H, H, d_far, seed=seed + 1).views
    c = (S - 1) // 2
    yy, xx = np.mgrid[:H, :H].astype(np.float64)

    def cov(t, a, b):
        return np.clip(np.minimum(t + 0.5 - a, b - (t - 0.5)), 0, 1)

    views = np.empty_like(near)
    disp = np.empty((S, S, H, H), np.float32)
    for i in range(S):
        for j in range(S):
            m = cov(yy + (i - c) * d_near, 20, 44) * cov(xx + (j - c) * d_near, 20, 44)
            views[i, j] = near[i, j] * m[..., None] + far[i, j] * (1 - m[..., None])
            disp[i, j] = np.where(m >= 0.5, d_near, d_far)
    return lfbench.LightField.from_arrays(views, disparity=disp)


# ------------------------------------------------------------ point-source bokeh
@pytest.mark.parametrize("focus", [4.0, -4.0], ids=["behind", "in-front"])
def test_point_source_sas_gives_one_copy_per_view(focus):
    lf = point_lightfield(d=0.0)
    img = refocus_quiet(lf, "sas", focus=focus, aperture=2.0)[..., 0]
    # rho_A = 2 on a 5x5 grid admits the 13 views with i^2 + j^2 <= 4; |d - d_F| = 4 px apart.
    ys, xs = np.nonzero(img > 1e-6)
    assert len(ys) == 13
    assert np.allclose(img[ys, xs], 1 / 13, rtol=1e-5)
    assert set(np.abs(ys - 32)) <= {0, 4, 8}


@pytest.mark.parametrize(
    "focus", [4.0, -4.0, 4.5, -4.5, 3.3, -3.3],
    ids=["behind", "in-front", "behind-4.5", "in-front-4.5", "behind-3.3", "in-front-3.3"],
)
@pytest.mark.parametrize("S,rho", [(5, 2.0), (3, 1.0)])
@pytest.mark.parametrize("interpolation", ["bilinear", "nearest"])
def test_point_source_spatio_angular_fills_disk(focus, S, rho, interpolation):
    """A point's bokeh is a filled uniform disk, also when |d - d_F| is no integer.

    Non-integer cases: the copies sit at fractions of a pixel; cells drawn
    around whole pixels instead of each view's exact sub-pixel position
    overlap or leave gaps by the fraction (max/min inside the disk at Delta =
    4.5 on 5x5, rho_A = 2: 1.65 bilinear, 4.0 nearest; exact placement 1.000).
    """
    lf = point_lightfield(S=S, d=0.0)
    img = refocus_quiet(lf, "spatio_angular", focus=focus, aperture=rho, interpolation=interpolation)[..., 0]
    rho_c = rho * abs(focus)  # Eq. 6 (the point is at d = 0)
    yy, xx = np.mgrid[:64, :64]
    r = np.hypot(yy - 32, xx - 32)
    lit = img > 1e-6
    assert abs(img.sum() - 1.0) < 0.01  # energy of the point
    assert r[lit].max() <= rho_c + 1.0  # radius within 1 px
    assert lit[r <= rho_c - 1.0].all()  # filled: no gaps between the views' copies
    inner = img[r <= rho_c - 1.5]
    assert inner.max() / inner.min() < 1.10  # uniform within 10 %
    assert abs(inner.mean() * np.pi * rho_c**2 - 1.0) < 0.1


def test_point_source_polygon_aperture_is_reflected_in_front():
    """Triangle aperture: behind the focal plane the bokeh is the aperture, in front its point reflection (as SAS)."""
    lf = point_lightfield(S=5, d=0.0)
    out = {}
    for focus in (4.0, -4.0):
        img = refocus_quiet(lf, "spatio_angular", focus=focus, aperture=2.0, aperture_shape="polygon", blades=3)[..., 0]
        sas = refocus_quiet(lf, "sas", focus=focus, aperture=2.0, aperture_shape="polygon", blades=3)[..., 0]
        assert abs(img.sum() - 1) < 0.01
        ys, _ = np.nonzero(img > 1e-6)
        ys_sas, _ = np.nonzero(sas > 1e-6)
        # a triangle with a vertex up reaches R above its centre and R/2 below
        lean = (ys.max() - 32) - (32 - ys.min())
        lean_sas = (ys_sas.max() - 32) - (32 - ys_sas.min())
        out[focus] = lean
        assert np.sign(lean) == np.sign(lean_sas) != 0
        assert abs(abs(lean) - 4) <= 2  # R = 8 px: extents 8 and 4
    assert np.sign(out[4.0]) == -np.sign(out[-4.0])


# -------------------------------------------------------------- in-focus cases
def test_in_focus_region_is_the_centre_view_exactly():
    lf = plane_lightfield(5, 5, 40, 40, d=1.0)
    rho = 2.0
    for dF in (1.0, 1.0 + 0.9 / (2 * rho), 1.0 - 1.0 / (2 * rho)):  # |D - d_F| <= 1/(2 rho_A)
        img = refocus_quiet(lf, "spatio_angular", focus=dF, aperture=rho)
        assert np.array_equal(img, lf.centre)


def test_in_focus_pixels_exact_next_to_blurred_background():
    lf = two_planes(d_near=0.8, d_far=-0.6)
    img = lfbench.refocus(lf, "spatio_angular", focus=0.8, aperture=2.0)  # square in focus, background blurred
    D = lf.centre_disparity
    inside = D == np.float32(0.8)
    assert inside.sum() > 400
    assert np.array_equal(img[inside], lf.centre[inside])


@pytest.mark.parametrize("method", METHODS)
def test_plane_at_focus_gives_centre_view(method):
    lf = plane_lightfield(5, 5, 48, 48, d=2.0)  # integer shifts: exact with bilinear
    img = lfbench.refocus(lf, method, focus=2.0, aperture=2.0)
    m = 5  # the border a shift of up to 2 * 2 px fills with edge pixels
    assert np.abs(img[m:-m, m:-m] - lf.centre[m:-m, m:-m]).max() < 1e-5


def bars(S=9, H=96, d_near=0.5, d_far=-0.5, width=3.0, period=16, seed=3):
    """Thin bright vertical bars (3 px every 16 px, area-antialiased) in front of a dark textured plane.

    Exact per-view geometry (each layer moved by its disparity), with the
    true per-view disparity (bar where its coverage >= 1/2).
    """
    far = 0.3 * plane_lightfield(S, S, H, H, d_far, seed=seed).views
    c = (S - 1) // 2
    xx = np.arange(H, dtype=np.float64)
    views = np.empty_like(far)
    disp = np.empty((S, S, H, H), np.float32)
    for i in range(S):
        for j in range(S):
            ph = np.mod(xx + (j - c) * d_near - 4.0, period)  # phase in the centre view's frame
            m = np.clip(np.minimum(ph + 0.5, width - (ph - 0.5)), 0, 1) + np.clip(ph + 0.5 - period, 0, 1)
            m = np.broadcast_to(m[None, :], (H, H))
            views[i, j] = far[i, j] * (1 - m[..., None]) + 0.9 * m[..., None]
            disp[i, j] = np.where(m >= 0.5, d_near, d_far)
    return lfbench.LightField.from_arrays(views, disparity=disp)


def bar_neighbourhood(H, reach, margin, period=16):
    """Background pixels 0.5 ... ``reach`` px from a bar's edge (centre view), ``margin`` px from the border."""
    ph = np.mod(np.arange(H) - 4.0, period)
    dist = np.minimum(np.abs(ph - 1.0) - 1.5, np.abs(ph - period - 1.0) - 1.5)
    region = np.zeros((H, H), bool)
    region[margin:-margin, margin:-margin] = ((dist > 0.5) & (dist < reach))[None, margin:-margin]
    return region


def test_thin_bars_leave_no_ghosts_in_the_background():
    """Bars in focus over a blurred background: the background next to a bar must not take the bar's colour.

    Reference: SAS on the dense 9x9 grid (|d| = 0.5 px/view, rho_A = 4); the
    filter runs on its alpha_s = 2 subsampling (5x5, background Delta = -2 px,
    rho_A = 2).  A side view's copy position of a background point next to a
    bar shows the bar; the paper-literal centre mask moved to the copies
    (masks="centre") blurs that bar colour into the background.  Measured when
    written, PSNR in the 0.5-6 px band beside the bars: warped 67.8 dB (max
    error 0.001), centre 32.4 dB (max error 0.11), SAS on 5x5 57.4 dB.
    Bounds: warped > 55 dB and max error < 0.01; centre < 40 dB.
    """
    lf = bars()
    ref = lfbench.refocus(lf, "sas", focus=0.5, aperture=4.0)
    sub = lf.subsample(2)
    region = bar_neighbourhood(96, 6, 12)
    warped = lfbench.refocus(sub, "spatio_angular", focus=1.0, aperture=2.0)  # default masks="warped"
    centre = lfbench.refocus(sub, "spatio_angular", focus=1.0, aperture=2.0, masks="centre")
    assert psnr(warped[region], ref[region]) > 55.0
    assert np.abs(warped - ref)[region].max() < 0.01
    assert psnr(centre[region], ref[region]) < 40.0  # the defect the warped masks remove
    # the dense path (bilinear mask interpolation) uses the same per-view masks
    dense = lfbench.refocus(sub, "spatio_angular", focus=1.0, aperture=2.0, mask_interpolation="bilinear")
    assert np.abs(dense - warped).max() < 1e-5


def test_warped_disparity_is_each_views_own_on_exact_bars():
    """Forward warping the centre map with a z-buffer gives every view's true map (array-built, exact).

    Away from the border (where content enters that the centre never saw) it
    must match exactly; the centre map itself is wrong on 12-25 % of pixels.
    """
    lf = bars(H=64, d_far=-1.5).subsample(2)  # d = 1 and -3 px/view, views up to 2 steps out
    D = lf.centre_disparity
    offs = lf.view_offsets(lf.centre_index)
    b = 2 * 3 + 1
    for ij in [(0, 0), (0, 4), (2, 3), (4, 1), (3, 3)]:
        w = warp_disparity(D, offs[ij], np.zeros(2))
        gt = lf.disparity[ij]
        assert np.array_equal(w[b:-b, b:-b], gt[b:-b, b:-b]), ij
        assert (D != gt)[b:-b, b:-b].mean() > 0.1


@pytest.mark.render
def test_warped_disparity_on_rendered_fence(tmp_path):
    """The warped maps against the renderer's per-view ground truth (used here only, never in the method).

    Rendered fence, 5x5 at 128 px (|d| <= 0.34 px/view): pixels off by more
    than 1/2 px (outside a border of the largest shift), mean over the views,
    measured 2.8 % warped against 4.3 % for the centre map unwarped; the rest
    are sub-pixel edge positions that a nearest-pixel warp cannot place.
    Bounds: < 3.5 % and at least 1 point below the unwarped map.
    """
    from lfbench.render.grid import RenderOptions, render_lightfield

    lf = render_lightfield("fence", views=5, size=128, options=RenderOptions(cache_dir=tmp_path, progress=False))
    D = lf.centre_disparity
    offs = lf.view_offsets(lf.centre_index)
    wrong = []
    for ij in np.ndindex(5, 5):
        b = int(np.ceil(np.abs(offs[ij]).max() * np.abs(D).max())) + 1
        w = warp_disparity(D, offs[ij], np.zeros(2))
        gt = lf.disparity[ij]
        wrong.append(((np.abs(w - gt) > 0.5)[b:-b, b:-b].mean(), (np.abs(D - gt) > 0.5)[b:-b, b:-b].mean()))
    warped, unwarped = np.mean(wrong, axis=0) * 100
    assert warped < 3.5
    assert warped < unwarped - 1.0


@pytest.mark.skipif(not __import__("lfbench.ops.jit", fromlist=["enabled"]).enabled(), reason="the compiled pass only")
def test_refocus_reads_the_views_in_place(monkeypatch):
    """Eq. 9's whole-pixel shift is a read offset of the one-pass DISPBLUR and of the multi-scale bins' level
    pixels: no shifted copy of the views is made (they are as large as the light field), and the image is the
    one the copies give (the multi-scale side: test_aligned_bins_read_in_place_equal_the_shifted_copies)."""
    from lfbench_methods.spatio_angular import shift as shift_mod

    lf = two_planes(S=5, H=48, d_near=2.0, d_far=-1.5)
    one = refocus_quiet(lf, "spatio_angular", focus=0.4, aperture=2.0)
    ms = refocus_quiet(lf, "spatio_angular_ms", focus=0.4, aperture=2.0, max_cell_px=1.0)  # bins at levels 1, 2

    def refuse(self):
        raise AssertionError("a shifted copy of the views was made")

    monkeypatch.setattr(shift_mod.ShiftedViews, "views", property(refuse))
    assert np.array_equal(refocus_quiet(lf, "spatio_angular", focus=0.4, aperture=2.0), one)
    assert np.array_equal(refocus_quiet(lf, "spatio_angular_ms", focus=0.4, aperture=2.0, max_cell_px=1.0), ms)
    with pytest.raises(Exception, match="shifted copy"):  # the box-pyramid path still needs them
        refocus_quiet(lf, "spatio_angular_ms", focus=0.4, aperture=2.0, max_cell_px=1.0, masks="centre")


# ------------------------------------------------------------------ dense grid
@pytest.mark.parametrize("focus", [-0.6, 0.8], ids=["background-in-focus", "square-in-focus"])
def test_dense_two_planes_match_sas(focus):
    lf = two_planes()  # |d| <= 0.8 px per view: SAS is alias-free, the filter should agree
    ref = lfbench.refocus(lf, "sas", focus=focus, aperture=2.0)
    img = lfbench.refocus(lf, "spatio_angular", focus=focus, aperture=2.0)
    assert psnr(img, ref) >= 38.0


def test_dense_binary_foreground_alpha_is_opaque_rim():
    """The paper's literal alpha_f = I_f^d > 0 paints the blurred square's rim opaque over the sharp background."""
    lf = two_planes()
    ref = lfbench.refocus(lf, "sas", focus=-0.6, aperture=2.0)
    cov = lfbench.refocus(lf, "spatio_angular", focus=-0.6, aperture=2.0, foreground_alpha="coverage")
    binary = lfbench.refocus(lf, "spatio_angular", focus=-0.6, aperture=2.0, foreground_alpha="binary")
    assert psnr(cov, ref) >= 38.0
    assert psnr(binary, ref) < psnr(cov, ref) - 5  # measured 29.7 vs 41.4 dB


@pytest.mark.render
def test_dense_rendered_lightfield_matches_sas(tmp_path):
    """Rendered `planes` on a dense 5x5 grid (|d| <= 0.41 px/view at 160 px), the paper's middle focus.

    Measured when written: 43.2 dB against SAS, while the centre view alone
    scores 35.8 dB (so agreement is not the trivial all-in-focus case).  At
    d_F = d_min the agreement drops to 34.6 dB (bilinear) / 36.8 dB (Fourier):
    SAS's interpolation softens the in-focus plane that the filter takes sharp
    from the centre view, and occlusion edges differ.
    """
    from lfbench.render.grid import RenderOptions, render_lightfield
    from lfbench.render.quality import RenderQuality

    options = RenderOptions(cache_dir=tmp_path, progress=False, quality=RenderQuality(view_target_db=45.0))
    lf = render_lightfield("planes", views=5, size=160, focus="middle", options=options)
    ref = lfbench.refocus(lf, "sas", focus=0.0, aperture=2.0)
    img = lfbench.refocus(lf, "spatio_angular", focus=0.0, aperture=2.0)
    assert psnr(lf.centre, ref) < 37.0  # something is defocused
    assert psnr(img, ref) >= 38.0


# ------------------------------------------------------------------- Eq. 12
def test_eq12_printed_plus_one_darkens_the_background():
    lf = plane_lightfield(5, 5, 40, 40, d=-1.0)
    ours = refocus_quiet(lf, "spatio_angular", focus=1.0, aperture=2.0)  # all background
    printed = refocus_quiet(lf, "spatio_angular", focus=1.0, aperture=2.0, denominator="one")
    c = slice(12, -12)
    assert abs(ours[c, c].mean() / lf.centre[c, c].mean() - 1) < 0.02  # blur keeps the brightness
    assert 0.45 < printed[c, c].mean() / ours[c, c].mean() < 0.55  # "+ 1" halves it
    # in focus both agree (alpha_F = 1: + 1 == + alpha_F)
    a = lfbench.refocus(lf, "spatio_angular", focus=-1.0, aperture=2.0, denominator="one")
    assert np.array_equal(a, lf.centre)


def test_composite_never_nan_or_divides_by_zero():
    H = 8
    centre = np.full((H, H, 3), 0.3, np.float32)
    D = np.full((H, H), 5.0)  # foreground everywhere, but no light reached the pixels
    z3, z = np.zeros((H, H, 3)), np.zeros((H, H))
    for fa in ("binary", "coverage"):
        for den in ("alpha_F", "one"):
            out = composite(centre, D, 0.0, 2.0, (z3, z), (z3, z), denominator=den, foreground_alpha=fa)
            assert np.isfinite(out).all()
            if den == "alpha_F":  # 0 / 0: falls back to the centre view
                assert np.allclose(out, 0.3)
            else:  # the printed "+ 1" never has a zero denominator: 0 / 1
                assert np.allclose(out, 0.0)


def test_kernels_tile_the_coc():
    shape = lfbench.Aperture()
    offs = np.stack(np.meshgrid(np.arange(-3, 4), np.arange(-3, 4), indexing="ij"), -1).reshape(-1, 2).astype(float)
    for delta in (0.4, 1.0, 2.5, -3.0, 6.0):
        ks, box = view_kernels(offs, delta, 2.8, shape)
        assert abs(sum(k.sum() for k in ks if k is not None) - 1) < 1e-9
        # views with their centre outside the aperture but their cell crossing it contribute
        used = {tuple(o) for o, k in zip(offs, ks) if k is not None}
        assert (2.0, 2.0) in used and (3.0, 0.0) in used and (3.0, 3.0) not in used


def test_disparity_bins_partition_and_step():
    rng = np.random.default_rng(0)
    D = rng.uniform(-3, 3, (50, 50))
    rho = 2.0
    bins = disparity_bins(D, 0.2, rho, bin_px=1.0)
    count = np.zeros(D.shape, int)
    for b in bins:
        count += b.mask
        delta = D[b.mask] - 0.2
        assert np.ptp(np.abs(delta)) <= 1 / rho + 1e-12  # CoC radius varies <= 1 px inside a bin
        assert np.all(np.sign(delta) == b.side)
    in_focus = np.abs(D - 0.2) <= 1 / (2 * rho)
    assert np.array_equal(count, (~in_focus).astype(int))  # every defocused pixel in exactly one bin


def test_bin_codes_label_the_pixels_of_disparity_bins():
    """A view's warped map is labelled with bin_codes, the centre's bins come from disparity_bins: one rule.

    Values on the bins' boundaries t + n w (and just beside them) must fall in the same bin both ways.
    """
    rho, focus, bin_px = 2.0, 0.2, 0.7
    t, w = 1 / (2 * rho), bin_px / rho
    edges = np.array([t + n * w for n in range(6)])
    D = np.concatenate([focus + edges, focus - edges, focus + edges + 1e-9, focus - edges - 1e-9,
                        np.random.default_rng(1).uniform(-3, 3, 2476)]).reshape(50, 50)
    codes = bin_codes(D, focus, rho, bin_px=bin_px)
    bins = disparity_bins(D, focus, rho, bin_px=bin_px)
    assert len(bins) > 8
    for b in bins:
        assert np.array_equal(codes == b.code, b.mask), (b.side, b.index)
    assert np.array_equal(codes == -1, np.abs(D - focus) <= t)


# ----------------------------------------------------------------- parameters
def test_request_errors_through_refocus():
    lf = plane_lightfield(5, 5, 16, 16, d=1.0)
    with pytest.raises(ValueError, match="aperture"):
        lfbench.refocus(lf, "spatio_angular", focus=1.0, aperture=0)
    with pytest.raises(ValueError, match="aperture"):
        lfbench.refocus(lf, "spatio_angular", focus=1.0, aperture=-1)
    with pytest.raises(ValueError, match="larger than the 5x5 grid"):  # the printed filter cannot fill it
        lfbench.refocus(lf, "spatio_angular_paper", focus=1.0, aperture=3.0)
    assert np.isfinite(lfbench.refocus(lf, "spatio_angular", focus=1.0, aperture=3.0)).all()  # wide_aperture
    with pytest.warns(lfbench.FocusOutsideRangeWarning):
        img = lfbench.refocus(lf, "spatio_angular", focus=3.0, aperture=2.0)
    assert np.isfinite(img).all()
    nodisp = lfbench.LightField.from_arrays(lf.views)
    with pytest.raises(ValueError, match="needs disparity"):
        lfbench.refocus(nodisp, "spatio_angular", focus=1.0, aperture=2.0)
    with pytest.raises(ValueError, match="disparity must have shape"):
        lfbench.refocus(lf, "sibr", focus=1.0, aperture=2.0, disparity=np.zeros((3, 3)))
    with pytest.raises(ValueError, match="NaN"):
        lfbench.refocus(lf, "spatio_angular", focus=1.0, aperture=2.0, disparity=np.full((16, 16), np.nan))
    with pytest.raises(ValueError, match="focus"):
        lfbench.refocus(lf, "spatio_angular", focus=float("nan"), aperture=2.0)


@pytest.mark.parametrize(
    "method,kw,field",
    [
        ("spatio_angular", {"bin_px": 0}, "bin_px"),
        ("spatio_angular", {"interpolation": "cubic"}, "interpolation"),
        ("spatio_angular", {"aperture_shape": "star"}, "aperture_shape"),
        ("spatio_angular", {"blades": 2}, "blades"),
        ("spatio_angular", {"denominator": "two"}, "denominator"),
        ("spatio_angular", {"foreground_alpha": "soft"}, "foreground_alpha"),
        ("spatio_angular", {"supersample": 0}, "supersample"),
        ("spatio_angular", {"mask_interpolation": "fourier"}, "mask_interpolation"),
        ("spatio_angular", {"masks": "view"}, "masks"),
        ("spatio_angular_ms", {"masks": "own"}, "masks"),
        ("spatio_angular_ms", {"max_cell_px": 0}, "max_cell_px"),
        ("sibr", {"rotation": float("inf")}, "rotation"),
        ("sas", {"border": "wrap"}, "border"),
    ],
)
def test_own_parameter_validation(method, kw, field):
    lf = plane_lightfield(3, 3, 16, 16, d=1.0)
    with pytest.raises(ValueError, match=field):
        lfbench.refocus(lf, method, focus=1.0, aperture=1.0, **kw)


def test_unknown_parameter_named():
    lf = plane_lightfield(3, 3, 16, 16, d=1.0)
    with pytest.raises(TypeError, match="bin_px"):
        lfbench.refocus(lf, "spatio_angular", focus=1.0, aperture=1.0, bin_pix=1.0)


@pytest.mark.parametrize("method", ["spatio_angular_ms", "sibr"])
def test_pyramid_factor_is_no_parameter(method):
    """The pyramid halves each level (the paper's sigma = 1/2); no other factor exists, so none can be asked for."""
    lf = plane_lightfield(3, 3, 16, 16, d=1.0)
    with pytest.raises(TypeError, match="sigma"):
        lfbench.refocus(lf, method, focus=1.0, aperture=1.0, sigma=0.5)


@pytest.mark.parametrize("interpolation", ["bicubic", "fourier"])
@pytest.mark.parametrize("method", ["spatio_angular", "spatio_angular_ms"])
def test_filters_refuse_reads_they_do_not_implement(method, interpolation):
    """The kernels read a view's copy bilinearly or at the nearest pixel; sas's other two interpolations are refused.

    One line that names the field and the valid choices; sas itself keeps all four.
    """
    lf = plane_lightfield(3, 3, 16, 16, d=1.0)
    with pytest.raises(ValueError) as err:
        lfbench.refocus(lf, method, focus=1.0, aperture=1.0, interpolation=interpolation)
    msg = str(err.value)
    assert msg.startswith("interpolation must be one of") and "\n" not in msg
    assert "'bilinear'" in msg and "'nearest'" in msg and repr(interpolation) in msg
    assert np.isfinite(refocus_quiet(lf, "sas", focus=1.5, aperture=1.0, interpolation=interpolation)).all()


@pytest.mark.parametrize("focus", [8.0, -8.0])
def test_fft_and_dense_paths_agree_with_sparse(focus):
    """Cells of 8 px on a 3x3 grid: the sparse path (the one compiled pass, float32 sums) and the
    bilinear-mask dense path (FFT, float64) must give the same disk.  To 1e-5: at the point's own pixel
    Eq. 12 gives (1 - alpha_f) I + alpha_f F with alpha_f the foreground's coverage, a float32 sum of
    ~700 kernel taps (0.9999979 against the FFT's 1.0), and I = 1 there."""
    lf = point_lightfield(S=3, H=64, d=0.0)
    a = refocus_quiet(lf, "spatio_angular", focus=focus, aperture=1.0)[..., 0]
    b = refocus_quiet(lf, "spatio_angular", focus=focus, aperture=1.0, mask_interpolation="bilinear")[..., 0]
    assert np.abs(a - b).max() < 1e-5
    yy, xx = np.mgrid[:64, :64]
    r = np.hypot(yy - 32, xx - 32)
    assert abs(a.sum() - 1) < 0.01
    assert (a > 1e-6)[r <= 7].all() and a[r > 9].max() < 1e-6
    inner = a[r <= 6.5]
    assert inner.max() / inner.min() < 1.1
