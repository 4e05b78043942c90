"""``lfbench stats RESULTS.csv --out DIR``: paired statistics over scenes, with verdicts that hold."""

from __future__ import annotations

from pathlib import Path


def register(sub) -> None:
    from lfbench.cli._args import add_bootstrap_arguments

    p = sub.add_parser("stats", help="paired comparisons over scenes: intervals, p-values, verdicts (stats.csv/.md)",
                       description="For every (group, alpha_s, metric, disparity, reference) pair each method with "
                                   "each rival on their common scenes: the mean difference (positive = method better) "
                                   "with a BCa bootstrap interval, Wilcoxon p, Holm-adjusted p and a verdict "
                                   "PASS / FAIL / INCONCLUSIVE; Kendall's tau against the paper's ranking. Writes "
                                   "stats.csv and stats.md into --out.")
    p.add_argument("results", help="results.csv written by `lfbench run` (or any CSV with the key columns, "
                                   "metric, value and status)")
    p.add_argument("--out", metavar="DIR", required=True, help="output folder (new, empty or lfbench's own)")
    p.add_argument("--force", action="store_true",
                   help="write into a non-empty --out folder that lfbench did not create")
    add_bootstrap_arguments(p)
    p.add_argument("--md-metrics", nargs="+", metavar="ID", default=["psnr"],
                   help="metrics tabled in stats.md (default psnr; stats.csv holds every metric)")
    p.set_defaults(func=_stats)


def _stats(args) -> int:
    from lfbench.core.outdir import claim_output_dir
    from lfbench.evaluate import provenance
    from lfbench.report.stats import StatsOptions, read_scores, write_stats

    options = StatsOptions(seed=args.seed, n_resamples=args.resamples, md_metrics=tuple(args.md_metrics))
    scores = read_scores(args.results)
    out = claim_output_dir(args.out, force=args.force)
    for p in write_stats(scores, out, options):
        print(p)
    provenance.record(out, "stats", args.command_line,
                      provenance.collect(modules=provenance.STATS_MODULES, extra_files=[args.results]),
                      step="stats", inputs_from=Path(args.results).parent)
    return 0
