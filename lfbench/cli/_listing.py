"""The listing that ``lfbench methods``, ``lfbench estimators`` and ``lfbench metrics`` share: one spec per
block, then the plugins that failed to load."""

from __future__ import annotations

from typing import Callable, Iterable


def add_listing(sub, name: str, help: str, description: str, func: Callable) -> None:
    """Add the listing command `name` (no options of its own) that runs ``func(args)``."""
    sub.add_parser(name, help=help, description=description).set_defaults(func=func)


def print_registry(registry, heading: Callable[[object], str], option: str | None = None,
                   names: Iterable[str] | None = None) -> int:
    """Print the specs of `registry` and the plugins that failed to load; exit code 0.

    Each spec is its `heading`, its summary and, when `option` names the
    command-line option that sets them, its parameters as ``option name=default``
    lines.  `names` orders the specs (default: by name).
    """
    specs = registry.specs() if names is None else [registry.get(n) for n in names]
    for spec in specs:
        print(heading(spec))
        if spec.summary:
            print(f"    {spec.summary}")
        if option is None:
            continue
        rows = spec.parameter_table()
        for name, t, default in rows:
            print(f"    {option} {name}={default!s}   [{t}]")
        if not rows:
            print("    (no parameters)")
    if registry.errors:
        print("\nfailed to load:")
        for source, err in sorted(registry.errors.items()):
            print(f"  {source}: {err}")
    return 0
