"""Perturbed ground-truth disparity: the disparity sources of a robustness sweep.

A suite's ``disparity`` list accepts, besides ``gt``, ``estimated`` and ``none``, labels of the ground
truth with errors added::

    gt+noise:SIGMA              Gaussian noise of standard deviation SIGMA on every pixel
    gt+outliers:RATE            that fraction of the pixels set to a wrong layer
    gt+outliers:RATE+noise:SIGMA   both (the outliers first, then the noise on every pixel)

* **Units.** SIGMA is in px per view step of the **full** grid, like the suite's disparities: on the
  sub-grid of alpha_s the map is in px per sub-grid step (``lf.disparity_scale``), and so is the
  noise, ``SIGMA * alpha_s``.  RATE is a fraction in [0, 1].
* **Outliers** (wrong layers). Exactly ``round(RATE * H * W)`` pixels of each map take the value
  of another, random pixel of the same map: a disparity the scene has, so a plausible wrong layer.
  A draw within a tenth of the map's range (``max - min``) of the pixel's own value is the same
  layer, not a wrong one, and is drawn again, up to :data:`OUTLIER_DRAWS` times; a pixel whose
  draws all fall on its own layer (a map of one plane) keeps the last one.
* **Determinism.** The random numbers come from a seed of the scene's identity (``seed_key``: the
  runner passes ``PRESET/SCENE``, the group's preset and the scene's name) and the kind of
  perturbation (``noise``, ``outliers``), not its size.  Not the scene's cache key: that changes with
  the renderer's code, and the same scene would get other errors after every renderer edit.  So every
  method of a case sees the same map, a rerun draws it again bit for bit, and the levels of a sweep
  share their draws (common random numbers): sigma 0.5's noise is twice sigma 0.25's, and the
  outliers at rate 0.01 are a subset of those at 0.05, each with the same wrong value.  A curve
  against the level is then not jittered by fresh draws at each level.
* ``gt+noise:0`` (or rate 0) is the ground-truth map itself, bit for bit.
* A map of every view (``(S, T, H, W)``) is perturbed view by view, each with its own draws.
"""

from __future__ import annotations

import hashlib
import math
import re
from dataclasses import dataclass

import numpy as np

BASE = "gt"
KINDS = ("noise", "outliers")
#: The largest sigma a label may ask for (px per full-grid view step): beyond any disparity range of a scene.
MAX_SIGMA = 100.0
#: How often an outlier's wrong value is drawn again while it falls on the pixel's own layer.
OUTLIER_DRAWS = 8
#: A wrong layer lies more than this fraction of the map's range from the pixel's own value.
LAYER_GAP = 0.1
LABEL_RULE = ("gt+noise:SIGMA (px per view step of the full grid, 0 to 100), gt+outliers:RATE (a fraction in [0, 1]) "
              "or both, e.g. gt+outliers:0.05+noise:0.25")
_PART = re.compile(r"^(?P<kind>[a-z_]+):(?P<value>[^:+]+)$")


@dataclass(frozen=True)
class Perturbation:
    """What a perturbed label adds to the ground truth: ``noise`` (sigma, px per full-grid view step), ``outliers``
    (the fraction of pixels on a wrong layer)."""

    noise: float = 0.0
    outliers: float = 0.0

    @property
    def is_identity(self) -> bool:
        return self.noise == 0 and self.outliers == 0


def is_perturbed(label: str) -> bool:
    """Whether a disparity label names perturbed ground truth (``gt+...``); it may still be malformed."""
    return isinstance(label, str) and label.startswith(BASE + "+")


def parse_label(label: str) -> Perturbation:
    """The :class:`Perturbation` of a ``gt+...`` label; ValueError (one line: the label and the rule) otherwise."""
    if not is_perturbed(label):
        raise ValueError(f"{label!r} is not a perturbed ground truth: expected {LABEL_RULE}")
    values: dict[str, float] = {}
    for part in label[len(BASE) + 1:].split("+"):
        m = _PART.match(part)
        if m is None or m["kind"] not in KINDS:
            raise ValueError(f"{label!r}: {part!r} is not a perturbation; expected {LABEL_RULE}")
        kind = m["kind"]
        if kind in values:
            raise ValueError(f"{label!r}: {kind} appears twice; expected {LABEL_RULE}")
        try:
            v = float(m["value"])
        except ValueError:
            v = math.nan
        hi = MAX_SIGMA if kind == "noise" else 1.0
        if not 0.0 <= v <= hi:  # NaN fails too
            raise ValueError(f"{label!r}: {kind} must be a number in [0, {hi:g}], got {m['value']!r}; expected {LABEL_RULE}")
        values[kind] = v
    return Perturbation(**values)


def sweep_problem(disparity, sweep) -> tuple[str, str] | None:
    """(suite key, why) of a suite's disparity sources and ``sweep`` name that cannot be used, else None.

    Every ``gt+...`` source must parse (:func:`parse_label`); a sweep (``sweep = "NAME"``, a safe folder name)
    needs ``gt`` (the level every interval is paired with) and at least one perturbed source."""
    for label in disparity:
        if is_perturbed(label):
            try:
                parse_label(label)
            except ValueError as e:
                return "disparity", str(e)
    if sweep is None:
        return None
    from lfbench.core.outdir import safe_name

    if not isinstance(sweep, str) or not sweep:
        return "sweep", f"expected the sweep's name (a folder of reports/sweeps/), got {sweep!r}"
    try:
        safe_name(sweep, "the sweep's name")
    except ValueError as e:
        return "sweep", str(e)
    if BASE not in disparity or not any(is_perturbed(s) for s in disparity):
        return "sweep", (f"a sweep needs {BASE!r} (its level 0) and at least one perturbed source among disparity "
                         f"({LABEL_RULE}), got {list(disparity)}")
    return None


def seed_of(seed_key: str, kind: str) -> int:
    """The seed of one kind of perturbation of one scene identity (module docstring: the levels share it)."""
    return int.from_bytes(hashlib.sha256(f"{seed_key}|{kind}".encode()).digest()[:8], "little")


def perturb(disparity: np.ndarray, p: Perturbation, *, scale: float, seed_key: str) -> np.ndarray:
    """`disparity` ((H, W) or (S, T, H, W), px per step of its grid) with `p`'s errors; `scale`: that grid's
    step in full-grid steps (alpha_s).  A new float32 array; the input is not changed."""
    d = np.array(disparity, dtype=np.float32, copy=True)
    if d.ndim not in (2, 4) or d.size == 0:
        raise ValueError(f"disparity must be a non-empty (H, W) or (S, T, H, W) map, got shape {d.shape}")
    if p.outliers > 0:
        d = _with_outliers(d, p.outliers, np.random.default_rng(seed_of(seed_key, "outliers")))
    if p.noise > 0:
        z = np.random.default_rng(seed_of(seed_key, "noise")).standard_normal(d.shape)
        d = (d + (p.noise * float(scale)) * z).astype(np.float32)
    return d


def _with_outliers(d: np.ndarray, rate: float, rng: np.random.Generator) -> np.ndarray:
    """Each map of `d` with round(rate * pixels) pixels on a wrong layer (module docstring)."""
    H, W = d.shape[-2:]
    n = H * W
    k = int(round(rate * n))
    maps = d.reshape(-1, n)
    for m in maps:
        order = np.argsort(rng.random(n), kind="stable")  # drawn for every rate alike: the smaller rates' sets nest
        draws = rng.integers(0, n, size=(OUTLIER_DRAWS, n))
        if k == 0:
            continue
        chosen = order[:k]
        own = m[chosen]
        cand = m[draws[:, chosen]]  # (draws, k)
        gap = LAYER_GAP * float(m.max() - m.min())
        other = np.abs(cand - own) > gap
        first = np.where(other.any(axis=0), other.argmax(axis=0), OUTLIER_DRAWS - 1)
        m[chosen] = cand[first, np.arange(k)]
    return maps.reshape(d.shape)


def perturbed_disparity(ground_truth: np.ndarray | None, label: str, *, scale: float, seed_key: str) -> np.ndarray | None:
    """The map of a ``gt+...`` label from the ground truth the method would get (None: the light field has none)."""
    if ground_truth is None:
        return None
    p = parse_label(label)
    if p.is_identity:
        return np.array(ground_truth, dtype=np.float32, copy=True)
    return perturb(ground_truth, p, scale=scale, seed_key=seed_key)
