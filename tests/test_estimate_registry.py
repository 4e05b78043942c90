"""The estimator registry: built-ins, plugins from LFBENCH_ESTIMATORS_PATH and entry points, contained failures, names."""

from __future__ import annotations

import textwrap
import warnings
from dataclasses import dataclass
from importlib import metadata

import numpy as np
import pytest

from lfbench.estimate import (
    ESTIMATORS,
    ParameterError,
    UnknownEstimatorError,
    estimate_disparity,
    estimate_with_confidence,
    registry,
)
from lfbench.estimate.registry import EstimatorRegistry, PluginNameError
from tests.conftest import plane_lightfield

PLUGIN = '''
"""A test estimator: a constant disparity."""
from dataclasses import dataclass

import numpy as np

from lfbench.estimate import register_estimator


@dataclass(frozen=True)
class ConstantParams:
    value: float = 0.25


@register_estimator("constant_test", params=ConstantParams, needs_views="all", summary="a constant map")
def constant(lf, p):
    return np.full(lf.image_shape, p.value, np.float32)
'''


@pytest.fixture
def lf():
    return plane_lightfield(3, 3, 32, 32, d=0.5)


def _rescan(monkeypatch, folder) -> None:
    monkeypatch.setenv(registry.PATH_VARIABLE, str(folder))
    ESTIMATORS.load_plugins(force=True)


def test_builtins_are_registered_with_needs_parameters_and_source():
    assert {"flow", "plane_sweep"} <= set(ESTIMATORS.names())
    flow, sweep = ESTIMATORS.get("flow"), ESTIMATORS.get("plane_sweep")
    assert flow.needs_views.value == "cross" and sweep.needs_views.value == "all"
    assert flow.source == "builtin:flow" and sweep.source == "builtin:plane_sweep"
    table = {name: default for name, _, default in sweep.parameter_table()}
    assert table["d_range"] is None and table["occlusion"] is True
    assert {name for name, _, _ in flow.parameter_table()} >= {"patch_size", "radius", "levels"}
    assert flow.summary and sweep.summary
    assert not ESTIMATORS.errors, ESTIMATORS.errors


def test_plugin_from_the_path_variable_appears_and_runs(tmp_path, monkeypatch, lf):
    (tmp_path / "constant_test.py").write_text(PLUGIN)
    try:
        _rescan(monkeypatch, tmp_path)
        spec = ESTIMATORS.get("constant_test")
        assert spec.source == str(tmp_path / "constant_test.py")
        assert spec.summary == "a constant map"
        d = estimate_disparity(lf, "constant_test", value=-0.5)
        assert d.dtype == np.float32 and d.shape == lf.image_shape and np.all(d == -0.5)
        d_all, c = estimate_with_confidence(lf, "constant_test", views="all")
        assert d_all.shape == (3, 3, 32, 32) and np.all(d_all == 0.25) and c is None
    finally:
        ESTIMATORS.unregister("constant_test")


def test_broken_plugin_is_a_warning_and_its_registrations_are_rolled_back(tmp_path, monkeypatch):
    (tmp_path / "half_broken.py").write_text(textwrap.dedent('''
        from lfbench.estimate import register_estimator

        @register_estimator("registered_before_failing")
        def first(lf, p):
            return lf.centre[..., 0]

        raise RuntimeError("estimator plugin exploded on import")
    '''))
    (tmp_path / "exits.py").write_text("import sys\nsys.exit(3)\n")
    (tmp_path / "constant_test.py").write_text(PLUGIN)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            _rescan(monkeypatch, tmp_path)
        messages = [str(w.message) for w in caught if issubclass(w.category, RuntimeWarning)]
        assert any("half_broken.py failed to load: RuntimeError: estimator plugin exploded" in m for m in messages)
        assert any("exits.py failed to load: SystemExit: 3" in m for m in messages)  # even sys.exit is contained
        assert "registered_before_failing" not in ESTIMATORS  # rolled back
        assert "constant_test" in ESTIMATORS and "flow" in ESTIMATORS  # the rest still loads
    finally:
        ESTIMATORS.unregister("constant_test")
        for name in ("half_broken.py", "exits.py"):
            ESTIMATORS.errors.pop(str(tmp_path / name), None)


def test_keyboard_interrupt_in_a_plugin_goes_through(tmp_path, monkeypatch):
    (tmp_path / "interrupted.py").write_text("raise KeyboardInterrupt\n")
    monkeypatch.setenv(registry.PATH_VARIABLE, str(tmp_path))
    with pytest.raises(KeyboardInterrupt):
        ESTIMATORS.load_plugins(force=True)


def test_entry_point_plugin(tmp_path, monkeypatch, lf):
    (tmp_path / "lfbench_estimator_ep_demo.py").write_text(PLUGIN.replace("constant_test", "ep_constant"))
    monkeypatch.syspath_prepend(str(tmp_path))
    ep = metadata.EntryPoint(name="ep_constant", value="lfbench_estimator_ep_demo", group=registry.ENTRY_POINT_GROUP)
    from lfbench.core import plugins

    monkeypatch.setattr(plugins.metadata, "entry_points", lambda group=None: [ep] if group == registry.ENTRY_POINT_GROUP else [])
    try:
        ESTIMATORS.load_plugins(force=True)
        assert ESTIMATORS.get("ep_constant").source.startswith("entry point ep_constant")
        assert np.all(estimate_disparity(lf, "ep_constant") == 0.25)
    finally:
        ESTIMATORS.unregister("ep_constant")


def test_unknown_name_says_did_you_mean(lf):
    with pytest.raises(UnknownEstimatorError, match="did you mean 'plane_sweep'") as e:
        estimate_disparity(lf, "plane_swep")
    assert isinstance(e.value, ValueError) and isinstance(e.value, KeyError)
    with pytest.raises(ValueError, match="unknown estimator 'nothing_like_it'; known: .*flow"):
        estimate_disparity(lf, "nothing_like_it")


def test_unknown_parameter_names_it_and_the_valid_ones(lf):
    with pytest.raises(ParameterError, match=r"no parameter 'occlusoin' \(did you mean 'occlusion'\?\).*d_range"):
        estimate_disparity(lf, "plane_sweep", occlusoin=False)
    with pytest.raises(ValueError, match="'radius_px'.*eps, finest_scale"):
        estimate_disparity(lf, "flow", radius_px=2)


def test_duplicate_name_is_an_error():
    reg = EstimatorRegistry()
    reg._loaded = True  # no plugin discovery for this private registry

    @dataclass(frozen=True)
    class P:
        pass

    reg.register("twice", params=P)(lambda lf, p: None)
    with pytest.raises(ValueError, match="registered twice"):
        reg.register("twice", params=P)(lambda lf, p: None)
    with pytest.raises(ValueError, match="'flow' is registered twice"):
        ESTIMATORS.register("flow")(lambda lf, p: None)
    with pytest.raises(TypeError, match="must be a dataclass"):
        reg.register("no_dataclass", params=dict)


@pytest.mark.parametrize("name", ["", 5, "my estimator/../x", "a b", ".hidden"])
def test_bad_names_are_refused_with_the_registries_message(name):
    with pytest.raises(PluginNameError, match=r"estimator name .* is not valid: it must be a non-empty string"):
        ESTIMATORS.register(name)
    reg = EstimatorRegistry()
    reg._loaded = True
    reg.register("flow-v2.1")(lambda lf, p: None)
    assert reg.names() == ["flow-v2.1"]
