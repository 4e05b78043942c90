"""``lfbench tune NAME``: re-choose a tuned constant on the dev scenes and say whether it agrees with the code."""

from __future__ import annotations


def register(sub) -> None:
    p = sub.add_parser("tune", help="re-choose a tuned constant on the dev scenes (max_cell_px, fdl_lambdas, "
                                    "camera_blur)",
                       description="Measure the candidates of a tuned constant on the dev scenes only (the `dev` "
                                   "suite; never a test scene), apply its stated rule and print what it chose, the "
                                   "value the code holds, whether they agree, the candidates' scores and the scenes. "
                                   "Writes nothing into the repository; the runs are cached under the render cache.")
    p.add_argument("name", nargs="?", metavar="NAME", help="the constant (see --list)")
    p.add_argument("--list", action="store_true", help="list the tuned constants and their rules")
    p.add_argument("--scenes", nargs="+", metavar="SCENE", help="a subset of the dev scenes (default: all of them)")
    p.add_argument("--out", metavar="FILE", help="also write the result to FILE (.json, else markdown); an existing "
                                                 "file only if `lfbench tune` wrote it")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=_tune)


def _tune(args) -> int:
    from lfbench.cli import UsageError
    from lfbench.evaluate.tuning import TUNERS, format_result, get_tuner, write_record

    if args.list:
        for t in TUNERS.values():
            print(f"{t.name:12s} {t.summary}")
        return 0
    if not args.name:
        raise UsageError("give NAME (one of " + ", ".join(TUNERS) + ") or --list")
    tuner = get_tuner(args.name)
    result = tuner.fn(args.scenes, progress=not args.quiet)
    print(format_result(result))
    if args.out:
        print(write_record(result, args.out))
    return 0
