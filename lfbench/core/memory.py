"""How much memory a new allocation may take: read once here for every stage that checks before it allocates
(the renderer's grid, FDL's working set)."""

from __future__ import annotations

import os


def available_bytes() -> int | None:
    """Memory available to a new allocation (Linux ``MemAvailable``), or None when unknown."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


#: glibc's mallopt parameters (malloc.h)
_M_TRIM_THRESHOLD, _M_MMAP_MAX = -1, -4

_kept: bool | None = None


def keep_freed_memory() -> bool:
    """Ask the C allocator to keep freed memory for the next allocation instead of handing it back to the OS.

    Why: glibc serves every allocation over its mmap threshold (128 KiB to
    32 MiB) with fresh pages and unmaps them on free, so each refocus pays a
    page fault (and the kernel's zeroing) for every page of every temporary
    view-sized array, again on every call; trimming does the same to the
    heap's top.  With ``M_MMAP_MAX = 0`` and no trimming, freed blocks are
    reused: the process's peak resident memory stays the largest working
    set, as without the setting, but it does not shrink after the peak.

    Called once by the command line and by each Dask worker; a library user
    may call it too.  ``LFBENCH_KEEP_MEMORY=0`` leaves the allocator alone.
    Returns whether the setting took (False off glibc, or when switched off).
    """
    global _kept
    if _kept is not None:
        return _kept
    _kept = False
    if os.environ.get("LFBENCH_KEEP_MEMORY", "1").strip() == "0":
        return _kept
    try:
        import ctypes
        import ctypes.util

        name = ctypes.util.find_library("c")
        libc = ctypes.CDLL(name) if name else None
        mallopt = getattr(libc, "mallopt", None)
        if mallopt is None:
            return _kept
        # largest int: never trim; 0 mmaps: big blocks come from the heap and are reused when freed
        _kept = bool(mallopt(_M_TRIM_THRESHOLD, 2**31 - 1)) and bool(mallopt(_M_MMAP_MAX, 0))
    except (OSError, AttributeError):  # pragma: no cover - not glibc
        _kept = False
    return _kept


def freed_memory_kept() -> bool:
    """Whether :func:`keep_freed_memory` took effect in this process."""
    return bool(_kept)
