"""``lfbench reports``: which committed reports are current, and which are stale with the files that changed."""

from __future__ import annotations


def register(sub) -> None:
    p = sub.add_parser("reports", help="list each report folder as current, stale (with the files changed) or unknown",
                       description="For every folder below --root that holds results, compare the code and input "
                                   "files its provenance.json records (sha256 of each) with the files here: current, "
                                   "stale (N files changed: ...) or unknown (no provenance.json: the commit its "
                                   "run.json names, and what git says changed since under lfbench/, methods/, "
                                   "scenes/). Exit 0 when every report is current, 1 otherwise.")
    p.add_argument("--root", default="reports", metavar="DIR", help="the folder of the reports (default reports)")
    p.add_argument("--verbose", action="store_true",
                   help="also each report's steps (command, commit, time) and every changed file")
    p.set_defaults(func=_reports)


def _reports(args) -> int:
    from pathlib import Path

    from lfbench.report.currency import survey

    root = Path(args.root)
    entries = survey(root)
    names = [e.folder.as_posix() for e in entries]
    width = max(len(n) for n in names)
    for name, e in zip(names, entries):
        print(f"{name:<{width}}  {e.summary(args.verbose)}")
        if args.verbose:
            for line in e.details():
                print(f"{'':<{width}}    {line}")
    counts = {s: sum(e.state == s for e in entries) for s in ("current", "stale", "unknown")}
    print(f"{len(entries)} reports: " + ", ".join(f"{n} {s}" for s, n in counts.items()))
    return 0 if counts["current"] == len(entries) else 1
