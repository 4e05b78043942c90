"""Claims on hand-made results: the paper's own numbers pass on their means, verdicts over scenes need an interval
on the claimed side, and FAIL / INCONCLUSIVE / MISSING are reported with numbers."""

import math

import numpy as np
import pandas as pd

from lfbench.report.claims import MARGIN, PSNR_MARGIN_DB, evaluate, render_claims
from lfbench.report.published import PAPER_NAMES, PUBLISHED, PUBLISHED_TIMES

# The paper's "Ours" rows are its own (printed) filter: lfbench's spatio_angular_paper variant.
LABEL_TO_METHOD = {"SAS": "sas", "FDL": "fdl", "SLFR": "slfr", "SIBR": "sibr",
                   "Ours": "spatio_angular_paper", "Ours w/ MS": "spatio_angular_paper_ms"}
assert set(LABEL_TO_METHOD.values()) <= set(PAPER_NAMES)


def published_rows(scene="paper"):
    """The paper's Tables 1-3 as results rows (one 'scene' per preset, reference dense_sas as in the paper)."""
    times = {}
    for label, vals in PUBLISHED_TIMES["rows"]:
        for (preset, a), v in zip(PUBLISHED_TIMES["columns"], vals):
            times[(preset, a, label)] = v
    out = []
    for preset, table in PUBLISHED.items():
        for label, cells in table["rows"]:
            base = label.replace(" - GT", "")
            method = LABEL_TO_METHOD[base]
            disparity = "none" if method in ("sas", "fdl") else ("gt" if label.endswith(" - GT") else "estimated")
            for a, cell in cells.items():
                if cell is None:
                    continue
                t = times.get((preset, a, base))
                out.append({"suite": "paper", "preset": preset, "scene": scene, "method": method, "alpha_s": a,
                            "disparity": disparity, "reference": "dense_sas", "psnr": cell[0], "ssim": cell[1],
                            "seconds": math.nan if t is None else t, "status": "ok"})
    return pd.DataFrame(out)


def by_id(claims, variant="paper", field="status"):
    out = {}
    for c in claims:
        if c.variant == variant:
            out.setdefault(c.id, []).append(getattr(c, field))
    return out


def means_of(claims, variant="paper"):
    return by_id(claims, variant, "on_means")


def test_the_papers_own_numbers_pass_every_claim():
    """On their means: the tables give one number per method, so no interval, and over scenes INCONCLUSIVE."""
    claims = evaluate(published_rows())
    s = means_of(claims)
    assert set(s) == {"sparsest", "sparsest_estimated", "estimated_decrease", "ssim_second", "sas_dense", "ms_quality",
                      "ms_faster", "between"}
    bad = [(c.id, c.scope, c.on_means) for c in claims if c.variant == "paper" and c.on_means != "PASS"]
    # The one exception is the paper's own: "a clear decrease for all disparity dependant methods" with estimates,
    # but Table 1 has SIBR at alpha_s 4 fall by 0.16 dB (34.08 -> 33.92), inside the 5 % margin (0.21 dB).
    assert bad == [("estimated_decrease", "hci, alpha_s=4, dense_sas", "FAIL")]
    (sibr,) = [c.detail for c in claims if c.variant == "paper" and c.scope == "hci, alpha_s=4, dense_sas"
               and c.id == "estimated_decrease"]
    assert "sibr (gt) - sibr (estimated) +0.16 dB" in sibr
    assert {c.status for c in claims if c.variant == "paper"} == {"INCONCLUSIVE"}  # n = 1: no interval
    assert set(by_id(claims, "lfbench")["sparsest"]) == {"MISSING"}  # the fixture has no lfbench rows
    # HCI at alpha_s 4, Stanford at 4 and 8 (Table 2's sparse columns), 1 reference; HCI alpha 2 only; 5 alpha columns
    assert len(s["sparsest"]) == 3 and len(s["sas_dense"]) == 1 and len(s["between"]) == 5
    assert {c.scope for c in claims if c.id == "sparsest" and c.variant == "paper"} == {
        "hci, alpha_s=4, dense_sas", "stanford, alpha_s=4, dense_sas", "stanford, alpha_s=8, dense_sas"}


def test_single_scale_would_fail_between_on_the_papers_table_3():
    # The sentence's reading matters: with single-scale times in place of MS, Table 3 fails in all columns.
    df = published_rows()
    ms = df["method"] == "spatio_angular_paper_ms"
    single = df[df["method"] == "spatio_angular_paper"].set_index(["preset", "alpha_s", "disparity"])["seconds"]
    df.loc[ms, "seconds"] = [single.get((p, a, d), math.nan) for p, a, d in zip(df[ms]["preset"], df[ms]["alpha_s"], df[ms]["disparity"])]
    s = means_of(evaluate(df))
    assert s["between"] == ["FAIL"] * 5


def test_failures_are_reported_with_numbers():
    df = published_rows()
    sel = (df["method"] == "fdl") & (df["preset"] == "hci") & (df["alpha_s"] == 4)
    df.loc[sel, "psnr"] = 45.0  # FDL beats ours at the sparsest setting
    claims = evaluate(df)
    c = next(c for c in claims if c.id == "sparsest" and c.scope.startswith("hci") and c.variant == "paper")
    assert c.on_means == "FAIL" and "fdl 45.00 dB" in c.detail and "spatio_angular_paper 39.84 dB" in c.detail


def test_ties_within_the_margin_do_not_pass():
    df = published_rows()
    q = df[(df["method"] == "spatio_angular_paper") & (df["preset"] == "hci") & (df["alpha_s"] == 2) & (df["disparity"] == "gt")]
    sel = (df["method"] == "spatio_angular_paper_ms") & (df["preset"] == "hci") & (df["alpha_s"] == 2) & (df["disparity"] == "gt")
    df.loc[sel, "psnr"] = float(q["psnr"].iloc[0]) - 0.9 * PSNR_MARGIN_DB  # lower, but within the margin
    t = df[(df["method"] == "spatio_angular_paper") & (df["preset"] == "hci") & (df["alpha_s"] == 2)]["seconds"].iloc[0]
    df.loc[(df["method"] == "spatio_angular_paper_ms") & (df["preset"] == "hci") & (df["alpha_s"] == 2), "seconds"] = t / (1 + 0.9 * MARGIN)
    s = {(c.id, c.scope): c.on_means for c in evaluate(df) if c.variant == "paper"}
    assert s[("ms_quality", "hci, alpha_s=2, dense_sas")] == "FAIL"
    assert s[("ms_faster", "hci, alpha_s=2")] == "FAIL"


def test_methods_are_compared_on_common_scenes_only():
    # Two scenes; the proposed filter fails on the hard one.  Averaged over its own rows it would look best;
    # on the common scene it is compared fairly and the hard scene is named.
    a = published_rows("easy")
    b = published_rows("hard")
    b.loc[:, "psnr"] = b["psnr"] - 20
    b.loc[b["method"] == "spatio_angular_paper", "status"] = "failed"
    b.loc[b["method"] == "spatio_angular_paper", "psnr"] = math.nan
    claims = evaluate(pd.concat([a, b]))
    c = next(c for c in claims if c.id == "sparsest" and c.scope.startswith("hci") and c.variant == "paper")
    assert c.on_means == "PASS" and "left out: hard" in c.detail
    assert "sas 36.14 dB" in c.detail  # the easy scene's value, not the mean with the hard one


def test_missing_methods_are_not_pass():
    df = published_rows()
    s = by_id(evaluate(df[df["method"] != "spatio_angular_paper_ms"]))
    assert set(s["ms_faster"]) == {"MISSING"} and set(s["ms_quality"]) == {"MISSING"} and set(s["between"]) == {"MISSING"}
    s = by_id(evaluate(df[df["method"] != "spatio_angular_paper"]))
    assert set(s["sparsest"]) == {"MISSING"} and set(s["sas_dense"]) == {"MISSING"}


def test_report_quotes_the_sentences_and_the_margin():
    md = render_claims(evaluate(published_rows()))
    assert "is faster than the single image depth-based bokeh rendering" in md
    assert "5%" in md and "0.21 dB" in md


def _scenes(n, shift, noise, seed=0):
    """n scenes of the paper's rows, the proposed filter's PSNR moved by ``shift`` dB against the published
    numbers plus N(0, noise) per scene, every method's time x (1 + 10 %) noise."""
    rng = np.random.default_rng(seed)
    parts = []
    for k in range(n):
        df = published_rows(f"s{k:02d}")
        ours = df["method"] == "spatio_angular_paper"
        df.loc[ours, "psnr"] += shift + noise * rng.standard_normal(int(ours.sum()))
        df["seconds"] *= 1 + 0.1 * rng.random(len(df))
        parts.append(df)
    return pd.concat(parts, ignore_index=True)


def test_a_clear_margin_over_thirty_scenes_passes_and_its_interval_is_reported():
    c = next(c for c in evaluate(_scenes(30, 3.0, 0.5)) if c.id == "sparsest" and c.scope.startswith("hci")
             and c.variant == "paper")
    assert c.status == "PASS" and c.n == 30 and "p_adj" in c.detail and "[" in c.detail


def test_a_tie_over_scenes_is_inconclusive_and_a_loss_fails():
    """Ours at its best rival's PSNR +-0.5 dB per scene: the interval holds zero; 1 dB below it: below zero."""
    rng = np.random.default_rng(3)
    df = _scenes(30, 0.0, 0.0)
    scope = (df["preset"] == "hci") & (df["alpha_s"] == 4)
    ours = scope & (df["method"] == "spatio_angular_paper") & (df["disparity"] == "gt")
    best = df[scope & df["method"].isin(["sas", "fdl", "sibr", "slfr", "slfr_gt"])].groupby("scene")["psnr"].max()
    noise = 0.5 * rng.standard_normal(int(ours.sum()))
    for shift, want in ((0.0, "INCONCLUSIVE"), (-1.0, "FAIL")):
        d = df.copy()
        d.loc[ours, "psnr"] = best.loc[d.loc[ours, "scene"]].to_numpy() + shift + noise
        c = next(c for c in evaluate(d) if c.id == "sparsest" and c.scope == "hci, alpha_s=4, dense_sas"
                 and c.variant == "paper")
        assert c.status == want, (shift, c.detail)


def test_timing_claims_are_paired_over_scenes():
    s = by_id(evaluate(_scenes(12, 0.0, 0.1)))
    assert set(s["ms_faster"]) == {"PASS"}  # Table 3's MS is 2-8x faster, scene noise 10 %


def test_the_strongest_rival_is_named_and_the_pyramid_claim_appears_with_its_rows():
    df = published_rows()
    claims = evaluate(df)
    (hci,) = [c for c in claims if c.id == "sparsest" and c.variant == "paper" and c.scope.startswith("hci")]
    assert "strongest rival: sas (36.14 dB)" in hci.detail  # SAS and SLFR - GT tie at 36.14; SAS listed first
    assert not any(c.id == "kernels_matter" for c in claims)  # no pyramid-only rows: no claim
    ms = df[df["method"] == "spatio_angular_paper_ms"]
    worse = ms.assign(method="spatio_angular_pyramid", psnr=ms["psnr"] - 1.0)
    claims = evaluate(pd.concat([df, worse], ignore_index=True))
    kernels = [c for c in claims if c.id == "kernels_matter" and c.variant == "paper"]
    assert kernels and {c.on_means for c in kernels} == {"PASS"}
    (hci,) = [c for c in claims if c.id == "sparsest" and c.variant == "paper" and c.scope.startswith("hci")]
    assert "spatio_angular_pyramid" in hci.detail  # a rival like the others


def test_every_claim_is_a_quality_or_a_timing_claim():
    from lfbench.report.claims import CLAIMS, QUALITY_CLAIMS, TIMING_CLAIMS

    assert sorted(QUALITY_CLAIMS + TIMING_CLAIMS) == sorted(CLAIMS) and not set(QUALITY_CLAIMS) & set(TIMING_CLAIMS)


def test_the_summary_counts_quality_and_timing_claims_apart():
    """Hand-made claims: 2 of 4 quality claims PASS, 1 of 3 timing ones; the other variant's claims not counted."""
    from lfbench.report.claims import Claim, summary

    def claim(cid, status, on_means="FAIL", variant="paper"):
        return Claim(cid, "text", "hci, alpha_s=4", status, "numbers", variant, on_means)

    claims = [claim("sparsest", "PASS", "PASS"), claim("ms_quality", "PASS", "PASS"), claim("sas_dense", "FAIL"),
              claim("kernels_matter", "MISSING", "MISSING"), claim("ms_faster", "PASS", "PASS"),
              claim("between", "INCONCLUSIVE", "PASS"), claim("between", "FAIL"),
              claim("sparsest", "PASS", "PASS", variant="lfbench"), claim("between", "PASS", variant="lfbench")]
    assert summary(claims, "paper") == (
        "2 of 4 quality claims reproduce (PASS; FAIL 1, INCONCLUSIVE 0, MISSING 1; on means PASS 2); "
        "1 of 3 timing claims (timing varies run to run: FAIL 1, INCONCLUSIVE 1, MISSING 0; on means PASS 2)")
    assert summary(claims, "lfbench").startswith("1 of 1 quality claims reproduce") and "; 1 of 1 timing" in \
        summary(claims, "lfbench")
    assert f"- `paper`: {summary(claims, 'paper')}" in render_claims(claims).splitlines()
