"""The listing that ``lfbench methods``, ``lfbench estimators`` and ``lfbench metrics`` share: one spec per
block (or one line with ``short``), then the plugins that failed to load; ``lfbench suites`` adds its command here
too."""

from __future__ import annotations

from typing import Callable, Iterable


def add_listing(sub, name: str, help: str, description: str, func: Callable):
    """Add the listing command `name` that runs ``func(args)``; returns its parser, for options of its own."""
    p = sub.add_parser(name, help=help, description=description)
    p.set_defaults(func=func)
    return p


def print_registry(registry, heading: Callable[[object], str], option: str | None = None,
                   names: Iterable[str] | None = None, *, short: bool = False) -> int:
    """Print the specs of `registry` and the plugins that failed to load; exit code 0.

    Each spec is its `heading`, its summary and, when `option` names the
    command-line option that sets them, its parameters as ``option name=default``
    lines.  `names` orders the specs (default: by name).  With `short`, each spec
    is one line instead: its name and its summary.
    """
    specs = registry.specs() if names is None else [registry.get(n) for n in names]
    width = max((len(spec.name) for spec in specs), default=0)
    for spec in specs:
        if short:
            print(f"{spec.name:<{width}}  {spec.summary}".rstrip())
            continue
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
