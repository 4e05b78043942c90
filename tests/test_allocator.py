"""lfbench.core.memory.keep_freed_memory: freed view-sized blocks are reused, not faulted in again.

Each case runs in a fresh interpreter: the setting is process-wide and
cannot be undone.  The measure is the resident memory (``/proc/self/statm``)
after a written 64 MiB array is freed: glibc's default unmaps it (resident
memory falls back; the next array of that size is faulted in afresh), the
kept heap holds it for the next allocation.
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys

import pytest

pytestmark = pytest.mark.skipif(platform.system() != "Linux" or not platform.libc_ver()[0] == "glibc",
                                reason="glibc's mallopt")

_PROBE = r"""
import json, sys
import numpy as np
from lfbench.core.memory import keep_freed_memory
from lfbench.evaluate.machine import record
took = keep_freed_memory() if sys.argv[1] == "call" else None
import os
def resident():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
r0 = resident(); a = np.ones(16 << 20, np.float32); r1 = resident(); del a; r2 = resident()
print(json.dumps({"took": took, "grew": r1 - r0, "kept": r2 - r0, "allocator": record()["allocator"]}))
"""


def _probe(mode: str, **env) -> dict:
    full = {**os.environ, **env}
    out = subprocess.run([sys.executable, "-c", _PROBE, mode], capture_output=True, text=True, env=full, timeout=120, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_freed_memory_stays_resident_for_reuse():
    kept = _probe("call")
    default = _probe("skip")
    assert kept["took"] is True and kept["allocator"] == "keep freed"
    assert default["allocator"] == "system"
    size = 64 << 20
    assert kept["grew"] > size * 0.9 and default["grew"] > size * 0.9  # the array was resident
    assert default["kept"] < size * 0.1, default  # the default allocator hands it back
    assert kept["kept"] > size * 0.9, kept  # kept for the next allocation


def test_switched_off_by_the_environment():
    off = _probe("call", LFBENCH_KEEP_MEMORY="0")
    assert off["took"] is False and off["allocator"] == "system"
    assert off["kept"] < (64 << 20) * 0.1


def test_the_command_line_keeps_freed_memory():
    code = ("import sys; from lfbench.cli import main; from lfbench.core.memory import freed_memory_kept; "
            "main(['methods']); print('KEPT', freed_memory_kept(), file=sys.stderr)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert "KEPT True" in out.stderr, out.stderr[-2000:]
