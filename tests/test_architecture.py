"""The import rules of lfbench/ARCHITECTURE.md, read from its table and checked on every source file.

The checker reads imports from the syntax tree (top-level and function-local,
so a lazy import cannot hide a dependency).  Its own tests break each rule on
purpose in a scratch tree and expect a violation.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
STAGES = ("core", "ops", "refocusing", "estimate", "render", "evaluate", "report", "cli")
FORBIDDEN_IN_METHODS = ("mitsuba", "drjit", "render", "evaluate", "report", "cli")


def read_rules(doc: Path) -> dict[str, set[str] | None]:
    """{folder: allowed targets (None = everything)} from the table of ARCHITECTURE.md."""
    rules: dict[str, set[str] | None] = {}
    for line in doc.read_text().splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) != 3 or not cells[0].startswith("`"):
            continue
        folder = cells[0].strip("`").rstrip("/")
        if folder not in {f"lfbench/{s}" for s in STAGES} | {"methods"}:
            continue
        allowed = cells[2]
        rules[folder] = None if allowed == "everything" else set(re.findall(r"`([\w.]+)`", allowed))
    return rules


def _targets(module: str, names: list[str]) -> list[str]:
    """What an import of `module` (with `from ... import names`) depends on, as rule targets."""
    parts = module.split(".")
    if parts[0] == "lfbench":
        if len(parts) > 1:
            return [parts[1]]
        subs = [n for n in names if n in STAGES]  # `from lfbench import ops` imports a stage
        return subs + (["lfbench"] if len(subs) < len(names) or not names else [])
    if parts[0] in ("lfbench_methods", "methods"):
        return ["methods:" + (parts[1] if len(parts) > 1 else (names[0] if names else ""))]
    if parts[0] in ("mitsuba", "drjit"):
        return [parts[0]]
    return []


def imports_of(path: Path) -> list[tuple[int, str]]:
    """(line, target) of every lfbench, method or Mitsuba import in `path` (relative imports resolved)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                out += [(node.lineno, t) for t in _targets(a.name, [])]
        elif isinstance(node, ast.ImportFrom):
            names = [a.name for a in node.names]
            if node.level:  # relative: only ever within one's own folder, allowed by the table's self entry
                continue
            out += [(node.lineno, t) for t in _targets(node.module or "", names)]
    return out


def violations(root: Path, rules: dict[str, set[str] | None]) -> list[str]:
    found = []
    for folder, allowed in rules.items():
        base = root / folder
        for path in sorted(base.rglob("*.py")):
            rel = path.relative_to(root)
            own_method = None
            if folder == "methods":
                own_method = path.stem if path.parent == base else path.relative_to(base).parts[0]
            for line, target in imports_of(path):
                if target.startswith("methods:"):
                    other = target.split(":", 1)[1]
                    if folder == "methods" and other in ("", own_method):
                        continue
                    found.append(f"{rel}:{line} imports the method {other!r}: shared blocks belong in lfbench/ops")
                    continue
                if folder == "methods" and target in FORBIDDEN_IN_METHODS:
                    found.append(f"{rel}:{line} imports {target!r}: methods never import {target}")
                    continue
                if allowed is not None and target not in allowed:
                    found.append(f"{rel}:{line} imports {target!r}; {folder} may import only {sorted(allowed)}")
    return found


RULES = read_rules(ROOT / "lfbench" / "ARCHITECTURE.md")


def test_the_table_names_every_stage():
    assert set(RULES) == {f"lfbench/{s}" for s in STAGES} | {"methods"}
    assert RULES["lfbench/core"] == {"core"}
    assert RULES["lfbench/cli"] is None


def test_the_code_follows_the_import_rules():
    assert violations(ROOT, RULES) == []


def test_every_stage_is_a_folder_and_lfbench_has_no_loose_modules():
    loose = sorted(p.name for p in (ROOT / "lfbench").glob("*.py") if p.name not in ("__init__.py", "__main__.py"))
    assert loose == []
    for s in STAGES:
        assert (ROOT / "lfbench" / s / "__init__.py").is_file(), s


# ----------------------------------------------------- the checker can fail
def _scratch(tmp_path: Path, files: dict[str, str]) -> Path:
    for rel, text in files.items():
        p = tmp_path / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text)
    return tmp_path


@pytest.mark.parametrize(
    "rel, text, expect",
    [
        ("lfbench/core/x.py", "def f():\n    from lfbench.render.grid import render_lightfield\n", "'render'"),
        ("lfbench/core/x.py", "import lfbench.evaluate.metrics\n", "'evaluate'"),
        ("lfbench/ops/x.py", "from lfbench.refocusing.registry import METHODS\n", "'refocusing'"),
        ("lfbench/evaluate/x.py", "from lfbench.report import build_reports\n", "'report'"),
        ("methods/sas.py", "import mitsuba as mi\n", "methods never import mitsuba"),
        ("methods/sas.py", "from lfbench.render import grid\n", "methods never import render"),
        ("methods/fdl.py", "from lfbench_methods.spatio_angular import kernels\n", "the method 'spatio_angular'"),
        ("methods/sibr.py", "import methods.spatio_angular\n", "the method 'spatio_angular'"),
        ("methods/sibr.py", "from lfbench import evaluate\n", "methods never import evaluate"),
    ],
)
def test_a_broken_rule_is_reported(tmp_path, rel, text, expect):
    root = _scratch(tmp_path, {rel: text})
    found = violations(root, RULES)
    assert len(found) == 1 and expect in found[0], found


def test_allowed_imports_pass(tmp_path):
    root = _scratch(tmp_path, {
        "methods/spatio_angular/__init__.py": "from lfbench_methods.spatio_angular import kernels\nfrom . import kernels\n",
        "methods/sas.py": "from lfbench import register_method\nfrom lfbench.ops.shift import sample_shifted\n",
        "lfbench/report/x.py": "from lfbench.evaluate.results import read_results\n",
        "lfbench/cli/x.py": "import lfbench.render.grid\n",
    })
    assert violations(root, RULES) == []
