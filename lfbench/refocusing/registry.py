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

__all__ = ["FEATURES", "METHODS", "MethodSpec", "Needs", "NoParams", "ParameterError", "PluginNameError", "Registry",
           "UnknownMethodError", "register_method"]


class UnknownMethodError(UnknownNameError):
    """No method of that name is registered (a KeyError and a ValueError: bad input, not a bug)."""


#: What a method may declare it can do beyond the paper's protocol (``register_method(..., features=...)``);
#: a request that asks for one of these is refused, naming the method, unless the method declares it.
FEATURES = {
    "tilt": "a tilted focal plane d_F(x, y) = d_0 + g_x x + g_y y (tilt-shift; Request.tilt, Request.focus_map)",
    "wide_aperture": "an aperture wider than the views reach (rho_A past the grid: the method fills it by blurring)",
}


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
    features: frozenset = frozenset()  # names of FEATURES the method declares it serves


class Registry(PluginRegistry):
    """Named refocusing methods."""

    plugins = PluginKind("method", BUILTIN_PACKAGE, ENTRY_POINT_GROUP, PATH_VARIABLE, UnknownMethodError)

    def register(self, name: str, *, params: type = NoParams, needs: Needs | str = Needs.NONE,
                 summary: str | None = None, label: str | None = None, features=()) -> Callable:
        """Decorator registering a function or a prepare/render class under `name`
        (a name as :data:`lfbench.core.plugins.NAME_PATTERN` says).

        `label` is an optional display name ("My method"), kept as :attr:`MethodSpec.label`; the
        `name` stays the method's id in results and on the command line.  `features` names what the
        method serves beyond a flat focal plane within the grid (:data:`FEATURES`).
        """
        self.check_registration(name, params)
        needs = Needs(needs)
        features = check_features(name, features)
        if label is not None and (not isinstance(label, str) or not label.strip()):
            raise ValueError(f"label of method {name!r} must be a non-empty string (or None for the name), "
                             f"got {label!r}")

        def check(impl):
            if inspect.isclass(impl) and not (hasattr(impl, "prepare") and hasattr(impl, "render")):
                raise TypeError(f"class method {name!r} must define prepare() and render()")
            if not inspect.isclass(impl) and not callable(impl):
                raise TypeError(f"method {name!r} must be a function or a class, got {impl!r}")

        return self.decorator(name, check, lambda impl, source: MethodSpec(
            name, impl, params, needs, plugin_summary(summary, impl), source, inspect.isclass(impl), label,
            features))

    def with_feature(self, feature: str) -> list[str]:
        """The registered methods that declare `feature` (:data:`FEATURES`), for a refusal's hint."""
        return [n for n in self.names() if feature in self.get(n).features]

    def _import_builtin(self) -> None:
        """The checkout's ``methods/`` under its one name, ``lfbench_methods``, also when not installed."""
        if _builtin_package() is not None:
            super()._import_builtin()


def check_features(name: str, features) -> frozenset:
    """`features` as a frozenset of :data:`FEATURES` names; a ValueError naming the method otherwise."""
    if isinstance(features, str) or not hasattr(features, "__iter__"):
        raise ValueError(f"features of method {name!r} must be a list of names among {', '.join(FEATURES)}, "
                         f"got {features!r}")
    out = frozenset(features)
    unknown = sorted(str(f) for f in out if f not in FEATURES)
    if unknown:
        raise ValueError(f"features of method {name!r}: unknown {', '.join(unknown)} (known: {', '.join(FEATURES)})")
    return out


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
