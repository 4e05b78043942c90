"""``renders.md``: per scene, what the renderer rendered and what it cost.

From the run folder's ``cases/renders/*.json`` (:func:`lfbench.evaluate.scene_prep.save_render_info`):
the light transport and path depth each scene was rendered with (:mod:`lfbench.render.transport`), the
views' samples per pixel and the noise they reached (two-seed PSNR), each thin-lens reference's, the
seconds, and the sensor noise put on the views afterwards.  A scene loaded from the render cache shows
the cost of the render that made it.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from lfbench.core.atomic import atomic_file
from lfbench.evaluate.runfolder import RunFolder


def _num(v, fmt: str) -> str:
    return "-" if v is None or (isinstance(v, float) and not math.isfinite(v)) else format(v, fmt)


def render_rows(run: RunFolder | None) -> list[dict]:
    """The run's render records, ordered by preset and scene."""
    if run is None or not run.renders.is_dir():
        return []
    rows = [json.loads(p.read_text(encoding="utf-8")) for p in sorted(run.renders.glob("*.json"))]
    return sorted(rows, key=lambda r: (r["preset"], r["scene"]))


def write_renders(run: RunFolder | None, out: Path) -> list[Path]:
    """``out/renders.md`` from the run's render records; nothing when it has none."""
    rows = render_rows(run)
    if not rows:
        return []
    lines = ["# What was rendered, and what it cost", "",
             "Per scene: the light transport and Mitsuba path depth it was rendered with (`lfbench/render/transport.py`;"
             " a scene without a stated transport uses its file's integrator), the views' samples per pixel and the "
             "noise they reached (two-seed PSNR of the centre view, target 45 dB), each thin-lens reference's "
             "(target 50 dB), the seconds of the render that made the cached light field, and any sensor noise put "
             "on the views afterwards (`lfbench/evaluate/sensor.py`).", "",
             "| preset | scene | category | transport | max_depth | grid | views spp | views noise dB | references "
             "(d_F, rho_A: spp, dB, s) | render s | sensor noise |",
             "|---|---|---|---|---:|---|---:|---:|---|---:|---|"]
    for r in rows:
        refs = "; ".join(f"({_num(x['focus'], '.3g')}, {_num(x['aperture'], 'g')}): {_num(x['spp'], 'd')}, "
                         f"{_num(x['noise_db'], '.1f')}, {_num(x['seconds'], '.1f')}" for x in r["references"]) or "-"
        lines.append(f"| {r['preset']} | {r['scene']} | {r['category'] or '-'} | {r['transport'] or '-'} | "
                     f"{_num(r['max_depth'], 'd')} | {r['grid']}@{r['size']} | {_num(r['spp_views'], 'd')} | "
                     f"{_num(r['noise_views_db'], '.1f')} | {refs} | {_num(r['render_seconds'], '.1f')} | "
                     f"{r['sensor_noise'] or '-'} |")
    total = sum(float(r["render_seconds"] or 0.0) for r in {(r["scene"], r["grid"], r["size"]): r for r in rows}.values())
    lines += ["", f"Render time of the distinct light fields: {total / 60:.1f} min."]
    path = out / "renders.md"
    with atomic_file(path) as f:
        f.write("\n".join(lines) + "\n")
    return [path]
