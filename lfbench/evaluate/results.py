"""Results files: the long-format rows of a run (``results.csv``), written and read in one place.

One row per (suite, preset, scene, method, alpha_s, disparity, reference),
the leading :data:`COLUMNS` in this order, then :data:`EXTRA_COLUMNS`
(status, error, timing spread, protocol numbers, versions, machine).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from lfbench.core.atomic import atomic_file

COLUMNS = ["suite", "preset", "scene", "method", "alpha_s", "disparity", "reference", "psnr", "ssim", "seconds"]
EXTRA_COLUMNS = [
    "status", "error", "max_error", "warnings", "seconds_spread", "prepare_seconds", "render_seconds", "repeats", "params",
    "focus", "aperture", "focus_full", "aperture_full", "focus_midpoint", "crop", "grid", "size",
    "render_preset", "camera_blur", "d_min", "d_max", "estimator", "estimate_seconds", "est_mse100", "est_badpix_007",
    "est_badpix_003", "est_badpix_001", "scene_key", "case_key", "lfbench_version", "commit", "machine", "threads",
]


KEY = ["suite", "preset", "scene", "method", "alpha_s", "disparity", "reference"]
"""What identifies a row: two rows with the same key are the same measurement twice."""


def check_unique(df, what) -> None:
    """Refuse rows that repeat a key (a CSV holding two copies of a case would be averaged or picked silently)."""
    missing = [c for c in KEY if c not in df.columns]
    if missing:
        raise ValueError(f"{what}: lacks the columns {missing}")
    dup = df[df.duplicated(KEY, keep=False)]
    if len(dup):
        groups = dup.groupby(KEY, sort=False).size()
        key, n = groups.index[0], int(groups.iloc[0])
        name = " ".join(f"{k}={v}" for k, v in zip(KEY, key))
        more = f" (and {len(groups) - 1} more repeated keys)" if len(groups) > 1 else ""
        count = "two" if n == 2 else str(n)
        raise ValueError(f"{what} has {count} rows for {name}{more}; each case must appear once")


def rows_from_record(rec: dict, references) -> list[dict]:
    base = {k: rec.get(k) for k in COLUMNS if k in rec}
    extra = {k: rec.get(k) for k in EXTRA_COLUMNS if k in rec}
    extra["params"] = json.dumps(rec.get("params", {}), sort_keys=True)
    extra["warnings"] = " | ".join(rec.get("warnings") or [])
    extra["case_key"] = rec.get("key")
    rows = []
    for ref in references:
        row = {**base, **extra, "reference": ref, "psnr": math.nan, "ssim": math.nan}
        row.setdefault("seconds", math.nan)
        if rec.get("status") == "ok":
            s = rec.get("scores", {}).get(ref, {"status": "skipped", "error": f"reference {ref!r} was not scored"})
            if s["status"] == "ok":
                row.update(psnr=s["psnr"], ssim=s["ssim"], max_error=s.get("max_error", math.nan))
            else:
                row.update(status="skipped", error=s["error"])
        else:
            row["seconds"] = math.nan
        rows.append(row)
    return rows


def camera_blurs(df) -> list[float]:
    """The distinct camera blurs (px) of results rows, sorted; none when the column is absent or empty."""
    if "camera_blur" not in df.columns:
        return []
    return sorted(float(b) for b in df["camera_blur"].dropna().unique())


def write_csv(df, path: Path) -> None:
    with atomic_file(path, "w", newline="") as f:
        df.to_csv(f, index=False, float_format="%.6g")


def read_results(path: str | Path):
    """Read a results.csv, checking the required columns."""
    import pandas as pd

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"results file {path} does not exist")
    try:
        df = pd.read_csv(path, keep_default_na=True)
    except Exception as e:
        raise ValueError(f"{path}: cannot read as CSV: {e}") from None
    missing = [c for c in COLUMNS if c not in df.columns]
    if missing:
        raise ValueError(f"{path}: not an lfbench results file; missing columns {missing}")
    if "status" not in df.columns:
        df["status"] = np.where(df["psnr"].notna(), "ok", "skipped")
    df["status"] = df["status"].fillna("ok")
    return df
