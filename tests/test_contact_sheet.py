"""Contact sheets (visual_<scene>_sheet<k>_<kind>.png): at most MAX_METHODS outputs of one kind of disparity a sheet,
at most MAX_COLUMNS images a band, error maps under their images, one colour bar stating the error's scale, no blank
band above."""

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
    layout = plots.sheet_layout(images, 4, max_columns=7)
    assert (layout.bands, layout.columns) == (bands, columns)
    assert layout.shape == (4 * bands, columns)
    cells = {layout.place(k, p) for k in range(images) for p in range(4)}
    assert len(cells) == 4 * images  # no two panels share a cell
    assert all(r < layout.shape[0] and c < layout.shape[1] for r, c in cells)


def test_two_references_and_max_methods_outputs_fit_one_band():
    layout = plots.sheet_layout(2 + plots.MAX_METHODS, 4)
    assert (layout.bands, layout.columns) == (1, 2 + plots.MAX_METHODS)


def test_error_maps_sit_under_their_image():
    layout = plots.sheet_layout(16, 4, max_columns=7)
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
    assert [p.name for p in written] == ["visual_s_sheet1_none.png", "visual_s_sheet2_gt.png",
                                         "visual_s_sheet3_estimated.png"]
    assert captured == [["thin_lens", "SAS"], ["thin_lens", "Sheet plugin - GT"], ["thin_lens", "Sheet plugin"]]


def paper_like_rows():
    """The outputs of one scene of the paper suite: 3 methods without disparity, 11 with ground truth, 9 estimated,
    one on a perturbed ground truth."""
    none = ["sas", "fdl", "slfr"]
    gt = ["synth_sas", "fdl_tuned", "slfr_gt", "sibr", "sibr_paper", "sibr_scatter", "spatio_angular_pyramid",
          "spatio_angular_paper", "spatio_angular_paper_ms", "spatio_angular", "spatio_angular_ms"]
    est = [m for m in gt if m not in ("fdl_tuned", "slfr_gt")]
    pairs = [(m, "none") for m in none] + [(m, "gt") for m in gt] + [(m, "estimated") for m in est]
    pairs.append(("spatio_angular", "gt+noise0.1"))
    g = pd.DataFrame({"method": [m for m, _ in pairs], "disparity": [d for _, d in pairs],
                      "case_key": [f"{m}-{d}" for m, d in pairs]})
    return g


def test_sheets_hold_one_kind_of_disparity_and_at_most_max_methods():
    rows = plots.sheet_rows(paper_like_rows())
    parts = plots.sheets(rows)
    assert [(kind, len(part)) for kind, part in parts] == [("none", 3), ("gt", 6), ("gt", 5), ("estimated", 5),
                                                          ("estimated", 4)]
    for kind, part in parts:
        assert {plots.sheet_kind(d) for _, d, _ in part} == {kind} and len(part) <= plots.MAX_METHODS
    assert [r for _, part in parts for r in part] == [r for r in rows if r[1] == "none"] + \
        [r for r in rows if r[1] == "gt"] + [r for r in rows if r[1] == "estimated"]  # each once, in table order
    # the perturbed source is shown only where a method has none of gt, none, estimated (sheet_rows)
    assert plots.sheets([("m", "gt+noise0.1", "k")]) == [("other", [("m", "gt+noise0.1", "k")])]


def test_a_kind_is_spread_evenly_over_its_sheets():
    rows = [(f"m{k}", "gt", str(k)) for k in range(13)]
    assert [len(part) for _, part in plots.sheets(rows)] == [5, 5, 3]
    assert [len(part) for _, part in plots.sheets(rows, max_methods=4)] == [4, 4, 4, 1]
    assert [len(part) for _, part in plots.sheets(rows[:6])] == [6]
    with pytest.raises(ValueError, match="max_methods must be a whole number >= 1, got 0"):
        plots.sheets(rows, max_methods=0)


def test_sheet_names_sort_in_the_order_of_the_sheets():
    kinds = [kind for kind, _ in plots.sheets(plots.sheet_rows(paper_like_rows()))]
    names = plots.sheet_names("visual_layers_1", kinds)
    assert names[:2] == ["visual_layers_1_sheet1_none.png", "visual_layers_1_sheet2_gt.png"]
    assert sorted(names) == names and len(set(names)) == len(names)
    many = plots.sheet_names("visual_x", ["gt"] * 12)
    assert many[0] == "visual_x_sheet01_gt.png" and sorted(many) == many
