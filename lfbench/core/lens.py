"""The lens of a refocused image beyond (d_F, rho_A): aperture shape, tilted focal plane, viewpoint.

The paper's protocol refocuses the centre view on a flat focal plane through a round aperture.  Its
extensions (Sec. 3 and 5: "any target aperture shape", tilt-shift, other viewpoints) change how the
image is taken, and a reference for such an image must be rendered with the same lens.  A
:class:`Lens` says how, in the units of one light field's grid:

* ``aperture`` - the aperture's fields as the methods' parameters name them (``aperture_shape``,
  ``blades``, ``rotation``, ``inner``, ``mask``; :class:`lfbench.ops.aperture.Aperture`); empty for
  the disk;
* ``tilt`` - ``(g_x, g_y)``, px per view step per px: the focal plane ``d_F(x, y) = d_F + g_x x + g_y y``
  (:func:`lfbench.core.rules.focus_plane`); ``(0, 0)`` for the flat plane;
* ``offset`` - the viewpoint ``(i_r - i_c, j_r - j_c)`` in view steps from the centre view; ``(0, 0)``
  for the centre view.

:meth:`Lens.key` is its identity (a stored reference's ``meta["lens"]``, a cache key): defaults are left
out, so the paper's lens has the key ``{}`` and every reference made before lenses existed is the paper's.
:meth:`Lens.on_subgrid` gives the same physical lens in a sub-grid's view steps (disparities, so tilts,
grow by alpha_s; offsets shrink by it), and :func:`key_on_subgrid` the same for a stored key (a reference's
``meta["lens"]``); :func:`same_key` compares two keys with a float tolerance.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field
from pathlib import Path

from lfbench.core.validate import is_real_number

#: The aperture fields a lens may set, with the disk's values (those of every method's parameters).
APERTURE_FIELDS = {"aperture_shape": "disk", "blades": 6, "rotation": 0.0, "inner": 0.0, "mask": ""}


@dataclass(frozen=True)
class Lens:
    """How a refocused image is taken besides (d_F, rho_A); the default is the paper's (module docstring)."""

    aperture: dict = field(default_factory=dict)
    tilt: tuple[float, float] = (0.0, 0.0)
    offset: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self):
        if not isinstance(self.aperture, dict):
            raise ValueError(f"lens aperture must be a table of {', '.join(APERTURE_FIELDS)}, got {self.aperture!r}")
        unknown = sorted(set(self.aperture) - set(APERTURE_FIELDS))
        if unknown:
            raise ValueError(f"lens aperture: unknown field {', '.join(unknown)} (known: {', '.join(APERTURE_FIELDS)})")
        object.__setattr__(self, "tilt", _pair("tilt", self.tilt))
        object.__setattr__(self, "offset", _pair("offset", self.offset))

    @property
    def is_default(self) -> bool:
        """Whether this is the paper's lens: a disk, a flat plane, the centre view."""
        return not self.key()

    @property
    def shaped(self) -> bool:
        """Whether the aperture is other than the disk."""
        return "aperture" in self.key()

    @property
    def tilted(self) -> bool:
        return self.tilt != (0.0, 0.0)

    def aperture_params(self) -> dict:
        """The aperture fields with the disk's defaults filled in (what a method's parameters take)."""
        return {**APERTURE_FIELDS, **self.aperture}

    def key(self) -> dict:
        """The lens's identity, JSON-able, defaults left out (``{}`` for the paper's lens); a mask file is
        named by the sha256 of its bytes, so a moved file is the same lens and an edited one is not."""
        out = {}
        ap = {k: v for k, v in self.aperture_params().items() if v != APERTURE_FIELDS[k]}
        if ap.get("aperture_shape", "disk") != "polygon":  # blades and rotation of a disk mean nothing
            ap.pop("blades", None)
        if "mask" in ap:
            ap["mask"] = _file_digest(ap["mask"])
        if ap:
            out["aperture"] = dict(sorted(ap.items()))
        if self.tilted:
            out["tilt"] = list(self.tilt)
        if self.offset != (0.0, 0.0):
            out["offset"] = list(self.offset)
        return out

    def on_subgrid(self, alpha_s: int) -> "Lens":
        """The same lens in the view steps of the sub-grid of every alpha_s-th view."""
        a = int(alpha_s)
        return Lens(dict(self.aperture), (self.tilt[0] * a, self.tilt[1] * a), (self.offset[0] / a, self.offset[1] / a))

    def label(self) -> str:
        """A short text for tables and messages: ``"polygon 6, tilt (0.01, 0), view (+2, -2)"``; ``"paper"``."""
        k = self.key()
        parts = []
        if "aperture" in k:
            ap = self.aperture_params()
            shape = ap["aperture_shape"]
            extra = {"polygon": f" {ap['blades']}", "ring": f" {ap['inner']:g}", "mask": f" {Path(str(ap['mask'])).name}"}
            parts.append(shape + extra.get(shape, ""))
        if "tilt" in k:
            parts.append(f"tilt ({self.tilt[0]:g}, {self.tilt[1]:g})")
        if "offset" in k:
            parts.append(f"view ({self.offset[0]:+g}, {self.offset[1]:+g})")
        return ", ".join(parts) or "paper"


def _pair(name: str, value) -> tuple[float, float]:
    try:
        ok = len(value) == 2 and not isinstance(value, (str, bytes)) and all(is_real_number(v) for v in value)
    except TypeError:
        ok = False
    if not ok or not all(math.isfinite(float(v)) for v in value):
        raise ValueError(f"lens {name} must be a pair of finite real numbers, got {value!r}")
    return float(value[0]) + 0.0, float(value[1]) + 0.0


def _file_digest(path) -> str:
    """``sha256:<16 hex>`` of a mask file's bytes; a ValueError naming the file when it cannot be read."""
    p = Path(str(path))
    try:
        return "sha256:" + hashlib.sha256(p.read_bytes()).hexdigest()[:16]
    except OSError as e:
        raise ValueError(f"lens aperture mask {str(p)!r} cannot be read: {e.strerror or e}") from None


def key_on_subgrid(key: dict, alpha_s: int) -> dict:
    """A stored lens key (:meth:`Lens.key`) in the view steps of the sub-grid of every alpha_s-th view.

    The key's own arithmetic of :meth:`Lens.on_subgrid` (``tilt * alpha_s``, ``offset / alpha_s``, the
    aperture as it is), so ``key_on_subgrid(lens.key(), a) == lens.on_subgrid(a).key()``; it works on the
    key alone because a mask's key is the digest of its file, which cannot be made back into a Lens.
    """
    if not isinstance(key, dict):
        raise ValueError(f"lens key must be a table (Lens.key()), got {key!r}")
    a = int(alpha_s)
    out = dict(key)
    if "tilt" in out:
        gx, gy = _pair("tilt", out["tilt"])
        out["tilt"] = [gx * a, gy * a]
    if "offset" in out:
        oi, oj = _pair("offset", out["offset"])
        out["offset"] = [oi / a, oj / a]
    return out


def lens_key(lens) -> dict:
    """The key of `lens`: a :class:`Lens`'s :meth:`Lens.key`, a key as it is, ``{}`` for None (the paper's)."""
    if lens is None:
        return {}
    if isinstance(lens, Lens):
        return lens.key()
    if isinstance(lens, dict):
        return lens
    raise ValueError(f"lens must be an lfbench Lens, its key (a table) or None, got {type(lens).__name__}")


def same_key(a: dict, b: dict, tol: float = 1e-6) -> bool:
    """Whether two lens keys name one lens: the same fields, text equal, numbers within ``tol`` relative
    (at least ``tol`` absolute, :meth:`lfbench.core.model.LightField.reference`'s tolerance)."""
    if set(a) != set(b):
        return False
    return all(_same_value(a[k], b[k], tol) for k in a)


def _same_value(x, y, tol: float) -> bool:
    if isinstance(x, dict) and isinstance(y, dict):
        return same_key(x, y, tol)
    if isinstance(x, (list, tuple)) and isinstance(y, (list, tuple)):
        return len(x) == len(y) and all(_same_value(u, v, tol) for u, v in zip(x, y))
    if is_real_number(x) and is_real_number(y):
        return abs(float(x) - float(y)) <= tol * max(1.0, abs(float(y)))
    return x == y
