"""The report stage: tables, published numbers, claims and plots from results rows.

Reads what the evaluate stage wrote (``results.csv`` rows and the per-case
images under ``cases/``); never computes a score itself.
"""

from __future__ import annotations

from pathlib import Path


def build_reports(df, out: str | Path, *, cases_dir: Path | None = None) -> list[Path]:
    """tables.md/.tex, speed_vs_error.png, visual_<scene>.png (when case images exist), claims.md."""
    from lfbench.report import claims
    from lfbench.report import plots
    from lfbench.report import tables

    out = Path(out)
    written = tables.write_tables(df, out)
    written.append(claims.write_claims(df, out / "claims.md"))
    written.append(plots.speed_vs_error(df, out / "speed_vs_error.png"))
    if cases_dir is not None and Path(cases_dir).is_dir():
        written.extend(plots.visuals(df, out, Path(cases_dir)))
    return written
