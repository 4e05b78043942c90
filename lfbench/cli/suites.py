"""``lfbench suites``: the built-in benchmark suites, one line each, and how to run one or your own."""

from __future__ import annotations


def register(sub) -> None:
    from lfbench.cli._listing import add_listing

    add_listing(sub, "suites", "list the built-in benchmark suites",
                "List the suites shipped in lfbench/evaluate/suites/: name and one-line description "
                "(its `description`, else its leading comment). `lfbench run NAME` runs one; "
                "`lfbench run path/to/suite.toml` runs your own (format: lfbench/evaluate/suites/README.md).",
                cmd_suites)


def cmd_suites(args) -> int:
    from lfbench.evaluate.suite import builtin_suites, suite_description

    names = builtin_suites()
    width = max(len(n) for n in names)
    for name in names:
        print(f"{name:<{width}}  {suite_description(name)}")
    print("\n`lfbench run NAME` runs a suite; `lfbench run path/to/suite.toml` runs your own "
          "(every key and its default: lfbench/evaluate/suites/README.md).")
    return 0
