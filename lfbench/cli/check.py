"""``lfbench check RESULTS.csv --baseline B``: the quality regression against a committed baseline."""

from __future__ import annotations


def register(sub) -> None:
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


def _check(args) -> int:
    from lfbench.evaluate.check import check_files

    res, msg = check_files(args.results, args.baseline, update=args.update, psnr_tol=args.psnr_tol, ssim_tol=args.ssim_tol)
    print(msg)
    if args.update:
        from lfbench.evaluate.provenance import record_baseline

        record_baseline(args.baseline, args.results, args.command_line)
    return 0 if res is None or res.ok else 1
