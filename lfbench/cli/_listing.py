"""The listing that ``lfbench methods`` and ``lfbench estimators`` share: one spec per block, then the failures."""

from __future__ import annotations

from typing import Callable


def print_registry(registry, heading: Callable[[object], str], option: str) -> int:
    """Print every spec of `registry` (its `heading`, summary, parameters as `option` lines) and the plugins
    that failed to load; exit code 0."""
    for spec in registry.specs():
        print(heading(spec))
        if spec.summary:
            print(f"    {spec.summary}")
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
