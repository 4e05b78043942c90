"""Camera blur: a Gaussian MTF of the rendered images, the one modelled property of scene sharpness.

A real camera's lens and sensor low-pass the image before it is sampled; our
Mitsuba views have only the pixel's box footprint (the film's ``box``
reconstruction filter).  How sharp the views are changes how badly a sparse
shift-and-sum aliases, so it moves rankings (``reports/sharpness/``): it is
a stated parameter of a render, not an accident of the renderer.

Model: every rendered image (each view and each thin-lens reference) is
convolved, in linear radiance, with an isotropic Gaussian of standard
deviation ``sigma`` px (``camera_blur``), i.e. multiplied in frequency by
the MTF ``exp(-2 pi^2 sigma^2 |w|^2)`` (w in cycles/px), on top of the pixel
box.  The same camera takes the views and the reference, so both
references see the same blur: the thin-lens image is blurred like the
views, and ``dense_sas`` (shift-and-sum of the blurred views) equals the
blurred shift-and-sum wherever the shifts are whole pixels (a Gaussian
commutes with shifts and sums; tested).

The ground truth is not blurred: disparity and depth stay the geometry of
one pixel-centre ray per pixel.

Implementation: the MTF multiplies the FFT of the image mirrored at its
borders (:func:`gaussian_mtf`; a sampled Gaussian kernel would not be this
MTF below about 0.7 px).  The renderer caches the sharp render and derives a blurred
light field from it on each load (about 1 s for 9x9 x 512^2), so blur values
share one render; the blurred light field's ``cache_key`` includes the blur
(:func:`lfbench.render.cache.cache_key`) and its meta records
``camera_blur_px``.  The noise floors in the meta (``noise_psnr_views``,
each reference's ``noise_psnr``) are those of the sharp render: a lower
bound once blurred, as the blur only averages noise away.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from lfbench.core.lightfield import LightField, Reference
from lfbench.render.errors import RenderArgumentError

#: The largest camera blur accepted, px (far beyond any camera's).
MAX_CAMERA_BLUR = 16.0
_TRUNCATE = 4.0  # mirrored border, in sigmas


#: What a camera blur must be, as the errors of the library, the suites and the CLI say it.
CAMERA_BLUR_RULE = f"a Gaussian sigma in px within [0, {MAX_CAMERA_BLUR:g}]"


def is_camera_blur(value) -> bool:
    """A real number in [0, :data:`MAX_CAMERA_BLUR`] (not a bool)."""
    real = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))
    return bool(real and math.isfinite(value) and 0.0 <= value <= MAX_CAMERA_BLUR)


def check_camera_blur(value, name: str = "camera_blur") -> float:
    """``value`` as a float in [0, :data:`MAX_CAMERA_BLUR`] px, else a RenderArgumentError (a ValueError) naming `name`."""
    if not is_camera_blur(value):
        raise RenderArgumentError(name, f" must be {CAMERA_BLUR_RULE}, got {value!r}")
    return float(value) + 0.0


@functools.lru_cache(maxsize=8)
def _mtf(Hp: int, Wp: int, sigma: float) -> np.ndarray:
    """``exp(-2 pi^2 sigma^2 |w|^2)`` on the rfft2 grid of an ``Hp x Wp`` image, float32, read-only."""
    from scipy import fft

    fy = fft.fftfreq(Hp)[:, None]
    fx = fft.rfftfreq(Wp)[None, :]
    mtf = np.exp(-2.0 * np.pi ** 2 * sigma ** 2 * (fy ** 2 + fx ** 2)).astype(np.float32)
    mtf.flags.writeable = False
    return mtf


def gaussian_mtf(image: np.ndarray, sigma: float) -> np.ndarray:
    """`image` (H, W[, C]) through the Gaussian MTF ``exp(-2 pi^2 sigma^2 |w|^2)`` (float32; a copy at sigma 0).

    Applied in frequency, so that it is the stated MTF at every sigma: a
    sampled Gaussian kernel is not (at sigma = 0.25 px its taps are
    ``exp(-8)``, an identity, where the MTF's impulse response has variance
    0.0625 px^2).  The image is mirrored by ``ceil(4 sigma) + 2`` px on each
    side (``"symmetric"``, OpenCV's ``BORDER_REFLECT``) before the FFT, so the
    FFT's wrap-around reaches only mirrored content, and cropped after.
    """
    return _mtf_applied(image, check_camera_blur(sigma, "sigma"))


def _mtf_applied(image: np.ndarray, sigma: float) -> np.ndarray:
    """:func:`gaussian_mtf` of a checked `sigma` (a float in [0, :data:`MAX_CAMERA_BLUR`])."""
    from scipy import fft

    img = np.asarray(image, dtype=np.float32)
    if sigma == 0.0:
        return img.copy()
    if img.ndim not in (2, 3):
        raise ValueError(f"image must be (H, W) or (H, W, C), got shape {img.shape}")
    pad = int(math.ceil(_TRUNCATE * sigma)) + 2
    widths = [(pad, pad), (pad, pad)] + [(0, 0)] * (img.ndim - 2)
    padded = np.pad(img, widths, mode="symmetric")  # float32: scipy.fft keeps single precision (error ~1e-7)
    Hp, Wp = padded.shape[:2]
    mtf = _mtf(Hp, Wp, sigma)  # the same for every view of a light field: computed once
    if img.ndim == 3:
        mtf = mtf[..., None]
    spec = fft.rfft2(padded, axes=(0, 1), workers=-1)
    out = fft.irfft2(spec * mtf, s=(Hp, Wp), axes=(0, 1), workers=-1)
    H, W = img.shape[:2]
    return np.ascontiguousarray(out[pad:pad + H, pad:pad + W], dtype=np.float32)


def blur_lightfield(lf: LightField, sigma: float, *, cache_key: str | None = None) -> LightField:
    """A new light field whose views and references are `lf`'s through :func:`gaussian_mtf` (ground truth kept).

    ``meta["camera_blur_px"] = sigma``; ``meta["cache_key"]`` becomes
    `cache_key` when given (the sharp render's key moves to
    ``meta["sharp_cache_key"]``).  At sigma 0 `lf` itself is returned.
    """
    sigma = check_camera_blur(sigma)
    if sigma == 0.0:
        lf.meta.setdefault("camera_blur_px", 0.0)
        return lf
    S, T = lf.grid_shape
    views = np.empty(lf.views.shape, np.float32)
    for i in range(S):
        for j in range(T):
            views[i, j] = _mtf_applied(lf.views[i, j], sigma)
    refs = [Reference(r.focus, r.aperture, _mtf_applied(r.image, sigma), {**r.meta, "camera_blur_px": sigma})
            for r in lf.references]
    meta = dict(lf.meta)
    meta["camera_blur_px"] = sigma
    meta["camera_blur_model"] = "Gaussian MTF of the rendered images, linear radiance (lfbench.render.camera)"
    if cache_key is not None:
        meta["sharp_cache_key"] = lf.meta.get("cache_key")
        meta["cache_key"] = cache_key
    return LightField(views, geometry=lf.geometry, disparity=lf.disparity, depth=lf.depth, view_coords=lf.view_coords,
                      references=refs, meta=meta)
