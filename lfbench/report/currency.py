"""Whether each report under a reports folder is current: made by the code and inputs that are here now.

A report folder is one with results: a ``provenance.json``, a ``run.json`` or a ``.csv`` / ``.csv.gz`` file
(``reports/paper``, ``reports/paper/stats``, ``reports/ci``, ``reports/bench/17x17x1024``, a sweep's folder, ...);
a run's per-case cache (``cases/``) and hidden folders are not searched.  Each is

* ``current`` - its ``provenance.json`` (:mod:`lfbench.evaluate.provenance`) records the bytes of every file
  it depends on, and none changed;
* ``stale`` - some of those files changed or are gone (named);
* ``unknown`` - it has no readable provenance.  Then the commit it was made at is taken from its
  ``run.json`` (``commit``, which may end in ``+dirty``: the tree then had uncommitted changes), else from git
  (the last commit that touched the folder: the code it was made with is that commit's or older), and git
  lists what changed since under ``lfbench/``, ``methods/`` and ``scenes/`` (but their ``.md`` files): the
  files it *may* depend on.
"""

from __future__ import annotations

import json
import os
import subprocess
import dataclasses
import shutil
from dataclasses import dataclass
from pathlib import Path

from lfbench.evaluate import provenance
from lfbench.evaluate.runfolder import CASES, RUN_INFO

WATCHED = ("lfbench", "methods", "scenes")  # what an unknown report is compared on
SHOWN = 5  # changed files named on a report's line (--verbose: all)


@dataclass(frozen=True)
class Currency:
    """One report folder's state (``current``, ``stale``, ``unknown``), the commits it was made at, what changed."""

    folder: Path
    state: str
    commits: tuple = ()
    changed: tuple = ()
    missing: tuple = ()
    note: str = ""  # for ``unknown``: where the commit came from, what could not be compared
    steps: tuple = ()  # the provenance's steps (command, commit, time)
    tracked: bool | None = None  # whether git holds any of its files (None: no git here)

    @property
    def current(self) -> bool:
        return self.state == "current"

    def summary(self, verbose: bool = False) -> str:
        """The text after the folder name on its line: state, what changed (the first few), the commits."""
        made = f"made at {', '.join(self.commits)}" if self.commits else "commit not recorded"
        untracked = "; not in git" if self.tracked is False else ""
        if self.state == "current":
            return f"current ({made}{untracked})"
        names = list(self.changed) + [f"{m} (missing)" for m in self.missing]
        listed = _shorten(names, None if verbose else SHOWN)
        if self.state == "stale":
            return f"stale ({_files(len(names))} changed: {listed}; {made}{untracked})"
        return f"unknown ({self.note}{untracked})"

    def details(self) -> list[str]:
        """The lines ``--verbose`` adds: each step, each changed or missing file."""
        out = [f"step {s.get('step')}: {s.get('command')} (commit {s.get('commit') or 'unknown'}, {s.get('time')}"
               + (f", via {s['via']}" if s.get("via") else "") + ")" for s in self.steps]
        out += [f"changed: {f}" for f in self.changed] + [f"missing: {f}" for f in self.missing]
        return out


def survey(root: str | Path) -> list[Currency]:
    """The state of every report folder below `root` (sorted by path); ValueError naming `root` when it is not a
    folder or holds no report."""
    root = Path(root)
    if not root.exists():
        raise ValueError(f"--root {root}: no such folder (run from the repository root, or give the reports folder)")
    if not root.is_dir():
        raise ValueError(f"--root {root}: is not a folder; expected the folder of the reports (default reports)")
    folders = report_folders(root)
    if not folders:
        raise ValueError(f"--root {root}: no report folder below it (a folder with a provenance.json, run.json or "
                         ".csv file)")
    repo = provenance.repository_of(root)
    tracked = _tracked_folders(repo, root)
    out = []
    for f in folders:
        c = currency(f, repo=repo)
        if tracked is not None:
            c = dataclasses.replace(c, tracked=f.resolve() in tracked)
        out.append(c)
    return out


def report_folders(root: Path) -> list[Path]:
    """The folders below `root` (itself included) that hold results, without the runs' ``cases/`` caches."""
    found = []
    for here, dirs, files in os.walk(root):
        dirs[:] = sorted(d for d in dirs if not d.startswith(".") and d not in (CASES, "__pycache__"))
        if any(n in (provenance.FILE, RUN_INFO) or n.endswith((".csv", ".csv.gz")) for n in files):
            found.append(Path(here))
    return sorted(found)


def currency(folder: Path, *, repo: Path | None = None) -> Currency:
    """One folder's :class:`Currency`: from its provenance, else from its run.json's commit or git's."""
    repo = repo or provenance.repository_of(folder)
    try:
        doc = provenance.read(folder)
    except ValueError as e:
        return _fallback(folder, repo, f"{provenance.FILE} unreadable: {e}")
    if doc is None:
        return _fallback(folder, repo, f"no {provenance.FILE}")
    st = provenance.status(folder, root=repo)
    steps = tuple(doc["steps"])
    commits = tuple(dict.fromkeys(s.get("commit") or "unknown" for s in steps))
    return Currency(folder, "current" if st.current else "stale", commits, tuple(st.changed), tuple(st.missing),
                    steps=steps)


def _fallback(folder: Path, repo: Path, why: str) -> Currency:
    """An ``unknown`` report: the commit it was made at (run.json's, else git's last for the folder), and what
    changed since under :data:`WATCHED`."""
    commit = _run_json_commit(folder)
    if commit is None:
        commit = _git(repo, "log", "-1", "--format=%h", "--", str(folder.resolve()))
        if commit is None or not commit.strip():
            return Currency(folder, "unknown", note=f"{why}, no run.json with a commit, and git does not know the "
                                                    "folder: the code it was made with is not known")
        commit = commit.strip()
        made = f"last committed at {commit} (per git; made with that commit's code or older)"
    else:
        made = f"made at commit {commit} per run.json"
    base = commit.removesuffix("+dirty")
    if _git(repo, "rev-parse", "--verify", "--quiet", f"{base}^{{commit}}") is None:
        reason = ("git is not installed" if shutil.which("git") is None
                  else f"{repo} is not a git checkout" if _git(repo, "rev-parse", "--git-dir") is None
                  else f"commit {base} is not in this repository's history")
        return Currency(folder, "unknown", (commit,), note=f"{why}: {made}; {reason}, so the files changed since "
                                                           "cannot be listed")
    diff = _git(repo, "diff", "--name-only", base, "--", *WATCHED) or ""
    changed = tuple(sorted(f for f in diff.splitlines() if f.strip() and not f.endswith(".md")))  # docs make no report
    dirty = " (the tree then had uncommitted changes)" if commit.endswith("+dirty") else ""
    since = (f"{_files(len(changed))} changed since under {', '.join(w + '/' for w in WATCHED)}: "
             f"{_shorten(list(changed), SHOWN)}" if changed else "nothing changed since under "
             + ", ".join(w + "/" for w in WATCHED))
    return Currency(folder, "unknown", (commit,), changed, note=f"{why}: {made}{dirty}; {since}")


def _run_json_commit(folder: Path) -> str | None:
    """``commit`` of the folder's run.json; None when absent, unreadable or "unknown"."""
    path = folder / RUN_INFO
    try:
        commit = json.loads(path.read_text(encoding="utf-8")).get("commit")
    except (OSError, ValueError, AttributeError):
        return None
    return str(commit) if commit and commit != "unknown" else None


def _tracked_folders(repo: Path, root: Path) -> set[Path] | None:
    """The folders (and their parents) that hold a file git tracks below `root`; None without git."""
    listing = _git(repo, "ls-files", "--", str(root.resolve()))
    if listing is None:
        return None
    out: set[Path] = set()
    for line in listing.splitlines():
        out.update((repo / line).resolve().parents)
    return out


def _git(repo: Path, *args: str) -> str | None:
    """git's output in `repo`, None when git is missing or fails."""
    try:
        r = subprocess.run(["git", "-C", str(repo), *args], capture_output=True, text=True, timeout=60)
    except (OSError, subprocess.SubprocessError):
        return None
    return r.stdout if r.returncode == 0 else None


def _shorten(names: list[str], n: int | None) -> str:
    if n is None or len(names) <= n:
        return ", ".join(names)
    return ", ".join(names[:n]) + f", ... and {len(names) - n} more"


def _files(n: int) -> str:
    return f"{n} file" + ("" if n == 1 else "s")
