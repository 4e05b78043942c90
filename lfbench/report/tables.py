"""Paper-style tables (Tables 1-3 of Alain & Smolic 2021) from results rows, with the published numbers.

Layout: methods as rows, alpha_s as columns, "PSNR / SSIM" averaged over the
scenes of a grid preset, one table per (preset, reference); best in bold and
second in italic, PSNR and SSIM ranked separately (the paper marks whole
cells, which is ambiguous where PSNR and SSIM disagree, e.g. its Table 2);
"x" where a method cannot run (every scene skipped), "failed" where it
crashed.  A mean over fewer scenes than the preset has is marked "(n/N)".
Table 3: mean over scenes of the median time in seconds.

Every table of a report (here, in :mod:`lfbench.report.scores` and the contact sheets of
:mod:`lfbench.report.plots`) names its rows with :func:`row_label` and orders them with
:func:`row_order`: the rows with ground-truth disparity (or none needed) first, then the others;
built-ins in :data:`METHOD_ORDER` before plugins, these alphabetically by label.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from lfbench.core.atomic import atomic_file
from lfbench.evaluate.metric_registry import require_in_range
from lfbench.evaluate.results import SATURATION_DB, floor_summary, saturated
from lfbench.report.published import (  # noqa: F401  (re-exported for the report modules)
    DISPARITY_SUFFIX,
    METHOD_ORDER,
    PAPER_NAMES,
    PUBLISHED,
    PUBLISHED_TIMES,
    capped_psnr,
    method_label,
    published_scores,
    published_times,
)
from lfbench.report.stats import StatsOptions, mean_interval


def row_label(method: str, disparity: str) -> str:
    """A table row's name: the method's display name (:func:`lfbench.report.published.method_label`: the paper's
    label of a built-in, else the label the plugin registered, else its name) and " - GT" for ground-truth
    disparity (:data:`DISPARITY_SUFFIX`; another source than gt, estimated or none is named after " - ")."""
    return method_label(method) + DISPARITY_SUFFIX.get(disparity, f" - {disparity}")


#: Disparity sources whose rows form the first block of every table: ground truth, and no disparity at all.
FIRST_BLOCK = ("gt", "none")


def row_order(pairs):
    """(method, disparity) pairs in the order of the rows of every table and figure of a report.

    One rule: first the rows that use no estimate (disparity "gt", and "none" for a method that needs no
    disparity, such as SAS), then every other row (estimated disparity, any other source); within each block
    the built-in methods in :data:`METHOD_ORDER`, then the other methods (plugins) alphabetically by their
    label (:func:`row_label`, case-insensitive; ties by name, then by disparity source).
    """
    def key(pair):
        method, disparity = pair
        block = 0 if disparity in FIRST_BLOCK else 1
        if method in METHOD_ORDER:
            return (block, 0, METHOD_ORDER.index(method), "", method, str(disparity))
        return (block, 1, 0, method_label(method).casefold(), method, str(disparity))

    return sorted(pairs, key=key)


def _ok(df):
    return df["status"].fillna("ok") == "ok"


def score_table(df, preset: str, reference: str) -> dict:
    """{'alphas': [...], 'rows': [(label, {alpha: cell})]} with cell = dict(psnr, ssim, n, N, state)."""
    sub = df[(df["preset"] == preset) & (df["reference"] == reference)]
    alphas = sorted(int(a) for a in sub["alpha_s"].unique())
    n_scenes = sub["scene"].nunique()
    pairs = row_order(set(zip(sub["method"], sub["disparity"])))
    rows = []
    for m, d in pairs:
        cells = {}
        for a in alphas:
            c = sub[(sub["method"] == m) & (sub["disparity"] == d) & (sub["alpha_s"] == a)]
            ok = c[_ok(c) & c["psnr"].notna()]
            if len(ok):
                ok = ok.assign(psnr=np.asarray(capped_psnr(ok["psnr"]), dtype=float), saturated=saturated(ok))
                per = ok.groupby("scene").agg(psnr=("psnr", "mean"), ssim=("ssim", "mean"), sat=("saturated", "any"))
                psnr = per["psnr"].to_numpy(dtype=float)  # a scene at several focal planes: their mean, one unit
                low, high, _, _ = mean_interval(psnr, TABLE_STATS)  # NaN under 3 scenes
                cells[a] = {"psnr": float(psnr.mean()), "ssim": float(per["ssim"].mean()), "psnr_hw": (high - low) / 2,
                            "n": len(per), "N": n_scenes, "state": "ok", "saturated": int(per["sat"].sum())}
            elif len(c) and (c["status"] == "failed").any():
                cells[a] = {"state": "failed"}
            else:
                cells[a] = {"state": "x"}
        rows.append((row_label(m, d), cells))
    return {"alphas": alphas, "rows": rows}


def ranks(values: list[float]) -> list[int | None]:
    """0 for the best (largest), 1 for the second, None otherwise; ties share a rank."""
    finite = sorted({v for v in values if v is not None and not math.isnan(v)}, reverse=True)
    out = []
    for v in values:
        if v is None or math.isnan(v):
            out.append(None)
        elif v == finite[0]:
            out.append(0)
        elif len(finite) > 1 and v == finite[1]:
            out.append(1)
        else:
            out.append(None)
    return out


#: The interval of a cell's mean PSNR over its scenes (lfbench.report.stats.mean_interval: BCa, fixed seed).
TABLE_STATS = StatsOptions(n_resamples=4999)


def _marked(table, fmt_psnr, fmt_ssim, bold, italic, pm=" ± "):
    """Rows of formatted cells with best/second marks, per column, PSNR and SSIM separately; a PSNR with the
    half-width of its interval over the scenes after ``pm`` (3 scenes or more)."""
    alphas = table["alphas"]
    marks = {}
    for a in alphas:
        cells = [cells.get(a, {"state": "x"}) for _, cells in table["rows"]]
        for key in ("psnr", "ssim"):
            vals = [round(c[key], 2 if key == "psnr" else 3) if c["state"] == "ok" else None for c in cells]
            for i, r in enumerate(ranks(vals)):
                marks[(i, a, key)] = r
    out = []
    for i, (label, cells) in enumerate(table["rows"]):
        row = [label]
        for a in alphas:
            c = cells.get(a, {"state": "x"})
            if c["state"] != "ok":
                row.append(c["state"])
                continue
            parts = []
            for key, fmt in (("psnr", fmt_psnr), ("ssim", fmt_ssim)):
                s = fmt(c[key])
                r = marks[(i, a, key)]
                s = bold(s) if r == 0 else italic(s) if r == 1 else s
                hw = c.get("psnr_hw", math.nan) if key == "psnr" else math.nan
                parts.append(s + (f"{pm}{hw:.1f}" if math.isfinite(hw) else ""))
            cell = " / ".join(parts)
            if c["n"] < c["N"]:
                cell += f" ({c['n']}/{c['N']})"
            if c.get("saturated"):
                cell += f" [sat {c['saturated']}]"
            row.append(cell)
        out.append(row)
    return out


def _md_table(header, rows) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join(["---"] + [":---:"] * (len(header) - 1)) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return lines


def _tex_escape(s: str) -> str:
    return s.replace("_", r"\_").replace("%", r"\%").replace("&", r"\&").replace("#", r"\#")


def _tex_table(caption, header, rows) -> list[str]:
    cols = "l" + "c" * (len(header) - 1)
    lines = [r"\begin{table}[t]", r"\centering", rf"\caption{{{_tex_escape(caption)}}}", rf"\begin{{tabular}}{{{cols}}}",
             r"\hline", " & ".join(header) + r" \\", r"\hline"]
    lines += [" & ".join(r) + r" \\" for r in rows]
    lines += [r"\hline", r"\end{tabular}", r"\end{table}", ""]
    return lines


def _fmt_pub(v):
    return "x" if v is None else f"{v[0]:.2f} / {v[1]:.3f}"


def published_score_rows(preset: str):
    pub = PUBLISHED.get(preset)
    if pub is None:
        return None, None
    header = ["Method (published)"] + [f"alpha_s = {a}" for a in pub["alphas"]]
    rows = [[label] + [_fmt_pub(cells.get(a)) for a in pub["alphas"]] for label, cells in pub["rows"]]
    return header, rows


def time_table(df) -> dict:
    """{'columns': [(preset, alpha)], 'rows': [(label, [seconds or None or 'x'])]} from one row per case."""
    # One row per case, an ok one where there is: a case scored against a missing reference (skipped there)
    # and a present one (ok) was timed all the same.
    first_ok = df.iloc[np.argsort(~_ok(df).to_numpy(), kind="stable")]
    cases = first_ok.drop_duplicates("case_key") if "case_key" in df.columns else first_ok.drop_duplicates(
        ["preset", "scene", "method", "alpha_s", "disparity"])
    cols = sorted({(p, int(a)) for p, a in zip(cases["preset"], cases["alpha_s"])}, key=lambda c: (_preset_order(c[0]), c[1], c[0]))
    pairs = row_order(set(zip(cases["method"], cases["disparity"])))
    rows = []
    for m, d in pairs:
        vals = []
        for p, a in cols:
            c = cases[(cases["method"] == m) & (cases["disparity"] == d) & (cases["preset"] == p) & (cases["alpha_s"] == a)]
            ok = c[_ok(c) & c["seconds"].notna()]
            vals.append(float(ok["seconds"].mean()) if len(ok) else ("failed" if (c["status"] == "failed").any() else "x"))
        rows.append((row_label(m, d), vals))
        # Two-phase methods (FDL; a one-phase method has render_seconds 0): also the render phase alone.
        sub = cases[(cases["method"] == m) & (cases["disparity"] == d) & _ok(cases)]
        if "render_seconds" in sub.columns and len(sub) and (sub["render_seconds"].fillna(0) > 0).any():
            rv = []
            for p, a in cols:
                c = sub[(sub["preset"] == p) & (sub["alpha_s"] == a) & sub["render_seconds"].notna()]
                rv.append(float(c["render_seconds"].mean()) if len(c) else "x")
            rows.append((row_label(m, d) + " (render only)", rv))
    return {"columns": cols, "rows": rows}


def worst_error_lines(df) -> list[str]:
    """Markdown: the largest per-pixel error (display-referred, 0..1) of each method per (preset, alpha_s),
    the worst over scenes - where a method breaks, which a mean PSNR hides."""
    if "max_error" not in df.columns or df["max_error"].notna().sum() == 0:
        return []
    lines = ["## Worst-pixel error (largest |reference - method| of any pixel, sRGB 0..1, worst scene)", ""]
    for reference in sorted(df["reference"].unique()):
        sub = df[df["reference"] == reference]
        if not (_ok(sub) & sub["max_error"].notna()).any():  # a reference missing everywhere: no column of x
            continue
        cols = sorted({(p, int(a)) for p, a in zip(sub["preset"], sub["alpha_s"])}, key=lambda c: (_preset_order(c[0]), c[0], c[1]))
        rows = []
        for m, d in row_order(set(zip(sub["method"], sub["disparity"]))):
            cells = []
            for p, a in cols:
                c = sub[(sub["method"] == m) & (sub["disparity"] == d) & (sub["preset"] == p) & (sub["alpha_s"] == a)]
                ok = c[_ok(c) & c["max_error"].notna()]
                if len(ok):
                    worst = ok.loc[ok["max_error"].idxmax()]
                    cells.append(f"{worst['max_error']:.3f} ({worst['scene']})")
                else:
                    cells.append("failed" if (c["status"] == "failed").any() else "x")
            rows.append([row_label(m, d)] + cells)
        lines += [f"### against `{reference}`", ""]
        lines += _md_table(["Method"] + [f"{p} alpha_s = {a}" for p, a in cols], rows)
        lines.append("")
    return lines


def _cases(df):
    """One row per case (a case has a row per reference)."""
    if "case_key" in df.columns:
        return df.drop_duplicates("case_key")
    return df.drop_duplicates([c for c in ("preset", "scene", "method", "alpha_s", "disparity", "focus")
                               if c in df.columns])


def warning_cases(df) -> list[dict]:
    """Who raised each warning: one entry {message, methods, alpha_s, disparity, scenes} per message and set of
    methods that raised it at one alpha_s and disparity source on the same scenes.  Every case that raised the
    message is named once: it is one of `methods` on one of `scenes` (with its preset in brackets when the rows
    hold several), at `alpha_s` and `disparity`.  From the ``warnings`` column (a case's messages joined by " | ")."""
    if "warnings" not in df.columns:
        return []
    cases = _cases(df)
    several = cases["preset"].nunique() > 1
    raised: dict[tuple, list[str]] = {}  # (message, scene, alpha_s, disparity) -> methods
    for preset, scene, method, a, d, text in zip(cases["preset"], cases["scene"], cases["method"], cases["alpha_s"],
                                                 cases["disparity"], cases["warnings"]):
        if not isinstance(text, str) or not text:
            continue
        where = f"{scene} ({preset})" if several else str(scene)
        for message in dict.fromkeys(m for m in text.split(" | ") if m):
            raised.setdefault((message, where, int(a), str(d)), []).append(str(method))
    grouped: dict[tuple, list[str]] = {}  # (message, methods, alpha_s, disparity) -> scenes
    for (message, where, a, d), methods in raised.items():
        ordered = tuple(m for m, _ in row_order({(m, d) for m in methods}))
        grouped.setdefault((message, ordered, a, d), []).append(where)
    return [{"message": message, "methods": methods, "alpha_s": a, "disparity": d, "scenes": sorted(scenes)}
            for (message, methods, a, d), scenes in sorted(grouped.items(), key=lambda kv: (kv[0][0], kv[0][2],
                                                                                          kv[0][3], kv[0][1]))]


def warning_lines(df) -> list[str]:
    """Markdown: how many cases raised warnings (focus outside the range, degenerate layers, ...), per method, and
    each message with the cases it came from (:func:`warning_cases`)."""
    if "warnings" not in df.columns:
        return []
    cases = _cases(df)
    w = cases["warnings"].astype(object).where(cases["warnings"].notna(), "").astype(str)
    lines = ["## Warnings", ""]
    hit = cases[w != ""]
    if hit.empty:
        return lines + [f"No case of the {len(cases)} raised a warning.", ""]
    counts = ", ".join(f"`{m}` {len(g)} of {int((cases['method'] == m).sum())}"
                       for m, g in sorted(hit.groupby("method"), key=lambda kv: kv[0]))
    lines += [f"{len(hit)} of the {len(cases)} cases raised a warning ({counts}). A row: one message and the cases "
              "that raised it, each method listed on each scene listed, at that alpha_s and disparity source.", "",
              "| warning | cases | methods | alpha_s | disparity | scenes |", "|---|---:|---|---:|---|---|"]
    for e in warning_cases(df):
        lines.append(f"| {e['message'].replace('|', '/')} | {len(e['methods']) * len(e['scenes'])} | "
                     f"{', '.join(e['methods'])} | {e['alpha_s']} | {e['disparity']} | {', '.join(e['scenes'])} |")
    return lines + ["", "Each case's warnings are in the `warnings` column of results.csv.", ""]


def _preset_order(p):
    return {"hci": 0, "stanford": 1}.get(p, 2)


def _fmt_s(v):
    return v if isinstance(v, str) else f"{v:.3g}" if v < 10 else f"{v:.1f}"


SIBR_NOTE = ("SIBR (`sibr`) blurs the centre view at the pyramid level its circle of confusion rho_A |d - d_F| "
             "calls for; subsampling by alpha_s scales rho_A by 1/alpha_s and the disparities by alpha_s, so the "
             "CoC and SIBR's image are the same at every alpha_s (the physically consistent choice). The paper's "
             "SIBR changes with alpha_s (HCI 36.85 -> 34.08 dB with GT); `sibr_paper` is SIBR as the paper describes "
             "it (its printed multi-scale filter on the centre view, the level floor(log2 |d - d_F|) of the grid's "
             "disparity, so it changes with alpha_s too), and `sibr_scatter` the classical scattering renderer of "
             "BokehMe (CVPR 2022).")


def _rankings(df):
    """Kendall's tau of each ranking against the published tables (:func:`lfbench.report.stats.ranking_table`),
    None when the rows hold nothing to rank."""
    from lfbench.evaluate.results import to_long
    from lfbench.report.stats import ranking_table, scene_means, validate_scores

    try:
        scores = validate_scores(to_long(df), "results")
    except (ValueError, KeyError):
        return None
    return ranking_table(scene_means(scores), TABLE_STATS)


def _tau_lines(ranks, preset: str) -> list[str]:
    """Under a published table: how this run's PSNR ranking agrees with it (Kendall's tau, interval over scenes)."""
    if ranks is None or not len(ranks):
        return []
    rows = ranks[ranks["group"] == preset]
    if not len(rows):
        return []
    cells = [f"{r.reference} {r.disparity} alpha_s={r.alpha_s} ours={r.ours}: {r.tau:.2f} "
             f"[{r.tau_low:.2f}, {r.tau_high:.2f}] ({r.k} methods, {r.n} scenes)" for r in rows.itertuples(index=False)]
    return ["Kendall's tau of this run's PSNR ranking against the published one (the methods in both; "
            "`lfbench stats` prints both orders): " + "; ".join(cells) + ".", ""]


def missing_reference(df, preset: str, reference: str) -> str | None:
    """The line tables.md prints instead of the table of (`preset`, `reference`) when none of its rows has a score
    and some were skipped (a reference missing for every case: a thin-lens truth over light fields that have none),
    naming the rows' skip reasons (the ``error`` column); None when a table is printed."""
    sub = df[(df["preset"] == preset) & (df["reference"] == reference)]
    status = sub["status"].fillna("ok")
    if sub.empty or ((status == "ok") & sub["psnr"].notna()).any() or not (status == "skipped").any():
        return None
    skipped = sub[status == "skipped"]
    errors = skipped["error"] if "error" in skipped.columns else skipped["scene"].map(lambda _: "")
    reasons: dict[str, list[str]] = {}
    for why, scene in zip(errors.fillna("").astype(str), skipped["scene"].astype(str)):
        scenes = reasons.setdefault(why.strip() or "no reason recorded", [])
        if scene not in scenes:
            scenes.append(scene)
    shown = "; ".join(f"{why} ({', '.join(scenes)})" for why, scenes in list(reasons.items())[:3])
    more = f"; and {len(reasons) - 3} more reasons" if len(reasons) > 3 else ""
    failed = int((status == "failed").sum())
    n = sub["scene"].nunique()
    return (f"{preset}: no table against `{reference}`: the reference is missing, all {len(skipped)} rows of the "
            f"{n} scene{'s' if n != 1 else ''} were skipped" + (f" ({failed} more failed)" if failed else "")
            + f": {shown}{more}.".replace("|", "/"))


def _score_lines(df, preset: str, reference: str, md: list, tex: list) -> None:
    """The table of (`preset`, `reference`) and its noise floor appended to `md` and `tex`, or the line of
    :func:`missing_reference`."""
    missing = missing_reference(df, preset, reference)
    if missing is not None:
        md += [missing, ""]
        tex += [f"% {missing}", ""]
        return
    t = score_table(df, preset, reference)
    n = df[(df["preset"] == preset)]["scene"].nunique()
    title = f"{preset}: PSNR / SSIM against `{reference}` ({n} scene{'s' if n != 1 else ''})"
    header = ["Method"] + [f"alpha_s = {a}" for a in t["alphas"]]
    md += [f"## {title}", ""]
    md += _md_table(header, _marked(t, lambda v: f"{v:.2f}", lambda v: f"{v:.3f}", lambda s: f"**{s}**", lambda s: f"*{s}*"))
    floor = floor_summary(df[(df["preset"] == preset) & (df["reference"] == reference)])
    md += ["", (f"Noise floor of `{reference}` (two-seed PSNR, linear RGB): {floor}; [sat k] = k scenes within "
                f"{SATURATION_DB:g} dB of their floor (saturated: they measure the reference's noise; left "
                "out of claims)." if floor else f"Noise floor of `{reference}`: not recorded (a saved or real "
                "light field, or results from before lfbench recorded it)."), ""]
    tex_rows = _marked(t, lambda v: f"{v:.2f}", lambda v: f"{v:.3f}", lambda s: rf"\textbf{{{s}}}", lambda s: rf"\textit{{{s}}}",
                       r" $\pm$ ")
    tex += _tex_table(title.replace("`", ""), ["Method"] + [f"$\\alpha_s = {a}$" for a in t["alphas"]],
                      [[_tex_escape(r[0])] + r[1:] for r in tex_rows])


def _published_lines(preset: str, ranks, md: list, tex: list) -> None:
    """The paper's table of `preset` (:func:`lfbench.report.published.published_scores`; none for a preset the
    paper has no table of) and Kendall's tau against it, appended to `md` and `tex`."""
    pub = published_scores(preset)
    if pub is None:
        return
    ph, pr = published_score_rows(preset)
    md += [f"### {pub['title']}", "",
           "Published numbers, for comparing rankings only: other data (real HCI/Stanford light fields), "
           "8-bit images, the authors' implementations.", ""]
    md += _md_table(ph, pr)
    md.append("")
    md += _tau_lines(ranks, preset)
    tex += _tex_table(pub["title"], ["Method (published)"] + [f"$\\alpha_s = {a}$" for a in pub["alphas"]],
                      [[_tex_escape(r[0])] + r[1:] for r in pr])


PUBLISHED_TIMES_TITLE = "Table 3 (published, seconds; C++ on CPU, FDL in Matlab on a GPU, 1024x1024 Stanford)"


def _time_lines(df, md: list, tex: list) -> None:
    """Table 3's layout of this run's times and, for the presets it describes
    (:func:`lfbench.report.published.published_times`), the published Table 3, appended to `md` and `tex`."""
    t = time_table(df)
    if not t["rows"]:
        return
    header = ["Method"] + [f"{p} alpha_s = {a}" for p, a in t["columns"]]
    rows = [[label] + [_fmt_s(v) for v in vals] for label, vals in t["rows"]]
    md += ["## Processing time in seconds (Table 3 layout)", "",
           "Mean over scenes of the median of the timed repeats (method alone, no I/O); machine and threads in results.csv.", ""]
    md += _md_table(header, rows)
    md.append("")
    tex += _tex_table("Processing time in seconds", ["Method"] + [f"{p} $\\alpha_s = {a}$" for p, a in t["columns"]],
                      [[_tex_escape(r[0])] + r[1:] for r in rows])
    pub = published_times(df["preset"].unique())
    if pub is None:
        return
    pc = pub["columns"]
    cells = [[label] + ["x" if v is None else f"{v:g}" for v in vals] for label, vals in pub["rows"]]
    md += [f"### {PUBLISHED_TIMES_TITLE}", ""]
    md += _md_table(["Method (published)"] + [f"{p} alpha_s = {a}" for p, a in pc], cells)
    md.append("")
    tex += _tex_table(PUBLISHED_TIMES_TITLE, ["Method (published)"] + [f"{p} $\\alpha_s = {a}$" for p, a in pc],
                      [[_tex_escape(r[0])] + r[1:] for r in cells])


def write_tables(df, out: str | Path) -> list[Path]:
    """Write tables.md and tables.tex into `out`; returns their paths.  Rows with a score outside its metric's
    valid range raise ValueError naming the first (:func:`lfbench.evaluate.metric_registry.require_in_range`)."""
    require_in_range(df)
    out = Path(out)
    md = ["# Refocusing quality and speed", "",
          "Mean over scenes; PSNR (dB) / SSIM through one colour pipeline and border crop "
          "(see reports/README.md). **Bold** best, *italic* second, PSNR and SSIM ranked separately; "
          "x = the method cannot run here; (n/N) = mean over n of N scenes. PSNR ± the half-width of the 95 % "
          "bootstrap interval of its mean over the scenes (BCa, 3 scenes or more; with few scenes too short to "
          "trust): two rows' intervals are not their difference's, which `lfbench stats` pairs scene by scene.", ""]
    if "sibr" in set(df["method"]):
        md += [SIBR_NOTE, ""]
    from lfbench.evaluate.results import camera_blurs

    blurs = camera_blurs(df)
    if any(blurs):
        md += [f"Scenes taken through a camera blur of {', '.join(f'{b:g}' for b in blurs)} px (a Gaussian MTF on "
               "views and thin-lens references; `camera_blur` column, `lfbench.render.camera`).", ""]
    if "d_range_source" in df.columns:
        est = sorted(df[df["d_range_source"].astype(str).str.startswith("estimated")]["scene"].unique())
        if est:
            md += [f"Without ground truth ({', '.join(est)}): d_F, the crop and the disparity range come from the suite's "
                   "estimate on the full grid (its 0.5-99.5 % percentiles), their rows use estimated disparity only, "
                   "and there is no thin-lens truth (`dense_sas` only).", ""]
    tex = ["% Generated by lfbench (lfbench/tables.py); needs no package beyond LaTeX2e.", ""]
    ranks = _rankings(df)
    for preset in sorted(df["preset"].unique(), key=_preset_order):
        for reference in sorted(df[df["preset"] == preset]["reference"].unique()):
            _score_lines(df, preset, reference, md, tex)
        _published_lines(preset, ranks, md, tex)
    _time_lines(df, md, tex)
    md += worst_error_lines(df)
    md += warning_lines(df)
    paths = []
    for name, lines in (("tables.md", md), ("tables.tex", tex)):
        with atomic_file(out / name) as f:
            f.write("\n".join(lines) + "\n")
        paths.append(out / name)
    return paths
