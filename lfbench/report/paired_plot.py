"""``paired.png`` of ``lfbench stats``: every method's paired PSNR difference to the proposed filter, with its interval.

One panel per (group, alpha_s, reference); in it one row per method (ground-truth disparity where the method
takes disparity, else its own), the mean over scenes of (method - lfbench's filter ``spatio_angular``) in dB
with the 95 % bootstrap interval of ``stats.csv`` as a bar, a marker shape and colour per method (the same in
every panel), the zero line and the claims' noise margin shaded.  Left of zero: the filter is better.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lfbench.report.figures import method_style, pyplot, save_figure
from lfbench.report.published import METHOD_ORDER

#: The method every other is paired with in the plot (lfbench's improved filter, "Ours (lfbench)").
PIVOT = "spatio_angular"


def _rows(table):
    """The PSNR rows of ``stats.csv`` against :data:`PIVOT`, one disparity per method (gt, else its own)."""
    t = table[(table["metric"] == "psnr") & (table["rival"] == PIVOT)]
    t = t[t["disparity"].isin(["gt", "none"])]
    return t.sort_values("disparity", key=lambda s: s.map({"gt": 0, "none": 1})).drop_duplicates(
        ["group", "alpha_s", "reference", "method"], keep="first")


def write_paired_plot(table, path: str | Path) -> Path | None:
    """Draw the plot of the module docstring from a :func:`lfbench.report.stats.paired_comparisons` table;
    None (nothing written) when it holds no PSNR comparison with :data:`PIVOT`."""
    rows = _rows(table)
    if rows.empty:
        return None
    plt = pyplot()
    panels = sorted({(g, a, r) for g, a, r in zip(rows["group"], rows["alpha_s"], rows["reference"])},
                    key=lambda k: (str(k[0]), float(k[1]), str(k[2])))
    order = {m: i for i, m in enumerate(METHOD_ORDER)}
    methods = sorted(set(rows["method"]), key=lambda m: (order.get(m, len(order)), m))
    style = {m: method_style(m) for m in methods}
    ncol = min(len(panels), 2)
    nrow = -(-len(panels) // ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(6.0 * ncol, 0.42 * len(methods) * nrow + 1.6 * nrow),
                             squeeze=False)
    for ax in axes.ravel()[len(panels):]:
        ax.set_visible(False)
    for ax, (g, a, r) in zip(axes.ravel(), panels):
        sub = rows[(rows["group"] == g) & (rows["alpha_s"] == a) & (rows["reference"] == r)]
        margin = float(sub["margin"].iloc[0]) if "margin" in sub.columns and len(sub) else 0.0
        ax.axvspan(-margin, margin, color="0.9", zorder=0)
        ax.axvline(0.0, color="0.4", lw=0.8, zorder=1)
        for y, m in enumerate(methods):
            hit = sub[sub["method"] == m]
            if hit.empty:
                continue
            row = hit.iloc[0]
            lo, hi = float(row["ci_low"]), float(row["ci_high"])
            marker, colour = style[m]
            if np.isfinite(lo) and np.isfinite(hi):
                ax.hlines(y, lo, hi, color=colour, lw=2.2, zorder=2)
            ax.plot(float(row["mean_diff"]), y, marker=marker, color=colour, ms=7, ls="none", zorder=3,
                    markeredgecolor="k", markeredgewidth=0.5)
            ax.annotate(f"n={int(row['n'])}", (1.0, y), xycoords=("axes fraction", "data"), xytext=(3, -3),
                        textcoords="offset points", fontsize=7, color="0.35")
        ax.set_yticks(range(len(methods)))
        ax.set_yticklabels(methods, fontsize=8)
        ax.set_ylim(len(methods) - 0.5, -0.5)
        ax.set_xlabel(f"PSNR of method - {PIVOT} (dB), mean over scenes, 95 % interval")
        ax.set_title(f"{g}, alpha_s = {a:g}, vs {r}", fontsize=10)
        ax.grid(axis="x", color="0.85", lw=0.5)
    fig.suptitle(f"Paired differences to {PIVOT} (grey band: the claims' noise margin; left of 0: {PIVOT} better)",
                 fontsize=10, y=0.999)
    fig.tight_layout(rect=(0, 0, 1, 0.985))
    return save_figure(fig, Path(path))
