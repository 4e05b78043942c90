"""The report stage: tables, published numbers, claims and plots from results rows.

Reads what the evaluate stage wrote (``results.csv`` rows and the per-case
images under ``cases/``); never computes a score itself.
"""

from __future__ import annotations

from pathlib import Path


def build_reports(df, out: str | Path, *, cases_dir: Path | None = None) -> list[Path]:
    """tables.md/.tex, claims.md, metrics.md, scenes.md, regions.md (when rows have region scores), speed_vs_error.png, visual_<scene>.png (when case images exist),
    fractional_focus.md (when the run made that study) and sharpness.md/.png (when the rows hold two
    or more camera blurs): every file of a report, from the run's data."""
    from lfbench.report import claims
    from lfbench.report import plots
    from lfbench.report import tables

    from lfbench.evaluate.results import check_unique

    check_unique(df, "results")
    out = Path(out)
    written = tables.write_tables(df, out)
    written.append(claims.write_claims(df, out / "claims.md", sharpness=_sibling_sharpness(out)))
    written.append(plots.speed_vs_error(df, out / "speed_vs_error.png"))
    from lfbench.report import scores

    written.extend(scores.write_all(df, out))
    if cases_dir is not None and Path(cases_dir).is_dir():
        written.extend(plots.visuals(df, out, Path(cases_dir)))
    from lfbench.report.disparity import write_disparity_report

    written.extend(write_disparity_report(df, out, cases_dir))
    from lfbench.report.sharpness import write_sharpness

    written.extend(write_sharpness(df, out, cases_dir))
    study = Path(cases_dir).parent / "fractional_focus.json" if cases_dir is not None else None
    if study is not None and study.is_file():
        written.append(write_fractional_focus(study, out / "fractional_focus.md"))
    return written


def _sibling_sharpness(out: Path):
    """The results of a `sharpness` run beside this report (``OUT/../sharpness/results.csv``), or None.

    The committed reports live side by side in ``reports/<suite>/``, so the paper's claims.md can
    say at which camera blurs each claim holds (issue #11) without running the sharpness study itself.
    """
    if out.name == "sharpness":
        return None
    path = out.parent / "sharpness" / "results.csv"
    if not path.is_file():
        return None
    from lfbench.evaluate.results import read_results

    try:
        return read_results(path)
    except ValueError:
        return None


def write_fractional_focus(study: Path, path: Path) -> Path:
    """``fractional_focus.md`` from the runner's ``fractional_focus.json`` (dense_sas vs thin lens at two d_F)."""
    import json

    from lfbench.core.atomic import atomic_file

    try:
        doc = json.loads(Path(study).read_text())
        rows, scene, grid, rho = doc["rows"], doc["scene"], doc["grid"], float(doc["aperture"])
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise ValueError(f"{study}: not a fractional-focus study written by lfbench run ({e})") from None
    lines = ["# What `dense_sas` loses to interpolation at a fractional focus", "",
             f"Scene `{scene}`, full {grid} grid, rho_A = {rho:g}: "
             "`sas` on every view (bilinear shifts) scored against the Mitsuba thin-lens render at the same focus.", "",
             "| d_F (px/view) | PSNR (dB) | SSIM | note |", "|---:|---:|---:|---|"]
    for r in rows:
        lines.append(f"| {r['focus']:.3f} | {r['psnr']:.2f} | {r['ssim']:.4f} | {r['note']} |")
    with atomic_file(path) as f:
        f.write("\n".join(lines) + "\n")
    return path
