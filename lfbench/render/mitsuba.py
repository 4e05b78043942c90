"""The one place that chooses the Mitsuba variant.

Why: Mitsuba's variant is process-global and its fast `llvm_ad_rgb` variant
needs a libLLVM >= 16 (14/15 abort with "Cannot select fmaximum"), which Debian
does not preinstall.  So before the first `import mitsuba` we look for the
newest libLLVM >= 16 and point Dr.Jit at it through `DRJIT_LIBLLVM_PATH`
(unless the user set it); without one we fall back to `scalar_rgb` (about 8x
slower) with one warning that says how to get the fast variant.  A bad
`LFBENCH_VARIANT` or `DRJIT_LIBLLVM_PATH`, or a variant whose backend does not
start here, is a ValueError naming the variable, its value and what is
expected.  Nothing is imported or set at `import lfbench` time.
"""

from __future__ import annotations

import os
import warnings
from dataclasses import dataclass

from lfbench.core.llvm import ENV as LLVM_ENV
from lfbench.core.llvm import MIN_LLVM, find_llvm, point_drjit_at_llvm, user_llvm_problem
from lfbench.core.validate import did_you_mean

__all__ = ["FALLBACK_VARIANT", "FAST_VARIANT", "MIN_LLVM", "MitsubaInfo", "find_llvm", "info", "mitsuba", "set_threads"]

FAST_VARIANT = "llvm_ad_rgb"
FALLBACK_VARIANT = "scalar_rgb"
ENV = "LFBENCH_VARIANT"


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
        forced = os.environ.get(ENV)
        if not forced or forced.startswith("llvm"):  # a variant that will load the user's libLLVM
            problem = user_llvm_problem()
            if problem:
                raise ValueError(problem)
        llvm = point_drjit_at_llvm()
        import drjit as dr
        import mitsuba as mi

        variant = forced or (FAST_VARIANT if llvm else FALLBACK_VARIANT)
        if variant not in mi.variants():
            if forced:
                raise ValueError(_unknown_variant(forced, mi.variants()))
            raise RuntimeError(f"Mitsuba variant {variant!r} (the variant lfbench chose) is not available; "
                               f"have {mi.variants()}")
        if variant == FALLBACK_VARIANT and not forced:
            warnings.warn(
                f"no libLLVM >= {MIN_LLVM} found: rendering with the slow {FALLBACK_VARIANT!r} variant. "
                "For the ~8x faster llvm_ad_rgb install Debian's libllvm19 "
                "(apt-get install libllvm19) or set DRJIT_LIBLLVM_PATH.",
                RuntimeWarning,
                stacklevel=2,
            )
        try:
            mi.set_variant(variant)
        except ImportError as e:  # its backend does not start here: no GPU, or a libLLVM Dr.Jit cannot use
            raise ValueError(_start_failure(variant, forced, e)) from None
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


def _unknown_variant(forced: str, known: list[str]) -> str:
    """The sentence for an ``LFBENCH_VARIANT`` this Mitsuba does not have."""
    return (f"{ENV}={forced!r} is not a variant of this Mitsuba{did_you_mean(forced, known)}: expected one of "
            f"{', '.join(known)} (lfbench uses {FAST_VARIANT}, or {FALLBACK_VARIANT} without a libLLVM), "
            f"or unset {ENV} to let lfbench choose")


def _start_failure(variant: str, forced: str | None, e: ImportError) -> str:
    """The sentence for a variant whose Dr.Jit backend does not start, naming the setting that chose it."""
    why = " ".join(str(e).split())
    if forced:
        return (f"{ENV}={forced!r} does not start on this machine ({why}): expected a variant that does, e.g. "
                f"{FALLBACK_VARIANT}, or unset {ENV} to let lfbench choose")
    llvm = os.environ.get(LLVM_ENV)
    return (f"Mitsuba variant {variant!r} does not start with {LLVM_ENV}={llvm!r} ({why}): expected a working "
            f"libLLVM >= {MIN_LLVM} there, or {ENV}={FALLBACK_VARIANT} (slower, no libLLVM)")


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
