"""Matplotlib without a display, and figures saved atomically: what every figure of the reports shares."""

from __future__ import annotations

from pathlib import Path

from lfbench.core.atomic import atomic_file


def pyplot():
    """``matplotlib.pyplot`` on the Agg backend (no display needed)."""
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig, path: Path, dpi: int = 110) -> Path:
    """Write ``fig`` as a PNG at ``path`` (atomically) and close it."""
    path = Path(path)
    with atomic_file(path, "wb") as f:
        fig.savefig(f, format="png", dpi=dpi, bbox_inches="tight")
    pyplot().close(fig)
    return path


MARKERS = "osD^vP*Xhp<>"  # the shapes, in the order methods take them
_PLUGIN_SLOTS = 40  # styles a method outside METHOD_ORDER may draw, by a hash of its name


def method_style(method: str) -> tuple[str, tuple]:
    """(marker, RGBA colour) of ``method`` in every figure of every report: fixed by its place in
    :data:`lfbench.report.published.METHOD_ORDER` (no two of those share both), so a method looks the same from
    one report and one run to the next; a plugin's comes from a hash of its name (stable, after the built-ins)."""
    import zlib

    from lfbench.report.published import METHOD_ORDER

    if method in METHOD_ORDER:
        i = METHOD_ORDER.index(method)
    else:
        i = len(METHOD_ORDER) + zlib.crc32(method.encode()) % _PLUGIN_SLOTS
    colours = pyplot().get_cmap("tab20")
    return MARKERS[i % len(MARKERS)], colours((i * 7) % 20)
