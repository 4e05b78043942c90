"""Paper-style tables from a hand-made results table: means, best/second marks, 'x', published rows."""

import math

import pandas as pd

from lfbench.report import published, tables


def hand_made():
    """Two scenes; per (method, alpha) PSNR chosen so that the ranking is known by construction."""
    rows = []
    psnr = {  # method: {alpha: (scene A, scene B)} -> means sas 40/30, fdl 38/31, sa 39/33, sibr 35/skipped
        ("sas", "none"): {2: (41, 39), 4: (31, 29)},
        ("fdl", "none"): {2: (38, 38), 4: (32, 30)},
        ("spatio_angular", "gt"): {2: (40, 38), 4: (34, 32)},
        ("sibr", "gt"): {2: (35, 35), 4: None},
    }
    for (m, d), by_alpha in psnr.items():
        for a, vals in by_alpha.items():
            for k, scene in enumerate(("A", "B")):
                ok = vals is not None
                rows.append({"suite": "t", "preset": "hci", "scene": scene, "method": m, "alpha_s": a, "disparity": d,
                             "reference": "thin_lens", "psnr": vals[k] if ok else math.nan,
                             "ssim": (0.9 + vals[k] / 1000) if ok else math.nan, "seconds": 0.1 * (1 + k) if ok else math.nan,
                             "status": "ok" if ok else "skipped", "case_key": f"{m}{a}{scene}"})
    return pd.DataFrame(rows)


def test_means_and_marks():
    t = tables.score_table(hand_made(), "hci", "thin_lens")
    cells = dict(t["rows"])
    assert cells["SAS"][2]["psnr"] == 40 and cells["Ours (lfbench) - GT"][4]["psnr"] == 33
    assert cells["SIBR - GT"][4]["state"] == "x"
    md = "\n".join("|".join(r) for r in tables._marked(t, lambda v: f"{v:.2f}", lambda v: f"{v:.3f}",
                                                         lambda s: f"**{s}**", lambda s: f"*{s}*"))
    # alpha 2: sas 40 best, ours 39 second; alpha 4: ours 33 best, fdl 31 second, sas 30 unmarked
    assert "SAS|**40.00** / **0.940**" in md
    assert "Ours (lfbench) - GT|*39.00* / *0.939*|**33.00** / **0.933**" in md
    assert "FDL|38.00 / 0.938|*31.00* / *0.931*" in md
    assert "SIBR - GT|35.00 / 0.935|x" in md


def test_ranks_ties_and_nan():
    assert tables.ranks([1.0, 3.0, 3.0, 2.0, None, math.nan]) == [None, 0, 0, 1, None, None]


def test_write_tables_has_every_method_and_the_published_numbers(tmp_path):
    tables.write_tables(hand_made(), tmp_path)
    md = (tmp_path / "tables.md").read_text()
    for label in ("SAS", "FDL", "Ours (lfbench) - GT", "SIBR - GT"):
        assert f"| {label} |" in md
    assert "Table 1 (published" in md and "47.23 / 0.997" in md and "39.84 / 0.991" in md
    assert "Table 3 (published" in md and "17.33" in md
    assert "Processing time" in md
    tex = (tmp_path / "tables.tex").read_text()
    assert r"\textbf{40.00}" in tex and r"\begin{tabular}" in tex and "x" in tex
    assert "Table 3 (published" in tex and "17.33" in tex


def test_published_transcription():
    """Spot checks against /work/shared/paper.md Tables 1-3 (typed twice, compared)."""
    hci = dict(published.PUBLISHED["hci"]["rows"])
    assert hci["Ours - GT"] == {2: (42.64, 0.995), 4: (39.84, 0.991)}
    assert hci["SLFR - GT"][2] is None and hci["SIBR"][4] == (33.92, 0.970)
    st = dict(published.PUBLISHED["stanford"]["rows"])
    assert st["Ours w/ MS"][8] == (31.20, 0.961) and st["FDL"][2] == (42.40, 0.986)
    times = dict(published.PUBLISHED_TIMES["rows"])
    assert times["SIBR"] == [0.46, 0.31, 5.66, 3.74, 3.22] and times["SLFR"][0] is None


def test_duplicate_rows_are_refused_not_averaged(tmp_path):
    import pytest

    from lfbench.report import build_reports

    df = pd.DataFrame([{"suite": "t", "preset": "hci", "scene": "A", "method": "sas", "alpha_s": 2, "disparity": "none",
                        "reference": "thin_lens", "psnr": p, "ssim": 0.9, "seconds": 0.1, "status": "ok"} for p in (30.0, 40.0)])
    with pytest.raises(ValueError, match="results has two rows for suite=t preset=hci scene=A method=sas"):
        build_reports(df, tmp_path)
    assert not (tmp_path / "tables.md").exists()


def test_warnings_are_counted_in_the_tables(tmp_path):
    rows = []
    for scene, w in (("A", "FocusOutsideRangeWarning: focus d_F=9 lies outside"), ("B", "")):
        rows.append({"suite": "t", "preset": "hci", "scene": scene, "method": "fdl", "alpha_s": 2, "disparity": "none",
                     "reference": "thin_lens", "psnr": 30.0, "ssim": 0.9, "seconds": 0.1, "status": "ok",
                     "warnings": w, "case_key": scene})
    tables.write_tables(pd.DataFrame(rows), tmp_path)
    md = (tmp_path / "tables.md").read_text()
    assert "## Warnings" in md and "| fdl | 1 of 2 | FocusOutsideRangeWarning: focus d_F=9 lies outside |" in md


def test_time_columns_are_ordered_by_preset_rank_then_alpha_then_name():
    """hci, stanford, then any other preset by alpha_s and name: the same order whatever the rows' order."""
    rows = [{"preset": p, "scene": "s", "method": "sas", "alpha_s": a, "disparity": "none", "seconds": 0.1,
             "status": "ok"} for p, a in [("wide", 4), ("focus_far", 2), ("stanford", 2), ("wide", 2), ("hci", 4)]]
    for order in (rows, rows[::-1]):
        cols = tables.time_table(pd.DataFrame(order))["columns"]
        assert cols == [("hci", 4), ("stanford", 2), ("focus_far", 2), ("wide", 2), ("wide", 4)]


def test_a_psnr_with_three_scenes_or_more_carries_its_intervals_half_width():
    """Five scenes: the cell's +- is half the width of scipy's BCa interval of the mean (the fixed seed);
    the two-scene table above has none."""
    import numpy as np
    from scipy import stats as st

    vals = [38.0, 41.5, 40.0, 36.5, 44.0]
    rows = [{"suite": "t", "preset": "hci", "scene": f"s{k}", "method": "sas", "alpha_s": 2, "disparity": "none",
             "reference": "thin_lens", "psnr": v, "ssim": 0.95, "seconds": 0.1, "status": "ok", "case_key": f"k{k}"}
            for k, v in enumerate(vals)]
    t = tables.score_table(pd.DataFrame(rows), "hci", "thin_lens")
    ci = st.bootstrap((np.array(vals),), np.mean, n_resamples=tables.TABLE_STATS.n_resamples, method="BCa",
                      rng=np.random.default_rng(tables.TABLE_STATS.seed)).confidence_interval
    hw = (ci.high - ci.low) / 2
    assert abs(dict(t["rows"])["SAS"][2]["psnr_hw"] - hw) < 1e-9 and 1.0 < hw < 5.0
    md = "|".join(tables._marked(t, lambda v: f"{v:.2f}", lambda v: f"{v:.3f}", str, str)[0])
    assert md == f"SAS|40.00 ± {hw:.1f} / 0.950"
    two = tables.score_table(hand_made(), "hci", "thin_lens")
    assert all(math.isnan(c.get("psnr_hw", math.nan)) for _, cells in two["rows"] for c in cells.values())
