"""Contact sheets (visual_<scene>.png): at most MAX_COLUMNS images a band, error maps under their images,
one colour bar stating the error's scale, no blank band above, the estimated outputs beside the GT ones."""

from __future__ import annotations

import imageio.v3 as iio
import numpy as np
import pandas as pd
import pytest

from lfbench import register_method
from lfbench.evaluate.runfolder import RunFolder
from lfbench.refocusing.registry import METHODS
from lfbench.report import plots


@pytest.mark.parametrize("images, bands, columns", [(1, 1, 1), (3, 1, 3), (7, 1, 7), (8, 2, 4), (16, 3, 6),
                                                    (25, 4, 7), (30, 5, 6)])
def test_layout_wraps_at_max_columns(images, bands, columns):
    layout = plots.sheet_layout(images, 4)
    assert (layout.bands, layout.columns) == (bands, columns)
    assert layout.columns <= plots.MAX_COLUMNS
    assert layout.shape == (4 * bands, columns)
    cells = {layout.place(k, p) for k in range(images) for p in range(4)}
    assert len(cells) == 4 * images  # no two panels share a cell
    assert all(r < layout.shape[0] and c < layout.shape[1] for r, c in cells)


def test_error_maps_sit_under_their_image():
    layout = plots.sheet_layout(16, 4)
    for k in range(16):
        r, c = layout.place(k, 0)
        assert [layout.place(k, p) for p in range(4)] == [(r + p, c) for p in range(4)]
    assert layout.place(6, 0) == (4, 0)  # the seventh image opens the second band


def test_layout_refuses_nothing_to_show():
    with pytest.raises(ValueError, match="images=0"):
        plots.sheet_layout(0, 3)


def images(n, size=48, seed=0):
    rng = np.random.default_rng(seed)
    base = rng.random((size, size, 3))
    return base, [np.clip(base + 0.03 * rng.standard_normal(base.shape), 0, 1) for _ in range(n)]


def test_the_sheet_has_at_most_max_columns_and_one_colour_bar():
    base, outs = images(20)
    labels = np.zeros(base.shape[:2], np.uint8)
    labels[:, :24] = 1
    labels[:, 24:] = 2
    labels[:, 22:27] |= 4
    fig = plots.contact_sheet({"thin_lens": base}, {f"method {k} - GT": o for k, o in enumerate(outs)}, crop=4,
                              title="scene (hci, alpha_s = 4)", regions=labels)
    titled = [ax for ax in fig.axes if ax.get_title()]
    assert len(titled) == 21
    lefts = {round(ax.get_position().x0, 4) for ax in titled}
    assert len(lefts) <= plots.MAX_COLUMNS
    bars = [ax for ax in fig.axes if ax.get_label() == plots.COLOUR_BAR]
    assert len(bars) == 1
    assert "thin_lens" in bars[0].get_xlabel() and "0.1" in bars[0].get_xlabel()
    width, height = fig.get_size_inches()
    top = max(ax.get_position().y1 for ax in titled)
    assert (1 - top) * height < 1.0  # the title and the panel titles, no blank band
    plots.pyplot().close(fig)


def test_sheet_rows_show_gt_and_estimated_in_table_order():
    g = pd.DataFrame({"method": ["spatio_angular", "spatio_angular", "sas", "fdl_tuned", "sibr", "sibr", "sibr"],
                      "disparity": ["estimated", "gt", "none", "gt", "gt", "estimated", "gt+noise0.1"],
                      "case_key": ["sa-e", "sa-g", "sas", "fdlt", "sibr-g", "sibr-e", "sibr-n"]})
    assert [k for _, _, k in plots.sheet_rows(g)] == ["sas", "fdlt", "sibr-g", "sa-g", "sibr-e", "sa-e"]


def test_visuals_from_a_run_folder_label_a_plugin(tmp_path):
    run = RunFolder(tmp_path / "run")
    run.create_cases()
    run.reference_image("k", "thin_lens").parent.mkdir(parents=True, exist_ok=True)
    base, outs = images(3)
    iio.imwrite(run.reference_image("k", "thin_lens"), (base * 255).astype(np.uint8))
    rows = []
    for (m, d), img in zip([("sas", "none"), ("t_sheet_plugin", "gt"), ("t_sheet_plugin", "estimated")], outs):
        key = f"{m}-{d}"
        iio.imwrite(run.case_image(key), (img * 255).astype(np.uint8))
        rows.append({"preset": "hci", "scene": "s", "scene_key": "k", "method": m, "disparity": d, "alpha_s": 2,
                     "status": "ok", "seconds": 0.1, "case_key": key, "crop": 2})
    captured = []

    def keep(fig, path, dpi=110):
        captured.append([ax.get_title() for ax in fig.axes if ax.get_title()])
        plots.pyplot().close(fig)
        return path

    try:
        @register_method("t_sheet_plugin", label="Sheet plugin")
        def plugin(lf, request, params):
            return np.zeros((2, 2, 3), np.float32)

        import unittest.mock

        with unittest.mock.patch.object(plots, "save_figure", keep):
            written = plots.visuals(pd.DataFrame(rows), tmp_path / "out", run)
    finally:
        METHODS.unregister("t_sheet_plugin")
    assert [p.name for p in written] == ["visual_s.png"]
    assert captured == [["thin_lens", "SAS", "Sheet plugin - GT", "Sheet plugin"]]
