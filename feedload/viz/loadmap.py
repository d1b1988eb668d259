"""``loadmap.png``: the lowest-branch total load over train (x) and elevation (y), a panel
per load model. It is each guide on its lowest minimum, not the design value (the worst
load over the branches the guides can reach, ``envelope.png``).

Heatmap, labelled contour lines, colour bar [N], the maximum marked and annotated, failed
cells hatched, cells where a guide can bend tighter than its ``min_bend_radius`` cross-hatched
(``bend_too_tight``), and a line where a guide's reported branch switches (each guide in its
own colour and line style). A grid with a single angle on one axis is drawn as a curve over
the other axis.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib import colors as mcolors
from matplotlib.collections import PatchCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch, Rectangle
from matplotlib.ticker import MaxNLocator

from feedload.io.sweepdir import GUIDES, SweepData
from feedload.loadmap import cells_above, model_load_column, slack_mask
from feedload.reading import branch_switches, model_extremes
from feedload.viz.figure import (
    BAD_COLOUR,
    FAILED_COLOUR,
    LIMIT_COLOUR,
    MARKER_LIMIT,
    SIZES,
    SWITCH_STYLES,
    annotate_point,
    colormap,
    fitted_legend,
    half_steps,
    model_label,
    new_figure,
    runs,
    save_png,
)

#: most points per axis that contour lines are traced on (the heatmap keeps every cell)
CONTOUR_POINTS = 400
#: most image cells per axis (train, elevation); bigger grids are averaged over blocks
IMAGE_CELLS = (1000, 600)
#: maps of at most this many cells get each cell's value written instead of contour lines
CELL_LABELS = 120
#: most blocks per axis on which scattered failed cells are hatched
HATCH_CELLS = 300
#: the cells where a guide bends tighter than its min_bend_radius
TIGHT_COLOUR = "#6a3d9a"
#: the cells where the belt goes slack (capstan model): no load, so no colour of the scale
SLACK_COLOUR = "#8c510a"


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


def plot_loadmap(data: SweepData, path, limit=None) -> Path:
    """``loadmap.png``: :func:`loadmap_figure` saved to ``path``."""
    return save_png(loadmap_figure(data, limit=limit), path, run_id=data.run_id)


def loadmap_figure(data: SweepData, limit=None) -> Figure:
    """The load map's figure: total load over train (x) and elevation (y), a panel per
    model.

    ``limit``: a design limit of the total load [N], drawn as a contour line (a level line
    on a map drawn as a curve).
    """
    models = [m for m in data.models if model_load_column(m) in data.loadmap] or ["paper"]
    width, height = SIZES["loadmap"]
    fig = new_figure((width, height * len(models)))
    axes = fig.subplots(len(models), 1, squeeze=False)
    for ax, model in zip(axes[:, 0], models):
        train, elevation, values, ok = load_grid(data.loadmap, model_load_column(model))
        slack = slack_grid(data.loadmap, train, elevation) if model == "capstan" else None
        if slack is not None:
            # a slack belt's tension is not a load: off the colour scale, marked instead
            slack &= ok
            values = np.where(slack, np.nan, values)
        extremes = model_extremes(data, model)
        if train.size > 1 and elevation.size > 1:
            _loadmap_2d(fig, ax, train, elevation, values, ok, data, model, extremes,
                        limit=limit, slack=slack)
        else:
            _loadmap_1d(ax, train, elevation, values, ok, data, model, extremes, slack=slack)
            if limit is not None:
                ax.axhline(limit, color=LIMIT_COLOUR, lw=2, ls="--",
                           label=limit_label(data, model, limit))
                ax.legend(fontsize=9, loc="best")
        failed = int((~ok).sum())
        slack_count = 0 if slack is None else int(slack.sum())
        title = (f"Lowest-branch load map ({model} model; not the design value): "
                 f"{train.size} train x {elevation.size} elevation angles"
                 + (f", {failed} failed cells" if failed else "")
                 + (f", {slack_count} slack cells" if slack_count else ""))
        ax.set_title(title, fontsize=13)
    return fig


def limit_label(data: SweepData, model, limit) -> str:
    """The legend of a design limit [N]: the cells whose design value is above it (the
    cells of ``report --limit``); without an envelope, the lowest-branch cells, so named."""
    found = cells_above(data.loadmap, limit, model, data.models)
    if found is not None:
        return f"design limit {limit:g} N ({len(found[0])} cells of the design value above)"
    values = data.loadmap[model_load_column(model)].where(data.loadmap["ok"].astype(bool))
    return (f"design limit {limit:g} N ({int((values > limit).sum())} lowest-branch cells "
            "above; no design value)")


def _extreme_point(extremes, key):
    """(train, elevation, load) [deg, deg, N] of an extreme, or None."""
    extreme = extremes.get(key)
    if not extreme:
        return None
    return extreme["train_deg"], extreme["elevation_deg"], extreme["load_N"]


def _loadmap_2d(fig, ax, train, elevation, values, ok, data, model, extremes, limit=None,
                slack=None):
    below_t, above_t = half_steps(train)
    below_e, above_e = half_steps(elevation)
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
        shown = block_mean(values, kt, ke)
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
    colorbar.set_label(model_label(model), fontsize=11)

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
    tight = tight_grid(data.loadmap, train, elevation)
    # a failed cell is hatched as failed already
    handles += _mark_tight_2d(ax, None if tight is None else tight & ok, x_edges, y_edges)
    handles += mark_cells(ax, slack, x_edges, y_edges, SLACK_COLOUR, "\\\\",
                              slack_label(0 if slack is None else int(slack.sum())))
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
        annotate_point(ax, t, e, f"lowest-branch max {load:.1f} N\ntrain {t:g}°, elev. {e:g}°"
                        + (f"\nbeside a branch switch of the\n{cliff} guide: the load "
                           "jumps here" if cliff else ""),
                        ax.get_xlim(), ax.get_ylim())
        handles.append(Line2D([], [], marker="*", ms=13, mfc="#ff3b3b", mec="white", ls="none",
                              label=f"lowest-branch maximum {load:.1f} N"))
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
                              label=limit_label(data, model, limit)))
    labels = [h.get_label() for h in handles]
    if handles and len(data.models) > 1:
        fitted_legend(ax, handles, labels, 2, loc="upper center", bbox_to_anchor=(0.5, -0.1),
                      fontsize=9, frameon=False)
    elif handles:
        fitted_legend(fig, handles, labels, 3, loc="outside lower center", fontsize=9,
                      frameon=False)
    ax.set_xlabel("train [deg]", fontsize=11)
    ax.set_ylabel("elevation [deg]", fontsize=11)
    ax.xaxis.set_major_locator(MaxNLocator(nbins=12, steps=[1, 2, 2.5, 3, 5, 10]))
    ax.yaxis.set_major_locator(MaxNLocator(nbins=10, steps=[1, 2, 2.5, 5, 10]))



def _label_format(levels) -> str:
    """printf format for contour labels: as many decimals as the level spacing needs."""
    if len(levels) < 2:
        return "%.1f"
    step = float(np.min(np.diff(levels)))
    decimals = int(max(0, min(4, -np.floor(np.log10(step)) if step > 0 else 1)))
    return f"%.{decimals}f"


def _draw_switches(ax, switches, along=None) -> list:
    """Lines on the load map where a guide's reported branch switches (a jump), one
    labelled collection per guide in that guide's style (:data:`SWITCH_STYLES`): across
    the map at a train angle (vertical) or an elevation (horizontal).

    ``along``: the x axis's angle name of a map drawn as a curve (None: a 2D map).
    Returns the collections drawn, for the legend.
    """
    if along is not None:
        switches = [replace(w, axis="train") for w in switches if w.axis == along]
    drawn = []
    for guide in GUIDES:
        mine = [w for w in switches if w.guide == guide]
        if not mine:
            continue
        style = SWITCH_STYLES[guide]
        label = f"{guide} guide's reported branch switches ({len(mine)}; load jump there)"
        for axis in ("train", "elevation"):
            at = [w.at_deg for w in mine if w.axis == axis]
            if not at:
                continue
            # across the whole frame: axes fraction 0..1 on the other axis
            if axis == "train":
                lines = ax.vlines(at, 0, 1, transform=ax.get_xaxis_transform(),
                                  colors=style["color"], linestyles=style["ls"], lw=1.4,
                                  zorder=5, label=label)
            else:
                lines = ax.hlines(at, 0, 1, transform=ax.get_yaxis_transform(),
                                  colors=style["color"], linestyles=style["ls"], lw=1.4,
                                  zorder=5, label=label)
            drawn.append(lines)
            label = None    # one legend entry per guide
        _label_switches(ax, mine, style["color"])
    return drawn


def _label_switches(ax, mine, colour):
    """The branches and the load jump beside one guide's switches, one label per group of
    switches closer than 4 % of the axis (they would overlap); none beyond 12 groups."""
    groups = []
    for w in sorted(mine, key=lambda w: (w.axis, w.at_deg)):
        low, high = ax.get_xlim() if w.axis == "train" else ax.get_ylim()
        if groups and groups[-1][-1].axis == w.axis \
                and w.at_deg - groups[-1][-1].at_deg < 0.04 * abs(high - low):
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
                    bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": colour,
                          "alpha": 0.85})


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
    for a, b in runs(whole_t):
        ax.axvspan(x_edges[a], x_edges[b + 1], **style)
    for a, b in runs(whole_e):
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
                 for i in np.flatnonzero(blocks.any(axis=1)) for a, b in runs(blocks[i])]
        ax.add_collection(PatchCollection(boxes, **style))
        # a failed patch too small to see hatched gets a cross as well
        width, height = x_edges[-1] - x_edges[0], y_edges[-1] - y_edges[0]
        small = [(r.get_x() + r.get_width() / 2, r.get_y() + r.get_height() / 2)
                 for r in boxes if r.get_width() < 0.012 * width
                 or r.get_height() < 0.012 * height]
        if small:
            ax.plot(*np.array(small).T, ls="none", marker="x", ms=7, mew=1.8,
                    color=FAILED_COLOUR, zorder=5)


def tight_grid(loadmap, train, elevation):
    """``bend_too_tight`` of the map as (N, M) flags on the grid ``train``, ``elevation``
    [deg], or None when the map has no bend check (no ``min_bend_radius`` given)."""
    if "bend_too_tight" not in loadmap or loadmap["bend_too_tight"].isna().all():
        return None
    i = np.searchsorted(train, loadmap["train_deg"].to_numpy(dtype=float))
    j = np.searchsorted(elevation, loadmap["elevation_deg"].to_numpy(dtype=float))
    flags = np.zeros((train.size, elevation.size), dtype=bool)
    flags[i, j] = loadmap["bend_too_tight"].fillna(False).to_numpy(dtype=bool)
    return flags


def tight_label(count) -> str:
    """The legend of the cells where a guide bends too tight."""
    return f"bends tighter than min_bend_radius ({count} cell{'s' * (count != 1)})"


def slack_grid(loadmap, train, elevation, column="slack"):
    """``column`` (``slack``, ``envelope_slack``) of the map as (N, M) flags on the grid
    ``train``, ``elevation`` [deg] (False where null), or None when the map has no such
    column (the paper model)."""
    if column not in loadmap:
        return None
    i = np.searchsorted(train, loadmap["train_deg"].to_numpy(dtype=float))
    j = np.searchsorted(elevation, loadmap["elevation_deg"].to_numpy(dtype=float))
    flags = np.zeros((train.size, elevation.size), dtype=bool)
    flags[i, j] = slack_mask(loadmap, column).to_numpy(dtype=bool)
    return flags


def slack_label(count) -> str:
    """The legend of the cells where the belt goes slack."""
    return f"slack belt: tension is not a load ({count} cell{'s' * (count != 1)})"


def _mark_tight_2d(ax, tight, x_edges, y_edges) -> list:
    """Cross-hatch the cells where a guide bends too tight; its legend handle."""
    return mark_cells(ax, tight, x_edges, y_edges, TIGHT_COLOUR, "x",
                          tight_label(0 if tight is None else int(tight.sum())))


def mark_cells(ax, flags, x_edges, y_edges, colour, hatch, label) -> list:
    """Hatch the flagged cells (on blocks of at most HATCH_CELLS per axis, a block marked
    when any of its cells is); their legend handle."""
    if flags is None or not flags.any():
        return []
    kt = max(1, int(np.ceil(flags.shape[0] / HATCH_CELLS)))
    ke = max(1, int(np.ceil(flags.shape[1] / HATCH_CELLS)))
    blocks = _block_any(flags, kt, ke)
    xb = x_edges[np.minimum(np.arange(blocks.shape[0] + 1) * kt, flags.shape[0])]
    yb = y_edges[np.minimum(np.arange(blocks.shape[1] + 1) * ke, flags.shape[1])]
    boxes = [Rectangle((xb[i], yb[a]), xb[i + 1] - xb[i], yb[b + 1] - yb[a])
             for i in np.flatnonzero(blocks.any(axis=1)) for a, b in runs(blocks[i])]
    ax.add_collection(PatchCollection(boxes, facecolor="none", edgecolor=colour,
                                      hatch=hatch, linewidth=0.8, zorder=4))
    return [Patch(facecolor="none", edgecolor=colour, hatch=hatch, label=label)]


def _blocks(array, kt, ke, fill):
    """``array`` (N, M) padded with ``fill`` and viewed as (N/kt, kt, M/ke, ke) blocks."""
    n, m = array.shape
    padded = np.full((-(-n // kt) * kt, -(-m // ke) * ke), fill, dtype=array.dtype)
    padded[:n, :m] = array
    return padded.reshape(padded.shape[0] // kt, kt, padded.shape[1] // ke, ke)


def block_mean(values, kt, ke):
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


def _loadmap_1d(ax, train, elevation, values, ok, data, model, extremes, slack=None):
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
        for a, b in runs(~good):
            lo_half, hi_half = half_steps(x)
            ax.axvspan(x[a] - lo_half[a], x[b] + hi_half[b], facecolor="none",
                       edgecolor=FAILED_COLOUR, hatch="///", lw=0)
    if slack is not None and slack.any():
        flags = slack[:, 0] if along_train else slack[0, :]
        bottom = np.nanmin(y) if np.isfinite(y).any() else 0.0
        ax.plot(x[flags], np.full(flags.sum(), bottom), ls="none", marker="o", ms=9,
                mfc="none", mec=SLACK_COLOUR, mew=2, label=slack_label(int(flags.sum())))
        for a, b in runs(flags):
            lo_half, hi_half = half_steps(x)
            ax.axvspan(x[a] - lo_half[a], x[b] + hi_half[b], facecolor="none",
                       edgecolor=SLACK_COLOUR, hatch="\\\\", lw=0)
    tight = tight_grid(data.loadmap, train, elevation)
    if tight is not None and (tight & ok).any():
        flags = (tight & ok)[:, 0] if along_train else (tight & ok)[0, :]
        ax.plot(x[flags], y[flags], ls="none", marker="X", ms=10, mfc="none",
                mec=TIGHT_COLOUR, mew=1.8, zorder=6, label=tight_label(int(flags.sum())))
    if x.size == 1:
        ax.set_xlim(x[0] - 1, x[0] + 1)
    switches = branch_switches(data)
    # labelled: the axes legend below shows them
    _draw_switches(ax, switches, along="train" if along_train else "elevation")
    extreme = _extreme_point(extremes, "max")
    if extreme is not None:
        t, e, load = extreme
        at = t if along_train else e
        ax.plot([at], [load], marker="*", ms=17, mfc="#ff3b3b", mec="black", ls="none",
                zorder=7, label=f"lowest-branch maximum {load:.1f} N", clip_on=False)
        ax.margins(y=0.25)
        cliff = _beside_switch(switches, t, e)
        annotate_point(ax, at, load, f"lowest-branch max {load:.1f} N\ntrain {t:g}°, elev. {e:g}°"
                        + (f"\nbeside a branch switch of the\n{cliff} guide: the load "
                           "jumps here" if cliff else ""),
                        ax.get_xlim(), ax.get_ylim())
    ax.set_xlabel(f"{'train' if along_train else 'elevation'} [deg]", fontsize=11)
    ax.set_ylabel(model_label(model), fontsize=11)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=9, loc="best")
