"""The paper's published numbers (Alain & Smolic 2021, Tables 1-3) and its row labels.

Transcribed from /work/shared/paper.md.  The tables, the claims and the
speed benchmark's report print them beside ours.
"""

from __future__ import annotations

PSNR_CAP_DB = 99.0  # an identical image (PSNR = inf) counts as 99 dB in every mean, plot and claim

# Our method names -> the paper's row labels.
# "Ours (paper)" is the filter as printed (spatio_angular_paper); "Ours (lfbench)" the improved one (README).
PAPER_NAMES = {"sas": "SAS", "fdl": "FDL", "fdl_tuned": "FDL (tuned)", "slfr": "SLFR", "slfr_gt": "SLFR", "sibr": "SIBR",
               "spatio_angular_paper": "Ours (paper)", "spatio_angular_paper_ms": "Ours w/ MS (paper)",
               "spatio_angular": "Ours (lfbench)", "spatio_angular_ms": "Ours w/ MS (lfbench)",
               "synth_sas": "SAS over synthesised views", "sibr_paper": "SIBR (paper)",
               "sibr_scatter": "SIBR scatter (BokehMe)", "spatio_angular_pyramid": "Pyramid only (paper MS without Eq. 10)"}
METHOD_ORDER = ["sas", "synth_sas", "fdl", "fdl_tuned", "slfr", "slfr_gt", "sibr", "sibr_paper", "sibr_scatter",
                "spatio_angular_pyramid", "spatio_angular_paper", "spatio_angular_paper_ms",
                "spatio_angular", "spatio_angular_ms"]
DISPARITY_SUFFIX = {"gt": " - GT", "estimated": "", "none": ""}


def method_label(method: str) -> str:
    """The name a report shows for `method`: its paper label (:data:`PAPER_NAMES`) for a built-in, else the
    label it was registered with (``register_method(..., label="My method")``), else the name itself.

    The registry is read on first need, and only for a name outside :data:`PAPER_NAMES` (built-ins never load
    it); a method it does not hold - a results file from a plugin that cannot be imported now - or a registry
    that cannot be read falls back to the name, so a report renders every results file.  A registered label
    that repeats a paper label ("SAS") is followed by the method's name ("SAS (my_sas)"), so two rows never
    share a label.
    """
    if method in PAPER_NAMES:
        return PAPER_NAMES[method]
    label = registered_label(method)
    if label is None:
        return method
    return f"{label} ({method})" if label in PAPER_NAMES.values() else label


def registered_label(method: str) -> str | None:
    """The ``label`` `method` was registered with (:attr:`lfbench.refocusing.registry.MethodSpec.label`), or
    None: no label, not registered, or the plugins cannot be loaded (a report must not fail on it)."""
    try:
        from lfbench import METHODS

        return METHODS.get(method).label if method in METHODS else None
    except Exception:
        return None

# Transcribed from /work/shared/paper.md (Tables 1-3).  (PSNR, SSIM) or None for "x".
# Rows as the paper labels them; SLFR ([18]) has no lfbench method.
PUBLISHED = {
    "hci": {
        "title": "Table 1 (published, HCI 4D benchmark 'additional' set, 11 light fields, 9x9x512x512)",
        "alphas": [2, 4],
        "rows": [
            ("SAS", {2: (47.23, 0.997), 4: (36.14, 0.971)}),
            ("FDL", {2: (40.12, 0.977), 4: (33.81, 0.940)}),
            ("SLFR - GT", {2: None, 4: (36.14, 0.985)}),
            ("SIBR - GT", {2: (36.85, 0.984), 4: (34.08, 0.973)}),
            ("Ours - GT", {2: (42.64, 0.995), 4: (39.84, 0.991)}),
            ("Ours w/ MS - GT", {2: (41.85, 0.994), 4: (37.93, 0.988)}),
            ("SLFR", {2: None, 4: (35.03, 0.975)}),
            ("SIBR", {2: (34.80, 0.974), 4: (33.92, 0.970)}),
            ("Ours", {2: (39.39, 0.987), 4: (37.68, 0.983)}),
            ("Ours w/ MS", {2: (39.06, 0.986), 4: (36.76, 0.983)}),
        ],
    },
    "stanford": {
        "title": "Table 2 (published, Stanford gantry, 9 light fields, 17x17x1024x1024, estimated disparity)",
        "alphas": [2, 4, 8],
        "rows": [
            ("SAS", {2: (42.68, 0.988), 4: (36.13, 0.954), 8: (28.85, 0.893)}),
            ("FDL", {2: (42.40, 0.986), 4: (35.86, 0.950), 8: (28.66, 0.881)}),
            ("SLFR", {2: None, 4: None, 8: (29.36, 0.931)}),
            ("SIBR", {2: (31.64, 0.964), 4: (31.48, 0.963), 8: (29.38, 0.951)}),
            ("Ours", {2: (39.59, 0.987), 4: (38.18, 0.982), 8: (32.97, 0.964)}),
            ("Ours w/ MS", {2: (39.31, 0.986), 4: (35.01, 0.977), 8: (31.20, 0.961)}),
        ],
    },
}
# Table 3: seconds; (preset, alpha_s) columns.  FDL ran on a GPU (Matlab), the rest in C++ on CPU.
PUBLISHED_TIMES = {
    "columns": [("hci", 2), ("hci", 4), ("stanford", 2), ("stanford", 4), ("stanford", 8)],
    "rows": [
        ("SAS", [0.08, 0.05, 0.80, 0.34, 0.20]),
        ("FDL", [0.01, 0.01, 0.03, 0.02, 0.02]),
        ("SLFR", [None, 10.79, None, None, 65.35]),
        ("SIBR", [0.46, 0.31, 5.66, 3.74, 3.22]),
        ("Ours", [0.53, 0.79, 17.33, 17.72, 22.15]),
        ("Ours w/ MS", [0.36, 0.21, 3.99, 1.58, 0.85]),
    ],
}


#: The presets the paper's tables describe: Table 1 the HCI set (preset ``hci``), Table 2 the Stanford gantry
#: (``stanford``), Table 3's columns (preset, alpha_s) the same two.  A report prints a published table only
#: beside the rows of the preset it describes.
PUBLISHED_PRESETS = tuple(PUBLISHED)


def published_scores(preset: str) -> dict | None:
    """The paper's table of `preset` (:data:`PUBLISHED`: title, alphas, rows), or None for a preset it has none of
    (``glossy``, ``hci-blur0``, a user's own light fields: other scenes than the table's)."""
    return PUBLISHED.get(preset)


def published_times(presets) -> dict | None:
    """Table 3 (:data:`PUBLISHED_TIMES`) with only its columns of `presets`, or None when it has none of them."""
    keep = [i for i, (p, _) in enumerate(PUBLISHED_TIMES["columns"]) if p in set(presets)]
    if not keep:
        return None
    return {"columns": [PUBLISHED_TIMES["columns"][i] for i in keep],
            "rows": [(label, [vals[i] for i in keep]) for label, vals in PUBLISHED_TIMES["rows"]]}


def capped_psnr(values):
    """PSNR values (a pandas Series) with inf replaced by :data:`PSNR_CAP_DB`, so that means stay finite."""
    import numpy as np

    return values.replace(np.inf, PSNR_CAP_DB)
