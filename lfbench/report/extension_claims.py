"""The paper's untested promises (Sec. 3 and 5), each checked on the suite groups that ask for it.

A group of a suite is one extension when its rows say so (:func:`kind_of`, from the columns every row
carries): a shaped aperture or a tilted plane or a viewpoint (``lens``), rho_A below one view step or past
the views' reach (``aperture_full`` against the ``grid``), or perturbed disparity sources with the matted
filter among the methods.  Each kind is one sentence of the paper, tested on the thin-lens reference (the
physically exact image of that lens; dense SAS cannot render rho_A < 1 or past the grid) with ground-truth
disparity, paired over the group's scenes by :func:`lfbench.report.claims.paired_test` (the one noise
margin, BCa intervals, Holm over a claim's comparisons):

* ``shape``, ``tilt``, ``viewpoint``, ``small_aperture``, ``wide_aperture``: lfbench's filter
  (``spatio_angular``) beats every rival that has a score there (:data:`lfbench.report.claims.COMPETITORS`, as
  the paper's "outperforms" claims; the filter's own variants are no rivals) - PASS when every comparison
  passes, FAIL when any fails (the rival names itself in the numbers);
* ``matting``: ``spatio_angular_matting`` beats ``spatio_angular`` on every perturbed disparity source of the
  group (the ground-truth rows are given beside, as numbers).

``write_extension_claims`` writes ``extension_claims.md`` when a run holds such a group, and nothing else.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

from lfbench.core.atomic import atomic_file
from lfbench.evaluate.perturb import is_perturbed
from lfbench.report.claims import COMPETITORS, Claim, Scores, paired_test
from lfbench.report.stats import MARGIN, PSNR_MARGIN_DB, holm

PROPOSED = "spatio_angular"
MATTED = "spatio_angular_matting"
REFERENCE = "thin_lens"

#: Each kind's sentence, quoted from the paper.
TEXTS = {
    "shape": 'Sec. 3: "blurring the known light field rays such that they fill the gaps in the target aperture '
             'shape" (and "the specific spatial blurring kernels we propose are essentials to faithfully simulate '
             'the target aperture shape")',
    "tilt": 'Sec. 5: "Our method could also be extended to re-parameterised light fields for tilt-shift refocusing"',
    "viewpoint": 'Sec. 3: "we first start by shifting all the SAIs in the light field toward the target refocus '
                 'disparity d_F and the target refocus position i_r, j_r"',
    "small_aperture": 'Sec. 5: "simulate small apertures radius (rho_A < 1) for sparse light fields"',
    "wide_aperture": 'Sec. 5: "or very large aperture for dense light fields"',
    "matting": 'Sec. 5: "variations of the proposed method robust to disparity estimation errors, e.g. using more '
               'advanced alpha matting techniques to blend the blurred background, foreground and all-in-focus image"',
}


@dataclass(frozen=True)
class _Group:
    preset: str
    kind: str
    alphas: tuple


def kind_of(rows) -> str | None:
    """Which promise a group's rows test (module docstring), or None for the paper's protocol."""
    lens = str(rows["lens"].iloc[0]) if "lens" in rows.columns and len(rows) else "paper"
    if "tilt (" in lens:
        return "tilt"
    if "view (" in lens:
        return "viewpoint"
    if lens != "paper":
        return "shape"
    if "aperture_full" in rows.columns and "grid" in rows.columns:
        row = rows.iloc[0]
        rho = float(row["aperture_full"])
        # the full grid from the one the row's method saw (every alpha_s-th view from the centre)
        n = (min(int(v) for v in str(row["grid"]).split("x")) - 1) * int(row["alpha_s"]) + 1
        if rho < 1:
            return "small_aperture"
        if rho > (n - 1) / 2 + 0.5 + 1e-9:  # past the reach of the full grid's views (rules.aperture_reach)
            return "wide_aperture"
    perturbed = any(is_perturbed(str(s)) for s in rows["disparity"].unique())
    if perturbed and MATTED in set(rows["method"]):
        return "matting"
    return None


def groups(df) -> list[_Group]:
    """The extension groups of a results table, by preset label, in the table's order."""
    out = []
    for p in dict.fromkeys(df["preset"]):
        rows = df[df["preset"] == p]
        kind = kind_of(rows)
        if kind is not None:
            out.append(_Group(str(p), kind, tuple(sorted(int(a) for a in rows["alpha_s"].unique()))))
    return out


def evaluate(df) -> list[Claim]:
    """One claim per (extension group, alpha_s) on the thin-lens reference."""
    claims = []
    gt = Scores(df[df["disparity"].isin(["gt", "none"])], "psnr", ("gt",))
    for g in groups(df):
        for a in g.alphas:
            scope = f"{g.preset}, alpha_s={a}, {REFERENCE}"
            claims.append(_matting(df, g, a, scope) if g.kind == "matting" else _beats_all(gt, g, a, scope))
    return claims


def _claim(kind: str, scope: str, tests: list, numbers: str) -> Claim:
    status = ("PASS" if all(t.status == "PASS" for t in tests) else
              "FAIL" if any(t.status == "FAIL" for t in tests) else "INCONCLUSIVE")
    on_means = "PASS" if all(t.on_means == "PASS" for t in tests) else "FAIL"
    detail = numbers + "; " + "; ".join(t.text("dB", q) for t, q in zip(tests, holm([t.p for t in tests])))
    return Claim(kind, TEXTS[kind], scope, status, detail, "lfbench", on_means, min(t.n for t in tests))


def _missing(kind: str, scope: str, why: str) -> Claim:
    return Claim(kind, TEXTS[kind], scope, "MISSING", why, "lfbench")


def _beats_all(gt: Scores, g: _Group, a: int, scope: str) -> Claim:
    rivals = [m for m in gt.methods(g.preset, a, REFERENCE) if m in COMPETITORS]
    if not rivals:
        return _missing(g.kind, scope, "no rival has a score here")
    means, note, per = gt.common(g.preset, a, REFERENCE, [PROPOSED, *rivals])
    if means is None:
        return _missing(g.kind, scope, note)
    numbers = ", ".join(f"{m} {v:.2f} dB" for m, v in sorted(means.items(), key=lambda kv: -kv[1])) + note
    return _claim(g.kind, scope, [paired_test(per, PROPOSED, m, "dB") for m in rivals], numbers)


def _matting(df, g: _Group, a: int, scope: str) -> Claim:
    rows = df[(df["preset"] == g.preset) & df["method"].isin([PROPOSED, MATTED])]
    tests, numbers = [], []
    for src in sorted(s for s in rows["disparity"].unique() if s == "gt" or is_perturbed(str(s))):
        scores = Scores(rows[rows["disparity"] == src], "psnr", (src,))
        means, note, per = scores.common(g.preset, a, REFERENCE, [MATTED, PROPOSED])
        if means is None:
            numbers.append(f"{src}: {note}")
            continue
        numbers.append(f"{src}: {MATTED} {means[MATTED]:.2f}, {PROPOSED} {means[PROPOSED]:.2f} dB{note}")
        if src != "gt":
            tests.append(replace(paired_test(per, MATTED, PROPOSED, "dB"), a=f"{MATTED} ({src})"))
    if not tests:
        return _missing("matting", scope, "; ".join(numbers) or "no perturbed disparity source with both methods")
    return _claim("matting", scope, tests, "; ".join(numbers))


def render(claims: list[Claim]) -> str:
    n = {s: sum(c.status == s for c in claims) for s in ("PASS", "FAIL", "INCONCLUSIVE", "MISSING")}
    lines = ["# The paper's extensions, checked", "",
             "The promises of Alain & Smolic 2021 Sec. 3 and 5 that the paper never tests, each checked on the "
             "groups of this run that ask for it (`lfbench/report/extension_claims.py`): against the thin-lens "
             "reference rendered with the same lens, ground-truth disparity, paired over the group's scenes. "
             f"One noise margin ({MARGIN:.0%}: {PSNR_MARGIN_DB:.2f} dB); **PASS** when every comparison's 95 % "
             "bootstrap interval lies above it, **FAIL** when any lies below zero, **INCONCLUSIVE** otherwise "
             "(fewer than 3 scenes: no interval). lfbench's filter must beat every rival with a score there "
             "(those of the paper's own claims, `claims.md`); the matted filter must beat the filter on every "
             "perturbed disparity source. A PSNR within 3 dB of the reference's noise floor is left out, as in "
             "`claims.md` (a scene drops out of a comparison where any of its methods saturates).", "",
             f"{n['PASS']} of {len(claims)} reproduce (FAIL {n['FAIL']}, INCONCLUSIVE {n['INCONCLUSIVE']}, "
             f"MISSING {n['MISSING']}).", ""]
    lines += [f"- `{k}`: {t}" for k, t in TEXTS.items() if any(c.id == k for c in claims)]
    lines += ["", "| claim | scope | result | on means | n | numbers |", "|---|---|---|---|---|---|"]
    lines += [f"| `{c.id}` | {c.scope} | **{c.status}** | {c.on_means} | {c.n} | {c.detail} |" for c in claims]
    return "\n".join(lines) + "\n"


def write_extension_claims(df, out: str | Path) -> list[Path]:
    """``extension_claims.md`` in `out` when the rows hold an extension group (:func:`groups`), else nothing."""
    if not groups(df):
        return []
    path = Path(out) / "extension_claims.md"
    with atomic_file(path) as f:
        f.write(render(evaluate(df)))
    return [path]


def paper_protocol(df):
    """The rows of the groups that follow the paper's protocol (no extension): what the paper's own claims read."""
    ext = {g.preset for g in groups(df)}
    return df[~df["preset"].isin(ext)] if ext else df
