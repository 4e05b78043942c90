"""How ``lfbench stats`` and ``lfbench ablation`` read their input: a results file read once, whole (no pandas
DtypeWarning on a column whose type changes down the file), and the bootstrap's resamples bounded."""

from __future__ import annotations

import tracemalloc
import warnings

import numpy as np
import pandas as pd
import pytest

from lfbench.cli import main
from lfbench.report import ablation, stats

#: pandas' C parser (low_memory=True) types a column chunk by chunk, 2**18 rows a chunk: a column empty in the first
#: chunk (float NaN) and text in the next is typed twice, with a DtypeWarning.
CHUNK_ROWS = 2 ** 18


def mixed_category_results(path, scenes: int = 6):
    """A long results file whose `category` column is empty for its first CHUNK_ROWS rows (skipped padding) and text
    after them, where two methods are scored on `scenes` scenes at three focal planes (A 1 dB above B)."""
    pad = pd.DataFrame({"suite": "t", "preset": "hci", "scene": "pad", "method": "sas", "alpha_s": 2,
                        "disparity": "none", "reference": "thin_lens", "metric": "psnr", "value": np.nan,
                        "status": "skipped", "focus": 0.0, "focus_full": 0.0, "d_min": -2.0, "d_max": 2.0,
                        "category": ""}, index=range(CHUNK_ROWS))
    rng = np.random.default_rng(3)
    rows = []
    for s in range(scenes):
        base = 30 + rng.normal(0, 2)
        for focus in (2.0, 0.0, -2.0):
            for m, v in (("A", base + 1 + rng.normal(0, 0.05)), ("B", base)):
                rows.append({"suite": "t", "preset": "hci", "scene": f"s{s}", "method": m, "alpha_s": 2,
                             "disparity": "gt", "reference": "thin_lens", "metric": "psnr", "value": v,
                             "status": "ok", "focus": 2 * focus, "focus_full": focus, "d_min": -2.0, "d_max": 2.0,
                             "category": "glossy"})
    pd.concat([pad, pd.DataFrame(rows)], ignore_index=True).to_csv(path, index=False)
    return path


@pytest.fixture(scope="module")
def mixed(tmp_path_factory):
    return mixed_category_results(tmp_path_factory.mktemp("mixed") / "results.csv")


def test_the_file_is_one_pandas_warns_on(mixed):
    """The fixture is what the `hard` and `ablation` results are: pandas' default read warns on it."""
    with pytest.warns(pd.errors.DtypeWarning, match="category"):
        pd.read_csv(mixed)


@pytest.mark.parametrize("read", [stats.read_scores, ablation.read_ablation_scores], ids=["stats", "ablation"])
def test_a_mixed_type_category_column_reads_without_a_warning(mixed, read):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        scores = read(mixed)
    assert sorted(scores["method"].unique()) == ["A", "B"] and len(scores) == 2 * 6 * 3


def test_the_ablation_reads_its_file_once(mixed, monkeypatch):
    calls = []
    original = pd.read_csv

    def counted(*args, **kwargs):
        calls.append(args[0] if args else kwargs.get("filepath_or_buffer"))
        return original(*args, **kwargs)

    monkeypatch.setattr(pd, "read_csv", counted)
    scores = ablation.read_ablation_scores(mixed)
    assert len(calls) == 1
    assert set(scores["rule"]) == {"near", "middle", "far"}


def test_the_resamples_are_bounded_in_the_options():
    assert stats.StatsOptions(n_resamples=stats.MAX_RESAMPLES).n_resamples == stats.MAX_RESAMPLES
    for bad in (0, stats.MAX_RESAMPLES + 1, 2.5, True):
        with pytest.raises(ValueError, match=rf"n_resamples must be a whole number from 1 to {stats.MAX_RESAMPLES}, "
                                             rf"got {bad!r}"):
            stats.StatsOptions(n_resamples=bad)


def test_the_bound_holds_the_memory_it_states():
    """MAX_RESAMPLES on 32 scenes (the largest committed family): about 49 MiB (16 bytes x resamples x scenes)."""
    d = np.random.default_rng(0).normal(1.0, 1.0, 32)
    stats.mean_interval(d, stats.StatsOptions(n_resamples=99))  # scipy imported before the count
    tracemalloc.start()
    try:
        low, high, method, _ = stats.mean_interval(d, stats.StatsOptions(n_resamples=stats.MAX_RESAMPLES))
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert method == "BCa" and low < d.mean() < high
    assert 16 * stats.MAX_RESAMPLES * 32 * 0.8 < peak < 16 * stats.MAX_RESAMPLES * 32 * 1.5


@pytest.mark.parametrize("command", ["stats", "ablation"])
def test_the_commands_refuse_too_many_resamples_before_any_work(tmp_path, capsys, command):
    path = tmp_path / "results.csv"
    pd.DataFrame({"preset": ["hci"]}).to_csv(path, index=False)  # never read: the options are checked first
    out = tmp_path / "never"
    assert main([command, str(path), "--out", str(out), "--resamples", str(stats.MAX_RESAMPLES + 1)]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and f"from 1 to {stats.MAX_RESAMPLES}" in err and "100001" in err
    assert not out.exists()
