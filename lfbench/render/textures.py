"""The built-in textures a scene references as ``$texdir/NAME.png``: scikit-image's bundled photographs and
procedural patterns (no downloads), written into the cache at render time (:meth:`lfbench.render.scene.Scene.write_textures`)."""

from __future__ import annotations

import functools
import io

import numpy as np


def _rgb(a: np.ndarray) -> np.ndarray:
    a = np.asarray(a)
    if a.ndim == 2:
        a = np.stack([a] * 3, axis=-1)
    return np.ascontiguousarray(a[..., :3].astype(np.uint8))


def _photo(name: str):
    def make() -> np.ndarray:
        import skimage.data

        # Flipped vertically: Mitsuba puts bitmap row 0 at v = 0, the bottom (local
        # y = -1) of a rectangle, so the built-in scenes' photos would stand on their heads.
        return _rgb(getattr(skimage.data, name)()[::-1])

    return make


def _checker(n: int = 16, size: int = 512) -> np.ndarray:
    """Coloured checkerboard: sharp edges in both axes (phase correlation, aliasing)."""
    k = (np.arange(size) * n // size)
    c = (k[:, None] + k[None, :]) % 2
    hue = (k[:, None] * 7 + k[None, :] * 3) % 5 / 4.0
    img = np.empty((size, size, 3))
    img[..., 0] = 0.25 + 0.7 * c * (0.5 + 0.5 * hue)
    img[..., 1] = 0.2 + 0.6 * (1 - c) + 0.15 * hue
    img[..., 2] = 0.3 + 0.5 * c * (1 - hue)
    return _rgb(np.clip(img, 0, 1) * 255)


def _noise(size: int = 512, sigma: float = 0.03, seed: int = 7, contrast: float = 1.0) -> np.ndarray:
    """Band-limited colour noise (deterministic): texture at all orientations, no aliasing; ``sigma`` its
    bandwidth (cycles per texel), ``contrast`` the share of the range it spans around mid-grey."""
    rng = np.random.default_rng(seed)
    F = np.fft.fft2(rng.random((size, size, 3)), axes=(0, 1))
    f = np.fft.fftfreq(size)
    F *= np.exp(-(f[:, None, None] ** 2 + f[None, :, None] ** 2) / (2 * sigma**2))
    t = np.real(np.fft.ifft2(F, axes=(0, 1)))
    t = (t - t.min()) / (t.max() - t.min())
    if contrast != 1.0:  # (the built-in "noise" keeps its bytes: scenes are hashed by them)
        t = 0.5 + contrast * (t - 0.5)
    return _rgb(t * 255)


def _stripes(size: int = 512, period: int = 16) -> np.ndarray:
    """Dark/light stripes with a colour ramp: strong edges for thin occluders."""
    x = np.arange(size)
    s = ((x // (period // 2)) % 2).astype(float)
    img = np.empty((size, size, 3))
    img[..., 0] = 0.15 + 0.8 * s[None, :]
    img[..., 1] = 0.1 + 0.5 * (x[:, None] / size)
    img[..., 2] = 0.2 + 0.3 * s[None, :]
    return _rgb(np.clip(img, 0, 1) * 255)


def _flat(rgb, size: int = 64) -> np.ndarray:
    """One colour everywhere: a textureless surface (nothing for a disparity estimator to match)."""
    return _rgb(np.broadcast_to(np.asarray(rgb, float) * 255, (size, size, 3)))


def _tiles(size: int = 512, period: int = 8) -> np.ndarray:
    """A repeated small motif (a dot on a tile), period ``period`` px: every match repeats at each period."""
    y, x = np.mgrid[0:size, 0:size] % period
    r = np.hypot(y - period / 2 + 0.5, x - period / 2 + 0.5)
    img = np.where(r[..., None] < period / 4, [0.85, 0.8, 0.3], [0.25, 0.35, 0.55])
    return _rgb(img * 255)


TEXTURES = {
    "astronaut": _photo("astronaut"),
    "coffee": _photo("coffee"),
    "chelsea": _photo("chelsea"),
    "rocket": _photo("rocket"),
    "camera": _photo("camera"),
    "brick": _photo("brick"),
    "grass": _photo("grass"),
    "gravel": _photo("gravel"),
    "checker": _checker,
    "noise": _noise,
    "stripes": _stripes,
    # procedural noise at other frequencies and contrasts, for the scene families (lfbench.render.families)
    "noise_fine": lambda: _noise(sigma=0.12, seed=11),
    "noise_coarse": lambda: _noise(sigma=0.008, seed=13),
    "noise_faint": lambda: _noise(sigma=0.03, seed=17, contrast=0.2),
    "stripes_fine": lambda: _stripes(period=6),
    # textureless and repetitive surfaces, for the hard-case families
    "flat_grey": lambda: _flat((0.5, 0.5, 0.5)),
    "flat_warm": lambda: _flat((0.8, 0.45, 0.25)),
    "flat_cool": lambda: _flat((0.2, 0.4, 0.7)),
    "tiles": _tiles,
}


@functools.lru_cache(maxsize=None)
def texture_png(name: str) -> bytes:
    """The PNG bytes of built-in texture `name` (8-bit sRGB, Mitsuba linearises it)."""
    if name not in TEXTURES:
        raise ValueError(f"unknown texture {name!r} referenced as $texdir/{name}.png; known: {sorted(TEXTURES)}")
    import imageio.v3 as iio

    buf = io.BytesIO()
    iio.imwrite(buf, TEXTURES[name](), extension=".png")
    return buf.getvalue()


