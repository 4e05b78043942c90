"""The speed benchmark's report: ``bench.csv`` and ``bench.md`` with the paper's Table 3 beside ours.

The timings come from :func:`lfbench.evaluate.bench.run_bench`.
"""

from __future__ import annotations

from pathlib import Path

from lfbench.core.atomic import atomic_file
from lfbench.evaluate.results import write_csv
from lfbench.report.published import PAPER_NAMES, PUBLISHED_TIMES

# FDL's speed targets: 5x5 x 512x512 on the project's 2-core machine (README, "The benchmark protocol").
FDL_TARGETS = {"case": "5x5x512", "prepare": 2.0, "render": 0.1}


def _published(method: str, paper_col):
    if paper_col is None:
        return None
    label = PAPER_NAMES.get(method, "").replace(" (lfbench)", "").replace(" (paper)", "")  # both variants vs the paper's
    cols = PUBLISHED_TIMES["columns"]
    for lab, vals in PUBLISHED_TIMES["rows"]:
        if lab == label and tuple(paper_col) in cols:
            return vals[cols.index(tuple(paper_col))]
    return None


def fdl_target_line(df) -> str:
    row = df[(df["method"] == "fdl") & (df["shape"] == FDL_TARGETS["case"]) & (df["status"] == "ok")]
    if row.empty:
        return f"FDL target ({FDL_TARGETS['case']}: build <= {FDL_TARGETS['prepare']} s, refocus <= {FDL_TARGETS['render']} s): MISSING (no fdl result on that shape)"
    r = row.iloc[0]
    ok = r["prepare_seconds"] <= FDL_TARGETS["prepare"] and r["render_seconds"] <= FDL_TARGETS["render"]
    return (f"FDL target ({FDL_TARGETS['case']}: build <= {FDL_TARGETS['prepare']} s, refocus <= {FDL_TARGETS['render']} s): "
            f"{'PASS' if ok else 'FAIL'} (build {r['prepare_seconds']:.3f} s, refocus {r['render_seconds']:.3f} s, case {r['case']!r})")


def render_markdown(df, cases) -> str:
    rec = df.iloc[0] if len(df) else {}
    lines = ["# lfbench bench: time per refocus", "",
             f"Machine: {rec.get('machine', '?')}, threads {rec.get('threads', '?')}, commit {rec.get('commit', '?')}. "
             f"Two-plane light field from arrays, refocused at d_F = {rec.get('focus', '?')} px/view with rho_A = half the grid; "
             "median (spread = max - min) of the repeats after one warm-up, "
             "methods run round-robin so that ratios are side by side. Seconds; two-phase methods show build + render.", ""]
    methods = list(dict.fromkeys(df["method"]))
    header = ["Method"] + [f"{c.name} ({c.shape})" for c in cases]
    lines += ["| " + " | ".join(header) + " |", "|" + "|".join(["---"] + [":---:"] * len(cases)) + "|"]
    for m in methods:
        cells = [m]
        for c in cases:
            r = df[(df["method"] == m) & (df["case"] == c.name)]
            if r.empty:
                cells.append("-")
                continue
            r = r.iloc[0]
            if r["status"] != "ok":
                cells.append("failed")
                continue
            s = f"{r['seconds']:.3g} ({r['spread']:.2g})"
            if r.get("two_phase"):
                s += f" = {r['prepare_seconds']:.3g} + {r['render_seconds']:.3g}"
            pub = _published(m, c.paper)
            if pub is not None:
                s += f"; paper {pub:g}"
            cells.append(s)
        lines.append("| " + " | ".join(cells) + " |")
    if "sas" in methods:
        lines += ["", "Ratio to `sas` (same run; paper's ratio in brackets where it has the column):", "",
                  "| Method | " + " | ".join(c.name for c in cases) + " |", "|" + "|".join(["---"] + [":---:"] * len(cases)) + "|"]
        for m in methods:
            cells = [m]
            for c in cases:
                a = df[(df["method"] == m) & (df["case"] == c.name) & (df["status"] == "ok")]
                b = df[(df["method"] == "sas") & (df["case"] == c.name) & (df["status"] == "ok")]
                if a.empty or b.empty:
                    cells.append("-")
                    continue
                s = f"{a.iloc[0]['seconds'] / b.iloc[0]['seconds']:.2f}"
                pa, pb = _published(m, c.paper), _published("sas", c.paper)
                if pa is not None and pb:
                    s += f" [{pa / pb:.2f}]"
                cells.append(s)
            lines.append("| " + " | ".join(cells) + " |")
    lines += ["", "Published Table 3: C++ on a CPU (FDL in Matlab on a GPU), Stanford at 1024x1024; ours is Python/numpy at 512x512.",
              "", fdl_target_line(df), ""]
    return "\n".join(lines)


def write_bench(df, cases, out: str | Path) -> list[Path]:
    out = Path(out)
    write_csv(df, out / "bench.csv")
    with atomic_file(out / "bench.md") as f:
        f.write(render_markdown(df, cases))
    return [out / "bench.csv", out / "bench.md"]
