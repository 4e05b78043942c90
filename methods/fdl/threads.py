"""The threads of FDL's build and render: ``workers`` of them over independent items."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

__all__ = ["on_workers"]


def on_workers(workers: int, fn, items) -> None:
    """``fn(x)`` for every x of ``items``, on ``workers`` threads when there are several of both (numpy,
    scipy.special, the FFT and the compiled kernels release the GIL), else in order on this thread."""
    items = list(items)
    if workers > 1 and len(items) > 1:
        with ThreadPoolExecutor(workers) as pool:
            list(pool.map(fn, items))
    else:
        for x in items:
            fn(x)
