"""The report stage: tables, published numbers, claims and plots from results rows.

Reads what the evaluate stage wrote (``results.csv`` rows and the per-case
images under ``cases/``); never computes a score itself.
"""

from __future__ import annotations

from pathlib import Path

from lfbench.evaluate.runfolder import RunFolder


def build_reports(df, out: str | Path, *, run: RunFolder | None = None) -> list[Path]:
    """Every file of a report, from the rows `df` and the run folder `run` (None: the rows alone).

    tables.md/.tex, claims.md (the groups of the paper's protocol), extension_claims.md (groups of its
    extensions: lfbench.report.extension_claims), metrics.md, scenes.md, regions.md (when rows have region scores),
    speed_vs_error.png; from the run folder: the contact sheets visual_<scene>_sheet<k>_<kind>.png (case images),
    disparity.md/.png, fractional_focus.md (when the run made that study), renders.md (what each scene's render held
    and cost);
    sharpness.md/.png when the rows hold two or more camera blurs; sweep.md/.csv/.png when rows hold perturbed
    disparity sources (lfbench.report.sweep)."""
    from lfbench.evaluate.results import check_unique
    from lfbench.report import claims, plots, scores, tables
    from lfbench.report.disparity import write_disparity_report
    from lfbench.report.extension_claims import paper_protocol, write_extension_claims
    from lfbench.report.renders import write_renders
    from lfbench.report.sharpness import write_sharpness
    from lfbench.report.sweep import write_sweep

    check_unique(df, "results")
    out = Path(out)
    written = tables.write_tables(df, out)
    paper_rows = paper_protocol(df)  # the paper's claims read the groups of its protocol; the extensions their own
    if len(paper_rows):
        written.append(claims.write_claims(paper_rows, out / "claims.md", sharpness=_sibling_sharpness(out)))
    written.extend(write_extension_claims(df, out))
    written.append(plots.speed_vs_error(df, out / "speed_vs_error.png"))
    written.extend(scores.write_all(df, out))
    if run is not None and run.cases.is_dir():
        written.extend(plots.visuals(df, out, run))
    written.extend(write_disparity_report(df, out, run))
    written.extend(write_sharpness(df, out, run))
    written.extend(write_renders(run, out))
    if run is not None and run.fractional.is_file():
        written.append(write_fractional_focus(run.fractional, out / "fractional_focus.md"))
    written.extend(write_sweep(df, out))  # rows with perturbed disparity sources: their curves
    return written


def _sibling_sharpness(out: Path):
    """The results of a `sharpness` run beside this report (``OUT/../sharpness/results.csv``), or None.

    The committed reports live side by side in ``reports/<suite>/``, so the paper's claims.md can
    say at which camera blurs each claim holds without running the sharpness study itself.
    """
    if out.name == "sharpness":
        return None
    path = RunFolder(out.parent / "sharpness").results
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
