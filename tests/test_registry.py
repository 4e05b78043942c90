"""The method registry: built-ins, the README example through LFBENCH_METHODS_PATH, entry points, errors."""

from __future__ import annotations

import re
import textwrap
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

import numpy as np
import pytest

import lfbench
from lfbench.core import plugins
from lfbench.refocusing import registry
from lfbench.refocusing.registry import METHODS, Registry
from tests.conftest import plane_lightfield

README = Path(__file__).resolve().parent.parent / "methods" / "README.md"


def readme_example() -> str:
    m = re.search(r"```python\n(.*?)```", README.read_text(), re.S)
    assert m, "methods/README.md has no python example"
    return m.group(1)


def test_builtins_registered_with_needs_and_params():
    names = METHODS.names()
    for n in ("sas", "spatio_angular", "spatio_angular_ms", "sibr"):
        assert n in names
    assert METHODS.get("sas").needs.value == "none"
    for n in ("spatio_angular", "spatio_angular_ms", "sibr"):
        assert METHODS.get(n).needs.value == "centre"
    table = dict((r[0], r[2]) for r in METHODS.get("spatio_angular").parameter_table())
    assert table["interpolation"] == "bilinear" and table["aperture_shape"] == "disk"


def test_readme_example_loads_from_methods_path_and_runs(tmp_path, monkeypatch):
    code = readme_example()
    assert len(code.strip().splitlines()) < 30
    (tmp_path / "centre_view.py").write_text(code)
    monkeypatch.setenv(registry.PATH_VARIABLE, str(tmp_path))
    try:
        METHODS.load_plugins(force=True)
        spec = METHODS.get("centre_view")
        assert spec.source == str(tmp_path / "centre_view.py")
        lf = plane_lightfield(3, 3, 16, 16, d=0.5)
        img = lfbench.refocus(lf, "centre_view", focus=0.5, aperture=1.0, gain=2.0)
        assert np.allclose(img, 2 * lf.centre)
        with pytest.raises(ValueError, match="gain"):
            lfbench.refocus(lf, "centre_view", focus=0.5, aperture=1.0, gain=-1.0)
    finally:
        METHODS.unregister("centre_view")


def test_duplicate_name_is_an_error():
    reg = Registry()
    reg._loaded = True  # no plugin discovery for this private registry

    @dataclass(frozen=True)
    class P:
        pass

    reg.register("twice", params=P)(lambda lf, r, p: None)
    with pytest.raises(ValueError, match="registered twice"):
        reg.register("twice", params=P)(lambda lf, r, p: None)
    with pytest.raises(ValueError, match="registered twice"):
        METHODS.register("sas")(lambda lf, r, p: None)


def test_unknown_name_did_you_mean():
    lf = plane_lightfield(3, 3, 16, 16, d=0.5)
    with pytest.raises(KeyError, match="did you mean 'spatio_angular'"):
        lfbench.refocus(lf, "spatio_angulr", focus=0.5, aperture=1.0)


def test_broken_plugin_warns_not_crashes(tmp_path, monkeypatch):
    (tmp_path / "broken.py").write_text("raise RuntimeError('plugin exploded on import')\n")
    (tmp_path / "fine.py").write_text(
        textwrap.dedent(
            """
            from lfbench import register_method
            @register_method("fine_after_broken")
            def fine(lf, request, params):
                return lf.centre
            """
        )
    )
    monkeypatch.setenv(registry.PATH_VARIABLE, str(tmp_path))
    try:
        with pytest.warns(RuntimeWarning, match="broken.py failed to load"):
            METHODS.load_plugins(force=True)
        assert any("plugin exploded" in e for e in METHODS.errors.values())
        assert "fine_after_broken" in METHODS  # the rest still loads
        assert "sas" in METHODS
    finally:
        METHODS.unregister("fine_after_broken")
        METHODS.errors.pop(str(tmp_path / "broken.py"), None)


def test_entry_point_plugin(tmp_path, monkeypatch):
    (tmp_path / "lfbench_ep_demo.py").write_text(
        "from lfbench import register_method\n"
        "@register_method('ep_demo')\n"
        "def ep_demo(lf, request, params):\n"
        "    return lf.centre * 0 + 0.25\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    ep = metadata.EntryPoint(name="ep_demo", value="lfbench_ep_demo", group=registry.ENTRY_POINT_GROUP)
    monkeypatch.setattr(plugins.metadata, "entry_points", lambda group=None: [ep] if group == registry.ENTRY_POINT_GROUP else [])
    try:
        METHODS.load_plugins(force=True)
        assert METHODS.get("ep_demo").source.startswith("entry point ep_demo")
        lf = plane_lightfield(3, 3, 8, 8, d=0.0)
        assert np.allclose(lfbench.refocus(lf, "ep_demo", focus=0.0, aperture=1.0), 0.25)
    finally:
        METHODS.unregister("ep_demo")


def test_builtin_plugins_have_one_import_identity():
    """`methods` (the checkout folder) and `lfbench_methods` (installed) are one package: no double registration."""
    import subprocess
    import sys

    code = (
        "import lfbench\n"
        "names = lfbench.METHODS.names()\n"
        "import methods.sas, lfbench_methods.sas\n"
        "from methods import fdl\n"
        "import lfbench_methods.fdl\n"
        "assert methods.sas is lfbench_methods.sas and fdl is lfbench_methods.fdl\n"
        "lfbench.METHODS.load_plugins(force=True)\n"
        "assert lfbench.METHODS.names() == names, lfbench.METHODS.names()\n"
        "assert not lfbench.METHODS.errors, lfbench.METHODS.errors\n"
        "print('ok', len(names))\n"
    )
    root = Path(__file__).resolve().parent.parent
    out = subprocess.run([sys.executable, "-c", code], cwd=root, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and out.stdout.startswith("ok"), out.stderr[-2000:]


@pytest.mark.parametrize("name", ["", 5, None, "my method/../x", "a/b", "a b", ".hidden", "-x", "tab\tname", "new\n"])
def test_bad_names_are_refused_with_one_message(name):
    with pytest.raises(plugins.PluginNameError, match=r"method name .* is not valid: it must be a non-empty string") as e:
        lfbench.register_method(name)
    assert isinstance(e.value, ValueError) and isinstance(e.value, TypeError)
    assert name not in METHODS.names()


def test_names_of_letters_digits_underscores_dashes_and_dots_are_valid():
    reg = Registry()
    reg._loaded = True  # no plugin discovery for this private registry
    for name in ("sas", "fdl_tuned", "_nan", "t_bench2", "my-method.v2", "3d"):
        reg.register(name)(lambda lf, r, p: None)
    assert reg.names() == sorted(["sas", "fdl_tuned", "_nan", "t_bench2", "my-method.v2", "3d"])
    with pytest.raises(TypeError, match="params of method 'x' must be a dataclass"):
        reg.register("x", params=plugins.NoParams())  # an instance, not the class
