"""lfbench refocus --subsample: a refused request quotes what the user typed beside the sub-grid's values."""

from __future__ import annotations

import pytest

from lfbench.cli import main
from lfbench.evaluate.bench import two_plane_lightfield


@pytest.fixture(scope="module")
def lf5(tmp_path_factory):
    return two_plane_lightfield(5, 32, 1, seed=1).save(tmp_path_factory.mktemp("lf") / "lf5")


@pytest.mark.parametrize("focus, aperture, library", [("0.5", "6", "rho_A=3 view steps"),
                                                       ("40", "2", "d_F=80 px/view")])
def test_a_refused_request_on_a_subgrid_quotes_the_typed_values(lf5, tmp_path, capsys, focus, aperture, library):
    code = main(["refocus", str(lf5), "--method", "sas", "--focus", focus, "--aperture", aperture,
                 "--subsample", "2", "--out", str(tmp_path / "o.png")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1, err
    assert library in err and f"--focus {focus} and --aperture {aperture} as typed" in err
    assert not (tmp_path / "o.png").exists()


def test_without_subsample_the_message_is_the_librarys_alone(lf5, tmp_path, capsys):
    code = main(["refocus", str(lf5), "--method", "sas", "--focus", "0.5", "--aperture", "9",
                 "--out", str(tmp_path / "o.png")])
    err = capsys.readouterr().err
    assert code == 2 and "rho_A=9" in err and "as typed" not in err
