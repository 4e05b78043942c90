"""The paper's qualitative claims, checked on our results: PASS / FAIL / INCONCLUSIVE with the numbers, or MISSING.

Each claim is tested on what the paper's sentence is about (quoted in
:data:`CLAIMS`), never tuned to pass.  The rules, stated once:

* **Scenes.** A claim compares its methods on the scenes where *all* of them
  have a score (the intersection), so that a method that fails on a hard
  scene is not averaged over easier ones than its rivals.  Scenes left out
  are named in the numbers; no common scene at all is MISSING, as is a
  claim whose methods have no result.
* **Disparity.** Disparity-based methods use the first source present in
  this order: ``gt``, ``estimated`` (the paper's "- GT" rows where it has
  them).
* **Noise margin.** One margin, :data:`MARGIN` = 5 %, for every comparison:
  "a is faster than b" needs ``t_b / t_a > 1.05``; "a scores higher than b"
  needs an MSE ratio above 1.05, i.e. a PSNR difference above
  ``10 log10(1.05)`` = 0.21 dB (:mod:`lfbench.report.stats`).
* **Verdict over scenes, not on a mean.** Each comparison "a beats b" is a
  paired one over the common scenes: the differences (PSNR a - b in dB;
  log(t_b / t_a) for times, whose margin is log 1.05), their 95 % bootstrap
  interval and Wilcoxon p (:func:`lfbench.report.stats.mean_interval`,
  :func:`~lfbench.report.stats.wilcoxon_p`).  PASS: the interval lies above
  the margin; FAIL: it lies below zero; INCONCLUSIVE: anything else,
  including fewer than 3 common scenes (no interval)
  (:func:`lfbench.report.stats.verdict`).  A claim made of several
  comparisons (a method against every rival) PASSes when all of them do and
  FAILs when any does; its p-values are Holm-adjusted over its comparisons.
  The decision on the means alone (the margin on the mean difference) is
  printed beside, as ``on_means``: it is what a table of means says, and it
  is what the paper's own tables (one number per method) can be checked by.
* A mean PSNR treats an identical image (inf) as 99 dB
  (:data:`lfbench.report.published.PSNR_CAP_DB`).

``tests/test_claims.py`` checks that the paper's own published numbers
(Tables 1-3) PASS every claim on their means.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from lfbench.core.atomic import atomic_file
from lfbench.evaluate.results import SATURATION_DB, camera_blurs, saturated
from lfbench.report.published import capped_psnr
from lfbench.report.stats import MARGIN, PSNR_MARGIN_DB, StatsOptions, holm, mean_interval, verdict, wilcoxon_p

# The proposed filter in two variants, each claim checked for each: as printed, and lfbench's improved one.
VARIANTS = {"paper": ("spatio_angular_paper", "spatio_angular_paper_ms"),
            "lfbench": ("spatio_angular", "spatio_angular_ms")}
#: Every rival of "outperforms" (those with results take part): the paper's methods and the strongest baselines
#: lfbench adds (SAS over synthesised views, FDL with tuned settings, the classical scattering bokeh, the
#: pyramid without the kernels).
COMPETITORS = ("sas", "synth_sas", "fdl", "fdl_tuned", "sibr", "sibr_paper", "sibr_scatter", "slfr", "slfr_gt",
               "spatio_angular_pyramid")
PYRAMID_ONLY = "spatio_angular_pyramid"  # the printed multi-scale filter without Eq. 10's kernels
#: The paper's own comparison set: what its rankings ("second best after SAS") are among (its SIBR as lfbench
#: improves it and as printed).
PAPER_METHODS = ("sas", "fdl", "sibr", "sibr_paper", "slfr", "slfr_gt")
SOURCES = ("gt", "estimated")
#: A method given ground truth and the same method on its own estimate, where lfbench registers them apart.
GT_TWINS = {"slfr_gt": "slfr"}
TIME_MARGIN = math.log(1 + MARGIN)  # on log(t_b / t_a)

CLAIMS = {
    "sparsest": ("Sec. 4.1: \"our proposed approach is still outperforming all other methods for the sparsest "
                 "input setting\" (and Table 2: \"outperforms existing methods for sparse input light fields\")"),
    "sas_dense": ("Sec. 4.1 (HCI): \"For alpha_s = 2, our method using ground truth disparity map is second best "
                  "after the shift-and-sum algorithm\""),
    "ms_quality": ("Sec. 4.1: \"our multi-scale implementation suffers from a decrease in performance compared to "
                   "the single scale implementation\""),
    "ms_faster": ("Sec. 4.1: \"it can be advantageous in terms of computational complexity\" (Table 3: Ours w/ MS "
                  "below Ours in every column)"),
    "sparsest_estimated": ("Sec. 4.1 (HCI): \"While there is a clear decrease in performance [...] when using the "
                           "estimated disparity maps [...], our proposed approach is still outperforming all other "
                           "methods for the sparsest input setting\" - every disparity-based method on its estimate"),
    "estimated_decrease": ("Sec. 4.1 (HCI): \"there is a clear decrease in performance for all disparity dependant "
                           "methods when using the estimated disparity maps compared to the ground truth\""),
    "ssim_second": ("Sec. 4.1 (HCI): \"For alpha_s = 2, our method [...] is second best in terms of SSIM without "
                    "ground truth disparity\" (SSIM margin: a 5 % ratio of 1 - SSIM)"),
    "kernels_matter": ("Sec. 3: the spatio-angular kernels h^d_ij (Eq. 10) are what the method adds to a pyramid's "
                       "blur (the mipmaps of its ref. [21]) - tested as Ours w/ MS against the same pyramid without "
                       "Eq. 10 (spatio_angular_pyramid)"),
    "between": ("Sec. 4.1: \"while the proposed approach has an increased complexity compared to the shift-and-sum "
                "algorithm, it is faster than the single image depth-based bokeh rendering\" - in Table 3 only the "
                "multi-scale variant is faster than SIBR (single scale is slower in all five columns), so this is "
                "tested on spatio_angular_ms"),
}

#: The claims about image quality (their numbers are PSNRs or SSIMs) and those about time, which a rerun on the same
#: machine can flip: their counts are given apart.
QUALITY_CLAIMS = ("sparsest", "sparsest_estimated", "estimated_decrease", "ssim_second", "sas_dense", "ms_quality",
                  "kernels_matter")
TIMING_CLAIMS = ("ms_faster", "between")


@dataclass(frozen=True)
class Claim:
    id: str
    text: str
    scope: str  # e.g. "hci, alpha_s=4, thin_lens"
    status: str  # PASS | FAIL | INCONCLUSIVE (over the scenes) | MISSING
    detail: str
    variant: str = "paper"  # which variant of the proposed filter (VARIANTS)
    on_means: str = "MISSING"  # PASS | FAIL on the mean differences alone | MISSING
    n: int = 0  # common scenes


@dataclass(frozen=True)
class _Test:
    """One comparison "a beats b" over the common scenes (module docstring)."""

    a: str
    b: str
    n: int
    mean: float  # mean difference (dB, or log time ratio)
    low: float
    high: float
    p: float
    status: str  # the interval's verdict
    on_means: str  # the margin on the mean difference

    def text(self, unit: str, p_adjusted: float) -> str:
        if unit in ("s", "ssim"):
            ci = "" if math.isnan(self.low) else f" [{math.exp(self.low):.2f}, {math.exp(self.high):.2f}]"
            what = "time" if unit == "s" else "1 - SSIM"
            return f"{self.b}/{self.a} {what} {math.exp(self.mean):.2f}x{ci}, p_adj {_p(p_adjusted)}"
        ci = "" if math.isnan(self.low) else f" [{self.low:+.2f}, {self.high:+.2f}]"
        return f"{self.a} - {self.b} {self.mean:+.2f} dB{ci}, p_adj {_p(p_adjusted)}"


def _p(v: float) -> str:
    return "-" if math.isnan(v) else f"{v:.3f}"


def higher(a: float, b: float) -> bool:
    """PSNR a beats b by more than the noise margin."""
    return a - b > PSNR_MARGIN_DB


def faster(a: float, b: float) -> bool:
    """Time a beats b by more than the noise margin."""
    return b > a * (1 + MARGIN)


#: Resamples of a claim's intervals: claims.md has a few hundred comparisons.
CLAIM_STATS = StatsOptions(n_resamples=4999)


def paired_test(per: dict, a: str, b: str, unit: str) -> _Test:
    """"a beats b" on the scenes of ``per`` ({method: {scene: value}}, common scenes only)."""
    scenes = sorted(per[a])
    va, vb = np.array([per[a][s] for s in scenes]), np.array([per[b][s] for s in scenes])
    if unit == "dB":
        d, margin = va - vb, PSNR_MARGIN_DB
    elif unit == "ssim":  # the margin on 1 - SSIM (a dissimilarity, as MSE): a ratio above 1.05
        d, margin = np.log(np.maximum(1 - vb, 1e-12) / np.maximum(1 - va, 1e-12)), TIME_MARGIN
    else:
        d, margin = np.log(vb / va), TIME_MARGIN
    low, high, _, _ = mean_interval(d, CLAIM_STATS)
    p, _ = wilcoxon_p(d)
    mean = float(d.mean())
    return _Test(a, b, len(d), mean, low, high, p, verdict(low, high, margin), "PASS" if mean > margin else "FAIL")


def _joint(cid: str, scope: str, tests: list[_Test], unit: str, numbers: str, variant: str = "paper") -> Claim:
    """A claim made of ``tests``: PASS when all pass, FAIL when any fails, else INCONCLUSIVE; Holm over them."""
    status = ("PASS" if all(t.status == "PASS" for t in tests) else
              "FAIL" if any(t.status == "FAIL" for t in tests) else "INCONCLUSIVE")
    on_means = "PASS" if all(t.on_means == "PASS" for t in tests) else "FAIL"
    adjusted = holm([t.p for t in tests])
    detail = numbers + "; " + "; ".join(t.text(unit, q) for t, q in zip(tests, adjusted))
    return Claim(cid, CLAIMS[cid], scope, status, detail, variant, on_means, min(t.n for t in tests))


class Scores:
    """Per (preset, alpha_s, reference, method): {scene: value}, one disparity source per method: the first of
    ``sources`` it has, else its disparity-free rows; a method with neither takes no part."""

    def __init__(self, df, value: str, sources: tuple = SOURCES):
        ok = df[(df["status"].fillna("ok") == "ok") & df[value].notna()]
        if value == "psnr":  # within SATURATION_DB of the reference's noise floor: not a method's score
            ok = ok[~saturated(ok)]
        self.by: dict[tuple, dict[str, float]] = {}
        for (p, a, r, m), g in ok.groupby(["preset", "alpha_s", "reference", "method"]):
            srcs = list(g["disparity"].unique())
            src = next((s for s in (*sources, "none") if s in srcs), None)
            if src is None:
                continue
            g = g[g["disparity"] == src]
            vals = np.asarray(capped_psnr(g[value]) if value == "psnr" else g[value], dtype=float)
            per: dict[str, list[float]] = {}
            for sc, v in zip(g["scene"], vals):  # a scene at several focal planes: their mean (the scene is the unit)
                per.setdefault(str(sc), []).append(float(v))
            self.by[(p, int(a), r, m)] = {sc: float(np.mean(v)) for sc, v in per.items()}

    def methods(self, p, a, r) -> list[str]:
        return sorted(m for (pp, aa, rr, m) in self.by if (pp, aa, rr) == (p, a, r))

    def common(self, p, a, r, methods) -> tuple[dict[str, float] | None, str, dict]:
        """({method: mean over the common scenes}, note on left-out scenes, {method: {common scene: value}})
        or (None, why MISSING, {})."""
        per = {m: self.by.get((p, a, r, m)) for m in methods}
        absent = [m for m, v in per.items() if not v]
        if absent:
            return None, f"no results for {', '.join(absent)}", {}
        scenes = set.intersection(*(set(v) for v in per.values()))
        if not scenes:
            return None, "no scene has a score for every method", {}
        left = sorted(set.union(*(set(v) for v in per.values())) - scenes)
        note = f"; on {len(scenes)} common scenes, left out: {', '.join(left)}" if left else f"; {len(scenes)} scenes"
        shared = {m: {s: v[s] for s in scenes} for m, v in per.items()}
        return {m: sum(v.values()) / len(v) for m, v in shared.items()}, note, shared


def _fmt(d: dict, unit: str) -> str:
    return ", ".join(f"{k} {v:.2f} dB" if unit == "dB" else f"{k} {v:.3g} s" for k, v in d.items())


@dataclass(frozen=True)
class _Tables:
    """The scores the claims read: PSNR and times with ground truth first, and PSNR, SSIM on estimates alone."""

    psnr: Scores
    secs: Scores
    psnr_est: Scores
    ssim_est: Scores
    gt_psnr: Scores  # the ground-truth rows alone


def evaluate(df) -> list[Claim]:
    # times: one row per case (the reference does not change them)
    first_ref = df.drop_duplicates(["preset", "scene", "method", "alpha_s", "disparity"]).assign(reference="-")
    t = _Tables(Scores(df, "psnr"), Scores(first_ref, "seconds"), Scores(df, "psnr", ("estimated",)),
                Scores(df, "ssim", ("estimated",)) if "ssim" in df.columns else Scores(df.assign(ssim=np.nan), "ssim"),
                Scores(df[df["disparity"] == "gt"], "psnr", ("gt",)))
    claims: list[Claim] = []
    for variant, (single, ms) in VARIANTS.items():
        claims += [replace(c, variant=variant) for c in _claims_of(t, df, single, ms)]
    return claims


def _claims_of(t: _Tables, df, single: str, ms: str) -> list[Claim]:
    claims: list[Claim] = []
    for p in sorted(df["preset"].unique()):
        rows = df[df["preset"] == p]
        alphas = sorted(int(a) for a in rows["alpha_s"].unique())
        refs = sorted(rows["reference"].unique())
        if not alphas:
            continue
        with_gt = bool(((rows["method"] == single) & (rows["disparity"] == "gt")).any())
        for r in refs:
            for a in _sparse_columns(p, alphas):
                claims.append(_sparsest(t.psnr, p, a, r, single))
                if with_gt:  # where ground truth is used, the same claim on the estimates (else it is the one above)
                    claims.append(replace(_sparsest(t.psnr_est, p, a, r, single), id="sparsest_estimated",
                                          text=CLAIMS["sparsest_estimated"]))
        if p == "hci" and 2 in alphas and "dense_sas" in refs:
            claims.append(_sas_dense(t.psnr, p, single, ms))
        if p == "hci" and 2 in alphas:
            claims += [_ssim_second(t.ssim_est, p, r, single, ms) for r in refs]
        pyramid = PYRAMID_ONLY in set(rows["method"])
        for a in alphas:
            for r in refs:
                claims.append(_pair(t.psnr, "ms_quality", p, a, r, single, ms, "dB"))
                if pyramid:
                    claims.append(_pair(t.psnr, "kernels_matter", p, a, r, ms, PYRAMID_ONLY, "dB"))
                if with_gt:
                    claims.append(_estimated_decrease(t, p, a, r, (single, ms)))
            claims.append(_pair(t.secs, "ms_faster", p, a, "-", ms, single, "s"))
            claims.append(_between(t.secs, p, a, ms))
    return claims


def _sparse_columns(preset: str, alphas: list[int]) -> list[int]:
    """The alpha_s a "sparsest" claim is tested at: the largest; on the Stanford set every alpha_s >= 4 (Table 2's
    "outperforms existing methods for sparse input light fields" is said of its alpha_s 4 and 8 columns)."""
    if preset.startswith("stanford"):
        return [a for a in alphas if a >= 4] or alphas[-1:]
    return alphas[-1:]


def _estimated_decrease(t: _Tables, p, a, r, proposed: tuple) -> Claim:
    """Every disparity-based method with both sources (the proposed filters, the rivals; SLFR's ground-truth row
    against its own estimate): its ground-truth rows beat its estimated ones, paired over scenes."""
    scope = f"{p}, alpha_s={a}, {r}"
    pairs = []
    for m in (*proposed, *COMPETITORS):
        est = GT_TWINS.get(m, m)
        gt_scores, est_scores = t.gt_psnr.by.get((p, a, r, m)), t.psnr_est.by.get((p, a, r, est))
        if gt_scores and est_scores and (m != est or (p, a, r, m) in t.psnr_est.by):
            src = "estimated" if m == est else "own estimate"
            pairs.append((f"{m} (gt)", f"{est} ({src})", gt_scores, est_scores))
    if not pairs:
        return _missing("estimated_decrease", scope, "no method has both ground-truth and estimated rows")
    tests, means = [], {}
    for a_name, b_name, ga, gb in pairs:
        scenes = sorted(set(ga) & set(gb))
        if not scenes:
            continue
        per = {a_name: {s: ga[s] for s in scenes}, b_name: {s: gb[s] for s in scenes}}
        tests.append(paired_test(per, a_name, b_name, "dB"))
        means[a_name], means[b_name] = np.mean(list(per[a_name].values())), np.mean(list(per[b_name].values()))
    if not tests:
        return _missing("estimated_decrease", scope, "no scene has both a ground-truth and an estimated score")
    return _joint("estimated_decrease", scope, tests, "dB", _fmt(means, "dB"))


def _ssim_second(ssim: Scores, p, r, proposed: str, proposed_ms: str) -> Claim:
    """Without ground truth at alpha_s 2, among the paper's methods: one method (the best) beats the proposed
    filter on SSIM, and the proposed filter beats every other."""
    scope = f"{p}, alpha_s=2, {r}"
    methods = [m for m in ssim.methods(p, 2, r) if m in (*PAPER_METHODS, proposed, proposed_ms)]
    if proposed not in methods or len(methods) < 3:
        return _missing("ssim_second", scope, f"needs {proposed} and two other methods without ground truth")
    means, note, per = ssim.common(p, 2, r, methods)
    if means is None:
        return _missing("ssim_second", scope, note)
    best = max((m for m in methods if m != proposed), key=lambda m: means[m])
    tests = [paired_test(per, best, proposed, "ssim")] + [paired_test(per, proposed, m, "ssim") for m in methods
                                                      if m not in (best, proposed)]
    numbers = ", ".join(f"{m} {v:.4f}" for m, v in means.items()) + note + f"; the best: {best}"
    return _joint("ssim_second", scope, tests, "ssim", numbers)


def _missing(cid: str, scope: str, why: str) -> Claim:
    return Claim(cid, CLAIMS[cid], scope, "MISSING", why)


def _sparsest(psnr: Scores, p, a, r, proposed: str) -> Claim:
    scope = f"{p}, alpha_s={a}, {r}"
    rivals = [m for m in COMPETITORS if m in psnr.methods(p, a, r)]
    if not rivals:
        return _missing("sparsest", scope, "no competitor has a result")
    means, note, per = psnr.common(p, a, r, [proposed, *rivals])
    if means is None:
        return _missing("sparsest", scope, note)
    strongest = max(rivals, key=lambda m: means[m])
    numbers = _fmt(means, "dB") + note + f"; strongest rival: {strongest} ({means[strongest]:.2f} dB)"
    return _joint("sparsest", scope, [paired_test(per, proposed, m, "dB") for m in rivals], "dB", numbers)


def _sas_dense(psnr: Scores, p, proposed: str, proposed_ms: str) -> Claim:
    """SAS first, the proposed filter second, among the paper's methods (the competitors and its own MS)."""
    scope = f"{p}, alpha_s=2, dense_sas"
    methods = [m for m in psnr.methods(p, 2, "dense_sas") if m in (*PAPER_METHODS, proposed, proposed_ms)]
    if "sas" not in methods or proposed not in methods or len(methods) < 3:
        return _missing("sas_dense", scope, f"needs sas, {proposed} and another method")
    means, note, per = psnr.common(p, 2, "dense_sas", methods)
    if means is None:
        return _missing("sas_dense", scope, note)
    tests = [paired_test(per, "sas", m, "dB") for m in methods if m != "sas"]
    tests += [paired_test(per, proposed, m, "dB") for m in methods if m not in ("sas", proposed)]
    return _joint("sas_dense", scope, tests, "dB", _fmt(means, "dB") + note)


def _pair(scores: Scores, cid: str, p, a, r, better: str, worse: str, unit: str) -> Claim:
    """`better` beats `worse` by the margin (higher PSNR for dB, less time for s)."""
    scope = f"{p}, alpha_s={a}" + (f", {r}" if r != "-" else "")
    means, note, per = scores.common(p, a, r, [better, worse])
    if means is None:
        return _missing(cid, scope, note)
    b, w = means[better], means[worse]
    numbers = _fmt(means, unit) + note
    if unit == "s":
        numbers += f" (means {w / b:.2f}x; PASS needs > {1 + MARGIN:.2f}x)"
    elif abs(b - w) <= 1e-9:
        numbers += " (identical)"
    return _joint(cid, scope, [paired_test(per, better, worse, unit)], unit, numbers)


def _between(secs: Scores, p, a, proposed_ms: str) -> Claim:
    scope = f"{p}, alpha_s={a}"
    means, note, per = secs.common(p, a, "-", ["sas", proposed_ms, "sibr"])
    if means is None:
        return _missing("between", scope, note)
    tests = [paired_test(per, "sas", proposed_ms, "s"), paired_test(per, proposed_ms, "sibr", "s")]
    return _joint("between", scope, tests, "s", _fmt(means, "s") + note)


def summary(claims: list[Claim], variant: str) -> str:
    """The claims of `variant` counted, the quality claims (:data:`QUALITY_CLAIMS`) and the timing ones
    (:data:`TIMING_CLAIMS`) apart: "N of M quality claims reproduce (PASS; FAIL ..., INCONCLUSIVE ..., MISSING ...;
    on means PASS ...); K of L timing claims (timing varies run to run: ...)"."""
    def counts(ids) -> tuple[int, int, str]:
        mine = [c for c in claims if c.variant == variant and c.id in ids]
        n = {s: sum(c.status == s for c in mine) for s in ("PASS", "FAIL", "INCONCLUSIVE", "MISSING")}
        rest = ", ".join(f"{s} {n[s]}" for s in ("FAIL", "INCONCLUSIVE", "MISSING"))
        return n["PASS"], len(mine), f"{rest}; on means PASS {sum(c.on_means == 'PASS' for c in mine)}"

    q, nq, q_rest = counts(QUALITY_CLAIMS)
    t, nt, t_rest = counts(TIMING_CLAIMS)
    return (f"{q} of {nq} quality claims reproduce (PASS; {q_rest}); "
            f"{t} of {nt} timing claims (timing varies run to run: {t_rest})")


def render_claims(claims: list[Claim], blurs: list[float] | None = None) -> str:
    lines = ["# The paper's claims on our data", "",
             "Alain & Smolic 2021, Sec. 4.1 and Table 3, checked on results.csv (`lfbench/report/claims.py` has the "
             "exact tests). Reported as measured, not tuned to pass. Each claim is checked for the filter as printed "
             "(`paper`: spatio_angular_paper, _ms) and for lfbench's improved filter (`lfbench`: spatio_angular, _ms), "
             "against the paper's methods.", "",
             f"Rules: methods are compared on the scenes where all of them have a score; one noise margin of "
             f"{MARGIN:.0%} for every comparison (times: ratio > {1 + MARGIN:.2f}; PSNR: > {PSNR_MARGIN_DB:.2f} dB, an "
             "MSE ratio of 1.05); ground-truth disparity where present. Each comparison is paired over the common "
             "scenes: **PASS** when the 95 % bootstrap interval of the mean difference lies above the margin, "
             "**FAIL** when it lies below zero, **INCONCLUSIVE** otherwise (fewer than 3 scenes included: no interval); "
             "a claim of several comparisons passes when all pass and fails when any fails, its Wilcoxon p-values "
             "Holm-adjusted (`lfbench stats` has every pair). `on means` is the margin applied to the mean "
             "difference alone, what a table of means would say; the paper's own Tables 1-3 pass every claim on "
             "their means (one number per method: no interval). A PSNR within "
             f"{SATURATION_DB:g} dB of its reference's noise floor (the renderer's two-seed PSNR, `floor_db`) is "
             "saturated - it measures the reference's Monte-Carlo noise, not the method - and is left out: a scene "
             "drops out of a comparison where any of its methods saturates.", ""]
    if blurs:
        lines += [f"Scenes rendered with a camera blur of {', '.join(f'{b:g}' for b in blurs)} px (Gaussian MTF, "
                  "`lfbench.render.camera`; the `camera_blur` column). How the claims change with the blur: "
                  "`lfbench run sharpness` (`reports/sharpness/sharpness.md`).", ""]
    for variant in VARIANTS:
        lines.append(f"- `{variant}`: " + summary(claims, variant))
    lines += [""] + [f"- `{cid}`: {text}" for cid, text in CLAIMS.items()]
    lines += ["", "| claim | variant | scope | result | on means | n | numbers |", "|---|---|---|---|---|---|---|"]
    for c in claims:
        lines.append(f"| `{c.id}` | {c.variant} | {c.scope} | **{c.status}** | {c.on_means} | {c.n} | {c.detail} |")
    return "\n".join(lines) + "\n"


def write_claims(df, path: str | Path, sharpness=None) -> Path:
    """claims.md; `sharpness` (a results table with two or more camera blurs) adds the quality claims at each blur."""
    path = Path(path)
    blurs = camera_blurs(df)
    text = render_claims(evaluate(df), blurs)
    if sharpness is not None:
        other = camera_blurs(sharpness)
        if len(other) >= 2:
            text += "\n" + "\n".join(["## At other camera blurs (the `sharpness` run beside this report)", "",
                                       *claims_at_blurs(sharpness, other)[2:]])
    with atomic_file(path) as f:
        f.write(text)
    return path


def claims_at_blurs(df, blurs) -> list[str]:
    """The quality claims (:data:`QUALITY_CLAIMS`) on each camera blur's rows alone, as markdown lines."""
    by_blur = {}
    for b in blurs:
        sub = df[df["camera_blur"] == b].copy()
        if "render_preset" in sub.columns:
            sub["preset"] = sub["render_preset"].where(sub["render_preset"].fillna("") != "", sub["preset"])
        by_blur[b] = {(c.id, c.variant, c.scope): c.status if c.status == "MISSING" else f"{c.status} (means: {c.on_means})"
                      for c in evaluate(sub) if c.id in QUALITY_CLAIMS}
    keys = list(dict.fromkeys(k for b in blurs for k in by_blur[b]))
    lines = ["## The paper's claims at each blur", "",
             "`lfbench/report/claims.py` on each blur's rows alone (same rules and 5 % margin as `claims.md`: the "
             "verdict over scenes, and in brackets the one on the means alone); the claims about quality only, "
             "since a sharpness run may time each case once.", "",
             "| claim | variant | scope | " + " | ".join(f"blur {b:g} px" for b in blurs) + " |",
             "|---|---|---|" + "---|" * len(blurs)]
    for cid, variant, scope in keys:
        cells = [by_blur[b].get((cid, variant, scope), "-") for b in blurs]
        lines.append(f"| `{cid}` | {variant} | {scope} | " + " | ".join(cells) + " |")
    lines.append("")
    return lines
