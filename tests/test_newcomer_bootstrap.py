"""`.ci/bootstrap`'s libLLVM check: the search `lfbench doctor` uses, run on a fake library folder, and what a
non-root user is told.  Runs the script's set-up part (everything before the virtual environment) in bash with
`id` and `apt-get` replaced by fakes, so nothing is installed."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SCRIPT = ROOT / ".ci" / "bootstrap"

pytestmark = pytest.mark.skipif(shutil.which("bash") is None, reason="needs bash")


def _run_llvm_part(tmp_path: Path, uid: int, **env: str) -> tuple[str, bool]:
    """(stdout, whether apt-get was called) of the script's part before the virtual environment."""
    text = SCRIPT.read_text()
    head = text[:text.index("if [ ! -x .venv/bin/python ]")]
    assert 'cd "$(dirname "$0")/.."' in head
    head = head.replace('cd "$(dirname "$0")/.."', f"cd {ROOT}")
    fake = tmp_path / "bin"
    fake.mkdir(exist_ok=True)
    called = tmp_path / "apt-called"
    called.unlink(missing_ok=True)
    (fake / "id").write_text(f"#!/bin/sh\necho {uid}\n")
    (fake / "apt-get").write_text(f"#!/bin/sh\ntouch {called}\n")
    for f in fake.iterdir():
        f.chmod(0o755)
    part = tmp_path / "part.sh"
    part.write_text(head)
    base = {k: v for k, v in os.environ.items() if k not in ("DRJIT_LIBLLVM_PATH", "LFBENCH_LLVM_DIRS", "LFBENCH_VARIANT")}
    base.update(PATH=f"{fake}{os.pathsep}{base.get('PATH', '')}", PYTHON=sys.executable, **env)
    r = subprocess.run(["bash", str(part)], env=base, capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    return r.stdout, called.exists()


@pytest.mark.parametrize("name", ["libLLVM-19.so", "libLLVM.so.19.1"])  # Debian ships both names
def test_finds_a_libllvm_19_in_the_folder_it_is_pointed_to(tmp_path, name):
    libs = tmp_path / "lib"
    libs.mkdir()
    (libs / name).write_bytes(b"")
    out, apt = _run_llvm_part(tmp_path, 0, LFBENCH_LLVM_DIRS=str(libs))
    assert not apt and out == ""
    out, _ = _run_llvm_part(tmp_path, 1000, LFBENCH_LLVM_DIRS=str(libs))
    assert "scalar_rgb" not in out


def test_an_old_or_missing_libllvm_is_not_enough(tmp_path):
    libs = tmp_path / "lib"
    libs.mkdir()
    (libs / "libLLVM-15.so").write_bytes(b"")
    out, apt = _run_llvm_part(tmp_path, 0, LFBENCH_LLVM_DIRS=str(libs))
    assert apt and "installing" in out
    out, apt = _run_llvm_part(tmp_path, 1000, LFBENCH_LLVM_DIRS=str(libs))
    assert not apt and "scalar_rgb" in out


def test_a_user_s_own_libllvm_or_variant_is_not_called_slow(tmp_path):
    empty = tmp_path / "none"
    empty.mkdir()
    lib = tmp_path / "libLLVM-custom.so"
    lib.write_bytes(b"")
    out, apt = _run_llvm_part(tmp_path, 1000, LFBENCH_LLVM_DIRS=str(empty), DRJIT_LIBLLVM_PATH=str(lib))
    assert not apt and "scalar_rgb" not in out
    out, apt = _run_llvm_part(tmp_path, 1000, LFBENCH_LLVM_DIRS=str(empty), LFBENCH_VARIANT="llvm_ad_rgb")
    assert not apt and "slower" not in out
