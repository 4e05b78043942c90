"""``lfbench report RESULTS.csv``: rebuild tables, plots and claims from raw results."""

from __future__ import annotations

from pathlib import Path


def register(sub) -> None:
    p = sub.add_parser("report", help="rebuild tables, plots and claims from a results.csv (no recomputing)",
                       description="Rebuild tables.md/.tex, speed_vs_error.png, claims.md and, when the run's "
                                   "cases/ folder sits next to the CSV, visual_<scene>_sheet<k>_<kind>.png.")
    p.add_argument("results", help="results.csv written by `lfbench run`")
    p.add_argument("--out", metavar="DIR", help="output folder (default: the CSV's folder)")
    p.add_argument("--force", action="store_true", help="write into a non-empty --out folder that lfbench did not create")
    p.set_defaults(func=_report)


def _report(args) -> int:
    from lfbench.core.outdir import claim_output_dir
    from lfbench.evaluate import provenance
    from lfbench.evaluate.results import read_results
    from lfbench.evaluate.runfolder import RunFolder
    from lfbench.report import build_reports

    csv = Path(args.results)
    out = claim_output_dir(Path(args.out) if args.out else csv.parent, force=args.force,
                           what="--out" if args.out else "the folder of RESULTS.csv")
    df = read_results(csv)
    run = RunFolder(csv.parent)
    written = build_reports(df, out, run=run if run.cases.is_dir() else None)
    provenance.record(out, None, args.command_line,
                      provenance.collect(modules=[*provenance.REPORT_MODULES, "lfbench.cli.report"], extra_files=[csv]),
                      step="report", inputs_from=csv.parent)
    for p in written:
        print(p)
    if not run.cases.is_dir():
        print(f"note: no {run.cases} folder next to the CSV: the contact sheets visual_<scene>_sheet<k>_<kind>.png "
              "skipped (they need the run's case images)")
    return 0
