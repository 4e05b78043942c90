"""A registry of named plugins, written once: discovery, contained failures, "did you mean", parameters.

:class:`PluginRegistry` is the one implementation behind the method registry
(:mod:`lfbench.refocusing.registry`), the estimator registry
(:mod:`lfbench.estimate.registry`) and the metric registry
(:mod:`lfbench.evaluate.metric_registry`); it imports only the standard
library and :mod:`lfbench.core.validate`.  Their ``register`` decorators
check a registration with :meth:`PluginRegistry.check_registration`: a
name is a non-empty string of ASCII letters, digits, ``_``, ``-`` and
``.`` that starts with a letter, a digit or ``_`` (:data:`NAME_PATTERN`:
no ``/``, no spaces, nothing that reads as a path or an option), and
parameters are a dataclass.

Where plugins come from, loaded once on first use (``force`` rescans):

1. the modules of a built-in package (``builtin_package``);
2. third-party packages through an entry-point group (``entry_point_group``);
3. ``*.py`` files in the folders of a path variable (``path_variable``,
   ``os.pathsep``-separated).

A plugin that fails - anything but Ctrl-C, ``sys.exit`` included - becomes a
``RuntimeWarning`` naming it, and whatever it registered before failing is
taken back, so a half-imported plugin never leaves half its names behind.
"""

from __future__ import annotations

import dataclasses
import importlib
import importlib.util
import inspect
import os
import pkgutil
import re
import sys
import warnings
from importlib import metadata
from pathlib import Path
from typing import Any, Callable

from lfbench.core.validate import did_you_mean, is_integer_number, is_real_number


#: What a plugin may be named (see module docstring); ``fullmatch`` it.
NAME_PATTERN = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.-]*")


@dataclasses.dataclass(frozen=True)
class PluginKind:
    """What a registry holds and where it finds its plugins: the built-in package, the entry-point
    group, the variable of plugin folders, the error of an unknown name, and the words of its messages."""

    kind: str
    builtin_package: str
    entry_point_group: str
    path_variable: str
    unknown_error: type
    name_word: str = "name"


class PluginNameError(TypeError, ValueError):
    """A plugin cannot be registered under that name (a ValueError: bad input, not a bug)."""


class UnknownNameError(KeyError, ValueError):
    """No plugin of that name is registered (a ValueError: bad input, not a bug)."""

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else ""


class ParameterError(TypeError, ValueError):
    """A plugin was given a parameter it does not have (a ValueError: bad input, not a bug)."""


def make_params(kind: str, name: str, params: type, kwargs: dict):
    """``params(**kwargs)``; unknown keys raise :class:`ParameterError` naming them and the valid ones."""
    fields = {f.name for f in dataclasses.fields(params)}
    unknown = sorted(set(kwargs) - fields)
    if unknown:
        hints = ", ".join(f"{u!r}{did_you_mean(u, fields)}" for u in unknown)
        raise ParameterError(
            f"{kind} {name!r} has no parameter {hints}; its parameters are: {', '.join(sorted(fields)) or 'none'}"
        )
    p = params(**kwargs)
    check_number_fields(kind, name, p)
    return p


#: What a field declared ``int`` or ``float`` must hold (:func:`check_number_fields`): the test and its words.
_NUMBER_FIELDS = {"int": (is_integer_number, "an integer"), "float": (is_real_number, "a real number")}


def check_number_fields(kind: str, name: str, p) -> None:
    """Refuse, with a :class:`ParameterError` naming the plugin, the field and the value, a field of the
    dataclass instance `p` declared ``int`` or ``float`` that holds no such number: a bool, a str, a complex,
    None, or a float in an ``int`` field (:func:`lfbench.core.validate.is_real_number`).

    Every plugin's parameters pass here (:func:`make_params`), so a plugin whose ``__post_init__`` checks a
    field only in some cases (a polygon's ``blades``) still never holds ``blades=True``.  A field declared
    otherwise (``int | None``, ``tuple``) is the plugin's own to check.
    """
    for f in dataclasses.fields(p):
        declared = f.type if isinstance(f.type, str) else getattr(f.type, "__name__", "")
        if declared not in _NUMBER_FIELDS:
            continue
        test, words = _NUMBER_FIELDS[declared]
        v = getattr(p, f.name)
        if not test(v):
            raise ParameterError(f"{kind} {name!r}: parameter {f.name} must be {words}, got {v!r} ({type(v).__name__})")


def parameter_table(params: type) -> list[tuple[str, str, Any]]:
    """(name, type, default) of every field of the dataclass ``params``; None where there is no default."""
    rows = []
    for f in dataclasses.fields(params):
        if f.default is not dataclasses.MISSING:
            default = f.default
        elif f.default_factory is not dataclasses.MISSING:  # type: ignore[misc]
            default = f.default_factory()  # type: ignore[misc]
        else:
            default = None
        t = f.type if isinstance(f.type, str) else getattr(f.type, "__name__", str(f.type))
        rows.append((f.name, t, default))
    return rows


def plugin_summary(summary: str | None, impl: Any) -> str:
    """`summary`, else the first line of `impl`'s docstring ("" without one)."""
    return summary or (inspect.getdoc(impl) or "").split("\n")[0]


@dataclasses.dataclass(frozen=True)
class NoParams:
    """For plugins without parameters."""


class HasParams:
    """What every plugin spec does with its ``params`` dataclass (``kind`` names the plugin kind in errors)."""

    kind = "plugin"

    def make_params(self, **kwargs):
        """The parameter dataclass; unknown names raise :class:`ParameterError` with the valid ones."""
        return make_params(self.kind, self.name, self.params, kwargs)

    def parameter_table(self) -> list[tuple[str, str, Any]]:
        """(name, type, default) of every parameter."""
        return parameter_table(self.params)


class PluginRegistry:
    """Named specs found in a built-in package, an entry-point group and a path variable.

    A subclass names its :class:`PluginKind` (``plugins = PluginKind(...)``) and adds a ``register``
    decorator that checks its arguments with :meth:`check_registration` and returns :meth:`decorator`.
    """

    plugins = PluginKind("plugin", "", "", "", UnknownNameError)  # a subclass names its own

    def __init__(self):
        self._specs: dict[str, Any] = {}
        self._loaded = False
        self._loading_source = "builtin"
        self.errors: dict[str, str] = {}  # plugin source -> error, for the listing command
        self._imported: set[str] = set()  # sources already imported (a rescan skips them)

    def check_registration(self, name: Any, params: Any = None) -> None:
        """Refuse a name that :data:`NAME_PATTERN` does not match (:class:`PluginNameError`) and, when given,
        `params` that are not a dataclass (TypeError); one message each, for every registry."""
        if not isinstance(name, str) or not NAME_PATTERN.fullmatch(name):
            raise PluginNameError(
                f"{self.plugins.kind} {self.plugins.name_word} {name!r} is not valid: it must be a non-empty string of letters, "
                "digits, '_', '-' and '.', starting with a letter, a digit or '_'"
            )
        if params is not None and not (dataclasses.is_dataclass(params) and isinstance(params, type)):
            raise TypeError(f"params of {self.plugins.kind} {name!r} must be a dataclass, got {params!r}")

    def decorator(self, name: str, check: Callable[[Any], None], make_spec: Callable[..., Any]) -> Callable:
        """The decorator of a front-end's ``register``: it checks the object (``check(obj)`` raises
        TypeError), registers ``make_spec(obj, source)`` under ``name`` and returns the object unchanged."""

        def deco(obj):
            check(obj)
            self._add(name, lambda source: make_spec(obj, source))
            return obj

        return deco

    def _add(self, name: str, make_spec: Callable[[str], Any]) -> None:
        """Register ``make_spec(source)`` under ``name``; a name registered twice is a ValueError."""
        if name in self._specs:
            raise ValueError(
                f"{self.plugins.kind} {name!r} is registered twice: by {self._specs[name].source} and by {self._loading_source}"
            )
        self._specs[name] = make_spec(self._loading_source)

    # ----------------------------------------------------------- discovery
    def load_plugins(self, *, force: bool = False) -> None:
        """Import built-in, entry-point and path plugins (once; ``force`` rescans for new ones)."""
        if self._loaded and not force:
            return
        self._loaded = True
        self._import_builtin()
        for ep in metadata.entry_points(group=self.plugins.entry_point_group):
            self._guarded(f"entry point {ep.name} ({ep.value})", ep.load)
        for folder in filter(None, os.environ.get(self.plugins.path_variable, "").split(os.pathsep)):
            self._import_folder(Path(folder))

    def _guarded(self, source: str, load: Callable[[], Any]) -> None:
        """Run one plugin's import; a failure becomes a warning naming it and its registrations are taken back."""
        if source in self._imported:
            return
        self._imported.add(source)
        previous, self._loading_source = self._loading_source, source
        before = set(self._specs)
        try:
            load()
        except KeyboardInterrupt:
            raise
        except BaseException as e:  # a broken plugin must not break the harness
            for name in set(self._specs) - before:
                del self._specs[name]
            self.errors[source] = f"{type(e).__name__}: {e}"
            warnings.warn(f"lfbench: {self.plugins.kind} plugin {source} failed to load: {type(e).__name__}: {e}", RuntimeWarning)
        finally:
            self._loading_source = previous

    def _import_builtin(self) -> None:
        pkg = importlib.import_module(self.plugins.builtin_package)
        for mod in sorted(pkgutil.iter_modules(pkg.__path__), key=lambda m: m.name):
            if not mod.name.startswith("_"):
                full = f"{self.plugins.builtin_package}.{mod.name}"
                self._guarded(f"builtin:{mod.name}", lambda m=full: importlib.import_module(m))

    def _import_folder(self, folder: Path) -> None:
        if not folder.is_dir():
            warnings.warn(f"lfbench: {self.plugins.path_variable} names {folder}, which is not a folder", RuntimeWarning)
            return
        for path in sorted(folder.glob("*.py")):
            if not path.name.startswith("_"):
                self._guarded(str(path), lambda p=path: _import_file(p, self.plugins.kind))

    # --------------------------------------------------------------- access
    def get(self, name: str):
        """The spec registered as ``name``; else :attr:`unknown_error` with "did you mean" and the known names."""
        self.load_plugins()
        try:
            return self._specs[name]
        except (KeyError, TypeError):
            raise self.plugins.unknown_error(
                f"unknown {self.plugins.kind} {name!r}{did_you_mean(str(name), self._specs)}; "
                f"known: {', '.join(sorted(self._specs))}"
            ) from None

    def names(self) -> list[str]:
        self.load_plugins()
        return sorted(self._specs)

    def specs(self) -> list:
        return [self._specs[n] for n in self.names()]

    def unregister(self, name: str) -> None:
        """Remove an entry (tests use this to clean up)."""
        self._specs.pop(name, None)

    def __contains__(self, name: str) -> bool:
        self.load_plugins()
        return name in self._specs


def _import_file(path: Path, kind: str) -> None:
    """Import a plugin file under a module name unique to its resolved path."""
    mod_name = f"lfbench_{kind}_plugin_{path.stem}_{abs(hash(str(path.resolve()))):x}"
    spec = importlib.util.spec_from_file_location(mod_name, path)
    if spec is None or spec.loader is None:
        raise ImportError(f"cannot import {path}")
    module = importlib.util.module_from_spec(spec)
    sys.modules[mod_name] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        sys.modules.pop(mod_name, None)
        raise
