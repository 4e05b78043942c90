"""The paper's qualitative claims, checked on our results: PASS / FAIL with the numbers, or MISSING.

Reported, never forced: a claim is evaluated on the mean over scenes per
(preset, alpha_s, reference), from ok rows only.  The proposed methods use
the first disparity source present in this order: gt, estimated.  A claim
whose methods have no result says MISSING (not PASS).

Claims (Alain & Smolic 2021, Sec. 4.1 and Table 3):

1. ``sparsest``: at the largest alpha_s of each preset, ``spatio_angular``
   has a higher PSNR than ``sas``, ``fdl`` and ``sibr`` (each reference).
2. ``sas_dense``: at alpha_s = 2 against ``dense_sas``, ``sas`` has the
   highest PSNR of all methods.
3. ``ms_faster``: ``spatio_angular_ms`` is faster than ``spatio_angular``
   (every preset and alpha_s).
4. ``between``: ``sas`` < ``spatio_angular`` < ``sibr`` in time, i.e. the
   proposed filter is slower than SAS but faster than single-image bokeh.
5. ``ms_quality``: the multi-scale variant loses quality against
   single-scale (Sec. 4.1: "suffers from a decrease in performance").
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path


from lfbench.core.atomic import atomic_file
from lfbench.report.published import capped_psnr

PROPOSED = "spatio_angular"
PROPOSED_MS = "spatio_angular_ms"
COMPETITORS = ("sas", "fdl", "sibr")
SOURCES = ("gt", "estimated")


@dataclass(frozen=True)
class Claim:
    id: str
    text: str
    scope: str  # e.g. "hci, alpha_s=4, thin_lens"
    status: str  # PASS | FAIL | MISSING
    detail: str


def _means(df, value: str):
    """{(preset, alpha, reference, method): mean value} choosing one disparity source per method."""
    ok = df[(df["status"].fillna("ok") == "ok") & df[value].notna()]
    out = {}
    for (p, a, r, m), g in ok.groupby(["preset", "alpha_s", "reference", "method"]):
        srcs = list(g["disparity"].unique())
        src = next((s for s in SOURCES if s in srcs), srcs[0])
        out[(p, int(a), r, m)] = float(capped_psnr(g[g["disparity"] == src][value]).mean())
    return out


# A speed-up must exceed the timing noise of these machines (repeats spread by a
# few per cent) and a quality loss must be more than rounding to count.
TIME_MARGIN = 1.05
PSNR_MARGIN_DB = 0.01


def evaluate(df) -> list[Claim]:
    claims: list[Claim] = []
    psnr = _means(df, "psnr")
    presets = sorted(df["preset"].unique())
    refs = sorted(df["reference"].unique())
    # times: one row per case (the reference does not change them)
    first_ref = df.drop_duplicates(["preset", "scene", "method", "alpha_s", "disparity"])
    secs = {(p, a, m): v for (p, a, _r, m), v in _means(first_ref.assign(reference="-"), "seconds").items()}

    def fmt(d):
        return ", ".join(f"{k} {v:.2f} dB" for k, v in d.items())

    for p in presets:
        alphas = sorted(int(a) for a in df[df["preset"] == p]["alpha_s"].unique())
        if not alphas:
            continue
        amax = alphas[-1]
        for r in refs:
            scope = f"{p}, alpha_s={amax}, {r}"
            text = "the proposed filter beats SAS, FDL and SIBR at the sparsest setting (PSNR)"
            mine = psnr.get((p, amax, r, PROPOSED))
            others = {m: psnr.get((p, amax, r, m)) for m in COMPETITORS}
            have = {m: v for m, v in others.items() if v is not None}
            missing = [m for m, v in others.items() if v is None] + ([PROPOSED] if mine is None else [])
            if mine is None or not have:
                claims.append(Claim("sparsest", text, scope, "MISSING", f"no results for {', '.join(missing)}"))
                continue
            ok = all(mine > v for v in have.values())
            detail = f"{PROPOSED} {mine:.2f} dB vs {fmt(have)}"
            if missing:
                detail += f"; not run: {', '.join(missing)}"
            claims.append(Claim("sparsest", text, scope, ("PASS" if ok else "FAIL") if not missing else ("FAIL" if not ok else "MISSING"), detail))
        if 2 in alphas and "dense_sas" in refs:
            scope = f"{p}, alpha_s=2, dense_sas"
            text = "SAS is best at alpha_s = 2 against the dense SAS reference (PSNR)"
            vals = {m: v for (pp, a, r, m), v in psnr.items() if pp == p and a == 2 and r == "dense_sas"}
            if "sas" not in vals or len(vals) < 2:
                claims.append(Claim("sas_dense", text, scope, "MISSING", "needs sas and at least one other method"))
            else:
                best = max(vals, key=vals.get)
                status = "PASS" if all(vals["sas"] >= v for v in vals.values()) else "FAIL"
                claims.append(Claim("sas_dense", text, scope, status, f"best {best}; " + fmt(vals)))
        for a in alphas:
            scope = f"{p}, alpha_s={a}"
            s1, sm = secs.get((p, a, PROPOSED)), secs.get((p, a, PROPOSED_MS))
            text = "the multi-scale variant is faster than single-scale"
            if s1 is None or sm is None:
                claims.append(Claim("ms_faster", text, scope, "MISSING", f"needs {PROPOSED} and {PROPOSED_MS} timings"))
            else:
                claims.append(Claim("ms_faster", text, scope, "PASS" if sm * TIME_MARGIN < s1 else "FAIL",
                                    f"{PROPOSED_MS} {sm:.3g} s vs {PROPOSED} {s1:.3g} s ({s1 / sm:.2f}x; "
                                    f"PASS needs > {TIME_MARGIN:.2f}x)"))
            ss, sb = secs.get((p, a, "sas")), secs.get((p, a, "sibr"))
            text = "the proposed filter is slower than SAS but faster than SIBR (single scale)"
            if s1 is None or ss is None or sb is None:
                claims.append(Claim("between", text, scope, "MISSING", f"needs sas, {PROPOSED} and sibr timings"))
            else:
                claims.append(Claim("between", text, scope, "PASS" if ss < s1 < sb else "FAIL",
                                    f"sas {ss:.3g} s, {PROPOSED} {s1:.3g} s, sibr {sb:.3g} s"))
            for r in refs:
                q1, qm = psnr.get((p, a, r, PROPOSED)), psnr.get((p, a, r, PROPOSED_MS))
                text = "the multi-scale variant loses quality against single-scale (PSNR)"
                sc = f"{p}, alpha_s={a}, {r}"
                if q1 is None or qm is None:
                    claims.append(Claim("ms_quality", text, sc, "MISSING", f"needs {PROPOSED} and {PROPOSED_MS}"))
                else:
                    same = abs(qm - q1) <= PSNR_MARGIN_DB
                    claims.append(Claim("ms_quality", text, sc, "PASS" if qm < q1 - PSNR_MARGIN_DB else "FAIL",
                                        f"{PROPOSED_MS} {qm:.2f} dB vs {PROPOSED} {q1:.2f} dB"
                                        + (" (identical: every bin at pyramid level 0)" if same else "")))
    return claims


def render_claims(claims: list[Claim]) -> str:
    n = {s: sum(c.status == s for c in claims) for s in ("PASS", "FAIL", "MISSING")}
    lines = ["# The paper's claims on our data", "",
             "Alain & Smolic 2021, Sec. 4.1 and Table 3, checked on the means over scenes in results.csv "
             "(see lfbench/claims.py for the exact tests). Reported as measured, not tuned to pass.", "",
             f"PASS {n['PASS']}, FAIL {n['FAIL']}, MISSING {n['MISSING']}.", "",
             "| claim | scope | result | numbers |", "|---|---|---|---|"]
    for c in claims:
        lines.append(f"| {c.text} | {c.scope} | **{c.status}** | {c.detail} |")
    lines += ["", "Notes on the paper's own numbers: in its Table 3, Ours (0.53 s) is slower than SIBR (0.46 s) at HCI "
              "alpha_s = 2, so `between` fails there on the published data too; its Tables 1-2 have SAS best at "
              "alpha_s = 2 and Ours best at the sparsest setting, and Ours w/ MS below Ours everywhere."]
    return "\n".join(lines) + "\n"


def write_claims(df, path: str | Path) -> Path:
    path = Path(path)
    with atomic_file(path) as f:
        f.write(render_claims(evaluate(df)))
    return path
