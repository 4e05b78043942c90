"""Makes ``tests/data/fdl_golden.npz``: FDL's images at the commit whose defaults are lfbench's tuned setting.

At :data:`GOLDEN_COMMIT` the method ``fdl`` had the defaults that the method
``fdl_tuned`` has today (``TUNED_PARAMS``: layers uniform over the disparity
source's range, lambdas (0.01, 0.01)); the next commit adopted the FDL-Toolbox
demo's defaults for ``fdl``.  This script checks that commit out into a
temporary ``git worktree``, runs that commit's own ``lfbench`` and ``methods/``
on the numpy path (``LFBENCH_JIT=0``) for every case of :data:`GOLDEN_CASES`
(``fdl`` with the case's parameters only: its defaults were the tuned setting),
writes the images (float32, ``case0`` ...) and the commit to
``tests/data/fdl_golden.npz`` with ``np.savez_compressed``, and removes the
worktree.  ``tests/test_fdl_toolbox.py`` compares today's ``fdl_tuned`` with
them, on the same light fields and cases (it imports them from here).

Run from anywhere inside the repository, with the project's environment::

    .venv/bin/python tests/data/make_fdl_golden.py

The old commit's ``methods/`` is importable as ``lfbench_methods`` only
through the installed path mapping, which points at this checkout; the worker
process therefore loads the worktree's ``methods/__init__.py`` under that name
itself, puts the worktree first on ``PYTHONPATH`` and checks that both
``lfbench`` and ``lfbench_methods.fdl`` come from the worktree.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import warnings
from pathlib import Path

import numpy as np

#: The last commit whose ``fdl`` defaults are the tuned setting (the parent of the commit that made
#: ``fdl`` run as its toolbox does and added ``fdl_tuned``).
GOLDEN_COMMIT = "2a97dae181439c2e58fba091d2d66aba2aed3464"
OUT = Path(__file__).resolve().with_name("fdl_golden.npz")

#: (light field of :func:`golden_lightfields`, parameters of the refocus and of the method) of each image.
GOLDEN_CASES = [
    ("a", dict(focus=0.3, aperture=1.5)),
    ("a", dict(focus=-1.0, aperture=2.0)),
    ("a", dict(focus=1.0, aperture=1.0, centre=(1.0, 3.0))),
    ("a", dict(focus=0.0, aperture=2.0, disparity=np.full((48, 48), 0.5, np.float32))),
    ("a", dict(focus=0.2, aperture=1.5, color_space="srgb")),
    ("a", dict(focus=0.2, aperture=1.5, window="none", pad=4)),
    ("a", dict(focus=0.2, aperture=1.5, n_layers=7)),
    ("a", dict(focus=0.2, aperture=1.5, lambdas=(1.0, 0.1))),
    ("a", dict(focus=0.2, aperture=1.5, aperture_shape="polygon", blades=6)),
    ("b", dict(focus=0.7, aperture=1.2)),
    ("b", dict(focus=-2.0, aperture=2.0, disparity_range=(-2.5, 2.5))),
    ("b", dict(focus=1.0, aperture=2.0, layers=(-2.0, 0.0, 2.0))),
    ("c", dict(focus=0.5, aperture=1.0)),
    ("c", dict(focus=-2.0, aperture=0.8, centre=(1.0, 2.0))),
    ("d", dict(focus=0.4, aperture=1.0, disparity_range=(-1.0, 1.0))),
    ("d", dict(focus=0.4, aperture=1.0, disparity_range=(-1.0, 1.0), n_layers=5, workers=1)),
]


def golden_lightfields() -> dict:
    """The small light fields of :data:`GOLDEN_CASES`, from whichever ``lfbench`` is imported (the old commit's
    here, today's in the test; ``two_plane_lightfield`` and ``LightField.from_arrays`` exist in both)."""
    import lfbench
    from lfbench.evaluate.bench import two_plane_lightfield

    rng = np.random.default_rng(7)
    return {
        "a": two_plane_lightfield(5, 48, 1, seed=1),
        "b": two_plane_lightfield(5, 40, 2, seed=2),
        "c": two_plane_lightfield(9, 40, 1, seed=3).subsample(2),
        "d": lfbench.LightField.from_arrays(rng.random((4, 3, 32, 36, 3)).astype(np.float32)),  # no disparity
    }


def _worker(tree: Path, out: Path) -> None:
    """In a process whose ``PYTHONPATH`` starts with the worktree `tree`: its ``fdl`` on every case, into `out`."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        "lfbench_methods", tree / "methods" / "__init__.py", submodule_search_locations=[str(tree / "methods")])
    methods = importlib.util.module_from_spec(spec)
    sys.modules["lfbench_methods"] = methods  # before lfbench's registry imports the built-in plugins
    spec.loader.exec_module(methods)
    import lfbench
    import lfbench_methods.fdl

    for name, module in (("lfbench", lfbench), ("lfbench_methods.fdl", lfbench_methods.fdl)):
        if not Path(module.__file__).resolve().is_relative_to(tree.resolve()):
            raise SystemExit(f"{name} was imported from {module.__file__}, not from the worktree {tree}")
    assert os.environ.get("LFBENCH_JIT") == "0"
    lfs = golden_lightfields()
    images = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # FocusOutsideRangeWarning, DegenerateLayersWarning
        for i, (name, kw) in enumerate(GOLDEN_CASES):
            images[f"case{i}"] = np.asarray(lfbench.refocus(lfs[name], "fdl", **kw), dtype=np.float32)
    np.savez_compressed(out, commit=np.array(GOLDEN_COMMIT), **images)
    print(f"lfbench from {Path(lfbench.__file__).parent}, fdl from {lfbench_methods.fdl.__file__}")


def main() -> None:
    repo = Path(subprocess.run(["git", "rev-parse", "--show-toplevel"], cwd=Path(__file__).resolve().parent,
                               check=True, capture_output=True, text=True).stdout.strip())
    with tempfile.TemporaryDirectory(prefix="fdl-golden-") as tmp:
        tree = Path(tmp) / "tree"
        subprocess.run(["git", "worktree", "add", "--detach", str(tree), GOLDEN_COMMIT], cwd=repo, check=True)
        try:
            env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tree), os.environ.get("PYTHONPATH", "")]).rstrip(os.pathsep),
                   "LFBENCH_JIT": "0"}
            part = Path(tmp) / "fdl_golden.npz"
            subprocess.run([sys.executable, str(Path(__file__).resolve()), "--worker", str(tree), str(part)],
                           cwd=tmp, env=env, check=True)
            OUT.write_bytes(part.read_bytes())
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(tree)], cwd=repo, check=True)
    with np.load(OUT) as golden:
        print(f"wrote {OUT} ({OUT.stat().st_size / 1024:.0f} KiB, {len(golden.files) - 1} images of {golden['commit']})")


if __name__ == "__main__":
    if sys.argv[1:2] == ["--worker"]:
        _worker(Path(sys.argv[2]), Path(sys.argv[3]))
    else:
        main()
