"""The speed benchmark's report: ``bench.csv`` and ``bench.md`` with the paper's Table 3 beside ours.

The timings come from :func:`lfbench.evaluate.bench.run_bench`.
"""

from __future__ import annotations

from pathlib import Path

from lfbench.core.atomic import atomic_file
from lfbench.evaluate.results import write_csv
from lfbench.report.published import PAPER_NAMES, PUBLISHED_TIMES

# FDL's speed targets: 5x5 x 512x512 on the project's 2-core machine, for the toolbox setting
# (`fdl`, whose build includes the toolbox's calibration of the layers) and the tuned one alike.
FDL_TARGETS = {"case": "5x5x512", "prepare": 0.5, "render": 0.05}

#: The filter's speed targets, seconds per refocus at the paper's shapes and sizes
#: (shape -> (Ours, Ours w/ MS)), checked on lfbench's variants (spatio_angular, spatio_angular_ms).
FILTER_TARGETS = {"5x5x512": (0.3, 0.1), "3x3x512": (0.2, 0.06), "9x9x1024": (6.0, 1.0), "5x5x1024": (3.0, 0.4),
                  "3x3x1024": (2.0, 0.25)}


#: Speed targets as ratios measured in the same run (method, case, phase, "yardstick" or "sas", at most):
#: the fastest run over the yardstick (the fastest mean of the views) or the median over sas's median;
#: phase "render" is a two-phase method's refocus alone (its median over the yardstick).
RATIO_TARGETS = (
    ("sas", "hci a=2 ramp", "total", "yardstick", 4.0),
    ("spatio_angular", "hci a=2 ramp", "total", "yardstick", 20.0),
    ("spatio_angular_ms", "hci a=2 ramp", "total", "yardstick", 20.0),
    ("sibr", "hci a=2 ramp", "total", "yardstick", 8.0),
    ("fdl", "hci a=2 ramp", "total", "yardstick", 150.0),
    ("fdl_tuned", "hci a=2 ramp", "total", "yardstick", 60.0),
    ("synth_sas", "hci a=2", "total", "yardstick", 100.0),
    ("fdl", "hci a=2", "render", "yardstick", 5.0),
    ("spatio_angular_ms", "stanford a=2", "total", "sas", 3.0),
    ("slfr", "hci a=4", "total", "sas", 200.0),
)


def ratio_target_lines(df) -> list[str]:
    """PASS / FAIL of :data:`RATIO_TARGETS` for every target whose case and method were benchmarked,
    with the ratio and, when missed, by how much."""
    ok = df[df["status"] == "ok"]
    lines = []
    for method, case, phase, base, target in RATIO_TARGETS:
        r = ok[(ok["method"] == method) & (ok["case"] == case)]
        if r.empty:
            continue
        r = r.iloc[0]
        if base == "sas":
            s = ok[(ok["method"] == "sas") & (ok["case"] == case)]
            if s.empty:
                continue
            got, what = float(r["seconds"]) / float(s.iloc[0]["seconds"]), "sas (medians)"
        elif phase == "render":
            got, what = float(r["render_seconds"]) / float(r["yardstick_seconds"]), "the yardstick (median render)"
        else:
            got, what = float(r["min_seconds"]) / float(r["yardstick_seconds"]), "the yardstick"
        label = f"`{method}`{' render' if phase == 'render' else ''} on {case}"
        verdict = "**PASS**" if got <= target else f"**FAIL**, {got / target:.2f}x over"
        lines.append(f"- {label}: {got:.1f}x {what}, target <= {target:g}x: {verdict}")
    return lines


def _published(method: str, paper_col):
    if paper_col is None:
        return None
    label = PAPER_NAMES.get(method, "").replace(" (lfbench)", "").replace(" (paper)", "")  # both variants vs the paper's
    cols = PUBLISHED_TIMES["columns"]
    for lab, vals in PUBLISHED_TIMES["rows"]:
        if lab == label and tuple(paper_col) in cols:
            return vals[cols.index(tuple(paper_col))]
    return None


def fdl_target_line(df, method: str = "fdl") -> str:
    head = (f"FDL target, `{method}` ({FDL_TARGETS['case']}: build <= {FDL_TARGETS['prepare']} s, "
            f"refocus <= {FDL_TARGETS['render']} s)")
    row = df[(df["method"] == method) & (df["shape"] == FDL_TARGETS["case"]) & (df["status"] == "ok")]
    if row.empty:
        return f"{head}: MISSING (no {method} result on that shape)"
    r = row.iloc[0]
    ok = r["prepare_seconds"] <= FDL_TARGETS["prepare"] and r["render_seconds"] <= FDL_TARGETS["render"]
    return (f"{head}: {'PASS' if ok else 'FAIL'} (build {r['prepare_seconds']:.3f} s, refocus {r['render_seconds']:.3f} s, "
            f"case {r['case']!r})")


def filter_target_lines(df) -> list[str]:
    """PASS / FAIL of :data:`FILTER_TARGETS` for every benchmarked shape that has one."""
    lines = []
    for shape, targets in FILTER_TARGETS.items():
        for method, target in zip(("spatio_angular", "spatio_angular_ms"), targets):
            r = df[(df["method"] == method) & (df["shape"] == shape) & (df["status"] == "ok")]
            if r.empty:
                continue
            t = float(r.iloc[0]["seconds"])
            lines.append(f"- `{method}` {shape} ({r.iloc[0]['case']}): {t:.3g} s, target <= {target:g} s: "
                         f"**{'PASS' if t <= target else 'FAIL'}**")
    return lines


def _slow(df) -> str:
    from lfbench.evaluate.bench import SLOW_SECONDS

    return f"{SLOW_SECONDS:g} s"


def _sas_ratio(df, m: str, c) -> str | None:
    a = df[(df["method"] == m) & (df["case"] == c.name) & (df["status"] == "ok")]
    b = df[(df["method"] == "sas") & (df["case"] == c.name) & (df["status"] == "ok")]
    if a.empty or b.empty:
        return None
    s = f"{a.iloc[0]['seconds'] / b.iloc[0]['seconds']:.2f}"
    pa, pb = _published(m, c.paper), _published("sas", c.paper)
    return s + (f" [{pa / pb:.2f}]" if pa is not None and pb else "")


def _yardstick_ratio(df, m: str, c) -> str | None:
    a = df[(df["method"] == m) & (df["case"] == c.name) & (df["status"] == "ok")]
    if a.empty or not (a.iloc[0].get("yardstick_seconds", 0) > 0) or "min_seconds" not in a.columns:
        return None
    return f"{a.iloc[0]['min_seconds'] / a.iloc[0]['yardstick_seconds']:.1f}x"


def _ratio_table(df, methods, cases, ratio) -> list[str]:
    """A markdown table of ``ratio(df, method, case)`` (None: '-') per method and case."""
    lines = ["| Method | " + " | ".join(c.name for c in cases) + " |", "|" + "|".join(["---"] + [":---:"] * len(cases)) + "|"]
    for m in methods:
        lines.append("| " + " | ".join([m] + [ratio(df, m, c) or "-" for c in cases]) + " |")
    return lines


def render_markdown(df, cases) -> str:
    ok_rows = df[df["status"] == "ok"] if "status" in df.columns else df
    rec = ok_rows.iloc[0] if len(ok_rows) else (df.iloc[0] if len(df) else {})
    lines = ["# lfbench bench: time per refocus", "",
             f"Machine: {rec.get('machine', '?')}, threads {rec.get('threads', '?')}, commit {rec.get('commit', '?')}, "
             f"kernels {rec.get('kernels', '?')}, allocator {rec.get('allocator', '?')}. "
             "Light fields from arrays: two textured planes at -alpha_s and +alpha_s px/view, and for the `ramp` case a "
             "textured slanted plane with disparity linear over [-2 alpha_s, 2 alpha_s] px/view; "
             f"refocused at d_F = {rec.get('focus', '?')} px/view with rho_A = half the grid; "
             "median (spread = max - min) of the repeats after one warm-up (a method whose warm-up took over "
             f"{_slow(df)} is timed by one run: spread 0), "
             "methods run round-robin so that ratios are side by side. Seconds; two-phase methods show build + render.", ""]
    from lfbench.report.published import METHOD_ORDER

    methods = sorted(dict.fromkeys(df["method"]), key=lambda m: (METHOD_ORDER.index(m) if m in METHOD_ORDER else 99, m))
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
                # a method that cannot run on this shape (NotImplementedError: SLFR off 3x3) is the paper's "x"
                cells.append("x" if str(r.get("error", "")).startswith("NotImplementedError") else "failed")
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
                  *_ratio_table(df, methods, cases, _sas_ratio)]
    if "yardstick_seconds" in df.columns and df["yardstick_seconds"].notna().any():
        sticks = ", ".join(f"{c.name} {1e3 * ok_rows[ok_rows['case'] == c.name]['yardstick_seconds'].iloc[0]:.2f} ms"
                           for c in cases if len(ok_rows[ok_rows["case"] == c.name]))
        lines += ["", "Ratio to the yardstick: the fastest of a method's runs over the fastest of 20 means of the views "
                  f"(one read of the light field), both in this run: {sticks}.", "",
                  *_ratio_table(df, methods, cases, _yardstick_ratio)]
    if "peak_mib" in df.columns and df["peak_mib"].notna().any():
        inputs = ", ".join(f"{c.name} {ok_rows[ok_rows['case'] == c.name]['input_mib'].iloc[0]:.0f}"
                           for c in cases if "input_mib" in ok_rows.columns and len(ok_rows[ok_rows["case"] == c.name]))
        lines += ["", "Peak memory of one run, MiB (Python and numpy allocations by `tracemalloc`, the input light "
                  "field excluded; OpenCV's and pocketfft's native scratch is not counted). The input light fields "
                  f"(views and disparity) hold: {inputs or '?'} MiB.", "",
                  "| Method | " + " | ".join(c.name for c in cases) + " |", "|" + "|".join(["---"] + [":---:"] * len(cases)) + "|"]
        for m in methods:
            cells = [m]
            for c in cases:
                r = df[(df["method"] == m) & (df["case"] == c.name) & (df["status"] == "ok")]
                cells.append("-" if r.empty or r.iloc[0]["peak_mib"] != r.iloc[0]["peak_mib"] else f"{r.iloc[0]['peak_mib']:.0f}")
            lines.append("| " + " | ".join(cells) + " |")
    sizes = ", ".join(sorted({f"{c.size}x{c.size}" for c in cases}))
    lines += ["", f"Published Table 3: C++ on a CPU (FDL in Matlab on a GPU), Stanford at 1024x1024; ours is Python/numpy at {sizes}.",
              "", "Speed targets (a target applies at its own shape and size):", "",
              *filter_target_lines(df), f"- {fdl_target_line(df)}", f"- {fdl_target_line(df, 'fdl_tuned')}", "",
              "Ratio targets (measured side by side in this run; the ramp case has every bin of the filter's "
              "disparity loop occupied):", "", *ratio_target_lines(df), ""]
    return "\n".join(lines)


def write_bench(df, cases, out: str | Path) -> list[Path]:
    out = Path(out)
    write_csv(df, out / "bench.csv")
    with atomic_file(out / "bench.md") as f:
        f.write(render_markdown(df, cases))
    return [out / "bench.csv", out / "bench.md"]


def write_estimator_bench(rows: list[dict], path: Path) -> Path:
    """``estimators.md``: each estimator's median time against its target, with its error on the same input."""
    r0 = rows[0] if rows else {}
    lines = ["# lfbench bench: disparity estimators", "",
             f"Two planes (a square at +1 px/view over a plane at -0.5), {r0.get('views', '?')}x{r0.get('views', '?')} "
             f"views of {r0.get('size', '?')}^2 px; median (min-max) of {r0.get('repeats', '?')} runs after a warm-up, "
             "input checks included; error against the ground truth (16 px border left out).", "",
             "| estimator | seconds | target | PASS/FAIL | mean abs error (px) | BadPix 0.07 |", "|---|---:|---:|---|---:|---:|"]
    for r in rows:
        if "error" in r:
            lines.append(f"| {r['estimator']} | failed: {r['error']} | | | | |")
            continue
        target = r.get("target_s")
        verdict = "" if target is None else ("PASS" if r["median_s"] <= target else "FAIL")
        lines.append(f"| {r['estimator']} | {r['median_s']:.3f} ({r['min_s']:.3f}-{r['max_s']:.3f}) | "
                     f"{'' if target is None else f'{target:g}'} | {verdict} | {r['mae_px']:.4f} | {r['badpix_007']:.4f} |")
    with atomic_file(path) as f:
        f.write("\n".join(lines) + "\n")
    return path


def write_scaling(df, out: str | Path) -> list[Path]:
    """``scaling.csv``, ``scaling.md`` (fitted exponents) and ``scaling.png`` (time against each axis, log-log)."""
    from lfbench.evaluate.bench import fit_exponent
    from lfbench.report.figures import pyplot, save_figure

    out = Path(out)
    write_csv(df, out / "scaling.csv")
    ok = df[df["status"] == "ok"]
    axes = list(dict.fromkeys(ok["axis"]))
    methods = list(dict.fromkeys(ok["method"]))
    lines = ["# lfbench bench --scaling: how each method's time grows", "",
             "Two-plane light fields from arrays; one axis varied at a time around 5x5 views of 256^2 px with "
             "disparity +-2 px/view (pixels per view 128^2..1024^2; views 3x3..17x17 with rho_A half the grid; "
             "disparity range 2..16 px/view). Exponent k of a least-squares fit t ~ x^k on log-log axes; "
             f"median of the repeats, machine {ok['machine'].iloc[0] if len(ok) else '?'}.", "",
             "| method | " + " | ".join(f"k ({a})" for a in axes) + " |", "|---|" + "---:|" * len(axes)]
    for m in methods:
        ks = []
        for a in axes:
            g = ok[(ok["method"] == m) & (ok["axis"] == a)]
            ks.append(f"{fit_exponent(g['x'], g['seconds']):.2f}")
        lines.append(f"| {m} | " + " | ".join(ks) + " |")
    lines += ["", "![time against pixels, views and disparity range](scaling.png)", ""]
    with atomic_file(out / "scaling.md") as f:
        f.write("\n".join(lines))
    plt = pyplot()
    fig, axs = plt.subplots(1, len(axes), figsize=(5 * len(axes), 4), squeeze=False)
    for ax, a in zip(axs[0], axes):
        for m in methods:
            g = ok[(ok["method"] == m) & (ok["axis"] == a)].sort_values("x")
            if len(g):
                ax.loglog(g["x"], g["seconds"], marker="o", label=f"{m} (k={fit_exponent(g['x'], g['seconds']):.2f})")
        ax.set_xlabel({"pixels": "pixels per view", "views": "number of views",
                       "disparity range": "disparity range (px/view)"}.get(a, a))
        ax.set_ylabel("seconds per refocus")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=6)
    fig.tight_layout()
    png = save_figure(fig, out / "scaling.png")
    return [out / "scaling.csv", out / "scaling.md", png]
