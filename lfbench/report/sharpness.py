"""``sharpness.md`` / ``sharpness.png``: how much each method's score and the ranking depend on the camera blur.

Written for a run whose rows hold two or more camera blurs of the same
renderer preset (the ``sharpness`` suite: the HCI-like grid at blur 0, 0.7
and 1.5 px).  Every number is read from ``results.csv`` and the runner's
``cases/spectra/*.json`` (the centre views' spectral statistic,
:mod:`lfbench.evaluate.spectrum`); the photographs' statistic is computed
here from ``skimage.data``, offline.

* Tables: per alpha_s and reference, each method's mean PSNR over the scenes
  that every method has at every blur (the claims' rule), with its rank per
  blur.  Disparity-based methods use ground truth (``gt``), as the "- GT"
  rows of the paper.
* Claims: :func:`lfbench.report.claims.evaluate` on each blur's rows alone
  (its presets read as their renderer preset), PASS/FAIL per blur.
* Spectra: the effective Gaussian variance of our centre views at each blur
  against that of real photographs, and the blur the matching rule gives.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from lfbench.core.atomic import atomic_file
from lfbench.evaluate.results import camera_blurs
from lfbench.evaluate.runfolder import RunFolder
from lfbench.report.claims import claims_at_blurs
from lfbench.report.published import METHOD_ORDER, capped_psnr

def _ordered(methods) -> list[str]:
    return sorted(methods, key=lambda m: (METHOD_ORDER.index(m) if m in METHOD_ORDER else 99, m))


def _means(df, blurs, alpha, reference) -> tuple[dict, list[str], list[str]]:
    """({method: {blur: mean PSNR}}, methods, common scenes): GT (or no) disparity, scenes every cell has."""
    sub = df[(df["alpha_s"] == alpha) & (df["reference"] == reference) & (df["status"].fillna("ok") == "ok")
             & df["psnr"].notna() & df["disparity"].isin(["gt", "none"])]
    methods = _ordered(sub["method"].unique())
    per = {}
    for m in methods:
        for b in blurs:
            g = sub[(sub["method"] == m) & (sub["camera_blur"] == b)]
            per[(m, b)] = dict(zip(g["scene"].astype(str), capped_psnr(g["psnr"])))
    present = [set(v) for v in per.values()]
    scenes = sorted(set.intersection(*present)) if present else []
    out = {m: {b: (float(np.mean([per[(m, b)][s] for s in scenes])) if scenes else math.nan) for b in blurs}
           for m in methods}
    return out, methods, scenes


def _rank_of(values: dict[str, float]) -> dict[str, int]:
    order = sorted(values, key=lambda m: -values[m])
    return {m: order.index(m) + 1 for m in values}


def _spectra(run: RunFolder | None) -> list[dict]:
    """The centre views' spectral sharpness the run saved, one per scene."""
    if run is None or not run.spectra.is_dir():
        return []
    rows = []
    for p in sorted(run.spectra.glob("*.json")):
        try:
            rows.append(json.loads(p.read_text()))
        except (OSError, ValueError):
            continue
    return rows


def _spectrum_lines(spectra: list[dict]) -> list[str]:
    from lfbench.evaluate.spectrum import BAND, PHOTOS, matching_blur, photographs

    photos = photographs()
    lines = ["## How sharp the views are, against photographs", "",
             "Effective Gaussian variance s2 (px^2) of the radial power spectrum's fit "
             f"`log P = a - b log f - 4 pi^2 s2 f^2` over {BAND[0]}..{BAND[1]} cycles/px (luma, sRGB-encoded, "
             "Hann window; `lfbench/evaluate/spectrum.py`), and the fraction of power above 0.25 cycles/px.", "",
             "| image | s2 (px^2) | slope b | power > 0.25 c/px |", "|---|---:|---:|---:|"]
    for name in PHOTOS:
        s = photos[name]
        lines.append(f"| photo `{name}` (skimage.data) | {s.s2:.3f} | {s.slope:.2f} | {s.high_fraction:.4f} |")
    sharp = []
    for r in sorted(spectra, key=lambda r: (float(r["camera_blur"]), r["scene"])):
        lines.append(f"| ours `{r['scene']}` ({r['render_preset']}, blur {float(r['camera_blur']):g} px) | "
                     f"{r['s2']:.3f} | {r['slope']:.2f} | {r['high_fraction']:.4f} |")
        if float(r["camera_blur"]) == 0.0:
            sharp.append(float(r["s2"]))
    photo_s2 = [p.s2 for p in photos.values()]
    lines += ["", f"Median s2 of the photographs: {np.median(photo_s2):.3f} px^2"]
    if sharp:
        rule = matching_blur(sharp, photo_s2)
        lines[-1] += (f"; of our sharp (blur 0) centre views: {np.median(sharp):.3f} px^2. The matching rule "
                      f"(`spectrum.matching_blur`, sqrt of the difference) gives a camera blur of **{rule:.2f} px**.")
    lines.append("")
    return lines


def write_sharpness(df, out: str | Path, run: RunFolder | None = None) -> list[Path]:
    """sharpness.md and sharpness.png when the rows hold two or more camera blurs; else nothing."""
    blurs = camera_blurs(df)
    if len(blurs) < 2:
        return []
    out = Path(out)
    alphas = sorted(int(a) for a in df["alpha_s"].unique())
    refs = [r for r in ("thin_lens", "dense_sas") if r in set(df["reference"])]
    lines = ["# Scene sharpness: each method's PSNR against the camera blur", "",
             "The same scenes and views, rendered once and taken through a camera with a Gaussian MTF of sigma px "
             "(`lfbench.render.camera`; views and thin-lens references alike). Mean PSNR (dB) over the scenes that "
             "every method has at every blur, ground-truth disparity where a method takes one; (n) = rank among "
             "the methods at that blur.", ""]
    figs = []
    for a in alphas:
        for r in refs:
            means, methods, scenes = _means(df, blurs, a, r)
            if not methods:
                continue
            ranks = {b: _rank_of({m: means[m][b] for m in methods}) for b in blurs}
            lines += [f"## alpha_s = {a}, against `{r}` ({len(scenes)} scenes: {', '.join(scenes) or 'none'})", "",
                      "| method | " + " | ".join(f"blur {b:g} px" for b in blurs) + " |",
                      "|---|" + "---:|" * len(blurs)]
            for m in methods:
                cells = [f"{means[m][b]:.2f} ({ranks[b][m]})" for b in blurs]
                lines.append(f"| {_label(df, m)} (`{m}`) | " + " | ".join(cells) + " |")
            lines.append("")
            if r == refs[0]:
                figs.append((a, r, means, methods))
    lines += claims_at_blurs(df, blurs)
    lines += _spectrum_lines(_spectra(run))
    png = _plot(df, figs, blurs, out / "sharpness.png")
    lines += ["![PSNR against camera blur](sharpness.png)", ""]
    path = out / "sharpness.md"
    with atomic_file(path) as f:
        f.write("\n".join(lines))
    return [path, png]


def _label(df, m: str) -> str:
    """The tables' row label of a method as this report uses it (ground truth where it takes a disparity)."""
    from lfbench.report.tables import row_label

    srcs = set(df[df["method"] == m]["disparity"])
    return row_label(m, "gt" if "gt" in srcs else "none")


def _plot(df, figs, blurs, path: Path) -> Path:
    from lfbench.report.figures import pyplot, save_figure

    plt = pyplot()
    every = _ordered({m for *_, methods in figs for m in methods})
    colours = {m: plt.get_cmap("tab20")(k % 20) for k, m in enumerate(every)}  # one colour per method in every panel
    fig, axes = plt.subplots(1, max(1, len(figs)), figsize=(5.0 * max(1, len(figs)) + 2.5, 4.2), squeeze=False)
    for ax, (a, r, means, methods) in zip(axes[0], figs):
        for m in methods:
            style = "-" if m.startswith("spatio_angular") or m == "sas" else "--"
            ax.plot(blurs, [means[m][b] for b in blurs], style, marker="o", color=colours[m], label=_label(df, m))
        ax.set_xlabel("camera blur sigma (px)")
        ax.set_ylabel(f"PSNR vs {r} (dB)")
        ax.set_title(f"alpha_s = {a}")
        ax.grid(alpha=0.3)
    handles = {}
    for ax in axes[0]:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            handles.setdefault(lab, h)
    fig.legend(list(handles.values()), list(handles), fontsize=7, loc="center right")
    fig.tight_layout(rect=(0, 0, 1 - 2.3 / (5.0 * max(1, len(figs)) + 2.5), 1))
    return save_figure(fig, path)
