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

import os
import warnings
from dataclasses import dataclass

from lfbench.core.llvm import MIN_LLVM, find_llvm, point_drjit_at_llvm

__all__ = ["FALLBACK_VARIANT", "FAST_VARIANT", "MIN_LLVM", "MitsubaInfo", "find_llvm", "info", "mitsuba", "set_threads"]

FAST_VARIANT = "llvm_ad_rgb"
FALLBACK_VARIANT = "scalar_rgb"


@dataclass(frozen=True)
class MitsubaInfo:
    variant: str
    llvm_path: str | None
    mitsuba_version: str
    drjit_version: str
    threads: int


_INFO: MitsubaInfo | None = None


def mitsuba():
    """Import mitsuba with lfbench's variant set (once per process) and return it."""
    global _INFO
    if _INFO is None:
        llvm = point_drjit_at_llvm()
        forced = os.environ.get("LFBENCH_VARIANT")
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
