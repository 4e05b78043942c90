"""One scene made ready for its cases: the light field, the protocol's setting, the references.

* :func:`load_lightfield` renders a scene (through the renderer's cache) with the thin-lens
  references the protocol scores against, or loads a saved light field;
* :func:`prepare_scene` fixes the protocol's numbers (:class:`lfbench.evaluate.protocol.Setting`:
  d_F at the middle of the disparity range, or at its near or far end, rho_A of the whole grid or the
  group's ``aperture_radius``, the group's lens), the crop, the reference images (``dense_sas``: ``sas`` on
  the full grid with the lens - its aperture shape, tilt and viewpoint -, cached in the run folder;
  ``thin_lens``: the Mitsuba render with that lens, stored in the light field) and the scored regions.

At a viewpoint the crop and the regions are those of the viewpoint's own ground-truth map; on a tilted plane
they are cut at d_F(x, y) = d_F + g_x x + g_y y (:func:`lfbench.core.rules.focus_plane`) pixel by pixel.

A stored reference whose focus lies within Eq. 8's in-focus band of the midpoint is taken as the
focus, so that d_F matches the thin-lens render exactly (rendered scenes put their focal plane
there, so d_F = 0 and the in-focus region is never resampled).

Every file written here into the run folder's ``cases/`` (pictures, the dense-SAS cache, spectra, render
info) carries its sha256 (:mod:`lfbench.core.checked`); the dense-SAS cache is verified when read back, and a
bad one is moved aside and computed again.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lfbench.core import checked, rules
from lfbench.core.atomic import write_json
from lfbench.core.lens import Lens
from lfbench.core.lightfield import LightField
from lfbench.evaluate import metrics
from lfbench.evaluate.protocol import Setting, digest, method_version, preset_views
from lfbench.evaluate.runfolder import RunFolder
from lfbench.evaluate.suite import Suite
from lfbench.ops.aperture import Aperture
from lfbench.refocusing.registry import METHODS

#: Without ground truth the disparity range is that of the suite's estimate on the full grid, between
#: these percentiles (an estimate's outliers would otherwise set d_F and the crop).
ESTIMATED_RANGE_PERCENTILES = (0.5, 99.5)


@dataclass(frozen=True)
class Prepared:
    """A scene ready to score against: light field, the protocol's setting, reference images."""

    lf: LightField
    setting: Setting  # d_F and rho_A on the full grid (Setting.on_grid gives a case's)
    midpoint: float
    d_range: tuple[float, float]
    crop: int
    references: dict  # name -> image or an error string (skipped)
    folder: RunFolder  # the run folder: case images, estimated maps for the report's figure
    scene_key: str = ""
    cache_dir: str | Path | None = None  # the render cache, where estimates are cached too
    range_source: str = "gt"  # where d_min, d_max (so d_F and the crop) came from: "gt" or "estimated:<estimator>"
    regions: dict | None = None  # lfbench.core.regions of the viewpoint's ground truth at (d_F(x, y), rho_A)
    floors: dict | None = None  # reference name -> its noise floor, dB (reference_floor)
    truth: np.ndarray | None = None  # the viewpoint's ground-truth disparity on the full grid (region metrics)
    views_key: str = ""  # the scene's key without its lens: what estimates from its views are cached by

    @property
    def focus(self) -> float:
        """d_F on the full grid."""
        return self.setting.full_focus

    @property
    def aperture(self) -> float:
        """rho_A on the full grid."""
        return self.setting.full_aperture


def load_lightfield(suite: Suite, gi: int, scene, *, cache_dir=None, progress=True) -> LightField:
    """Render (cached by the renderer) or load the light field of a scene."""
    g = suite.groups[gi]
    if scene.kind == "lightfield":
        from lfbench.core.lightfield import load

        return load(scene.source)
    try:
        from lfbench.render.grid import RenderOptions, render_lightfield
    except ImportError as e:
        raise RuntimeError(f"scene {scene.name!r} needs lfbench.render.grid, which cannot be imported ({e})") from None
    n = preset_views(g.render_preset, g.views, scene.source)
    rho = g.aperture_radius or (rules.grid_aperture(n) if n else None)
    # (d_F, rho_A) for the paper's lens and radius, as ever; (d_F, rho_A, lens) for a group's own lens or radius,
    # which the renderer does not hold to the grid's reach (a thin lens of any radius is a reference).
    lensed = () if g.lens.is_default and g.aperture_radius is None else (g.lens,)
    refs = [(0.0, rho, *lensed)] if rho else []
    ff = suite.fractional_focus
    if ff is not None and ff.group == gi and ff.scene == scene.name and rho and ff.focus != 0.0:
        refs.append((ff.focus, rho, *lensed))
    kwargs = dict(focus="middle", references=refs, camera_blur=g.camera_blur,
                  options=RenderOptions(cache_dir=cache_dir, progress=progress))
    if g.views:
        kwargs["views"] = g.views
    if g.size:
        kwargs["size"] = g.size
    preset = None if g.render_preset == "scene" else g.render_preset
    lf = render_lightfield(scene.source, preset=preset, **kwargs)
    if g.focus != "middle" and rho:
        d_min, d_max = lf.disparity_range()
        d_end = d_max if g.focus == "near" else d_min
        if stored_reference(lf, d_end, rho, g.lens) is None:
            # A second call adds the thin-lens image at the extreme focus (views come from the cache).
            lf = render_lightfield(scene.source, preset=preset,
                                   **{**kwargs, "references": refs + [(d_end, rho, *lensed)]})
    return lf


def stored_reference(lf: LightField, focus: float, aperture: float, lens: Lens):
    """The light field's thin-lens reference at (d_F, rho_A) taken with `lens`, or None."""
    return lf.reference(focus, aperture) if lens.is_default else lf.reference(focus, aperture, lens=lens)


def _disparity_range(suite: Suite, lf: LightField, skey: str, cache_dir) -> tuple[float, float, str]:
    """(d_min, d_max, where they came from): the ground truth's, else the suite's estimate on the full grid."""
    if lf.centre_disparity is not None:
        d_min, d_max = lf.disparity_range()
        return d_min, d_max, "gt"
    from lfbench.evaluate.estimates import estimate_for_case

    est = estimate_for_case(lf, scene_key=skey, alpha_s=1, estimator=suite.estimator,
                            params=suite.estimator_params, cache_dir=cache_dir)
    d_min, d_max = (float(v) for v in np.percentile(est.disparity, ESTIMATED_RANGE_PERCENTILES))
    return d_min, d_max, f"estimated:{est.estimator}"


def _focus(rule: str, lf: LightField, d_min: float, d_max: float, rho: float, lens: Lens) -> float:
    """d_F by the group's rule: the near or far end of the range, else its middle (snapped to a stored reference
    of the same rho_A and lens)."""
    if rule == "near":
        return d_max
    if rule == "far":
        return d_min
    mid = 0.5 * (d_min + d_max)
    band = rules.in_focus_threshold(rho)
    near = [r.focus for r in lf.references if abs(r.aperture - rho) < 1e-6 and abs(r.focus - mid) <= band
            and (r.meta.get("lens") or {}) == lens.key()]
    return min(near, key=lambda f: abs(f - mid)) if near else mid


def view_truth(lf: LightField, setting: Setting) -> np.ndarray | None:
    """The ground-truth disparity of the setting's viewpoint (the centre's for the centre view), else None."""
    if lf.disparity is not None:
        return lf.disparity[setting.view]
    return lf.centre_disparity if setting.view == lf.centre_index else None


def scene_crop(setting: Setting, truth: np.ndarray | None, d_range: tuple[float, float], shape) -> int:
    """The automatic crop (:func:`lfbench.evaluate.metrics.border_crop`) of the setting on the full grid.

    On a tilted plane the shift is that of the largest ``|d_F(x, y)|`` and the circle of confusion that of the
    largest ``|d - d_F(x, y)|`` (over the viewpoint's map `truth`, else over the range `d_range`).
    """
    focus, rho = setting.full_focus, setting.full_aperture
    if not setting.lens.tilted:
        rng = (float(truth.min()), float(truth.max())) if truth is not None else d_range
        return metrics.border_crop(rho, focus, rng)
    plane = rules.focus_plane(focus, setting.lens.tilt, shape).astype(np.float64)
    far = float(plane.flat[np.argmax(np.abs(plane))])
    if truth is not None:
        rel = truth - plane
        lo, hi = float(rel.min()), float(rel.max())
    else:
        lo, hi = d_range[0] - float(plane.max()), d_range[1] - float(plane.min())
    return metrics.border_crop(rho, far, (far + lo, far + hi))  # coc: rho max|d - d_F(x, y)|; shift: rho |far|


def scene_regions(truth: np.ndarray, setting: Setting) -> dict:
    """The regions (:func:`lfbench.core.regions.regions`) of the viewpoint's map at d_F(x, y) and rho_A.

    On a tilted plane in focus, background and foreground are those of ``d - d_F(x, y)`` at focus 0 (the same
    test ``|d - d_F| <= 1 / (2 rho_A)`` pixel by pixel); the depth-edge band is that of the map itself.
    """
    from lfbench.core.regions import regions

    focus, rho = setting.full_focus, setting.full_aperture
    masks = regions(truth, focus=focus, aperture=rho)
    if setting.lens.tilted:
        rel = truth - rules.focus_plane(focus, setting.lens.tilt, truth.shape)
        masks = {**regions(rel, focus=0.0, aperture=rho, edge_px=0), "edges": masks["edges"]}
    return masks


def prepare_scene(suite: Suite, gi: int, lf: LightField, *, folder: RunFolder, skey: str, cache_dir=None,
                  views_key: str | None = None) -> Prepared:
    """The scene's setting, crop, references and regions (see the module docstring); `views_key` is the scene's
    key without its lens (:func:`lfbench.evaluate.protocol.scene_key`), default `skey`."""
    g = suite.groups[gi]
    views_key = views_key or skey
    d_min, d_max, range_source = _disparity_range(suite, lf, views_key, cache_dir)
    rho = g.aperture_radius or rules.grid_aperture(*lf.grid_shape)
    setting = Setting.of_grid(lf.grid_shape, _focus(g.focus, lf, d_min, d_max, rho, g.lens), lens=g.lens,
                              aperture=rho)
    truth = view_truth(lf, setting)
    crop = suite.crop if suite.crop is not None else scene_crop(setting, truth, (d_min, d_max), lf.image_shape)
    refs = {name: _reference(name, lf, setting, folder, skey) for name in suite.references}
    for name, img in refs.items():
        if not isinstance(img, str):
            save_png(folder.reference_image(skey, name), img)
    masks = None
    if truth is not None:  # the scored regions, once per scene; saved for the visuals' crops
        masks = scene_regions(truth, setting)
        save_regions(folder.region_labels(skey), masks)
    floors = {name: reference_floor(name, lf, setting) for name in suite.references}
    return Prepared(lf, setting, 0.5 * (d_min + d_max), (d_min, d_max), crop, refs, folder, scene_key=skey,
                    cache_dir=cache_dir, range_source=range_source, regions=masks, floors=floors, truth=truth,
                    views_key=views_key)


def reference_floor(name: str, lf: LightField, setting: Setting) -> float:
    """The Monte-Carlo noise floor of a reference, dB (NaN when the light field does not say: a saved or real one).

    ``thin_lens``: the renderer's two-seed PSNR of that reference image (linear RGB, data range 1; its
    ``noise_psnr``).  ``dense_sas``: the views' two-seed PSNR plus ``10 log10 n`` for the ``n`` views inside
    the lens's aperture of radius rho_A around the viewpoint, whose independent noise the sum averages (each view
    has its own seed).  A score within :data:`lfbench.evaluate.results.SATURATION_DB` of it measures the
    reference's noise, not the method (reported as saturated, left out of claims).
    """
    focus, rho, lens = setting.full_focus, setting.full_aperture, setting.lens
    if name == "thin_lens":
        r = stored_reference(lf, focus, rho, lens)
        v = r.meta.get("noise_psnr") if r is not None else None
    else:
        v = lf.meta.get("noise_psnr_views")
        if v is not None:
            o = rules.centre_offsets(*lf.grid_shape) - np.asarray(lens.offset)  # (i - i_r, j - j_r)
            n = int(Aperture.of_lens(lens).contains(o[..., 0], o[..., 1], rho).sum())  # the views dense SAS sums
            v = float(v) + 10 * math.log10(max(n, 1))
    try:
        v = float(v)
    except (TypeError, ValueError):
        return math.nan
    return v if math.isfinite(v) else math.nan




def _reference(name: str, lf: LightField, setting: Setting, folder: RunFolder, skey: str):
    """A reference image at the setting's (d_F, rho_A) and lens, or the reason it is missing (its cases are skipped).

    ``dense_sas`` is ``sas`` on the full grid at the viewpoint (``centre``), on the tilted plane (``tilt``) with
    the lens's aperture fields as its parameters; where ``sas`` refuses (an aperture past the grid, a parameter it
    lacks), the refusal is the reason; below one view step (rho_A < 1) it would be the viewpoint's view alone,
    and is missing with that reason.
    """
    focus, rho, lens = setting.full_focus, setting.full_aperture, setting.lens
    if name == "thin_lens":
        r = stored_reference(lf, focus, rho, lens)
        return r.image if r is not None else (f"no thin-lens reference at d_F={focus:g}, rho_A={rho:g}, "
                                              f"lens {lens.label()} in the light field")
    if "sas" not in METHODS:
        return "method 'sas' is not registered"
    if rho < 1:  # the full grid samples the aperture one view step apart
        return (f"dense SAS is no reference for rho_A={rho:g} < 1 view step: the full grid's views inside it are "
                "the viewpoint's alone (a pinhole image); the thin lens is")
    ident = [focus, rho, method_version(METHODS.get("sas"))] + ([lens.key()] if not lens.is_default else [])
    path = folder.dense_sas_cache(skey, digest(ident))
    shape = (*lf.image_shape, 3)

    def parse(data: bytes) -> np.ndarray:
        img = checked.parse_npy(data)
        if img.shape != shape or img.dtype.kind != "f" or not np.isfinite(img).all():
            raise ValueError(f"not a finite float image of shape {shape} (shape {img.shape}, dtype {img.dtype})")
        return img

    img = checked.read_entry(path, parse, root=folder.cases)
    if img is not None:
        return img
    from lfbench.refocusing.request import refocus

    extra = {**lens_request(lf, setting), **(setting.lens.aperture if setting.lens.shaped else {})}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            img = refocus(lf, "sas", focus=focus, aperture=rho, **extra)
        except ValueError as e:  # sas cannot take this lens: no dense-SAS reference
            return f"no dense-SAS reference: {e}"
    checked.write_npy(path, img)
    return img


def lens_request(lf: LightField, setting: Setting) -> dict:
    """What a request (:func:`lfbench.refocusing.request.make_request`) adds for the setting's lens on `lf` (its
    grid): ``centre`` (the viewpoint's grid position) and ``tilt`` (px per view step of `lf` per px); ``{}`` for
    the paper's lens.  A shaped aperture's fields are the method's parameters, not the request's."""
    lens = setting.lens_on_grid
    out = {}
    if lens.offset != (0.0, 0.0):
        out["centre"] = tuple(float(c) for c in lf.view_coords[setting.view])
    if lens.tilted:
        out["tilt"] = lens.tilt
    return out


def save_regions(path: Path, r: dict) -> None:
    """Region masks (:func:`lfbench.core.regions.regions`) as one 8-bit label image:
    0 in focus, 1 background, 2 foreground, + 4 inside the depth-edge band."""
    import imageio.v3 as iio

    label = (r["background"] * 1 + r["foreground"] * 2 + r["edges"] * 4).astype(np.uint8)
    checked.write_bytes(path, iio.imwrite("<bytes>", label, extension=".png"))


def save_png(path: Path, image: np.ndarray) -> None:
    """An image as 8-bit sRGB PNG with its sha256 (the visuals; scores are computed on the float image)."""
    import imageio.v3 as iio

    data = np.round(metrics.to_display(image) * 255).astype(np.uint8)
    checked.write_bytes(path, iio.imwrite("<bytes>", data, extension=".png"))


def save_spectrum(folder: RunFolder, g, scene: str, lf: LightField) -> None:
    """The centre view's spectral sharpness (:func:`lfbench.evaluate.spectrum.sharpness`), for the report."""
    from lfbench.evaluate.spectrum import sharpness

    try:
        s = sharpness(lf.centre)
    except ValueError:  # a constant view has no spectrum to fit
        return
    checked.write_json(folder.spectrum(g.preset, scene),
               {"preset": g.preset, "scene": scene, "render_preset": g.render_preset,
                "camera_blur": float(lf.meta.get("camera_blur_px", math.nan)), "s2": s.s2, "slope": s.slope,
                "high_fraction": s.high_fraction})


def save_render_info(folder: RunFolder, g, scene: str, lf: LightField) -> None:
    """What the renderer rendered for the scene and what it cost (its meta: transport, path depth, spp, noise
    reached, seconds; each reference's), for the report's renders.md; nothing for a saved light field."""
    m = lf.meta
    if "spp_views" not in m:
        return
    refs = [{"focus": r.focus, "aperture": r.aperture, "spp": r.meta.get("spp"), "noise_db": r.meta.get("noise_psnr"),
             "seconds": r.meta.get("seconds")} for r in lf.references]
    checked.write_json(folder.render_info(g.preset, scene),
               {"preset": g.preset, "scene": scene, "grid": "x".join(map(str, lf.grid_shape)),
                "size": "x".join(map(str, lf.image_shape)), "transport": m.get("transport", ""),
                "max_depth": m.get("max_depth"), "category": g.category or (m.get("scene_params") or {}).get("category", ""),
                "spp_views": m.get("spp_views"), "noise_views_db": m.get("noise_psnr_views"),
                "view_seconds": m.get("view_render_seconds"), "render_seconds": m.get("render_seconds"),
                "cache_hit": bool(m.get("cache_hit")), "references": refs,
                "sensor_noise": g.sensor_noise.label() if g.sensor_noise is not None else ""})


def fractional_study(suite: Suite, prep: Prepared, folder: RunFolder) -> None:
    """dense_sas vs thin_lens at d_F = 0 and at a fractional d_F (what interpolation costs the reference)."""
    from lfbench.refocusing.request import refocus

    ff = suite.fractional_focus
    rows = []
    for f in (prep.focus, prep.focus + ff.focus):
        r = prep.lf.reference(f, prep.aperture)
        row = {"scene": ff.scene, "focus": f, "aperture": prep.aperture}
        if r is None or "sas" not in METHODS:
            row.update(psnr=math.nan, ssim=math.nan, note="no thin-lens reference" if r is None else "no sas")
        else:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                img = refocus(prep.lf, "sas", focus=f, aperture=prep.aperture)
            crop = suite.crop if suite.crop is not None else metrics.border_crop(prep.aperture, f, prep.d_range)
            p, s = metrics.score(r.image, img, crop)
            row.update(psnr=p, ssim=s, crop=crop, note="")
        rows.append(row)
    S, T = prep.lf.grid_shape
    write_json(folder.fractional, {"scene": ff.scene, "grid": f"{S}x{T}", "aperture": prep.aperture, "rows": rows})
    checked.write_json(folder.fractional_rows(prep.scene_key), rows)
