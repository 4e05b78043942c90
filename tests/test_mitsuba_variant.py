"""LLVM discovery and the variant fallback (lfbench.render.mitsuba)."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from lfbench.render.mitsuba import find_llvm


def _touch(folder, *names):
    for n in names:
        (folder / n).write_bytes(b"")


def test_find_llvm_picks_newest_at_least_16(tmp_path):
    _touch(tmp_path, "libLLVM-14.so", "libLLVM-15.so.1", "libLLVM-17.so.1", "libLLVM-19.so", "libLLVM-19.so.1")
    assert find_llvm(dirs=[str(tmp_path)]) == str(tmp_path / "libLLVM-19.so")


def test_find_llvm_none_below_16(tmp_path):
    _touch(tmp_path, "libLLVM-14.so", "libLLVM-15.so")
    assert find_llvm(dirs=[str(tmp_path)]) is None


@pytest.mark.render  # imports Mitsuba (in a subprocess)
def test_fallback_to_scalar_rgb_warns_once(tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("DRJIT_LIBLLVM_PATH", "LFBENCH_VARIANT")}
    env["LFBENCH_LLVM_DIRS"] = str(tmp_path)  # an empty folder: no libLLVM anywhere
    code = (
        "import warnings; warnings.simplefilter('always')\n"
        "from lfbench.render.mitsuba import info\n"
        "with warnings.catch_warnings(record=True) as w:\n"
        "    i = info(); info()\n"
        "print(i.variant, sum('libllvm19' in str(x.message) for x in w))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["scalar_rgb", "1"]
