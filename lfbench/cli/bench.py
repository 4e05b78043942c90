"""``lfbench bench``: time every method's phases on the paper's light-field shapes."""

from __future__ import annotations


from . import UsageError


def _scaling_methods() -> tuple:
    from lfbench.evaluate.bench import SCALING_METHODS

    return SCALING_METHODS


def register(sub) -> None:
    p = sub.add_parser("bench", help="time every registered method (prepare/render) on paper-like shapes",
                       description="Time every registered method on two-plane light fields built from arrays, "
                                   "at the paper's Table 3 shapes (default) or --sizes; writes bench.csv and "
                                   "bench.md (with the paper's numbers and the speed targets) into --out.")
    p.add_argument("--sizes", nargs="+", metavar="SxTxN[@A]",
                   help="light-field shapes, e.g. 5x5x512 3x3x512@4 (default: the paper's five cases at its sizes, "
                        "Stanford at 1024 px, and a 5x5x512 disparity ramp over [-4, 4] px/view)")
    p.add_argument("--quick", action="store_true", help="the default cases with Stanford at 512 px")
    p.add_argument("--scaling", action="store_true",
                   help="also time --methods (default: " + ", ".join(_scaling_methods()) + ") against pixels, views and "
                        "disparity range: scaling.csv/.md/.png with fitted exponents")
    p.add_argument("--no-memory", action="store_true", help="skip the untimed tracemalloc run per method (peak_mib)")
    p.add_argument("--methods", nargs="+", metavar="NAME", help="only these methods (default: every registered one, and NAME+drjit for each with a Dr.Jit backend); NAME+drjit times a method's "
                        "Dr.Jit backend (backend=\"drjit\") as its own row")
    p.add_argument("--repeats", type=int, default=3, metavar="N", help="timed repeats after one warm-up (default 3)")
    p.add_argument("--out", default="reports/bench", metavar="DIR", help="output folder (default reports/bench)")
    p.add_argument("--focus", type=float, default=None, metavar="D",
                   help="refocus disparity d_F in px per view step of each grid (default 0.41: fractional, so shifts interpolate)")
    p.add_argument("--no-estimators", action="store_true",
                   help="skip the disparity estimators' benchmark (5x5 views of 512^2, estimators.md)")
    p.add_argument("--force", action="store_true", help="write into a non-empty --out folder that lfbench did not create")
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(func=_bench)


def _bench(args) -> int:
    from lfbench.core.outdir import claim_output_dir
    from lfbench.evaluate import provenance
    from lfbench.evaluate.bench import (DEFAULT_FOCUS, PAPER_CASES, QUICK_CASES, SCALING_METHODS, BenchOptions,
                                        bench_entry, parse_size, run_bench, run_scaling)
    from lfbench.refocusing.registry import METHODS
    from lfbench.report.bench import fdl_target_line, write_bench

    options = BenchOptions(repeats=args.repeats, focus=DEFAULT_FOCUS if args.focus is None else args.focus,
                           progress=not args.no_progress, memory=not args.no_memory)
    if args.sizes and args.quick:
        raise UsageError("--quick and --sizes exclude each other (--quick is the paper's shapes at 512 px)")
    cases = [parse_size(s) for s in args.sizes] if args.sizes else list(QUICK_CASES if args.quick else PAPER_CASES)
    for m in args.methods or []:
        bench_entry(m)  # unknown, or no Dr.Jit backend: one line before any work
    out = claim_output_dir(args.out, force=args.force)
    sources = provenance.collect(args.methods or METHODS.names(), provenance.BENCH_MODULES)  # hashed before the work
    df = run_bench(cases, args.methods, options=options)
    for p in write_bench(df, cases, out):
        print(p)
    print(fdl_target_line(df))
    print(fdl_target_line(df, "fdl_tuned"))
    if args.scaling:
        from lfbench.report.bench import write_scaling

        methods = args.methods or [m for m in SCALING_METHODS if m in METHODS]
        for p in write_scaling(run_scaling(methods, options), out):
            print(p)
    if not args.no_estimators:
        from lfbench.estimate.bench import bench_estimators
        from lfbench.report.bench import write_estimator_bench

        print(write_estimator_bench(bench_estimators(repeats=args.repeats), out / "estimators.md"))
    provenance.record(out, "bench", args.command_line, sources, step="bench")
    return 0
