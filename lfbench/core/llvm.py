"""The libLLVM that Dr.Jit's CPU backend compiles with: found once, for the renderer and the Dr.Jit kernels.

Dr.Jit's LLVM backend (Mitsuba's fast ``llvm_ad_rgb`` variant, and lfbench's own Dr.Jit kernels in
:mod:`lfbench.ops.drjit_sum`) needs a libLLVM >= 16 (14 and 15 abort with "Cannot select
fmaximum"), which Debian does not preinstall.  Before the first ``import drjit`` the newest one found
is named to Dr.Jit through ``DRJIT_LIBLLVM_PATH``, unless the user set it.
"""

from __future__ import annotations

import glob
import os
import re

MIN_LLVM = 16
_LIB_DIRS = (
    "/usr/lib/x86_64-linux-gnu",
    "/usr/lib/aarch64-linux-gnu",
    "/usr/lib",
    "/usr/lib64",
    "/usr/local/lib",
    "/opt/homebrew/opt/llvm/lib",
    "/usr/local/opt/llvm/lib",
)


def find_llvm(min_version: int = MIN_LLVM, dirs: list[str] | None = None) -> str | None:
    """Return the path of the newest libLLVM with major version >= `min_version`.

    Searches `dirs`, else the folders in ``LFBENCH_LLVM_DIRS`` (os.pathsep
    separated), else the usual system library folders.
    """
    if dirs is None:
        env = os.environ.get("LFBENCH_LLVM_DIRS")
        dirs = env.split(os.pathsep) if env is not None else [*_LIB_DIRS, "/usr/lib/llvm-*/lib"]
    candidates: dict[int, str] = {}
    patterns = []
    for d in filter(None, dirs):
        patterns += [f"{d}/libLLVM-*.so*", f"{d}/libLLVM.so.*", f"{d}/libLLVM*.dylib"]
    for pattern in patterns:
        for path in glob.glob(pattern):
            m = re.search(r"libLLVM[-.]?(?:so\.)?(\d+)", os.path.basename(path))
            if m is None:
                m = re.search(r"llvm-(\d+)", path)
            if m is None:
                continue
            major = int(m.group(1))
            if major >= min_version and os.path.isfile(path):
                # Prefer the shortest name (libLLVM-19.so over libLLVM-19.so.1).
                if major not in candidates or len(path) < len(candidates[major]):
                    candidates[major] = path
    if not candidates:
        return None
    return candidates[max(candidates)]


def point_drjit_at_llvm() -> str | None:
    """``DRJIT_LIBLLVM_PATH`` as the user set it, else set to :func:`find_llvm`'s (None when none is found)."""
    llvm = os.environ.get("DRJIT_LIBLLVM_PATH") or find_llvm()
    if llvm and "DRJIT_LIBLLVM_PATH" not in os.environ:
        os.environ["DRJIT_LIBLLVM_PATH"] = llvm
    return llvm
