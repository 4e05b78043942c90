"""Versions of code derived from the code itself: what a cached result was computed with.

A cached method result is reused only while the code that produced it is
unchanged.  Instead of a hand-kept list of files (which silently goes stale
when a helper moves), the version of a module is the hash of the source of
its *import closure*: the module, every module it imports (at the top or
inside functions, found by reading its syntax tree, not by running it), and
so on, restricted to lfbench itself, the built-in methods (``lfbench_methods``)
and the module's own top-level package.  A method's version is that of the
module its implementation is defined in; for a method package (a family such
as ``spatio_angular``) every module of the package is part of it.

Third-party libraries (NumPy, SciPy, Mitsuba) are not hashed; their versions
are recorded in every result row instead (``lfbench.evaluate.machine``).
"""

from __future__ import annotations

import ast
import functools
import hashlib
import importlib.machinery
import importlib.util
import sys
from pathlib import Path

FOLLOWED = ("lfbench", "lfbench_methods")


def module_spec(name: str):
    """The import spec of module `name`, found without running any module: ``importlib.util.find_spec``
    imports the parents of a dotted name, and a parent that is a plugin (``from pkg.plugin import X`` names
    ``pkg.plugin.X``) would register itself outside its registry.  None when there is no such module."""
    parent = name.rpartition(".")[0]
    try:
        if not parent:
            return importlib.util.find_spec(name)  # a top-level name: nothing is imported
        mod = sys.modules.get(parent)
        if mod is not None:
            path = getattr(mod, "__path__", None)
        else:
            spec = module_spec(parent)
            path = spec.submodule_search_locations if spec is not None else None
        return importlib.machinery.PathFinder.find_spec(name, list(path)) if path else None
    except (ImportError, ValueError, AttributeError):
        return None


def _spec_origin(name: str) -> tuple[Path | None, bool]:
    """(source file, is_package) of module `name` without importing it or its parents."""
    mod = sys.modules.get(name)
    if mod is not None and getattr(mod, "__file__", None):
        return Path(mod.__file__), hasattr(mod, "__path__")
    spec = module_spec(name)
    if spec is None or not spec.origin or not spec.origin.endswith(".py"):
        return None, False
    return Path(spec.origin), spec.submodule_search_locations is not None


def _imports(path: Path, name: str, is_pkg: bool) -> set[str]:
    """Names of the modules that the source at `path` (module `name`) may import."""
    tree = ast.parse(path.read_bytes(), filename=str(path))
    package = name if is_pkg else name.rpartition(".")[0]
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)] if node.level > 1 else base
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            out.add(mod)
            out.update(f"{mod}.{a.name}" for a in node.names)  # `from pkg import submodule`
    return out


def import_closure(module: str) -> dict[str, Path]:
    """{module name: source file} of `module` and everything it imports within lfbench (see module docstring)."""
    return import_closures([module])


def import_closures(modules) -> dict[str, Path]:
    """The union of the import closures of `modules`, each shared file read once (a report's many modules)."""
    modules = list(modules)
    roots = set(FOLLOWED) | {m.split(".")[0] for m in modules}
    seen: dict[str, Path] = {}
    todo = list(reversed(modules))
    while todo:
        name = todo.pop()
        if name in seen or name.split(".")[0] not in roots:
            continue
        path, is_pkg = _spec_origin(name)
        if path is None or not path.is_file():
            continue
        seen[name] = path
        # a parent package's __init__ runs on import of any submodule
        parent = name.rpartition(".")[0]
        if parent:
            todo.append(parent)
        todo.extend(_imports(path, name, is_pkg))
    return seen


@functools.lru_cache(maxsize=None)
def _closure_hash(module: str, whole_package: tuple[str, str] | None) -> str:
    """Hash of `module`'s import closure and, given ``(package name, package folder)``, of every ``.py``
    file below that folder.  Files are named by module name or ``package:relative/path``, never by an
    absolute path, so two checkouts of the same code (a fresh clone, a cluster worker) agree."""
    files = import_closure(module)
    if whole_package:
        pkg_name, pkg_dir = whole_package
        for p in sorted(Path(pkg_dir).rglob("*.py")):
            files.setdefault(f"{pkg_name}:{p.relative_to(pkg_dir).as_posix()}", p)
    h = hashlib.sha256()
    for name in sorted(files):
        h.update(name.encode() + b"\0" + files[name].read_bytes() + b"\0")
    return h.hexdigest()[:16]


def module_version(module: str) -> str:
    """Hash of the import closure of `module` (16 hex digits)."""
    return _closure_hash(module, None)


def object_version(obj) -> str:
    """Version of the code a function or class runs: its module's closure, plus its whole package
    when it lives in a package below the top level (a method family)."""
    name = getattr(obj, "__module__", None)
    if not name or name not in sys.modules:
        raise ValueError(f"cannot tell which module {obj!r} comes from")
    mod = sys.modules[name]
    whole = None
    pkg_name = getattr(mod, "__package__", "") or ""
    if "." in pkg_name:  # e.g. lfbench_methods.spatio_angular: hash the family's every module
        pkg = sys.modules.get(pkg_name)
        if pkg is not None and getattr(pkg, "__file__", None):
            whole = (pkg_name, str(Path(pkg.__file__).parent))
    return _closure_hash(name, whole)


def clear_cache() -> None:
    """Forget computed versions (a long-lived process whose sources changed)."""
    _closure_hash.cache_clear()
