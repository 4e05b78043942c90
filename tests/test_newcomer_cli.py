"""A researcher's first commands: `lfbench suites`, "did you mean" for a suite, the plugin hint of an unknown
method, `lfbench methods --short`, and the suite format's README example."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from lfbench.cli import main
from lfbench.evaluate.suite import builtin_suites, parse_suite, suite_description

ROOT = Path(__file__).resolve().parent.parent
SUITES = ROOT / "lfbench" / "evaluate" / "suites"


def test_suites_lists_every_builtin_suite_with_its_description(capsys):
    assert main(["suites"]) == 0
    out = capsys.readouterr().out
    lines = {ln.split()[0]: ln for ln in out.splitlines() if ln.strip() and not ln.startswith("`")}
    assert {"paper", "ci"} <= set(lines)
    assert set(builtin_suites()) <= set(lines)
    assert "Paper Tables 1-3 protocol" in lines["paper"]
    assert "Small regression suite" in lines["ci"]
    assert "lfbench/evaluate/suites/README.md" in out


def test_suite_description_falls_back_to_the_leading_comment(tmp_path):
    p = tmp_path / "mine.toml"
    p.write_text('# My suite: two scenes. More words here.\n# And more.\nname = "mine"\n')
    assert suite_description(p) == "My suite: two scenes."
    p.write_text('# ignored\ndescription = "  one   line "\n')
    assert suite_description(p) == "one line"


def test_run_unknown_suite_suggests_the_close_one(capsys):
    assert main(["run", "pape"]) == 2
    err = capsys.readouterr().err
    assert "did you mean 'paper'?" in err
    assert err.count("\n") == 1


def test_unknown_method_names_the_plugin_path_variable(tmp_path, capsys):
    assert main(["run", "ci", "--methods", "sass", "--out", str(tmp_path / "o"), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "did you mean 'sas'?" in err and "LFBENCH_METHODS_PATH" in err
    assert err.count("\n") == 1
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("flag", ["--brief", "--short"])
def test_methods_short_is_one_line_per_method(capsys, flag):
    from lfbench.refocusing.registry import METHODS

    assert main(["methods", flag]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    names = METHODS.names()
    assert [ln.split()[0] for ln in lines[:len(names)]] == names
    assert all("--param" not in ln and "needs:" not in ln for ln in lines)
    assert main(["methods"]) == 0
    assert len(capsys.readouterr().out.splitlines()) > len(lines)


def _valid_keys(doc: dict) -> set[str]:
    """The keys the parser accepts where `doc` has an unknown one (its error lists them)."""
    try:
        parse_suite(doc)
    except ValueError as e:
        return set(str(e).split("expected some of ", 1)[1].split(", "))
    raise AssertionError("an unknown key was accepted")


def test_suites_readme_example_parses_and_lists_every_key():
    import tomllib

    text = (SUITES / "README.md").read_text()
    example = re.search(r"```toml\n(.*?)```", text, re.S).group(1)
    suite = parse_suite(tomllib.loads(example), path=SUITES / "my_suite.toml")
    assert suite.name == "my_suite" and suite.groups[0].alpha_s == (2, 4)
    documented = set(re.findall(r"^\| `\[*(?:params\.|)([a-z_]+)", text, re.M))
    top = _valid_keys({"no_such_key": 1})
    group = _valid_keys({"groups": [{"no_such_key": 1}]})
    assert {"name", "groups", "params"} <= top and {"preset", "scenes"} <= group
    assert top - documented == set() and group - documented == set()


def test_render_offers_cache_dir_and_keeps_cache(capsys, tmp_path):
    """One name for the cache option everywhere (``run --cache-dir``); render's old ``--cache`` still works."""
    with pytest.raises(SystemExit):
        main(["render", "--help"])
    assert "--cache-dir" in capsys.readouterr().out
    for flag in ("--cache-dir", "--cache"):
        assert main(["render", "planes", "--size", "8", flag, "/proc/lfbench-nope"]) == 2
        assert "--cache-dir '/proc/lfbench-nope'" in capsys.readouterr().err
