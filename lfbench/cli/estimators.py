"""``lfbench estimators``: the registered disparity estimators, what they read, their parameters and sources."""

from __future__ import annotations


def register(sub) -> None:
    p = sub.add_parser(
        "estimators",
        help="list the disparity estimators",
        description="List the registered disparity estimators (the `estimated` disparity source): name, the "
        "views it reads, parameters with defaults, and where each was loaded from; plugins that failed to "
        "load are listed too.",
    )
    p.set_defaults(func=cmd_estimators)


def cmd_estimators(args) -> int:
    from lfbench.estimate import DEFAULT_ESTIMATOR, ESTIMATORS

    for spec in ESTIMATORS.specs():
        default = " (default)" if spec.name == DEFAULT_ESTIMATOR else ""
        print(f"{spec.name}{default}  (reads: {spec.needs_views.value} views; source: {spec.source})")
        if spec.summary:
            print(f"    {spec.summary}")
        rows = spec.parameter_table()
        for name, t, value in rows:
            print(f"    --estimator-param {name}={value!s}   [{t}]")
        if not rows:
            print("    (no parameters)")
    if ESTIMATORS.errors:
        print("\nfailed to load:")
        for source, err in sorted(ESTIMATORS.errors.items()):
            print(f"  {source}: {err}")
    return 0
