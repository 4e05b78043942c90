"""The run folder: every path of one ``lfbench run`` in one object.

A run folder ``OUT`` holds::

    OUT/results.csv                      the rows (lfbench.evaluate.results)
    OUT/run.json                         what ran: suite, options, counts, wall time, machine
    OUT/provenance.json                  sha256 of the code and inputs each step used (lfbench.evaluate.provenance)
    OUT/fractional_focus.json            the fractional-focus study, when the suite asks for it
    OUT/cases/<key>.json, <key>.png      one case: its record (written last: the completion marker) and image
    OUT/cases/refs/<scene key>-...       per scene: reference images, the dense-SAS cache, region labels
    OUT/cases/estimates/<...>.npz        estimated and ground-truth centre maps (the report's disparity figure)
    OUT/cases/spectra/<...>.json         the centre view's spectral sharpness (the report's sharpness study)
    OUT/cases/renders/<...>.json         per scene, what was rendered and what it cost (the report's renders.md)

The runner writes through a :class:`RunFolder`, the report and ``check`` read through one, and Dask
workers receive one; no other module spells these names.

Everything under ``cases/`` is a cache of the run, written with its sha256 and verified on read
(:mod:`lfbench.core.checked`): a record (:meth:`RunFolder.write_record`, :meth:`RunFolder.read_record`)
whose bytes, image or scene pictures are bad is moved into ``cases/quarantine/`` with one
:class:`~lfbench.core.checked.CacheEntryWarning` and its case computed again.  Paths that a run records in its files
(``run.json``'s suite path) are relative to the repository or the run folder.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from lfbench.core import checked

CASES = "cases"
RESULTS = "results.csv"
RUN_INFO = "run.json"
PROVENANCE = "provenance.json"
FRACTIONAL = "fractional_focus.json"
REFS = "refs"
ESTIMATES = "estimates"
SPECTRA = "spectra"
RENDERS = "renders"
_IGNORE = "# per-case cache of `lfbench run` (images, JSON): never committed\n*\n"


@dataclass(frozen=True)
class RunFolder:
    """The files of the run in :attr:`root` (which need not exist yet: :meth:`create_cases` makes ``cases/``)."""

    root: Path

    def __post_init__(self):
        object.__setattr__(self, "root", Path(self.root))

    # ------------------------------------------------------------------ top level
    @property
    def results(self) -> Path:
        return self.root / RESULTS

    @property
    def run_info(self) -> Path:
        return self.root / RUN_INFO

    @property
    def provenance(self) -> Path:
        return self.root / PROVENANCE

    @property
    def fractional(self) -> Path:
        return self.root / FRACTIONAL

    @property
    def cases(self) -> Path:
        return self.root / CASES

    def create_cases(self) -> Path:
        """``cases/``, created with a .gitignore (the per-case cache is never committed)."""
        self.cases.mkdir(parents=True, exist_ok=True)
        ignore = self.cases / ".gitignore"
        if not ignore.exists():
            ignore.write_text(_IGNORE)
        return self.cases

    # ---------------------------------------------------------------------- cases
    def case_record(self, key: str) -> Path:
        return self.cases / f"{key}.json"

    def case_image(self, key: str) -> Path:
        return self.cases / f"{key}.png"

    def write_record(self, key: str, rec: dict) -> None:
        """Write a case's record (after its image: the completion marker) with its sha256."""
        checked.write_json(self.case_record(key), rec)

    def read_record(self, key: str) -> dict | None:
        """A case's record, or None when it is absent or bad (then it is computed again).

        Bad (moved into ``cases/quarantine/`` with one :class:`~lfbench.core.checked.CacheEntryWarning`):
        a record that is not a JSON object or differs from its sha256; for a completed case, its image
        or a picture of its scene (reference images, region labels) that is truncated, altered or not
        a PNG.  A record or picture without a sha256 (an earlier lfbench's) is accepted when it parses;
        a completed case without an image is accepted as before.
        """
        rec = checked.read_entry(self.case_record(key), checked.parse_json_object, root=self.cases)
        if rec is None or rec.get("status") != "ok":
            return rec
        pictures = [self.case_image(key)]
        skey = rec.get("scene_key")
        if isinstance(skey, str) and skey:
            refs = rec.get("scores") if isinstance(rec.get("scores"), dict) else {}
            pictures += [self.reference_image(skey, name) for name in refs if isinstance(name, str)]
            pictures.append(self.region_labels(skey))
        sound = True
        for p in pictures:  # each bad picture is moved aside (and warned about) once
            if p.is_file() and checked.read_entry(p, checked.parse_png, root=self.cases) is None:
                sound = False
        return rec if sound else None

    # ---------------------------------------------------------------- per scene
    def reference_image(self, scene_key: str, reference: str) -> Path:
        """The 8-bit picture of a scene's reference (``dense_sas``, ``thin_lens``)."""
        return self.cases / REFS / f"{scene_key}-{reference}.png"

    def dense_sas_cache(self, scene_key: str, version: str) -> Path:
        """The float image of the dense-SAS reference, keyed by its focus, aperture and code version."""
        return self.cases / REFS / f"{scene_key}-dense_sas-{version}.npy"

    def region_labels(self, scene_key: str) -> Path:
        """The scored regions as one label image (lfbench.evaluate.scenes.save_regions)."""
        return self.cases / REFS / f"{scene_key}-regions.png"

    def fractional_rows(self, scene_key: str) -> Path:
        return self.cases / REFS / f"{scene_key}-fractional.json"

    @property
    def estimates(self) -> Path:
        return self.cases / ESTIMATES

    def estimate(self, preset: str, scene: str, alpha_s: int, estimator: str) -> Path:
        return self.estimates / f"{preset}-{scene}-a{alpha_s}-{estimator}.npz"

    @property
    def spectra(self) -> Path:
        return self.cases / SPECTRA

    def spectrum(self, preset: str, scene: str) -> Path:
        return self.spectra / f"{preset}-{scene}.json"

    @property
    def renders(self) -> Path:
        return self.cases / RENDERS

    def render_info(self, preset: str, scene: str) -> Path:
        return self.renders / f"{preset}-{scene}.json"


REPOSITORY = Path(__file__).resolve().parents[2]  # the checkout (or site-packages) lfbench runs from


def portable_path(path: str | Path | None) -> str | None:
    """`path` as a run may record it: relative to the repository, else to the working directory, else its name.

    What a run writes into its files must not carry the absolute paths of the machine that made it.
    """
    if path is None:
        return None
    p = Path(path).resolve()
    for base in (REPOSITORY, Path(os.getcwd()).resolve()):
        try:
            return p.relative_to(base).as_posix()
        except ValueError:
            continue
    return p.name
