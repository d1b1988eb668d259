"""Pictures of a sweep, drawn with matplotlib's Figure API and its Agg canvas.

No pyplot and no ``matplotlib.use``: drawing here never touches the user's backend or
pyplot's figures (a notebook keeps its own), and needs no display.

Everything here reads the files that ``feedload sweep`` writes into a directory
(``loadmap.parquet``, ``lower.parquet``, ``upper.parquet``, ``attitudes.parquet``,
``summary.json`` and, when present, ``branches.parquet``), so ``feedload plot DIR`` needs no
re-solve. Only an attitude picture of a direction that the sweep did not store solves that
one direction again, from the config text kept in the Parquet metadata.

Pictures (PNG, fixed pixel sizes, see ``SIZES``):

- ``loadmap.png``: total load over train (x) and elevation (y): heatmap, labelled contour
  lines, colour bar [N], maximum marked and annotated, failed cells hatched. A grid with a
  single angle on one axis is drawn as a curve over the other axis.
- ``<guide>_vs_<angle>.png`` (``lower_vs_train.png``, ``upper_vs_elevation.png``): each
  guide's load and elastic energy against its angle: the lowest minimum, the other minima
  found, every branch and fold when ``branches.parquet`` / ``summary.json`` hold them.
- ``envelope.png`` (when the sweep has the design envelope): the envelope minus the
  lowest-branch total over the map, the worst reachable cell starred.
- ``attitude_T{train}_E{elev}.png``: both guides in 3D in the ship frame, equal axis
  scales, pieces coloured by local curvature, end-fitting frames, train and elevation axes.
"""

from __future__ import annotations

import textwrap
from dataclasses import dataclass, replace
from pathlib import Path

import matplotlib
import numpy as np
import pandas as pd
from matplotlib import colors as mcolors
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.cm import ScalarMappable
from matplotlib.collections import PatchCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch, Rectangle
from matplotlib.ticker import MaxNLocator

from feedload.io import atomic_path
from feedload.io.sweepdir import SweepData, read_sweep
from feedload.loadmap import load_extremes, model_load_column

GUIDES = ("lower", "upper")
DPI = 100


def new_figure(size) -> Figure:
    """A figure of ``size`` [inch] with constrained layout on its own Agg canvas (no
    pyplot: nothing global is created or kept)."""
    fig = Figure(figsize=size, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def colormap(name):
    """Matplotlib's registered colour map ``name``."""
    return matplotlib.colormaps[name]

#: figure size [inch] of each picture; at ``DPI`` these give the PNG size in pixels
SIZES = {"loadmap": (11.0, 6.5), "guide": (10.0, 7.0), "attitude": (9.0, 10.0)}
#: most points per axis that contour lines are traced on (the heatmap keeps every cell)
CONTOUR_POINTS = 400
#: most image cells per axis (train, elevation); bigger grids are averaged over blocks
IMAGE_CELLS = (1000, 600)
#: maps of at most this many cells get each cell's value written instead of contour lines
CELL_LABELS = 120
#: most blocks per axis on which scattered failed cells are hatched
HATCH_CELLS = 300
#: guide angles beyond which curves are drawn without point markers
MARKER_LIMIT = 60
FAILED_COLOUR = "#d62728"
SWITCH_COLOUR = "#ff7f0e"
LIMIT_COLOUR = "#b2182b"
#: PNG text key of an attitude picture's curvature scale top [1/m]
CURVATURE_KEY = "feedload curvature scale max [1/m]"
BAD_COLOUR = "#bdbdbd"


def pixel_size(kind) -> tuple[int, int]:
    """(width, height) [px] of a picture of ``kind`` ('loadmap', 'guide', 'attitude')."""
    width, height = SIZES[kind]
    return round(width * DPI), round(height * DPI)


# ----------------------------------------------------------------------------- reading


def load_grid(loadmap: pd.DataFrame, column="total_load_N"):
    """The map as arrays: train (N,), elevation (M,), values (N, M) and ok (N, M).

    Cells absent from the table are NaN and not ok.
    """
    train = np.unique(loadmap["train_deg"].to_numpy(dtype=float))
    elevation = np.unique(loadmap["elevation_deg"].to_numpy(dtype=float))
    i = np.searchsorted(train, loadmap["train_deg"].to_numpy(dtype=float))
    j = np.searchsorted(elevation, loadmap["elevation_deg"].to_numpy(dtype=float))
    values = np.full((train.size, elevation.size), np.nan)
    ok = np.zeros((train.size, elevation.size), dtype=bool)
    values[i, j] = pd.to_numeric(loadmap[column], errors="coerce").to_numpy(dtype=float)
    ok[i, j] = loadmap["ok"].to_numpy(dtype=bool)
    values[~ok] = np.nan
    return train, elevation, values, ok


def model_extremes(data: SweepData, model) -> dict:
    """{'max': ..., 'min': ...} of a model's total load (see feedload.loadmap.load_extremes)."""
    stored = (data.summary.get("load_extremes") or {}).get(model)
    if stored:
        return stored
    if model == data.models[0] and data.summary.get("max_total_load"):
        return {key: data.summary[f"{key}_total_load"] for key in ("max", "min")
                if data.summary.get(f"{key}_total_load")}
    return load_extremes(data.loadmap, model)


def max_direction(data: SweepData):
    """(train, elevation, load) [deg, deg, N] of the largest total load, or None."""
    extreme = data.summary.get("max_total_load")
    if extreme:
        return extreme["train_deg"], extreme["elevation_deg"], extreme["load_N"]
    good = data.loadmap[data.loadmap["ok"]]
    if not len(good) or good["total_load_N"].isna().all():
        return None
    row = good.loc[good["total_load_N"].idxmax()]
    return float(row["train_deg"]), float(row["elevation_deg"]), float(row["total_load_N"])


# ----------------------------------------------------------------------------- helpers


#: the PNG text chunk that holds the run id of the sweep a picture was drawn from
RUN_ID_KEY = "feedload run id"


def png_run_id(path) -> str | None:
    """The run id a feedload PNG was drawn from (None: unknown, or not readable)."""
    from PIL import Image
    try:
        with Image.open(path) as image:
            return image.text.get(RUN_ID_KEY)
    except (OSError, ValueError, SyntaxError):
        return None


def _save(fig, path, metadata=None, run_id=None) -> Path:
    """Save ``fig`` as PNG to ``path`` atomically (temporary file, then rename), tagged
    with the ``run_id`` of the sweep it shows.

    ``metadata``: extra PNG text chunks (key -> str).
    """
    path = Path(path)
    metadata = {"Software": "feedload", **(metadata or {})}
    if run_id:
        metadata[RUN_ID_KEY] = run_id
    with atomic_path(path) as temporary:
        fig.savefig(temporary, format="png", dpi=DPI, metadata=metadata)
    return path


def _model_label(model) -> str:
    if model == "capstan":
        return "total load (capstan model: belt tension at the automat) [N]"
    return f"total load ({model or 'paper'} model) [N]"


def _label_format(levels) -> str:
    """printf format for contour labels: as many decimals as the level spacing needs."""
    if len(levels) < 2:
        return "%.1f"
    step = float(np.min(np.diff(levels)))
    decimals = int(max(0, min(4, -np.floor(np.log10(step)) if step > 0 else 1)))
    return f"%.{decimals}f"


def _runs(flags):
    """(first, last) index of every run of True in a 1-D boolean array."""
    flags = np.asarray(flags, dtype=bool)
    if not flags.any():
        return []
    edges = np.diff(np.concatenate([[0], flags.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1))


def _half_steps(values):
    """Half the spacing below and above each grid value (1 deg for a single value)."""
    if values.size == 1:
        return np.array([0.5]), np.array([0.5])
    gaps = np.diff(values) / 2
    return np.concatenate([[gaps[0]], gaps]), np.concatenate([gaps, [gaps[-1]]])


def _fmt_angle(value) -> str:
    return f"{value:g}"


def _annotate_point(ax, x, y, text, xlim, ylim, colour="black"):
    """Annotation with an arrow, placed towards the middle of the axes so it stays inside."""
    fx = 0.5 if xlim[1] == xlim[0] else (x - xlim[0]) / (xlim[1] - xlim[0])
    fy = 0.5 if ylim[1] == ylim[0] else (y - ylim[0]) / (ylim[1] - ylim[0])
    dx, dy = (-1 if fx > 0.5 else 1), (-1 if fy > 0.5 else 1)
    ax.annotate(text, xy=(x, y), xytext=(dx * 50, dy * 38), textcoords="offset points",
                ha="right" if dx < 0 else "left", va="top" if dy < 0 else "bottom",
                fontsize=10, color=colour, zorder=6,
                bbox={"boxstyle": "round,pad=0.35", "fc": "white", "ec": colour, "alpha": 0.9},
                arrowprops={"arrowstyle": "->", "color": colour, "lw": 1.2})


# ----------------------------------------------------------------------------- load map


def plot_loadmap(data: SweepData, path, limit=None) -> Path:
    """``loadmap.png``: total load over train (x) and elevation (y), a panel per model.

    ``limit``: a design limit of the total load [N], drawn as a contour line (a level line
    on a map drawn as a curve).
    """
    models = [m for m in data.models if model_load_column(m) in data.loadmap] or ["paper"]
    width, height = SIZES["loadmap"]
    fig = new_figure((width, height * len(models)))
    axes = fig.subplots(len(models), 1, squeeze=False)
    for ax, model in zip(axes[:, 0], models):
        train, elevation, values, ok = load_grid(data.loadmap, model_load_column(model))
        extremes = model_extremes(data, model)
        if train.size > 1 and elevation.size > 1:
            _loadmap_2d(fig, ax, train, elevation, values, ok, data, model, extremes,
                        limit=limit)
        else:
            _loadmap_1d(ax, train, elevation, values, ok, data, model, extremes)
            if limit is not None:
                ax.axhline(limit, color=LIMIT_COLOUR, lw=2, ls="--",
                           label=f"design limit {limit:g} N")
                ax.legend(fontsize=9, loc="best")
        failed = int((~ok).sum())
        title = (f"Feed load map ({model} model): {train.size} train x {elevation.size} "
                 "elevation angles" + (f", {failed} failed cells" if failed else ""))
        ax.set_title(title, fontsize=13)
    return _save(fig, path, run_id=data.run_id)


def _extreme_point(extremes, key):
    """(train, elevation, load) [deg, deg, N] of an extreme, or None."""
    extreme = extremes.get(key)
    if not extreme:
        return None
    return extreme["train_deg"], extreme["elevation_deg"], extreme["load_N"]


def _loadmap_2d(fig, ax, train, elevation, values, ok, data, model, extremes, limit=None):
    below_t, above_t = _half_steps(train)
    below_e, above_e = _half_steps(elevation)
    x_edges = np.concatenate([train - below_t, [train[-1] + above_t[-1]]])
    y_edges = np.concatenate([elevation - below_e, [elevation[-1] + above_e[-1]]])
    finite = np.isfinite(values)
    cmap = colormap("viridis").with_extremes(bad=BAD_COLOUR)
    if finite.any():
        lo, hi = float(np.nanmin(values)), float(np.nanmax(values))
    else:
        lo, hi = 0.0, 1.0
    if hi <= lo:
        lo, hi = lo - 0.5, hi + 0.5
    norm = mcolors.Normalize(lo, hi)
    uniform = (np.allclose(np.diff(train), train[1] - train[0], rtol=1e-6)
               and np.allclose(np.diff(elevation), elevation[1] - elevation[0], rtol=1e-6))
    if uniform:
        # a big grid is averaged over blocks of cells to about the pixel resolution
        kt = max(1, int(np.ceil(train.size / IMAGE_CELLS[0])))
        ke = max(1, int(np.ceil(elevation.size / IMAGE_CELLS[1])))
        shown = _block_mean(values, kt, ke)
        step_t = (x_edges[-1] - x_edges[0]) / train.size
        step_e = (y_edges[-1] - y_edges[0]) / elevation.size
        image = ax.imshow(np.ma.masked_invalid(shown.T), origin="lower", aspect="auto",
                          cmap=cmap, norm=norm, interpolation="nearest",
                          extent=(x_edges[0], x_edges[0] + step_t * kt * shown.shape[0],
                                  y_edges[0], y_edges[0] + step_e * ke * shown.shape[1]))
    else:
        image = ax.pcolormesh(x_edges, y_edges, np.ma.masked_invalid(values.T), cmap=cmap,
                              norm=norm, rasterized=True)
    colorbar = fig.colorbar(image, ax=ax, pad=0.01, fraction=0.05)
    colorbar.set_label(_model_label(model), fontsize=11)

    if values.size <= CELL_LABELS:
        # few cells: each one's value, in a colour readable on its fill
        size = 9 if values.size <= 40 else 7
        for i, t in enumerate(train):
            for j, e in enumerate(elevation):
                if np.isfinite(values[i, j]):
                    ax.annotate(f"{values[i, j]:.1f} N", (t, e), xytext=(0, -9),
                                textcoords="offset points", ha="center", va="top",
                                fontsize=size, zorder=3,
                                color="black" if norm(values[i, j]) > 0.55 else "white")
    # contour lines on a decimated grid (every cell stays in the heatmap)
    elif finite.sum() >= 4 and hi - lo > 1e-9 * max(1.0, abs(hi)):
        st = max(1, int(np.ceil(train.size / CONTOUR_POINTS)))
        se = max(1, int(np.ceil(elevation.size / CONTOUR_POINTS)))
        levels = MaxNLocator(nbins=9).tick_values(lo, hi)
        # no level hugging an extreme: its tiny contour would sit on the marker
        levels = levels[(levels > lo + 0.03 * (hi - lo)) & (levels < hi - 0.03 * (hi - lo))]
        if levels.size:
            lines = ax.contour(train[::st], elevation[::se],
                               np.ma.masked_invalid(values[::st, ::se].T), levels=levels,
                               colors="white", linewidths=0.8, alpha=0.85)
            labels = ax.clabel(lines, fmt=_label_format(levels), fontsize=8, inline=True,
                               inline_spacing=4)
            _drop_edge_labels(ax, labels, x_edges, y_edges)

    handles = []
    failed = ~ok
    if failed.any():
        _hatch_failed(ax, train, elevation, failed, x_edges, y_edges)
        handles.append(Patch(facecolor=BAD_COLOUR, edgecolor=FAILED_COLOUR, hatch="///",
                             label=f"failed cell ({int(failed.sum())})"))
    ax.set_xlim(x_edges[0], x_edges[-1])
    ax.set_ylim(y_edges[0], y_edges[-1])
    switches = branch_switches(data)
    handles += _draw_switches(ax, switches)
    extreme = _extreme_point(extremes, "max")
    if extreme is not None:
        t, e, load = extreme
        ax.plot([t], [e], marker="*", ms=17, mfc="#ff3b3b", mec="white", mew=1.2, ls="none",
                zorder=7, clip_on=False)
        cliff = _beside_switch(switches, t, e)
        _annotate_point(ax, t, e, f"max {load:.1f} N\ntrain {t:g}°, elev. {e:g}°"
                        + (f"\nbeside a branch switch of the\n{cliff} guide: the load "
                           "jumps here" if cliff else ""),
                        ax.get_xlim(), ax.get_ylim())
        handles.append(Line2D([], [], marker="*", ms=13, mfc="#ff3b3b", mec="white", ls="none",
                              label=f"maximum {load:.1f} N"))
    low = extremes.get("min")
    if low:
        ax.plot([low["train_deg"]], [low["elevation_deg"]], marker="v", ms=9, mfc="white",
                mec="black", ls="none", zorder=7, clip_on=False)   # whole even on the edge
        handles.append(Line2D([], [], marker="v", ms=8, mfc="white", mec="black", ls="none",
                              label=f"minimum {low['load_N']:.1f} N at train "
                                    f"{low['train_deg']:g}°, elev. {low['elevation_deg']:g}°"))
    if limit is not None:
        if finite.any() and lo < limit < hi:
            ax.contour(train, elevation, np.ma.masked_invalid(values.T), levels=[limit],
                       colors=LIMIT_COLOUR, linewidths=2.0, linestyles="--", zorder=6)
        handles.append(Line2D([], [], color=LIMIT_COLOUR, lw=2, ls="--",
                              label=f"design limit {limit:g} N "
                                    f"({int((values > limit).sum())} cells above)"))
    if handles and len(data.models) > 1:
        ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.1),
                  ncol=len(handles), fontsize=9, frameon=False)
    elif handles:
        fig.legend(handles=handles, loc="outside lower center", ncol=min(len(handles), 3),
                   fontsize=9, frameon=False)
    ax.set_xlabel("train [deg]", fontsize=11)
    ax.set_ylabel("elevation [deg]", fontsize=11)
    ax.xaxis.set_major_locator(MaxNLocator(nbins=12, steps=[1, 2, 2.5, 3, 5, 10]))
    ax.yaxis.set_major_locator(MaxNLocator(nbins=10, steps=[1, 2, 2.5, 5, 10]))


@dataclass
class BranchSwitch:
    """Where the reported (lowest) minimum of a guide changes branch between two angles."""

    guide: str
    axis: str            # 'train' or 'elevation'
    before_deg: float    # last angle on the old branch [deg]
    after_deg: float     # first angle on the new branch [deg]
    from_branch: int
    to_branch: int
    load_jump_N: float   # load after minus load before [N]

    @property
    def at_deg(self) -> float:
        return 0.5 * (self.before_deg + self.after_deg)


def branch_switches(data: SweepData) -> list[BranchSwitch]:
    """Every switch of the reported branch between neighbouring solved angles of a guide."""
    found = []
    for name in GUIDES:
        frame = data.guides[name]
        if "branch_id" not in frame:
            continue
        frame = frame[frame["ok"].astype(bool)].sort_values("angle_deg")
        ids = pd.to_numeric(frame["branch_id"], errors="coerce").to_numpy(dtype=float)
        angle = frame["angle_deg"].to_numpy(dtype=float)
        load = pd.to_numeric(frame["load_N"], errors="coerce").to_numpy(dtype=float)
        for i in np.flatnonzero((ids[1:] != ids[:-1]) & np.isfinite(ids[1:])
                                & np.isfinite(ids[:-1])):
            found.append(BranchSwitch(name, data.moves_with(name), angle[i], angle[i + 1],
                                      int(ids[i]), int(ids[i + 1]), load[i + 1] - load[i]))
    return found


def _draw_switches(ax, switches, along=None) -> list:
    """Dashed lines on the load map where a guide's reported branch switches (a jump).

    ``along``: the x axis's angle name of a map drawn as a curve (None: a 2D map).
    """
    if along is not None:
        switches = [replace(w, axis="train") for w in switches if w.axis == along]
    handles = []
    for guide in GUIDES:
        mine = [w for w in switches if w.guide == guide]
        for w in mine:
            line = ax.axvline if w.axis == "train" else ax.axhline
            line(w.at_deg, color=SWITCH_COLOUR, lw=1.4, ls=(0, (5, 3)), zorder=5)
        # one label per group of switches closer than 4 % of the axis (they would overlap)
        groups = []
        for w in sorted(mine, key=lambda w: w.at_deg):
            low, high = ax.get_xlim() if w.axis == "train" else ax.get_ylim()
            if groups and w.at_deg - groups[-1][-1].at_deg < 0.04 * abs(high - low):
                groups[-1].append(w)
            else:
                groups.append([w])
        for group in groups if len(groups) <= 12 else []:
            w = group[0]
            at = float(np.mean([g.at_deg for g in group]))
            text = ("→".join([str(w.from_branch)] + [str(g.to_branch) for g in group]) + "\n"
                    + ", ".join(f"{g.load_jump_N:+.2f}" for g in group) + " N")
            x, y = (at, 1.0) if w.axis == "train" else (1.0, at)
            ax.annotate(text, (x, y),
                        xycoords=("data", "axes fraction") if w.axis == "train"
                        else ("axes fraction", "data"), xytext=(0, -3),
                        textcoords="offset points", ha="center" if w.axis == "train" else "right",
                        va="top" if w.axis == "train" else "center", fontsize=7.5,
                        color="black", zorder=8,
                        bbox={"boxstyle": "round,pad=0.15", "fc": "white",
                              "ec": SWITCH_COLOUR, "alpha": 0.85})
        if mine:
            handles.append(Line2D([], [], color=SWITCH_COLOUR, lw=1.4, ls=(0, (5, 3)),
                                  label=f"{guide} guide's reported branch switches "
                                        f"({len(mine)}; load jump there)"))
    return handles


def _beside_switch(switches, train_deg, elevation_deg):
    """The guide whose branch switch is next to the cell (train, elevation), or None."""
    for w in switches:
        at = train_deg if w.axis == "train" else elevation_deg
        if np.isclose(at, w.before_deg) or np.isclose(at, w.after_deg):
            return w.guide
    return None


def _drop_edge_labels(ax, labels, x_edges, y_edges, margin=0.03):
    """Remove contour labels within ``margin`` (axes fraction) of the frame: they get cut."""
    width, height = x_edges[-1] - x_edges[0], y_edges[-1] - y_edges[0]
    for text in labels:
        x, y = text.get_position()
        fx, fy = (x - x_edges[0]) / width, (y - y_edges[0]) / height
        if min(fx, 1 - fx) < margin or min(fy, 1 - fy) < margin:
            text.remove()


def _hatch_failed(ax, train, elevation, failed, x_edges, y_edges):
    """Hatch failed cells: whole failed columns / rows as bands, the rest cell by cell."""
    style = {"facecolor": "none", "edgecolor": FAILED_COLOUR, "hatch": "///", "linewidth": 0,
             "zorder": 4}
    whole_t = failed.all(axis=1)
    whole_e = failed.all(axis=0)
    for a, b in _runs(whole_t):
        ax.axvspan(x_edges[a], x_edges[b + 1], **style)
    for a, b in _runs(whole_e):
        ax.axhspan(y_edges[a], y_edges[b + 1], **style)
    rest = failed & ~whole_t[:, None] & ~whole_e[None, :]
    if rest.any():
        # the other failed cells, on blocks of at most HATCH_CELLS per axis: a block is
        # hatched when any of its cells failed; runs along elevation merge into one rectangle
        kt = max(1, int(np.ceil(train.size / HATCH_CELLS)))
        ke = max(1, int(np.ceil(elevation.size / HATCH_CELLS)))
        blocks = _block_any(rest, kt, ke)
        xb = x_edges[np.minimum(np.arange(blocks.shape[0] + 1) * kt, train.size)]
        yb = y_edges[np.minimum(np.arange(blocks.shape[1] + 1) * ke, elevation.size)]
        boxes = [Rectangle((xb[i], yb[a]), xb[i + 1] - xb[i], yb[b + 1] - yb[a])
                 for i in np.flatnonzero(blocks.any(axis=1)) for a, b in _runs(blocks[i])]
        ax.add_collection(PatchCollection(boxes, **style))
        # a failed patch too small to see hatched gets a cross as well
        width, height = x_edges[-1] - x_edges[0], y_edges[-1] - y_edges[0]
        small = [(r.get_x() + r.get_width() / 2, r.get_y() + r.get_height() / 2)
                 for r in boxes if r.get_width() < 0.012 * width
                 or r.get_height() < 0.012 * height]
        if small:
            ax.plot(*np.array(small).T, ls="none", marker="x", ms=7, mew=1.8,
                    color=FAILED_COLOUR, zorder=5)


def _blocks(array, kt, ke, fill):
    """``array`` (N, M) padded with ``fill`` and viewed as (N/kt, kt, M/ke, ke) blocks."""
    n, m = array.shape
    padded = np.full((-(-n // kt) * kt, -(-m // ke) * ke), fill, dtype=array.dtype)
    padded[:n, :m] = array
    return padded.reshape(padded.shape[0] // kt, kt, padded.shape[1] // ke, ke)


def _block_mean(values, kt, ke):
    """Mean of the finite values over blocks of kt x ke cells (NaN where none is finite)."""
    if kt == 1 and ke == 1:
        return values
    blocks = _blocks(values, kt, ke, np.nan)
    finite = np.isfinite(blocks)
    count = finite.sum(axis=(1, 3))
    total = np.where(finite, blocks, 0.0).sum(axis=(1, 3))
    return np.where(count > 0, total / np.maximum(count, 1), np.nan)


def _block_any(flags, kt, ke):
    """Whether any cell of each block of kt x ke cells is set."""
    return _blocks(flags, kt, ke, False).any(axis=(1, 3))


def _loadmap_1d(ax, train, elevation, values, ok, data, model, extremes):
    """A map with one angle on an axis: the total (and guide) load along the other axis."""
    along_train = train.size > 1 or elevation.size == 1
    x = train if along_train else elevation
    y = values[:, 0] if along_train else values[0, :]
    good = ok[:, 0] if along_train else ok[0, :]
    fixed_name, fixed = ("elevation", elevation[0]) if along_train else ("train", train[0])
    marker = "o" if x.size <= MARKER_LIMIT else None
    ax.plot(x, y, color="#21918c", lw=2, marker=marker, ms=5,
            label=f"total load at {fixed_name} {fixed:g}°")
    if (~good).any():
        bottom = np.nanmin(y) if np.isfinite(y).any() else 0.0
        ax.plot(x[~good], np.full((~good).sum(), bottom), ls="none", marker="x", ms=9,
                mew=2, color=FAILED_COLOUR, label=f"failed ({int((~good).sum())})")
        for a, b in _runs(~good):
            lo_half, hi_half = _half_steps(x)
            ax.axvspan(x[a] - lo_half[a], x[b] + hi_half[b], facecolor="none",
                       edgecolor=FAILED_COLOUR, hatch="///", lw=0)
    if x.size == 1:
        ax.set_xlim(x[0] - 1, x[0] + 1)
    switches = branch_switches(data)
    for handle in _draw_switches(ax, switches, along="train" if along_train else "elevation"):
        ax.plot([], [], color=handle.get_color(), ls=handle.get_linestyle(),
                label=handle.get_label())   # into the axes legend
    extreme = _extreme_point(extremes, "max")
    if extreme is not None:
        t, e, load = extreme
        at = t if along_train else e
        ax.plot([at], [load], marker="*", ms=17, mfc="#ff3b3b", mec="black", ls="none",
                zorder=7, label=f"maximum {load:.1f} N", clip_on=False)
        ax.margins(y=0.25)
        cliff = _beside_switch(switches, t, e)
        _annotate_point(ax, at, load, f"max {load:.1f} N\ntrain {t:g}°, elev. {e:g}°"
                        + (f"\nbeside a branch switch of the\n{cliff} guide: the load "
                           "jumps here" if cliff else ""),
                        ax.get_xlim(), ax.get_ylim())
    ax.set_xlabel(f"{'train' if along_train else 'elevation'} [deg]", fontsize=11)
    ax.set_ylabel(_model_label(model), fontsize=11)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=9, loc="best")


def plot_envelope(data: SweepData, path) -> Path:
    """``envelope.png``: the design envelope minus the lowest-branch total over the map.

    Positive where a branch the guides can reach from the assembly loads the mechanism more
    than the lowest minimum; negative where the lowest minimum is a branch they cannot reach.
    The worst envelope cell (the witness slew's target) is starred.
    """
    loadmap = data.loadmap
    if "envelope_ok" in loadmap:   # cells without a reachable branch known are blank
        loadmap = loadmap.assign(ok=loadmap["ok"].astype(bool) & loadmap["envelope_ok"])
    train, elevation, excess, _ = load_grid(loadmap, "envelope_excess_N")
    envelope = data.summary.get("envelope") or {}
    models = envelope.get("models") or {}
    headline = (data.summary.get("models") or list(models) or ["paper"])[0]
    worst = (models.get(headline) or {}).get("max")
    fig = new_figure(SIZES["loadmap"])
    ax = fig.subplots()
    finite = np.isfinite(excess)
    span = float(np.nanmax(np.abs(excess))) if finite.any() else 0.0
    span = span if span > 1e-9 else 1.0
    norm = mcolors.TwoSlopeNorm(vcenter=0.0, vmin=-span, vmax=span)
    cmap = colormap("RdBu_r").with_extremes(bad=BAD_COLOUR)
    label = f"envelope minus lowest-branch total ({headline} model) [N]"
    if train.size > 1 and elevation.size > 1:
        below_t, above_t = _half_steps(train)
        below_e, above_e = _half_steps(elevation)
        x_edges = np.concatenate([train - below_t, [train[-1] + above_t[-1]]])
        y_edges = np.concatenate([elevation - below_e, [elevation[-1] + above_e[-1]]])
        image = ax.pcolormesh(x_edges, y_edges, np.ma.masked_invalid(excess.T), cmap=cmap,
                              norm=norm, rasterized=True)
        fig.colorbar(image, ax=ax, pad=0.01, fraction=0.05).set_label(label, fontsize=11)
        if worst:
            ax.plot([worst["train_deg"]], [worst["elevation_deg"]], marker="*", ms=17,
                    mfc="#ffd700", mec="black", ls="none", zorder=7)
            _annotate_point(ax, worst["train_deg"], worst["elevation_deg"],
                            f"worst reachable {worst['load_N']:.1f} N\n"
                            f"train {worst['train_deg']:g}°, elev. {worst['elevation_deg']:g}°",
                            (x_edges[0], x_edges[-1]), (y_edges[0], y_edges[-1]))
        ax.set_xlim(x_edges[0], x_edges[-1])
        ax.set_ylim(y_edges[0], y_edges[-1])
        ax.set_xlabel("train [deg]", fontsize=11)
        ax.set_ylabel("elevation [deg]", fontsize=11)
    else:
        along_train = train.size > 1 or elevation.size == 1
        x = train if along_train else elevation
        y = excess[:, 0] if along_train else excess[0, :]
        ax.axhline(0.0, color="grey", lw=0.8)
        ax.plot(x, y, color="#b2182b", lw=2, marker="o" if x.size <= MARKER_LIMIT else None)
        ax.set_xlabel(f"{'train' if along_train else 'elevation'} [deg]", fontsize=11)
        ax.set_ylabel(label, fontsize=11)
        ax.grid(alpha=0.3)
    assembly = envelope.get("assembly") or {}
    cells = (models.get(headline) or {}).get("cells_above_lowest")
    ax.set_title("Design envelope: reachable branches from the assembly at train "
                 f"{assembly.get('train_deg', 0):g}°, elevation "
                 f"{assembly.get('elevation_deg', 0):g}°"
                 + (f"; above the lowest branch at {cells} cells" if cells is not None else ""),
                 fontsize=12)
    return _save(fig, path, run_id=data.run_id)


# ----------------------------------------------------------------------------- guides


def plot_guide(data: SweepData, name, path) -> Path:
    """``<guide>_vs_<angle>.png``: a guide's load and energy against its angle."""
    frame = data.guides[name].sort_values("angle_deg")
    axis_name = data.moves_with(name)
    angle = frame["angle_deg"].to_numpy(dtype=float)
    good = frame["ok"].to_numpy(dtype=bool)
    load = pd.to_numeric(frame["load_N"], errors="coerce").to_numpy(dtype=float, copy=True)
    energy = pd.to_numeric(frame["energy_J"], errors="coerce").to_numpy(dtype=float, copy=True)
    load[~good], energy[~good] = np.nan, np.nan
    marker = "o" if angle.size <= MARKER_LIMIT else None

    gap = (pd.to_numeric(frame["energy_gap_J"], errors="coerce").to_numpy(dtype=float)
           if "energy_gap_J" in frame else np.full(angle.size, np.nan))
    gap = np.where(good, gap, np.nan)
    with_gap = bool(np.isfinite(gap).any())
    fig = new_figure(SIZES["guide"])
    axes = fig.subplots(3 if with_gap else 2, 1, sharex=True,
                        height_ratios=(3, 3, 1.4) if with_gap else (1, 1))
    ax_load, ax_energy = axes[0], axes[1]
    branches = None
    if data.branches is not None and len(data.branches) and "guide" in data.branches:
        branches = data.branches[data.branches["guide"] == name]
        branches = branches if len(branches) else None
    # folds keep their number in summary.json's list (the report's fold table uses it too)
    # a stalled continuation is no fold: not drawn as one (the report lists it)
    folds = [(number, f) for number, f in enumerate(data.summary.get("folds") or [], start=1)
             if f.get("guide") == name and not f.get("stalled")]
    # shaded: where the guide has more minima than at its other angles (all or none: no
    # shading, it would say nothing)
    count = (pd.to_numeric(frame["n_minima"], errors="coerce").to_numpy(dtype=float)
             if "n_minima" in frame else np.zeros(angle.size))
    fewest = np.nanmin(count[good]) if good.any() else 0
    more = good & (count > fewest)
    ranges = [] if more.all() or not more.any() else _runs(more)
    for ax in axes:
        for a, b in ranges:
            lo_half, hi_half = _half_steps(angle)
            ax.axvspan(angle[a] - lo_half[a], angle[b] + hi_half[b], color="#fdd49e",
                       alpha=0.45, lw=0, zorder=0)
    reach = ((data.summary.get("envelope") or {}).get("guides") or {}).get(name)
    reachable = None if reach is None else set(reach["reachable_branches"])
    if branches is not None:
        _draw_branches(ax_load, ax_energy, branches, with_markers=marker is not None,
                       reachable=reachable)
    if "reachable_max_load_N" in frame:
        worst = pd.to_numeric(frame["reachable_max_load_N"], errors="coerce").to_numpy(
            dtype=float)
        ax_load.plot(angle, worst, color="#d62728", lw=1.6, ls=(0, (4, 2)), zorder=5,
                     label="largest reachable load (envelope)")
    elif "minima_J" in frame:
        # the other minima the sweep found (energies only: their loads are not stored)
        xs, ys = [], []
        for a, minima, fine in zip(angle, frame["minima_J"], good):
            if fine and minima is not None and len(minima) > 1:
                xs.extend([a] * (len(minima) - 1))
                ys.extend(list(minima)[1:])
        if xs:
            ax_energy.scatter(xs, ys, s=6 if angle.size > MARKER_LIMIT else 18, c="#9e9e9e",
                              lw=0, zorder=2, rasterized=True, label="other minima found")
    # the reported (lowest) minimum: a black line, or a wide band under the branches
    reported = ({"color": "black", "lw": 2, "zorder": 4} if branches is None else
                {"color": "#a0a0a0", "lw": 6, "alpha": 0.6, "zorder": 2,
                 "solid_capstyle": "butt"})
    for ax, values in ((ax_load, load), (ax_energy, energy)):
        ax.plot(angle, values, marker=marker, ms=4, label="lowest minimum (reported)",
                **reported)
    if folds:
        _draw_folds(ax_load, ax_energy, folds, branches, angle, load, energy)
    if (~good).any():
        for ax in (ax_load, ax_energy):
            for a, b in _runs(~good):
                lo_half, hi_half = _half_steps(angle)
                ax.axvspan(angle[a] - lo_half[a], angle[b] + hi_half[b], facecolor="none",
                           edgecolor=FAILED_COLOUR, hatch="///", lw=0, zorder=1)
        ax_load.plot([], [], ls="none", marker="s", mfc="none", mec=FAILED_COLOUR,
                     label=f"failed ({int((~good).sum())} angles)")
    if ranges:
        shown = "more than one minimum" if fewest <= 1 else (
            f"more than {int(fewest)} minima ({int(fewest)} elsewhere)")
        ax_load.plot([], [], ls="none", marker="s", ms=10, mfc="#fdd49e", mec="none",
                     label=shown)
    if with_gap:
        _draw_gap(axes[2], angle, gap, marker)
    model = data.model
    load_label = "load [N]" if model in ("paper", "both", "") else "load, paper model [N]"
    ax_load.set_ylabel(f"{name} guide {load_label}", fontsize=11)
    ax_energy.set_ylabel(f"{name} guide elastic energy [J]", fontsize=11)
    axes[-1].set_xlabel(f"{axis_name} [deg]", fontsize=11)
    if angle.size == 1:
        ax_energy.set_xlim(angle[0] - 1, angle[0] + 1)
    elif angle.size:
        ax_energy.set_xlim(angle[0], angle[-1])
    legend = {}
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.margins(y=0.08)
        for handle, label in zip(*ax.get_legend_handles_labels()):
            legend.setdefault(label, handle)
    if legend:
        fig.legend(legend.values(), legend.keys(), loc="outside lower center",
                   ncol=min(len(legend), 6 if len(legend) <= 12 else 4), fontsize=9,
                   frameon=False)
    fig.suptitle(f"{name.capitalize()} guide against {axis_name} "
                 f"({angle.size} angles, {int((frame['n_minima'] > 1).sum()) if 'n_minima' in frame else 0} "
                 "with more than one minimum)", fontsize=13)
    return _save(fig, path, run_id=data.run_id)


def branch_colours(count) -> list:
    """``count`` distinct RGBA colours, none grey (grey is the reported minimum's band).

    Up to 18: tab20 without its greys, the dark shades first; more: evenly spaced turbo.
    """
    tab20 = colormap("tab20").colors
    palette = [tab20[i] for i in list(range(0, 20, 2)) + list(range(1, 20, 2))
               if i not in (14, 15)]
    if count <= len(palette):
        return [mcolors.to_rgba(c) for c in palette[:count]]
    return [tuple(c) for c in colormap("turbo")(np.linspace(0.03, 0.97, count))]


def _draw_gap(ax, angle, gap, marker):
    """The energy gap from the reported minimum to the next one [J]; ties marked."""
    from feedload.mount import TIE_GAP_J
    shown = np.where(gap < TIE_GAP_J, 0.0, gap)   # round-off below 0 is a tie
    ax.plot(angle, shown, color="#555555", lw=1.3, marker=marker, ms=3,
            label="energy gap to the next minimum")
    tie = np.isfinite(gap) & (gap < TIE_GAP_J)
    if tie.any():
        ax.plot(angle[tie], np.zeros(tie.sum()), ls="none", marker="D", ms=5, mfc="#d95f02",
                mec="none", zorder=5, clip_on=False,
                label="tie: two minima of equal energy")
    ax.set_ylabel("gap to next\nminimum [J]", fontsize=10)
    ax.set_ylim(bottom=0)


def _draw_branches(ax_load, ax_energy, branches, with_markers=False, reachable=None):
    """Every branch of minima: stable parts solid, unstable parts dashed. With ``reachable``
    (branch ids reachable from the assembly), those are drawn bold and the others faint."""
    ids = sorted(branches["branch_id"].dropna().unique())
    palette = branch_colours(len(ids))
    for k, branch_id in enumerate(ids):
        rows = branches[branches["branch_id"] == branch_id].sort_values("angle_deg")
        a = rows["angle_deg"].to_numpy(dtype=float)
        stable = (rows["stable"].to_numpy(dtype=bool) if "stable" in rows
                  else np.ones(a.size, dtype=bool))
        colour = palette[k]
        label = f"branch {int(branch_id)}"
        style = {"lw": 1.3}
        if reachable is not None:
            on = int(branch_id) in reachable
            style = {"lw": 2.4, "alpha": 1.0} if on else {"lw": 0.9, "alpha": 0.45}
            label += " (reachable)" if on else " (unreachable)"
        for ax, column in ((ax_load, "load_N"), (ax_energy, "energy_J")):
            if column not in rows:
                continue
            values = pd.to_numeric(rows[column], errors="coerce").to_numpy(dtype=float)
            solid = np.where(stable, values, np.nan)
            dashed = np.where(~stable, values, np.nan)
            marker = "." if with_markers else None
            ax.plot(a, solid, color=colour, marker=marker, zorder=3, label=label, **style)
            if (~stable).any():
                ax.plot(a, dashed, color=colour, lw=1.1, ls="--", zorder=3)
    if "stable" in branches and (~branches["stable"].astype(bool)).any():
        ax_energy.plot([], [], color="grey", ls="--", label="unstable part")


def _draw_folds(ax_load, ax_energy, folds, branches, angle, load, energy):
    """Mark each fold: where its branch ends, with the energy released and the load jump."""
    def on_branch(branch_id, column, at, fallback):
        if branches is not None and column in branches:
            rows = branches[branches["branch_id"] == branch_id].sort_values("angle_deg")
            if len(rows):
                values = pd.to_numeric(rows[column], errors="coerce").to_numpy(dtype=float)
                return float(np.interp(at, rows["angle_deg"].to_numpy(dtype=float), values))
        finite = np.isfinite(fallback)
        if finite.any():
            return float(np.interp(at, angle[finite], fallback[finite]))
        return np.nan

    for k, (number, fold) in enumerate(folds):
        at = float(fold["angle_deg"])
        branch_id = fold.get("branch_id")
        for ax, column, fallback in ((ax_load, "load_N", load),
                                     (ax_energy, "energy_J", energy)):
            ax.axvline(at, color="#7b3294", lw=0.7, ls=":", alpha=0.7, zorder=2)
            y = on_branch(branch_id, column, at, fallback)
            ax.plot([at], [y], marker="X", ms=9, mfc="#7b3294", mec="white", ls="none",
                    zorder=6, label="fold (numbered as in report.html)" if k == 0 else None)
        # the fold's number beside its marker; the jump in words when there are only a few
        text = f"{number}"
        if len(folds) <= 3:
            released, jump = fold.get("energy_released_J"), fold.get("load_jump_N")
            text = f"fold {number}: {at:g}°"
            if released is not None:
                text += f"\nΔE {released:.3g} J"
            if jump is not None:
                text += f", ΔF {jump:+.3g} N"
        y = on_branch(branch_id, "energy_J", at, energy)
        finite = angle[np.isfinite(angle)]
        right = finite.size > 1 and at > finite.max() - 0.25 * np.ptp(finite)
        note = ax_energy.annotate(text, xy=(at, y), xytext=(-5 if right else 5, 7 + 11 * (k % 2)),
                                  textcoords="offset points", fontsize=8.5, color="#7b3294",
                                  fontweight="bold", va="bottom", zorder=7,
                                  ha="right" if right else "left",
                                  bbox={"boxstyle": "round,pad=0.15", "fc": "white",
                                        "ec": "none", "alpha": 0.75})
        note.set_in_layout(False)


# ----------------------------------------------------------------------------- attitude


def _rotation(axis, angle_deg):
    from feedload.geometry import axis_rotation
    return axis_rotation(axis.direction, np.radians(angle_deg))


def shapes_from_table(attitudes, config, train_deg, elevation_deg):
    """Both guides' shapes at one direction from ``attitudes.parquet``, or None per guide."""
    from feedload.mount import guide_angle
    shapes = {}
    for name in GUIDES:
        shapes[name] = None
        if attitudes is None or not len(attitudes):
            continue
        at = guide_angle(config, name, train_deg, elevation_deg)
        rows = attitudes[(attitudes["guide"] == name)
                         & np.isclose(attitudes["angle_deg"].to_numpy(dtype=float), at,
                                      atol=1e-9)]
        if len(rows):
            shapes[name] = rows.sort_values("piece").reset_index(drop=True)
    return shapes


def shapes_by_solving(config, train_deg, elevation_deg, workers=1, solved=None):
    """Both guides' shapes at one direction, solved afresh (None for a failed guide)."""
    from feedload.workflows.point import solve_direction
    from feedload.workflows.sweep import attitude_frame
    solved = solved or solve_direction(config, train_deg, elevation_deg, workers=workers)
    shapes = {}
    for name in GUIDES:
        problem, solution = solved[name]
        frame = attitude_frame(problem, [solution])
        shapes[name] = frame if len(frame) else None
    return shapes


def ship_frame_shape(config, name, shape, train_deg):
    """Centres (n, 3), directions (n, 3), normals (n, 3) of a guide in the ship frame.

    The lower guide's table is in the ship frame already; the upper guide's is in the
    turret frame, turned by train about the train axis: ship = p + R (turret - p).
    """
    centres = shape[["x_m", "y_m", "z_m"]].to_numpy(dtype=float)
    directions = shape[["direction_x", "direction_y", "direction_z"]].to_numpy(dtype=float)
    normals = shape[["normal_x", "normal_y", "normal_z"]].to_numpy(dtype=float)
    if name == "upper":
        axis = config.mount.train_axis
        rotation = _rotation(axis, train_deg)
        centres = axis.point + (centres - axis.point) @ rotation.T
        directions = directions @ rotation.T
        normals = normals @ rotation.T
    return centres, directions, normals


def piece_curvature(centres) -> np.ndarray:
    """Curvature 1/r [1/m] per piece: the circle through its neighbours; 0 at both ends."""
    from feedload.geometry import circle_curvature
    inner = circle_curvature(centres) if len(centres) >= 3 else np.zeros(0)
    return np.concatenate([[0.0], inner, [0.0]])[: len(centres)]


def plot_attitude(config, train_deg, elevation_deg, shapes, path, loads=None,
                  run_id=None, curvature_max=None) -> Path:
    """3D picture of both guides at one firing direction, in the ship frame.

    Parameters
    ----------
    config : feedload.config.Config
    train_deg, elevation_deg : float  Firing direction [deg]
    shapes : dict  guide name -> per-piece table (columns of ``attitudes.parquet``) or None
    path : output PNG
    loads : dict or None  guide name -> load [N] (and 'total'), shown in the title
    run_id : str or None  Run id of the sweep drawn from (kept in the PNG)
    curvature_max : float or None  Top of the curvature colour scale [1/m], shared by the
        pictures shown together; None: this picture's largest curvature
    """
    from mpl_toolkits.mplot3d.art3d import Line3DCollection
    fig = new_figure(SIZES["attitude"])
    grid = fig.add_gridspec(1, 2, width_ratios=(2.6, 1.0))
    ax = fig.add_subplot(grid[0, 0], projection="3d", computed_zorder=False)
    key = fig.add_subplot(grid[0, 1])
    key.set_axis_off()
    drawn = {}
    for name in GUIDES:
        if shapes.get(name) is not None and len(shapes[name]):
            drawn[name] = ship_frame_shape(config, name, shapes[name], train_deg)
    curvature = {name: piece_curvature(c) for name, (c, _, _) in drawn.items()}
    top = max([float(k.max()) for k in curvature.values() if k.size] + [1e-9]
              + ([curvature_max] if curvature_max else []))
    norm = mcolors.Normalize(0.0, top)
    cmap = colormap("plasma")
    points = [c for c, _, _ in drawn.values()]
    span_points = np.vstack(points) if points else np.zeros((1, 3))
    size = float(np.ptp(span_points, axis=0).max()) or 1.0
    triad = 0.07 * size
    # pieces are drawn as short thick bars: square markers in the legend, as on screen
    guide_style = {"lower": ("#1f77b4", "s"), "upper": ("#2ca02c", "s")}

    train_axis = config.mount.train_axis
    handles, labels = [], []
    ends = {}
    for name, (centres, directions, normals) in drawn.items():
        colour, marker = guide_style[name]
        length = config.guides[name].piece_length
        ax.plot(*centres.T, color=colour, lw=1.0, alpha=0.8, zorder=1)
        bodies = np.stack([centres - 0.42 * length * directions,
                           centres + 0.42 * length * directions], axis=1)
        ax.add_collection3d(Line3DCollection(bodies, colors=cmap(norm(curvature[name])),
                                             linewidths=6, capstyle="butt", zorder=2))
        ax.scatter(*centres.T, s=9, c="white", edgecolors=colour, linewidths=0.8,
                   marker=marker, depthshade=False, zorder=5)
        handles.append(Line2D([], [], color=colour, marker=marker, ms=9, mew=1.5, mec=colour,
                              mfc=cmap(0.45), label=f"{name} guide: {len(centres)} pieces "
                              "(fill: curvature)"))
        labels.append((centres[len(centres) // 2], f"{name} guide",
                       {"color": colour, "fontsize": 10, "fontweight": "bold"}))
        ends[name] = (centres[0], centres[-1])
        for end in (0, len(centres) - 1):
            origin = centres[end]
            z_axis = directions[end] / np.linalg.norm(directions[end])
            x_axis = normals[end] / np.linalg.norm(normals[end])
            y_axis = np.cross(z_axis, x_axis)
            for vector, c in ((x_axis, "#e41a1c"), (y_axis, "#4daf4a"), (z_axis, "#377eb8")):
                ax.quiver(*origin, *(triad * vector), color=c, lw=1.8,
                          arrow_length_ratio=0.25, zorder=6)
    fittings = []
    if "lower" in ends:
        fittings.append((ends["lower"][0], "caisson exit"))
    if "lower" in ends and "upper" in ends \
            and np.linalg.norm(ends["lower"][1] - ends["upper"][0]) < 1e-3 * size:
        fittings.append((ends["lower"][1], "transition piece"))
    else:
        fittings += [(ends[name][k], f"{name} guide {word}") for name in ends
                     for k, word in ((1, "end"), (0, "start")) if (name, k) != ("lower", 0)
                     and (name, k) != ("upper", 1)]
    if "upper" in ends:
        fittings.append((ends["upper"][1], "feed port"))
    labels += [(point, label, {"color": "#333333", "fontsize": 8.5})
               for point, label in fittings]

    # train axis (ship frame) and elevation axis (turret frame turned by train)
    # the train axis over the guides' extent along it, plus a margin
    along = (span_points - train_axis.point) @ train_axis.direction
    margin = 0.15 * size
    train_line = np.array([train_axis.point + (along.min() - margin) * train_axis.direction,
                           train_axis.point + (along.max() + margin) * train_axis.direction])
    ax.plot(*train_line.T, color="black", lw=1.4, ls="-.", zorder=0)
    elevation_axis = config.mount.elevation_axis
    rotation = _rotation(train_axis, train_deg)
    e_point = train_axis.point + rotation @ (elevation_axis.point - train_axis.point)
    e_direction = rotation @ elevation_axis.direction
    half = 0.15 * size
    elevation_line = np.array([e_point - half * e_direction, e_point + half * e_direction])
    ax.plot(*elevation_line.T, color="#d95f02", lw=1.6, ls="--", zorder=0)
    handles += [Line2D([], [], color="black", lw=1.4, ls="-.", label="train axis"),
                Line2D([], [], color="#d95f02", lw=1.6, ls="--",
                       label=f"elevation axis\n(turned by train {train_deg:g}°)"),
                Line2D([], [], color="#e41a1c", lw=2, label="fitting frame x (normal)"),
                Line2D([], [], color="#4daf4a", lw=2, label="fitting frame y"),
                Line2D([], [], color="#377eb8", lw=2, label="fitting frame z (belt travel)")]

    everything = np.vstack([span_points, train_line, elevation_line])
    _equal_axes(ax, everything)
    ax.set_xlabel("ship x [m]")
    ax.set_ylabel("ship y [m]")
    ax.set_zlabel("ship z [m]")
    ax.view_init(elev=18, azim=-58)
    for axis in (ax.xaxis, ax.yaxis):
        axis.set_major_locator(MaxNLocator(nbins=4))
    _screen_labels(ax, labels, train_axis)
    key.legend(handles=handles, loc="upper left", fontsize=9, frameon=False,
               borderaxespad=0.0)
    mappable = ScalarMappable(norm=norm, cmap=cmap)
    # the bar right beside the 3D frame, under the legend (not in a far grid cell)
    bar = key.inset_axes([0.04, 0.22, 0.06, 0.42])
    colorbar = fig.colorbar(mappable, cax=bar)
    colorbar.set_label("piece curvature 1/r [1/m]"
                       + ("\n(one scale for all pictures of this run)" if curvature_max
                          else ""), fontsize=10)
    title = f"Guide attitudes at train {train_deg:g}°, elevation {elevation_deg:g}° (ship frame)"
    if loads:
        parts = [f"{name} {loads[name]:.1f} N" for name in GUIDES
                 if loads.get(name) is not None]
        if loads.get("paper") is not None:
            parts.append(f"total {loads['paper']:.1f} N")
        if parts:
            title += "\npaper-model load: " + ", ".join(parts)
        if loads.get("capstan") is not None:
            title += f"\ncapstan load (belt tension at the automat): {loads['capstan']:.1f} N"
    reasons = (loads or {}).get("failed") or {}
    for name in GUIDES:
        if name not in drawn:
            # the reason can be long: wrapped, so that the title stays inside the picture
            title += "\n" + textwrap.fill(f"{name} guide failed, not drawn: "
                                          f"{reasons.get(name) or 'no solution at this angle'}",
                                          80)
    fig.suptitle(title, fontsize=12)
    return _save(fig, path, {CURVATURE_KEY: f"{top:.12g}"}, run_id=run_id)


def _screen_labels(ax, labels, train_axis):
    """Text beside 3D points, offset on screen to the side away from the train axis."""
    from mpl_toolkits.mplot3d import proj3d
    projection = ax.get_proj()
    for point, text, style in labels:
        x, y, _ = proj3d.proj_transform(*point, projection)
        foot = train_axis.point + np.dot(point - train_axis.point,
                                         train_axis.direction) * train_axis.direction
        x_axis, _, _ = proj3d.proj_transform(*foot, projection)
        side = 1 if x >= x_axis else -1
        ax.annotate(text, xy=(x, y), xytext=(side * 14, 0), textcoords="offset points",
                    ha="left" if side > 0 else "right", va="center", zorder=8,
                    bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none",
                          "alpha": 0.7}, **style)


def _equal_axes(ax, points):
    """Limits around ``points`` with equal scale on x, y, z (no axis thinner than 35 %)."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    spans = hi - lo
    biggest = float(spans.max()) or 1.0
    spans = np.maximum(spans, 0.35 * biggest) * 1.06
    centre = (lo + hi) / 2
    ax.set_xlim(centre[0] - spans[0] / 2, centre[0] + spans[0] / 2)
    ax.set_ylim(centre[1] - spans[1] / 2, centre[1] + spans[1] / 2)
    ax.set_zlim(centre[2] - spans[2] / 2, centre[2] + spans[2] / 2)
    ax.set_box_aspect(tuple(spans), zoom=1.0)   # > 1 cuts the box at extreme attitudes


def attitude_name(train_deg, elevation_deg) -> str:
    """File name of an attitude picture: ``attitude_T{train}_E{elev}.png``."""
    return f"attitude_T{_fmt_angle(train_deg)}_E{_fmt_angle(elevation_deg)}.png"


def direction_loads(data: SweepData, train_deg, elevation_deg) -> dict:
    """Loads [N] at one direction from the sweep's tables (None where not available)."""
    out = {}
    for name in GUIDES:
        angle = (train_deg if data.moves_with(name) == "train" else elevation_deg)
        frame = data.guides[name]
        rows = frame[np.isclose(frame["angle_deg"].to_numpy(dtype=float), angle, atol=1e-9)]
        out[name] = (float(rows["load_N"].iloc[0])
                     if len(rows) and bool(rows["ok"].iloc[0]) else None)
        if len(rows) and not bool(rows["ok"].iloc[0]):
            out.setdefault("failed", {})[name] = str(rows["message"].iloc[0])
    cell = data.loadmap[np.isclose(data.loadmap["train_deg"], train_deg, atol=1e-9)
                        & np.isclose(data.loadmap["elevation_deg"], elevation_deg, atol=1e-9)]
    if len(cell) and bool(cell["ok"].iloc[0]):
        for model in data.models:
            column = model_load_column(model)
            if column in cell:
                out[model] = float(cell[column].iloc[0])
    return out


def result_loads(result) -> dict:
    """The loads of :func:`feedload.mount.evaluate_direction`'s result for a picture: guide
    loads and totals of every model it holds, and each failed guide's reason."""
    out = {name: result[name]["load_N"] for name in GUIDES}
    out["paper"] = result.get("paper_total_load_N")
    out["capstan"] = result.get("tension_N")
    out["failed"] = {name: result[name]["message"] for name in GUIDES
                     if not result[name]["ok"]}
    return out


def plot_point(config, train_deg, elevation_deg, solved, result, path) -> Path:
    """Attitude picture of one direction solved by ``feedload point``.

    ``solved`` is :func:`feedload.mount.solve_direction`'s result and ``result``
    :func:`feedload.mount.evaluate_direction`'s.
    """
    shapes = shapes_by_solving(config, train_deg, elevation_deg, solved=solved)
    return plot_attitude(config, train_deg, elevation_deg, shapes, path,
                         loads=result_loads(result))


def attitude_of_sweep(data: SweepData, train_deg, elevation_deg, workers=1):
    """(shapes, loads) of one direction of a sweep (solved afresh if not in its tables)."""
    config = data.config
    if config is None:
        raise ValueError(f"{data.directory}: the Parquet metadata holds no readable config")
    shapes = shapes_from_table(data.attitudes, config, train_deg, elevation_deg)
    loads = direction_loads(data, train_deg, elevation_deg)
    if any(shape is None for shape in shapes.values()):
        from feedload.workflows.point import evaluate_direction, solve_direction
        solved = solve_direction(config, train_deg, elevation_deg, workers=workers)
        fresh = shapes_by_solving(config, train_deg, elevation_deg, solved=solved)
        shapes = {name: shapes[name] if shapes[name] is not None else fresh[name]
                  for name in GUIDES}
        if all(loads.get(model) is None for model in data.models):
            result = evaluate_direction(config, train_deg, elevation_deg,
                                        model=data.metadata.get("load_model"), solved=solved)
            loads = result_loads(result)
    return shapes, loads


def _note_failures(notes, train_deg, elevation_deg, shapes, loads):
    """Append (train, elevation [deg], guide, reason) to ``notes`` per guide not drawn."""
    if notes is None:
        return
    for name in GUIDES:
        if shapes.get(name) is None:
            reason = (loads.get("failed") or {}).get(name) or "no solution at this angle"
            notes.append((float(train_deg), float(elevation_deg), name, reason))


def shapes_curvature_max(config, shapes, train_deg) -> float:
    """Largest piece curvature [1/m] of both guides' shapes (0 when none is drawn)."""
    tops = [0.0]
    for name in GUIDES:
        if shapes.get(name) is not None and len(shapes[name]):
            centres, _, _ = ship_frame_shape(config, name, shapes[name], train_deg)
            tops.append(float(piece_curvature(centres).max()))
    return max(tops)


def plot_attitude_of_sweep(data: SweepData, train_deg, elevation_deg, path, workers=1,
                           curvature_max=None, notes=None) -> Path:
    """Attitude picture of one direction of a sweep (solved afresh if not in its tables).

    ``notes``: a list that receives (train, elevation [deg], guide, reason) per guide that
    failed there.
    """
    shapes, loads = attitude_of_sweep(data, train_deg, elevation_deg, workers=workers)
    _note_failures(notes, train_deg, elevation_deg, shapes, loads)
    return plot_attitude(data.config, train_deg, elevation_deg, shapes, path, loads=loads,
                         curvature_max=curvature_max, run_id=data.run_id)


# ----------------------------------------------------------------------------- all


def guide_plot_name(data: SweepData, name) -> str:
    return f"{name}_vs_{data.moves_with(name)}.png"


def make_plots(directory, at=(), workers=1, data: SweepData | None = None,
               notes=None, progress=None, limit=None) -> list[Path]:
    """Draw every picture of the sweep in ``directory`` into ``directory/plots/``.

    The attitude pictures share one curvature colour scale: the largest curvature over all
    of them.

    Parameters
    ----------
    directory : path  Written by ``feedload sweep``
    at : iterable of (train, elevation) [deg]  Extra attitude pictures
    workers : int  Threads for a direction that must be solved afresh
    notes : list or None  Receives (train, elevation [deg], guide, reason) per guide that
        failed in an attitude picture
    progress : callable(stage, done, total) or None  Called as each picture is drawn
    limit : float or None  Design limit of the total load [N], drawn on the load map

    Returns
    -------
    list of Path, the PNGs written
    """
    data = data or read_sweep(directory)
    out = Path(directory) / "plots"
    directions = []
    extreme = max_direction(data)
    if extreme is not None:
        directions.append((extreme[0], extreme[1]))
    for train_deg, elevation_deg in at:
        if (train_deg, elevation_deg) not in directions:
            directions.append((float(train_deg), float(elevation_deg)))
    if data.config is None:
        directions = []
    with_envelope = "envelope_excess_N" in data.loadmap
    total = 1 + len(GUIDES) + int(with_envelope) + 2 * len(directions)
    done = [0]

    def drew(stage):
        done[0] += 1
        if progress is not None:
            progress(stage, done[0], total)

    written = [plot_loadmap(data, out / "loadmap.png", limit=limit)]
    drew("load map")
    for name in GUIDES:
        written.append(plot_guide(data, name, out / guide_plot_name(data, name)))
        drew(f"{name} guide picture")
    if with_envelope:
        written.append(plot_envelope(data, out / "envelope.png"))
        drew("envelope")
    attitudes = []
    for train_deg, elevation_deg in directions:
        attitudes.append(attitude_of_sweep(data, train_deg, elevation_deg, workers=workers))
        drew("attitudes")
    top = max([shapes_curvature_max(data.config, shapes, t)
               for (t, _), (shapes, _) in zip(directions, attitudes)] + [0.0])
    for (train_deg, elevation_deg), (shapes, loads) in zip(directions, attitudes):
        _note_failures(notes, train_deg, elevation_deg, shapes, loads)
        written.append(plot_attitude(data.config, train_deg, elevation_deg, shapes,
                                     out / attitude_name(train_deg, elevation_deg),
                                     loads=loads, curvature_max=top, run_id=data.run_id))
        drew("attitude pictures")
    return written
