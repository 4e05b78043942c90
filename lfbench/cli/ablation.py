"""``lfbench ablation RESULTS.csv --out DIR``: each component of the filter switched off, paired over scenes."""

from __future__ import annotations

from pathlib import Path


def register(sub) -> None:
    from lfbench.cli._args import add_bootstrap_arguments

    p = sub.add_parser("ablation", help="each component of the filter switched off: paired differences over scenes "
                                        "(ablation.csv/.md)",
                       description="Pairs every registered variant '<method>.<what>' with '<method>', and the fixed "
                                   "pairs of lfbench.report.ablation (pyramid, Eq. 10 kernels, the printed filter "
                                   "against SAS), over the scenes of a results file: the mean difference (positive = "
                                   "the component helps) with a BCa interval, Wilcoxon and Holm p, and a verdict, "
                                   "for the focal planes pooled and each focus rule (near, middle, far). Writes "
                                   "ablation.csv and ablation.md into --out.")
    p.add_argument("results", help="results.csv (or .csv.gz) written by `lfbench run` of the `ablation` suite")
    p.add_argument("--out", metavar="DIR", required=True, help="output folder (new, empty or lfbench's own)")
    p.add_argument("--force", action="store_true",
                   help="write into a non-empty --out folder that lfbench did not create")
    add_bootstrap_arguments(p)
    p.set_defaults(func=_ablation)


def _ablation(args) -> int:
    from lfbench.core.outdir import claim_output_dir
    from lfbench.evaluate import provenance
    from lfbench.refocusing.registry import METHODS
    from lfbench.report.ablation import read_ablation_scores, write_ablation
    from lfbench.report.stats import StatsOptions

    options = StatsOptions(seed=args.seed, n_resamples=args.resamples)
    scores = read_ablation_scores(args.results)
    out = claim_output_dir(args.out, force=args.force)
    summaries = {spec.name: spec.summary for spec in METHODS.specs()}
    for p in write_ablation(scores, out, summaries, options):
        print(p)
    provenance.record(out, "ablation", args.command_line,
                      provenance.collect(modules=provenance.ABLATION_MODULES, extra_files=[args.results]),
                      step="ablation", inputs_from=Path(args.results).parent)
    return 0
