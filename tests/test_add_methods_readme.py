"""README "Compare your method": its plugin and its commands, run as written on a small suite (so the README cannot drift).

The plugin is the section's python block, saved where the section says; each line of its bash block runs in a
subprocess from an empty folder, with the built-in `ci` suite replaced by a small suite of saved light fields
(no rendering) and the committed baseline by one made from a run of that suite without the plugin.
"""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

from lfbench.cli import main
from lfbench.evaluate.results import read_results

from .test_runner import make_lightfields

README = Path(__file__).resolve().parent.parent / "README.md"


def section() -> str:
    text = README.read_text(encoding="utf-8")
    start = text.index("## Compare your method\n")
    end = text.index("\n## ", start + 1)
    return text[start:end]


def blocks(text: str, lang: str) -> list[str]:
    return re.findall(rf"```{lang}\n(.*?)```", text, re.S)


def small_suite(tmp_path: Path) -> Path:
    """The `ci` suite's stand-in: the built-in `sas` on two saved 5x5 light fields, alpha_s 1 and 2."""
    f = make_lightfields(tmp_path / "data")
    p = tmp_path / "data" / "small.toml"
    p.write_text(
        'name = "small"\nmethods = ["sas"]\nreferences = ["thin_lens"]\nrepeats = 1\nwarmup = 0\n'
        '[[groups]]\npreset = "hci"\nalpha_s = [1, 2]\n'
        f'scenes = [{{ lightfield = "{f["twoplane"]}", name = "twoplane" }}, {{ lightfield = "{f["plane"]}", name = "plane" }}]\n')
    return p


def command(line: str, replace: dict[str, str]) -> tuple[dict[str, str], list[str]]:
    """(environment variables, argv) of one README command line; `lfbench` is this interpreter's."""
    words = shlex.split(line)
    env = {}
    while words and re.fullmatch(r"[A-Z_]+=.*", words[0]):
        k, v = words.pop(0).split("=", 1)
        env[k] = v
    assert words[0] == "lfbench", line
    return env, [sys.executable, "-m", "lfbench", *(replace.get(w, w) for w in words[1:])]


def test_compare_your_method_runs_as_written(tmp_path, capsys):
    text = section()
    (plugin,) = blocks(text, "python")
    (shell,) = blocks(text, "bash")
    assert len(plugin.strip().splitlines()) <= 30
    where = re.search(r"Save as `([^`]+\.py)`", text).group(1)
    work = tmp_path / "work"  # the empty folder the section starts from
    work.mkdir()
    (work / where).parent.mkdir(parents=True)
    (work / where).write_text(plugin, encoding="utf-8")
    suite = small_suite(tmp_path)
    assert main(["run", str(suite), "--out", str(tmp_path / "suite_run"), "--no-progress"]) == 0
    baseline = tmp_path / "baseline.csv"
    assert main(["check", str(tmp_path / "suite_run" / "results.csv"), "--baseline", str(baseline), "--update"]) == 0
    capsys.readouterr()
    replace = {"ci": str(suite), "reports/ci/baseline.csv": str(baseline)}
    outputs = []
    for line in filter(None, (ln.strip() for ln in shell.splitlines())):
        env, argv = command(line, replace)
        done = subprocess.run(argv, cwd=work, env={**os.environ, **env}, capture_output=True, text=True, timeout=300)
        assert done.returncode == 0, f"{line}\n{done.stdout}\n{done.stderr}"
        outputs.append(done.stdout)
    assert "sas_blur" in outputs[0]  # `lfbench methods --short` lists the plugin
    run = work / "my_run"
    df = read_results(run / "results.csv")
    blur = df[df["method"] == "sas_blur"]
    assert len(blur) == 4 and (blur["status"] == "ok").all() and (blur["psnr"] > 10).all()
    assert set(df["method"]) == {"sas", "sas_blur"} and set(df["suite"]) == {"small"}
    assert "SAS + blur" in (run / "tables.md").read_text()  # the plugin's label names its row
    report = outputs[-1]  # `lfbench check`: the suite's rows compared, the plugin's new
    assert "check: OK" in report and "compared 4 rows: 0 regressed, 0 missing" in report and "4 new" in report
    new = [ln for ln in report[report.index("new (not in baseline):"):].splitlines()[1:] if ln.startswith("  ")]
    assert len(new) == 4 and all("sas_blur" in ln for ln in new)
