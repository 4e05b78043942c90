"""Eq. 12 of Alain & Smolic 2021: blurred background, all-in-focus image, blurred foreground, back to front.

Shared by the layered methods (``spatio_angular``, ``spatio_angular_ms``,
``sibr``), which blur the background and the foreground bins apart (Eq. 11's
numerators and denominators, :class:`lfbench.ops.masked_blur.LayerSums`) and
composite them over the all-in-focus image (Algorithm 1, lines 2 and 8-10).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lfbench.core.rules import in_focus_threshold
from lfbench.core.validate import choice
from lfbench.ops import jit
from lfbench.ops.matting import Matting, soft_masks

DENOMINATORS = ("alpha_F", "one")
FOREGROUND_ALPHAS = ("binary", "coverage")
_EPS = 1e-6  # masses below this are numerical noise (kernel masses sum to 1)


def all_in_focus_image(lf, position) -> np.ndarray:
    """Algorithm 1, line 2: the all-in-focus image I_{i_r, j_r} at grid ``position``.

    At a grid view it is that view; between views the paper suggests view
    synthesis, which is not done here: the refocus position must be a view.
    """
    ij = lf.view_index(position)
    if ij is None:
        raise ValueError(f"centre {position} is no view of the grid; this method needs the all-in-focus image there")
    return lf.views[ij]


@dataclass(frozen=True)
class Rule:
    """The options of Eq. 12 (:func:`composite`): its denominator term, its alpha_f and the masks' mattes.

    Attributes
    ----------
    denominator : {"alpha_F", "one"}
        ``X`` of Eq. 12 (:func:`composite`).
    foreground_alpha : {"coverage", "binary"}
        alpha_f of Eq. 12 (:func:`composite`).
    matting : Matting or None
        None (default): the masks as Eq. 8 and alpha_f give them; else their
        guided mattes (:func:`matted`).
    """

    denominator: str = "alpha_F"
    foreground_alpha: str = "coverage"
    matting: Matting | None = None

    def __post_init__(self):
        choice("denominator", self.denominator, DENOMINATORS)
        choice("foreground_alpha", self.foreground_alpha, FOREGROUND_ALPHAS)
        if self.matting is not None and not isinstance(self.matting, Matting):
            raise ValueError(f"matting must be None or a lfbench.ops.matting.Matting, got {self.matting!r}")


def composite(
    centre: np.ndarray,
    D: np.ndarray,
    focus: float,
    aperture: float,
    bg: tuple[np.ndarray, np.ndarray],
    fg: tuple[np.ndarray, np.ndarray],
    **rule,
) -> np.ndarray:
    """Eq. 12: ``bg`` and ``fg`` are the (numerator, denominator) of Eq. 11 at full resolution.

    ``rule``: the keywords of :class:`Rule` (``denominator``, ``foreground_alpha``, ``matting``).

    ``I_r = ((I_b^n (1-a_F) + I a_F)(1-a_f) + I_f^n a_f) / ((I_b^d (1-a_F) + X)(1-a_f) + I_f^d a_f)``

    * ``X``: the paper prints ``+ 1``; we read it as a misprint of ``+ a_F``
      (``denominator="alpha_F"``, default).  With ``+ 1`` a blurred
      background pixel (a_F = 0, I_b^d ~ 1) is divided by ~2: the background
      comes out about half as bright, while the in-focus region is unchanged;
      ``+ a_F`` makes the background term a proper normalised average.
      ``denominator="one"`` keeps the printed form for comparison.
    * ``a_F = |D - d_F| <= 1/(2 rho_A)`` (Eq. 8), binary.
    * ``a_f``: ``"binary"`` is the paper's ``I_f^d > 0`` (with a 1e-6 floor
      against FFT round-off): the blurred foreground is opaque wherever any of
      it lands, so a foreground's soft rim hides the background that SAS (and
      a real lens) shows through it (29.7 dB against SAS on the dense
      two-plane test, against 41.4 dB with coverage).  ``"coverage"``
      (default) composites the normalised foreground ``I_f^n / I_f^d`` over
      the rest with opacity ``min(I_f^d, 1)``, which lets the background show
      through a foreground's blurred rim (partial occlusion, as in SAS);
      inside the foreground (``I_f^d = 1``) both agree.
    * Never divides by zero: where a denominator is below 1e-6 (no light
      reaches a pixel: only possible through round-off) the centre view is used.
    * ``matting`` (a :class:`lfbench.ops.matting.Matting`; None, default:
      the masks as above): the masks of the three parts, in focus
      ``a_F (1 - a_f)``, foreground ``a_f`` and background
      ``(1 - a_F)(1 - a_f)``, are replaced by their guided mattes with the
      centre view as the guide (:func:`matted`).

    Runs as one compiled pass (:func:`lfbench.ops.jit.composite_pixels`, the
    same float64 arithmetic per pixel: bit-identical to the numpy below, which
    ``LFBENCH_JIT=0`` runs); with ``matting``, the pixels whose mattes differ
    from the masks are then recomposited in numpy float64 (:func:`matted`).
    """
    rule = Rule(**rule)
    denominator, foreground_alpha = rule.denominator, rule.foreground_alpha
    threshold = in_focus_threshold(aperture) + 1e-12  # Eq. 8's |D - d_F| bound
    if rule.matting is not None:
        plain = composite(centre, D, focus, aperture, bg, fg, denominator=denominator,
                          foreground_alpha=foreground_alpha)
        return matted(plain, centre, D, (focus, threshold), bg, fg, (denominator == "one",
                      foreground_alpha == "binary", rule.matting))
    if jit.enabled():  # one compiled pass, the same float64 arithmetic per pixel (the numpy below is its reference)
        out = np.empty((*np.shape(D), 3), np.float32)
        f32 = lambda x: np.ascontiguousarray(x, dtype=np.float32)  # noqa: E731
        jit.composite_pixels(f32(centre), np.ascontiguousarray(D), (float(focus), float(threshold)),
                             (f32(bg[0]), f32(bg[1])), (f32(fg[0]), f32(fg[1])),
                             (denominator == "one", foreground_alpha == "binary", _EPS), out)
        return out
    centre = np.asarray(centre, dtype=np.float64)
    # line 8: alpha_F (Eq. 8)
    aF = (np.abs(np.asarray(D, np.float64) - focus) <= threshold).astype(np.float64)
    nb, db = (np.asarray(x, np.float64) for x in bg)
    nf, df = (np.asarray(x, np.float64) for x in fg)
    X = aF if denominator == "alpha_F" else 1.0
    back_n = nb * (1 - aF)[..., None] + centre * aF[..., None]
    back_d = db * (1 - aF) + X
    if foreground_alpha == "binary":
        af = (df > _EPS).astype(np.float64)  # line 9: alpha_f = I_f^d > 0
        num = back_n * (1 - af)[..., None] + nf * af[..., None]
        den = back_d * (1 - af) + df * af
        ok = den > _EPS
        out = np.where(ok[..., None], num / np.where(ok, den, 1.0)[..., None], centre)
    else:
        okb = back_d > _EPS
        B = np.where(okb[..., None], back_n / np.where(okb, back_d, 1.0)[..., None], centre)
        okf = df > _EPS
        F = nf / np.where(okf, df, 1.0)[..., None]
        a = np.where(okf, np.minimum(df, 1.0), 0.0)[..., None]
        out = B * (1 - a) + F * a
    return out.astype(np.float32)


def matted(plain, centre, D, in_focus, bg, fg, rule) -> np.ndarray:
    """Eq. 12 with its masks replaced by guided mattes: ``plain`` (Eq. 12 as :func:`composite` gives it) where
    the mattes are the masks themselves.

    ``in_focus = (d_F, threshold)`` of Eq. 8; ``rule = (plus_one, binary, matting)``.  With the three parts
    ``m_F = a_F (1 - a_f)`` (in focus), ``m_f = a_f`` (foreground), ``m_b = (1 - a_F)(1 - a_f)``
    (background), a partition of the image, Eq. 12 is

    ``I_r = I m_F + (I_b^n / (I_b^d + X_b)) m_b + (I_f^n / I_f^d) m_f``

    (``X_b`` = 1 for the printed ``+ 1``, else 0; a normalised part whose denominator is under 1e-6 is the
    centre view).  :func:`lfbench.ops.matting.soft_masks` replaces (m_F, m_f, m_b) by their guided mattes
    with the all-in-focus centre view as the guide.  Where the mattes are the masks (away from the masks'
    edges: every mask constant over the ``4 r + 1`` square) this is Eq. 12 itself, and those pixels are
    ``plain``'s, bit for bit; the formula above gives the others.
    """
    focus, threshold = in_focus
    plus_one, binary, matting = rule
    centre = np.asarray(centre, dtype=np.float64)
    aF = (np.abs(np.asarray(D, np.float64) - focus) <= threshold).astype(np.float64)  # Eq. 8
    nb, db = (np.asarray(x, np.float64) for x in bg)
    nf, df = (np.asarray(x, np.float64) for x in fg)
    okf = df > _EPS
    af = okf.astype(np.float64) if binary else np.where(okf, np.minimum(df, 1.0), 0.0)
    masks = np.stack([aF * (1 - af), af, (1 - aF) * (1 - af)])
    alphas = soft_masks(centre, masks, matting.radius, matting.eps)
    changed = np.any(alphas != masks, axis=0)
    if not changed.any():
        return plain
    back_d = db + (1.0 if plus_one else 0.0)
    okb = back_d > _EPS
    B = np.where(okb[..., None], nb / np.where(okb, back_d, 1.0)[..., None], centre)
    F = np.where(okf[..., None], nf / np.where(okf, df, 1.0)[..., None], centre)
    m_F, m_f, m_b = (a[..., None] for a in alphas)
    out = np.array(plain, dtype=np.float32, copy=True)
    out[changed] = (centre * m_F + B * m_b + F * m_f)[changed]
    return out
