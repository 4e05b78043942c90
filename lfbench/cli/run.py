"""``lfbench run SUITE``, ``lfbench report RESULTS.csv``, ``lfbench check RESULTS.csv --baseline B``."""

from __future__ import annotations

from pathlib import Path

from . import UsageError


def register(sub) -> None:
    p = sub.add_parser("run", help="run (or resume) a benchmark suite and write its report",
                       description="Run every (scene, method, alpha_s, disparity) case of a suite, caching each "
                                   "result under OUT/cases/ so an interrupted run resumes; then write results.csv, "
                                   "tables, plots and claims into OUT (default reports/<suite>).")
    p.add_argument("suite", help="a suite name (paper, ci, hard) or a path to a .toml file")
    p.add_argument("--methods", nargs="+", metavar="NAME", help="only these methods (default: the suite's)")
    p.add_argument("--out", metavar="DIR", help="output folder (default reports/<suite>)")
    p.add_argument("--full", action="store_true", help="full-size presets (Stanford-like scenes at 1024x1024)")
    p.add_argument("--repeats", type=int, metavar="N", help="timed repeats per case (default: the suite's, >= 3)")
    p.add_argument("--cache-dir", metavar="DIR", help="render cache (default: the renderer's)")
    p.add_argument("--retry-failed", action="store_true", help="recompute cases recorded as failed")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=_run)

    p = sub.add_parser("report", help="rebuild tables, plots and claims from a results.csv (no recomputing)",
                       description="Rebuild tables.md/.tex, speed_vs_error.png, claims.md and, when the run's "
                                   "cases/ folder sits next to the CSV, visual_<scene>.png.")
    p.add_argument("results", help="results.csv written by `lfbench run`")
    p.add_argument("--out", metavar="DIR", help="output folder (default: the CSV's folder)")
    p.set_defaults(func=_report)

    p = sub.add_parser("check", help="fail (exit 1) when quality regressed against a baseline",
                       description="Compare PSNR/SSIM per (suite, preset, scene, method, alpha_s, disparity, "
                                   "reference) row with a baseline: exit 1 when PSNR drops > 0.1 dB, SSIM > 0.002, "
                                   "or a row disappears. --update rewrites the baseline instead.")
    p.add_argument("results", help="results.csv")
    p.add_argument("--baseline", required=True, help="baseline CSV (e.g. reports/ci/baseline.csv)")
    p.add_argument("--update", action="store_true", help="replace the baseline with these results")
    p.add_argument("--psnr-tol", type=float, default=0.1, help="allowed PSNR drop in dB (default 0.1)")
    p.add_argument("--ssim-tol", type=float, default=0.002, help="allowed SSIM drop (default 0.002)")
    p.set_defaults(func=_check)


def _run(args) -> int:
    from lfbench.evaluate.runner import run_suite
    from lfbench.evaluate.suite import load_suite

    if args.repeats is not None and args.repeats < 1:
        raise UsageError(f"--repeats must be >= 1, got {args.repeats}")
    suite = load_suite(args.suite, full=args.full)
    out = Path(args.out) if args.out else Path("reports") / suite.name
    df = run_suite(suite, out=out, methods=args.methods, full=args.full, repeats=args.repeats,
                   progress=not args.no_progress, cache_dir=args.cache_dir, retry_failed=args.retry_failed)
    n_ok = int((df["status"] == "ok").sum())
    n_fail = int((df["status"] == "failed").sum())
    n_skip = int((df["status"] == "skipped").sum())
    print(f"lfbench run {suite.name}: {len(df)} rows ({n_ok} ok, {n_skip} skipped, {n_fail} failed) -> {out}/results.csv")
    if n_fail:
        for _, r in df[df["status"] == "failed"].drop_duplicates("case_key").head(10).iterrows():
            print(f"  failed: {r['scene']} {r['method']} alpha_s={r['alpha_s']} {r['disparity']}: {r['error']}")
        print("  (failed cases are cached with their error; rerun with --retry-failed to compute them again)")
        return 1
    return 0


def _report(args) -> int:
    from lfbench.evaluate.runner import build_reports, read_results

    csv = Path(args.results)
    df = read_results(csv)
    out = Path(args.out) if args.out else csv.parent
    cases = csv.parent / "cases"
    written = build_reports(df, out, cases_dir=cases if cases.is_dir() else None)
    for p in written:
        print(p)
    if not cases.is_dir():
        print(f"note: no {cases} folder next to the CSV: visual_<scene>.png skipped (they need the run's case images)")
    return 0


def _check(args) -> int:
    from lfbench.evaluate.check import check_files

    if args.psnr_tol < 0 or args.ssim_tol < 0:
        raise UsageError("--psnr-tol and --ssim-tol must be >= 0")
    res, msg = check_files(args.results, args.baseline, update=args.update, psnr_tol=args.psnr_tol, ssim_tol=args.ssim_tol)
    print(msg)
    return 0 if res is None or res.ok else 1
