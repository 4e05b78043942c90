"""``lfbench methods``: the registered refocusing methods, their needs, parameters and sources."""

from __future__ import annotations


def register(sub) -> None:
    from lfbench.cli._listing import add_listing

    p = add_listing(sub, "methods", "list the refocusing methods",
                    "List the registered refocusing methods: name, needed disparity, parameters "
                    "with defaults, and where each was loaded from; plugins that failed to load are listed too. "
                    "Plugin methods: *.py files in the folders of LFBENCH_METHODS_PATH, or entry points "
                    "(methods/README.md).",
                    cmd_methods)
    p.add_argument("--brief", "--short", dest="short", action="store_true",
                   help="one line per method: its name and summary (--short: the same)")


def cmd_methods(args) -> int:
    from lfbench.cli._listing import print_registry
    from lfbench.refocusing.registry import METHODS

    def head(s) -> str:
        features = f"; serves: {', '.join(sorted(s.features))}" if s.features else ""
        return f"{s.name}  (needs: {s.needs.value}{features}; source: {s.source})"

    return print_registry(METHODS, head, "--param", short=getattr(args, "short", False))
