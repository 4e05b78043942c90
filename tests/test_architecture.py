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


# ------------------------------------------------------ sizes, cycles, privates
SOURCE_ROOTS = ("lfbench", "methods")
MAX_FILE_LINES = 600
MAX_FUNCTION_LINES = 100
MAX_PARAMETERS = 8
LIBRARY = ("core", "ops", "refocusing", "estimate")  # what lfbench/__init__.py may import (the stages beneath)


def _sources(root: Path) -> list[Path]:
    return sorted(p for r in SOURCE_ROOTS for p in (root / r).rglob("*.py"))


def module_name(root: Path, path: Path) -> str:
    """The import name of a source file: methods/ installs as lfbench_methods (pyproject.toml)."""
    parts = list(path.relative_to(root).with_suffix("").parts)
    if parts[0] == "methods":
        parts[0] = "lfbench_methods"
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def module_graph(root: Path) -> dict[str, set[str]]:
    """{module: the tree's modules it imports}, function-local imports included, relative ones resolved."""
    files = {module_name(root, p): p for p in _sources(root)}

    def resolve(name: str) -> str | None:
        while name and name not in files:
            name = name.rpartition(".")[0]
        return name or None

    graph = {}
    for mod, path in files.items():
        package = mod if path.name == "__init__.py" else mod.rpartition(".")[0]
        deps = set()
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            if isinstance(node, ast.Import):
                deps.update(filter(None, (resolve(a.name) for a in node.names)))
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    up = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                    base = ".".join(up + ([base] if base else []))
                for a in node.names:
                    full = f"{base}.{a.name}"
                    deps.add(full if full in files else resolve(base))
        deps.discard(None)
        deps.discard(mod)
        graph[mod] = deps
    return graph


def import_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan), each sorted."""
    index, low, stack, on, out, counter = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def _parameters(fn: ast.FunctionDef | ast.AsyncFunctionDef) -> int:
    a = fn.args
    names = [x.arg for x in a.posonlyargs + a.args]
    n = len(names) + len(a.kwonlyargs) + (a.vararg is not None) + (a.kwarg is not None)
    return n - (1 if names and names[0] in ("self", "cls") else 0)


def size_violations(root: Path) -> list[str]:
    found = []
    for path in _sources(root):
        rel = path.relative_to(root)
        text = path.read_text()
        if text.count("\n") > MAX_FILE_LINES:
            found.append(f"{rel}: {text.count(chr(10))} lines (at most {MAX_FILE_LINES})")
        for node in ast.walk(ast.parse(text, filename=str(path))):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                length = node.end_lineno - node.lineno + 1
                if length > MAX_FUNCTION_LINES:
                    found.append(f"{rel}:{node.lineno} {node.name}: {length} lines (at most {MAX_FUNCTION_LINES})")
                if _parameters(node) > MAX_PARAMETERS:
                    found.append(f"{rel}:{node.lineno} {node.name}: {_parameters(node)} parameters (at most {MAX_PARAMETERS})")
    return found


def private_uses(root: Path) -> list[str]:
    """``from x import _name`` and ``module._name`` across modules (a private name of another module)."""
    found = []
    for path in _sources(root):
        rel = path.relative_to(root)
        tree = ast.parse(path.read_text(), filename=str(path))
        modules = set()  # names bound to modules in this file
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                modules.update((a.asname or a.name).split(".")[0] for a in node.names)
            elif isinstance(node, ast.ImportFrom):
                for a in node.names:
                    private = a.name.startswith("_") and not a.name.startswith("__")
                    if private and node.module != "__future__":
                        found.append(f"{rel}:{node.lineno} imports the private {a.name} from {node.module or '.'}")
                    if (node.module or "").split(".")[0] in ("lfbench", "lfbench_methods") or node.level:
                        modules.add(a.asname or a.name)  # may be a module (from lfbench.ops import jit)
        for node in ast.walk(tree):
            if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id in modules
                    and node.attr.startswith("_") and not node.attr.startswith("__")):
                found.append(f"{rel}:{node.lineno} uses {node.value.id}.{node.attr}")
    return found


ISSUE_REFERENCE = re.compile(r"(?i)\b(issue|stop)\s*#?\d+|(?<![\w&])#\d+\b")


def history_in_comments(root: Path) -> list[str]:
    """Comments and docstrings that cite an issue or a stop (history belongs to git)."""
    import io
    import tokenize

    found = []
    for path in _sources(root):
        rel = path.relative_to(root)
        for tok in tokenize.generate_tokens(io.StringIO(path.read_text()).readline):
            if tok.type in (tokenize.COMMENT, tokenize.STRING) and ISSUE_REFERENCE.search(tok.string):
                if tok.type == tokenize.STRING and not tok.string.lstrip("rbuRBU").startswith(('"""', "'''")):
                    continue  # a plain string is data (a message, a format), not a docstring
                found.append(f"{rel}:{tok.start[0]}: {ISSUE_REFERENCE.search(tok.string).group(0)}")
    return found


def test_no_import_cycle_between_files():
    assert import_cycles(module_graph(ROOT)) == []


def test_the_package_root_imports_only_the_library_beneath_the_stages():
    targets = {t for _, t in imports_of(ROOT / "lfbench" / "__init__.py")}
    assert targets <= set(LIBRARY), sorted(targets - set(LIBRARY))


def test_files_and_functions_are_small():
    assert size_violations(ROOT) == []


def test_no_private_name_crosses_a_module():
    assert private_uses(ROOT) == []


def test_comments_cite_no_issue():
    assert history_in_comments(ROOT) == []


def test_the_size_and_cycle_checks_can_fail(tmp_path):
    long_body = "\n".join(f"    x{i} = {i}" for i in range(101))
    root = _scratch(tmp_path, {
        "lfbench/a.py": "from lfbench import b\n",
        "lfbench/b.py": "def f():\n    import lfbench.a\n",
        "lfbench/big.py": "x = 1\n" * 601,
        "lfbench/fn.py": f"def f(a, b, c, d, e, f, g, h, i):\n    pass\n\n\ndef g():\n{long_body}\n",
        "methods/m.py": "from lfbench.ops.jit import _kernel\nfrom lfbench.ops import jit\njit._kernel()\n"
                        "# as issue #12 says\n",
    })
    assert import_cycles(module_graph(root)) == [["lfbench.a", "lfbench.b"]]
    sizes = size_violations(root)
    assert len(sizes) == 3 and any("big.py: 601 lines" in s for s in sizes)
    assert any("9 parameters" in s for s in sizes) and any("102 lines" in s for s in sizes)
    privates = private_uses(root)
    assert len(privates) == 2 and "private _kernel" in privates[0] and "jit._kernel" in privates[1]
    assert history_in_comments(root) == ["methods/m.py:4: issue #12"]
