"""How finely the renderer samples: :class:`RenderQuality` and the noise-matched samples per pixel.

Noise floor: the centre view and every reference are rendered twice with
different seeds; the PSNR between the two (data range 1, linear RGB) is the
*two-seed PSNR* stored in the metadata (``noise_psnr_views``, and
``noise_psnr`` in each reference's meta).  The samples per pixel are chosen
to reach a target two-seed PSNR rather than fixed: two pilot pairs (4 and 16
spp for views, 16 and 64 for references) measure how the noise falls with
spp (variance ~ spp^-k, k clamped to [1, 2]); the extrapolated spp (times a
1.2 margin, capped) is rendered as a pair and measured, with one correction
step if it fell short; a :class:`NoiseTargetWarning` says when the cap stops
it (targets, caps and the seed: :class:`RenderQuality`).  The stored image is
the first of the final pair, so the recorded floor is measured, not
extrapolated.  Sampler: ``multijitter`` (stratified), whose error falls much
faster than independent sampling's for these smooth pixel/lens integrals.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from lfbench.core.imaging import psnr
from lfbench.render.arguments import MAX_SEED, MAX_SPP, MAX_TARGET_DB, check_int
from lfbench.render.errors import RenderArgumentError

# Multi-jittered sampling: pixel-footprint and lens integrals are smooth
# almost everywhere, so its error falls faster with spp than independent
# sampling's (up to k = 2 in spp_for against k = 1).
SAMPLER = "multijitter"
PILOT_SPP_VIEW = (4, 16)
PILOT_SPP_REFERENCE = (16, 64)
VIEW_SPP_CAP = 256
REFERENCE_SPP_CAP = 4096
_SPP_MARGIN = 1.2


class NoiseTargetWarning(UserWarning):
    """The spp cap stopped the renderer before the noise target was reached."""


class NoiseTarget(NamedTuple):
    """Two-seed PSNR target of one kind of image, its pilot spp pair and its spp cap."""

    db: float
    pilot_spp: tuple[int, int]
    cap: int


@dataclass(frozen=True)
class RenderQuality:
    """How finely a light field is sampled: noise targets, spp caps and the seed.

    view_target_db, reference_target_db : float
        Two-seed PSNR (dB, data range 1, linear RGB) that choose the samples
        per pixel of the views and of each thin-lens reference.
        At most :data:`~lfbench.render.arguments.MAX_TARGET_DB`.
    view_spp_cap, reference_spp_cap : int
        The most samples per pixel either gets (1 ..
        :data:`~lfbench.render.arguments.MAX_SPP`); a
        :class:`NoiseTargetWarning` says when a cap stops short of its target.
    seed : int
        Base of every sampler seed (views, noise pairs, references), 0 ..
        :data:`~lfbench.render.arguments.MAX_SEED`.

    The views' fields are part of the cache key
    (:func:`lfbench.render.cache.cache_key`); the references' are not (a
    cached light field gains references later).
    """

    view_target_db: float = 45.0
    reference_target_db: float = 50.0
    view_spp_cap: int = VIEW_SPP_CAP
    reference_spp_cap: int = REFERENCE_SPP_CAP
    seed: int = 0

    def __post_init__(self):
        for name in ("view_target_db", "reference_target_db"):
            v = getattr(self, name)
            real = isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, (bool, np.bool_))
            if not (real and math.isfinite(v) and 0 < v <= MAX_TARGET_DB):
                raise RenderArgumentError(name, f" must be a finite number of dB in (0, {MAX_TARGET_DB:g}], got {v!r}")
        for name in ("view_spp_cap", "reference_spp_cap"):
            object.__setattr__(self, name, check_int(name, getattr(self, name), 1, MAX_SPP))
        object.__setattr__(self, "seed", check_int("seed", self.seed, 0, MAX_SEED))

    @property
    def view_target(self) -> NoiseTarget:
        return NoiseTarget(self.view_target_db, PILOT_SPP_VIEW, self.view_spp_cap)

    @property
    def reference_target(self) -> NoiseTarget:
        return NoiseTarget(self.reference_target_db, PILOT_SPP_REFERENCE, self.reference_spp_cap)


def check_quality(quality, caller: str) -> RenderQuality:
    """`quality` when it is a :class:`RenderQuality` (its fields are checked when it is made), else TypeError."""
    if not isinstance(quality, RenderQuality):
        raise TypeError(f"{caller}() quality must be a RenderQuality, got {type(quality).__name__}")
    return quality


def sample_count(n: int) -> int:
    """The count Mitsuba's multijitter sampler really uses for `n`: a x b, a = floor(sqrt n)."""
    a = max(1, math.isqrt(int(n)))
    return a * math.ceil(n / a)


def spp_for(target_db: float, pilots, cap: int) -> int:
    """Extrapolate the two-seed PSNR on log(spp) from two pilot pairs.

    Noise variance ~ spp^-k; k is measured from the two pilots and clamped to
    [1, 2] (independent sampling: k = 1, +3 dB per doubling; multi-jitter on
    smooth integrands approaches k = 2), then ``spp = p2 * 10^((target -
    psnr2) / (10 k))`` times a 1.2 margin, capped.
    """
    (p1, db1), (p2, db2) = pilots
    if not math.isfinite(db2):
        return p2
    k = (db2 - db1) / (10 * math.log10(p2 / p1)) if math.isfinite(db1) else 2.0
    k = min(2.0, max(1.0, k))
    need = p2 * 10 ** ((target_db - db2) / (10 * k)) * _SPP_MARGIN
    # Never below the first pilot: the extrapolation does not hold beneath it
    # (1 spp multi-jitter is plain random sampling).
    return sample_count(int(min(cap, max(p1, math.ceil(need)))))


def noise_matched(render, target: NoiseTarget, seed: int, what: str):
    """Render a pair at the spp that reaches `target.db` two-seed PSNR.

    Returns (image, spp, psnr, pilots); the image is the first of the final
    pair, the PSNR is measured on that pair.
    """
    cap = target.cap
    pilots = []
    for n, p in enumerate(target.pilot_spp):
        pilots.append((p, psnr(render(p, seed + 2 * n), render(p, seed + 2 * n + 1))))
    spp = spp_for(target.db, pilots, cap)
    img = render(spp, seed + 10)
    got = psnr(img, render(spp, seed + 11))
    if got < target.db and spp < cap:
        # One correction from the last two measurements (the pilots can mislead
        # when the target lies far beyond them).
        pilots_final = [pilots[-1], (spp, got)] if spp > pilots[-1][0] else pilots
        spp2 = max(spp + 1, spp_for(target.db, pilots_final, cap))
        spp2 = sample_count(min(cap, spp2))
        if spp2 > spp:
            spp = spp2
            img = render(spp, seed + 12)
            got = psnr(img, render(spp, seed + 13))
    if got < target.db:
        why = f"the cap of {cap} spp" if spp >= cap else "the extrapolation"
        warnings.warn(
            f"{what}: two-seed PSNR {got:.1f} dB at {spp} spp is below the target {target.db:.1f} dB "
            f"(stopped by {why}); raise the cap or lower the target",
            NoiseTargetWarning,
            stacklevel=3,
        )
    return img, spp, got, [{"spp": p, "psnr_db": db} for p, db in pilots]
