"""``lfbench doctor``: the Mitsuba variant, libLLVM path, versions, threads and cache folder."""

from __future__ import annotations

import sys


def register(sub) -> None:
    p = sub.add_parser("doctor", help="print the Mitsuba variant, LLVM path, versions and threads")
    p.set_defaults(func=cmd_doctor)


def cmd_doctor(args) -> int:
    import lfbench
    from lfbench.render.mitsuba import find_llvm, info

    inf = info()
    print(f"lfbench  {lfbench.__version__}")
    print(f"mitsuba  {inf.mitsuba_version}")
    print(f"drjit    {inf.drjit_version}")
    print(f"variant  {inf.variant}")
    print(f"llvm     {inf.llvm_path or 'none (found: ' + str(find_llvm()) + ')'}")
    print(f"threads  {inf.threads}")
    from lfbench.ops.drjit_sum import variants

    for name, state in variants().items():  # the backends of backend="drjit" (lfbench.ops.drjit_sum)
        print(f"drjit-{name:<5}{state}")
    print(f"python   {sys.version.split()[0]}")
    from lfbench.render.grid import cache_root

    print(f"cache    {cache_root()}")
    return 0
