"""Command-line arguments that several commands share: the bootstrap's seed and resamples of ``lfbench stats`` and
``lfbench ablation``.  Parsed here only; :class:`lfbench.report.stats.StatsOptions` validates them."""

from __future__ import annotations


def add_bootstrap_arguments(p) -> None:
    """Add ``--seed`` and ``--resamples`` (the fields ``seed`` and ``n_resamples`` of
    :class:`lfbench.report.stats.StatsOptions`, with its defaults and bounds in the help) to the parser `p`."""
    from lfbench.report.stats import MAX_RESAMPLES, SEED, StatsOptions

    p.add_argument("--seed", type=int, default=SEED, help=f"bootstrap seed (default {SEED})")
    default = StatsOptions().n_resamples
    p.add_argument("--resamples", type=int, default=default, metavar="N",
                   help=f"bootstrap resamples per comparison, 1 to {MAX_RESAMPLES} (default {default})")
