"""Quality regression check of a results.csv against a committed baseline.

A row is identified by (suite, preset, scene, method, alpha_s, disparity,
reference).  It regresses when its PSNR drops by more than ``psnr_tol``
(0.1 dB) or its SSIM by more than ``ssim_tol`` (0.002), when any other
metric both files hold moves the wrong way by more than its registered
tolerance (``lfbench metrics``; a metric without one is not checked), when a row of the
baseline is missing, or when a case that had a score now has none (skipped
or failed).  A score outside its metric's valid range (``valid_range`` of
:mod:`lfbench.evaluate.metric_registry`: an SSIM of 5, a negative FLIP) in
either table fails the check too, naming the row, the metric and the value;
NaN, a score missing on purpose, is never out of range.  Improvements beyond
the tolerances and new rows are reported but pass.  Times are not checked
(they depend on the machine).

Input that could make a regression pass is refused with a ValueError: a
tolerance that is NaN, infinite or negative, and a key that appears twice
in the results or the baseline (one regressed and one good copy).
``--update`` refuses results with no rows, results with a score out of its
metric's range, and results that lack rows of an existing baseline.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from lfbench.evaluate.metric_registry import out_of_range_rows
from lfbench.evaluate.results import KEY, check_unique, read_results, with_focus, write_results

PSNR_TOL = 0.1
SSIM_TOL = 0.002


@dataclass
class CheckResult:
    regressions: list[str] = field(default_factory=list)
    missing: list[str] = field(default_factory=list)
    improvements: list[str] = field(default_factory=list)
    new: list[str] = field(default_factory=list)
    compared: int = 0
    unchecked: list[str] = field(default_factory=list)  # metrics both tables hold that no registered metric names
    out_of_range: list[str] = field(default_factory=list)  # scores outside their metric's valid range, by row
    baseline: str = "the baseline"  # what the rows were compared against, named when nothing matched

    @property
    def ok(self) -> bool:
        """No regression, no missing row, no score out of range, and at least one row compared: a check of
        nothing cannot pass."""
        return not self.regressions and not self.missing and not self.out_of_range and self.compared > 0

    def report(self) -> str:
        lines = [f"compared {self.compared} rows: {len(self.regressions)} regressed, {len(self.missing)} missing, "
                 f"{len(self.improvements)} improved, {len(self.new)} new"
                 + (f", {len(self.out_of_range)} scores out of range" if self.out_of_range else "")]
        for title, items in (("OUT OF RANGE (no metric gives these scores)", self.out_of_range),
                             ("REGRESSED", self.regressions), ("MISSING (in baseline, not in results)", self.missing),
                             ("improved", self.improvements), ("new (not in baseline)", self.new)):
            if items:
                lines.append(f"{title}:")
                lines += [f"  {s}" for s in items]
        if self.unchecked:
            lines.append(f"not checked (no such metric registered here): {', '.join(self.unchecked)}")
        if self.compared == 0:
            lines.append(f"nothing compared: {self.baseline} has no row that the results hold (an empty baseline "
                         "or another suite's); a check of nothing fails")
        lines.append("check: " + ("OK" if self.ok else "FAILED"))
        return "\n".join(lines)


def _key(row, source: str) -> tuple:
    a = row["alpha_s"]
    try:
        whole = int(a) == float(a)
    except (TypeError, ValueError, OverflowError):
        whole = False
    if not whole:
        raise ValueError(f"{source}: alpha_s must be an integer, got {a!r} (row of scene={row['scene']} "
                         f"method={row['method']})")
    return tuple(str(int(a)) if k == "alpha_s" else str(row[k]) for k in KEY)


def _index(df, source: str) -> dict:
    """Rows of `df` by key; a key that appears twice is an error (which copy would count?)."""
    check_unique(df, source)
    return {_key(r, source): r for _, r in df.iterrows()}


def _same_focus_key(a, b):
    """The two tables with comparable ``focus`` keys: a table from before focus was in the key (no column, or
    all NaN: one focal plane per case) is matched on the rest of the key, so both lose their focus values."""
    a, b = with_focus(a), with_focus(b)
    if a["focus"].isna().all() or b["focus"].isna().all():
        return a.assign(focus=float("nan")), b.assign(focus=float("nan"))
    return a, b


def _tolerance(flag: str, value) -> float:
    """A tolerance as a finite float >= 0, else a ValueError naming its command-line flag."""
    try:
        t = float(value)
    except (TypeError, ValueError):
        t = math.nan
    if isinstance(value, bool) or not (math.isfinite(t) and t >= 0):
        raise ValueError(f"{flag} must be a finite number >= 0, got {value!r}")
    return t


def _name(k: tuple) -> str:
    return " ".join(f"{n}={v}" for n, v in zip(KEY, k))


def _f(v) -> float:
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def _tolerances(results, baseline, psnr_tol: float, ssim_tol: float) -> tuple[dict, list[str]]:
    """{metric id: (tolerance, higher_is_better)} of the metrics both tables hold and the registry checks,
    and the ids that cannot be checked (not registered here)."""
    from lfbench.evaluate.metric_registry import METRICS
    from lfbench.evaluate.results import metric_columns

    both = [m for m in metric_columns(baseline) if m in set(metric_columns(results))]
    tols, unknown = {}, []
    for m in both:
        if m == "psnr":
            tols[m] = (psnr_tol, True)
        elif m == "ssim":
            tols[m] = (ssim_tol, True)
        elif m in METRICS:
            spec = METRICS.get(m)
            if spec.tolerance is not None:
                tols[m] = (spec.tolerance, spec.higher_is_better)
        else:
            unknown.append(m)
    return tols, unknown


def _fmt(m: str, v: float) -> str:
    return f"{v:.3f} dB" if m.startswith("psnr") else f"{v:.4f}"


def compare(results, baseline, *, psnr_tol: float = PSNR_TOL, ssim_tol: float = SSIM_TOL,
            sources: tuple[str, str] = ("results", "baseline")) -> CheckResult:
    """Compare two results DataFrames (wide view; see module docstring).

    Every metric both tables hold is compared with its registered tolerance
    (:mod:`lfbench.evaluate.metric_registry`; PSNR and SSIM with `psnr_tol`
    and `ssim_tol`), in its own direction (``higher_is_better``).
    `sources` names the two tables in errors (their files, for
    :func:`check_files`).  A tolerance that is not a finite number >= 0, a
    missing column, an alpha_s that is not an integer and a key that appears
    twice in either table raise ValueError.
    """
    psnr_tol = _tolerance("--psnr-tol", psnr_tol)
    ssim_tol = _tolerance("--ssim-tol", ssim_tol)
    results, baseline = _same_focus_key(results, baseline)
    for name, df in zip(sources, (results, baseline)):
        missing = [c for c in KEY + ["psnr", "ssim"] if c not in df.columns]
        if missing:
            raise ValueError(f"{name} lacks columns {missing}")
    tols, unknown = _tolerances(results, baseline, psnr_tol, ssim_tol)
    cur = _index(results, sources[0])
    base = _index(baseline, sources[1])
    res = CheckResult(baseline=sources[1])
    res.unchecked = unknown
    res.out_of_range = [f"{name}: {p}" for name, df in zip(sources, (results, baseline)) for p in out_of_range_rows(df)]
    for k, b in base.items():
        if k not in cur:
            res.missing.append(_name(k))
            continue
        res.compared += 1
        c = cur[k]
        bp, bs, cp, cs = _f(b["psnr"]), _f(b["ssim"]), _f(c["psnr"]), _f(c["ssim"])
        if math.isnan(bp) and math.isnan(bs):
            if not math.isnan(cp):
                res.improvements.append(f"{_name(k)}: now scored, PSNR {cp:.3f} dB, SSIM {cs:.4f} (baseline had none)")
            continue
        if math.isnan(cp) or math.isnan(cs):
            status = c.get("status", "") if hasattr(c, "get") else ""
            err = c.get("error", "") if hasattr(c, "get") else ""
            res.regressions.append(f"{_name(k)}: no score now ({status} {err if isinstance(err, str) else ''}".rstrip() +
                                   f"), baseline PSNR {bp:.3f} dB, SSIM {bs:.4f}")
            continue
        worse, better = [], []
        for m, (tol, higher) in tols.items():
            bv, cv = _f(b[m]), _f(c[m])
            if math.isnan(bv):
                continue
            if math.isnan(cv):
                worse.append(f"{m} {_fmt(m, bv)} -> not scored")
                continue
            gain = (cv - bv) if higher else (bv - cv)
            text = f"{m} {_fmt(m, bv)} -> {_fmt(m, cv)} ({cv - bv:+.{3 if m.startswith('psnr') else 4}f})"
            if gain < -tol:
                worse.append(text)
            elif gain > tol:
                better.append(text)
        main = (f"PSNR {bp:.3f} -> {cp:.3f} dB ({cp - bp:+.3f}), SSIM {bs:.4f} -> {cs:.4f} ({cs - bs:+.4f})")
        if worse:
            res.regressions.append(f"{_name(k)}: {main}; worse: " + ", ".join(worse))
        elif better:
            res.improvements.append(f"{_name(k)}: {main}; better: " + ", ".join(better))
    res.new = [_name(k) for k in cur if k not in base]
    return res


def check_files(results_csv, baseline_csv, *, update: bool = False, psnr_tol=PSNR_TOL, ssim_tol=SSIM_TOL):
    """(CheckResult or None, message).  With `update`, the baseline becomes the results (atomically).

    ``update`` refuses a results file with no rows, and one that lacks rows of
    an existing baseline (a partial run would silently shrink it).
    """
    psnr_tol = _tolerance("--psnr-tol", psnr_tol)
    ssim_tol = _tolerance("--ssim-tol", ssim_tol)
    results = read_results(results_csv)
    baseline_csv = Path(baseline_csv)
    if update:
        return None, _update(results, results_csv, baseline_csv)
    if not baseline_csv.is_file():
        raise FileNotFoundError(f"baseline {baseline_csv} does not exist (create it with --update)")
    baseline = read_results(baseline_csv)
    res = compare(results, baseline, psnr_tol=psnr_tol, ssim_tol=ssim_tol,
                  sources=(f"results {results_csv}", f"baseline {baseline_csv}"))
    return res, res.report()


def _update(results, results_csv, baseline_csv: Path) -> str:
    """Replace `baseline_csv` by `results` unless they are empty or lack baseline rows."""
    refuse = f"refusing to replace baseline {baseline_csv}"
    if len(results) == 0:
        raise ValueError(f"results {results_csv} has no rows; {refuse} with an empty one")
    bad = out_of_range_rows(results)
    if bad:
        more = f" (and {len(bad) - 1} more)" if len(bad) > 1 else ""
        raise ValueError(f"results {results_csv}: {bad[0]}{more}; {refuse} with scores no metric gives")
    if baseline_csv.exists():
        old_rows, matched = _same_focus_key(read_results(baseline_csv), results)
        cur = _index(matched, f"results {results_csv}")
        old = {_key(r, f"baseline {baseline_csv}"): None for _, r in old_rows.iterrows()}
        lacking = [k for k in old if k not in cur]
        if lacking:
            shown = "; ".join(_name(k) for k in lacking[:3]) + ("; ..." if len(lacking) > 3 else "")
            raise ValueError(
                f"results {results_csv} lack {len(lacking)} of the baseline's {len(old)} rows ({shown}); {refuse} "
                "with a partial run: run the whole suite, or delete the baseline to start a new one"
            )
    write_results(results, baseline_csv)
    return f"baseline {baseline_csv} updated from {results_csv} ({len(results)} rows)"
