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
    assert "Table 3 (published" in md and "| Ours | 0.53 | 0.79 |" in md  # its hci columns alone
    assert "Processing time" in md
    tex = (tmp_path / "tables.tex").read_text()
    assert r"\textbf{40.00}" in tex and r"\begin{tabular}" in tex and "x" in tex
    assert "Table 3 (published" in tex and "Ours & 0.53 & 0.79" in tex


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
    assert "## Warnings" in md and "1 of the 2 cases raised a warning (`fdl` 1 of 2)" in md
    assert "| FocusOutsideRangeWarning: focus d_F=9 lies outside | 1 | fdl | 2 | none | A |" in md


def warned_cases():
    """Cases of two presets (the same scene name in both) at two alpha_s, two references a case; who warned:

    * "deg": fdl (none) at alpha_s 4 on scenes s1, s2 of hci and s1 of wide; fdl_tuned (gt) at 4 on hci s1;
    * "far s1": sibr and spatio_angular (estimated) at 4 on hci s1, and sibr (gt) at 2 on hci s1, beside "deg".
    """
    raised = {("hci", "s1", "fdl", 4, "none"): "deg", ("hci", "s2", "fdl", 4, "none"): "deg",
              ("wide", "s1", "fdl", 4, "none"): "deg", ("hci", "s1", "fdl_tuned", 4, "gt"): "deg",
              ("hci", "s1", "sibr", 4, "estimated"): "far s1", ("hci", "s1", "spatio_angular", 4, "estimated"): "far s1",
              ("hci", "s1", "sibr", 2, "gt"): "far s1 | deg"}
    rows = []
    for preset in ("hci", "wide"):
        for scene in ("s1", "s2"):
            for m, d in (("fdl", "none"), ("fdl_tuned", "gt"), ("sibr", "gt"), ("sibr", "estimated"),
                         ("spatio_angular", "estimated")):
                for a in (2, 4):
                    for ref in ("thin_lens", "dense_sas"):
                        rows.append({"suite": "t", "preset": preset, "scene": scene, "method": m, "alpha_s": a,
                                     "disparity": d, "reference": ref, "psnr": 30.0, "ssim": 0.9, "seconds": 0.1,
                                     "status": "ok", "warnings": raised.get((preset, scene, m, a, d), ""),
                                     "case_key": f"{preset}-{scene}-{m}-{d}-{a}"})
    return pd.DataFrame(rows)


def test_each_warning_names_the_cases_it_came_from():
    got = [(e["message"], e["methods"], e["alpha_s"], e["disparity"], e["scenes"])
           for e in tables.warning_cases(warned_cases())]
    assert got == [("deg", ("sibr",), 2, "gt", ["s1 (hci)"]),
                   ("deg", ("fdl_tuned",), 4, "gt", ["s1 (hci)"]),
                   ("deg", ("fdl",), 4, "none", ["s1 (hci)", "s1 (wide)", "s2 (hci)"]),
                   ("far s1", ("sibr",), 2, "gt", ["s1 (hci)"]),
                   ("far s1", ("sibr", "spatio_angular"), 4, "estimated", ["s1 (hci)"])]
    lines = tables.warning_lines(warned_cases())
    assert "7 of the 40 cases raised a warning (`fdl` 3 of 8, `fdl_tuned` 1 of 8, `sibr` 2 of 16, " \
           "`spatio_angular` 1 of 8)." in lines[2]
    assert "| deg | 3 | fdl | 4 | none | s1 (hci), s1 (wide), s2 (hci) |" in lines
    assert "| far s1 | 2 | sibr, spatio_angular | 4 | estimated | s1 (hci) |" in lines
    # one preset: scenes without it
    one = tables.warning_cases(warned_cases().query("preset == 'hci'"))
    assert one[2]["scenes"] == ["s1", "s2"] and one[2]["methods"] == ("fdl",)


def own_light_fields(reason="no thin-lens reference at d_F={f}, rho_A=4 in the light field"):
    """A suite over two saved light fields: dense_sas scored, thin_lens missing for every row."""
    rows = []
    for k, scene in enumerate(("mine:a", "mine:b")):
        for m, d in (("sas", "none"), ("spatio_angular", "estimated")):
            for ref in ("dense_sas", "thin_lens"):
                scored = ref == "dense_sas"
                rows.append({"suite": "mine", "preset": "own", "scene": scene, "method": m, "alpha_s": 2,
                             "disparity": d, "reference": ref, "psnr": 30.0 + k if scored else math.nan,
                             "ssim": 0.9 if scored else math.nan, "seconds": 0.1, "max_error": 0.2 if scored else math.nan,
                             "status": "ok" if scored else "skipped", "error": "" if scored else reason.format(f=k + 0.5),
                             "case_key": f"{scene}-{m}"})
    return pd.DataFrame(rows)


def test_a_reference_missing_for_every_row_is_one_line_not_a_table(tmp_path):
    df = own_light_fields()
    tables.write_tables(df, tmp_path)
    md = (tmp_path / "tables.md").read_text()
    assert "## own: PSNR / SSIM against `dense_sas`" in md
    assert "against `thin_lens` (" not in md and "| x |" not in md and "### against `thin_lens`" not in md
    line = ("own: no table against `thin_lens`: the reference is missing, all 4 rows of the 2 scenes were skipped: "
            "no thin-lens reference at d_F=0.5, rho_A=4 in the light field (mine:a); no thin-lens reference at "
            "d_F=1.5, rho_A=4 in the light field (mine:b).")
    assert line in md.splitlines()
    assert f"% {line}" in (tmp_path / "tables.tex").read_text().splitlines()
    assert tables.missing_reference(df, "own", "dense_sas") is None
    one = tables.missing_reference(own_light_fields("no thin-lens reference"), "own", "thin_lens")
    assert one.endswith("were skipped: no thin-lens reference (mine:a, mine:b).")


def test_a_reference_with_one_score_keeps_its_table():
    df = own_light_fields()
    first = df.index[df["reference"] == "thin_lens"][0]
    df.loc[first, ["psnr", "ssim", "status"]] = [25.0, 0.8, "ok"]
    assert tables.missing_reference(df, "own", "thin_lens") is None


def stanford_and_glossy():
    rows = []
    for preset in ("stanford", "glossy"):
        for m, d in (("sas", "none"), ("spatio_angular", "gt")):
            for scene in ("A", "B"):
                rows.append({"suite": "t", "preset": preset, "scene": scene, "method": m, "alpha_s": 4, "disparity": d,
                             "reference": "thin_lens", "psnr": 30.0, "ssim": 0.9, "seconds": 0.1, "status": "ok",
                             "case_key": f"{preset}{m}{scene}"})
    return pd.DataFrame(rows)


def test_published_tables_appear_only_under_the_presets_they_describe(tmp_path):
    df = stanford_and_glossy()
    tables.write_tables(df[df["preset"] == "glossy"], tmp_path)
    md = (tmp_path / "tables.md").read_text()
    assert "## glossy: PSNR / SSIM" in md and "Processing time" in md
    assert "published" not in md and "Table 1" not in md and "Table 3 (" not in md
    assert "published" not in (tmp_path / "tables.tex").read_text()
    tables.write_tables(df, tmp_path)
    md = (tmp_path / "tables.md").read_text()
    assert "Table 2 (published" in md and "Table 1 (published" not in md
    assert "| Method (published) | stanford alpha_s = 2 | stanford alpha_s = 4 | stanford alpha_s = 8 |" in md
    assert "| Ours | 17.33 | 17.72 | 22.15 |" in md and "hci alpha_s" not in md
    assert published.PUBLISHED_PRESETS == ("hci", "stanford")
    assert published.published_times(["glossy", "hci-blur0"]) is None
    assert published.published_scores("hci-blur0") is None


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
