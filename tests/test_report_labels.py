"""Display labels of plugins in the report, and the one order of the rows of every table.

A throwaway method registered here with ``label=`` shows that label in tables.md and in the legend of
speed_vs_error.png; one without a label shows its name; a results file naming a method no registry holds
(a plugin that cannot be imported now) still renders under the raw name.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from lfbench import register_method
from lfbench.refocusing.registry import METHODS
from lfbench.report import plots, published, scores, tables


@pytest.fixture
def plugins():
    """Two throwaway methods, one with a label and one without, unregistered afterwards."""
    names = ("t_label_fancy", "t_label_plain")
    try:
        @register_method("t_label_fancy", label="Zebra filter", summary="test plugin with a label")
        def fancy(lf, request, params):
            return np.zeros((2, 2, 3), np.float32)

        @register_method("t_label_plain", summary="test plugin without a label")
        def plain(lf, request, params):
            return np.zeros((2, 2, 3), np.float32)

        yield names
    finally:
        for n in names:
            METHODS.unregister(n)


def results(pairs) -> pd.DataFrame:
    """Two scenes, alpha_s 2 and 4, one row per (method, disparity, alpha_s, scene)."""
    rows = []
    for i, (m, d) in enumerate(pairs):
        for a in (2, 4):
            for k, scene in enumerate(("A", "B")):
                psnr = 30.0 + i + k
                rows.append({"suite": "t", "preset": "hci", "scene": scene, "method": m, "alpha_s": a, "disparity": d,
                             "reference": "thin_lens", "psnr": psnr, "ssim": 0.9 + psnr / 1000,
                             "seconds": 0.1 * (1 + i), "status": "ok", "case_key": f"{m}-{d}-{a}-{scene}"})
    return pd.DataFrame(rows)


def test_builtin_names_do_not_change():
    assert tables.row_label("sas", "none") == "SAS"
    assert tables.row_label("spatio_angular", "gt") == "Ours (lfbench) - GT"
    assert tables.row_label("spatio_angular_ms", "estimated") == "Ours w/ MS (lfbench)"
    assert tables.row_label("slfr_gt", "gt") == "SLFR - GT"
    assert all(published.method_label(m) == published.PAPER_NAMES[m] for m in published.METHOD_ORDER)


def test_a_registered_label_names_the_row(plugins):
    assert tables.row_label("t_label_fancy", "gt") == "Zebra filter - GT"
    assert tables.row_label("t_label_fancy", "estimated") == "Zebra filter"
    assert tables.row_label("t_label_plain", "gt") == "t_label_plain - GT"


def test_an_unregistered_method_keeps_its_name():
    assert "t_label_gone" not in METHODS
    assert tables.row_label("t_label_gone", "estimated") == "t_label_gone"


def test_a_label_that_repeats_a_paper_label_says_whose_it_is():
    try:
        @register_method("t_label_sas", label="SAS")
        def fake(lf, request, params):
            return np.zeros((2, 2, 3), np.float32)

        assert tables.row_label("t_label_sas", "none") == "SAS (t_label_sas)"
    finally:
        METHODS.unregister("t_label_sas")


def test_a_broken_registry_falls_back_to_the_name(monkeypatch):
    def broken(name):
        raise RuntimeError("plugins cannot be loaded")

    monkeypatch.setattr(METHODS, "get", broken)
    monkeypatch.setattr(type(METHODS), "__contains__", lambda self, name: True)
    assert published.method_label("t_label_whatever") == "t_label_whatever"
    assert published.method_label("sas") == "SAS"  # built-ins never ask the registry


def test_the_row_order_rule(plugins):
    pairs = {("t_label_fancy", "estimated"), ("t_label_plain", "gt"), ("sas", "none"), ("spatio_angular", "gt"),
             ("spatio_angular", "estimated"), ("t_label_fancy", "gt"), ("fdl", "none"), ("t_label_gone", "gt"),
             ("sibr", "estimated"), ("t_label_plain", "estimated")}
    got = [tables.row_label(m, d) for m, d in tables.row_order(pairs)]
    assert got == [
        # ground truth or no disparity: built-ins in METHOD_ORDER, then plugins by label (case-insensitive)
        "SAS", "FDL", "Ours (lfbench) - GT", "t_label_gone - GT", "t_label_plain - GT", "Zebra filter - GT",
        # then the rest, in the same order
        "SIBR", "Ours (lfbench)", "t_label_plain", "Zebra filter",
    ]


def test_builtin_order_is_the_previous_one():
    """For built-ins the rule is the one the committed reports were written with."""
    pairs = {(m, d) for m in published.METHOD_ORDER for d in ("gt", "estimated", "none")} | {("zz_x", "gt")}

    def previous(p):
        m, d = p
        return ({"gt": 0, "none": 0}.get(d, 1), published.METHOD_ORDER.index(m) if m in published.METHOD_ORDER else 99,
                m, d)

    assert tables.row_order(pairs) == sorted(pairs, key=previous)


def test_tables_and_scores_show_the_label(plugins, tmp_path):
    df = results([("sas", "none"), ("t_label_fancy", "gt"), ("t_label_plain", "gt"), ("spatio_angular", "gt"),
                  ("t_label_fancy", "estimated"), ("spatio_angular", "estimated")])
    tables.write_tables(df, tmp_path)
    md = (tmp_path / "tables.md").read_text()
    assert "| Zebra filter - GT |" in md and "| Zebra filter |" in md and "| t_label_plain - GT |" in md
    assert "t_label_fancy" not in md.split("## Warnings")[0]
    section = md.split("## hci: PSNR / SSIM against `thin_lens`")[1].split("Noise floor")[0]
    order = [line.split(" | ")[0].lstrip("| ") for line in section.splitlines() if line.startswith("| ")][1:]
    assert order == ["SAS", "Ours (lfbench) - GT", "t_label_plain - GT", "Zebra filter - GT", "Ours (lfbench)",
                     "Zebra filter"]
    tex = (tmp_path / "tables.tex").read_text()
    assert "Zebra filter - GT" in tex
    scores.write_all(df, tmp_path)
    assert "| Zebra filter - GT |" in (tmp_path / "scenes.md").read_text()


def test_the_plot_legend_shows_the_label(plugins, tmp_path, monkeypatch):
    shown = {}

    def keep(fig, path, dpi=110):
        shown["legend"] = [t.get_text() for legend in fig.legends for t in legend.get_texts()]
        plots.pyplot().close(fig)
        return path

    monkeypatch.setattr(plots, "save_figure", keep)
    df = results([("sas", "none"), ("t_label_fancy", "gt"), ("t_label_plain", "estimated")])
    plots.speed_vs_error(df, tmp_path / "speed_vs_error.png")
    assert {"SAS", "Zebra filter - GT", "t_label_plain"} <= set(shown["legend"])


def test_a_results_file_of_an_unregistered_method_renders(tmp_path):
    df = results([("sas", "none"), ("t_label_gone", "gt"), ("t_label_gone", "estimated")])
    tables.write_tables(df, tmp_path)
    md = (tmp_path / "tables.md").read_text()
    assert "| t_label_gone - GT |" in md and "| t_label_gone |" in md
    plots.speed_vs_error(df, tmp_path / "speed_vs_error.png")
    assert (tmp_path / "speed_vs_error.png").stat().st_size > 0
    assert not math.isnan(tables.score_table(df, "hci", "thin_lens")["rows"][1][1][2]["psnr"])
