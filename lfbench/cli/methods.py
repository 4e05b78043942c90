"""``lfbench methods``: the registered refocusing methods, their needs, parameters and sources."""

from __future__ import annotations


def register(sub) -> None:
    m = sub.add_parser(
        "methods",
        help="list the refocusing methods",
        description="List the registered refocusing methods: name, needed disparity, parameters "
        "with defaults, and where each was loaded from; plugins that failed to load are listed too.",
    )
    m.set_defaults(func=cmd_methods)


def cmd_methods(args) -> int:
    from lfbench.cli._listing import print_registry
    from lfbench.refocusing.registry import METHODS

    return print_registry(METHODS, lambda s: f"{s.name}  (needs: {s.needs.value}; source: {s.source})", "--param")
