"""What ran a benchmark: machine, thread count, commit, versions (asv's lesson: results carry them)."""

from __future__ import annotations

import functools
import os
import platform
import subprocess
from pathlib import Path

THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS", "DRJIT_NUM_THREADS")


def threads() -> int:
    """CPU cores this process may use (affinity mask, else cpu_count)."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # pragma: no cover - non-Linux
        return os.cpu_count() or 1


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:  # pragma: no cover
        pass
    return platform.processor() or platform.machine()


@functools.lru_cache(maxsize=1)
def commit() -> str:
    """The checkout's commit (with '+dirty' when files changed), or 'unknown'."""
    root = Path(__file__).resolve().parents[2]
    try:
        sha = subprocess.run(["git", "-C", str(root), "rev-parse", "--short=12", "HEAD"], capture_output=True, text=True, timeout=10)
        if sha.returncode != 0:
            return "unknown"
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"], capture_output=True, text=True, timeout=10)
        return sha.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def machine() -> str:
    """One line naming the host: CPU model, core count, OS."""
    return f"{cpu_model()} x{threads()} ({platform.system()} {platform.release()})"


def record() -> dict:
    """Everything a results row needs to say where it came from."""
    from lfbench import __version__
    import numpy as np

    env = {k: os.environ[k] for k in THREAD_VARIABLES if k in os.environ}
    return {
        "lfbench_version": __version__,
        "commit": commit(),
        "machine": machine(),
        "threads": threads(),
        "thread_env": ";".join(f"{k}={v}" for k, v in env.items()),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "kernels": _kernels(),
        "allocator": _allocator(),
    }


def _allocator() -> str:
    """``keep freed`` when lfbench.core.memory.keep_freed_memory took (the command line's default), else ``system``."""
    from lfbench.core.memory import freed_memory_kept

    return "keep freed" if freed_memory_kept() else "system"


def _kernels() -> str:
    """Which per-pixel loops ran: ``numba <version>`` (lfbench.ops.jit) or ``numpy`` (LFBENCH_JIT=0, or no numba)."""
    from lfbench.ops import jit

    return f"numba {jit.numba.__version__}" if jit.enabled() else "numpy"
