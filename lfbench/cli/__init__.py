"""The ``lfbench`` command line.

Each sub-module of this package adds its sub-commands through
``register(subparsers)``; a command's function returns an exit code.  Bad
input raises :class:`UsageError` (or ValueError/FileNotFoundError from the
library), which becomes a one-line ``lfbench: error: ...`` and exit code 2,
never a traceback.  Set ``LFBENCH_DEBUG=1`` to see the traceback anyway.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

# Command modules, in the order their commands appear in --help.
COMMAND_MODULES = ("scenes", "render", "doctor", "methods", "refocus", "run", "report", "check", "bench")


class UsageError(Exception):
    """Bad command-line input: printed as one line, exit code 2."""


def build_parser() -> argparse.ArgumentParser:
    from lfbench import __version__

    parser = argparse.ArgumentParser(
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
    try:
        return int(args.func(args) or 0)
    except BrokenPipeError:  # e.g. `lfbench methods | head`
        sys.stderr.close()
        return 0
    except KeyboardInterrupt:
        print("lfbench: interrupted; everything finished so far is saved", file=sys.stderr)
        return 130
    except (UsageError, ValueError, TypeError, KeyError, OSError) as e:
        if os.environ.get("LFBENCH_DEBUG"):
            raise
        msg = e.args[0] if isinstance(e, KeyError) and e.args else str(e)
        print(f"lfbench {args.command}: error: {msg}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
