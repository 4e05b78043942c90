"""Every metric, region and scene of a run: ``metrics.md``, ``regions.md`` and ``scenes.md``.

* ``metrics.md``: the whole-image metrics (every registered metric but the per-region ones,
  plugins included), mean over the scenes, one table per (preset, reference), columns alpha_s x metric.
* ``regions.md``: PSNR and SSIM inside each region of the centre view's ground-truth disparity
  (:func:`lfbench.core.regions.regions`: in focus, background, foreground, and the band around depth
  edges), mean over the scenes, the region's mean share of the image, and for each method the region
  where it loses most against its whole-image PSNR.
* ``scenes.md``: PSNR / SSIM per scene beside the mean (the paper's tables average scenes away).

Means skip rows without a value (a region too small, a method that could not run); a cell over
fewer scenes than the group has says "(n/N)".
"""

from __future__ import annotations

import math
from pathlib import Path

from lfbench.core.atomic import atomic_file
from lfbench.core.regions import REGIONS
from lfbench.evaluate.metric_registry import require_in_range
from lfbench.evaluate.results import PIXELS, metric_columns
from lfbench.report.tables import row_order, capped_psnr, row_label

REGION_METRICS = tuple(f"{m}_{r}" for m in ("psnr", "ssim") for r in REGIONS)


def _display(metric: str) -> str:
    try:
        from lfbench.evaluate.metric_registry import METRICS

        return METRICS.get(metric).display if metric in METRICS else metric
    except Exception:  # a report must not fail on a metric it cannot look up
        return metric


def _fmt(metric: str, v: float, n: int, total: int) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "x"
    s = f"{v:.2f}" if metric.startswith("psnr") else f"{v:.4f}"
    return s + (f" ({n}/{total})" if n < total else "")


def _ok(df):
    return df[df["status"] == "ok"] if "status" in df.columns else df


def _groups(df):
    for (preset, ref), g in df.groupby(["preset", "reference"], sort=True):
        yield preset, ref, g


def _mean(g, metric):
    """Mean over the rows that have a value, and their number; an infinite PSNR counts as 99 dB (as tables.md)."""
    vals = g[metric].astype(float)
    if metric.startswith("psnr"):
        vals = capped_psnr(vals)
    vals = vals[vals.notna()]
    return (float(vals.mean()) if len(vals) else math.nan), len(vals)


def write_metrics(df, path: Path) -> Path:
    """``metrics.md`` (see module docstring)."""
    names = [m for m in metric_columns(df) if m not in REGION_METRICS]
    lines = ["# Every whole-image metric", "",
             "Mean over the scenes; `lfbench metrics` lists what each metric is and which way is better.", ""]
    lines += [f"- `{m}`: {_display(m)}" for m in names] + [""]
    for preset, ref, g in _groups(_ok(df)):
        alphas = sorted(g["alpha_s"].unique())
        n_scenes = g["scene"].nunique()
        lines += [f"## {preset}, reference {ref}", ""]
        head = "| Method | " + " | ".join(f"a={a} {m}" for a in alphas for m in names) + " |"
        lines += [head, "|---|" + "---:|" * (len(alphas) * len(names))]
        for m, d in row_order(set(zip(g["method"], g["disparity"]))):
            rows = g[(g["method"] == m) & (g["disparity"] == d)]
            cells = []
            for a in alphas:
                ga = rows[rows["alpha_s"] == a]
                for name in names:
                    v, n = _mean(ga, name)
                    cells.append(_fmt(name, v, n, n_scenes))
            lines.append(f"| {row_label(m, d)} | " + " | ".join(cells) + " |")
        lines.append("")
    with atomic_file(path) as f:
        f.write("\n".join(lines) + "\n")
    return path


def write_regions(df, path: Path) -> Path | None:
    """``regions.md`` (see module docstring); None when no row has region scores."""
    have = [m for m in REGION_METRICS if m in df.columns]
    if not have or df[have].notna().to_numpy().sum() == 0:
        return None
    ok = _ok(df)
    lines = ["# Where each method loses its dB: scores per region", "",
             "Regions of the centre view by its ground-truth disparity (`lfbench.regions`): in focus "
             "(|d - d_F| <= 1/(2 rho_A), a CoC of at most half a pixel), background (farther), foreground (nearer), "
             "and `edges`, the band within 3 px of a depth step (it overlaps the other three). PSNR (dB) and mean SSIM "
             "inside each, mean over the scenes; `share` is the region's mean fraction of the scored image; "
             "`weakest` the region whose PSNR is furthest below the whole image's (scene by scene, then the mean). A region under 64 px "
             "or 0.2 % of the image is not scored; an infinite PSNR counts as 99 dB.", ""]
    for preset, ref, g in _groups(ok):
        cols = [f"psnr_{r}{PIXELS}" for r in REGIONS[:3] if f"psnr_{r}{PIXELS}" in g.columns]
        if cols:  # only the rows with regions (ground truth), so that "all" is over the same scenes
            g = g[g[cols].fillna(0).sum(axis=1) > 0]
        if g.empty:
            continue
        for a in sorted(g["alpha_s"].unique()):
            ga = g[g["alpha_s"] == a]
            n_scenes = ga["scene"].nunique()
            total = ga["psnr" + PIXELS] if "psnr" + PIXELS in ga.columns else None
            shares = []
            for r in REGIONS:
                col = f"psnr_{r}{PIXELS}"
                if col in ga.columns and total is not None:
                    shares.append(f"{r} {100 * float((ga[col] / total).mean()):.1f} %")
            lines += [f"## {preset}, alpha_s = {a}, reference {ref}", "", "share: " + ", ".join(shares), "",
                      "| Method | PSNR all | " + " | ".join(REGIONS) + " | SSIM all | " + " | ".join(REGIONS) + " | weakest |",
                      "|---|" + "---:|" * (2 * len(REGIONS) + 2) + "---|"]
            for m, d in row_order(set(zip(ga["method"], ga["disparity"]))):
                rows = ga[(ga["method"] == m) & (ga["disparity"] == d)]
                whole, nw = _mean(rows, "psnr")
                ps = [_mean(rows, f"psnr_{r}") for r in REGIONS]
                ss = [_mean(rows, f"ssim_{r}") for r in REGIONS]
                sw, nsw = _mean(rows, "ssim")
                gaps = []  # per scene: the region's PSNR minus that scene's whole-image PSNR, mean over the scenes
                for r in REGIONS:
                    gap = (capped_psnr(rows[f"psnr_{r}"].astype(float)) - capped_psnr(rows["psnr"].astype(float))).dropna()
                    if len(gap):
                        gaps.append((float(gap.mean()), r))
                weakest = f"{min(gaps)[1]} ({min(gaps)[0]:+.2f} dB)" if gaps else "x"
                lines.append(f"| {row_label(m, d)} | {_fmt('psnr', whole, nw, n_scenes)} | "
                             + " | ".join(_fmt("psnr", v, n, n_scenes) for v, n in ps)
                             + f" | {_fmt('ssim', sw, nsw, n_scenes)} | "
                             + " | ".join(_fmt("ssim", v, n, n_scenes) for v, n in ss) + f" | {weakest} |")
            lines.append("")
    with atomic_file(path) as f:
        f.write("\n".join(lines) + "\n")
    return path


def write_scenes(df, path: Path) -> Path:
    """``scenes.md`` (see module docstring)."""
    ok = _ok(df)
    lines = ["# Per scene: PSNR (dB) / SSIM", "",
             "Each scene on its own beside the mean over the scenes (the number `tables.md` prints).", ""]
    for preset, ref, g in _groups(ok):
        scenes = sorted(g["scene"].unique())
        for a in sorted(g["alpha_s"].unique()):
            ga = g[g["alpha_s"] == a]
            lines += [f"## {preset}, alpha_s = {a}, reference {ref}", "",
                      "| Method | " + " | ".join(scenes) + " | mean |", "|---|" + "---:|" * (len(scenes) + 1)]
            for m, d in row_order(set(zip(ga["method"], ga["disparity"]))):
                rows = ga[(ga["method"] == m) & (ga["disparity"] == d)]
                cells = []
                for s in scenes:
                    r = rows[rows["scene"] == s]
                    if r.empty or r["psnr"].isna().all():
                        cells.append("x")
                    else:
                        cells.append(f"{float(r['psnr'].iloc[0]):.2f} / {float(r['ssim'].iloc[0]):.4f}")
                p, n = _mean(rows, "psnr")
                s_, _ = _mean(rows, "ssim")
                cells.append("x" if math.isnan(p) else f"{p:.2f} / {s_:.4f}" + (f" ({n}/{len(scenes)})" if n < len(scenes) else ""))
                lines.append(f"| {row_label(m, d)} | " + " | ".join(cells) + " |")
            lines.append("")
    with atomic_file(path) as f:
        f.write("\n".join(lines) + "\n")
    return path


def write_all(df, out: Path) -> list[Path]:
    """metrics.md, scenes.md and regions.md (when rows have region scores) into `out`; a score outside its
    metric's valid range raises ValueError naming its row (:func:`lfbench.evaluate.metric_registry.require_in_range`)."""
    require_in_range(df)
    written = [write_metrics(df, out / "metrics.md"), write_scenes(df, out / "scenes.md")]
    r = write_regions(df, out / "regions.md")
    if r is not None:
        written.append(r)
    return written
