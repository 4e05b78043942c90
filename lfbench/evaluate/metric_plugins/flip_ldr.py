"""LDR-FLIP (Andersson et al. 2020): the error map of two display-referred images and its mean.

FLIP estimates, per pixel, the difference a viewer at a given number of pixels per degree sees when
the two images are flipped back and forth.  Its steps (numbered here; the code cites them as [1]-[5]):

1. sRGB -> linear RGB -> XYZ (D65) -> the opponent space YCxCz;
2. each YCxCz channel filtered by the contrast sensitivity function, Gaussians
   ``a sqrt(pi / b) exp(-pi^2 x^2 / b)`` in degrees (two summed for Cz), cut at
   ``ceil(3 sqrt(b_max / (2 pi^2)) ppd)`` px;
3. back to linear RGB, clamped to [0, 1], then L*a*b* with the Hunt adjustment
   ``a* <- 0.01 L* a*``, the HyAB distance ``|dL*| + |(da*, db*)|`` raised to ``q_c = 0.7``, and
   remapped to [0, 1] piecewise linearly with the knee ``(p_c c_max, p_t)``: the colour error ``E_c``;
4. edges and points of the luminance: the gradient magnitudes of the first and second derivatives of
   a Gaussian of ``sigma = 0.5 w ppd`` px (``w = 0.082`` degrees, radius ``ceil(3 sigma)``), positive
   and negative taps normalised to +1 and -1; the feature error
   ``E_f = (max(|edge_r - edge_t|, |point_r - point_t|) / sqrt(2)) ^ q_f``, ``q_f = 0.5``;
5. ``FLIP = E_c ^ (1 - E_f)``, and its mean.

Notes
-----
To give NVIDIA's ``flip-evaluator`` (1.7, the tests' outside reference) its numbers, this follows
that implementation where the paper leaves room: every 2-D filter is two 1-D passes (x then y; Cz's
two Gaussians each separated as the square root of its weight, the pair normalised together), borders
repeat the edge pixel, every step is float32 with the same constants, and the mean is a float32
running sum over the pixels (:func:`mean_error`).  The default ``ppd`` is FLIP's: a 0.7 m wide
3840-pixel display seen from 0.7 m (67.02).

Two forms, chosen by :func:`lfbench.ops.jit.enabled`: numba kernels that add every product in the
reference's order (its float32 maps but for a rare last bit), and a numpy/OpenCV form
(``LFBENCH_JIT=0``) whose filter sums OpenCV orders (maps within a few 1e-6).  Unlike the reference,
which clamps silently, input outside [0, 1] is an error: display-referred images never leave it, and
linear or HDR images there would be misread.

References
----------
P. Andersson, J. Nilsson, T. Akenine-Moller, M. Oskarsson, K. Astrom and M. D. Fairchild,
"FLIP: A Difference Evaluator for Alternating Images", Proc. ACM Comput. Graph. Interact. Tech.
(HPG) 3(2), 15:1-15:23, 2020, doi:10.1145/3406183.  NVlabs/flip: ``misc/separatedConvolutions.pdf``
(the separated filters).
"""

from __future__ import annotations

import functools
import itertools
import math

import numpy as np

from lfbench.ops import jit

f4 = np.float32

# The paper's constants: colour-error exponent q_c and knee (p_c, p_t), feature width w (degrees) and exponent q_f.
Q_C, P_C, P_T = 0.7, 0.4, 0.95
FEATURE_WIDTH, Q_F = 0.082, 0.5
# [2]: (a, b) of the CSF Gaussians of Y, Cx and the two of Cz.
CSF_Y, CSF_CX, CSF_CZ1, CSF_CZ2 = (1.0, 0.0047), (1.0, 0.0053), (34.1, 0.04), (13.5, 0.025)
# linear sRGB -> XYZ (D65, each entry a float32 quotient as in the reference), XYZ -> linear sRGB,
# the D65 white and its inverse.
RGB_TO_XYZ = np.array([[f4(10135552) / f4(24577794), f4(8788810) / f4(24577794), f4(4435075) / f4(24577794)],
                       [f4(2613072) / f4(12288897), f4(8788810) / f4(12288897), f4(887015) / f4(12288897)],
                       [f4(1425312) / f4(73733382), f4(8788810) / f4(73733382), f4(70074185) / f4(73733382)]],
                      dtype=np.float32)
XYZ_TO_RGB = np.array([[3.241003275, -1.537398934, -0.498615861],
                       [-0.969224334, 1.875930071, 0.041554224],
                       [0.055639423, -0.204011202, 1.057148933]], dtype=np.float32)
WHITE = np.array([0.950428545, 1.0, 1.088900371], dtype=np.float32)
INV_WHITE = np.array([1.052156925, 1.0, 0.918357670], dtype=np.float32)
# CIE L*a*b*'s cube root and its linear segment below (6/29)^3, in float32.
_DELTA = f4(6) / f4(29)
_DELTA3 = _DELTA * (_DELTA * _DELTA)
_LAB_SLOPE, _LAB_OFFSET, _THIRD = f4(1) / (f4(3) * (_DELTA * _DELTA)), f4(4) / f4(29), f4(1) / f4(3)
_ONE_116, _SIXTEEN_116 = f4(1) / f4(116), f4(16) / f4(116)
_Q_C, _P_C, _P_T, _Q_F = f4(Q_C), f4(P_C), f4(P_T), f4(Q_F)
_INV_SQRT2 = f4(1) / np.sqrt(f4(2))


def pixels_per_degree(distance_m: float, width_px: float, width_m: float) -> float:
    """Pixels per degree of visual angle of a display ``width_m`` wide with ``width_px`` pixels seen from
    ``distance_m`` (small-angle, FLIP's formula, evaluated in float32 as the reference does)."""
    return float(f4(distance_m) * (f4(width_px) / f4(width_m)) * (f4(math.pi) / f4(180.0)))


PPD = pixels_per_degree(0.7, 3840, 0.7)  # FLIP's default viewing conditions: 67.02 px per degree


def flip_ldr(reference, test, *, ppd: float = PPD) -> tuple[np.ndarray, float]:
    """LDR-FLIP of ``test`` against ``reference``: (error map (H, W) float32 in [0, 1], its mean).

    Parameters
    ----------
    reference, test : array_like, (H, W, 3)
        Display-referred sRGB in [0, 1] (any float dtype; computed in float32).
    ppd : float, keyword-only
        Pixels per degree of the viewing conditions (default :data:`PPD`, 67.02).

    Returns
    -------
    error_map : ndarray (H, W), float32
    mean : float
        :func:`mean_error` of the map.
    """
    ref, tst = _checked(reference, "reference"), _checked(test, "test")
    if ref.shape != tst.shape:
        raise ValueError(f"reference and test must have the same shape, got {ref.shape} and {tst.shape}")
    if not (np.isfinite(ppd) and ppd > 0):
        raise ValueError(f"ppd must be a finite number > 0, got {ppd!r}")
    error = (_flip_compiled if jit.enabled() else _flip_numpy)(ref, tst, float(ppd))
    return error, mean_error(error)


def mean_error(error_map: np.ndarray) -> float:
    """The mean of an error map as the reference takes it: a float32 running sum over the pixels in row
    order, divided by their count (it differs from an exact mean by the sum's rounding, ~1e-6 at 1 Mpx)."""
    total = np.cumsum(error_map.reshape(-1), dtype=np.float32)[-1]
    return float(total / f4(error_map.size))


@functools.lru_cache(maxsize=8)
def spatial_kernels(ppd: float) -> tuple[np.ndarray, ...]:
    """The 1-D CSF taps (float32) of Y, Cx and Cz's two Gaussians, at 1/ppd degree spacing.

    Y's and Cx's sum to 1; Cz's 2-D filter ``k1 k1^T + k2 k2^T`` has the taps ``sqrt(a sqrt(pi / b))
    exp(-pi^2 x^2 / b)``, the pair scaled by ``1 / |(sum k1, sum k2)|``.  Computed in float32 in the
    reference's order, ``exp`` rounded once to float32."""
    f = np.float32
    pi, pi2 = f(math.pi), f(math.pi) * f(math.pi)
    b_max = f(max(CSF_Y[1], CSF_CX[1], CSF_CZ1[1], CSF_CZ2[1]))
    radius = math.ceil(f(3) * np.sqrt(b_max / (f(2) * pi2)) * f(ppd))
    x2 = np.square(np.arange(-radius, radius + 1, dtype=np.float32) * (f(1) / f(ppd)))
    taps = []
    for (a, b), root in ((CSF_Y, False), (CSF_CX, False), (CSF_CZ1, True), (CSF_CZ2, True)):
        a, b = f(a), f(b)
        scale = np.sqrt(a * np.sqrt(pi / b)) if root else a * np.sqrt(pi / b)  # [2], or its square root
        taps.append(scale * _exp32(-pi2 * x2 / b))
    sums = [_sum32(k) for k in taps]
    cz_norm = f(1) / np.sqrt(sums[2] * sums[2] + sums[3] * sums[3])
    return (taps[0] * (f(1) / sums[0]), taps[1] * (f(1) / sums[1]), taps[2] * cz_norm, taps[3] * cz_norm)


@functools.lru_cache(maxsize=8)
def feature_kernels(ppd: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The 1-D Gaussian, first and second derivative taps (float32) of the feature detector [4]:
    the Gaussian sums to 1, each derivative's positive taps to 1 and its negative ones to -1."""
    f = np.float32
    sigma = f(0.5) * f(FEATURE_WIDTH) * f(ppd)
    radius = math.ceil(f(3) * sigma)
    x = np.arange(-radius, radius + 1, dtype=np.float32)
    g = _exp32(-(x * x) / (f(2) * sigma * sigma))
    dg, ddg = -x * g, (x * x / (sigma * sigma) - f(1)) * g

    def balanced(k):
        return np.where(k > 0, k / _sum32(k[k > 0]), k / -_sum32(k[k <= 0]))

    return g / _sum32(g), balanced(dg), balanced(ddg)


def _exp32(x: np.ndarray) -> np.ndarray:
    """exp of float32 values, each rounded once from double precision (libm's expf; numpy's vector exp can be
    an ulp off)."""
    return np.array([math.exp(v) for v in x.tolist()], dtype=np.float32)


def _sum32(values) -> np.float32:
    """A float32 sum in index order (the reference's loops)."""
    total = np.float32(0)
    for v in values:
        total = np.float32(total + v)
    return total


@functools.lru_cache(maxsize=1)
def max_color_distance() -> float:
    """c_max: the HyAB distance, raised to q_c, of pure green and pure blue (Hunt-adjusted L*a*b*), float32."""
    lab = _hunt_lab(np.eye(3, dtype=np.float32)[1:])
    return float(np.power(_hyab(lab[0], lab[1]), _Q_C))


def _checked(image, name: str) -> np.ndarray:
    """``image`` as C-contiguous float32 (H, W, 3), finite and in [0, 1]; ValueError saying what it is otherwise."""
    given = np.asarray(image)
    what = f"shape {given.shape}, {given.dtype}"
    if given.ndim != 3 or given.shape[-1] != 3 or 0 in given.shape or not np.issubdtype(given.dtype, np.floating):
        raise ValueError(f"{name} must be a non-empty float (H, W, 3) image, got {what}")
    a = np.ascontiguousarray(given, dtype=np.float32)
    if not np.isfinite(a).all():
        raise ValueError(f"{name} contains NaN or Inf values ({what})")
    lo, hi = float(a.min()), float(a.max())
    if lo < 0 or hi > 1:
        raise ValueError(f"{name} ({what}) has values in [{lo:g}, {hi:g}]; LDR-FLIP takes display-referred sRGB "
                         "in [0, 1] (encode and clip linear images first: lfbench.evaluate.metrics.to_display)")
    return a


# ------------------------------------------------------------------ numpy (and OpenCV) form: LFBENCH_JIT=0
def _flip_numpy(ref: np.ndarray, tst: np.ndarray, ppd: float) -> np.ndarray:
    """The error map with OpenCV's separable filters and numpy (float32; sums in OpenCV's order)."""
    ycc = [_linear_to_ycxcz(np.clip(_srgb_to_linear(im), 0, 1)) for im in (ref, tst)]
    k_y, k_cx, k_cz1, k_cz2 = spatial_kernels(ppd)
    both = np.concatenate(ycc, axis=-1)  # Y, Cx, Cz of the reference then of the test
    y, cx = _separable(both[..., 0::3], k_y), _separable(both[..., 1::3], k_cx)
    cz = _separable(both[..., 2::3], k_cz1) + _separable(both[..., 2::3], k_cz2)
    lab = [_hunt_lab(np.clip(_ycxcz_to_linear(np.stack([y[..., i], cx[..., i], cz[..., i]], axis=-1)), 0, 1))
           for i in (0, 1)]
    error_color = _remap(np.power(_hyab(lab[0], lab[1]), _Q_C))
    g, dg, ddg = feature_kernels(ppd)
    lum = both[..., 0::3] * _ONE_116 + _SIXTEEN_116  # the luminance, in [0, 1]
    edge = np.hypot(_separable(lum, dg, g), _separable(lum, g, dg))  # [4]
    point = np.hypot(_separable(lum, ddg, g), _separable(lum, g, ddg))  # [4]
    diff = np.maximum(np.abs(edge[..., 0] - edge[..., 1]), np.abs(point[..., 0] - point[..., 1]))
    error_feature = np.power(diff * _INV_SQRT2, _Q_F)  # [4]
    return np.power(error_color, f4(1) - error_feature)  # [5]


def _remap(distance: np.ndarray) -> np.ndarray:
    """[3]: [0, p_c c_max) onto [0, p_t) linearly, [p_c c_max, c_max] onto [p_t, 1]."""
    c_max = f4(max_color_distance())
    knee = _P_C * c_max
    return np.where(distance < knee, distance * (_P_T / knee), _P_T + ((distance - knee) / (c_max - knee)) * (f4(1) - _P_T))


def _separable(image: np.ndarray, kernel_x: np.ndarray, kernel_y: np.ndarray | None = None) -> np.ndarray:
    """Correlation of each channel of ``image`` (H, W, C) with ``kernel_y kernel_x^T`` (x pass first), edges repeated."""
    import cv2

    out = cv2.sepFilter2D(np.ascontiguousarray(image), cv2.CV_32F, kernel_x, kernel_x if kernel_y is None else kernel_y,
                          borderType=cv2.BORDER_REPLICATE)
    return out.reshape(image.shape)


def _srgb_to_linear(c: np.ndarray) -> np.ndarray:
    """IEC 61966-2-1 decoding in float32."""
    return np.where(c <= f4(0.04045), c / f4(12.92), np.power((c + f4(0.055)) / f4(1.055), f4(2.4)))


def _linear_to_ycxcz(rgb: np.ndarray) -> np.ndarray:
    """Linear sRGB -> YCxCz (Y = 116 y - 16, Cx = 500 (x - y), Cz = 200 (y - z) of XYZ / white)."""
    x, y, z = np.moveaxis((rgb @ RGB_TO_XYZ.T) * INV_WHITE, -1, 0)
    return np.stack([f4(116) * y - f4(16), f4(500) * (x - y), f4(200) * (y - z)], axis=-1)


def _ycxcz_to_linear(ycc: np.ndarray) -> np.ndarray:
    """YCxCz -> linear sRGB (not clamped)."""
    y = (ycc[..., 0] + f4(16)) / f4(116)
    xyz = np.stack([y + ycc[..., 1] / f4(500), y, y - ycc[..., 2] / f4(200)], axis=-1) * WHITE
    return xyz @ XYZ_TO_RGB.T


def _hunt_lab(rgb: np.ndarray) -> np.ndarray:
    """Linear sRGB -> CIE L*a*b* (D65) with the Hunt adjustment a* <- 0.01 L* a*, b* <- 0.01 L* b* [3]."""
    t = (rgb @ RGB_TO_XYZ.T) * INV_WHITE
    f = np.where(t > _DELTA3, np.power(t, _THIRD), t * _LAB_SLOPE + _LAB_OFFSET)
    L = f4(116) * f[..., 1] - f4(16)
    hunt = f4(0.01) * L
    return np.stack([L, hunt * (f4(500) * (f[..., 0] - f[..., 1])), hunt * (f4(200) * (f[..., 1] - f[..., 2]))], axis=-1)


def _hyab(lab_a: np.ndarray, lab_b: np.ndarray) -> np.ndarray:
    """HyAB distance [3]: |dL| + the Euclidean distance in (a, b)."""
    d = lab_a - lab_b
    return np.abs(d[..., 0]) + np.hypot(d[..., 1], d[..., 2])


# ------------------------------------------------------------------ compiled form (numba, lfbench.ops.jit)
def _flip_compiled(ref: np.ndarray, tst: np.ndarray, ppd: float) -> np.ndarray:
    """The error map with numba kernels that add every float32 product in the reference's order (1-D passes
    x then y, taps left to right, edges repeated): the reference's float32 map but for a rare last bit.

    Independent 1-D passes (a plane and a kernel each) and row bands of the per-pixel stages run on
    :func:`lfbench.ops.jit.map_threads`."""
    H, W, _ = ref.shape
    ycc = np.empty((2, 3, H, W), np.float32)
    bands = _bands(H)
    jit.map_threads(lambda b: [_k_ycxcz(im, ycc[i], b[0], b[1]) for i, im in enumerate((ref, tst))], bands)
    lum = ycc[:, 0] * _ONE_116 + _SIXTEEN_116  # the luminance, in [0, 1]
    k_y, k_cx, k_cz1, k_cz2 = spatial_kernels(ppd)
    g, dg, ddg = feature_kernels(ppd)
    rows, cols = np.empty((2, 7, H, W), np.float32), np.empty((2, 8, H, W), np.float32)
    row_jobs, col_jobs = [], []
    for i in (0, 1):
        # x passes: Y, Cx, Cz twice (its two Gaussians); the luminance with g, g', g''
        row_jobs += [(ycc[i, 0], k_y, rows[i, 0]), (ycc[i, 1], k_cx, rows[i, 1]), (ycc[i, 2], k_cz1, rows[i, 2]),
                     (ycc[i, 2], k_cz2, rows[i, 3]), (lum[i], g, rows[i, 4]), (lum[i], dg, rows[i, 5]),
                     (lum[i], ddg, rows[i, 6])]
        # y passes: the same CSF taps; then d/dx, d2/dx2 (g along y) and d/dy, d2/dy2 (of the g rows)
        col_jobs += [(rows[i, j], k, cols[i, j]) for j, k in enumerate((k_y, k_cx, k_cz1, k_cz2))]
        col_jobs += [(rows[i, 5], g, cols[i, 4]), (rows[i, 6], g, cols[i, 5]), (rows[i, 4], dg, cols[i, 6]),
                     (rows[i, 4], ddg, cols[i, 7])]
    jit.map_threads(lambda job: _k_rows(*job), row_jobs)
    jit.map_threads(lambda job: _k_cols(*job), col_jobs)
    error = np.empty((H, W), np.float32)
    c_max = f4(max_color_distance())
    jit.map_threads(lambda b: _k_error(cols, c_max, error, b[0], b[1]), bands)
    return error


def _bands(H: int) -> list[tuple[int, int]]:
    """Row bands, one a thread."""
    n = max(1, min(jit.threads(), H))
    edges = np.linspace(0, H, n + 1).astype(int)
    return [(int(a), int(b)) for a, b in itertools.pairwise(edges)]


@jit.compiled
def _decode(c):
    """sRGB -> linear, clamped to [0, 1] (the reference clamps its LDR input after decoding)."""
    v = c / f4(12.92) if c <= f4(0.04045) else math.pow((c + f4(0.055)) / f4(1.055), f4(2.4))
    return min(max(v, f4(0.0)), f4(1.0))


@jit.compiled
def _k_ycxcz(img, out, r0, r1):
    """Rows r0..r1 of ``out`` (3, H, W) = YCxCz of the sRGB image ``img`` (H, W, 3)."""
    M, iw = RGB_TO_XYZ, INV_WHITE
    for y in range(r0, r1):
        for x in range(img.shape[1]):
            r, g, b = _decode(img[y, x, 0]), _decode(img[y, x, 1]), _decode(img[y, x, 2])
            X = (M[0, 0] * r + M[0, 1] * g + M[0, 2] * b) * iw[0]
            Y = (M[1, 0] * r + M[1, 1] * g + M[1, 2] * b) * iw[1]
            Z = (M[2, 0] * r + M[2, 1] * g + M[2, 2] * b) * iw[2]
            out[0, y, x] = f4(116.0) * Y - f4(16.0)
            out[1, y, x] = f4(500.0) * (X - Y)
            out[2, y, x] = f4(200.0) * (Y - Z)


@jit.compiled
def _k_rows(src, taps, out):
    """``out[y, x] = sum_t taps[t] src[y, clamp(x + t - r)]``, added in t order (r = len(taps) // 2)."""
    H, W = src.shape
    K = taps.shape[0]
    r = K // 2
    line = np.empty(W + 2 * r, np.float32)
    acc = np.empty(W, np.float32)
    for y in range(H):
        for i in range(W + 2 * r):
            line[i] = src[y, min(max(i - r, 0), W - 1)]
        acc[:] = 0
        for t in range(K):
            w = taps[t]
            for x in range(W):
                acc[x] += w * line[x + t]
        out[y, :] = acc


@jit.compiled
def _k_cols(src, taps, out):
    """``out[y, x] = sum_t taps[t] src[clamp(y + t - r), x]``, added in t order."""
    H, W = src.shape
    K = taps.shape[0]
    r = K // 2
    acc = np.empty(W, np.float32)
    for y in range(H):
        acc[:] = 0
        for t in range(K):
            w = taps[t]
            row = src[min(max(y + t - r, 0), H - 1)]
            for x in range(W):
                acc[x] += w * row[x]
        out[y, :] = acc


@jit.compiled
def _lab_hunt(r, g, b):
    """Linear sRGB -> Hunt-adjusted L*a*b* [3], the reference's float32 steps."""
    M, iw = RGB_TO_XYZ, INV_WHITE
    X = (M[0, 0] * r + M[0, 1] * g + M[0, 2] * b) * iw[0]
    Y = (M[1, 0] * r + M[1, 1] * g + M[1, 2] * b) * iw[1]
    Z = (M[2, 0] * r + M[2, 1] * g + M[2, 2] * b) * iw[2]
    fx = math.pow(X, _THIRD) if X > _DELTA3 else _LAB_SLOPE * X + _LAB_OFFSET
    fy = math.pow(Y, _THIRD) if Y > _DELTA3 else _LAB_SLOPE * Y + _LAB_OFFSET
    fz = math.pow(Z, _THIRD) if Z > _DELTA3 else _LAB_SLOPE * Z + _LAB_OFFSET
    L = f4(116.0) * fy - f4(16.0)
    return L, f4(0.01) * L * (f4(500.0) * (fx - fy)), f4(0.01) * L * (f4(200.0) * (fy - fz))


@jit.compiled
def _filtered_lab(Yf, Cx, Cz):
    """Filtered YCxCz -> linear sRGB clamped to [0, 1] -> Hunt-adjusted L*a*b*."""
    M, w = XYZ_TO_RGB, WHITE
    y = (Yf + f4(16.0)) / f4(116.0)
    X, Y, Z = (y + Cx / f4(500.0)) * w[0], y * w[1], (y - Cz / f4(200.0)) * w[2]
    r = min(max(M[0, 0] * X + M[0, 1] * Y + M[0, 2] * Z, f4(0.0)), f4(1.0))
    g = min(max(M[1, 0] * X + M[1, 1] * Y + M[1, 2] * Z, f4(0.0)), f4(1.0))
    b = min(max(M[2, 0] * X + M[2, 1] * Y + M[2, 2] * Z, f4(0.0)), f4(1.0))
    return _lab_hunt(r, g, b)


@jit.compiled
def _k_error(planes, c_max, out, r0, r1):
    """Rows r0..r1 of the FLIP map from the filtered ``planes`` (2, 8, H, W): per image Y, Cx, Cz's two
    halves, then d/dx, d2/dx2, d/dy, d2/dy2 of the luminance.  E_c [3], E_f [4], FLIP [5]."""
    knee = _P_C * c_max
    below, above = _P_T / knee, c_max - knee
    for y in range(r0, r1):
        for x in range(out.shape[1]):
            p, q = planes[0], planes[1]
            L1, a1, b1 = _filtered_lab(p[0, y, x], p[1, y, x], p[2, y, x] + p[3, y, x])
            L2, a2, b2 = _filtered_lab(q[0, y, x], q[1, y, x], q[2, y, x] + q[3, y, x])
            d = math.pow(abs(L1 - L2) + math.sqrt((a1 - a2) * (a1 - a2) + (b1 - b2) * (b1 - b2)), _Q_C)
            color = d * below if d < knee else _P_T + ((d - knee) / above) * (f4(1.0) - _P_T)
            edge = abs(math.sqrt(p[4, y, x] * p[4, y, x] + p[6, y, x] * p[6, y, x])
                       - math.sqrt(q[4, y, x] * q[4, y, x] + q[6, y, x] * q[6, y, x]))
            point = abs(math.sqrt(p[5, y, x] * p[5, y, x] + p[7, y, x] * p[7, y, x])
                        - math.sqrt(q[5, y, x] * q[5, y, x] + q[7, y, x] * q[7, y, x]))
            feature = math.pow(_INV_SQRT2 * max(edge, point), _Q_F)
            out[y, x] = math.pow(color, f4(1.0) - feature)
