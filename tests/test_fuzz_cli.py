"""Fuzz every `lfbench` sub-command with generated command lines (hypothesis).

Each generated command line must end in a result (exit 0), a user error (exit 2, one line naming
what was wrong) or a documented exit 1 (a method failing on valid input, `check` regressions, failed
`run` cases, `reports` not all current) -- never a traceback, an "internal error", a hang past the
limit, or a file written outside the paths the command line names (its `--out`, its inputs' folders
where a command's default says so, the render cache).

The options of each command are read from the parser `lfbench.cli.main` builds, so a new option is
fuzzed without touching this file.  What keeps the examples cheap: no example renders (the conftest
guard stops Mitsuba; reaching it counts as a result), `bench` always gets a size or a method it
refuses, a built-in suite always gets `--workers 0`, `tune` with a constant's name always gets a
scene outside the dev suite, and the only suite that can run is a 3x3x16x16 one written here.

``LFBENCH_FUZZ_RANDOM=1`` draws new examples on every run (default: the same examples, derandomized);
``LFBENCH_FUZZ_TALLY=FILE`` appends one line per example (exit code, command line, last stderr line).
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from lfbench.cli import build_parser, main

from .fuzz_support import (HOSTILE_NUMBERS, HOSTILE_TEXT, FuzzTimeout, files_under, is_inside, time_limit,
                           tiny_lightfield, write_garbage)

REPO = Path(__file__).resolve().parents[1]
LIMIT_S = 20  # one example past this is a hang


def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return dict(action.choices)
    return {}


PARSER = build_parser()
COMMANDS = _subparsers(PARSER)

#: Examples per command: the whole file stays well under 60 s (commands that can do real work get fewer).
EXAMPLES = {"scenes": 30, "render": 30, "doctor": 10, "methods": 10, "estimators": 8, "metrics": 8, "suites": 8,
            "refocus": 40, "export": 25, "run": 20, "report": 6, "check": 25, "stats": 20, "ablation": 15,
            "bench": 20, "tune": 10, "reports": 15}

METHOD_NAMES = ("sas", "spatio_angular", "fdl", "sibr", "slfr", "synth_sas", "spatio_angular_ms", "fdl_tuned",
                "nope", "SAS", "sas+drjit", "spatio_angular.nope")
#: Real-looking values of (command, option dest); every option also draws from the hostile values.
REAL = {
    ("scenes", "name"): ("planes", "fence", "layers:3", "layers:0", "layers:-1", "layers:x", "nope:1", "layers:",
                         ":3", "layers:99999999999999999999", "thin:7"),
    ("scenes", "out"): ("built", "folder", "junk.bin", "new/deep/dir"),
    ("render", "scene"): ("planes", "layers:3", "wide", "junk.bin", "bad.xml", "nope", "layers:-2"),
    ("render", "ref"): ("0,1", "-0.5,2", "0,0", "nan,1", "1", "0,1,2", "1e9,1", "0,-1"),
    ("render", "preset"): ("hci", "stanford", "stanford_full", "HCI"),
    ("render", "focus"): ("middle", "0.5", "-1e-3", "1e9", "nan", "MIDDLE"),
    ("render", "camera_blur"): ("0", "0.7", "-1", "17", "nan", "inf"),
    ("render", "out"): ("rendered", "lf", "folder", "junk.bin", "garbage_lf"),
    ("render", "cache"): ("cache2", "junk.bin", "folder"),
    ("refocus", "lf_dir"): ("lf", "lfr0", "lf", "garbage_lf", "folder", "junk.bin", "missing"),
    ("refocus", "method"): METHOD_NAMES,
    ("refocus", "disparity"): ("gt", "none", "estimated", "estimated:flow", "estimated:plane_sweep",
                               "estimated:nope", "estimated:", "GT"),
    ("refocus", "param"): ("interpolation=nearest", "interpolation=cubic", "border=zero", "aperture_shape=hexagon",
                           "blades=-3", "rotation=nan", "n_layers=3", "n_layers=0", "lambdas=1,0.1", "pad=-1",
                           "iterations=2", "grid=2x2", "supersample=0", "bin_px=inf", "nope=1", "=1", "noequals",
                           "backend=drjit", "backend=gpu", "masks=centre", "denominator=one", "layers=3"),
    ("refocus", "estimator_param"): ("window=3", "nope=1", "=", "levels=-1"),
    ("refocus", "subsample"): ("1", "2", "3", "0", "-1", "4"),
    ("refocus", "out"): ("img.png", "img.exr", "img.npy", "img.txt", "img", "folder", "new/img.png", "junk.bin"),
    ("export", "lightfield"): ("lf", "lfr0", "garbage_lf", "folder", "junk.bin"),
    ("export", "out"): ("exported", "folder", "junk.bin", "new/deep"),
    ("run", "suite"): ("tiny.toml", "tiny.toml", "bad.toml", "junk.bin", "ci", "paper", "nope", "folder",
                       "missing.toml"),
    ("run", "methods"): ("sas", "spatio_angular", "nope", "sas.nope"),
    ("run", "add_methods"): ("sas", "fdl", "nope"),
    ("run", "out"): ("run_out", "folder", "junk.bin", "rt", "new/run"),
    ("run", "repeats"): ("1", "2", "0", "-1", "1001"),
    ("run", "case_timeout"): ("0", "-1", "nan", "inf", "30", "1e-9"),
    ("run", "cache_dir"): ("cache3", "junk.bin", "folder"),
    ("run", "workers"): ("0", "-1", "257"),
    ("run", "scheduler"): ("", " "),
    ("report", "results"): ("rt_copy/results.csv", "rt_copy/", "bad.csv", "junk.bin", "empty.txt", "folder", "missing.csv"),
    ("report", "out"): ("report_out", "folder", "junk.bin"),
    ("check", "results"): ("rt/results.csv", "bad.csv", "junk.bin", "empty.txt", "missing.csv"),
    ("check", "baseline"): ("rt/results.csv", "baseline/base.csv", "bad.csv", "junk.bin", "missing.csv", "folder"),
    ("check", "psnr_tol"): ("0.1", "0", "-1", "nan", "inf"),
    ("check", "ssim_tol"): ("0.002", "0", "-1", "nan", "inf"),
    ("stats", "results"): ("rt/results.csv", "bad.csv", "junk.bin", "empty.txt", "missing.csv"),
    ("stats", "out"): ("stats_out", "folder", "junk.bin", "rt"),
    ("stats", "seed"): ("0", "-1", "2**32", "99999999999999999999", "7"),
    ("stats", "resamples"): ("1", "2", "0", "-5", "20"),
    ("stats", "md_metrics"): ("psnr", "ssim", "nope", "psnr_edges", "max_error"),
    ("ablation", "results"): ("rt/results.csv", "bad.csv", "junk.bin", "empty.txt"),
    ("ablation", "out"): ("abl_out", "folder", "junk.bin"),
    ("ablation", "resamples"): ("1", "0", "-5", "20"),
    ("bench", "sizes"): ("3x3x8", "1x1x1", "4x4x32", "3x3x0", "3x3x8@0", "axbxc", "3x3", "3x5x8"),
    ("bench", "methods"): METHOD_NAMES,
    ("bench", "repeats"): ("1", "0", "-1", "3"),
    ("bench", "focus"): ("0.41", "nan", "inf", "-1"),
    ("bench", "out"): ("bench_out", "folder", "junk.bin"),
    ("tune", "name"): ("max_cell_px", "fdl_lambdas", "camera_blur", "nope", "MAX_CELL_PX"),
    ("tune", "scenes"): ("layers:3", "planes", "nope", "layers:1001x"),
    ("tune", "out"): ("tune.json", "tune.md", "folder", "junk.bin"),
    ("reports", "root"): ("rt", "folder", "junk.bin", "missing", ".", "reports", "garbage_lf"),
}
NUMERIC = {int, float}
RANDOM = os.environ.get("LFBENCH_FUZZ_RANDOM") == "1"
TALLY = os.environ.get("LFBENCH_FUZZ_TALLY")  # a file: one line per example (exit code, words, last stderr line)


def _text():
    return st.text(st.characters(blacklist_characters="\x00", blacklist_categories=("Cs",)), max_size=12)


def _values(command: str, action: argparse.Action):
    real = REAL.get((command, action.dest), ())
    hostile = HOSTILE_NUMBERS if action.type in NUMERIC else HOSTILE_TEXT
    choices = tuple(str(c) for c in action.choices or ())
    parts = [st.sampled_from(hostile), _text()]
    if real or choices:
        parts = [st.sampled_from(real + choices)] * 3 + parts  # mostly real-looking values
    return st.one_of(parts)


def _draw_words(data, command: str, parser: argparse.ArgumentParser) -> list[str]:
    """One command line for `parser`: its positionals, some of its options in any order, now and then a stray word."""
    verbs = _subparsers(parser)
    if verbs:
        verb = data.draw(st.sampled_from(sorted(verbs) + ["", "nope"]), label="verb")
        return [verb, *_draw_words(data, command, verbs[verb])] if verb in verbs else ([verb] if verb else [])
    chunks: list[list[str]] = []
    for a in parser._actions:
        if a.option_strings or isinstance(a, argparse._SubParsersAction):
            continue
        if a.nargs == "?" and data.draw(st.booleans(), label=f"omit {a.dest}"):
            continue
        chunks.append([data.draw(_values(command, a), label=a.dest)])
    options = [a for a in parser._actions if a.option_strings and not isinstance(a, argparse._HelpAction)]
    required = [a for a in options if a.required and data.draw(st.integers(0, 9), label=f"omit {a.dest}")]
    for a in required + (data.draw(st.lists(st.sampled_from(options), max_size=4), label="options") if options else []):
        name = data.draw(st.sampled_from(a.option_strings), label="spelling")
        if a.nargs == 0:
            chunks.append([name])
            continue
        n = data.draw(st.integers(1, 3), label="n values") if a.nargs in ("+", "*") else 1
        values = [data.draw(_values(command, a), label=a.dest) for _ in range(n)]
        if n == 1 and data.draw(st.booleans(), label="--opt=value"):
            chunks.append([f"{name}={values[0]}"])
        else:
            chunks.append([name, *values])
    extra = data.draw(st.sampled_from([None] * 6 + ["--nope", "--help", "-x", "stray", "--out"]), label="extra")
    if extra:
        chunks.append([extra])
    chunks = data.draw(st.permutations(chunks), label="order") if chunks else []
    return [w for c in chunks for w in c]


def _has(words, *names) -> bool:
    return any(w in names or w.split("=", 1)[0] in names for w in words)


def _cheap(words: list[str]) -> list[str]:
    """The command line made cheap (module docstring): appended words win, since argparse keeps the last value."""
    command, rest = words[0], words[1:]
    if command == "bench":  # never time the paper's shapes: a size or a method it refuses
        rest += ["--sizes", "1x1x1"] if "--quick" not in rest and len(rest) % 2 else ["--methods", "no_such_method"]
    elif command == "run":
        suite_ok = "tiny.toml" in rest
        if not suite_ok or _has(rest, "--workers", "--scheduler"):
            rest += ["--workers", "0"]  # refused before any suite is read
    elif command == "tune":
        if any(w in ("max_cell_px", "fdl_lambdas", "camera_blur") for w in rest) and "--list" not in rest:
            rest += ["--scenes", "layers:3"]  # not a dev scene: refused before any work
    elif command == "render":
        rest += ["--size", "8", "--views", "2"] if len(rest) % 3 else ["--size", "-1"]
    elif command == "doctor" and not rest:
        rest = ["--verbose"]  # plain `doctor` loads Mitsuba: test_doctor_runs (marked render) runs it
    elif command in ("stats", "ablation"):  # a valid results file with many resamples is work, not a finding
        rest = [w if not (w.isdigit() and int(w) > 500) else "20" for w in rest]
    return [command, *rest]


def _allowed_roots(words: list[str], work: Path, cache: Path) -> list[Path]:
    """Where the command line may write: every path it names (and below), the cache, the documented defaults."""
    roots = [cache, cache.parent / "matplotlib"]
    home = Path(os.environ["HOME"])
    for w in words[1:]:
        for t in (w, w.split("=", 1)[-1]):
            if t.strip() and "\x00" not in t:
                p = Path(os.path.abspath(work / os.path.expanduser(t)))
                roots.append(p)
                if words[0] in ("report", "check") or t.endswith((".png", ".exr", ".npy", ".json", ".md")):
                    roots.append(p.parent)  # report: the CSV's folder; check --update: provenance beside the baseline
    if words[0] in ("run", "bench"):
        roots.append(work / "reports")  # reports/<suite>, reports/bench
    return [r for r in roots if r != home or "~" in words]


def _outcome(words, rc, out: str, err: str) -> str | None:
    """None if the ending is a documented one, else what is wrong."""
    text = out + err
    if "FuzzTimeout" in text:
        return f"hang: ran past {LIMIT_S} s"
    if "Traceback" in text:
        return "a traceback"
    if "uses Mitsuba: mark it @pytest.mark.render" in err:
        return None  # valid enough to reach the renderer: the conftest guard stops it there (no example renders)
    if "internal error" in err:
        return "an internal error: " + next(ln for ln in err.splitlines() if "internal error" in ln)
    errors = [ln for ln in err.splitlines() if ": error: " in ln]
    if rc == 0:
        return None
    if rc == 2:
        if len(errors) != 1 or not errors[0].startswith("lfbench"):
            return f"exit 2 without one error line: {err!r}"
        return None
    if rc == 1:
        command = words[0]
        if command == "run" and ("failed:" in out or "no case produced a score" in out or errors):
            return None
        if command == "check" and "check: OK" not in out and not errors:
            return None
        if command == "reports" and " reports: " in out and not errors:
            return None
        if command == "refocus" and len(errors) == 1:  # MethodError: a method failed on valid input
            return None
    return f"exit {rc}"


#: Exact command lines excluded because they reproduce a bug already written down (see the report of the suite).
KNOWN_BUGS: list[tuple[str, ...]] = []


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    """The working folder: garbage files, tiny light fields, a 3x3x16 suite and one run of it (rt/results.csv)."""
    root = tmp_path_factory.mktemp("fuzz_cli")
    work = root / "a" / "work"
    work.mkdir(parents=True)
    write_garbage(work)
    tiny_lightfield(seed=0).save(work / "lf")
    scenes = []
    for k in range(3):
        tiny_lightfield(seed=k, reference=True).save(work / f"lfr{k}")
        scenes.append(f'{{ lightfield = "lfr{k}", name = "s{k}" }}')
    (work / "tiny.toml").write_text('name = "tiny"\nmethods = ["sas"]\nreferences = ["thin_lens"]\nrepeats = 1\n'
                                    '[[groups]]\npreset = "hci"\nalpha_s = [1]\nscenes = [' + ", ".join(scenes) + "]\n")
    from lfbench.evaluate.runner import run_suite

    run_suite(str(work / "tiny.toml"), out=work / "rt", progress=False)
    assert (work / "rt" / "results.csv").is_file()
    return root, work


def _repo_state():
    return {p: p.stat().st_mtime_ns for p in files_under(REPO / "reports")} | {
        p: 0 for p in REPO.iterdir() if not p.name.startswith(".")}


@pytest.fixture(scope="module", autouse=True)
def repo_untouched():
    before = _repo_state()
    yield
    assert _repo_state() == before, "a fuzzed command wrote into the repository"


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_command_line_ends_documented(command, world, monkeypatch, capsys):
    root, work = world
    cache, home = root / "cache", root / "home"
    home.mkdir(exist_ok=True)
    monkeypatch.chdir(work)
    monkeypatch.setenv("LFBENCH_CACHE", str(cache))
    monkeypatch.setenv("HOME", str(home))
    monkeypatch.setenv("MPLCONFIGDIR", str(root / "matplotlib"))  # matplotlib's font cache is not lfbench's
    monkeypatch.delenv("LFBENCH_DEBUG", raising=False)
    import shutil

    @settings(max_examples=EXAMPLES.get(command, 10), deadline=None, database=None, derandomize=not RANDOM,
              suppress_health_check=list(HealthCheck))
    @given(st.data())
    def example(data):
        words = _cheap([command, *_draw_words(data, command, COMMANDS[command])])
        if tuple(words) in KNOWN_BUGS:
            return
        if command == "report":  # report writes into the CSV's folder by default: a fresh copy each time
            shutil.rmtree(work / "rt_copy", ignore_errors=True)
            shutil.copytree(work / "rt", work / "rt_copy")
        before = files_under(root)
        rc = None
        try:
            with time_limit(LIMIT_S):
                rc = main(list(words))
        except SystemExit as e:  # argparse: 2 for a usage error, 0 for --help / --version
            rc = 0 if e.code is None else e.code
        except FuzzTimeout:
            rc = "timeout"
        out, err = capsys.readouterr()
        if rc == "timeout":
            err += " FuzzTimeout"
        problem = _outcome(words, rc, out, err)
        if TALLY:
            with open(TALLY, "a") as f:
                f.write(f"{rc}\t{words!r}\t{(err.strip().splitlines() or [''])[-1][:160]}\n")
        roots = _allowed_roots(words, work, cache)
        stray = sorted(str(p.relative_to(root)) for p in files_under(root) - before
                       if not is_inside(p, roots) and not is_inside(p, [work / "rt_copy"]))
        if stray:
            problem = (problem + "; " if problem else "") + f"wrote outside the paths it names: {stray[:5]}"
        assert problem is None, f"{words!r}: {problem}\nstdout: {out[-800:]}\nstderr: {err[-800:]}"

    example()


@pytest.mark.render
def test_doctor_runs(capsys):
    """Plain `lfbench doctor` loads Mitsuba (so it is marked render): exit 0, no error."""
    assert main(["doctor"]) == 0
    out, err = capsys.readouterr()
    assert "variant" in out and "Traceback" not in err and "internal error" not in err
