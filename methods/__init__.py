"""lfbench's built-in refocusing methods (installed as the package ``lfbench_methods``).

One import identity: this folder is imported as ``lfbench_methods`` only.
From a checkout it is also reachable as ``methods`` (the repository root is
on ``sys.path`` under pytest); importing it under that name hands out the
``lfbench_methods`` modules instead of executing the plugin files a second
time, so that no route can register a method twice.
"""

import importlib
import importlib.abc
import importlib.util
import sys

CANONICAL = "lfbench_methods"


class _Alias(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Imports ``<alias>.x`` as ``lfbench_methods.x`` (the same module object)."""

    def __init__(self, alias: str):
        self.alias = alias

    def find_spec(self, fullname, path=None, target=None):
        if fullname.startswith(self.alias + "."):
            return importlib.util.spec_from_loader(fullname, self)
        return None

    def create_module(self, spec):
        return importlib.import_module(CANONICAL + spec.name[len(self.alias):])

    def exec_module(self, module):
        sys.modules[module.__spec__.name] = module


if __name__ != CANONICAL:
    if CANONICAL not in sys.modules:
        try:
            importlib.import_module(CANONICAL)
        except ImportError:  # not installed: this very folder becomes the canonical package
            sys.modules[CANONICAL] = sys.modules[__name__]
    if not any(isinstance(f, _Alias) and f.alias == __name__ for f in sys.meta_path):
        sys.meta_path.insert(0, _Alias(__name__))
    sys.modules[__name__] = sys.modules[CANONICAL]
