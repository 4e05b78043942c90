"""The report of a disparity-error sweep: ``sweep.csv``, ``sweep.md``, ``sweep.png`` and ``sweep_<method>.png``.

A sweep suite (``sweep = "NAME"``, :mod:`lfbench.evaluate.suite`) runs every disparity-based method on the
ground truth (``gt``) and on the ground truth with errors (``gt+noise:SIGMA``, ``gt+outliers:RATE``,
:mod:`lfbench.evaluate.perturb`); ``lfbench run`` writes this report into ``reports/sweeps/NAME/``.

The rules:

* **Unit.** The scene: a scene scored at several focus planes is averaged over them first.  Rows count with
  status ``ok`` and a PSNR (inf: :data:`lfbench.report.published.PSNR_CAP_DB`); a PSNR within
  :data:`lfbench.evaluate.results.SATURATION_DB` of its reference's noise floor is left out (saturated, as in
  ``lfbench stats``) and counted in ``sweep.md``.
* **Levels.** Each label is a (sigma, rate) pair; ``gt`` is (0, 0).  The noise axis holds the labels without
  outliers, the outlier axis those without noise; a label with both is tabled, not plotted.
* **Curves.** Per (group, alpha_s, reference) and method: the mean PSNR over the scenes at each level, and the
  95 % bootstrap interval of the mean paired difference (level - ``gt``) over the scenes that have both
  (:func:`lfbench.report.stats.mean_interval`: BCa, fixed seed, percentile where BCa is degenerate, NaN under
  3 scenes).  Plotted as ``mean gt PSNR of those scenes + difference`` with the interval as a band (one
  method's figure) or error bars (all methods in ``sweep.png``).
* **Baselines.** A method that takes no disparity (rows ``none``: ``sas``, ``fdl``) runs once per case; its
  mean PSNR is a horizontal line in every panel.
* **Not swept.** A disparity-based method with a ``gt`` row and no perturbed one (a suite's ``gt_only``
  method, e.g. ``slfr_gt``, ``fdl_tuned``: the plan runs those on the ground truth alone) is listed in
  ``sweep.md`` with its ``gt`` PSNR and left out of the plots; to sweep it, leave it out of ``gt_only``.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from lfbench.core.atomic import atomic_file
from lfbench.evaluate.perturb import BASE, is_perturbed, parse_label
from lfbench.evaluate.results import SATURATION_DB, saturated, write_csv
from lfbench.report.figures import method_style, pyplot, save_figure
from lfbench.report.published import PSNR_CAP_DB
from lfbench.report.stats import StatsOptions, mean_interval, method_rank

NO_DISPARITY = "none"
PANEL = ["group", "alpha_s", "reference"]
COLUMNS = PANEL + ["method", "disparity", "axis", "noise", "outliers", "n", "psnr", "base_psnr", "diff", "ci_low",
                   "ci_high", "ci_method", "note"]
AXES = {"noise": ("noise", "Gaussian noise sigma (px per view step of the full grid)", 0.05),
        "outliers": ("outliers", "wrong-layer outlier rate (fraction of pixels)", 0.01)}


def is_sweep(df) -> bool:
    """Whether results rows hold a perturbed disparity source (a sweep's)."""
    return "disparity" in df.columns and any(is_perturbed(str(d)) for d in df["disparity"].unique())


def _axis(label: str) -> tuple[str, float, float]:
    """(axis, sigma, rate) of a disparity label: ``gt`` (0, 0), ``none`` a baseline, else its perturbation."""
    if label == BASE:
        return "gt", 0.0, 0.0
    if not is_perturbed(label):
        return label, math.nan, math.nan
    p = parse_label(label)
    if p.noise and p.outliers:
        return "both", p.noise, p.outliers
    return ("outliers" if p.outliers else "noise"), p.noise, p.outliers


def _order(label: str) -> tuple:
    """Where a label's row sorts: gt, the noise levels, the outlier rates, both, then the rest by name."""
    axis, sigma, rate = _axis(label)
    rank = {"gt": 0, "noise": 1, "outliers": 2, "both": 3}.get(axis, 4)
    return (rank, 0.0, 0.0, label) if rank == 4 else (rank, sigma, rate, label)


def scene_psnr(df):
    """One PSNR per (group, alpha_s, reference, method, disparity, scene): ok rows, inf capped, saturated left
    out (their count in ``attrs["saturated"]``), the focus planes averaged."""
    import pandas as pd

    ok = df[(df["status"].astype(str) == "ok") & df["psnr"].notna()].copy()
    sat = saturated(ok)
    ok = ok[~sat]
    ok["psnr"] = pd.to_numeric(ok["psnr"]).replace(np.inf, PSNR_CAP_DB)
    ok = ok.rename(columns={"preset": "group"})
    out = ok.groupby(PANEL + ["method", "disparity", "scene"], sort=True)["psnr"].mean().reset_index()
    out.attrs["saturated"] = int(sat.sum())
    return out


def sweep_table(df, options: StatsOptions = StatsOptions()):
    """The rows of ``sweep.csv`` (:data:`COLUMNS`) from a wide results frame (module docstring)."""
    import pandas as pd

    means = scene_psnr(df)
    rows = []
    for (grp, alpha, ref), block in means.groupby(PANEL, sort=True):
        panel = {"group": grp, "alpha_s": alpha, "reference": ref}
        for m in sorted(set(block["method"]), key=method_rank):
            mine = block[block["method"] == m]
            by = {d: dict(zip(g["scene"], g["psnr"])) for d, g in mine.groupby("disparity")}
            base = by.get(BASE, {})
            for label, values in sorted(by.items(), key=lambda kv: _order(kv[0])):
                axis, sigma, rate = _axis(label)
                row = {**panel, "method": m, "disparity": label, "axis": axis, "noise": sigma, "outliers": rate,
                       "n": len(values), "psnr": float(np.mean(list(values.values()))), "base_psnr": math.nan,
                       "diff": math.nan, "ci_low": math.nan, "ci_high": math.nan, "ci_method": "", "note": ""}
                if axis in ("noise", "outliers", "both", "gt"):
                    row.update(_paired(values, base, options))
                elif axis != NO_DISPARITY:
                    row["note"] = "not a sweep level"
                rows.append(row)
    out = pd.DataFrame(rows, columns=COLUMNS)
    out.attrs["saturated"] = means.attrs.get("saturated", 0)
    return out


def _paired(values: dict, base: dict, options: StatsOptions) -> dict:
    """n, base PSNR, mean difference and interval of a level's {scene: PSNR} against the ``gt`` level's."""
    scenes = sorted(set(values) & set(base))
    if not scenes:
        return {"n": 0, "note": "no scene with a gt row to pair with"}
    d = np.array([values[s] - base[s] for s in scenes])
    low, high, how, note = mean_interval(d, options)
    return {"n": len(scenes), "base_psnr": float(np.mean([base[s] for s in scenes])), "diff": float(d.mean()),
            "ci_low": low, "ci_high": high, "ci_method": how, "note": note}


def swept_methods(table) -> list[str]:
    """Methods with at least one perturbed level, in lfbench's method order."""
    t = table[table["axis"].isin(["noise", "outliers", "both"])]
    return sorted(set(t["method"]), key=method_rank)


def _styles(methods: list[str], plt) -> dict:
    return {m: method_style(m) for m in methods}


def _curve(sub, axis: str):
    """(levels, PSNR, low, high) of one method on one axis, level 0 (``gt``) first."""
    pts = sub[sub["axis"].isin(["gt", axis])].sort_values(axis)
    x = pts[axis].to_numpy(float)
    y = (pts["base_psnr"] + pts["diff"]).to_numpy(float)
    return x, y, (pts["base_psnr"] + pts["ci_low"]).to_numpy(float), (pts["base_psnr"] + pts["ci_high"]).to_numpy(float)


def _draw_panel(ax, block, axis: str, methods: list[str], styles: dict, band: bool) -> None:
    """One axis of one (group, alpha_s, reference): the methods' curves and the baselines' lines."""
    column, xlabel, linthresh = AXES[axis]
    levels = sorted(set(block[block["axis"].isin(["gt", axis])][column].dropna()))
    for m in methods:
        x, y, lo, hi = _curve(block[block["method"] == m], axis)
        if not len(x):
            continue
        marker, colour = styles[m]
        if band:
            ax.fill_between(x, lo, hi, color=colour, alpha=0.25, lw=0, label="95 % interval of the paired difference")
            ax.plot(x, y, marker=marker, color=colour, lw=1.8, ms=6, label=m, markeredgecolor="k", markeredgewidth=0.5)
        else:
            err = np.vstack([y - lo, hi - y])
            err = np.where(np.isfinite(err), err, 0.0)
            ax.errorbar(x, y, yerr=err, marker=marker, color=colour, lw=1.4, ms=5.5, capsize=2.5, label=m,
                        markeredgecolor="k", markeredgewidth=0.4)
    flat = block[block["axis"] == NO_DISPARITY]
    for k, r in enumerate(flat.sort_values("method", key=lambda s: s.map(method_rank)).itertuples(index=False)):
        ax.axhline(r.psnr, color=str(0.15 + 0.3 * k), ls=("--", ":", "-.")[k % 3], lw=1.3,
                   label=f"{r.method} (no disparity): {r.psnr:.2f} dB")
    ax.set_xscale("symlog", linthresh=linthresh, linscale=0.6)
    if levels:
        ax.set_xticks(levels)
        ax.set_xticklabels([f"{v:g}" for v in levels], fontsize=8)
        ax.set_xlim(-0.35 * linthresh, max(levels) * 1.15 if max(levels) > 0 else 1.0)
    ax.set_xlabel(xlabel, fontsize=9)
    ax.set_ylabel("PSNR (dB), mean over scenes", fontsize=9)
    ax.grid(color="0.88", lw=0.6)


def _figure(table, methods: list[str], styles: dict, band: bool, title: str):
    """Two panels (noise, outliers) per (group, alpha_s, reference) of `table`."""
    plt = pyplot()
    panels = list(table.groupby(PANEL, sort=True))
    fig, axes = plt.subplots(len(panels), 2, figsize=(12.5, 4.6 * len(panels)), squeeze=False)
    for row, ((grp, alpha, ref), block) in zip(axes, panels):
        n = int(block[block["axis"] == "gt"]["n"].max()) if (block["axis"] == "gt").any() else 0
        for ax, axis in zip(row, AXES):
            _draw_panel(ax, block, axis, methods, styles, band)
            what = "Gaussian noise" if axis == "noise" else "wrong-layer outliers"
            ax.set_title(f"{grp}, alpha_s = {alpha:g}, vs {ref} ({n} scenes): {what}", fontsize=10)
        handles, labels = row[0].get_legend_handles_labels()
        keep = dict(zip(labels, handles))
        row[1].legend(keep.values(), keep.keys(), fontsize=8, loc="center left", bbox_to_anchor=(1.01, 0.5),
                      frameon=False)
    fig.suptitle(title, fontsize=11)
    fig.tight_layout(rect=(0, 0, 1, 0.97))
    return fig


def write_plots(table, out: Path) -> list[Path]:
    """``sweep.png`` (every swept method, error bars) and ``sweep_<method>.png`` (one method, a band)."""
    plt = pyplot()
    methods = swept_methods(table)
    if not methods:
        return []
    styles = _styles(methods, plt)
    paths = [save_figure(_figure(table, methods, styles, False,
                                 "PSNR against disparity errors: mean over scenes; bars: 95 % bootstrap interval of "
                                 "the paired difference to gt; lines: methods without disparity"), out / "sweep.png")]
    for m in methods:
        keep = table[(table["method"] == m) | (table["axis"] == NO_DISPARITY)]
        fig = _figure(keep, [m], styles, True, f"{m}: PSNR against disparity errors (band: 95 % bootstrap interval "
                                               "of the mean paired difference to gt; lines: methods without disparity)")
        paths.append(save_figure(fig, out / f"sweep_{m}.png"))
    return paths


def _cell(r) -> str:
    if r is None:
        return "x"
    if r.axis == "gt":
        return f"{r.psnr:.2f}"
    if not math.isfinite(r.diff):
        return f"{r.psnr:.2f}"
    ci = "" if not math.isfinite(r.ci_low) else f" [{r.ci_low:+.2f}, {r.ci_high:+.2f}]"
    return f"{r.base_psnr + r.diff:.2f} ({r.diff:+.2f}{ci})"


def _axis_lines(block, axis: str, methods: list[str]) -> list[str]:
    sub = block[block["axis"].isin(["gt", axis])]
    levels = sorted(set(sub[axis].dropna()))
    if len(levels) < 2:
        return []
    name = "sigma (px/view, full grid)" if axis == "noise" else "outlier rate"
    lines = [f"| method \\ {name} | " + " | ".join(f"{v:g}" for v in levels) + " |",
             "|---|" + "---:|" * len(levels)]
    for m in methods:
        mine = sub[sub["method"] == m]
        cells = []
        for v in levels:
            hit = mine[mine[axis] == v]
            cells.append(_cell(next(hit.itertuples(index=False), None)))
        lines.append(f"| {m} | " + " | ".join(cells) + " |")
    return lines + [""]


def render_markdown(table, options: StatsOptions = StatsOptions()) -> str:
    """``sweep.md``: the rules, then per (group, alpha_s, reference) the noise and the outlier tables."""
    methods = swept_methods(table)
    lines = ["# Disparity-error sweep", "",
             "Every disparity-based method refocuses with the ground-truth disparity (`gt`) and with the ground truth "
             "plus errors (`lfbench/evaluate/perturb.py`): **Gaussian noise** of sigma px per view step of the full "
             "grid (times alpha_s on the sub-grid), and **wrong-layer outliers**: that fraction of the pixels takes "
             "the disparity of another, random pixel of the map more than a tenth of the map's range away (a layer "
             "the scene has). The draws are seeded by the scene and shared by the levels (sigma 0.5's noise is twice "
             "sigma 0.25's; the outliers of a smaller rate are a subset of a larger one's), the same map for every "
             "method.", "",
             f"Cells: mean PSNR over the scenes (dB) and, in brackets, the mean paired difference to `gt` with its "
             f"{options.confidence:.0%} bootstrap interval over scenes (scipy.stats.bootstrap, BCa, "
             f"{options.n_resamples} resamples, seed {options.seed}; `lfbench/report/sweep.py`). `x`: no result. "
             "Methods without disparity run once per case: their PSNR is the flat baseline under each table "
             "and the horizontal lines of the plots (`sweep.png`, one `sweep_<method>.png` per method).", ""]
    if table.attrs.get("saturated"):
        lines += [f"Left out: {table.attrs['saturated']} PSNR rows within {SATURATION_DB:g} dB of their reference's "
                  "noise floor (saturated).", ""]
    for (grp, alpha, ref), block in table.groupby(PANEL, sort=True):
        n = int(block[block["axis"] == "gt"]["n"].max()) if (block["axis"] == "gt").any() else 0
        lines += [f"## {grp}, alpha_s = {alpha:g}, vs {ref} ({n} scenes)", ""]
        for axis, title in (("noise", "Gaussian noise"), ("outliers", "Wrong-layer outliers")):
            body = _axis_lines(block, axis, methods)
            if body:
                lines += [f"### {title}", ""] + body
        both = block[block["axis"] == "both"]
        if len(both):
            lines += ["### Noise and outliers together", "", "| method | disparity | PSNR (difference [interval]) |",
                      "|---|---|---:|"]
            lines += [f"| {r.method} | `{r.disparity}` | {_cell(r)} |" for r in both.itertuples(index=False)]
            lines.append("")
        flat = block[block["axis"] == NO_DISPARITY]
        if len(flat):
            lines += ["Flat baselines (no disparity): " + ", ".join(
                f"{r.method} {r.psnr:.2f} dB (n = {r.n})" for r in flat.itertuples(index=False)) + ".", ""]
        fixed = sorted(set(block[block["axis"] == "gt"]["method"]) - set(methods), key=method_rank)
        if fixed:
            lines += ["Not swept (ground truth only: the suite's `gt_only`): " + ", ".join(
                f"{m} {block[(block['method'] == m) & (block['axis'] == 'gt')]['psnr'].iloc[0]:.2f} dB"
                for m in fixed) + ".", ""]
    return "\n".join(lines)


def write_sweep(df, out: str | Path, options: StatsOptions = StatsOptions()) -> list[Path]:
    """Write ``sweep.csv``, ``sweep.md`` and the plots of a sweep's results rows into `out`; nothing (an empty
    list) when the rows hold no perturbed disparity source."""
    if not is_sweep(df):
        return []
    out = Path(out)
    table = sweep_table(df, options)
    csv, md = out / "sweep.csv", out / "sweep.md"
    write_csv(table, csv)
    with atomic_file(md, "w", encoding="utf-8") as f:
        f.write(render_markdown(table, options))
    return [csv, md] + write_plots(table, out)
