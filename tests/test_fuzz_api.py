"""Fuzz the public Python API (hypothesis): `refocus` over every registered method, `LightField.from_arrays`,
`load` of garbage folders, `register_method` with generated names.

Each call returns a result (for `refocus`: a finite float32 (H, W, 3) image) or raises one of the documented
error types -- ValueError (with the library's subclasses: ParameterError, UnknownNameError, PluginNameError),
TypeError, NotImplementedError, MethodError (a method failing on valid input), OSError for files -- never
another exception type, and never past the time limit.  ``LFBENCH_FUZZ_RANDOM=1`` draws new examples.
"""

from __future__ import annotations

import math
import os
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import lfbench
from lfbench.refocusing.request import MethodError

from .fuzz_support import FuzzTimeout, finite_image, time_limit, tiny_lightfield, write_garbage

RANDOM = os.environ.get("LFBENCH_FUZZ_RANDOM") == "1"
COMMON = dict(deadline=None, database=None, derandomize=not RANDOM, suppress_health_check=list(HealthCheck))
DOCUMENTED = (ValueError, TypeError, NotImplementedError, MethodError)
LIMIT_S = 20

lfbench.METHODS.load_plugins()
METHOD_NAMES = sorted(lfbench.METHODS.names())
LF = tiny_lightfield(seed=0)  # 3x3x16x16, disparity -1 and +1

#: Exact calls excluded because they reproduce a bug already written down (see the report of the suite).
KNOWN_BUGS: list = []

numbers = st.one_of(st.sampled_from([0, 1, -1, 0.5, 2, 1e9, -1e9, 1e-12, math.nan, math.inf, -math.inf, 3]),
                    st.floats(-5, 5), st.integers(-3, 6))
hostile = st.one_of(numbers, st.sampled_from([None, True, False, "", "0", "1.5", "nan", [], [1, 2], (0.5, 0.5),
                                               (1, 2, 3), {}, object(), np.float32(1), np.int64(2),
                                               np.array([1.0, 2.0]), np.array(1.0), complex(1, 1), b"1"]),
                    st.text(max_size=6))


def _param_values(spec):
    """Real-looking values of each of `spec`'s parameters (its defaults, nearby numbers, other choices)."""
    import dataclasses

    fields = dataclasses.fields(spec.params) if dataclasses.is_dataclass(spec.params) else ()
    names = [f.name for f in fields] + ["nope"]
    return st.dictionaries(st.sampled_from(names), st.one_of(hostile, st.sampled_from(
        ["nearest", "bilinear", "cubic", "edge", "zero", "disk", "hexagon", "square", "numpy", "drjit", "centre",
         "warped", "one", "alpha_F", "binary", "coverage", "2x2", "3x3", "views", "disparity", (1.0, 0.1), (-1, 1),
         (0.0,), 2, 4, 1.0, 0.0])), max_size=3)


@st.composite
def refocus_calls(draw):
    method = draw(st.sampled_from(METHOD_NAMES + ["nope", "", "SAS"]))
    spec = lfbench.METHODS.get(method) if method in lfbench.METHODS else None
    params = draw(_param_values(spec)) if spec else {}
    for k in ("iterations", "n_layers", "layers", "supersample", "pad", "density", "blades"):  # cheap sizes only
        if isinstance(params.get(k), (int, float)) and not isinstance(params.get(k), bool) and abs(params[k]) > 64:
            params[k] = 64
    kw = dict(focus=draw(st.one_of(numbers, hostile)), aperture=draw(st.one_of(st.sampled_from([0.5, 1, 1.5]), hostile)))
    if draw(st.booleans()):
        kw["centre"] = draw(st.one_of(st.sampled_from([(1, 1), (0, 0), (1.5, 1.5), (2, 2), (3, 3), (-1, 1)]), hostile))
    if draw(st.booleans()):
        kw["disparity"] = draw(st.sampled_from([
            np.zeros((16, 16), np.float32), np.full((16, 16), np.nan, np.float32), np.zeros((8, 8)),
            np.zeros((3, 3, 16, 16), np.float32), np.full((16, 16), 1e9), np.zeros((16, 16), complex),
            np.zeros((16, 16), bool), np.zeros((16, 16), object), "gt", [[0.0] * 16] * 16]))
    return method, kw, params


@settings(max_examples=120, **COMMON)
@given(refocus_calls())
def test_refocus_returns_an_image_or_a_documented_error(call):
    method, kw, params = call
    if (method, repr(kw), repr(params)) in KNOWN_BUGS:
        return
    try:
        with time_limit(LIMIT_S), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            img = lfbench.refocus(LF, method, **kw, **params)
    except DOCUMENTED as e:
        assert str(e).strip(), f"{type(e).__name__} without a message: refocus(lf, {method!r}, **{kw!r}, **{params!r})"
        return
    except FuzzTimeout:
        pytest.fail(f"hang: refocus(lf, {method!r}, **{kw!r}, **{params!r}) ran past {LIMIT_S} s")
    except BaseException as e:  # noqa: BLE001  (the finding: any other type)
        pytest.fail(f"refocus(lf, {method!r}, **{kw!r}, **{params!r}) raised {type(e).__name__}: {e}")
    assert finite_image(img, (16, 16, 3)), (
        f"refocus(lf, {method!r}, **{kw!r}, **{params!r}) returned {getattr(img, 'dtype', type(img))} "
        f"{getattr(img, 'shape', '')}, finite: {np.isfinite(img).all() if isinstance(img, np.ndarray) else '-'}")


def _array(shape, dtype, fill):
    with np.errstate(invalid="ignore"):
        return np.full(shape, fill).astype(dtype) if dtype != object else np.full(shape, fill, dtype=object)


arrays = st.one_of(
    st.builds(_array,
              st.sampled_from([(3, 3, 8, 8, 3), (1, 1, 4, 4, 3), (3, 3, 8, 8), (3, 3, 8, 8, 4), (2, 3, 8, 8, 3),
                               (0, 3, 8, 8, 3), (3, 3, 0, 8, 3), (8, 8, 3), (3,), ()]),
              st.sampled_from([np.float32, np.float64, np.float16, np.uint8, np.uint16, np.int32, bool, complex,
                               object]),
              st.sampled_from([0.5, 0, 1, np.nan, np.inf, -1, 255])),
    st.sampled_from([None, "views", [[1, 2], [3]], 3.0, [[[[[0.5] * 3] * 4] * 4] * 3] * 3]))


@settings(max_examples=80, **COMMON)
@given(views=arrays, disparity=st.one_of(st.none(), arrays), geometry=st.sampled_from(
    [{}, {"baseline": 1.0, "focal_px": 100.0, "focus_distance": 2.0}, {"baseline": 0.0, "focal_px": 1.0, "focus_distance": 1.0},
     {"baseline": -1.0, "focal_px": math.nan, "focus_distance": math.inf}, {"baseline": 1.0}, {"meta": "x"}, {"meta": {"a": object()}}]))
def test_from_arrays_builds_or_refuses(views, disparity, geometry):
    try:
        with time_limit(LIMIT_S):
            lf = lfbench.LightField.from_arrays(views, disparity=disparity, **geometry)
    except (ValueError, TypeError) as e:
        assert str(e).strip()
        return
    except BaseException as e:  # noqa: BLE001
        pytest.fail(f"from_arrays({_describe(views)}, disparity={_describe(disparity)}, **{geometry!r}) "
                    f"raised {type(e).__name__}: {e}")
    assert lf.views.dtype == np.float32 and lf.views.ndim == 5 and lf.views.shape[-1] == 3


def _describe(a):
    return f"array{a.shape} {a.dtype}" if isinstance(a, np.ndarray) else repr(a)[:60]


FILES = {"lightfield.json": [b"", b"{}", b"null", b'{"version": 1}', b'{"version": 99}', b"\xff\xfe", b"[1, 2]",
                             b'{"shape": [-1, 3, 8, 8, 3]}'],
         "views.npy": [b"", b"\x93NUMPY", b"garbage"],
         "0_0.png": [b"", b"\x89PNG\r\n\x1a\n"], "00_00.png": [b"x"], "input_Cam000.png": [b"x"],
         "parameters.cfg": [b"", b"[intrinsics]\nfocal_length_mm = x\n"], "gt_disp_lowres.pfm": [b"PF\n1 1\n-1\n"],
         "out_00_00_-1.0_2.0.png": [b"x"]}


@settings(max_examples=60, **COMMON)
@given(st.dictionaries(st.sampled_from(sorted(FILES)), st.integers(0, 7), max_size=4), st.booleans())
def test_load_of_garbage_folder_refuses(tmp_path_factory, files, linear):
    folder = tmp_path_factory.mktemp("garbage")
    for name, k in files.items():
        (folder / name).write_bytes(FILES[name][k % len(FILES[name])])
    try:
        with time_limit(LIMIT_S):
            lfbench.load(folder, linear=linear)
    except (ValueError, TypeError, OSError) as e:
        assert str(e).strip()
    except BaseException as e:  # noqa: BLE001
        pytest.fail(f"load of a folder holding {files!r} raised {type(e).__name__}: {e}")


def test_load_of_paths_refuses(tmp_path):
    write_garbage(tmp_path)
    for p in ("junk.bin", "empty.txt", "folder", "garbage_lf", "missing", "", "\x00"):
        try:
            lfbench.load(tmp_path / p if p else p)
        except (ValueError, TypeError, OSError) as e:
            assert str(e).strip(), p
        except BaseException as e:  # noqa: BLE001
            pytest.fail(f"load({p!r}) raised {type(e).__name__}: {e}")


@settings(max_examples=60, **COMMON)
@given(st.one_of(st.text(max_size=12), st.sampled_from(["sas", "ok_name", "a.b", "-x", ".x", "x y", None, 3, b"x",
                                                        "é", "x" * 300])))
def test_register_method_with_generated_names(name):
    try:
        deco = lfbench.register_method(name, needs="none")
        deco(lambda lf, request, params: lf.centre)
    except (ValueError, TypeError) as e:
        assert str(e).strip()
        return
    except BaseException as e:  # noqa: BLE001
        pytest.fail(f"register_method({name!r}) raised {type(e).__name__}: {e}")
    try:
        img = lfbench.refocus(LF, name, focus=0.0, aperture=1.0)
        assert finite_image(img, (16, 16, 3))
    finally:
        lfbench.METHODS.unregister(name)
