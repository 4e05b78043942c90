"""Write any :class:`LightField` in the layouts other tools read (``lfbench export``).

* ``hci``: ``input_CamNNN.png`` (8-bit sRGB, row-major from the top left), ``parameters.cfg``
  (``focal_length_mm = f_px * 35 / max(W, H)`` on a 35 mm sensor, ``baseline_mm = 1000 b``,
  ``focus_distance_m = Z_F``: scene units read as metres, so :func:`lfbench.load` gives back the
  same ``b f_px`` and ``Z_F``), ``gt_disp_lowres.pfm`` (centre view) and, for a light field with
  every view's disparity, ``gt_disp_lowres_CamNNN.pfm``; ``gt_depth_lowres.pfm`` in metres when
  it has depth.  Needs the geometry (a light field from arrays without it can go to ``png``).
* ``png``: ``RR_CC.png`` from ``00_00.png`` (the FDL toolbox's and SLFR's layout), 8- or 16-bit sRGB.

The target must be a new or empty folder (or one lfbench wrote before); nothing of a user's is
overwritten (:func:`lfbench.core.outdir.claim_output_dir`).
"""

from __future__ import annotations

import datetime
from pathlib import Path

import numpy as np

__all__ = ["FORMATS", "export"]

FORMATS = ("hci", "png")


def _encode(view: np.ndarray, bits: int) -> np.ndarray:
    from lfbench.core.imaging import srgb_encode

    top = 255 if bits == 8 else 65535
    x = np.round(srgb_encode(np.clip(np.asarray(view, np.float64), 0.0, 1.0)) * top)
    return x.astype(np.uint8 if bits == 8 else np.uint16)


def _write_png(path: Path, view: np.ndarray, bits: int) -> None:
    import cv2  # writes 16-bit RGB PNGs (Pillow does not)

    from lfbench.core.atomic import atomic_file

    ok, buf = cv2.imencode(".png", np.ascontiguousarray(_encode(view, bits)[..., ::-1]))  # RGB to OpenCV's BGR
    if not ok:
        raise ValueError(f"{path}: OpenCV could not encode the view as PNG")
    with atomic_file(path, "wb") as f:
        f.write(buf.tobytes())


def export(lf, out, *, format: str = "hci", bits: int = 8, force: bool = False, linear: bool = False) -> list[Path]:
    """Write ``lf`` into the folder ``out`` in ``format`` (see module docstring); the files written.

    ``lf`` is a :class:`LightField` or a folder lfbench can load (read with ``linear``, as
    :func:`lfbench.load` does, after the options are checked).
    """
    from lfbench.core.model import LightField
    from lfbench.core.outdir import claim_output_dir

    if format not in FORMATS:
        raise ValueError(f"format must be one of {', '.join(FORMATS)}, got {format!r}")
    if bits not in (8, 16):
        raise ValueError(f"bits must be 8 or 16, got {bits!r}")
    if format == "hci" and bits != 8:
        raise ValueError("the HCI layout holds 8-bit views; use --format png for 16 bits")
    if not isinstance(lf, LightField):
        from lfbench.core.lightfield import load

        lf = load(lf, linear=linear)
    if format == "hci" and lf.geometry is None:
        raise ValueError("an HCI export needs the light field's geometry (baseline, focal length, focus distance) "
                         "for parameters.cfg; this one has none: use --format png")
    if not np.allclose(lf.view_coords, np.stack(np.meshgrid(np.arange(lf.grid_shape[0]), np.arange(lf.grid_shape[1]),
                                                            indexing="ij"), -1)):
        raise ValueError(f"{format} folders hold a regular grid; this light field's view_coords are not one")
    out = claim_output_dir(Path(out), force=force, what="OUT")
    return _export_hci(lf, out) if format == "hci" else _export_png(lf, out, bits)


def _export_png(lf, out: Path, bits: int) -> list[Path]:
    S, T = lf.grid_shape
    width = max(2, len(str(max(S, T) - 1)))
    written = []
    for i in range(S):
        for j in range(T):
            p = out / f"{i:0{width}d}_{j:0{width}d}.png"
            _write_png(p, lf.views[i, j], bits)
            written.append(p)
    return written


def _export_hci(lf, out: Path) -> list[Path]:
    from lfbench.core.atomic import atomic_file
    from lfbench.core.formats.pfm import write_pfm

    S, T = lf.grid_shape
    H, W = lf.image_shape
    g = lf.geometry
    written = []
    for k in range(S * T):
        p = out / f"input_Cam{k:03d}.png"
        _write_png(p, lf.views[k // T, k % T], 8)
        written.append(p)
    sensor = 35.0
    d_lo, d_hi = lf.disparity_range() if lf.disparity is not None else (0.0, 0.0)
    cfg = "\n".join([
        "[intrinsics]",
        f"focal_length_mm = {g.focal_px * sensor / max(W, H):.10g}",
        f"image_resolution_x_px = {W}",
        f"image_resolution_y_px = {H}",
        f"sensor_size_mm = {sensor:g}",
        "fstop = 100",
        "",
        "[extrinsics]",
        f"num_cams_x = {T}",
        f"num_cams_y = {S}",
        f"baseline_mm = {1000.0 * g.baseline:.10g}",
        f"focus_distance_m = {g.focus_distance:.10g}",
        "center_cam_x_m = 0", "center_cam_y_m = 0", "center_cam_z_m = 0",
        "center_cam_rx_rad = 0", "center_cam_ry_rad = 0", "center_cam_rz_rad = 0",
        "",
        "[meta]",
        f"disp_min = {d_lo:.6g}",
        f"disp_max = {d_hi:.6g}",
        f"frustum_disp_min = {d_lo:.6g}",
        f"frustum_disp_max = {d_hi:.6g}",
        "depth_map_scale = 100.0",
        f"scene = {lf.meta.get('scene', 'lfbench')}",
        "category = lfbench export",
        f"date = {datetime.date.today().isoformat()}",
        "version = lfbench",
        "authors = lfbench",
        "contact = none",
        "",
    ])
    p = out / "parameters.cfg"
    with atomic_file(p) as f:
        f.write(cfg)
    written.append(p)
    if lf.disparity is not None:
        p = out / "gt_disp_lowres.pfm"
        write_pfm(p, lf.centre_disparity)
        written.append(p)
        if lf.disparity.ndim == 4:
            for k in range(S * T):
                p = out / f"gt_disp_lowres_Cam{k:03d}.pfm"
                write_pfm(p, lf.disparity[k // T, k % T])
                written.append(p)
    if lf.depth is not None:
        depth = lf.depth[lf.centre_index] if lf.depth.ndim == 4 else lf.depth
        p = out / "gt_depth_lowres.pfm"
        write_pfm(p, depth)
        written.append(p)
    return written
