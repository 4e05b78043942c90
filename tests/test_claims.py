"""Claims on hand-made results: PASS, FAIL and MISSING cases."""

import pandas as pd

from lfbench.report.claims import evaluate


def rows(spec):
    """spec: {(method, alpha): (psnr, seconds)} on one preset, two references with the same numbers."""
    out = []
    for (m, a), (p, s) in spec.items():
        for ref in ("dense_sas", "thin_lens"):
            out.append({"suite": "t", "preset": "hci", "scene": "A", "method": m, "alpha_s": a,
                        "disparity": "none" if m in ("sas", "fdl") else "gt", "reference": ref, "psnr": p, "ssim": 0.9,
                        "seconds": s, "status": "ok"})
    return pd.DataFrame(out)


PAPER_LIKE = {  # the paper's ranking (Table 1 / Table 3)
    ("sas", 2): (47.0, 0.08), ("fdl", 2): (40.0, 0.01), ("sibr", 2): (36.0, 0.46),
    ("spatio_angular", 2): (42.0, 0.53), ("spatio_angular_ms", 2): (41.0, 0.36),
    ("sas", 4): (36.0, 0.05), ("fdl", 4): (33.0, 0.01), ("sibr", 4): (34.0, 0.31),
    ("spatio_angular", 4): (39.0, 0.20), ("spatio_angular_ms", 4): (37.0, 0.21),
}


def by_id(claims):
    out = {}
    for c in claims:
        out.setdefault(c.id, []).append(c.status)
    return out


def test_paper_like_numbers():
    s = by_id(evaluate(rows(PAPER_LIKE)))
    assert s["sparsest"] == ["PASS", "PASS"]
    assert s["sas_dense"] == ["PASS"]
    assert s["ms_quality"] == ["PASS"] * 4
    # ms slower at alpha 4 (0.21 > 0.20): FAIL there
    assert s["ms_faster"] == ["PASS", "FAIL"]
    # alpha 2 uses the paper's own HCI times, where Ours (0.53 s) is slower than SIBR (0.46 s): FAIL;
    # alpha 4: sas 0.05 < ours 0.20 < sibr 0.31: PASS
    assert s["between"] == ["FAIL", "PASS"]


def test_failures_are_reported_with_numbers():
    spec = dict(PAPER_LIKE)
    spec[("fdl", 4)] = (40.0, 0.01)  # FDL beats ours at the sparsest setting
    spec[("fdl", 2)] = (48.0, 0.01)  # and SAS at alpha 2
    claims = evaluate(rows(spec))
    s = by_id(claims)
    assert s["sparsest"] == ["FAIL", "FAIL"] and s["sas_dense"] == ["FAIL"]
    c = next(c for c in claims if c.id == "sparsest")
    assert "fdl 40.00 dB" in c.detail and "spatio_angular 39.00 dB" in c.detail


def test_missing_methods_are_not_pass():
    spec = {k: v for k, v in PAPER_LIKE.items() if k[0] not in ("fdl", "spatio_angular_ms")}
    s = by_id(evaluate(rows(spec)))
    assert s["sparsest"] == ["MISSING", "MISSING"]  # beats the others but fdl has no result
    assert s["ms_faster"] == ["MISSING", "MISSING"] and s["ms_quality"] == ["MISSING"] * 4
    spec = {k: v for k, v in PAPER_LIKE.items() if k[0] != "spatio_angular"}
    s = by_id(evaluate(rows(spec)))
    assert set(s["sparsest"]) == {"MISSING"} and set(s["between"]) == {"MISSING"}


def test_ties_within_noise_do_not_pass():
    # Multi-scale identical to single scale (every bin at level 0) and 2 % faster: within noise.
    spec = dict(PAPER_LIKE)
    spec[("spatio_angular_ms", 2)] = (42.0, 0.52)
    s = by_id(evaluate(rows(spec)))
    assert s["ms_quality"][:2] == ["FAIL", "FAIL"]
    assert s["ms_faster"][0] == "FAIL"
    claims = [c for c in evaluate(rows(spec)) if c.id == "ms_quality"]
    assert "identical" in claims[0].detail
