"""``lfbench estimators``: the registered disparity estimators, what they read, their parameters and sources."""

from __future__ import annotations


def register(sub) -> None:
    from lfbench.cli._listing import add_listing

    add_listing(sub, "estimators", "list the disparity estimators",
                "List the registered disparity estimators (the `estimated` disparity source): name, the "
                "views it reads, parameters with defaults, and where each was loaded from; plugins that failed to "
                "load are listed too.",
                cmd_estimators)


def cmd_estimators(args) -> int:
    from lfbench.cli._listing import print_registry
    from lfbench.estimate import DEFAULT_ESTIMATOR, ESTIMATORS

    def heading(s) -> str:
        default = " (default)" if s.name == DEFAULT_ESTIMATOR else ""
        return f"{s.name}{default}  (reads: {s.needs_views.value} views; source: {s.source})"

    return print_registry(ESTIMATORS, heading, "--estimator-param")
