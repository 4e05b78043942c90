"""The one place that chooses the Mitsuba variant.

Why: Mitsuba's variant is process-global and its fast `llvm_ad_rgb` variant
needs a libLLVM >= 16 (14/15 abort with "Cannot select fmaximum"), which Debian
does not preinstall.  So before the first `import mitsuba` we look for the
newest libLLVM >= 16 and point Dr.Jit at it through `DRJIT_LIBLLVM_PATH`
(unless the user set it); without one we fall back to `scalar_rgb` (about 8x
slower) with one warning that says how to get the fast variant.  Nothing is
imported or set at `import lfbench` time.
"""

from __future__ import annotations

import glob
import os
import re
import warnings
from dataclasses import dataclass

MIN_LLVM = 16
FAST_VARIANT = "llvm_ad_rgb"
FALLBACK_VARIANT = "scalar_rgb"
_LIB_DIRS = (
    "/usr/lib/x86_64-linux-gnu",
    "/usr/lib/aarch64-linux-gnu",
    "/usr/lib",
    "/usr/lib64",
    "/usr/local/lib",
    "/opt/homebrew/opt/llvm/lib",
    "/usr/local/opt/llvm/lib",
)


@dataclass(frozen=True)
class MitsubaInfo:
    variant: str
    llvm_path: str | None
    mitsuba_version: str
    drjit_version: str
    threads: int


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


_INFO: MitsubaInfo | None = None


def mitsuba():
    """Import mitsuba with lfbench's variant set (once per process) and return it."""
    global _INFO
    if _INFO is None:
        llvm = os.environ.get("DRJIT_LIBLLVM_PATH") or find_llvm()
        forced = os.environ.get("LFBENCH_VARIANT")
        if llvm and "DRJIT_LIBLLVM_PATH" not in os.environ:
            os.environ["DRJIT_LIBLLVM_PATH"] = llvm
        import drjit as dr
        import mitsuba as mi

        variant = forced or (FAST_VARIANT if llvm else FALLBACK_VARIANT)
        if variant not in mi.variants():
            where = "LFBENCH_VARIANT" if forced else "the variant lfbench chose"
            raise RuntimeError(f"Mitsuba variant {variant!r} ({where}) is not available; have {mi.variants()}")
        if variant == FALLBACK_VARIANT and not forced:
            warnings.warn(
                f"no libLLVM >= {MIN_LLVM} found: rendering with the slow {FALLBACK_VARIANT!r} variant. "
                "For the ~8x faster llvm_ad_rgb install Debian's libllvm19 "
                "(apt-get install libllvm19) or set DRJIT_LIBLLVM_PATH.",
                RuntimeWarning,
                stacklevel=2,
            )
        mi.set_variant(variant)
        try:
            threads = int(dr.thread_count())
        except Exception:  # pragma: no cover - older drjit
            threads = os.cpu_count() or 1
        _INFO = MitsubaInfo(
            variant=variant,
            llvm_path=os.environ.get("DRJIT_LIBLLVM_PATH") if variant.startswith("llvm") else None,
            mitsuba_version=mi.__version__,
            drjit_version=dr.__version__,
            threads=threads,
        )
    import mitsuba as mi

    return mi


def info() -> MitsubaInfo:
    """Variant, LLVM path, versions and thread count (imports mitsuba if needed)."""
    mitsuba()
    assert _INFO is not None
    return _INFO


def set_threads(n: int) -> None:
    """Dr.Jit's CPU worker threads (the renderer's, and any Dr.Jit kernel's): a Dask worker's share of the cores."""
    try:
        import drjit as dr

        dr.set_thread_count(int(n))
    except Exception:  # Dr.Jit absent or without a CPU backend: nothing to limit
        pass
