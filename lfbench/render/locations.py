"""Where lfbench finds its built-in scenes and keeps its cache."""

from __future__ import annotations

import os
from pathlib import Path

from lfbench.render.errors import RenderArgumentError

SCENE_DIR = Path(__file__).resolve().parents[2] / "scenes"


def scene_dir() -> Path:
    """Built-in scene folder: the checkout's ``scenes/`` or the installed ``lfbench_scenes``."""
    if SCENE_DIR.is_dir() and any(SCENE_DIR.glob("*.xml")):
        return SCENE_DIR
    import lfbench_scenes  # installed layout

    return Path(lfbench_scenes.__file__).resolve().parent


def cache_root(cache_dir=None) -> Path:
    """``cache_dir``, else ``$LFBENCH_CACHE``, else ``~/.cache/lfbench``."""
    if cache_dir is not None:
        if not isinstance(cache_dir, (str, os.PathLike)) or not os.fspath(cache_dir):
            raise RenderArgumentError("cache_dir", f" must be a folder path, got {cache_dir!r}")
        return Path(cache_dir)
    env = os.environ.get("LFBENCH_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "lfbench"
