"""The libLLVM that Dr.Jit's CPU backend compiles with: found once, for the renderer and the Dr.Jit kernels.

Dr.Jit's LLVM backend (Mitsuba's fast ``llvm_ad_rgb`` variant, and lfbench's own Dr.Jit kernels in
:mod:`lfbench.ops.drjit_sum`) needs a libLLVM >= 16 (14 and 15 abort with "Cannot select
fmaximum"), which Debian does not preinstall.  Before the first ``import drjit`` the newest one found
is named to Dr.Jit through ``DRJIT_LIBLLVM_PATH``, unless the user set it; a path the user set that cannot
be such a library is refused in one sentence (:func:`user_llvm_problem`).
"""

from __future__ import annotations

import glob
import os
import re

MIN_LLVM = 16
ENV = "DRJIT_LIBLLVM_PATH"
_LIBRARY_MAGIC = (b"\x7fELF", b"\xfe\xed\xfa\xce", b"\xfe\xed\xfa\xcf", b"\xce\xfa\xed\xfe", b"\xcf\xfa\xed\xfe",
                  b"\xca\xfe\xba\xbe", b"MZ")  # ELF, Mach-O (32/64 bit, either byte order, universal), PE
_LIB_DIRS = (
    "/usr/lib/x86_64-linux-gnu",
    "/usr/lib/aarch64-linux-gnu",
    "/usr/lib",
    "/usr/lib64",
    "/usr/local/lib",
    "/opt/homebrew/opt/llvm/lib",
    "/usr/local/opt/llvm/lib",
)


def llvm_major(path: str) -> int | None:
    """The major version a libLLVM's path names (``libLLVM-19.so``, ``libLLVM.so.19``, ``.../llvm-19/lib/...``)."""
    m = re.search(r"libLLVM[-.]?(?:so\.)?(\d+)", os.path.basename(path))
    if m is None:
        m = re.search(r"llvm-(\d+)", path)
    return None if m is None else int(m.group(1))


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
            major = llvm_major(path)
            if major is not None and major >= min_version and os.path.isfile(path):
                # Prefer the shortest name (libLLVM-19.so over libLLVM-19.so.1).
                if major not in candidates or len(path) < len(candidates[major]):
                    candidates[major] = path
    if not candidates:
        return None
    return candidates[max(candidates)]


def point_drjit_at_llvm() -> str | None:
    """``DRJIT_LIBLLVM_PATH`` as the user set it, else set to :func:`find_llvm`'s (None when none is found)."""
    llvm = os.environ.get(ENV) or find_llvm()
    if llvm and ENV not in os.environ:
        os.environ[ENV] = llvm
    return llvm


def user_llvm_problem() -> str | None:
    """Why ``DRJIT_LIBLLVM_PATH``, as the user set it, cannot be Dr.Jit's libLLVM, in one sentence naming the
    variable, its value and what is expected; None when it is unset or looks usable.

    Checked before ``import drjit``: a missing file, a folder, a file that is no shared library or a libLLVM
    older than :data:`MIN_LLVM` (which aborts the process rather than raise) would otherwise surface as
    Dr.Jit's own error, or a crash, far from the variable that caused it.
    """
    path = os.environ.get(ENV)
    if not path:
        return None
    if "\x00" in path:
        problem = "contains a NUL byte"
    elif not os.path.exists(path):
        problem = "does not exist"
    elif os.path.isdir(path):
        problem = "is a folder"
    elif (major := llvm_major(path)) is not None and major < MIN_LLVM:
        problem = f"is libLLVM {major} (older than {MIN_LLVM}, Dr.Jit aborts with 'Cannot select fmaximum')"
    else:
        try:
            with open(path, "rb") as f:
                head = f.read(4)
        except OSError as e:
            problem = f"cannot be read ({e.strerror or e})"
        else:
            problem = None if head.startswith(_LIBRARY_MAGIC) else "is not a shared library"
    if problem is None:
        return None
    found = find_llvm()
    return (f"{ENV}={path!r} {problem}: expected the path of a libLLVM >= {MIN_LLVM} shared library file"
            + (f" (this machine has {found})" if found else "") + f", or unset {ENV} to let lfbench find one")
