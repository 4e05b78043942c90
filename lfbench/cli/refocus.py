"""``lfbench refocus``: refocus one stored light field with one method.

``lfbench refocus LF_DIR --method NAME --focus D --aperture R [--subsample A]
[--disparity gt|estimated|none] [--param key=value ...] --out image.png``

``--focus`` (d_F) and ``--aperture`` (rho_A) are in units of the light field
*as stored*.  With ``--subsample A`` the grid keeps every A-th view, whose
disparities are A times larger and whose view steps are A times longer, so
the values are converted (d_F * A, rho_A / A): the same command renders the
same focal plane through the same physical aperture at any A.

Output by extension: ``.png`` 8-bit sRGB (linear values clipped to [0, 1]
and encoded with the sRGB curve), ``.exr`` float32 linear RGB (through
Mitsuba's bitmap writer), ``.npy`` float32 linear RGB.  Written atomically.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import numpy as np

from . import UsageError

OUTPUT_FORMATS = (".png", ".exr", ".npy")


def register(sub) -> None:
    r = sub.add_parser(
        "refocus",
        help="refocus a stored light field with one method",
        description=__doc__.split("\n\n", 1)[1],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    r.add_argument("lf_dir", metavar="LF_DIR", help="a light field folder (written by LightField.save / lfbench render)")
    r.add_argument("--method", required=True, help="method name (see `lfbench methods`)")
    r.add_argument("--focus", required=True, type=float, help="d_F, px per view step of the stored light field")
    r.add_argument("--aperture", required=True, type=float, help="rho_A, view steps of the stored light field")
    r.add_argument("--subsample", type=int, default=1, metavar="A", help="keep every A-th view from the centre (default 1)")
    r.add_argument(
        "--disparity",
        default="gt",
        metavar="gt|none|estimated[:NAME]",
        help="disparity for methods that need one: the stored ground truth (default), none, or an estimate "
        "from the views by the estimator NAME (default flow; see `lfbench estimators`)",
    )
    r.add_argument("--estimator-param", action="append", default=[], metavar="KEY=VALUE",
                   help="a parameter of the estimator of --disparity estimated (repeatable)")
    r.add_argument("--param", action="append", default=[], metavar="KEY=VALUE", help="a method parameter (repeatable)")
    r.add_argument("--out", required=True, help="output image: .png (8-bit sRGB), .exr or .npy (float32 linear)")
    r.add_argument("--force", action="store_true", help="replace an existing --out file")
    r.set_defaults(func=cmd_refocus)


# ------------------------------------------------------------------ refocus
def parse_params(spec, items: list[str], option: str = "--param") -> dict:
    """``key=value`` strings to typed values, by the type of each parameter's default."""
    fields = {f.name: f for f in dataclasses.fields(spec.params)}
    out = {}
    for item in items:
        if "=" not in item:
            raise UsageError(f"{option} must be KEY=VALUE, got {item!r}")
        key, value = (s.strip() for s in item.split("=", 1))
        if key in out:
            raise UsageError(f"{option} {key} given twice")
        f = fields.get(key)
        default = None if f is None else f.default
        if f is None or default is dataclasses.MISSING:
            out[key] = value  # unknown keys: make_params names them with the valid ones
            continue
        tname = f.type if isinstance(f.type, str) else getattr(f.type, "__name__", str(f.type))
        expected = _expected(default, tname)
        try:
            if value.lower() == "none" and (default is None or "None" in tname):
                out[key] = None
            elif isinstance(default, (tuple, list)) or "tuple" in tname:
                out[key] = tuple(_number(v) for v in value.strip("()[] ").split(",") if v.strip())
            elif isinstance(default, bool):
                low = value.lower()
                if low not in ("true", "false", "1", "0", "yes", "no"):
                    raise ValueError(value)
                out[key] = low in ("true", "1", "yes")
            elif isinstance(default, int) or (default is None and tname.startswith("int")):
                out[key] = int(value)
            elif isinstance(default, float) or (default is None and tname.startswith("float")):
                out[key] = float(value)
            else:
                out[key] = value
        except ValueError:
            raise UsageError(f"{option} {key}={value!r}: expected {expected} (default {default!r})") from None
    return out


def _expected(default, tname: str) -> str:
    """What a parameter's value must look like, in words (a None default says nothing by its type)."""
    if isinstance(default, (tuple, list)) or "tuple" in tname:
        kind = "a comma-separated list of numbers"
    elif isinstance(default, bool) or "bool" in tname:
        kind = "true or false"
    elif isinstance(default, int) or tname.startswith("int"):
        kind = "an integer (int)"
    elif isinstance(default, float) or tname.startswith("float"):
        kind = "a number (float)"
    else:
        kind = "a string"
    if default is None or "None" in tname:
        kind += " or none"
    return kind


def _number(v: str):
    v = v.strip()
    try:
        return int(v)
    except ValueError:
        return float(v)


def _disparity_source(text: str) -> tuple[str, str | None]:
    """``gt`` | ``none`` | ``estimated[:NAME]`` -> (source, estimator name or None)."""
    source, _, name = text.partition(":")
    if source not in ("gt", "none", "estimated") or (name and source != "estimated"):
        raise UsageError(f"--disparity must be gt, none or estimated[:NAME], got {text!r}")
    if source == "estimated" and name:
        from lfbench.estimate import ESTIMATORS

        ESTIMATORS.get(name)  # unknown -> one line with "did you mean"
    return source, name or None


def _estimator_params(name: str | None, items: list[str]) -> dict:
    from lfbench.estimate import DEFAULT_ESTIMATOR, ESTIMATORS

    spec = ESTIMATORS.get(name or DEFAULT_ESTIMATOR)
    values = parse_params(spec, items, option="--estimator-param")
    spec.make_params(**values)  # bad names or values: one line, before loading anything
    return values


def write_image(path: Path, img: np.ndarray) -> None:
    """Write `img` (H, W, 3) float32 linear RGB atomically, format by extension."""
    from lfbench.core.atomic import atomic_file
    from lfbench.core.imaging import srgb8

    ext = path.suffix.lower()
    if ext not in OUTPUT_FORMATS:
        raise UsageError(f"--out must end in one of {', '.join(OUTPUT_FORMATS)}, got {path.name!r}")
    img = np.ascontiguousarray(img, dtype=np.float32)
    with atomic_file(path, "wb") as f:
        if ext == ".npy":
            np.save(f, img, allow_pickle=False)
        elif ext == ".png":
            import imageio.v3 as iio

            iio.imwrite(f, srgb8(img), extension=".png")
        else:
            from lfbench.render.mitsuba import mitsuba

            mi = mitsuba()
            # The temporary name has no .exr suffix: name the format.
            mi.Bitmap(img).write(f.name, mi.Bitmap.FileFormat.OpenEXR)


def cmd_refocus(args) -> int:
    import lfbench
    from lfbench.core import rules
    from lfbench.refocusing.request import make_request, run_method
    from lfbench.refocusing.registry import METHODS, Needs

    out = Path(args.out)
    if out.suffix.lower() not in OUTPUT_FORMATS:
        raise UsageError(f"--out must end in one of {', '.join(OUTPUT_FORMATS)}, got {out.name!r}")
    if out.is_dir():
        raise UsageError(f"--out {out} is a folder; give an image file name")
    if out.exists() and not args.force:
        raise UsageError(f"--out {out} exists; refusing to replace it (pass --force to replace it)")
    if not out.parent.is_dir():
        raise UsageError(f"--out {out}: the folder {out.parent} does not exist")
    problem = rules.alpha_s_problem(args.subsample)
    if problem:
        raise UsageError(f"--subsample {problem}")
    spec = METHODS.get(args.method)
    try:
        params = spec.make_params(**parse_params(spec, args.param))
    except TypeError as e:
        raise UsageError(str(e)) from None
    source, estimator = _disparity_source(args.disparity)
    est_params = _estimator_params(estimator, args.estimator_param) if source == "estimated" else {}
    folder = Path(args.lf_dir)
    if not folder.is_dir():
        raise UsageError(f"LF_DIR {folder} is not a folder: it {'is a file' if folder.exists() else 'does not exist'}, "
                         "expected a light field folder")
    lf = lfbench.load(folder)
    A = args.subsample
    if A > 1:
        S0, T0 = lf.grid_shape
        lf = lf.subsample(A)
        if lf.grid_shape == (1, 1):
            # A 1x1 grid is one pinhole view: no aperture, no refocusing.  Methods
            # may accept it (rho_A is then 0 views), but for the CLI it is a mistake.
            raise UsageError(
                f"--subsample {A} leaves a 1x1 grid of the {S0}x{T0} light field: nothing to refocus; "
                f"use --subsample <= {rules.largest_subsampling(S0, T0)}"
            )
    focus, aperture = rules.on_subgrid(args.focus, args.aperture, A)
    disparity = None
    if spec.needs is Needs.OPTIONAL and source == "none":
        pass  # the method works without: it gets none
    elif spec.needs is Needs.OPTIONAL and source == "gt" and lf.centre_disparity is None:
        pass
    elif spec.needs is not Needs.NONE:
        if source == "none":
            raise UsageError(f"method {spec.name!r} needs disparity ({spec.needs.value}); --disparity none gives it none")
        if source == "gt" and lf.centre_disparity is None:
            raise UsageError(f"method {spec.name!r} needs disparity, but {folder} stores no ground truth disparity; "
                             "try --disparity estimated")
        if source == "estimated":
            from lfbench.estimate import estimate_disparity

            views = "all" if spec.needs is Needs.ALL else "centre"
            disparity = estimate_disparity(lf, estimator, views=views, **est_params)
    if source != "gt":  # as the runner does: a method given an estimate or nothing sees no ground truth
        lf = lf.without_truth()
    try:
        request = make_request(lf, spec, focus=focus, aperture=aperture, disparity=disparity)
    except ValueError as e:
        if A == 1:
            raise
        # the library speaks in the sub-grid's units; say what the user typed beside them
        raise UsageError(f"{e} (on the --subsample {A} grid: --focus {args.focus:g} and --aperture "
                         f"{args.aperture:g} as typed are d_F = {focus:g} px per view step and rho_A = "
                         f"{aperture:g} view steps there)") from None
    try:
        result = run_method(spec, lf, request, params)
    except (NotImplementedError, ValueError) as e:  # a limit of the method (SLFR's 3x3 grid, ...): the user's to change
        raise UsageError(f"method {spec.name!r} cannot refocus {folder}: {e}") from None
    write_image(out, result.image)
    S, T = lf.grid_shape
    H, W = lf.image_shape
    extra = (
        f" (prepare {result.prepare_seconds:.3f} s, render {result.render_seconds:.3f} s)" if spec.two_phase else ""
    )
    print(
        f"{spec.name}: {S}x{T}x{H}x{W}, d_F={focus:g}, rho_A={aperture:g} (this grid's units): "
        f"{result.seconds:.3f} s{extra} -> {out}"
    )
    sys.stdout.flush()
    return 0
