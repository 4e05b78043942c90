"""Code versions (lfbench.evaluate.codeversion): what a cached result is keyed by.

A version must change when the code a result depends on changes, and must not
change with where the code lives (a fresh clone, a cluster worker's checkout):
otherwise a shared cache never hits, or worse, hits stale results.
"""

import importlib
import shutil
import sys
import textwrap

import pytest

from lfbench.evaluate import codeversion


def _write_family(root, top="lfbv_top"):
    """A top-level package with a method family below it: fam/__init__, fam/impl (imports helper), fam/extra."""
    fam = root / top / "fam"
    fam.mkdir(parents=True)
    (root / top / "__init__.py").write_text("")
    (root / top / "helper.py").write_text("def h():\n    return 1\n")
    (fam / "__init__.py").write_text("")
    (fam / "impl.py").write_text(textwrap.dedent("""
        from lfbv_top.helper import h

        def method():
            return h()
    """))
    (fam / "extra.py").write_text("X = 1\n")  # not imported by impl: part of the family all the same
    return fam


@pytest.fixture
def family(tmp_path, monkeypatch):
    """Import the family from a folder, return (its impl module, a loader for another checkout)."""

    def load(root):
        for name in [n for n in sys.modules if n == "lfbv_top" or n.startswith("lfbv_top.")]:
            del sys.modules[name]
        monkeypatch.syspath_prepend(str(root))
        importlib.invalidate_caches()
        codeversion.clear_cache()
        return importlib.import_module("lfbv_top.fam.impl")

    yield load
    for name in [n for n in sys.modules if n == "lfbv_top" or n.startswith("lfbv_top.")]:
        del sys.modules[name]
    codeversion.clear_cache()


def test_version_does_not_depend_on_the_checkout_folder(tmp_path, family):
    a, b = tmp_path / "clone_a", tmp_path / "somewhere" / "clone_b"
    _write_family(a)
    shutil.copytree(a, b)
    va = codeversion.object_version(family(a).method)
    vb = codeversion.object_version(family(b).method)
    assert va == vb


@pytest.mark.parametrize("edit", ["lfbv_top/helper.py", "lfbv_top/fam/extra.py", "lfbv_top/fam/impl.py"])
def test_version_changes_with_any_file_it_depends_on(tmp_path, family, edit):
    root = tmp_path / "clone"
    _write_family(root)
    before = codeversion.object_version(family(root).method)
    path = root / edit
    path.write_text(path.read_text() + "\n# edited\n")
    after = codeversion.object_version(family(root).method)
    assert after != before


def test_unrelated_file_does_not_change_the_version(tmp_path, family):
    root = tmp_path / "clone"
    _write_family(root)
    (root / "lfbv_top" / "other.py").write_text("Y = 2\n")
    before = codeversion.object_version(family(root).method)
    (root / "lfbv_top" / "other.py").write_text("Y = 3\n")
    assert codeversion.object_version(family(root).method) == before

