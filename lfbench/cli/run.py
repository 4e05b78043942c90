"""``lfbench run SUITE``: run (or resume) a benchmark suite and write its report."""

from __future__ import annotations

from pathlib import Path



def register(sub) -> None:
    p = sub.add_parser("run", help="run (or resume) a benchmark suite and write its report",
                       description="Run every (scene, method, alpha_s, disparity) case of a suite, caching each "
                                   "result under OUT/cases/ so an interrupted run resumes; then write results.csv, "
                                   "tables, plots and claims into OUT (default reports/<suite>; a sweep suite: its "
                                   "sweep.md, sweep.csv and plots into reports/sweeps/<sweep>).")
    from lfbench.evaluate.suite import builtin_suites

    p.add_argument("suite", help=f"a suite name ({', '.join(sorted(builtin_suites()))}) or a path to a .toml file")
    p.add_argument("--methods", nargs="+", metavar="NAME", help="only these methods (default: the suite's)")
    p.add_argument("--add-methods", nargs="+", metavar="NAME",
                   help="also run these registered methods (e.g. a plugin in LFBENCH_METHODS_PATH) after the suite's "
                        "own; the rows keep the suite's name, so an existing run folder of the suite resumes")
    p.add_argument("--out", metavar="DIR", help="output folder (default reports/<suite>)")
    p.add_argument("--full", action="store_true", help="full-size presets (Stanford-like scenes at 1024x1024)")
    p.add_argument("--repeats", type=int, metavar="N",
                   help="timed repeats per case, 1 to 1000 (default: the suite's; the shipped suites time 3)")
    p.add_argument("--cache-dir", metavar="DIR", help="render cache (default: the renderer's)")
    p.add_argument("--retry-failed", action="store_true", help="recompute cases recorded as failed")
    p.add_argument("--case-timeout", type=float, metavar="SECONDS",
                   help="a case whose method runs take longer fails and the run goes on "
                        "(default: the suite's case_timeout_s, else no limit)")
    p.add_argument("--force", action="store_true", help="write into a non-empty --out folder that lfbench did not create")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--scheduler", metavar="ADDRESS", help="run the scenes on an existing dask.distributed cluster "
                   "(OUT and --cache-dir on a file system every worker sees; pip install 'lfbench[dask]')")
    p.add_argument("--workers", type=int, metavar="N", help="run the scenes on a local Dask cluster of N processes")
    p.set_defaults(func=_run)


def _run(args) -> int:
    from lfbench.evaluate import provenance
    from lfbench.evaluate.runfolder import RunFolder
    from lfbench.evaluate.runner import RunOptions, run_suite
    from lfbench.evaluate.suite import load_suite
    from lfbench.report import build_reports

    for flag, value in (("--out", args.out), ("--cache-dir", args.cache_dir)):
        if value is not None and not str(value).strip():
            raise ValueError(f"{flag} is empty; give a folder, or omit the option for the default")
    options = RunOptions(methods=args.methods, full=args.full, repeats=args.repeats, progress=not args.no_progress,
                         cache_dir=args.cache_dir, retry_failed=args.retry_failed, force=args.force,
                         scheduler=args.scheduler, workers=args.workers, case_timeout=args.case_timeout,
                         add_methods=args.add_methods)
    suite = load_suite(args.suite, full=args.full)
    default = Path("reports") / "sweeps" / suite.sweep if suite.sweep else Path("reports") / suite.name
    out = Path(args.out) if args.out else default
    df = run_suite(suite, out=out, options=options, command=args.command_line)
    if suite.sweep:  # a sweep's report is its curves (lfbench.report.sweep), not the paper's tables
        from lfbench.report.sweep import write_sweep

        write_sweep(df, out)
    else:
        build_reports(df, out, run=RunFolder(out))
    provenance.record(out, suite.name, args.command_line,
                      provenance.collect(modules=[*provenance.REPORT_MODULES, "lfbench.cli.run"],
                                         extra_files=[RunFolder(out).results]),
                      step="report")
    n_ok = int((df["status"] == "ok").sum())
    n_fail = int((df["status"] == "failed").sum())
    n_skip = int((df["status"] == "skipped").sum())
    print(f"lfbench run {suite.name}: {len(df)} rows ({n_ok} ok, {n_skip} skipped, {n_fail} failed) -> {out}/results.csv")
    if n_fail:
        for _, r in df[df["status"] == "failed"].drop_duplicates("case_key").head(10).iterrows():
            print(f"  failed: {r['scene']} {r['method']} alpha_s={r['alpha_s']} {r['disparity']}: {r['error']}")
        print("  (failed cases are cached with their error; rerun with --retry-failed to compute them again)")
        return 1
    if n_ok == 0:
        reasons = df.drop_duplicates("error")["error"].head(3).tolist()
        print(f"lfbench run {suite.name}: no case produced a score (all skipped): {'; '.join(map(str, reasons))}")
        return 1
    return 0
