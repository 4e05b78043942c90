"""A non-editable install carries every package of the tree: the wheel is built and compared.

pyproject.toml lists the packages (setuptools' discovery cannot rename ``methods`` to
``lfbench_methods``), so a new package folder left out of the list would install an lfbench without
it; this test builds the wheel as pip does and fails on any folder with an ``__init__.py`` that it lacks.
"""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
INSTALLED_AS = {"lfbench": "lfbench", "methods": "lfbench_methods", "scenes": "lfbench_scenes"}


def tree_packages() -> set[str]:
    """Every package of the source tree under its installed name."""
    out = set()
    for folder, name in INSTALLED_AS.items():
        for init in (ROOT / folder).rglob("__init__.py"):
            rel = init.parent.relative_to(ROOT / folder).parts
            if "__pycache__" not in rel:
                out.add(".".join((name, *rel)))
    return out


def wheel_packages(wheel: Path) -> set[str]:
    with zipfile.ZipFile(wheel) as z:
        return {n.rsplit("/", 1)[0].replace("/", ".") for n in z.namelist() if n.endswith("/__init__.py")}


def test_the_wheel_holds_every_package_of_the_tree(tmp_path):
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--quiet", "--disable-pip-version-check",
                    "-w", str(tmp_path), str(ROOT)], check=True, capture_output=True, timeout=600)
    (wheel,) = tmp_path.glob("lfbench-*.whl")
    missing = tree_packages() - wheel_packages(wheel)
    assert not missing, f"packages of the tree missing from the wheel (add them to pyproject.toml): {sorted(missing)}"
    with zipfile.ZipFile(wheel) as z:
        names = set(z.namelist())
    assert "lfbench/evaluate/suites/paper.toml" in names and "lfbench_scenes/fence.xml" in names
    assert "lfbench_scenes/families/layers.toml" in names  # the scene families, found by an installed lfbench


def test_the_comparison_can_fail(tmp_path):
    wheel = tmp_path / "w.whl"
    with zipfile.ZipFile(wheel, "w") as z:
        z.writestr("lfbench/__init__.py", "")
    assert "lfbench_methods.spatio_angular" in tree_packages() - wheel_packages(wheel)
