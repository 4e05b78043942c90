"""A cache that heals itself: every entry a run reads back carries its sha256; a bad one warns once, is moved
aside (never deleted) and is computed again; a good one is read as it is; an entry without a hash (an earlier
lfbench's) is accepted when it parses."""

from __future__ import annotations

import contextlib
import json
import warnings

import numpy as np
import pytest

import lfbench
import lfbench.refocusing.request as request_module
from lfbench.core import checked
from lfbench.core.checked import CacheEntryWarning
from lfbench.core.folder import verify_folder
from lfbench.evaluate.bench import two_plane_lightfield
from lfbench.evaluate.results import read_results
from lfbench.evaluate.runfolder import RunFolder
from lfbench.evaluate.runner import run_suite
from lfbench.evaluate.scene_prep import prepare_scene
from lfbench.evaluate.suite import parse_suite
from lfbench.refocusing.registry import METHODS, register_method
from lfbench.render.cache import load_cached

CALLS: list[str] = []


def _t_heal(lf, request, params):
    CALLS.append("t_heal")
    inside = (request.offsets ** 2).sum(-1) <= request.aperture ** 2 + 1e-9
    return lf.views[inside].mean(0)


@pytest.fixture(autouse=True, scope="module")
def plugins():
    METHODS.load_plugins()
    register_method("t_heal", needs="none", summary="test: plain mean")(_t_heal)
    yield
    METHODS.unregister("t_heal")


def _suite(tmp_path, references=("thin_lens",)):
    lf = two_plane_lightfield(5, 40, 1, seed=3)
    off = lf.view_offsets()
    lf.add_reference(0.0, 2.0, lf.views[(off ** 2).sum(-1) <= 4 + 1e-9].mean(0), renderer="test")
    folder = lf.save(tmp_path / "lf")
    return parse_suite({"name": "heal", "methods": ["t_heal"], "references": list(references), "repeats": 1,
                        "warmup": 1, "groups": [{"preset": "hci", "alpha_s": [1, 2],
                                                 "scenes": [{"lightfield": str(folder), "name": "twoplane"}]}]})


@contextlib.contextmanager
def no_cache_warnings():
    """Any CacheEntryWarning in the block fails the test."""
    with warnings.catch_warnings():
        warnings.simplefilter("error", CacheEntryWarning)
        yield


# ---------------------------------------------------------------- the run folder, through the runner
def test_empty_case_png_and_edited_psnr_are_recomputed(tmp_path):
    suite, out = _suite(tmp_path), tmp_path / "out"
    run = RunFolder(out)
    CALLS.clear()
    first = run_suite(suite, out=out, progress=False)
    assert len(CALLS) == 2 * 2  # two cases, warm-up + one repeat each
    keys = sorted(p.stem for p in run.cases.glob("*.json"))
    by_alpha = {run.read_record(k)["alpha_s"]: k for k in keys}
    assert all(checked.sidecar(run.case_record(k)).is_file() and checked.sidecar(run.case_image(k)).is_file()
               for k in keys)
    image_key, record_key = by_alpha[1], by_alpha[2]
    good_png = run.case_image(image_key).read_bytes()
    run.case_image(image_key).write_bytes(b"")  # 0 bytes
    rec = json.loads(run.case_record(record_key).read_text())
    original = rec["scores"]["thin_lens"]["metrics"]["psnr"]["value"]
    rec["scores"]["thin_lens"]["metrics"]["psnr"]["value"] = 99.0  # well-formed JSON, altered
    run.case_record(record_key).write_text(json.dumps(rec, indent=2))

    CALLS.clear()
    with pytest.warns(CacheEntryWarning) as caught:
        again = run_suite(suite, out=out, progress=False)
    messages = [str(w.message) for w in caught if issubclass(w.category, CacheEntryWarning)]
    assert len(messages) == 2, messages
    assert any(str(run.case_image(image_key)) in m and "moved aside" in m and "recomputed" in m for m in messages)
    assert any(str(run.case_record(record_key)) in m and "moved aside" in m for m in messages)
    assert len(CALLS) == 2 * 2  # both cases computed again
    assert (run.cases / "quarantine" / f"{image_key}.png").read_bytes() == b""  # kept, not deleted
    assert json.loads((run.cases / "quarantine" / f"{record_key}.json").read_text()) == rec
    assert run.case_image(image_key).read_bytes() == good_png
    fresh = json.loads(run.case_record(record_key).read_text())
    assert fresh["scores"]["thin_lens"]["metrics"]["psnr"]["value"] == pytest.approx(original)
    csv = read_results(out / "results.csv")
    assert 99.0 not in set(csv["psnr"])
    assert len(again) == len(first)


def test_entries_whose_hash_matches_are_read_without_recomputing(tmp_path):
    suite, out = _suite(tmp_path), tmp_path / "out"
    run_suite(suite, out=out, progress=False)
    CALLS.clear()
    with no_cache_warnings():
        df = run_suite(suite, out=out, progress=False)
    assert CALLS == [] and len(df) > 0


def test_legacy_entries_without_a_hash_are_accepted(tmp_path):
    suite, out = _suite(tmp_path), tmp_path / "out"
    run_suite(suite, out=out, progress=False)
    for side in RunFolder(out).cases.rglob("*" + checked.HASH_SUFFIX):
        side.unlink()  # what an earlier lfbench wrote
    CALLS.clear()
    with no_cache_warnings():
        run_suite(suite, out=out, progress=False)
    assert CALLS == []
    assert not list(RunFolder(out).cases.rglob("*" + checked.HASH_SUFFIX))  # not re-hashed behind the user's back


def test_legacy_case_png_that_does_not_parse_is_recomputed(tmp_path):
    suite, out = _suite(tmp_path), tmp_path / "out"
    run_suite(suite, out=out, progress=False)
    run = RunFolder(out)
    key = sorted(p.stem for p in run.cases.glob("*.json"))[0]
    checked.sidecar(run.case_image(key)).unlink()
    run.case_image(key).write_bytes(run.case_image(key).read_bytes()[:-20])  # truncated, no hash to tell
    CALLS.clear()
    with pytest.warns(CacheEntryWarning, match=str(run.case_image(key))):
        run_suite(suite, out=out, progress=False)
    assert len(CALLS) == 2
    assert checked.parse_png(run.case_image(key).read_bytes())


# ---------------------------------------------------------------- the dense-SAS reference in cases/refs/
def _prepare(suite, folder):
    lf = lfbench.load(suite.groups[0].scenes[0].source)
    return prepare_scene(suite, 0, lf, folder=folder, skey="hci-twoplane")


@pytest.fixture
def sas_calls(monkeypatch):
    real, calls = request_module.refocus, []

    def counting(lf, method, **kw):
        calls.append(method)
        return real(lf, method, **kw)

    monkeypatch.setattr(request_module, "refocus", counting)
    return calls


def _dense_sas_reference(tmp_path):
    """(suite, run folder, the dense-SAS reference as first computed, its cached .npy) of a fresh run folder."""
    if "sas" not in METHODS:
        pytest.skip("method 'sas' is not registered")
    suite = _suite(tmp_path, references=("dense_sas",))
    folder = RunFolder(tmp_path / "out")
    folder.create_cases()
    original = _prepare(suite, folder).references["dense_sas"]
    (npy,) = (folder.cases / "refs").glob("*-dense_sas-*.npy")
    return suite, folder, original, npy


def test_garbage_reference_npy_is_moved_aside_and_recomputed(tmp_path, sas_calls):
    suite, folder, original, npy = _dense_sas_reference(tmp_path)
    assert sas_calls == ["sas"]
    assert checked.sidecar(npy).is_file()

    with no_cache_warnings():
        np.testing.assert_array_equal(_prepare(suite, folder).references["dense_sas"], original)
    assert sas_calls == ["sas"]  # the hash matched: read, not recomputed

    npy.write_bytes(b"\x80\x04garbage that once asked for allow_pickle")
    with pytest.warns(CacheEntryWarning, match=str(npy)) as caught:
        again = _prepare(suite, folder).references["dense_sas"]
    assert len([w for w in caught if issubclass(w.category, CacheEntryWarning)]) == 1
    assert "moved aside" in str(caught[0].message)
    np.testing.assert_array_equal(again, original)
    assert sas_calls == ["sas", "sas"]
    assert (folder.cases / "quarantine" / "refs" / npy.name).read_bytes().startswith(b"\x80\x04garbage")

    checked.sidecar(npy).unlink()  # a legacy entry: accepted as it parses
    with no_cache_warnings():
        np.testing.assert_array_equal(_prepare(suite, folder).references["dense_sas"], original)
    assert sas_calls == ["sas", "sas"]


def test_pickled_reference_npy_is_never_unpickled(tmp_path, sas_calls):
    suite, folder, original, npy = _dense_sas_reference(tmp_path)
    checked.sidecar(npy).unlink()
    np.save(npy, np.array([{"a": 1}], dtype=object), allow_pickle=True)
    with pytest.warns(CacheEntryWarning, match=str(npy)):
        np.testing.assert_array_equal(_prepare(suite, folder).references["dense_sas"], original)


# ---------------------------------------------------------------- the estimates of the render cache
def test_estimate_cache_heals_and_matching_hash_is_reused(tmp_path, monkeypatch):
    import lfbench.estimate as E
    from lfbench.evaluate.estimates import estimate_for_case

    real, calls = E.estimate_disparity, []

    def counting(*a, **kw):
        calls.append(1)
        return real(*a, **kw)

    monkeypatch.setattr(E, "estimate_disparity", counting)
    lf = two_plane_lightfield(5, 40, 1, seed=3)
    kw = dict(scene_key="s", alpha_s=1, estimator=None, params={}, cache_dir=tmp_path / "cache")
    first = estimate_for_case(lf, **kw)
    (npz,) = (tmp_path / "cache" / "estimates").glob("*.npz")
    with no_cache_warnings():
        np.testing.assert_array_equal(estimate_for_case(lf, **kw).disparity, first.disparity)
    assert len(calls) == 1
    npz.write_bytes(npz.read_bytes()[:100])
    with pytest.warns(CacheEntryWarning, match=str(npz)):
        np.testing.assert_array_equal(estimate_for_case(lf, **kw).disparity, first.disparity)
    assert len(calls) == 2
    assert (tmp_path / "cache" / "quarantine" / "estimates" / npz.name).is_file()


# ---------------------------------------------------------------- light-field folders and the render cache
def test_light_field_folder_lists_and_verifies_its_hashes(tmp_path):
    lf = two_plane_lightfield(3, 16, 1, seed=1)
    folder = lf.save(tmp_path / "lf")
    doc = json.loads((folder / "lightfield.json").read_text())
    assert {"views.npy", "view_coords.npy", "disparity.npy"} <= set(doc["sha256"])
    assert verify_folder(folder) is None
    views = np.load(folder / "views.npy")
    views[0, 0, 0, 0, 0] += 0.5
    np.save(folder / "views.npy", views)  # a well-formed array, altered
    assert "views.npy" in verify_folder(folder)
    np.testing.assert_array_equal(lfbench.load(folder).views, views)  # a user's load is not refused
    doc.pop("sha256")
    (folder / "lightfield.json").write_text(json.dumps(doc))
    assert verify_folder(folder) is None  # legacy: nothing to compare


def test_render_cache_entry_with_altered_views_is_moved_aside(tmp_path):
    root = tmp_path / "cache"
    lf = two_plane_lightfield(3, 16, 1, seed=1)
    lf.meta["cache_key"] = "k" * 64
    folder = lf.save(root / "lightfields" / "planes-0123")
    with no_cache_warnings():
        assert load_cached(folder, "k" * 64) is not None
    views = np.load(folder / "views.npy")
    np.save(folder / "views.npy", views[::-1].copy())
    with pytest.warns(CacheEntryWarning, match=str(folder)):
        assert load_cached(folder, "k" * 64) is None
    assert not folder.exists()
    moved = root / "quarantine" / "lightfields" / "planes-0123"
    np.testing.assert_array_equal(np.load(moved / "views.npy"), views[::-1])


# ---------------------------------------------------------------- the shared rule
def test_sidecar_is_sha256sum_format_and_quarantine_never_overwrites(tmp_path):
    p = tmp_path / "a.json"
    checked.write_json(p, {"x": 1})
    text = checked.sidecar(p).read_text()
    assert text == f"{checked.digest_file(p)}  a.json\n"
    assert checked.read_entry(p, checked.parse_json_object) == {"x": 1}
    for n in range(2):
        p.write_text('{"x": 2}')  # altered after its hash was written
        with pytest.warns(CacheEntryWarning, match="altered"):
            assert checked.read_entry(p, checked.parse_json_object, root=tmp_path) is None
        checked.write_json(p, {"x": 1})
    names = sorted(q.name for q in (tmp_path / "quarantine").iterdir())
    assert names == ["a.json", "a.json.1", "a.json.1.sha256", "a.json.sha256"]  # each beside its own entry
    checked.sidecar(p).write_text("not a hash\n")
    with pytest.warns(CacheEntryWarning, match="not a sha256 line"):
        assert checked.read_entry(p, checked.parse_json_object) is None


@pytest.mark.parametrize("cut", [0, 8, 20, -1])
def test_png_check_refuses_empty_and_truncated(cut):
    import imageio.v3 as iio

    data = iio.imwrite("<bytes>", np.zeros((4, 4, 3), np.uint8), extension=".png")
    assert checked.parse_png(data) == data
    with pytest.raises(ValueError):
        checked.parse_png(data[:cut])
