"""One marker and colour per method in every figure (lfbench.report.figures.method_style)."""

from __future__ import annotations

import pandas as pd

from lfbench.report.figures import method_style
from lfbench.report.published import METHOD_ORDER


def test_no_two_builtin_methods_share_marker_and_colour():
    styles = {m: method_style(m) for m in METHOD_ORDER}
    assert len(set(styles.values())) == len(styles), styles
    assert len({c for _, c in styles.values()}) == len(styles)  # a colour each: a legend reads without shapes


def test_a_methods_style_does_not_depend_on_which_methods_a_report_has():
    """The style comes from the name alone: the same in a report of two methods and one of all of them, and for
    a plugin the same from one process to the next (a hash of its name, not Python's salted hash)."""
    assert method_style("spatio_angular") == method_style("spatio_angular")
    import subprocess
    import sys

    code = "from lfbench.report.figures import method_style; print(method_style('my_plugin'))"
    other = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    assert other == str(method_style("my_plugin"))


def test_speed_vs_error_draws_each_method_in_its_style(tmp_path):
    from lfbench.report.plots import speed_vs_error
    import matplotlib.pyplot as plt

    rows = [{"preset": "hci", "reference": "thin_lens", "method": m, "disparity": d, "alpha_s": a, "status": "ok",
             "psnr": 30.0 + i + a, "seconds": 0.01 * (i + 1)}
            for i, m in enumerate(["sas", "spatio_angular"]) for d in ("gt",) for a in (2, 4)]
    captured = {}
    real_legend = plt.Figure.legend

    def legend(self, *args, handles=(), **kw):
        captured["handles"] = handles
        return real_legend(self, *args, handles=handles, **kw)

    plt.Figure.legend = legend
    try:
        speed_vs_error(pd.DataFrame(rows), tmp_path / "s.png")
    finally:
        plt.Figure.legend = real_legend
    by_label = {h.get_label(): h for h in captured["handles"]}
    from lfbench.report.tables import row_label

    for m in ("sas", "spatio_angular"):
        h = by_label[row_label(m, "gt")]
        assert h.get_marker() == method_style(m)[0] and h.get_markerfacecolor() == method_style(m)[1], m
