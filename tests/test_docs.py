"""The README documents every environment variable the code reads."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_readme_lists_every_environment_variable():
    used = set()
    for p in list((ROOT / "lfbench").rglob("*.py")) + list((ROOT / "methods").rglob("*.py")):
        used |= set(re.findall(r"\b((?:LFBENCH|DRJIT)_[A-Z_]+)\b", p.read_text()))
    assert {"LFBENCH_CACHE", "LFBENCH_METHODS_PATH"} <= used  # the scan sees the code
    readme = (ROOT / "README.md").read_text()
    section = readme[readme.index("## Environment variables"):]
    missing = sorted(v for v in used if f"`{v}`" not in section)
    assert missing == []
