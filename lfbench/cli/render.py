"""``lfbench render SCENE``: render (cached) a scene's light field and say where it went.

Bad arguments raise :class:`lfbench.cli.UsageError` (or ValueError from the
library) naming the argument; :func:`lfbench.cli.main` prints them as one
line and exits with code 2.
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
    p.add_argument("--cache", default=None, help="cache folder (default $LFBENCH_CACHE or ~/.cache/lfbench)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_render)
    _accept_negative_values(p)


def _accept_negative_values(parser) -> None:
    """Let ``--ref -0.5,2`` pass: an argument starting with ``-`` and a digit is a value.

    Why: argparse (before Python 3.13) takes a string for an option unless it
    is a plain negative number, so ``-0.5,2`` ("expected one argument") was
    rejected.  No option of ``render`` starts with a digit, so this is safe;
    it is the rule Python 3.13's argparse itself uses.
    """
    if hasattr(parser, "_negative_number_matcher"):
        parser._negative_number_matcher = re.compile(r"^-\.?\d")


def _check_writable(text: str, name: str, *, replaced: bool) -> Path:
    """Fail before rendering if the folder `text` (option `name`) cannot be written.

    ``replaced=True`` (``--out``): the folder is replaced as a whole (written
    beside it, then renamed), so its PARENT must be writable, it cannot be the
    root, and an existing non-empty folder must already hold a light field.
    ``replaced=False`` (``--cache``): files are created inside the folder.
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


def _parse_focus(text):
    """Text to a number; the library's `check_focus` says what is valid, named here as --focus."""
    from lfbench.render.grid import RenderArgumentError, check_focus

    if text is not None and text != "middle":
        try:
            text = float(text)
        except ValueError:
            raise UsageError(f"--focus must be a depth > 0 or 'middle', got {text!r}") from None
    try:
        return check_focus(text)
    except RenderArgumentError as e:
        raise UsageError(f"--focus{e.detail}") from None


def _ref_labels(items) -> list[str]:
    """How errors name each --ref: by the text given (``--ref -1000,1``)."""
    return [f"--ref {t}" for t in items]


def _parse_refs(items):
    """'d_F,rho_A' texts to pairs; validated by the library's `check_references`, named as --ref."""
    from lfbench.render.grid import RenderArgumentError, check_references

    refs = []
    for t in items:
        try:
            f, a = (float(v) for v in t.split(","))
        except ValueError:
            raise UsageError(f"--ref must be 'd_F,rho_A' (two numbers), got {t!r}") from None
        refs.append((f, a))
    try:
        return check_references(refs, labels=_ref_labels(items))
    except RenderArgumentError as e:
        raise UsageError(str(e)) from None


def _option(argument: str, refs) -> str:
    """The command-line option for an argument named by the library (``references[1]`` -> ``--ref 0,2``)."""
    if argument.startswith("references[") and argument.endswith("]"):
        k = int(argument[len("references["):-1])
        if k < len(refs):
            return _ref_labels(refs)[k]
    return {"views": "--views", "size": "--size", "focus": "--focus", "cache_dir": "--cache"}.get(argument, argument)


def cmd_render(args) -> int:
    from lfbench.render.grid import RenderArgumentError, check_fits, check_references, render_lightfield, resolve_grid
    from lfbench.render.scene import resolve_scene

    views = _int_arg("--views", args.views)
    size = _int_arg("--size", args.size)
    if views is not None and views < 2:
        raise UsageError(f"--views must be >= 2, got {views}")
    if size is not None and size <= 0:
        raise UsageError(f"--size must be > 0, got {size}")
    if args.preset not in (None, "hci", "stanford"):
        raise UsageError(f"--preset must be 'hci' or 'stanford', got {args.preset!r}")
    if args.full and args.preset == "hci":
        raise UsageError("--full applies to --preset stanford only")
    preset = "stanford_full" if args.full else args.preset
    focus = _parse_focus(args.focus)
    refs = _parse_refs(args.ref)
    blur = _parse_blur(args.camera_blur)
    out = _check_writable(args.out, "--out", replaced=True) if args.out else None
    try:
        scene = resolve_scene(args.scene)
    except (ValueError, FileNotFoundError) as e:
        raise UsageError(f"SCENE: {e}") from None
    if args.cache:
        _check_writable(args.cache, "--cache", replaced=False)
    try:
        v, sz = resolve_grid(scene, views, size, preset)
        check_references(refs, views=v, size=sz, labels=_ref_labels(args.ref))
        check_fits(v, sz, names=("--views", "--size"), references=len(refs))
        lf = render_lightfield(scene, views=views, size=size, preset=preset, focus=focus, references=refs,
                               cache_dir=args.cache, progress=not args.quiet, camera_blur=blur)
    except RenderArgumentError as e:  # named as the library takes it: say the option instead
        raise UsageError(f"{_option(e.argument, args.ref)}{e.detail}") from None
    except RuntimeError as e:  # Mitsuba/Dr.Jit: long multi-line messages
        raise UsageError(f"rendering {scene.name!r} failed in Mitsuba: {_mitsuba_message(e)}") from None
    folder = Path(lf.meta["cache_folder"])
    where = folder
    if out is not None:
        lf.save(out)
        where = out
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
    if blur and out is None:
        print(f"light field: {where} (the sharp render; the camera blur of {blur:g} px is applied on load: "
              "pass --out to save the blurred light field)")
    else:
        print(f"light field: {where}" + (f" (camera blur {blur:g} px)" if blur else ""))
    return 0


def _parse_blur(text) -> float:
    from lfbench.render.camera import CAMERA_BLUR_RULE, is_camera_blur

    try:
        blur = float(text)
    except ValueError:
        raise UsageError(f"--camera-blur must be a number of px, got {text!r}") from None
    if not is_camera_blur(blur):
        raise UsageError(f"--camera-blur must be {CAMERA_BLUR_RULE}, got {blur!r}")
    return blur + 0.0
