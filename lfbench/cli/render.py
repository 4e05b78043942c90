"""``lfbench render SCENE``: render (cached) a scene's light field and say where it went.

The command parses its options (text to numbers) and leaves every check to
the library (:func:`lfbench.render.grid.render_lightfield`), whose
:class:`~lfbench.render.errors.RenderArgumentError` it words with the
option's name (``--ref 0,5``, ``--size``) as a :class:`lfbench.cli.UsageError`;
:func:`lfbench.cli.main` prints it as one line and exits with code 2.
"""

from __future__ import annotations

import os
import re
import tempfile
from pathlib import Path

from . import UsageError


def _int_arg(name: str, text):
    """Parse an integer option here, not through argparse's `type=`, so a bad value is one line."""
    if text is None:
        return None
    try:
        return int(text)
    except ValueError:
        raise UsageError(f"{name} must be an integer, got {text!r}") from None


def register(sub) -> None:
    p = sub.add_parser("render", help="render a scene's light field (cached) and print where it went")
    p.add_argument("scene", help="built-in scene name (see `lfbench scenes`) or path to a Mitsuba 3 XML file")
    p.add_argument("--views", default=None, help="N for an N x N grid (>= 2)")
    p.add_argument("--size", default=None, help="view width = height in pixels (> 0)")
    p.add_argument("--out", default=None, help="also write the light field to this folder")
    p.add_argument("--compress", action="store_true",
                   help="with --out: deflate (losslessly, .npz) each array that shrinks by 20%% or more "
                        "(disparity and depth always do; the views where the scene allows)")
    p.add_argument("--focus", default=None, help="depth of the grid's focal plane Z_F, or 'middle'")
    from lfbench.render.grid import PRESETS

    hci, stanford, full = PRESETS["hci"], PRESETS["stanford"], PRESETS["stanford_full"]
    p.add_argument("--preset", default=None,
                   help=f"hci: {hci.views}x{hci.views} @ {hci.size}; "
                        f"stanford: {stanford.views}x{stanford.views} @ {stanford.size} ({full.size} with --full)")
    p.add_argument("--full", action="store_true",
                   help=f"Stanford-like {full.views}x{full.views} @ {full.size}x{full.size}")
    p.add_argument("--ref", action="append", default=[], metavar="DF,RHO",
                   help="add a thin-lens reference at focus d_F and aperture rho_A (repeatable); "
                        "a negative d_F works as --ref -0.5,2 or --ref=-0.5,2")
    p.add_argument("--camera-blur", default="0", metavar="SIGMA",
                   help="camera blur: std. dev. in px of a Gaussian MTF on every view and reference "
                        "(default 0; lfbench.render.camera)")
    p.add_argument("--cache-dir", "--cache", dest="cache", default=None,
                   help="cache folder (default $LFBENCH_CACHE or ~/.cache/lfbench); --cache is the old spelling")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_render)
    _join_negative_values(p, NUMBER_OPTIONS)


#: Options whose value may start with ``-`` and a digit (``--ref -0.5,2``, ``--focus -1e-3``).
NUMBER_OPTIONS = ("--ref", "--focus", "--camera-blur", "--views", "--size")
_NEGATIVE = re.compile(r"-\.?\d")


def joined_negative_values(argv: list[str], options=NUMBER_OPTIONS) -> list[str]:
    """`argv` with ``OPTION VALUE`` written ``OPTION=VALUE`` where VALUE starts with ``-`` and a digit.

    argparse (before Python 3.13) takes such a VALUE for an option unless it
    is a plain negative number (``-0.5`` is a value, ``-0.5,2`` and ``-1e-3``
    are not: "expected one argument"); ``--ref=-0.5,2`` is always a value.
    Nothing after ``--`` is touched.
    """
    out: list[str] = []
    for k, a in enumerate(argv):
        if a == "--":
            return out + list(argv[k:])
        if out and out[-1] in options and _NEGATIVE.match(a):
            out[-1] = f"{out[-1]}={a}"
        else:
            out.append(a)
    return out


def _join_negative_values(parser, options) -> None:
    """Make `parser` read its arguments through :func:`joined_negative_values` (``--ref -0.5,2`` is a value)."""
    parse = parser.parse_known_args

    def parse_known_args(args=None, namespace=None):
        return parse(None if args is None else joined_negative_values(list(args), options), namespace)

    parser.parse_known_args = parse_known_args


def _check_writable(text: str, name: str, *, replaced: bool) -> Path:
    """Fail before rendering if the folder `text` (option `name`) cannot be written.

    ``replaced=True`` (``--out``): the folder is replaced as a whole (written
    beside it, then renamed), so its PARENT must be writable, it cannot be the
    root, and an existing non-empty folder must already hold a light field.
    ``replaced=False`` (``--cache-dir``): files are created inside the folder.
    Returns the resolved path.
    """
    try:
        path = Path(text).expanduser().resolve()
    except (OSError, RuntimeError) as e:
        raise UsageError(f"{name} {text!r} is not a usable path: {e}") from None
    if path.exists() and not path.is_dir():
        raise UsageError(f"{name} {text!r} exists and is not a folder")
    if replaced:
        if path.parent == path:
            raise UsageError(f"{name} {text!r} is the root folder, which cannot be replaced; give a new folder")
        if path.is_dir():
            try:
                non_empty = any(path.iterdir())
            except OSError as e:
                raise UsageError(f"{name} {text!r} cannot be read: {e.strerror}") from None
            if non_empty and not (path / "lightfield.json").is_file():
                raise UsageError(f"{name} {text!r} is a non-empty folder without lightfield.json; "
                                 "refusing to replace it (give a new or empty folder)")
        parent = path.parent
    else:
        parent = path
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir() or not os.access(parent, os.W_OK | os.X_OK):
        raise UsageError(f"{name} {text!r} is not writable (no write permission in {str(parent)!r})")
    try:
        tempfile.TemporaryFile(dir=parent).close()
    except OSError as e:
        raise UsageError(f"{name} {text!r} is not writable: cannot create a file in {str(parent)!r}: "
                         f"{e.strerror}") from None
    return path


def _mitsuba_message(e: BaseException) -> str:
    """The innermost cause of a Mitsuba/Dr.Jit RuntimeError, as one line."""
    seen = {id(e)}
    while isinstance(e.__cause__ or e.__context__, Exception) and id(e.__cause__ or e.__context__) not in seen:
        e = e.__cause__ or e.__context__
        seen.add(id(e))
    lines = [ln.strip() for ln in str(e).splitlines() if ln.strip()]
    return lines[-1] if lines else type(e).__name__


def _focus_value(text):
    """``--focus`` as the library takes it: a number when the text is one, else the text (``middle``)."""
    if text is None:
        return None
    try:
        return float(text)
    except ValueError:
        return text


def _ref_pair(text: str) -> tuple[float, float]:
    """``--ref d_F,rho_A`` as two numbers; what makes a usable reference is the library's to say."""
    try:
        f, a = (float(v) for v in text.split(","))
    except ValueError:
        raise UsageError(f"--ref must be 'd_F,rho_A' (two numbers), got {text!r}") from None
    return f, a


def _blur_px(text) -> float:
    """``--camera-blur`` as a number; the library says which numbers are a camera blur."""
    try:
        return float(text)
    except ValueError:
        raise UsageError(f"--camera-blur must be a number of px, got {text!r}") from None


def _preset(args) -> str | None:
    """The grid preset the options name: ``--preset hci|stanford``, ``--full`` for Stanford's full size."""
    if args.preset not in (None, "hci", "stanford"):
        raise UsageError(f"--preset must be 'hci' or 'stanford', got {args.preset!r}")
    if args.full and args.preset == "hci":
        raise UsageError("--full applies to --preset stanford only")
    return "stanford_full" if args.full else args.preset


def _option_names(refs) -> dict[str, str]:
    """The command-line option of each argument the library names (``references[1]`` -> ``--ref 0,2``)."""
    names = {"views": "--views", "size": "--size", "preset": "--preset", "focus": "--focus",
             "camera_blur": "--camera-blur", "cache_dir": "--cache-dir"}
    names.update({f"references[{k}]": f"--ref {t}" for k, t in enumerate(refs)})
    return names


def cmd_render(args) -> int:
    from lfbench.render.grid import RenderArgumentError, RenderOptions, render_lightfield
    from lfbench.render.scene import resolve_scene

    views = _int_arg("--views", args.views)
    size = _int_arg("--size", args.size)
    preset = _preset(args)
    refs = [_ref_pair(t) for t in args.ref]
    blur = _blur_px(args.camera_blur)
    out = _check_writable(args.out, "--out", replaced=True) if args.out else None
    if args.compress and out is None:
        raise UsageError("--compress applies to the folder --out writes: give --out FOLDER")
    try:
        scene = resolve_scene(args.scene)
    except (ValueError, FileNotFoundError) as e:
        raise UsageError(f"SCENE: {e}") from None
    if args.cache:
        _check_writable(args.cache, "--cache-dir", replaced=False)
    try:
        lf = render_lightfield(scene, views=views, size=size, preset=preset, focus=_focus_value(args.focus),
                               references=refs, camera_blur=blur,
                               options=RenderOptions(cache_dir=args.cache, progress=not args.quiet))
    except RenderArgumentError as e:  # named as the library takes it: say the option instead
        raise UsageError(e.named_as(_option_names(args.ref))) from None
    except RuntimeError as e:  # Mitsuba/Dr.Jit: long multi-line messages
        raise UsageError(f"rendering {scene.name!r} failed in Mitsuba: {_mitsuba_message(e)}") from None
    where = Path(lf.meta["cache_folder"])
    if out is not None:
        if args.compress:  # lfbench.core.folder.write_folder: .npz where deflating saves 20 %
            lf.save(out, compress=True)
        else:
            lf.save(out)
        where = out
    _print_summary(lf, where, blur, saved=out is not None)
    return 0


def _print_summary(lf, where: Path, blur: float, *, saved: bool) -> None:
    """What was rendered (or loaded), its noise floors, and where the light field is."""
    m = lf.meta
    S, T, H, W, _ = lf.views.shape
    rng = m.get("disparity_range_centre")  # hit pixels of the centre view, = lf.disparity_range()
    disp = f"disparity {rng[0]:.2f}..{rng[1]:.2f} px/view" if rng else "no centre-view ray hits the scene"
    hit = "cached" if m.get("cache_hit") else f"rendered in {m.get('render_seconds', 0):.1f} s"
    print(f"{m['scene']}: {S}x{T} views of {H}x{W}, {disp}, "
          f"{m['spp_views']} spp, noise floor {m['noise_psnr_views']:.1f} dB, {hit}")
    for r in lf.references:
        print(f"  reference d_F={r.focus:g} rho_A={r.aperture:g}: {r.meta.get('spp')} spp, "
              f"noise floor {r.meta.get('noise_psnr', float('nan')):.1f} dB")
    if blur and not saved:
        print(f"light field: {where} (the sharp render; the camera blur of {blur:g} px is applied on load: "
              "pass --out to save the blurred light field)")
    else:
        print(f"light field: {where}" + (f" (camera blur {blur:g} px)" if blur else ""))
