"""Results files: the rows of a run (``results.csv``), written and read in one place.

On disk, **long form**: one row per (suite, preset, scene, method, alpha_s,
disparity, reference) and metric, with the metric's id in ``metric``, its
score in ``value`` and the pixels it was computed over in ``pixels`` (a
region's size; NaN value = not scored there), then the case's
:data:`EXTRA_COLUMNS` (status, error, timing, protocol numbers, versions,
machine) repeated on each of its rows.  Metric ids and their meaning come
from :mod:`lfbench.evaluate.metric_registry` (``lfbench metrics``).

In memory, what tables, plots, claims and ``lfbench check`` compute on is
the **wide** view of the same rows (:func:`to_wide`): one row per case and
reference, a column per metric id (``psnr``, ``ssim``, ...) and
``<id>_pixels`` beside it.  :func:`read_results` reads either form: a wide
``results.csv`` of lfbench before 0.2 (columns ``psnr``, ``ssim``,
``max_error`` and no ``metric``) is read as it is, and :func:`write_results`
writes it back in long form.

``lens`` is the case's lens on the full grid (:meth:`lfbench.core.lens.Lens.label`: ``"paper"``, or its aperture
shape, tilt and viewpoint) and ``aperture_full`` its rho_A in full-grid view steps; a file written before the
``lens`` column is read with ``"paper"`` there (:func:`with_lens`).  Groups of other lenses carry their own
``preset`` label, so :data:`KEY` tells their rows apart.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from lfbench.core.atomic import atomic_file

COLUMNS = ["suite", "preset", "scene", "method", "alpha_s", "disparity", "reference", "focus", "psnr", "ssim", "seconds"]
EXTRA_COLUMNS = [
    "status", "error", "warnings", "seconds_spread", "prepare_seconds", "render_seconds", "repeats", "params",
    "aperture", "focus_full", "aperture_full", "focus_midpoint", "crop", "grid", "size",
    "render_preset", "camera_blur", "category", "transport", "max_depth", "sensor_noise", "lens", "floor_db", "d_min",
    "d_max",
    "d_range_source", "method_range_source", "estimator", "estimate_seconds", "est_mse100", "est_badpix_007", "est_badpix_003", "est_badpix_001", "scene_key", "case_key", "lfbench_version", "commit", "machine", "threads",
]
LONG_COLUMNS = ["metric", "value", "pixels"]
#: Metrics of a wide results file written before the long form (no ``<id>_pixels`` columns).
LEGACY_METRICS = ("psnr", "ssim", "max_error")
PIXELS = "_pixels"


KEY = ["suite", "preset", "scene", "method", "alpha_s", "disparity", "reference", "focus"]
"""What identifies a row: two rows with the same key are the same measurement twice.  ``focus`` is d_F (px per
view step of the grid the method saw): a suite may score a scene at several focal planes (``focus = "near"``,
``"middle"``, ``"far"`` groups).  A file written before it had the column is read with focus NaN, one plane."""


def with_focus(df):
    """``df``, with a ``focus`` column of NaN (one focal plane per case) inserted after ``reference`` when it has
    none: a frame written before focus was part of :data:`KEY`."""
    if "focus" in df.columns:
        return df
    df = df.copy()
    at = list(df.columns).index("reference") + 1 if "reference" in df.columns else len(df.columns)
    df.insert(at, "focus", np.nan)
    return df


def with_lens(df):
    """``df``, with a ``lens`` column of ``"paper"`` (the paper's lens) when it has none: a frame written before
    lenses were part of the protocol."""
    if "lens" in df.columns:
        return df
    df = df.copy()
    df["lens"] = "paper"
    return df


def check_unique(df, what) -> None:
    """Refuse rows that repeat a key (a CSV holding two copies of a case would be averaged or picked silently)."""
    df = with_focus(df)
    missing = [c for c in KEY if c not in df.columns]
    if missing:
        raise ValueError(f"{what}: lacks the columns {missing}")
    dup = df[df.duplicated(KEY, keep=False)]
    if len(dup):
        groups = dup.groupby(KEY, sort=False, dropna=False).size()
        key, n = groups.index[0], int(groups.iloc[0])
        name = " ".join(f"{k}={v}" for k, v in zip(KEY, key))
        more = f" (and {len(groups) - 1} more repeated keys)" if len(groups) > 1 else ""
        count = "two" if n == 2 else str(n)
        raise ValueError(f"{what} has {count} rows for {name}{more}; each case must appear once")


def rows_from_record(rec: dict, references) -> list[dict]:
    """The wide rows (one per reference) of a case record; every metric's value and pixel count as columns."""
    base = {k: rec.get(k) for k in COLUMNS if k in rec}
    extra = {k: rec.get(k) for k in EXTRA_COLUMNS if k in rec}
    extra["params"] = json.dumps(rec.get("params", {}), sort_keys=True)
    extra["warnings"] = " | ".join(rec.get("warnings") or [])
    extra["case_key"] = rec.get("key")
    extra.setdefault("lens", "paper")  # a record made before lenses: the paper's
    rows = []
    for ref in references:
        row = {**base, **extra, "reference": ref, "psnr": math.nan, "ssim": math.nan,
               "floor_db": (rec.get("floors") or {}).get(ref, math.nan)}
        row.setdefault("seconds", math.nan)
        if rec.get("status") == "ok":
            s = rec.get("scores", {}).get(ref, {"status": "skipped", "error": f"reference {ref!r} was not scored"})
            if s["status"] == "ok":
                if "metrics" in s:
                    for name, m in s["metrics"].items():
                        row[name] = m["value"]
                        row[name + PIXELS] = m["pixels"]
                else:  # a record from before the metric registry
                    row.update({k: s.get(k, math.nan) for k in LEGACY_METRICS})
            else:
                row.update(status="skipped", error=s["error"])
        else:
            row["seconds"] = math.nan
        rows.append(row)
    return rows


def metric_columns(df) -> list[str]:
    """The metric ids of a wide frame, in column order: psnr, ssim, then every column with ``<id>_pixels``."""
    cols = list(df.columns)
    named = [c for c in cols if c + PIXELS in df.columns]
    legacy = [c for c in LEGACY_METRICS if c in df.columns and c not in named]
    return [c for c in cols if c in ("psnr", "ssim") or c in named or c in legacy]


def wide_frame(rows: list[dict]):
    """A wide DataFrame in the canonical column order: COLUMNS, the other metrics and their pixels, EXTRA."""
    import pandas as pd

    df = pd.DataFrame(rows)
    for c in COLUMNS:
        if c not in df.columns:
            df[c] = math.nan
    metric = [c for c in metric_columns(df) if c not in COLUMNS]
    pixels = [c for c in df.columns if c.endswith(PIXELS)]
    rest = [c for c in EXTRA_COLUMNS if c in df.columns]
    other = [c for c in df.columns if c not in set(COLUMNS) | set(metric) | set(pixels) | set(rest)]
    return df[COLUMNS + metric + pixels + rest + other]


def to_long(df):
    """The long form of a wide frame: one row per case, reference and metric (see module docstring)."""
    import pandas as pd

    names = metric_columns(df)
    df = with_focus(df)
    keep = [c for c in df.columns if c not in names and not c.endswith(PIXELS)]
    parts = []
    for name in names:
        part = df[keep].copy()
        part.insert(len(KEY), "metric", name)
        part.insert(len(KEY) + 1, "value", df[name].to_numpy(dtype=float))
        pix = df[name + PIXELS] if name + PIXELS in df.columns else pd.Series(np.nan, index=df.index)
        part.insert(len(KEY) + 2, "pixels", pix.to_numpy(dtype=float))
        parts.append(part)
    if not parts:
        raise ValueError("results have no metric columns (psnr, ssim, ...)")
    out = pd.concat(parts, ignore_index=True)
    order = {n: i for i, n in enumerate(names)}
    out["_case"] = np.tile(np.arange(len(df)), len(names))
    out["_metric"] = out["metric"].map(order)
    return out.sort_values(["_case", "_metric"], kind="stable").drop(columns=["_case", "_metric"]).reset_index(drop=True)


def to_wide(long):
    """The wide view of a long frame: one row per case and reference, a column per metric (and its pixels)."""
    long = with_focus(long)
    missing = [c for c in KEY + LONG_COLUMNS if c not in long.columns]
    if missing:
        raise ValueError(f"long-form results lack the columns {missing}")
    names = list(dict.fromkeys(long["metric"].astype(str)))
    first = long.drop_duplicates(KEY, keep="first")
    rest = [c for c in long.columns if c not in KEY + LONG_COLUMNS]
    wide = first[KEY + rest].set_index(KEY)
    idx = long.set_index(KEY + ["metric"])
    if idx.index.duplicated().any():
        k = idx.index[idx.index.duplicated()][0]
        raise ValueError("results have two rows for " + " ".join(f"{n}={v}" for n, v in zip(KEY + ["metric"], k)))
    values = idx["value"].unstack("metric")
    pixels = idx["pixels"].unstack("metric")
    for name in names:
        wide[name] = values[name].reindex(wide.index)
    for name in names:
        wide[name + PIXELS] = pixels[name].reindex(wide.index)
    return wide_frame(wide.reset_index().to_dict("records"))


#: A PSNR within this many dB of its reference's noise floor (``floor_db``) is saturated: it measures the
#: reference's Monte-Carlo noise more than the method, so tables mark it and claims leave it out.
SATURATION_DB = 3.0


def saturated_psnr(psnr, floor_db):
    """Boolean Series: each PSNR at or above its ``floor_db - SATURATION_DB`` (False where either is unknown)."""
    import pandas as pd

    floor = pd.to_numeric(floor_db, errors="coerce")
    return (pd.to_numeric(psnr, errors="coerce") >= floor - SATURATION_DB) & floor.notna()


def saturated(df):
    """:func:`saturated_psnr` over the rows of a wide frame (all False in files written before ``floor_db``)."""
    import pandas as pd

    if "floor_db" not in df.columns or "psnr" not in df.columns:
        return pd.Series(False, index=df.index)
    return saturated_psnr(df["psnr"], df["floor_db"])


def floor_summary(df) -> str | None:
    """'median X dB (a-b)' of the references' noise floors of a frame's rows, None when unknown."""
    import pandas as pd

    if "floor_db" not in df.columns:
        return None
    f = pd.to_numeric(df.drop_duplicates(["scene", "reference"] + (["focus"] if "focus" in df.columns else []))
                      ["floor_db"], errors="coerce").dropna()
    if not len(f):
        return None
    return f"median {f.median():.1f} dB ({f.min():.1f}-{f.max():.1f})"


def camera_blurs(df) -> list[float]:
    """The distinct camera blurs (px) of results rows, sorted; none when the column is absent or empty."""
    if "camera_blur" not in df.columns:
        return []
    return sorted(float(b) for b in df["camera_blur"].dropna().unique())


def write_csv(df, path: Path) -> None:
    """Write any frame as CSV, atomically (bench tables; results go through :func:`write_results`)."""
    with atomic_file(path, "w", newline="") as f:
        df.to_csv(f, index=False, float_format="%.6g")


def write_results(df, path: Path) -> None:
    """Write a wide results frame as the long-form ``results.csv`` (atomically)."""
    write_csv(to_long(df), path)


def read_results(path: str | Path):
    """Read a results.csv (long form, or the wide form of lfbench < 0.2) as the wide view, checking columns."""
    import pandas as pd

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"results file {path} does not exist")
    try:
        df = pd.read_csv(path, keep_default_na=True, low_memory=False)
    except Exception as e:
        raise ValueError(f"{path}: cannot read as CSV: {e}") from None
    df = with_focus(df)
    if "metric" in df.columns:
        missing = [c for c in KEY + LONG_COLUMNS if c not in df.columns]
        if missing:
            raise ValueError(f"{path}: not an lfbench results file; a long-form file needs the columns {missing}")
        try:
            df = to_wide(df)
        except ValueError as e:
            raise ValueError(f"{path}: {e}") from None
    missing = [c for c in COLUMNS if c not in df.columns]
    if missing:
        raise ValueError(f"{path}: not an lfbench results file; missing columns {missing} "
                         "(long form: metric, value, pixels per row; wide form: psnr, ssim columns)")
    if "status" not in df.columns:
        df["status"] = np.where(df["psnr"].notna(), "ok", "skipped")
    df["status"] = df["status"].fillna("ok")
    return with_lens(df)
