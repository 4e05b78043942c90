"""``disparity.md`` and ``disparity.png``: how good the estimated disparity behind the "estimated" rows is.

Measures of the HCI 4D benchmark (Honauer et al. 2016) on the centre view, computed by the runner
(:mod:`lfbench.evaluate.estimates`: HCI border crop, px per view step of the full grid): MSE x 100 and
BadPix at 0.07, 0.03 and 0.01 px, with the estimator's runtime; the figure shows, per scene at its
largest alpha_s, the estimate beside the ground truth and the absolute error.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lfbench.core.atomic import atomic_file
from lfbench.evaluate.runfolder import RunFolder

COLUMNS = [("est_mse100", "MSE x100", "{:.3f}"), ("est_badpix_007", "BadPix 0.07", "{:.1%}"),
           ("est_badpix_003", "BadPix 0.03", "{:.1%}"), ("est_badpix_001", "BadPix 0.01", "{:.1%}"),
           ("estimate_seconds", "seconds", "{:.3g}")]


def estimate_rows(df):
    """One row per (preset, scene, alpha_s, estimator) of the estimated cases, or an empty frame."""
    if "estimator" not in df.columns:
        return df.iloc[0:0]
    est = df[(df["disparity"] == "estimated") & df["estimator"].notna()]
    return est.drop_duplicates(["preset", "scene", "alpha_s", "estimator"]).sort_values(["preset", "scene", "alpha_s"])


def write_disparity_report(df, out: Path, run: RunFolder | None) -> list[Path]:
    """Write ``disparity.md`` (and ``disparity.png`` when the run's maps exist); nothing without estimated rows."""
    rows = estimate_rows(df)
    if rows.empty:
        return []
    lines = ["# Estimated disparity", "",
             "The disparity behind the rows without \"- GT\": estimated from the input (subsampled) light field, "
             "scored on the centre view against the ground truth with the HCI 4D benchmark's measures "
             "(border crop 15 px per 512, px per view step of the full grid, rays that miss left out).", ""]
    header = ["preset", "scene", "alpha_s", "estimator"] + [c[1] for c in COLUMNS]
    lines += ["| " + " | ".join(header) + " |", "|" + "|".join(["---"] * 4 + ["---:"] * len(COLUMNS)) + "|"]
    for _, r in rows.iterrows():
        cells = [str(r["preset"]), str(r["scene"]), str(int(r["alpha_s"])), str(r["estimator"])]
        cells += [fmt.format(r[c]) if c in r and np.isfinite(r[c]) else "-" for c, _, fmt in COLUMNS]
        lines.append("| " + " | ".join(cells) + " |")
    lines += ["", "Mean over scenes per alpha_s:", ""]
    lines += ["| preset | alpha_s | " + " | ".join(c[1] for c in COLUMNS) + " |", "|---|---:|" + "---:|" * len(COLUMNS)]
    for (p, a), g in rows.groupby(["preset", "alpha_s"]):
        lines.append(f"| {p} | {int(a)} | " + " | ".join(fmt.format(g[c].mean()) if c in g.columns else "-"
                                                     for c, _, fmt in COLUMNS) + " |")
    path = Path(out) / "disparity.md"
    with atomic_file(path) as f:
        f.write("\n".join(lines) + "\n")
    written = [path]
    fig = _figure(rows, run, Path(out) / "disparity.png")
    if fig is not None:
        written.append(fig)
    return written


def _figure(rows, run: RunFolder | None, path: Path) -> Path | None:
    if run is None or not run.estimates.is_dir():
        return None
    picks = []
    for (p, s), g in rows.groupby(["preset", "scene"]):
        r = g.loc[g["alpha_s"].idxmax()]
        f = run.estimate(p, s, int(r['alpha_s']), r['estimator'])
        if f.is_file():
            with np.load(f) as z:
                picks.append((f"{p} {s}, alpha_s = {int(r['alpha_s'])} ({r['estimator']})", z["estimate"], z["truth"]))
    if not picks:
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(picks), 3, figsize=(9, 3 * len(picks)), squeeze=False)
    for row, (title, est, gt) in zip(axes, picks):
        lo, hi = np.nanmin(gt) if np.isfinite(gt).any() else est.min(), np.nanmax(gt) if np.isfinite(gt).any() else est.max()
        for ax, img, name in ((row[0], est, "estimate"), (row[1], gt, "ground truth")):
            im = ax.imshow(img, cmap="viridis", vmin=lo, vmax=hi)
            ax.set_title(f"{title}\n{name}" if name == "estimate" else name, fontsize=8)
            ax.axis("off")
        fig.colorbar(im, ax=row[:2], fraction=0.03, label="px per view step (full grid)")
        err = row[2].imshow(np.abs(est - gt), cmap="magma", vmin=0, vmax=0.2)
        row[2].set_title("|error| (0 to 0.2 px)", fontsize=8)
        row[2].axis("off")
        fig.colorbar(err, ax=row[2], fraction=0.05)
    with atomic_file(path, "wb") as f:
        fig.savefig(f, format="png", dpi=80)
    plt.close(fig)
    return path
