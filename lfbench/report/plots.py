"""Report figures (matplotlib, Agg backend, written atomically): speed vs error, visual comparisons.

Plotting lives here, in the report layer, never in the metric or method code.
Visuals read the per-case 8-bit sRGB PNGs the runner stores in ``cases/``
(display images, so the error maps show display-referred errors).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lfbench.report.figures import pyplot, save_figure  # noqa: F401  (re-exported)
from lfbench.evaluate.runfolder import RunFolder
from lfbench.report.published import METHOD_ORDER, capped_psnr
from lfbench.report.tables import row_label

MARKERS = "osD^vP*Xhp<>"


def _pareto(points):
    """Indices of the points not dominated (faster and better)."""
    idx = sorted(range(len(points)), key=lambda i: (points[i][0], -points[i][1]))
    front, best = [], -np.inf
    for i in idx:
        if points[i][1] > best:
            front.append(i)
            best = points[i][1]
    return front


def speed_vs_error(df, path: str | Path) -> Path:
    """Time (log) against mean PSNR, one marker per method (shape) and alpha_s (colour); a panel per preset and reference."""
    plt = pyplot()
    ok = df[(df["status"].fillna("ok") == "ok") & df["psnr"].notna() & df["seconds"].notna()]
    panels = sorted({(p, r) for p, r in zip(df["preset"], df["reference"])})
    n = max(len(panels), 1)
    ncol = n if n <= 2 else 2
    nrow = -(-n // ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(5.2 * ncol, 4.2 * nrow), squeeze=False)
    axes = [list(axes.ravel())]
    for ax in axes[0][n:]:
        ax.set_visible(False)
    alphas = sorted({int(a) for a in df["alpha_s"]})
    cmap = plt.get_cmap("viridis")
    colours = {a: cmap(i / max(len(alphas) - 1, 1)) for i, a in enumerate(alphas)}
    labels = sorted({row_label(m, d) for m, d in zip(df["method"], df["disparity"])},
                    key=lambda s: next((i for i, m in enumerate(METHOD_ORDER) if row_label(m, "gt").startswith(s.split(" - ")[0])), 99))
    marker = {lab: MARKERS[i % len(MARKERS)] for i, lab in enumerate(labels)}
    for ax, (p, r) in zip(axes[0], panels):
        sub = ok[(ok["preset"] == p) & (ok["reference"] == r)]
        g = sub.assign(psnr=capped_psnr(sub["psnr"])).groupby(["method", "disparity", "alpha_s"])[["seconds", "psnr"]].mean().reset_index()
        pts = list(zip(g["seconds"], g["psnr"]))
        for (_, row) in g.iterrows():
            lab = row_label(row["method"], row["disparity"])
            ax.scatter(row["seconds"], row["psnr"], marker=marker[lab], color=colours[int(row["alpha_s"])], s=55,
                       edgecolors="black", linewidths=0.5)
        if pts:
            front = _pareto(pts)
            ax.plot([pts[i][0] for i in front], [pts[i][1] for i in front], "k:", lw=1, label="Pareto front")
        ax.set_xscale("log")
        ax.set_xlabel("time per refocus (s, log)")
        ax.set_ylabel("PSNR (dB)")
        ax.set_title(f"{p} vs {r}")
        ax.grid(True, which="both", alpha=0.3)
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], marker=marker[l], ls="", color="grey", markeredgecolor="black", label=l) for l in labels]
    handles += [Line2D([], [], marker="o", ls="", color=colours[a], label=f"alpha_s = {a}") for a in alphas]
    fig.legend(handles=handles, loc="center left", bbox_to_anchor=(1.0, 0.5), frameon=False)
    if ok.empty:
        axes[0][0].text(0.5, 0.5, "no scored results", transform=axes[0][0].transAxes, ha="center")
    fig.suptitle("Speed vs quality (mean over scenes; up and left is better)")
    fig.subplots_adjust(hspace=0.35, wspace=0.25)
    return save_figure(fig, path)


def _read_png(path: Path):
    import imageio.v3 as iio

    return iio.imread(path).astype(np.float64) / 255.0


def _zoom_window(ref: np.ndarray, crop: int, size: int):
    """The window (of side `size`) with the most detail (gradient energy) inside the crop."""
    H, W = ref.shape[:2]
    g = np.abs(np.diff(ref.mean(-1), axis=0))[:, :-1] + np.abs(np.diff(ref.mean(-1), axis=1))[:-1, :]
    best, where = -1.0, (crop, crop)
    step = max(size // 4, 1)
    for y in range(crop, max(H - crop - size, crop) + 1, step):
        for x in range(crop, max(W - crop - size, crop) + 1, step):
            e = g[y : y + size, x : x + size].sum()
            if e > best:
                best, where = e, (y, x)
    return where


REGION_LABELS = {"background": (1, 1), "foreground": (2, 2), "edges": (4, 4)}  # (mask bits, value) in regions.png
REGION_COLOURS = {"background": "cyan", "foreground": "lime", "edges": "orange"}


def _region_windows(labels: np.ndarray | None, crop: int, size: int) -> list[tuple[str, int, int]]:
    """(region, y, x) of the window holding most of each region (background, foreground, depth edges)."""
    if labels is None:
        return []
    out = []
    for name, (bits, value) in REGION_LABELS.items():
        m = (labels & bits) == value
        H, W = m.shape
        if m[crop : H - crop, crop : W - crop].sum() < size:  # too little of it to show
            continue
        best, where = -1, None
        step = max(size // 4, 1)
        for y in range(crop, max(H - crop - size, crop) + 1, step):
            for x in range(crop, max(W - crop - size, crop) + 1, step):
                c = int(m[y : y + size, x : x + size].sum())
                if c > best:
                    best, where = c, (y, x)
        out.append((name, *where))
    return out


def visual(scene: str, references: dict, outputs: dict, path: str | Path, *, crop: int = 0, title: str = "",
           regions: np.ndarray | None = None) -> Path:
    """One figure: a column per reference and method (zoomed crop, and |error| against the first reference),
    then, given the label image of the scored regions, the error in the window that holds most of the
    background, of the foreground and of the depth-edge band."""
    plt = pyplot()
    names = list(references) + list(outputs)
    images = {**references, **outputs}
    ref0 = next(iter(references.values())) if references else next(iter(outputs.values()))
    H, W = ref0.shape[:2]
    size = max(16, min(H, W) // 3)
    y, x = _zoom_window(ref0, crop, size)
    n = len(names)
    windows = _region_windows(regions if regions is not None and regions.shape == (H, W) else None, crop, size // 2)
    rows = 3 + len(windows)
    fig, axes = plt.subplots(rows, n, figsize=(2.3 * n, 2.4 * rows), squeeze=False)
    ref_name = next(iter(references)) if references else names[0]
    for k, name in enumerate(names):
        img = images[name]
        axes[0][k].imshow(np.clip(img, 0, 1))
        axes[0][k].add_patch(plt.Rectangle((x, y), size, size, fill=False, color="red", lw=1))
        if crop:
            axes[0][k].add_patch(plt.Rectangle((crop, crop), W - 2 * crop, H - 2 * crop, fill=False, color="yellow", lw=0.6, ls="--"))
        axes[0][k].set_title(name, fontsize=8)
        axes[1][k].imshow(np.clip(img[y : y + size, x : x + size], 0, 1), interpolation="nearest")
        full_err = np.abs(img - ref0).mean(-1)
        axes[2][k].imshow(full_err[y : y + size, x : x + size], cmap="magma", vmin=0, vmax=0.1, interpolation="nearest")
        half = size // 2
        for region, ry, rx in windows:  # where each region's window lies, on the full image
            axes[0][k].add_patch(plt.Rectangle((rx, ry), half, half, fill=False, color=REGION_COLOURS[region], lw=0.8))
        for r, (region, ry, rx) in enumerate(windows, start=3):
            axes[r][k].imshow(full_err[ry : ry + half, rx : rx + half], cmap="magma", vmin=0, vmax=0.1,
                              interpolation="nearest")
            if k == 0:
                axes[r][k].set_ylabel(f"|error| in {region}\n({half} px, {REGION_COLOURS[region]} box)", fontsize=8)
        for r in range(rows):
            axes[r][k].set_xticks([])
            axes[r][k].set_yticks([])
    axes[0][0].set_ylabel("full (crop: yellow)", fontsize=8)
    axes[1][0].set_ylabel("zoom (red box)", fontsize=8)
    axes[2][0].set_ylabel(f"|error| vs {ref_name}\n(sRGB, 0..0.1)", fontsize=8)
    fig.suptitle(title or scene, fontsize=10)
    return save_figure(fig, path, dpi=80)  # committed with the report: keep it small


def visuals(df, out: Path, run: RunFolder) -> list[Path]:
    """visual_<scene>.png per scene from the run folder's images: largest alpha_s, the first disparity source per method."""
    written = []
    if "case_key" not in df.columns or "scene_key" not in df.columns:
        return written
    ok = df[df["status"].fillna("ok").isin(["ok", "skipped"]) & df["seconds"].notna()]
    for (preset, scene), g in ok.groupby(["preset", "scene"]):
        amax = int(g["alpha_s"].max())
        g = g[g["alpha_s"] == amax]
        skey = str(g["scene_key"].iloc[0])
        refs = {}
        for r in ("thin_lens", "dense_sas"):
            p = run.reference_image(skey, r)
            if p.is_file():
                refs[r] = _read_png(p)
        outs = {}
        for m in sorted(g["method"].unique(), key=lambda m: METHOD_ORDER.index(m) if m in METHOD_ORDER else 99):
            gm = g[g["method"] == m]
            d = next((s for s in ("gt", "none", "estimated") if s in set(gm["disparity"])), gm["disparity"].iloc[0])
            key = gm[gm["disparity"] == d]["case_key"].iloc[0]
            p = run.case_image(key)
            if p.is_file():
                outs[row_label(m, d)] = _read_png(p)
        if not outs:
            continue
        crop = int(g["crop"].iloc[0]) if "crop" in g.columns and not np.isnan(g["crop"].iloc[0]) else 0
        safe = "".join(ch if ch.isalnum() or ch in "-_" else "_" for ch in str(scene))
        twice = ok[ok["scene"] == scene]["preset"].nunique() > 1  # same scene name in two presets
        name = f"visual_{preset}_{safe}.png" if twice else f"visual_{safe}.png"
        labels = run.region_labels(skey)
        regions = None
        if labels.is_file():
            import imageio.v3 as iio

            regions = iio.imread(labels)
        written.append(visual(scene, refs, outs, out / name, crop=crop, title=f"{scene} ({preset}, alpha_s = {amax})",
                              regions=regions))
    return written
