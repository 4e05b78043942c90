"""A per-case time limit: the suite's `case_timeout_s`, `lfbench run --case-timeout`; a slow case fails, the run goes on."""

from __future__ import annotations

import math
import signal
import threading
import time
import warnings

import pytest

from lfbench.cli import main
from lfbench.evaluate.cases import TimeLimit, enforceable_timeout
from lfbench.evaluate.runner import RunOptions, run_suite
from lfbench.evaluate.suite import SuiteError
from lfbench.refocusing.registry import METHODS, register_method

from .test_cli_run import write_suite
from .test_runner import plugins, tiny_suite  # noqa: F401  (registers the test methods)

needs_alarm = pytest.mark.skipif(not hasattr(signal, "setitimer"), reason="no SIGALRM on this platform")


def _sleeps(lf, request, params):
    time.sleep(60)


def _swallows(lf, request, params):
    """Catches the time limit's exception once, then returns an image late."""
    try:
        time.sleep(60)
    except Exception:
        pass
    time.sleep(0.05)
    return lf.centre


@pytest.fixture
def slow_methods():
    register_method("t_sleeps", needs="none", summary="test: sleeps for a minute")(_sleeps)
    register_method("t_swallows", needs="none", summary="test: catches the time limit")(_swallows)
    yield
    for m in ("t_sleeps", "t_swallows"):
        METHODS.unregister(m)


@needs_alarm
def test_a_sleeping_method_times_out_and_the_run_goes_on(tmp_path, slow_methods):
    suite = tiny_suite(tmp_path, methods=("t_sleeps", "t_mean", "t_swallows"), case_timeout_s=0.2)
    assert suite.case_timeout_s == 0.2
    t0 = time.monotonic()
    df = run_suite(suite, out=tmp_path / "out", progress=False)
    assert time.monotonic() - t0 < 30  # 8 slow cases of 0.2 s, not 8 minutes
    for m in ("t_sleeps", "t_swallows"):
        rows = df[df["method"] == m]
        assert len(rows) == 4 and (rows["status"] == "failed").all()
        assert (rows["error"] == f"method {m!r} timed out after 0.2 s (case_timeout_s)").all()
    assert (df[df["method"] == "t_mean"]["status"] == "ok").all()  # the cases after a timed-out one ran
    assert signal.getsignal(signal.SIGALRM) in (signal.SIG_DFL, None)  # the handler is put back
    assert signal.getitimer(signal.ITIMER_REAL) == (0.0, 0.0)


@needs_alarm
def test_the_option_overrides_the_suite_and_the_cli_reports_the_timeout(tmp_path, capsys, slow_methods):
    suite = write_suite(tmp_path)
    suite.write_text(suite.read_text().replace('methods = ["t_mean", "t_centre"]',
                                               'methods = ["t_mean", "t_sleeps"]\ncase_timeout_s = 3600'))
    out = tmp_path / "out"
    assert main(["run", str(suite), "--out", str(out), "--no-progress", "--case-timeout", "0.25"]) == 1
    text = capsys.readouterr().out
    assert "method 't_sleeps' timed out after 0.25 s (case_timeout_s)" in text
    assert "8 rows (4 ok, 0 skipped, 4 failed)" in text
    assert '"case_timeout_s": 0.25' in (out / "run.json").read_text()


def test_no_limit_by_default(tmp_path):
    suite = tiny_suite(tmp_path, methods=("t_mean",))
    assert suite.case_timeout_s is None and RunOptions().case_timeout is None
    df = run_suite(suite, out=tmp_path / "out", progress=False)
    assert (df["status"] == "ok").all()
    assert "case_timeout_s" not in (tmp_path / "out" / "run.json").read_text()


@pytest.mark.parametrize("bad", [True, "10", 0, -1, math.inf, math.nan, 1e8, [1]])
def test_the_suite_key_is_checked(tmp_path, bad):
    with pytest.raises(SuiteError, match=r"case_timeout_s: expected a finite number of seconds > 0") as e:
        tiny_suite(tmp_path, case_timeout_s=bad)
    assert "\n" not in str(e.value)


@pytest.mark.parametrize("bad", [True, "10", 0, -2.5, math.inf, math.nan])
def test_the_option_is_checked(bad):
    with pytest.raises(ValueError, match=r"^--case-timeout: expected a finite number of seconds > 0"):
        RunOptions(case_timeout=bad)


def test_the_command_line_refuses_a_bad_limit_in_one_line(tmp_path, capsys):
    suite = write_suite(tmp_path)
    for bad in ("inf", "0", "-1", "nan"):
        assert main(["run", str(suite), "--out", str(tmp_path / "o"), "--case-timeout", bad]) == 2
        err = capsys.readouterr().err
        assert "--case-timeout" in err and len(err.strip().splitlines()) == 1
    with pytest.raises(SystemExit):  # not a number: argparse's error (exit 2)
        main(["run", str(suite), "--case-timeout", "ten"])
    assert not (tmp_path / "o").exists()


def test_outside_the_main_thread_it_warns_and_runs_without_a_limit():
    got = {}

    def in_thread():
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            got["value"] = enforceable_timeout(5.0)
        got["warnings"] = [str(w.message) for w in caught]

    t = threading.Thread(target=in_thread)
    t.start()
    t.join()
    assert got["value"] is None
    assert len(got["warnings"]) == 1 and "not enforced" in got["warnings"][0] and "main thread" in got["warnings"][0]
    assert enforceable_timeout(None) is None


@needs_alarm
def test_time_limit_restores_a_timer_that_was_running():
    fired = []
    previous = signal.signal(signal.SIGALRM, lambda *a: fired.append(1))
    try:
        signal.setitimer(signal.ITIMER_REAL, 0.5)
        with TimeLimit(5.0) as limit:
            pass
        assert not limit.fired
        left, _ = signal.getitimer(signal.ITIMER_REAL)
        assert 0 < left <= 0.5  # the earlier timer goes on
        time.sleep(0.7)
        assert fired == [1]  # and reached its own handler
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
