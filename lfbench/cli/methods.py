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
    from lfbench.refocusing.registry import METHODS

    specs = METHODS.specs()
    for spec in specs:
        print(f"{spec.name}  (needs: {spec.needs.value}; source: {spec.source})")
        if spec.summary:
            print(f"    {spec.summary}")
        rows = spec.parameter_table()
        if rows:
            for name, t, default in rows:
                print(f"    --param {name}={default!s}   [{t}]")
        else:
            print("    (no parameters)")
    if METHODS.errors:
        print("\nfailed to load:")
        for source, err in sorted(METHODS.errors.items()):
            print(f"  {source}: {err}")
    return 0
