"""Report figures (matplotlib, Agg backend, written atomically): speed vs error, visual comparisons.

Plotting lives here, in the report layer, never in the metric or method code.
Visuals read the per-case 8-bit sRGB PNGs the runner stores in ``cases/``
(display images, so the error maps show display-referred errors).  A visual is a contact sheet:
the references, then at most :data:`MAX_METHODS` outputs of one kind of disparity (none, ground truth,
estimated: :func:`sheets`), each a column of panels in the tables' row order, wrapped to at most
:data:`MAX_COLUMNS` a band, with one colour bar for its error maps.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lfbench.report.figures import MARKERS, method_style, pyplot, save_figure  # noqa: F401  (re-exported)
from lfbench.evaluate.runfolder import RunFolder
from lfbench.report.published import METHOD_ORDER, capped_psnr
from lfbench.report.tables import row_label, row_order



def _pareto(points):
    """Indices of the points not dominated (faster and better)."""
    idx = sorted(range(len(points)), key=lambda i: (points[i][0], -points[i][1]))
    front, best = [], -np.inf
    for i in idx:
        if points[i][1] > best:
            front.append(i)
            best = points[i][1]
    return front


def speed_vs_error(df, path: str | Path) -> Path:
    """Time (log) against mean PSNR, a panel per preset and reference: each method its own marker and colour
    (:func:`lfbench.report.figures.method_style`, the same in every report), filled with ground-truth disparity
    and open without; alpha_s by the marker's size, a method's points joined in alpha_s order."""
    plt = pyplot()
    ok = df[(df["status"].fillna("ok") == "ok") & df["psnr"].notna() & df["seconds"].notna()]
    panels = sorted({(p, r) for p, r in zip(df["preset"], df["reference"])})
    n = max(len(panels), 1)
    ncol = n if n <= 2 else 2
    nrow = -(-n // ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(5.2 * ncol, 4.2 * nrow), squeeze=False)
    axes = [list(axes.ravel())]
    for ax in axes[0][n:]:
        ax.set_visible(False)
    alphas = sorted({int(a) for a in df["alpha_s"]})
    size = {a: 28 + 90 * i / max(len(alphas) - 1, 1) for i, a in enumerate(alphas)}
    rank = {m: i for i, m in enumerate(METHOD_ORDER)}
    rows = sorted({(m, d) for m, d in zip(df["method"], df["disparity"])},
                  key=lambda k: (rank.get(k[0], len(rank)), k[0], k[1] != "gt", k[1]))
    for ax, (p, r) in zip(axes[0], panels):
        sub = ok[(ok["preset"] == p) & (ok["reference"] == r)]
        g = sub.assign(psnr=capped_psnr(sub["psnr"])).groupby(["method", "disparity", "alpha_s"])[["seconds", "psnr"]].mean().reset_index()
        pts = list(zip(g["seconds"], g["psnr"]))
        for (m, d), line in g.groupby(["method", "disparity"]):
            marker, colour = method_style(m)
            line = line.sort_values("alpha_s")
            ax.plot(line["seconds"], line["psnr"], "-", color=colour, lw=0.8, alpha=0.6, zorder=1)
            ax.scatter(line["seconds"], line["psnr"], marker=marker, s=[size[int(a)] for a in line["alpha_s"]],
                       facecolors=colour if d == "gt" else "none", edgecolors=colour if d != "gt" else "black",
                       linewidths=1.2 if d != "gt" else 0.5, zorder=2)
        if pts:
            front = _pareto(pts)
            ax.plot([pts[i][0] for i in front], [pts[i][1] for i in front], "k:", lw=1, label="Pareto front")
        ax.set_xscale("log")
        ax.set_xlabel("time per refocus (s, log)")
        ax.set_ylabel("PSNR (dB)")
        ax.set_title(f"{p} vs {r}")
        ax.grid(True, which="both", alpha=0.3)
    from matplotlib.lines import Line2D

    handles = []
    for m, d in rows:
        marker, colour = method_style(m)
        handles.append(Line2D([], [], marker=marker, ls="", ms=7, label=row_label(m, d),
                              markerfacecolor=colour if d == "gt" else "none",
                              markeredgecolor="black" if d == "gt" else colour))
    handles += [Line2D([], [], marker="o", ls="", color="grey", ms=(size[a] ** 0.5), label=f"alpha_s = {a}")
                for a in alphas]
    fig.legend(handles=handles, loc="center left", bbox_to_anchor=(1.0, 0.5), frameon=False)
    if ok.empty:
        axes[0][0].text(0.5, 0.5, "no scored results", transform=axes[0][0].transAxes, ha="center")
    fig.suptitle("Speed vs quality (mean over scenes; up and left is better; filled: ground-truth disparity)")
    fig.subplots_adjust(hspace=0.35, wspace=0.25)
    return save_figure(fig, path)


def _read_png(path: Path):
    import imageio.v3 as iio

    return iio.imread(path).astype(np.float64) / 255.0


def _zoom_window(ref: np.ndarray, crop: int, size: int):
    """The window (of side `size`) with the most detail (gradient energy) inside the crop."""
    H, W = ref.shape[:2]
    g = np.abs(np.diff(ref.mean(-1), axis=0))[:, :-1] + np.abs(np.diff(ref.mean(-1), axis=1))[:-1, :]
    best, where = -1.0, (crop, crop)
    step = max(size // 4, 1)
    for y in range(crop, max(H - crop - size, crop) + 1, step):
        for x in range(crop, max(W - crop - size, crop) + 1, step):
            e = g[y : y + size, x : x + size].sum()
            if e > best:
                best, where = e, (y, x)
    return where


REGION_LABELS = {"background": (1, 1), "foreground": (2, 2), "edges": (4, 4)}  # (mask bits, value) in regions.png
REGION_COLOURS = {"background": "cyan", "foreground": "lime", "edges": "orange"}


def _region_windows(labels: np.ndarray | None, crop: int, size: int) -> list[tuple[str, int, int]]:
    """(region, y, x) of the window holding most of each region (background, foreground, depth edges)."""
    if labels is None:
        return []
    out = []
    for name, (bits, value) in REGION_LABELS.items():
        m = (labels & bits) == value
        H, W = m.shape
        if m[crop : H - crop, crop : W - crop].sum() < size:  # too little of it to show
            continue
        best, where = -1, None
        step = max(size // 4, 1)
        for y in range(crop, max(H - crop - size, crop) + 1, step):
            for x in range(crop, max(W - crop - size, crop) + 1, step):
                c = int(m[y : y + size, x : x + size].sum())
                if c > best:
                    best, where = c, (y, x)
        out.append((name, *where))
    return out


#: Outputs (methods) per contact sheet; a scene with more has several sheets (:func:`sheets`).
MAX_METHODS = 6
#: Images per band of a contact sheet: more wrap to the next band (their error maps under them, as in the first).
#: Two references and :data:`MAX_METHODS` outputs fit one band.
MAX_COLUMNS = 8
ERROR_CMAP = "magma"
ERROR_VMAX = 0.1  # the error maps' colour scale runs from 0 to this (sRGB, 0..1); larger errors saturate
COLOUR_BAR = "error colour bar"  # the label of the colour bar's axes
# A contact sheet's geometry in inches: a panel's side, the gap between panels, the room a band leaves above it
# for its images' titles (three lines), between bands, at the left for the row names, for the title and the bar.
_PANEL, _GAP, _TITLES, _BAND_GAP, _LEFT, _TOP, _BAR = 1.6, 0.05, 0.4, 0.2, 0.45, 0.35, 0.75


@dataclass(frozen=True)
class SheetLayout:
    """Where a contact sheet puts its panels: `bands` bands of at most `columns` images, each image a column
    of `panel_rows` panels (the image, its zoom, the error maps) within its band."""

    images: int
    panel_rows: int
    bands: int
    columns: int

    @property
    def shape(self) -> tuple[int, int]:
        """(rows, columns) of the grid of panels."""
        return self.bands * self.panel_rows, self.columns

    def place(self, image: int, panel: int) -> tuple[int, int]:
        """(row, column) in the grid of panel `panel` (0: the image) of image number `image`."""
        band, column = divmod(image, self.columns)
        return band * self.panel_rows + panel, column


def sheet_layout(images: int, panel_rows: int, *, max_columns: int = MAX_COLUMNS) -> SheetLayout:
    """The layout of `images` images of `panel_rows` panels each: as few bands as `max_columns` allows, the
    images spread evenly over them (16 images at max_columns = 7: 3 bands of 6, the last holding 4)."""
    if images < 1 or panel_rows < 1 or max_columns < 1:
        raise ValueError(f"a contact sheet needs at least one image, one panel row and one column, got "
                         f"images={images}, panel_rows={panel_rows}, max_columns={max_columns}")
    bands = -(-images // max_columns)
    return SheetLayout(images, panel_rows, bands, -(-images // bands))


def error_scale_label(reference: str) -> str:
    """What the contact sheet's colour bar measures, its unit and its scale."""
    return (f"|error| against {reference}: mean over R, G, B of |difference| of the 8-bit sRGB images, on 0..1 "
            f"(1 = 255 levels); colours saturate at {ERROR_VMAX:g} ({ERROR_VMAX * 255:.0f} levels)")


class _SheetAxes:
    """The axes of a contact sheet, placed in inches (no layout engine: a sheet has a hundred axes or more).

    Rows of a band: the image, the zoom, |error| in the zoom, each `_PANEL` high; then, with region windows,
    one row of three small squares (a window each) a third as high.
    """

    def __init__(self, fig, layout: SheetLayout, windows: int):
        self.fig, self.layout = fig, layout
        self.heights = [_PANEL] * 3 + ([(_PANEL - 2 * _GAP) / 3] if windows else [])
        band = _TITLES + sum(self.heights) + _GAP * (len(self.heights) - 1)
        self.band = band + _BAND_GAP
        self.size = (_LEFT + layout.columns * (_PANEL + _GAP), _TOP + layout.bands * self.band - _BAND_GAP + _BAR)
        fig.set_size_inches(*self.size)

    def add(self, image: int, panel: int, part: int = 0, parts: int = 1):
        """The axes of panel `panel` of image `image`; `part` of `parts` side by side (the region windows)."""
        band, column = divmod(image, self.layout.columns)
        top = _TOP + band * self.band + _TITLES + sum(self.heights[:panel]) + _GAP * panel
        h = self.heights[panel]
        w = (_PANEL - _GAP * (parts - 1)) / parts
        left = _LEFT + column * (_PANEL + _GAP) + part * (w + _GAP)
        W, H = self.size
        ax = self.fig.add_axes((left / W, 1 - (top + h) / H, w / W, h / H))
        ax.set_xticks([])
        ax.set_yticks([])
        return ax

    def colour_bar_axes(self):
        """A horizontal strip under the last band, centred, 0.7 of the bands' width."""
        W, H = self.size
        width = self.layout.columns * (_PANEL + _GAP) * 0.7
        left = _LEFT + (self.layout.columns * (_PANEL + _GAP) - width) / 2
        return self.fig.add_axes((left / W, (_BAR - 0.3) / H, width / W, 0.13 / H), label=COLOUR_BAR)


def _draw_column(sheet: _SheetAxes, k: int, img, ref0, zoom, windows, crop) -> list:
    """Image `k`'s panels, top to bottom: the image (crop in yellow, zoom in red, region windows in their
    colours), its zoom, its |error| in the zoom, and in each region window side by side; returns their axes."""
    plt = pyplot()
    y, x, size = zoom
    H, W = img.shape[:2]
    half = size // 2
    axes = [sheet.add(k, p) for p in range(3)]
    axes[0].imshow(np.clip(img, 0, 1))
    axes[0].add_patch(plt.Rectangle((x, y), size, size, fill=False, color="red", lw=1))
    if crop:
        axes[0].add_patch(plt.Rectangle((crop, crop), W - 2 * crop, H - 2 * crop, fill=False, color="yellow", lw=0.6,
                                        ls="--"))
    for region, ry, rx in windows:
        axes[0].add_patch(plt.Rectangle((rx, ry), half, half, fill=False, color=REGION_COLOURS[region], lw=0.8))
    axes[1].imshow(np.clip(img[y : y + size, x : x + size], 0, 1), interpolation="nearest")
    err = np.abs(img - ref0).mean(-1)
    axes[2].imshow(err[y : y + size, x : x + size], cmap=ERROR_CMAP, vmin=0, vmax=ERROR_VMAX, interpolation="nearest")
    for part, (region, ry, rx) in enumerate(windows):
        ax = sheet.add(k, 3, part, len(windows))
        ax.imshow(err[ry : ry + half, rx : rx + half], cmap=ERROR_CMAP, vmin=0, vmax=ERROR_VMAX, interpolation="nearest")
        for spine in ax.spines.values():
            spine.set_edgecolor(REGION_COLOURS[region])
            spine.set_linewidth(1.5)
        axes.append(ax)
    return axes


def contact_sheet(references: dict, outputs: dict, *, crop: int = 0, title: str = "",
                  regions: np.ndarray | None = None):
    """The figure of :func:`visual`: references then outputs (their labels as panel titles), wrapped to
    :data:`MAX_COLUMNS` images a band (:func:`sheet_layout`), and one colour bar for every error map."""
    import textwrap

    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize

    plt = pyplot()
    images = {**references, **outputs}
    names = list(images)
    ref_name = next(iter(references)) if references else names[0]
    ref0 = images[ref_name]
    H, W = ref0.shape[:2]
    size = max(16, min(H, W) // 3)
    y, x = _zoom_window(ref0, crop, size)
    windows = _region_windows(regions if regions is not None and regions.shape == (H, W) else None, crop, size // 2)
    layout = sheet_layout(len(names), 3 + bool(windows))
    fig = plt.figure()
    sheet = _SheetAxes(fig, layout, len(windows))
    side = ["full (crop: yellow)", f"zoom ({size} px, red box)", f"|error| in the zoom\nvs {ref_name}"]
    side += ["regions"] if windows else []
    for k, name in enumerate(names):
        axes = _draw_column(sheet, k, images[name], ref0, (y, x, size), windows, crop)
        axes[0].set_title(textwrap.fill(name, 24), fontsize=7)
        if k % layout.columns == 0:
            for ax, text in zip(axes, side):
                ax.set_ylabel(text, fontsize=7)
    bar = fig.colorbar(ScalarMappable(Normalize(0, ERROR_VMAX), cmap=ERROR_CMAP), cax=sheet.colour_bar_axes(),
                       orientation="horizontal", extend="max")
    note = error_scale_label(ref_name)
    if windows:
        note += (f". Row 'regions': |error| in the {size // 2} px window holding most of the "
                 + ", ".join(f"{r} ({REGION_COLOURS[r]})" for r, _, _ in windows) + ", boxed on the full image")
    bar.set_label(textwrap.fill(note, 110), fontsize=7)
    bar.ax.tick_params(labelsize=7)
    bar.ax.set_label(COLOUR_BAR)
    if title:
        fig.suptitle(title, fontsize=10, y=1 - 0.08 / sheet.size[1], va="top")
    return fig


def visual(scene: str, references: dict, outputs: dict, path: str | Path, *, crop: int = 0, title: str = "",
           regions: np.ndarray | None = None) -> Path:
    """A contact sheet of one scene (:func:`contact_sheet`): a column per reference and output (their full
    image, a zoomed crop, |error| against the first reference in the zoom and, given the label image of the
    scored regions, in the window that holds most of the background, of the foreground and of the depth-edge
    band), at most :data:`MAX_COLUMNS` a band, one colour bar for the error maps."""
    return save_figure(contact_sheet(references, outputs, crop=crop, title=title or scene, regions=regions), path,
                       dpi=80)  # committed with the report: keep it small


#: The disparity sources a contact sheet shows of a method, in this order of preference when it has none of them.
SHEET_SOURCES = ("gt", "none", "estimated")


def sheet_rows(g) -> list[tuple[str, str, str]]:
    """(method, disparity, case_key) of every output a contact sheet shows from the rows `g` of one scene at one
    alpha_s: each method's ground-truth, no-disparity and estimated outputs (else its first source), ordered as
    the tables' rows (:func:`lfbench.report.tables.row_order`)."""
    keys = {}
    for m, gm in g.groupby("method", sort=False):
        have = list(dict.fromkeys(gm["disparity"]))
        for d in [s for s in SHEET_SOURCES if s in have] or have[:1]:
            keys[(m, d)] = str(gm[gm["disparity"] == d]["case_key"].iloc[0])
    return [(m, d, keys[(m, d)]) for m, d in row_order(keys)]


#: The kinds of disparity a contact sheet holds one of, in the order of a scene's sheets, and how its title names them.
SHEET_KINDS = {"none": "methods that use no disparity", "gt": "ground-truth disparity",
               "estimated": "estimated disparity", "other": "other disparity sources"}


def sheet_kind(disparity: str) -> str:
    """The kind of sheet (:data:`SHEET_KINDS`) an output of the disparity source `disparity` goes on."""
    return disparity if disparity in ("none", "gt", "estimated") else "other"


def sheets(rows, *, max_methods: int = MAX_METHODS) -> list[tuple[str, list]]:
    """The contact sheets of one scene: [(kind, rows)] from its (method, disparity, case_key) `rows` in the tables'
    order (:func:`sheet_rows`).  Each sheet holds outputs of one kind (:func:`sheet_kind`: no disparity, ground truth,
    estimated, other sources; the kinds in the order of :data:`SHEET_KINDS`), at most `max_methods` of them: a kind
    with more is spread evenly over as few sheets as that allows (14 outputs at 6 a sheet: 5, 5 and 4)."""
    if isinstance(max_methods, bool) or not isinstance(max_methods, int) or max_methods < 1:
        raise ValueError(f"max_methods must be a whole number >= 1, got {max_methods!r}")
    out = []
    for kind in SHEET_KINDS:
        block = [r for r in rows if sheet_kind(r[1]) == kind]
        if not block:
            continue
        count = -(-len(block) // max_methods)  # ceil: the fewest sheets of at most max_methods
        size = -(-len(block) // count)  # the outputs spread evenly over them
        out += [(kind, block[i : i + size]) for i in range(0, len(block), size)]
    return out


def sheet_names(base: str, kinds: list[str]) -> list[str]:
    """The file names of a scene's sheets: ``<base>_sheet<k>_<kind>.png``, k counting from 1 (zero-padded to the
    width of the count), so that they sort in the order :func:`sheets` gives them."""
    width = len(str(len(kinds)))
    return [f"{base}_sheet{k:0{width}d}_{kind}.png" for k, kind in enumerate(kinds, 1)]


def visuals(df, out: Path, run: RunFolder) -> list[Path]:
    """The contact sheets of each scene (:func:`sheets`, named by :func:`sheet_names`: ``visual_<scene>_sheet1_none.png``,
    ...) from the run folder's images at the largest alpha_s (:func:`sheet_rows`)."""
    written = []
    if "case_key" not in df.columns or "scene_key" not in df.columns:
        return written
    ok = df[df["status"].fillna("ok").isin(["ok", "skipped"]) & df["seconds"].notna()]
    for (preset, scene), g in ok.groupby(["preset", "scene"]):
        amax = int(g["alpha_s"].max())
        g = g[g["alpha_s"] == amax]
        skey = str(g["scene_key"].iloc[0])
        refs = {}
        for r in ("thin_lens", "dense_sas"):
            p = run.reference_image(skey, r)
            if p.is_file():
                refs[r] = _read_png(p)
        shown = [(m, d, key) for m, d, key in sheet_rows(g) if run.case_image(key).is_file()]
        if not shown:
            continue
        crop = int(g["crop"].iloc[0]) if "crop" in g.columns and not np.isnan(g["crop"].iloc[0]) else 0
        safe = "".join(ch if ch.isalnum() or ch in "-_" else "_" for ch in str(scene))
        twice = ok[ok["scene"] == scene]["preset"].nunique() > 1  # same scene name in two presets
        labels = run.region_labels(skey)
        regions = None
        if labels.is_file():
            import imageio.v3 as iio

            regions = iio.imread(labels)
        parts = sheets(shown)
        names = sheet_names(f"visual_{preset}_{safe}" if twice else f"visual_{safe}", [kind for kind, _ in parts])
        for k, ((kind, part), name) in enumerate(zip(parts, names), 1):
            outs = {row_label(m, d): _read_png(run.case_image(key)) for m, d, key in part}
            title = f"{scene} ({preset}, alpha_s = {amax}): {SHEET_KINDS[kind]}, sheet {k} of {len(parts)}"
            written.append(visual(scene, refs, outs, out / name, crop=crop, title=title, regions=regions))
    return written
