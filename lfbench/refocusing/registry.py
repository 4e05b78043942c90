"""The method registry: refocusing methods as named plugins.

Why one explicit registry (as pyiqa/timm do, minus timm's silent overwrite):
the runner, the CLI and third parties all look methods up by name, a
duplicate name is an error, a name with a space or a ``/`` is refused, and
an unknown name says "did you mean".

Where plugins come from, loaded once on first use:

1. built-in modules in ``methods/`` (installed as the package ``lfbench_methods``);
2. third-party packages through the entry-point group ``lfbench.methods``
   (``[project.entry-points."lfbench.methods"] name = "module"``);
3. ``*.py`` files in the folders listed in ``LFBENCH_METHODS_PATH``
   (``os.pathsep``-separated).

A plugin that fails to import becomes a warning naming it, never a crash of
the whole run, and what it registered is taken back
(:class:`lfbench.core.plugins.PluginRegistry`, shared with the estimator
and metric registries).

A method is either a function ``fn(lf, request, params) -> image`` or a class
with ``prepare(lf, request, params) -> state`` and ``render(state, request,
params) -> image``.  The two-phase form lets methods such as FDL build a
representation once and render many refocused images from it, and lets the
benchmark time the two phases apart.
"""

from __future__ import annotations

import enum
import importlib
import importlib.util
import inspect
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from lfbench.core.plugins import (HasParams, NoParams, ParameterError, PluginKind, PluginNameError, PluginRegistry,
                                  UnknownNameError, plugin_summary)

ENTRY_POINT_GROUP = "lfbench.methods"
PATH_VARIABLE = "LFBENCH_METHODS_PATH"
BUILTIN_PACKAGE = "lfbench_methods"

__all__ = ["METHODS", "MethodSpec", "Needs", "NoParams", "ParameterError", "PluginNameError", "Registry",
           "UnknownMethodError", "register_method"]


class UnknownMethodError(UnknownNameError):
    """No method of that name is registered (a KeyError and a ValueError: bad input, not a bug)."""


class Needs(str, enum.Enum):
    """Which disparity a method needs."""

    NONE = "none"  # works from the views alone (SAS)
    OPTIONAL = "optional"  # uses the refocus view's map when there is one, works without (FDL: its layers' range)
    CENTRE = "centre"  # the disparity map of the refocus view (spatio-angular, SIBR)
    ALL = "all"  # every view's disparity map


@dataclass(frozen=True)
class MethodSpec(HasParams):
    """A registered method."""

    kind = "method"  # class attribute (no annotation): not a field

    name: str
    impl: Any  # function or class (see module docstring)
    params: type  # a dataclass; its defaults are the method's defaults
    needs: Needs
    summary: str
    source: str  # where it was registered from: "builtin:<module>", an entry point or a file
    two_phase: bool
    label: str | None = None  # the display name a report may show instead of `name` (None: the name)


class Registry(PluginRegistry):
    """Named refocusing methods."""

    plugins = PluginKind("method", BUILTIN_PACKAGE, ENTRY_POINT_GROUP, PATH_VARIABLE, UnknownMethodError)

    def register(self, name: str, *, params: type = NoParams, needs: Needs | str = Needs.NONE,
                 summary: str | None = None, label: str | None = None) -> Callable:
        """Decorator registering a function or a prepare/render class under `name`
        (a name as :data:`lfbench.core.plugins.NAME_PATTERN` says).

        `label` is an optional display name ("My method"), kept as :attr:`MethodSpec.label`; the
        `name` stays the method's id in results and on the command line.
        """
        self.check_registration(name, params)
        needs = Needs(needs)
        if label is not None and (not isinstance(label, str) or not label.strip()):
            raise ValueError(f"label of method {name!r} must be a non-empty string (or None for the name), "
                             f"got {label!r}")

        def check(impl):
            if inspect.isclass(impl) and not (hasattr(impl, "prepare") and hasattr(impl, "render")):
                raise TypeError(f"class method {name!r} must define prepare() and render()")
            if not inspect.isclass(impl) and not callable(impl):
                raise TypeError(f"method {name!r} must be a function or a class, got {impl!r}")

        return self.decorator(name, check, lambda impl, source: MethodSpec(
            name, impl, params, needs, plugin_summary(summary, impl), source, inspect.isclass(impl), label))

    def _import_builtin(self) -> None:
        """The checkout's ``methods/`` under its one name, ``lfbench_methods``, also when not installed."""
        if _builtin_package() is not None:
            super()._import_builtin()


def _builtin_package():
    """The package ``lfbench_methods`` (the folder ``methods/``): installed, else the checkout's folder under that name.

    Whatever the route, the built-in plugins have one module name each
    (``lfbench_methods.<name>``; see ``methods/__init__.py``), so none can be
    imported, and registered, twice.
    """
    try:
        return importlib.import_module(BUILTIN_PACKAGE)
    except ImportError:
        folder = Path(__file__).resolve().parents[2] / "methods"
        if not (folder / "__init__.py").is_file():
            return None
        spec = importlib.util.spec_from_file_location(
            BUILTIN_PACKAGE, folder / "__init__.py", submodule_search_locations=[str(folder)]
        )
        module = importlib.util.module_from_spec(spec)
        sys.modules[BUILTIN_PACKAGE] = module
        spec.loader.exec_module(module)
        return module


METHODS = Registry()
register_method = METHODS.register
