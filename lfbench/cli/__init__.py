"""The ``lfbench`` command line.

Each sub-module of this package adds its sub-commands through
``register(subparsers)``; a command's function returns an exit code.

Exit codes and messages, one line each, never a traceback (``LFBENCH_DEBUG=1``
shows it anyway):

* 2 - bad input or environment: :class:`UsageError`, the library's
  ``ValueError`` (bad argument, unknown method or parameter), ``OSError``
  (missing file, no permission, full disk), ``MemoryError``, argparse errors
  (a NUL byte in any argument is one, naming the argument);
* 1 - a method failed on valid input (:class:`lfbench.refocusing.request.MethodError`),
  a quality check failed, or a bug in lfbench ("internal error, please report");
* 130 - interrupted (Ctrl-C); everything finished so far is kept.
"""

from __future__ import annotations

import argparse
import importlib
import os
import shlex
import sys

# Command modules, in the order their commands appear in --help.
COMMAND_MODULES = ("scenes", "render", "doctor", "methods", "estimators", "metrics", "suites", "refocus", "export", "run", "report", "check", "stats", "ablation", "bench", "tune", "reports")


class UsageError(Exception):
    """Bad command-line input: printed as one line, exit code 2."""


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors: the usage block is what ``--help`` is for."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see `{self.prog} --help`)\n")

    def add_argument(self, *args, **kwargs):
        action = super().add_argument(*args, **kwargs)
        self.__dict__.setdefault("checked_actions", []).append(action)
        return action

    def parse_known_args(self, args=None, namespace=None):
        """Parse, then refuse a NUL byte in any argument's text (no path or value holds one), naming the argument."""
        namespace, extras = super().parse_known_args(args, namespace)
        for action in self.__dict__.get("checked_actions", ()):
            value = getattr(namespace, action.dest, None)
            texts = value if isinstance(value, (list, tuple)) else [value]
            if any(isinstance(v, str) and "\x00" in v for v in texts):
                name = max(action.option_strings, key=len) if action.option_strings else (
                    action.metavar if isinstance(action.metavar, str) else action.dest.upper())
                self.error(f"{name}: contains a NUL byte ({value!r}); no file name or value can hold one")
        return namespace, extras


def build_parser() -> argparse.ArgumentParser:
    from lfbench import __version__

    parser = _Parser(
        prog="lfbench", description="Benchmark harness for sparse light-field refocusing."
    )
    parser.add_argument("--version", action="version", version=f"lfbench {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name in COMMAND_MODULES:
        try:
            mod = importlib.import_module(f"lfbench.cli.{name}")
        except ModuleNotFoundError as e:
            if e.name == f"lfbench.cli.{name}":
                continue
            raise
        mod.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    args.command_line = shlex.join(["lfbench", *(sys.argv[1:] if argv is None else argv)])  # for provenance.json
    debug = bool(os.environ.get("LFBENCH_DEBUG"))
    from lfbench.core.memory import keep_freed_memory

    keep_freed_memory()  # reuse freed blocks: no page faults per temporary array (lfbench.core.memory)
    where = f"lfbench {args.command}"
    import warnings

    previous = warnings.formatwarning
    if not debug:  # a warning is one line too, not Python's file:line plus source
        warnings.formatwarning = lambda msg, cat, *a, **k: f"{where}: warning: {msg} ({cat.__name__})\n"
    try:
        return _dispatch(args, where, debug)
    finally:
        warnings.formatwarning = previous


def _dispatch(args, where: str, debug: bool) -> int:
    """Run the command; turn every failure into one line and an exit code (module docstring)."""
    from lfbench.refocusing.request import MethodError

    try:
        return int(args.func(args) or 0)
    except BrokenPipeError:  # e.g. `lfbench methods | head`
        sys.stderr.close()
        return 0
    except KeyboardInterrupt:
        print("lfbench: interrupted; everything finished so far is saved", file=sys.stderr)
        return 130
    except (UsageError, ValueError, OSError) as e:
        if debug:
            raise
        print(f"{where}: error: {_one_line(e)}{_plugin_hint(e)}", file=sys.stderr)
        return 2
    except MemoryError as e:
        if debug:
            raise
        print(f"{where}: error: out of memory{': ' + _one_line(e) if str(e) else ''} "
              "(try a smaller light field or fewer views)", file=sys.stderr)
        return 2
    except MethodError as e:
        if debug:
            raise
        print(f"{where}: error: {_one_line(e)}", file=sys.stderr)
        return 1
    except BaseException as e:  # a bug: say so, never a bare traceback
        if debug:
            raise
        print(f"{where}: internal error: {type(e).__name__}: {_one_line(e)} "
              "(please report it; LFBENCH_DEBUG=1 shows the traceback)", file=sys.stderr)
        return 1


def _plugin_hint(e: BaseException) -> str:
    """After an unknown method's error (which names the known ones): how to add a method of one's own."""
    from lfbench.refocusing.registry import ENTRY_POINT_GROUP, PATH_VARIABLE, UnknownMethodError

    if not isinstance(e, UnknownMethodError) or PATH_VARIABLE in str(e):
        return ""
    return (f" (a method of your own: a .py file in a folder listed in {PATH_VARIABLE}, or an entry point "
            f"in {ENTRY_POINT_GROUP}; see methods/README.md)")


def _one_line(e: BaseException) -> str:
    msg = str(e.args[0]) if isinstance(e, KeyError) and e.args else str(e)
    lines = [ln.strip() for ln in msg.splitlines() if ln.strip()]
    return " / ".join(lines) if lines else type(e).__name__


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
