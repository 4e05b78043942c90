"""The ablation of the proposed filter: each component switched off, paired with the filter that has it.

A component is measured by a pair of methods run on the same scenes, the one
with it and the same without it:

* every registered variant ``<method>.<what>`` against ``<method>`` (the
  variants of ``methods/spatio_angular/ablation.py``: the improved filter with
  one of its additions over the printed one set back);
* the fixed pairs of :data:`FIXED_PAIRS` (the pyramid, Eq. 10's kernels, the
  printed filter against SAS, ...), methods that exist already.

For each pair, group (preset), alpha_s, metric, disparity and reference, and for the focal
planes pooled (each scene's planes averaged first, as ``lfbench stats`` does)
and for each focus rule alone (``near``, ``middle``, ``far``: the plane at
the scene's d_max, the middle, d_min), the table holds the mean over scenes
of (with - without), signed so that positive = the component helps, its BCa
95 % interval and Wilcoxon p (:mod:`lfbench.report.stats`), Holm's p over the
whole table, and a verdict at the statistics' one margin (0.21 dB for PSNR,
the metric's ``check`` tolerance otherwise): ``helps`` (the interval beyond
the margin), ``hurts`` (the interval below zero), ``inconclusive``.

``lfbench ablation RESULTS --out DIR`` writes ``ablation.csv`` (every row) and
``ablation.md`` (PSNR, one table per group, reference and disparity).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from lfbench.report.stats import (NO_DISPARITY, StatsOptions, compare_pair, family_members, holm, metric_direction,
                                  metric_margin, read_rows, scores_of, verdict)

#: component -> (the method with it, the same method without it), beside the registered variants
FIXED_PAIRS = {
    "multi-scale pyramid (lfbench)": ("spatio_angular_ms", "spatio_angular"),
    "multi-scale pyramid (printed)": ("spatio_angular_paper_ms", "spatio_angular_paper"),
    "spatio-angular kernels, Eq. 10 (printed)": ("spatio_angular_paper_ms", "spatio_angular_pyramid"),
    "the printed filter over SAS": ("spatio_angular_paper", "sas"),
    "lfbench's additions over the printed filter": ("spatio_angular", "spatio_angular_paper"),
}
FOCUS_RULES = ("all", "near", "middle", "far")
COLUMNS = ["group", "component", "with", "without", "alpha_s", "focus", "metric", "disparity", "reference", "n",
           "mean_diff", "ci_low", "ci_high", "p_value", "p_adjusted", "margin", "verdict", "note"]
VERDICTS = {"PASS": "helps", "FAIL": "hurts", "INCONCLUSIVE": "inconclusive"}


def variant_pairs(names, summaries: dict | None = None) -> dict[str, tuple[str, str]]:
    """{component: (base, variant)} for every ``<base>.<what>`` in `names` whose base is also in `names`; the
    component is named by the variant's summary after ``ablation: `` when `summaries` has one, else by
    ``<what>``."""
    names = set(names)
    out = {}
    for n in sorted(names):
        base, dot, what = n.partition(".")
        if dot and base in names:
            summary = (summaries or {}).get(n, "")
            out[summary.split("ablation: ", 1)[1] if "ablation: " in summary else f"{base} with {what}"] = (base, n)
    return out


def focus_rule(scores):
    """The focus rule of each row: ``near`` where its full-grid focus is the scene's d_max, ``far`` at d_min,
    else ``middle`` (the columns ``focus_full``, ``d_min``, ``d_max`` of ``results.csv``)."""
    import pandas as pd

    f = pd.to_numeric(scores["focus_full"], errors="coerce")
    lo, hi = pd.to_numeric(scores["d_min"], errors="coerce"), pd.to_numeric(scores["d_max"], errors="coerce")
    tol = 1e-6 * np.maximum(1.0, np.abs(hi - lo))
    rule = np.where(np.abs(f - hi) <= tol, "near", np.where(np.abs(f - lo) <= tol, "far", "middle"))
    return pd.Series(rule, index=scores.index)


def read_ablation_scores(path: str | Path):
    """The scored rows of `path` (:func:`lfbench.report.stats.read_scores`) with a ``rule`` column (near, middle,
    far), the file read once; ValueError naming the file when it lacks the focus columns."""
    import pandas as pd

    path = Path(path)
    raw = read_rows(path)  # read once: the scores and the focus rules come from the same rows
    missing = [c for c in ("focus_full", "d_min", "d_max") if c not in raw.columns]
    if missing:
        raise ValueError(f"{path}: lacks the columns {missing}; the ablation splits rows by focus rule "
                         "(a results.csv of `lfbench run`)")
    scores = scores_of(raw, path)
    raw = raw[raw["status"].astype(str) == "ok"].copy()
    raw["rule"] = focus_rule(raw)
    raw["focus"] = pd.to_numeric(raw["focus"], errors="coerce").fillna(0.0)
    raw["alpha_s"] = raw["alpha_s"].map(lambda a: int(a) if float(a).is_integer() else float(a))
    key = ["preset", "scene", "method", "alpha_s", "disparity", "reference", "metric", "focus"]
    for col in ("preset", "scene", "method", "disparity", "reference", "metric"):
        raw[col] = raw[col].astype(str)
    return scores.merge(raw[key + ["rule"]].drop_duplicates(key), on=key, how="left")


def ablation_table(scores, summaries: dict | None = None, options: StatsOptions = StatsOptions()):
    """The rows of ``ablation.csv`` (:data:`COLUMNS`) from :func:`read_ablation_scores`; `summaries` {method:
    summary} of the registered methods names the variants' components (:func:`variant_pairs`)."""
    import pandas as pd

    present = set(scores["method"])
    pairs = {**variant_pairs(present, summaries), **FIXED_PAIRS}
    pairs = {k: v for k, v in pairs.items() if v[0] in present and v[1] in present}
    if not pairs:
        raise ValueError("no component to measure: the results hold no pair of a method with and without one "
                         f"(registered variants '<method>.<what>' or {sorted(FIXED_PAIRS)})")
    rows = []
    by = ["preset", "alpha_s", "metric", "reference"]
    for rule in FOCUS_RULES:
        part = scores if rule == "all" else scores[scores["rule"] == rule]
        means = part.groupby(by + ["disparity", "method", "scene"])["value"].mean().reset_index()
        for (group, alpha, metric, ref), block in means.groupby(by, sort=True):
            higher = metric_direction(metric)
            if higher is None:
                continue
            for disp, per in family_members(block).items():  # a method without disparity joins every family
                if disp == NO_DISPARITY:
                    continue
                for what, (with_it, without_it) in pairs.items():
                    res = (compare_pair(per[with_it], per[without_it], higher, options)
                           if with_it in per and without_it in per else None)
                    if res is None:
                        continue
                    margin = metric_margin(metric)
                    rows.append({"group": group, "component": what, "with": with_it, "without": without_it, "alpha_s": alpha,
                                 "focus": rule, "metric": metric, "disparity": disp, "reference": ref,
                                 "margin": margin, **res,
                                 "verdict": VERDICTS[verdict(res["ci_low"], res["ci_high"], margin)]})
    table = pd.DataFrame(rows)
    table["p_adjusted"] = holm(table["p_value"].to_numpy())
    return table[COLUMNS]


def _cell(row) -> str:
    if not math.isfinite(row["ci_low"]):
        return f"{row['mean_diff']:+.2f}"
    mark = {"helps": "**", "hurts": "_"}.get(row["verdict"], "")
    return f"{mark}{row['mean_diff']:+.2f} [{row['ci_low']:+.2f}, {row['ci_high']:+.2f}]{mark}"


def render_ablation(table, metric: str = "psnr") -> str:
    """``ablation.md``: one table per (reference, disparity) of `metric`, a row per component, a column per
    (alpha_s, focus rule)."""
    lines = ["# Ablation of the spatio-angular filter", "",
             f"Mean over scenes of {metric} with the component minus without it (positive: it helps), 95 % BCa "
             "interval in brackets; **bold**: helps by more than the margin (the whole interval above it), "
             "_italic_: hurts (the whole interval below zero); the focal planes pooled (`all`, each scene's planes "
             "averaged first) and each focus rule alone. Made by `lfbench ablation` (lfbench/report/ablation.py).",
             ""]
    part = table[table["metric"] == metric]
    for (group, ref, disp), block in part.groupby(["group", "reference", "disparity"], sort=True):
        single = len(set(block["focus"]) - {"all"}) == 1  # one focus rule: its column is the pooled one
        cols = [(a, f) for a in sorted(block["alpha_s"].unique()) for f in FOCUS_RULES
                if ((block["alpha_s"] == a) & (block["focus"] == f)).any() and not (single and f == "all")]
        n = int(block["n"].max())
        lines += [f"## {group}: {metric} against {ref}, disparity {disp} (n = {n} scenes, margin "
                  f"{block['margin'].iloc[0]:.2f})", "",
                  "| component: with vs without | " + " | ".join(f"alpha_s {a}, {f}" for a, f in cols) + " |",
                  "|---|" + "---:|" * len(cols)]
        for what, g in block.groupby("component", sort=False):
            cells = []
            for a, f in cols:
                r = g[(g["alpha_s"] == a) & (g["focus"] == f)]
                cells.append(_cell(r.iloc[0]) if len(r) else "")
            first = g.iloc[0]
            lines.append(f"| {what}: `{first['with']}` vs `{first['without']}` | " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines)


def write_ablation(scores, out: str | Path, summaries: dict | None = None,
                   options: StatsOptions = StatsOptions()) -> list[Path]:
    """Write ``ablation.csv`` and ``ablation.md`` into `out`; the paths written."""
    from lfbench.core.atomic import atomic_file

    out = Path(out)
    table = ablation_table(scores, summaries, options)
    csv_path, md_path = out / "ablation.csv", out / "ablation.md"
    with atomic_file(csv_path) as f:
        f.write(table.to_csv(index=False, float_format="%.6g"))
    with atomic_file(md_path) as f:
        f.write(render_ablation(table))
    return [csv_path, md_path]
