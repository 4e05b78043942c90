"""Paired statistics over scenes: ``stats.csv`` and ``stats.md`` (``lfbench stats``).

The rules, stated once (``stats.md`` repeats them):

* **Unit.** The scene is the statistical unit.  A scene scored at several focus planes
  (the ``focus`` column) is first averaged over its planes, so ``n`` counts scenes; focus
  planes are a factor within a scene, not more samples.  Rows count only with status
  ``ok`` and a finite or infinite value (NaN: not scored there); an infinite PSNR
  (identical images) counts as :data:`lfbench.report.published.PSNR_CAP_DB`.
* **Families.** A comparison belongs to the family (group, alpha_s, metric, disparity,
  reference), where the group is the ``preset`` column.
* **Matching of rows.** A method without disparity (its rows say ``none``: ``sas``,
  ``fdl``) takes part in every disparity family of its (group, alpha_s, metric,
  reference): under ``gt`` and under ``estimated`` it is paired, through its ``none``
  rows, with the methods that used that disparity.  Two methods that both have no
  disparity are compared once, under ``none``.  A method with rows on a disparity uses
  those rows there and only there.  The two methods are paired on the scenes both have;
  a pair without a common scene is left out.
* **Sign.** ``mean_diff`` is the mean over scenes of (method - rival) for a metric where
  higher is better (PSNR, SSIM) and of (rival - method) where lower is better (FLIP, the
  worst pixel; ``higher_is_better`` of :mod:`lfbench.evaluate.metric_registry`): a
  positive difference always means the method is better.  Every pair appears in both
  orientations; a metric this lfbench does not know (direction unknown) is left out.
* **Interval.** ``ci_low``, ``ci_high``: the 95 % bootstrap interval of the mean paired
  difference (:func:`scipy.stats.bootstrap` on the differences as one sample, BCa, a
  fixed seed, :data:`SEED`, for every comparison, so that a row does not depend on the
  others).  Fewer than 3 scenes: NaN.  All differences equal: BCa is undefined and the
  percentile interval (the point itself) is given.  BCa that comes out NaN otherwise: the
  percentile interval.  ``ci_method`` and ``note`` say which.
* **p-value.** :func:`scipy.stats.wilcoxon`, two-sided, zero differences dropped
  (``zero_method="wilcox"``); all differences zero: p = 1.  ``p_adjusted``: Holm over the
  family, each unordered pair counted once (its two orientations share one p).
* **Verdict** of the claim "method better than rival by at least the margin m"
  (:func:`verdict`): PASS when ``ci_low > m`` (the whole interval beyond the margin),
  FAIL when ``ci_high < 0`` (the whole interval on the other side of zero: the rival is
  better), INCONCLUSIVE otherwise (the interval holds 0 or m, lies between them, or is
  NaN).  With m >= 0 the three cases are exhaustive and disjoint.
* **Margins** in the metric's unit (:func:`metric_margin`): PSNR and the region PSNRs
  :data:`PSNR_MARGIN_DB` (10 log10(1.05) = 0.21 dB, the claims'
  margin); any other metric its registered ``check`` tolerance (SSIM 0.002, FLIP 0.002),
  0 where it has none (the worst pixel).
* **Ranking.** Kendall's tau (:func:`scipy.stats.kendalltau`, tau-b) between the suite's
  mean PSNR per method and the paper's published PSNR (:data:`PUBLISHED`), per group,
  alpha_s, reference and disparity, over the methods in both, on the scenes all of them
  have; the interval is the 2.5 and 97.5 percentiles of tau over scene resamples; three methods at least.  Our
  rows get the paper's labels (:data:`PAPER_NAMES` and the "- GT" suffix); the paper's
  "Ours" is ``spatio_angular_paper`` (the filter as printed) and, on a second line,
  lfbench's ``spatio_angular``.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from itertools import combinations
from pathlib import Path

import numpy as np

from lfbench.core.atomic import atomic_file
from lfbench.evaluate.results import SATURATION_DB, read_results, saturated_psnr, to_long, write_csv
from lfbench.report.published import DISPARITY_SUFFIX, METHOD_ORDER, PAPER_NAMES, PSNR_CAP_DB, PUBLISHED

SEED = 20210601
#: One noise margin for every claim and verdict: 5 % - a time ratio above 1.05, an MSE ratio above 1.05
#: (PSNR: 10 log10(1.05) = 0.21 dB).  Above the spread of repeated timings on these machines and the PSNR
#: differences that rendering noise moves between seeds.
MARGIN = 0.05
PSNR_MARGIN_DB = 10 * math.log10(1 + MARGIN)
FAMILY = ["group", "alpha_s", "metric", "disparity", "reference"]
COLUMNS = FAMILY + ["method", "rival", "n", "mean_diff", "ci_low", "ci_high", "p_value", "p_adjusted"]
EXTRA = ["margin", "verdict", "ci_method", "note"]
KEY_COLUMNS = ["preset", "scene", "method", "alpha_s", "disparity", "reference"]
REQUIRED = KEY_COLUMNS + ["metric", "value", "status"]
NO_DISPARITY = "none"
# The paper's "Ours" rows, played by the filter as printed and by lfbench's variant (one tau line each).
OURS = {"paper": {"spatio_angular_paper": "Ours", "spatio_angular_paper_ms": "Ours w/ MS"},
        "lfbench": {"spatio_angular": "Ours", "spatio_angular_ms": "Ours w/ MS"}}
NOT_PUBLISHED = ("fdl_tuned", "synth_sas")
#: The most bootstrap resamples a comparison may draw.  :func:`scipy.stats.bootstrap` (vectorized, BCa) holds the
#: resampled indices and values at once, about 16 bytes x resamples x scenes: at 100 000 resamples 49 MiB and 0.06 s
#: a comparison for 32 scenes (the most of a committed suite), 153 MiB for 100 scenes; 10^6 would take 0.5-1.5 GiB
#: and 1-2 s a comparison, over the hundreds of comparisons of a stats.md (scipy 1.17, measured on 2 cores).
MAX_RESAMPLES = 100_000


@dataclass(frozen=True)
class StatsOptions:
    """How the statistics are computed: the seed, the resamples (1 to :data:`MAX_RESAMPLES`), the level, the
    metrics of stats.md."""

    seed: int = SEED
    n_resamples: int = 9999
    confidence: float = 0.95
    tau_resamples: int = 2000
    md_metrics: tuple[str, ...] = ("psnr",)

    def __post_init__(self):
        for name in ("n_resamples", "tau_resamples"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= MAX_RESAMPLES:
                raise ValueError(f"{name} must be a whole number from 1 to {MAX_RESAMPLES}, got {v!r}")
        if not 0 < self.confidence < 1:
            raise ValueError(f"confidence must lie between 0 and 1, got {self.confidence!r}")


def read_scores(path: str | Path):
    """The scored rows of a results file, long form: ``KEY_COLUMNS``, metric, value (float), focus.

    Reads any ``results.csv`` lfbench writes (long form; the wide form of lfbench < 0.2) and a
    file with just :data:`REQUIRED`.  Keeps the rows with status ``ok`` and a value.

    Raises
    ------
    ValueError
        One line naming the file: not a CSV, missing columns, a non-numeric value or
        alpha_s, a repeated row, no row with status ok, a single method.
    """
    path = Path(path)
    return scores_of(read_rows(path), path)


def read_rows(path: str | Path):
    """The rows of the CSV file `path` (``.csv.gz`` too), every column read whole before its type is chosen
    (``low_memory=False``: a column such as ``category``, empty in one part of a file and text in another, gets one
    type and no DtypeWarning).  FileNotFoundError for a missing file, ValueError naming it when it is no CSV."""
    import pandas as pd

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"results file {path} does not exist")
    try:
        return pd.read_csv(path, low_memory=False)
    except Exception as e:
        raise ValueError(f"{path}: cannot read as CSV: {e}") from None


def scores_of(df, path: str | Path):
    """:func:`read_scores` of the rows `df` already read from `path` (which the messages name)."""
    path = Path(path)
    if "metric" not in df.columns and "psnr" in df.columns:  # the wide form of lfbench < 0.2
        df = to_long(read_results(path))
    missing = [c for c in REQUIRED if c not in df.columns]
    if missing:
        raise ValueError(f"{path}: lacks the columns {missing}; lfbench stats needs {REQUIRED} "
                         "(one row per scene, method, alpha_s, disparity, reference and metric)")
    scores = validate_scores(df, str(path))
    methods = sorted(scores["method"].unique())
    if len(methods) < 2:
        raise ValueError(f"{path}: its scored rows hold one method ({methods[0]}); paired statistics compare two "
                         "or more methods on the same scenes")
    return scores


def validate_scores(df, what: str):
    """The rows of `df` with status ok and a value, checked (see :func:`read_scores`); `what` names the source."""
    import pandas as pd

    df = df.copy()
    for col in ("value", "alpha_s"):
        num = pd.to_numeric(df[col], errors="coerce")
        bad = num.isna() & df[col].notna() & (df[col].astype(str).str.strip().str.lower() != "nan")
        if bad.any():
            i = int(np.flatnonzero(bad.to_numpy())[0])
            raise ValueError(f"{what}: {col} must be a number, got {df[col].iloc[i]!r} on data row {i + 1}")
        df[col] = num
    focus = pd.to_numeric(df["focus"], errors="coerce") if "focus" in df.columns else 0.0
    df["focus"] = focus
    df["focus"] = df["focus"].fillna(0.0)
    ok = df[(df["status"].astype(str) == "ok") & df["value"].notna() & df["alpha_s"].notna()].copy()
    if ok.empty:
        raise ValueError(f"{what}: no row with status ok and a value; nothing to compare")
    for col in ("preset", "scene", "method", "disparity", "reference", "metric"):
        ok[col] = ok[col].astype(str)
    ok["alpha_s"] = ok["alpha_s"].map(lambda a: int(a) if float(a).is_integer() else float(a))
    key = KEY_COLUMNS + ["metric", "focus"]
    dup = ok.duplicated(key, keep=False)
    if dup.any():
        row = ok[dup].iloc[0]
        name = " ".join(f"{k}={row[k]}" for k in key)
        raise ValueError(f"{what}: two rows for {name}; each scene, focus plane and metric must appear once")
    n_saturated = 0
    if "floor_db" in ok.columns:  # a PSNR within SATURATION_DB of its reference's noise floor is left out
        sat = (ok["metric"] == "psnr") & saturated_psnr(ok["value"], ok["floor_db"])
        n_saturated = int(sat.sum())
        ok = ok[~sat]
    ok.loc[ok["metric"].str.startswith("psnr"), "value"] = ok["value"].replace(np.inf, PSNR_CAP_DB)
    out = ok[key + ["value"]].reset_index(drop=True)
    out.attrs["saturated"] = n_saturated
    return out


def scene_means(scores):
    """One value per (group, alpha_s, metric, disparity, reference, method, scene): the mean over focus planes."""
    g = scores.rename(columns={"preset": "group"})
    by = FAMILY + ["method", "scene"]
    out = g.groupby(by, sort=True)["value"].agg(value="mean", planes="size").reset_index()
    return out


def metric_direction(metric: str) -> bool | None:
    """True when higher is better, False when lower is, None for a metric not registered here."""
    from lfbench.evaluate.metric_registry import METRICS

    return METRICS.get(metric).higher_is_better if metric in METRICS else None


def metric_margin(metric: str) -> float:
    """The margin of a claim in the metric's unit: 0.21 dB for PSNRs, else the ``check`` tolerance, else 0."""
    from lfbench.evaluate.metric_registry import METRICS

    if metric == "psnr" or metric.startswith("psnr_"):
        return PSNR_MARGIN_DB
    tol = METRICS.get(metric).tolerance if metric in METRICS else None
    return 0.0 if tol is None else float(tol)


def verdict(ci_low: float, ci_high: float, margin: float) -> str:
    """PASS if ``ci_low > margin``, FAIL if ``ci_high < 0``, else INCONCLUSIVE (NaN interval included).

    The claim is "method better than rival by at least `margin`" (>= 0, the metric's unit), on
    differences signed so that positive = method better.  PASS: the whole interval lies beyond
    the margin.  FAIL: the whole interval lies on the other side of zero (the rival is better).
    INCONCLUSIVE: the interval holds zero or the margin, or lies between them (better, but not
    shown to be better by the margin).
    """
    if margin < 0:
        raise ValueError(f"margin must be >= 0 (the claim's side is given by the sign convention), got {margin}")
    if ci_low > margin:
        return "PASS"
    if ci_high < 0:
        return "FAIL"
    return "INCONCLUSIVE"


def holm(p_values) -> np.ndarray:
    """Holm's step-down adjusted p-values, in the input order; NaN stays NaN and is not counted."""
    p = np.asarray(p_values, dtype=float)
    out = np.full(p.shape, np.nan)
    idx = np.flatnonzero(~np.isnan(p))
    order = idx[np.argsort(p[idx], kind="stable")]
    m = len(order)
    running = 0.0
    for rank, i in enumerate(order):  # p_(k) * (m - k + 1), made monotone, capped at 1
        running = max(running, min(1.0, (m - rank) * p[i]))
        out[i] = running
    return out


def mean_interval(diffs, options: StatsOptions) -> tuple[float, float, str, str]:
    """(low, high, method, note): the bootstrap interval of the mean of `diffs` (module docstring)."""
    from scipy import stats

    d = np.asarray(diffs, dtype=float)
    if len(d) < 3:
        return math.nan, math.nan, "none", f"interval needs 3 scenes or more, got {len(d)}"
    if np.all(d == d[0]):
        return float(d[0]), float(d[0]), "percentile", "all differences equal: BCa undefined, the point itself"

    def run(method):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            res = stats.bootstrap((d,), np.mean, n_resamples=options.n_resamples, confidence_level=options.confidence,
                                  method=method, rng=np.random.default_rng(options.seed), vectorized=True)
        return float(res.confidence_interval.low), float(res.confidence_interval.high)

    low, high = run("BCa")
    if math.isfinite(low) and math.isfinite(high):
        return low, high, "BCa", ""
    low, high = run("percentile")
    return low, high, "percentile", "BCa degenerate: percentile interval"


def wilcoxon_p(diffs) -> tuple[float, str]:
    """(p, note): two-sided Wilcoxon signed-rank p of `diffs`; all zero gives p = 1."""
    from scipy import stats

    d = np.asarray(diffs, dtype=float)
    if len(d) == 0:
        return math.nan, "no scene"
    if np.all(d == 0):
        return 1.0, "all differences zero: p = 1"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        p = float(stats.wilcoxon(d, zero_method="wilcox", alternative="two-sided").pvalue)
    return p, ""


def method_rank(method: str) -> tuple:
    """Where a method sorts: :data:`METHOD_ORDER`, then other names alphabetically."""
    return (METHOD_ORDER.index(method), "") if method in METHOD_ORDER else (len(METHOD_ORDER), method)


def family_members(block) -> dict[str, dict[str, dict[str, float]]]:
    """{disparity: {method: {scene: value}}} of one (group, alpha_s, metric, reference) block (module docstring)."""
    own: dict[str, dict[str, dict[str, float]]] = {}
    for (disp, m), g in block.groupby(["disparity", "method"], sort=True):
        own.setdefault(disp, {})[m] = dict(zip(g["scene"], g["value"]))
    free = own.get(NO_DISPARITY, {})
    members = {}
    for disp, methods in own.items():
        merged = dict(methods)
        if disp != NO_DISPARITY:
            merged.update({m: v for m, v in free.items() if m not in methods})
        members[disp] = merged
    return members


def compare_pair(a: dict, b: dict, higher: bool, options: StatsOptions) -> dict | None:
    """The statistics of `a` (method) against `b` (rival), {scene: value} each, or None without a common scene."""
    scenes = sorted(set(a) & set(b))
    if not scenes:
        return None
    va, vb = np.array([a[s] for s in scenes]), np.array([b[s] for s in scenes])
    d = va - vb if higher else vb - va
    low, high, how, note = mean_interval(d, options)
    p, pnote = wilcoxon_p(d)
    return {"n": len(scenes), "mean_diff": float(d.mean()), "ci_low": low, "ci_high": high, "p_value": p,
            "ci_method": how, "note": "; ".join(x for x in (note, pnote) if x)}


def paired_comparisons(means, options: StatsOptions = StatsOptions()):
    """The rows of ``stats.csv`` (:data:`COLUMNS` then :data:`EXTRA`) from :func:`scene_means`."""
    import pandas as pd

    rows, skipped = [], []
    for (grp, alpha, metric, ref), block in means.groupby(["group", "alpha_s", "metric", "reference"], sort=True):
        higher = metric_direction(metric)
        if higher is None:
            skipped.append(metric)
            continue
        margin = metric_margin(metric)
        members = family_members(block)
        on = {disp: set(block[block["disparity"] == disp]["method"]) for disp in members}
        for disp in sorted(members):
            methods = members[disp]
            fam = []
            for a, b in combinations(sorted(methods, key=method_rank), 2):
                if disp != NO_DISPARITY and a not in on[disp] and b not in on[disp]:
                    continue  # two disparity-free methods: compared once, under "none"
                res = compare_pair(methods[b], methods[a], higher, options)
                if res is not None:
                    fam.append((b, a, res))
            adj = holm([r["p_value"] for _, _, r in fam])
            for (m, r, res), p_adj in zip(fam, adj):
                base = {"group": grp, "alpha_s": alpha, "metric": metric, "disparity": disp, "reference": ref}
                rows.append({**base, "method": m, "rival": r, **res, "p_adjusted": p_adj, "margin": margin})
                rows.append({**base, "method": r, "rival": m, **_reversed(res), "p_adjusted": p_adj, "margin": margin})
    out = pd.DataFrame(rows, columns=COLUMNS + EXTRA)
    if len(out):
        out["verdict"] = [verdict(lo, hi, m) for lo, hi, m in zip(out["ci_low"], out["ci_high"], out["margin"])]
    out.attrs["unknown_metrics"] = sorted(set(skipped))
    return out


def _reversed(res: dict) -> dict:
    """The same comparison seen from the rival: differences negated, the interval mirrored."""
    return {**res, "mean_diff": -res["mean_diff"], "ci_low": -res["ci_high"], "ci_high": -res["ci_low"]}


def paper_label(method: str, disparity: str, variant: str) -> str | None:
    """The published row label of our (method, disparity) for a variant of "Ours", or None (not in the paper)."""
    ours = OURS[variant]
    other = {m for v in OURS.values() for m in v} - set(ours)
    if method in other or method in NOT_PUBLISHED:
        return None
    name = ours.get(method) or PAPER_NAMES.get(method)
    if name is None:
        return None
    return name + DISPARITY_SUFFIX.get(disparity, "")


def published_psnr(group: str, alpha) -> dict[str, float]:
    """{paper label: published PSNR} of a group at alpha_s (rows printed as "x" left out)."""
    table = PUBLISHED.get(group)
    if table is None:
        return {}
    return {label: vals[alpha][0] for label, vals in table["rows"] if vals.get(alpha) is not None}


def ranking_agreement(methods: dict, labels: dict, published: dict, options: StatsOptions) -> dict | None:
    """Kendall's tau of the suite's mean per method against `published` ({label: PSNR}), with its interval.

    `methods`: {method: {scene: PSNR}}; `labels`: {method: paper label or None}.
    None when fewer than three methods have a label, or they have no common scene.
    """
    from scipy import stats

    labelled: dict[str, str] = {}
    for m in sorted(methods, key=method_rank):  # one method per paper label, the first in method order
        if labels.get(m) in published and labels[m] not in labelled.values():
            labelled[m] = labels[m]
    names = list(labelled)
    scenes = sorted(set.intersection(*(set(methods[m]) for m in names))) if names else []
    if len(names) < 3 or not scenes:  # a tau over two methods is +-1 whatever the data
        return None
    table = np.array([[methods[m][s] for m in names] for s in scenes])
    pub = np.array([published[labelled[m]] for m in names])
    tau = float(stats.kendalltau(table.mean(axis=0), pub).statistic)
    rng = np.random.default_rng(options.seed)
    draws = rng.integers(0, len(scenes), size=(options.tau_resamples, len(scenes)))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        taus = np.array([stats.kendalltau(table[i].mean(axis=0), pub).statistic for i in draws], dtype=float)
    low, high = (np.nanpercentile(taus, [2.5, 97.5]) if np.isfinite(taus).any() else (math.nan, math.nan))
    order = lambda v: " > ".join(labelled[names[i]] for i in np.argsort(-v, kind="stable"))  # noqa: E731
    return {"tau": tau, "tau_low": float(low), "tau_high": float(high), "n": len(scenes), "k": len(names),
            "suite_order": order(table.mean(axis=0)), "paper_order": order(pub)}


def ranking_table(means, options: StatsOptions = StatsOptions()):
    """Kendall's tau per (group, alpha_s, reference, disparity, variant) on PSNR (module docstring)."""
    import pandas as pd

    rows = []
    psnr = means[means["metric"] == "psnr"]
    for (grp, alpha, ref), block in psnr.groupby(["group", "alpha_s", "reference"], sort=True):
        published = published_psnr(grp, alpha)
        if not published:
            continue
        for disp, methods in sorted(family_members(block).items()):
            if disp == NO_DISPARITY:
                continue
            own = set(block[block["disparity"] == disp]["method"])
            for variant in OURS:
                labels = {m: paper_label(m, disp if m in own else NO_DISPARITY, variant) for m in methods}
                res = ranking_agreement(methods, labels, published, options)
                if res is not None:
                    rows.append({"group": grp, "alpha_s": alpha, "reference": ref, "disparity": disp,
                                 "ours": variant, **res})
    return pd.DataFrame(rows)


def _num(v: float, digits: int) -> str:
    return "NaN" if v is None or not math.isfinite(v) else f"{v:.{digits}f}"


def _p(v: float) -> str:
    return "NaN" if not math.isfinite(v) else (f"{v:.2g}" if v < 0.001 else f"{v:.3f}")


def render_stats(table, ranks, options: StatsOptions = StatsOptions()) -> str:
    """stats.md: the rules, the Kendall taus, and per (group, alpha_s, reference) the comparisons of md_metrics."""
    metrics = [m for m in options.md_metrics if m in set(table["metric"])] or sorted(set(table["metric"]))[:1]
    lines = ["# Paired statistics over scenes", "",
             "`lfbench stats` (`lfbench/report/stats.py` has the exact rules). The scene is the unit: a scene's "
             "focus planes are averaged first, and `n` counts scenes. For every (group, alpha_s, metric, disparity, "
             "reference) each method is paired with each rival on the scenes both have with status ok.", "",
             "- **Sign:** the difference is method - rival where higher is better (PSNR, SSIM) and rival - method "
             "where lower is better (FLIP, worst pixel): **positive = method better**, always.",
             "- **Matching:** a method without disparity (`none`: sas, fdl, slfr) is compared under every disparity "
             "(`gt`, `estimated`) with the methods that used it; two methods without disparity are compared once, "
             "under `none`.",
             f"- **Interval:** {options.confidence:.0%} bootstrap (scipy.stats.bootstrap, BCa, {options.n_resamples} "
             f"resamples, seed {options.seed}) of the mean difference; NaN under 3 scenes; all differences equal: "
             "the point (percentile); a degenerate BCa: percentile (column `ci_method` of stats.csv).",
             "- **p:** Wilcoxon signed-rank, two-sided (all zero: p = 1); **p_adj:** Holm within each (group, "
             "alpha_s, metric, disparity, reference), each pair counted once.",
             f"- **Verdict** of \"method better than rival by at least m\": PASS if ci_low > m, FAIL if ci_high < 0 "
             f"(the rival is better), else INCONCLUSIVE. m = {PSNR_MARGIN_DB:.2f} dB for PSNR (the claims' 5 % MSE "
             "margin), the `lfbench check` tolerance for other metrics (SSIM, FLIP 0.002), 0 without one.", ""]
    if table.attrs.get("saturated"):
        lines += [f"Left out: {table.attrs['saturated']} PSNR rows within {SATURATION_DB:g} dB of their reference's "
                  "noise floor (`floor_db`, the renderer's two-seed PSNR): saturated, they measure the reference's "
                  "Monte-Carlo noise rather than the method.", ""]
    unknown = table.attrs.get("unknown_metrics") or []
    if unknown:
        lines += [f"Left out (not registered here, direction unknown): {', '.join(unknown)}.", ""]
    if len(table) and table["n"].min() < 10:
        lines += [f"Few scenes (n = {int(table['n'].min())} at the least): a bootstrap interval cannot reach beyond "
                  "the range of the sample's own means, so with under about 10 scenes it is too narrow and a "
                  "PASS or FAIL is weaker than it reads; with n = 4, Wilcoxon's smallest two-sided p is 0.125.", ""]
    lines += _ranking_lines(ranks)
    shown = table[table["metric"].isin(metrics)]
    shown = shown[[method_rank(m) > method_rank(r) for m, r in zip(shown["method"], shown["rival"])]]
    lines += [f"## Comparisons: {', '.join(metrics)}", "",
              "Each pair once, the method later in lfbench's method order first (stats.csv has both orientations and "
              "every metric). Differences with their interval; p, Holm-adjusted p.", ""]
    for (grp, alpha, ref), block in shown.groupby(["group", "alpha_s", "reference"], sort=True):
        lines += [f"### {grp}, alpha_s = {alpha}, {ref}", "",
                  "| metric | disparity | method | rival | n | mean diff [interval] | p | p_adj | verdict |",
                  "|---|---|---|---|---|---|---|---|---|"]
        block = block.sort_values(["metric", "disparity"], kind="stable")
        for r in block.itertuples(index=False):
            digits = 2 if r.metric.startswith("psnr") else 4
            diff = f"{_num(r.mean_diff, digits)} [{_num(r.ci_low, digits)}, {_num(r.ci_high, digits)}]"
            lines.append(f"| {r.metric} | {r.disparity} | {r.method} | {r.rival} | {r.n} | {diff} | {_p(r.p_value)} "
                         f"| {_p(r.p_adjusted)} | **{r.verdict}** |")
        lines.append("")
    return "\n".join(lines)


def _ranking_lines(ranks) -> list[str]:
    lines = ["## Ranking against the paper (Kendall's tau, PSNR)", "",
             "The suite's mean PSNR per method against the published Tables 1-2, over the methods in both, "
             "three at least (paper labels, \"- GT\" for ground-truth disparity) on the scenes all of them have; "
             "interval: 2.5-97.5 percentiles over scene resamples. `ours`: which filter stands for the paper's \"Ours\" "
             "(`paper` = spatio_angular_paper as printed, `lfbench` = spatio_angular).", ""]
    if ranks is None or not len(ranks):
        return lines + ["No group, alpha_s and reference with published numbers and three methods in both.", ""]
    lines += ["| group | alpha_s | reference | disparity | ours | scenes | methods | tau [interval] | suite order | "
              "paper order |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in ranks.itertuples(index=False):
        lines.append(f"| {r.group} | {r.alpha_s} | {r.reference} | {r.disparity} | {r.ours} | {r.n} | {r.k} | "
                     f"{_num(r.tau, 2)} [{_num(r.tau_low, 2)}, {_num(r.tau_high, 2)}] | {r.suite_order} | "
                     f"{r.paper_order} |")
    return lines + [""]


def write_stats(scores, out: str | Path, options: StatsOptions = StatsOptions()) -> list[Path]:
    """Write ``stats.csv`` and ``stats.md`` of :func:`read_scores` rows into the folder `out`; their paths."""
    out = Path(out)
    from lfbench.report.paired_plot import write_paired_plot

    means = scene_means(scores)
    table = paired_comparisons(means, options)
    table.attrs["saturated"] = scores.attrs.get("saturated", 0)
    ranks = ranking_table(means, options)
    csv, md, png = out / "stats.csv", out / "stats.md", out / "paired.png"
    write_csv(table, csv)
    with atomic_file(md, "w", encoding="utf-8") as f:
        f.write(render_stats(table, ranks, options))
    paths = [csv, md]
    if write_paired_plot(table, png):
        paths.append(png)
    return paths
