"""Light fields in the folder layouts other tools use: read them as a :class:`LightField`, write them back.

:func:`load_folder` (what :func:`lfbench.load` falls back to for a folder without ``lightfield.json``)
recognises, in this order:

* **HCI 4D benchmark** (``hci``): ``input_CamNNN.png`` row-major with Cam000 at the top left,
  ``parameters.cfg`` (INI: ``[intrinsics]``, ``[extrinsics]``, ``[meta]``), ground truth in
  ``gt_disp_lowres.pfm`` / ``gt_depth_lowres.pfm`` (centre view) and, where every view has one,
  ``gt_disp_lowres_CamNNN.pfm``.  Geometry from the file: ``b = baseline_mm / 1000`` (m),
  ``f_px = focal_length_mm / sensor_size_mm * max(W, H)``, ``Z_F = focus_distance_m``; the
  benchmark's disparity ``beta / sensor (1 / Z - 1 / Z_F)`` (its toolkit's ``depth_to_disp``,
  ``beta = baseline_mm * focal_length_mm * max(W, H)``, Z in mm) is our Eq. 2 with the same sign:
  positive is nearer than the focal plane.  Depth maps are in metres when Eq. 2 of the geometry
  reproduces the disparity map from them, in millimetres when it does so after / 1000 (the file says
  neither); a depth map that matches neither is refused.
* **Stanford Light Field Archive gantry names** (``stanford``): ``out_RR_CC_<y>_<x>[_].png``; the
  grid from RR (rows, top to bottom) and CC (columns, left to right), ``view_coords`` from the
  positions: in view steps (the median spacing along each axis), so an irregular gantry keeps its
  true offsets.  The positions set the spacing, the indices the order: a position that does not
  grow (or shrink) steadily with its index is refused, since the order cannot then be trusted.
  Without geometry the sign of a disparity is unknowable, but whether the rows and the columns
  agree is not: the dominant disparity of the last column's and the last row's view against the
  centre (phase correlation) must have one sign, else an :class:`OrientationWarning` says an axis
  is likely reversed (PNG and Stanford folders; ``meta["orientation_check"]``).
* **Plain folders of PNG views** (``png``): ``R_C.png`` / ``RR_CC.png`` (row, column: any start,
  zero-padded or not) or ``RRCC.png`` (an even number of digits, split in half) - the FDL toolbox's,
  SLFR's and plenopticam's layouts.  No geometry (disparity-free methods, or estimated disparity).

Pixels: 8- and 16-bit PNGs are decoded from sRGB (IEC 61966-2-1, :func:`lfbench.core.imaging.srgb_decode`)
to linear RGB unless ``linear=True`` (data that is already linear); grey views are repeated to RGB,
an alpha channel is dropped.  What was detected goes into ``meta["source_format"]`` and is returned
by :func:`detect`.  An unrecognised or inconsistent folder raises one ValueError naming the file and
what was expected (a missing view, mixed image sizes, a PFM whose size differs from the views).
"""

from __future__ import annotations

import configparser
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lfbench.core.formats.pfm import read_pfm
from lfbench.core.geometry import GridGeometry, centre_index
from lfbench.core.imaging import srgb_decode
from lfbench.core.model import LightField

__all__ = ["Detected", "OrientationWarning", "detect", "load_folder", "read_view"]

_HCI_VIEW = re.compile(r"^input_Cam(\d{3})\.png$")
_STANFORD = re.compile(r"^out_(\d+)_(\d+)_(-?\d+(?:\.\d*)?)_(-?\d+(?:\.\d*)?)_?\.png$", re.I)
_RC = re.compile(r"^(\d+)_(\d+)\.png$", re.I)
_RRCC = re.compile(r"^(\d+)\.png$", re.I)


@dataclass(frozen=True)
class Detected:
    """A recognised folder: its format id, a one-line description, and the view files by (row, col)."""

    format: str  # "hci" | "stanford" | "png"
    description: str
    files: dict  # (row, col) -> Path, rows and columns counted from 0
    positions: dict | None = None  # stanford: (row, col) -> (y, x) as in the file names


def read_view(path: Path, *, linear: bool = False) -> np.ndarray:
    """One PNG view as float32 linear RGB ``(H, W, 3)`` (see module docstring).

    A file that is not a decodable image - empty, truncated, or something else - is one ValueError naming
    it and what was expected (OpenCV refuses an empty buffer with its own ``cv2.error``, caught here).
    """
    import cv2  # reads 16-bit RGB PNGs (Pillow would reduce them to 8 bits)

    expected = "expected an 8- or 16-bit PNG image"
    try:
        data = np.fromfile(path, np.uint8)
    except OSError as e:
        raise ValueError(f"{path}: cannot read ({e.strerror or e}), {expected}") from None
    if data.size == 0:
        raise ValueError(f"{path}: empty file (0 bytes), {expected}")
    try:
        a = cv2.imdecode(data, cv2.IMREAD_UNCHANGED)
    except cv2.error as e:
        raise ValueError(f"{path}: cannot decode as an image ({e.err or e}), {expected}") from None
    if a is None:
        raise ValueError(f"{path}: cannot decode as an image ({data.size} bytes: truncated, damaged or not an "
                         f"image), {expected}")
    if a.ndim == 3:
        a = a[..., [2, 1, 0, 3][: a.shape[-1]]] if a.shape[-1] in (3, 4) else a  # OpenCV's BGR(A) to RGB(A)
    if a.dtype == np.uint8:
        x = a.astype(np.float32) / 255.0
    elif a.dtype == np.uint16:
        x = a.astype(np.float32) / 65535.0
    else:
        raise ValueError(f"{path}: expected an 8- or 16-bit PNG, got samples of type {a.dtype}")
    if x.ndim == 2:
        x = np.repeat(x[..., None], 3, axis=-1)
    elif x.ndim == 3 and x.shape[-1] in (2, 4):  # grey + alpha, RGBA: drop alpha
        x = x[..., :-1]
        if x.shape[-1] == 1:
            x = np.repeat(x, 3, axis=-1)
    if x.ndim != 3 or x.shape[-1] != 3:
        raise ValueError(f"{path}: expected a grey, RGB or RGBA image, got shape {a.shape}")
    if linear:
        return x
    return srgb_decode(x).astype(np.float32)


def _grid(indices: dict, folder: Path, what: str) -> dict:
    """(row, col) from 0 of a full grid of view files indexed by any integers; ValueError for holes."""
    rows = sorted({r for r, _ in indices})
    cols = sorted({c for _, c in indices})
    for r in rows:
        for c in cols:
            if (r, c) not in indices:
                raise ValueError(f"{folder}: {what}: the view at row {r}, column {c} is missing "
                                 f"(rows {rows[0]}..{rows[-1]}, columns {cols[0]}..{cols[-1]} make a full grid)")
    if rows != list(range(rows[0], rows[0] + len(rows))) or cols != list(range(cols[0], cols[0] + len(cols))):
        raise ValueError(f"{folder}: {what}: the row and column indices must be consecutive, got rows {rows} "
                         f"and columns {cols}")
    return {(rows.index(r), cols.index(c)): p for (r, c), p in indices.items()}


def detect(folder) -> Detected:
    """Which layout ``folder`` holds (see module docstring); ValueError when none fits."""
    folder = Path(folder)
    if not folder.is_dir():
        raise (NotADirectoryError if folder.exists() else FileNotFoundError)(
            f"{folder} is not a light field folder: it {'is a file' if folder.exists() else 'does not exist'}")
    names = sorted(p.name for p in folder.iterdir() if p.is_file())
    hci = [n for n in names if _HCI_VIEW.match(n)]
    if hci or "parameters.cfg" in names:
        if "parameters.cfg" not in names:
            raise ValueError(f"{folder}: HCI views (input_CamNNN.png) but no parameters.cfg")
        return Detected("hci", "HCI 4D benchmark folder (input_CamNNN.png, parameters.cfg)",
                        {int(_HCI_VIEW.match(n).group(1)): folder / n for n in hci})
    stan = {n: _STANFORD.match(n) for n in names}
    stan = {n: m for n, m in stan.items() if m}
    if stan:
        idx = {(int(m.group(1)), int(m.group(2))): folder / n for n, m in stan.items()}
        if len(idx) != len(stan):
            raise ValueError(f"{folder}: two Stanford files share a row and column index")
        pos = {(int(m.group(1)), int(m.group(2))): (float(m.group(3)), float(m.group(4))) for m in stan.values()}
        files = _grid(idx, folder, "Stanford gantry names out_RR_CC_<y>_<x>.png")
        r0 = min(r for r, _ in idx)
        c0 = min(c for _, c in idx)
        return Detected("stanford", f"Stanford gantry folder (out_RR_CC_<y>_<x>.png, rows from {r0}, columns from {c0})",
                        files, {(r - r0, c - c0): p for (r, c), p in pos.items()})
    rc = {n: _RC.match(n) for n in names}
    rc = {n: m for n, m in rc.items() if m}
    if rc:
        idx = {(int(m.group(1)), int(m.group(2))): folder / n for n, m in rc.items()}
        if len(idx) != len(rc):
            raise ValueError(f"{folder}: two PNG views name the same row and column (e.g. 1_2.png and 01_02.png)")
        padded = all(len(m.group(1)) == len(m.group(2)) > 1 for m in rc.values())
        files = _grid(idx, folder, "PNG views R_C.png")
        r0, c0 = min(r for r, _ in idx), min(c for _, c in idx)
        layout = "RR_CC.png (zero-padded)" if padded else "R_C.png"
        return Detected("png", f"PNG views {layout}, rows from {r0}, columns from {c0}", files)
    rrcc = [n for n in names if _RRCC.match(n)]
    if rrcc:
        lens = {len(_RRCC.match(n).group(1)) for n in rrcc}
        if len(lens) != 1 or lens.pop() % 2:
            raise ValueError(f"{folder}: PNG views named by digits alone must all have the same even number of digits "
                             f"(RRCC.png), got {rrcc[:3]}")
        half = len(_RRCC.match(rrcc[0]).group(1)) // 2
        idx = {(int(n[:half]), int(n[half: 2 * half])): folder / n for n in rrcc}
        files = _grid(idx, folder, "PNG views RRCC.png")
        r0, c0 = min(r for r, _ in idx), min(c for _, c in idx)
        return Detected("png", f"PNG views RRCC.png ({half} + {half} digits), rows from {r0}, columns from {c0}", files)
    raise ValueError(f"{folder}: not a light field folder: no lightfield.json (lfbench), no input_CamNNN.png + "
                     "parameters.cfg (HCI), no out_RR_CC_<y>_<x>.png (Stanford), no R_C.png / RR_CC.png / RRCC.png views")


def _stack(files: dict, linear: bool) -> np.ndarray:
    S = max(r for r, _ in files) + 1
    T = max(c for _, c in files) + 1
    first = read_view(files[(0, 0)], linear=linear)
    views = np.empty((S, T) + first.shape, np.float32)
    for (r, c), p in sorted(files.items()):
        v = first if (r, c) == (0, 0) else read_view(p, linear=linear)
        if v.shape != first.shape:
            raise ValueError(f"{p}: image size {v.shape[1]}x{v.shape[0]} differs from {files[(0, 0)].name}'s "
                             f"{first.shape[1]}x{first.shape[0]}: every view must have the same size")
        views[r, c] = v
    return views


def load_folder(folder, *, linear: bool = False) -> LightField:
    """A :class:`LightField` from a folder in one of the layouts of the module docstring."""
    folder = Path(folder)
    det = detect(folder)
    meta = {"source_format": det.format, "source_layout": det.description, "source_folder": str(folder),
            "transfer": "linear (as stored)" if linear else "sRGB-decoded (IEC 61966-2-1) to linear"}
    if det.format == "hci":
        return _load_hci(folder, det, linear, meta)
    views = _stack(det.files, linear)
    coords = None
    if det.format == "stanford":
        coords = _stanford_coords(det.positions, views.shape[:2], folder)
    lf = LightField(views, view_coords=coords, meta=meta)
    _check_orientation(lf, folder)
    return lf


class OrientationWarning(UserWarning):
    """The views along the rows and along the columns imply opposite disparities: one axis is likely reversed."""


def _dominant_disparity(lf, view) -> float | None:
    """The disparity (px per view step) that best aligns ``view`` with the centre view (phase correlation)."""
    import cv2

    ci, cj = lf.centre_index
    o = np.asarray(lf.view_coords[view], np.float64) - np.asarray(lf.view_coords[ci, cj], np.float64)
    if not np.any(o):
        return None
    grey = lambda v: np.ascontiguousarray(v.mean(axis=-1), dtype=np.float32)  # noqa: E731
    a, b = grey(lf.views[ci, cj]), grey(lf.views[view])
    (dx, dy), response = cv2.phaseCorrelate(a, b, cv2.createHanningWindow(a.shape[::-1], cv2.CV_32F))
    if response < 0.05:  # nothing correlates: no dominant plane to read a sign from
        return None
    # a point at p of the centre view lies at p - o d in the view (README "Conventions")
    return float(-(dy * o[0] + dx * o[1]) / (o @ o))


def _check_orientation(lf, folder: Path) -> None:
    """Warn when the last column and the last row of the grid give opposite dominant disparities
    (the sign of a disparity cannot be known without geometry; its agreement between the axes can)."""
    import warnings

    S, T = lf.grid_shape
    ci, cj = lf.centre_index
    if S < 2 or T < 2:
        return
    d_row = _dominant_disparity(lf, (ci, T - 1))
    d_col = _dominant_disparity(lf, (S - 1, cj))
    lf.meta["orientation_check"] = {"along_row": d_row, "along_column": d_col}
    if d_row is not None and d_col is not None and min(abs(d_row), abs(d_col)) > 0.25 and d_row * d_col < 0:
        warnings.warn(f"{folder}: the views along the rows imply a dominant disparity of {d_row:+.2f} px/view, along the "
                      f"columns {d_col:+.2f}: the rows or the columns are likely in reverse order", OrientationWarning,
                      stacklevel=3)


# ------------------------------------------------------------------ HCI
_HCI_KEYS = {
    "intrinsics": ("focal_length_mm", "image_resolution_x_px", "image_resolution_y_px", "sensor_size_mm"),
    "extrinsics": ("num_cams_x", "num_cams_y", "baseline_mm", "focus_distance_m"),
}


def read_hci_parameters(path: Path) -> dict:
    """The fields of ``parameters.cfg`` that geometry needs (floats), plus the rest as strings."""
    cfg = configparser.ConfigParser()
    try:
        with open(path, encoding="utf-8") as f:
            cfg.read_file(f)
    except (OSError, configparser.Error, UnicodeDecodeError) as e:
        raise ValueError(f"{path}: cannot read as an HCI parameters.cfg ({type(e).__name__}: {e})") from None
    out = {}
    for section, keys in _HCI_KEYS.items():
        for k in keys:
            try:
                v = float(cfg.get(section, k))
            except (configparser.Error, ValueError):
                raise ValueError(f"{path}: [{section}] {k} must be a number") from None
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{path}: [{section}] {k} must be a finite number > 0, got {v}")
            out[k] = v
    for section in cfg.sections():
        for k, v in cfg.items(section):
            out.setdefault(k, v)
    return out


def _load_hci(folder: Path, det: Detected, linear: bool, meta: dict):
    cfg_path = folder / "parameters.cfg"
    p = read_hci_parameters(cfg_path)
    T, S = int(p["num_cams_x"]), int(p["num_cams_y"])
    n = S * T
    missing = [f"input_Cam{k:03d}.png" for k in range(n) if k not in det.files]
    if missing:
        raise ValueError(f"{folder}: parameters.cfg says {T}x{S} cameras; missing {missing[0]}"
                         + (f" and {len(missing) - 1} more" if len(missing) > 1 else ""))
    extra = sorted(k for k in det.files if k >= n)
    if extra:
        raise ValueError(f"{folder}: input_Cam{extra[0]:03d}.png is beyond the {T}x{S} cameras of parameters.cfg")
    views = _stack({(k // T, k % T): det.files[k] for k in range(n)}, linear)
    H, W = views.shape[2:4]
    if (int(p["image_resolution_x_px"]), int(p["image_resolution_y_px"])) != (W, H):
        raise ValueError(f"{cfg_path}: image_resolution {int(p['image_resolution_x_px'])}x{int(p['image_resolution_y_px'])} "
                         f"differs from the views' {W}x{H}")
    geometry = GridGeometry(p["baseline_mm"] / 1000.0, p["focal_length_mm"] / p["sensor_size_mm"] * max(W, H),
                            p["focus_distance_m"])

    def pfm(name):
        path = folder / name
        if not path.exists():
            return None
        a = read_pfm(path)  # a folder of that name: refused, naming it
        if a.shape != (H, W):
            raise ValueError(f"{path}: PFM of {a.shape[1]}x{a.shape[0]} (x{a.shape[2] if a.ndim == 3 else 1}), "
                             f"the views are {W}x{H}: expected one value per pixel")
        return a

    disparity = pfm("gt_disp_lowres.pfm")
    per_view = [folder / f"gt_disp_lowres_Cam{k:03d}.pfm" for k in range(n)]
    if all(q.exists() for q in per_view):
        disparity = np.stack([pfm(q.name) for q in per_view]).reshape(S, T, H, W)
        meta["disparity_source"] = "gt_disp_lowres_CamNNN.pfm (every view)"
    elif disparity is not None:
        meta["disparity_source"] = "gt_disp_lowres.pfm (centre view)"
    depth = pfm("gt_depth_lowres.pfm")
    if depth is not None:
        depth, unit = _hci_depth_units(depth, disparity, geometry, folder / "gt_depth_lowres.pfm")
        meta["depth_unit_in_file"] = unit
    meta["hci_parameters"] = {k: v for k, v in p.items() if isinstance(v, (str, float))}
    if disparity is None and depth is not None:
        disparity = geometry.depth_to_disparity(depth).astype(np.float32)
        meta["disparity_source"] = "Eq. 2 from gt_depth_lowres.pfm"
    try:
        return LightField(views, geometry=geometry, disparity=disparity, depth=depth, meta=meta)
    except ValueError as e:
        raise ValueError(f"{folder}: {e}") from None


def _hci_depth_units(depth: np.ndarray, disparity, geometry, path: Path) -> tuple[np.ndarray, str]:
    """Depth in metres, and the unit the file held it in (see module docstring)."""
    if disparity is None:
        return depth, "assumed metres (no disparity map to check it against)"
    d = disparity if disparity.ndim == 2 else disparity[centre_index(*disparity.shape[:2])]
    ok = np.isfinite(depth) & (depth > 0)
    if not ok.any():
        raise ValueError(f"{path}: no finite positive depth")
    for scale, unit in ((1.0, "metres"), (1e-3, "millimetres")):
        pred = geometry.depth_to_disparity(depth[ok] * scale)
        if np.median(np.abs(pred - d[ok])) <= 0.01 * max(1e-3, float(np.median(np.abs(d[ok]))) + 0.05):
            return (depth * scale).astype(np.float32), unit
    raise ValueError(f"{path}: the depth map agrees with gt_disp_lowres.pfm through parameters.cfg's geometry neither "
                     "in metres nor in millimetres (Eq. 2)")


# ------------------------------------------------------------- Stanford
def _stanford_coords(positions: dict, grid: tuple[int, int], folder: Path) -> np.ndarray:
    """``view_coords`` (S, T, 2) in view steps from the gantry positions (see module docstring)."""
    S, T = grid
    y = np.array([[positions[(i, j)][0] for j in range(T)] for i in range(S)], np.float64)
    x = np.array([[positions[(i, j)][1] for j in range(T)] for i in range(S)], np.float64)
    coords = np.zeros((S, T, 2))
    for axis, (vals, n, name) in enumerate(((y, S, "rows"), (x, T, "columns"))):
        if n == 1:
            continue
        steps = np.diff(vals, axis=axis)
        sign = np.sign(np.median(steps))
        if sign == 0 or not (np.sign(steps) == sign).all():
            raise ValueError(f"{folder}: the gantry positions in the file names do not move steadily along the "
                             f"{name} (out_RR_CC_<y>_<x>.png): the view order cannot be trusted")
        pitch = float(np.median(np.abs(steps)))
        coords[..., axis] = (vals - vals[0, 0]) * sign / pitch  # 0 at the first view, growing with the index
    return coords
