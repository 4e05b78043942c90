"""The method registry: refocusing methods as named plugins.

Why one explicit registry (as pyiqa/timm do, minus timm's silent overwrite):
the runner, the CLI and third parties all look methods up by name, a
duplicate name is an error, and an unknown name says "did you mean".

Where plugins come from, loaded once on first use:

1. built-in modules in ``methods/`` (installed as the package ``lfbench_methods``);
2. third-party packages through the entry-point group ``lfbench.methods``
   (``[project.entry-points."lfbench.methods"] name = "module"``);
3. ``*.py`` files in the folders listed in ``LFBENCH_METHODS_PATH``
   (``os.pathsep``-separated).

A plugin that fails to import becomes a warning naming it, never a crash of
the whole run.

A method is either a function ``fn(lf, request, params) -> image`` or a class
with ``prepare(lf, request, params) -> state`` and ``render(state, request,
params) -> image``.  The two-phase form lets methods such as FDL build a
representation once and render many refocused images from it, and lets the
benchmark time the two phases apart.
"""

from __future__ import annotations

import dataclasses
import enum
import importlib
import importlib.util
import inspect
import os
import pkgutil
import sys
import warnings
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import Any, Callable

from lfbench.core.validate import did_you_mean

ENTRY_POINT_GROUP = "lfbench.methods"
PATH_VARIABLE = "LFBENCH_METHODS_PATH"
BUILTIN_PACKAGE = "lfbench_methods"


class UnknownMethodError(KeyError, ValueError):
    """No method of that name is registered (a ValueError: bad input, not a bug)."""

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else ""


class ParameterError(TypeError, ValueError):
    """A method was given a parameter it does not have (a ValueError: bad input, not a bug)."""


class Needs(str, enum.Enum):
    """Which disparity a method needs."""

    NONE = "none"  # works from the views alone (SAS)
    OPTIONAL = "optional"  # uses the refocus view's map when there is one, works without (FDL: its layers' range)
    CENTRE = "centre"  # the disparity map of the refocus view (spatio-angular, SIBR)
    ALL = "all"  # every view's disparity map


@dataclass(frozen=True)
class NoParams:
    """For methods without parameters."""


@dataclass(frozen=True)
class MethodSpec:
    """A registered method."""

    name: str
    impl: Any  # function or class (see module docstring)
    params: type  # a dataclass; its defaults are the method's defaults
    needs: Needs
    summary: str
    source: str  # where it was registered from: "builtin", an entry point or a file
    two_phase: bool

    def make_params(self, **kwargs):
        """Build the parameter dataclass, naming unknown parameters with the valid ones."""
        fields = {f.name for f in dataclasses.fields(self.params)}
        unknown = sorted(set(kwargs) - fields)
        if unknown:
            hints = []
            for u in unknown:
                hints.append(f"{u!r}{did_you_mean(u, fields)}")
            raise ParameterError(
                f"method {self.name!r} has no parameter {', '.join(hints)}; "
                f"its parameters are: {', '.join(sorted(fields)) or 'none'}"
            )
        return self.params(**kwargs)

    def parameter_table(self) -> list[tuple[str, str, Any]]:
        """(name, type, default) of every parameter."""
        rows = []
        for f in dataclasses.fields(self.params):
            if f.default is not dataclasses.MISSING:
                default = f.default
            elif f.default_factory is not dataclasses.MISSING:  # type: ignore[misc]
                default = f.default_factory()  # type: ignore[misc]
            else:
                default = None
            t = f.type if isinstance(f.type, str) else getattr(f.type, "__name__", str(f.type))
            rows.append((f.name, t, default))
        return rows


class Registry:
    """Named refocusing methods."""

    def __init__(self):
        self._methods: dict[str, MethodSpec] = {}
        self._loaded = False
        self._loading_source = "builtin"
        self.errors: dict[str, str] = {}  # plugin source -> error, for `lfbench methods`
        self._imported: set[str] = set()  # sources already imported (a rescan skips them)

    def register(
        self,
        name: str,
        *,
        params: type = NoParams,
        needs: Needs | str = Needs.NONE,
        summary: str | None = None,
    ) -> Callable:
        """Decorator registering a function or a prepare/render class under `name`."""
        needs = Needs(needs)
        if not dataclasses.is_dataclass(params):
            raise TypeError(f"params of method {name!r} must be a dataclass, got {params!r}")

        def deco(impl):
            if name in self._methods:
                raise ValueError(
                    f"method {name!r} is registered twice: by {self._methods[name].source} and by {self._loading_source}"
                )
            two_phase = inspect.isclass(impl)
            if two_phase and not (hasattr(impl, "prepare") and hasattr(impl, "render")):
                raise TypeError(f"class method {name!r} must define prepare() and render()")
            if not two_phase and not callable(impl):
                raise TypeError(f"method {name!r} must be a function or a class, got {impl!r}")
            doc = summary or (inspect.getdoc(impl) or "").split("\n")[0]
            self._methods[name] = MethodSpec(name, impl, params, needs, doc, self._loading_source, two_phase)
            return impl

        return deco

    # ----------------------------------------------------------- discovery
    def load_plugins(self, *, force: bool = False) -> None:
        """Import built-in, entry-point and path plugins (once; `force` rescans for new ones)."""
        if self._loaded and not force:
            return
        self._loaded = True
        self._import_builtin()
        self._import_entry_points()
        for folder in filter(None, os.environ.get(PATH_VARIABLE, "").split(os.pathsep)):
            self._import_folder(Path(folder))

    def _guarded(self, source: str, fn: Callable[[], Any]) -> None:
        """Import one plugin; any failure (even ``sys.exit``) becomes a warning naming it, and what it
        registered before failing is taken back.  Only Ctrl-C goes through."""
        if source in self._imported:
            return
        self._imported.add(source)
        previous, self._loading_source = self._loading_source, source
        before = set(self._methods)
        try:
            fn()
        except KeyboardInterrupt:
            raise
        except BaseException as e:  # a broken plugin must not break the harness
            for name in set(self._methods) - before:
                del self._methods[name]
            self.errors[source] = f"{type(e).__name__}: {e}"
            warnings.warn(f"lfbench: method plugin {source} failed to load: {type(e).__name__}: {e}", RuntimeWarning)
        finally:
            self._loading_source = previous

    def _import_builtin(self) -> None:
        pkg = _builtin_package()
        if pkg is None:
            return
        for mod in sorted(pkgutil.iter_modules(pkg.__path__), key=lambda m: m.name):
            if not mod.name.startswith("_"):
                self._guarded(f"builtin:{mod.name}", lambda m=mod.name: importlib.import_module(f"{BUILTIN_PACKAGE}.{m}"))

    def _import_entry_points(self) -> None:
        for ep in metadata.entry_points(group=ENTRY_POINT_GROUP):
            self._guarded(f"entry point {ep.name} ({ep.value})", ep.load)

    def _import_folder(self, folder: Path) -> None:
        if not folder.is_dir():
            warnings.warn(f"lfbench: {PATH_VARIABLE} names {folder}, which is not a folder", RuntimeWarning)
            return
        for path in sorted(folder.glob("*.py")):
            if path.name.startswith("_"):
                continue
            self._guarded(str(path), lambda p=path: _import_file(p))

    # --------------------------------------------------------------- access
    def get(self, name: str) -> MethodSpec:
        self.load_plugins()
        try:
            return self._methods[name]
        except KeyError:
            raise UnknownMethodError(
                f"unknown method {name!r}{did_you_mean(name, self._methods)}; known: {', '.join(sorted(self._methods))}"
            ) from None

    def names(self) -> list[str]:
        self.load_plugins()
        return sorted(self._methods)

    def specs(self) -> list[MethodSpec]:
        return [self._methods[n] for n in self.names()]

    def unregister(self, name: str) -> None:
        """Remove a method (tests use this to clean up)."""
        self._methods.pop(name, None)

    def __contains__(self, name: str) -> bool:
        self.load_plugins()
        return name in self._methods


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


def _import_file(path: Path) -> None:
    mod_name = f"lfbench_plugin_{path.stem}_{abs(hash(str(path.resolve()))):x}"
    spec = importlib.util.spec_from_file_location(mod_name, path)
    if spec is None or spec.loader is None:
        raise ImportError(f"cannot import {path}")
    module = importlib.util.module_from_spec(spec)
    sys.modules[mod_name] = module
    spec.loader.exec_module(module)


METHODS = Registry()
register_method = METHODS.register
