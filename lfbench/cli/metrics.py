"""``lfbench metrics``: the registered image metrics, their direction, check tolerance and source."""

from __future__ import annotations


def register(sub) -> None:
    from lfbench.cli._listing import add_listing

    add_listing(sub, "metrics", "list the image metrics",
                "List the registered metrics (every one is scored in `lfbench run` and compared by "
                "`lfbench check`): id, display name, whether higher is better, the tolerance `check` allows, where "
                "each was loaded from; plugins that failed to load are listed too.",
                cmd_metrics)


def cmd_metrics(args) -> int:
    from lfbench.cli._listing import print_registry
    from lfbench.evaluate.metric_registry import METRICS, ordered_names

    def heading(s) -> str:
        tol = "not checked" if s.tolerance is None else f"check tolerance {s.tolerance:g}"
        better = "higher is better" if s.higher_is_better else "lower is better"
        return f"{s.name}  ({s.display}; {better}; {tol}; source: {s.source})"

    return print_registry(METRICS, heading, names=ordered_names())
