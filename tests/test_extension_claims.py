"""The extensions' claims on hand-made results: each group's kind read from its rows, lfbench's filter against
the rivals there, the matted filter against the filter on perturbed disparity, and the paper's claims kept to
the groups of its protocol."""

import numpy as np
import pandas as pd

from lfbench.report.extension_claims import evaluate, groups, kind_of, paper_protocol, write_extension_claims

SCENES = [f"s{k}" for k in range(8)]


def rows(preset, lens="paper", aperture_full=4.0, grid="5x5", alpha_s=2, gains=None, sources=("gt",)):
    """Rows of one group: sas (no disparity) at 30 dB plus a small per-scene wiggle, each method of `gains`
    (method -> dB over sas, or (method, source) -> dB) at sas + its gain, thin-lens reference."""
    rng = np.random.default_rng(len(preset))
    out = []
    for s in SCENES:
        base = 30 + rng.normal(0, 1)
        out.append(dict(preset=preset, scene=s, method="sas", alpha_s=alpha_s, disparity="none", psnr=base))
        for key, gain in (gains or {}).items():
            m, src = key if isinstance(key, tuple) else (key, "gt")
            if src in sources:
                out.append(dict(preset=preset, scene=s, method=m, alpha_s=alpha_s, disparity=src,
                                psnr=base + gain + rng.normal(0, 0.05)))
    df = pd.DataFrame(out)
    return df.assign(reference="thin_lens", status="ok", lens=lens, aperture_full=aperture_full, grid=grid,
                     seconds=0.1, suite="t")


def test_each_kind_is_read_from_the_rows():
    assert kind_of(rows("hexagon", lens="polygon 6")) == "shape"
    assert kind_of(rows("tilted", lens="tilt (0.02, 0)")) == "tilt"
    assert kind_of(rows("view", lens="view (+2, -2)")) == "viewpoint"
    assert kind_of(rows("small", aperture_full=0.5)) == "small_aperture"
    # 9x9 seen as 5x5 at alpha_s 2 (reach 4.5 view steps) and as 3x3 at alpha_s 4
    assert kind_of(rows("wide", aperture_full=6.0)) == "wide_aperture"
    assert kind_of(rows("wide4", aperture_full=6.0, grid="3x3", alpha_s=4)) == "wide_aperture"
    assert kind_of(rows("paper", aperture_full=4.0, grid="3x3", alpha_s=4)) is None
    noisy = rows("errors", gains={("spatio_angular_matting", "gt+noise:0.5"): 1.0}, sources=("gt", "gt+noise:0.5"))
    assert kind_of(noisy) == "matting"
    assert kind_of(rows("errors_without_matting", gains={("spatio_angular", "gt+noise:0.5"): 1.0},
                        sources=("gt", "gt+noise:0.5"))) is None


def test_the_filter_must_beat_every_rival_and_its_variants_are_none():
    win = rows("hexagon", lens="polygon 6", gains={"spatio_angular": 3.0, "synth_sas": 1.0,
                                                   "spatio_angular_ms": 5.0})  # a variant above it: no rival
    lose = rows("ring", lens="ring 0.5", gains={"spatio_angular": 1.0, "synth_sas": 2.0})
    tie = rows("tilted", lens="tilt (0.02, 0)", gains={"spatio_angular": 0.1})
    by = {c.scope.split(",")[0]: c for c in evaluate(pd.concat([win, lose, tie]))}
    assert by["hexagon"].status == "PASS" and "spatio_angular_ms" not in by["hexagon"].detail.split(";")[-1]
    assert by["ring"].status == "FAIL" and "synth_sas" in by["ring"].detail
    assert by["tilted"].status == "INCONCLUSIVE"  # 0.1 dB: inside the 0.21 dB margin
    assert {c.id for c in by.values()} == {"shape", "tilt"}


def test_matting_is_judged_on_the_perturbed_sources_only():
    src = ("gt", "gt+noise:0.5", "gt+outliers:0.05")
    gains = {("spatio_angular", s): 5.0 for s in src}
    gains.update({("spatio_angular_matting", "gt"): 4.0,  # worse with the truth: reported, not judged
                  ("spatio_angular_matting", "gt+noise:0.5"): 6.0, ("spatio_angular_matting", "gt+outliers:0.05"): 6.0})
    (claim,) = evaluate(rows("errors", gains=gains, sources=src))
    assert claim.id == "matting" and claim.status == "PASS" and claim.n == 8
    assert "gt: spatio_angular_matting" in claim.detail
    gains[("spatio_angular_matting", "gt+outliers:0.05")] = 4.0
    (claim,) = evaluate(rows("errors", gains=gains, sources=src))
    assert claim.status == "FAIL"


def test_paper_claims_read_only_the_groups_of_its_protocol(tmp_path):
    paper = rows("hci", gains={"spatio_angular": 2.0})
    ext = rows("hexagon", lens="polygon 6", gains={"spatio_angular": 2.0})
    both = pd.concat([paper, ext])
    assert set(paper_protocol(both)["preset"]) == {"hci"}
    assert [g.preset for g in groups(both)] == ["hexagon"]
    assert write_extension_claims(paper, tmp_path) == []  # nothing to check: no file
    (path,) = write_extension_claims(both, tmp_path)
    text = path.read_text()
    assert "| `shape` | hexagon, alpha_s=2, thin_lens | **PASS**" in text and "hci" not in text.split("| claim")[1]
