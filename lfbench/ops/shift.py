"""Sub-pixel translation of images: the *shift* of shift-and-sum (Eq. 9).

``sample_shifted(img, dy, dx)`` returns ``J(k, l) = I(k + dy, l + dx)``, the
form of the paper's Eq. 9.  In lfbench's sign convention (d > 0 nearer)
the refocusing shift of view (i, j) is ``dy = -(i - i_r) d_F``,
``dx = -(j - j_r) d_F``; :func:`refocus_offsets` computes those.

Interpolation (all separable, float32):

* ``nearest``  - rounds the offset; exact for integer shifts.
* ``bilinear`` - 2 taps per axis (default: what most refocusing code uses).
* ``bicubic``  - Keys' cubic convolution, a = -0.5, 4 taps per axis.
* ``fourier``  - exact band-limited phase shift; the image is padded by
  reflection before the FFT so that the periodic wrap does not bring the
  opposite border in.

Border policy (``border=``): samples that fall outside the image take the
value of the nearest edge pixel (``edge``, default: no dark frame in the
sum), or zero (``zero``: light leaving the frame is lost), or the mirror
image (``reflect``).  Integer shifts are exact with every interpolation.

Backends (``backend=``): fractional ``bilinear`` shifts go through OpenCV's
``warpAffine`` (``"opencv"``, default; float32, ``WARP_INVERSE_MAP``, the
border modes above), faster than the taps on a padded copy that
``"numpy"`` computes and the tests hold it to (max abs difference 1e-5 over
random shifts, every border; OpenCV >= 5 computes exact bilinear weights,
4.x quantised them to 1/32 px, which that test would catch).  Every other
interpolation, and integer shifts, use the numpy path.

A shift that varies across the image (a tilted focal plane: Eq. 9 with
``d_F(k, l)``) is :func:`sample_displaced`, ``J(k, l) = I(k + dy(k, l),
l + dx(k, l))``: the same taps and borders evaluated per pixel (nearest,
bilinear, bicubic; a Fourier phase ramp has one offset per image).
"""

from __future__ import annotations

import math

import numpy as np

from lfbench.core.validate import choice

INTERPOLATIONS = ("nearest", "bilinear", "bicubic", "fourier")
DISPLACED_INTERPOLATIONS = ("nearest", "bilinear", "bicubic")  # those with taps per pixel (sample_displaced)
BORDERS = ("edge", "zero", "reflect")
BACKENDS = ("opencv", "numpy")
_PAD_MODE = {"edge": "edge", "zero": "constant", "reflect": "symmetric"}
# A shift moves samples by at most this many image sizes: the padded copy is that much larger
# (the refocus stage already bounds |o| |d_F| by the image, Eq. 9).
_MAX_SHIFT_FACTOR = 4


def _check(interpolation: str, border: str) -> None:
    choice("interpolation", interpolation, INTERPOLATIONS)
    choice("border", border, BORDERS)


def _taps(frac: float, interpolation: str) -> tuple[np.ndarray, int]:
    """Weights and first tap offset for a fractional offset in [0, 1)."""
    if interpolation == "nearest":
        return (np.array([1.0]), 0) if frac < 0.5 else (np.array([1.0]), 1)
    if interpolation == "bilinear":
        return np.array([1.0 - frac, frac]), 0
    # Keys cubic convolution kernel, a = -0.5, taps at -1, 0, 1, 2.
    a = -0.5
    t = np.array([1 + frac, frac, 1 - frac, 2 - frac])
    w = np.where(
        t <= 1,
        (a + 2) * t**3 - (a + 3) * t**2 + 1,
        a * t**3 - 5 * a * t**2 + 8 * a * t - 4 * a,
    )
    return w, -1


def _shift_axis(img: np.ndarray, offset: float, axis: int, interpolation: str, border: str) -> np.ndarray:
    """J[k] = I[k + offset] along `axis` by direct taps on a padded copy."""
    if offset == 0:
        return img
    n = img.shape[axis]
    base = math.floor(offset)
    frac = offset - base
    weights, first = _taps(frac, interpolation)
    if frac == 0:
        weights, first = np.array([1.0]), 0
    lo_tap = base + first
    hi_tap = base + first + len(weights) - 1
    pad_lo = max(0, -lo_tap)
    pad_hi = max(0, hi_tap)
    pad = [(0, 0)] * img.ndim
    pad[axis] = (pad_lo, pad_hi)
    mode = _PAD_MODE[border]
    if border == "reflect" and (pad_lo > n or pad_hi > n):
        mode = "reflect" if n > 1 else "edge"
    p = np.pad(img, pad, mode=mode) if (pad_lo or pad_hi) else img
    out = None
    for t, w in enumerate(weights):
        start = pad_lo + lo_tap + t
        sl = [slice(None)] * img.ndim
        sl[axis] = slice(start, start + n)
        term = p[tuple(sl)]
        out = term * np.float32(w) if out is None else out + term * np.float32(w)
    return out


def _fourier_shift(img: np.ndarray, dy: float, dx: float, border: str) -> np.ndarray:
    """Band-limited shift by a phase ramp on a reflect/edge/zero-padded copy."""
    H, W = img.shape[:2]
    my = int(math.ceil(abs(dy))) + 8
    mx = int(math.ceil(abs(dx))) + 8
    pad = [(my, my), (mx, mx)] + [(0, 0)] * (img.ndim - 2)
    p = np.pad(img, pad, mode=_PAD_MODE[border]).astype(np.float64)
    Hp, Wp = p.shape[:2]
    ky = np.fft.fftfreq(Hp)[:, None]
    kx = np.fft.rfftfreq(Wp)[None, :]
    ramp = np.exp(2j * np.pi * (ky * dy + kx * dx))
    if img.ndim == 3:
        ramp = ramp[..., None]
    F = np.fft.rfft2(p, axes=(0, 1)) * ramp
    # The Nyquist bin of an even-length axis cannot carry a fractional shift
    # in a real signal; drop it (as every FFT-shift implementation must).
    if Hp % 2 == 0 and dy != round(dy):
        F[Hp // 2] = 0
    if Wp % 2 == 0 and dx != round(dx):
        F[:, -1] = 0
    out = np.fft.irfft2(F, s=(Hp, Wp), axes=(0, 1))
    return out[my : my + H, mx : mx + W].astype(np.float32)


def _opencv_bilinear(img: np.ndarray, dy: float, dx: float, border: str) -> np.ndarray:
    """``J(k, l) = I(k + dy, l + dx)`` by ``cv2.warpAffine`` (exact bilinear weights in OpenCV >= 5)."""
    import cv2

    mode = {"edge": cv2.BORDER_REPLICATE, "zero": cv2.BORDER_CONSTANT, "reflect": cv2.BORDER_REFLECT}[border]
    H, W = img.shape[:2]
    M = np.array([[1.0, 0.0, dx], [0.0, 1.0, dy]])
    src = np.ascontiguousarray(img, dtype=np.float32)
    if src.ndim == 3 and src.shape[2] > 4:  # warpAffine takes at most 4 channels
        return np.stack([_opencv_bilinear(src[..., c], dy, dx, border) for c in range(src.shape[2])], axis=-1)
    out = cv2.warpAffine(src, M, (W, H), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP, borderMode=mode,
                         borderValue=0)
    return out.reshape(src.shape)


def _opencv_integer(img: np.ndarray, dy: int, dx: int, border: str) -> np.ndarray:
    """``J(k, l) = I(k + dy, l + dx)`` for whole pixels: a copy with the border brought in (``cv2.warpAffine``
    with nearest sampling at an integer translation reads the source pixels themselves; equal to the
    numpy taps, tested).  Reflect only within one image size (beyond it the numpy path's rule applies)."""
    if dy == 0 and dx == 0:
        return np.array(img, dtype=np.float32, order="C")
    import cv2

    mode = {"edge": cv2.BORDER_REPLICATE, "zero": cv2.BORDER_CONSTANT, "reflect": cv2.BORDER_REFLECT}[border]
    H, W = img.shape[:2]
    src = np.ascontiguousarray(img, dtype=np.float32)
    if src.ndim == 3 and src.shape[2] > 4:
        return np.stack([_opencv_integer(src[..., c], dy, dx, border) for c in range(src.shape[2])], axis=-1)
    M = np.array([[1.0, 0.0, float(dx)], [0.0, 1.0, float(dy)]])
    out = cv2.warpAffine(src, M, (W, H), flags=cv2.INTER_NEAREST | cv2.WARP_INVERSE_MAP, borderMode=mode, borderValue=0)
    return out.reshape(src.shape)


def _opencv_remap(img: np.ndarray, y: np.ndarray, x: np.ndarray, border: str) -> np.ndarray:
    """``J(k, l) = I(y(k, l), x(k, l))``, bilinear, by ``cv2.remap`` (float32 positions)."""
    import cv2

    mode = {"edge": cv2.BORDER_REPLICATE, "zero": cv2.BORDER_CONSTANT, "reflect": cv2.BORDER_REFLECT}[border]
    src = np.ascontiguousarray(img, dtype=np.float32)
    if src.ndim == 3 and src.shape[2] > 4:  # remap takes at most 4 channels
        return np.stack([_opencv_remap(src[..., c], y, x, border) for c in range(src.shape[2])], axis=-1)
    out = cv2.remap(src, x.astype(np.float32), y.astype(np.float32), cv2.INTER_LINEAR, borderMode=mode, borderValue=0)
    return out.reshape(src.shape)


def sample_shifted(
    img: np.ndarray, dy: float, dx: float, *, interpolation: str = "bilinear", border: str = "edge",
    backend: str = "opencv",
) -> np.ndarray:
    """Return ``J(k, l) = I(k + dy, l + dx)`` for an ``(H, W)`` or ``(H, W, C)`` image."""
    _check(interpolation, border)
    choice("backend", backend, BACKENDS)
    img = np.asarray(img, dtype=np.float32)
    if img.ndim not in (2, 3):
        raise ValueError(f"sample_shifted: img must have shape (H, W) or (H, W, C), got {img.shape}")
    dy, dx = float(dy), float(dx)
    if not (math.isfinite(dy) and math.isfinite(dx)):
        raise ValueError(f"sample_shifted: the shift (dy, dx) must be finite, got ({dy}, {dx})")
    H, W = img.shape[:2]
    if max(abs(dy), abs(dx)) > _MAX_SHIFT_FACTOR * max(H, W):
        raise ValueError(f"sample_shifted: the shift (dy, dx) = ({dy:g}, {dx:g}) px must be at most {_MAX_SHIFT_FACTOR} "
                         f"times the {H}x{W} image's larger side (the padded copy grows with it)")
    if interpolation == "fourier" and (dy != round(dy) or dx != round(dx)):
        return _fourier_shift(img, dy, dx, border)
    if interpolation == "fourier":
        interpolation = "nearest"  # integer shift: exact either way
    if backend == "opencv" and interpolation == "bilinear" and (dy != round(dy) or dx != round(dx)):
        return _opencv_bilinear(img, dy, dx, border)
    if backend == "opencv" and dy == round(dy) and dx == round(dx) and (border != "reflect" or (abs(dy) <= H and abs(dx) <= W)):
        return _opencv_integer(img, int(dy), int(dx), border)
    out = _shift_axis(img, dy, 0, interpolation, border)
    out = _shift_axis(out, dx, 1, interpolation, border)
    return np.ascontiguousarray(out, dtype=np.float32)


def check_displaced(interpolation: str, border: str) -> None:
    """Refuse, before any work, what :func:`sample_displaced` does not compute (a per-pixel Fourier shift)."""
    if interpolation == "fourier":
        raise ValueError("interpolation='fourier' shifts a whole image by one offset; a shift that varies per pixel "
                         f"(a tilted focal plane) needs one of {', '.join(DISPLACED_INTERPOLATIONS)}")
    choice("interpolation", interpolation, DISPLACED_INTERPOLATIONS)
    choice("border", border, BORDERS)


def _tap_weights(pos: np.ndarray, interpolation: str) -> tuple[list[np.ndarray], np.ndarray]:
    """Per-pixel weights of the taps at ``first + t`` for sample positions `pos` (as :func:`_taps` has them)."""
    base = np.floor(pos)
    frac = pos - base
    base = base.astype(np.int64)
    if interpolation == "nearest":  # the one tap at floor + (frac >= 0.5), weight 1
        return [np.ones(pos.shape, np.float32)], base + (frac >= 0.5)
    if interpolation == "bilinear":
        return [(1.0 - frac).astype(np.float32), frac.astype(np.float32)], base
    a = -0.5  # Keys, taps at -1, 0, 1, 2 (distance t from the sample)
    out = []
    for t in (1 + frac, frac, 1 - frac, 2 - frac):
        near = (a + 2) * t**3 - (a + 3) * t**2 + 1
        far = a * t**3 - 5 * a * t**2 + 8 * a * t - 4 * a
        out.append(np.where(t <= 1, near, far).astype(np.float32))
    return out, base - 1


def _border_index(i: np.ndarray, n: int, border: str) -> tuple[np.ndarray, np.ndarray | None]:
    """Index into an axis of `n` samples for integer positions `i`, and (``zero``) which lie inside it."""
    if border == "edge":
        return np.clip(i, 0, n - 1), None
    if border == "zero":
        return np.clip(i, 0, n - 1), (i >= 0) & (i < n)
    m = np.mod(i, 2 * n)  # reflect: the symmetric mirror (edge sample repeated), periodic over 2n
    return np.where(m < n, m, 2 * n - 1 - m), None


def sample_displaced(img: np.ndarray, dy, dx, *, interpolation: str = "bilinear", border: str = "edge",
                     backend: str = "opencv") -> np.ndarray:
    """Return ``J(k, l) = I(k + dy(k, l), l + dx(k, l))`` for per-pixel offsets `dy`, `dx` (each ``(H, W)`` or a
    number) of an ``(H, W)`` or ``(H, W, C)`` image; float32.

    The taps of :func:`sample_shifted` (``nearest``, ``bilinear``, Keys ``bicubic``) weighted per pixel, with
    the same borders (``edge``, ``zero``, ``reflect``: the mirror that repeats the edge sample); for constant
    offsets the ``numpy`` backend equals :func:`sample_shifted`'s numpy backend to float32 rounding (tested).
    ``bilinear`` on the ``opencv`` backend (default) is ``cv2.remap`` with float32 sample positions (exact
    bilinear weights in OpenCV >= 5; within 1e-4 of the numpy taps, tested), about 10 times faster.
    """
    check_displaced(interpolation, border)
    choice("backend", backend, BACKENDS)
    img = np.asarray(img, dtype=np.float32)
    if img.ndim not in (2, 3):
        raise ValueError(f"sample_displaced: img must have shape (H, W) or (H, W, C), got {img.shape}")
    H, W = img.shape[:2]
    try:
        dy, dx = (np.broadcast_to(np.asarray(v, np.float64), (H, W)) for v in (dy, dx))
    except ValueError:
        raise ValueError(f"sample_displaced: dy and dx must be numbers or ({H}, W={W}) maps, got shapes "
                         f"{np.shape(dy)} and {np.shape(dx)}") from None
    if not (np.isfinite(dy).all() and np.isfinite(dx).all()):
        raise ValueError("sample_displaced: the offsets dy, dx must be finite")
    y = np.arange(H, dtype=np.float64)[:, None] + dy  # where J(k, l) reads I
    x = np.arange(W, dtype=np.float64)[None, :] + dx
    if backend == "opencv" and interpolation == "bilinear":
        return _opencv_remap(img, y, x, border)
    wy, y0 = _tap_weights(y, interpolation)
    wx, x0 = _tap_weights(x, interpolation)
    planes = np.ascontiguousarray(np.moveaxis(img.reshape(H, W, -1), -1, 0)).reshape(-1, H * W)  # 1-D takes gather fastest
    out = np.zeros((len(planes), H, W), np.float32)
    cols = [_border_index(x0 + u, W, border) for u in range(len(wx))]
    for t, w_y in enumerate(wy):
        r, r_in = _border_index(y0 + t, H, border)
        for (c, c_in), w_x in zip(cols, wx):
            w = w_y * w_x
            if border == "zero":
                w = np.where(r_in & c_in, w, np.float32(0))
            at = r * W + c
            for ch, plane in enumerate(planes):
                out[ch] += plane.take(at) * w
    return np.ascontiguousarray(np.moveaxis(out, 0, -1)).reshape(img.shape)


def refocus_offsets(offsets: np.ndarray, focus: float) -> np.ndarray:
    """Per-view sample offsets ``(dy, dx) = -(i - i_r, j - j_r) * d_F`` (Eq. 9, our sign)."""
    return -np.asarray(offsets, dtype=np.float64) * float(focus)


def shift_views(
    views: np.ndarray,
    offsets: np.ndarray,
    focus: float,
    *,
    interpolation: str = "bilinear",
    border: str = "edge",
) -> np.ndarray:
    """Eq. 9 for every view: ``(S, T, H, W, C)`` shifted towards focus d_F."""
    views = np.asarray(views, dtype=np.float32)
    shifts = refocus_offsets(offsets, focus)
    out = np.empty_like(views)
    S, T = views.shape[:2]
    for i in range(S):
        for j in range(T):
            dy, dx = shifts[i, j]
            out[i, j] = sample_shifted(views[i, j], dy, dx, interpolation=interpolation, border=border)
    return out
