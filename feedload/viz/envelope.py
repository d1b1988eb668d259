"""``envelope.png`` (when the sweep has the design envelope): on top the design value
itself over the map (the worst load over the branches the guides can reach), below it the
envelope minus the lowest-branch total; the design value's cell starred in both."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib import colors as mcolors
from matplotlib.figure import Figure

from feedload.io.sweepdir import SweepData
from feedload.loadmap import cells_above, envelope_load_column
from feedload.reading import sweep_design
from feedload.viz.figure import (
    BAD_COLOUR,
    LIMIT_COLOUR,
    MARKER_LIMIT,
    SIZES,
    annotate_point,
    colormap,
    half_steps,
    new_figure,
    save_png,
)
from feedload.viz.loadmap import SLACK_COLOUR, load_grid, mark_cells, slack_grid


def plot_envelope(data: SweepData, path, limit=None) -> Path:
    """``envelope.png``: :func:`envelope_figure` saved to ``path``."""
    return save_png(envelope_figure(data, limit=limit), path, run_id=data.run_id)


def envelope_figure(data: SweepData, limit=None) -> Figure:
    """The figure of the design value over the map, and its excess over the
    lowest-branch total (headline model).

    The top panel is the design value at each cell: the worst load over the branches the
    guides can reach from the assembly. The bottom panel is that minus the lowest-branch
    total: positive where a reachable branch loads the mechanism more than the lowest
    minimum, negative where the lowest minimum is a branch they cannot reach. The design
    value's cell (the witness slew's target) is starred. ``limit``: a design limit [N],
    drawn on the top panel with the count of cells above it (those of ``report --limit``).
    """
    loadmap = data.loadmap
    if "envelope_ok" in loadmap:   # cells without a reachable branch known are blank
        loadmap = loadmap.assign(ok=loadmap["ok"].astype(bool) & loadmap["envelope_ok"])
    models = data.models
    headline = models[0]
    train, elevation, design, _ = load_grid(loadmap, envelope_load_column(headline, models))
    _, _, excess, _ = load_grid(loadmap, "envelope_excess_N")
    envelope = data.summary.get("envelope") or {}
    figures = (envelope.get("models") or {}).get(headline) or {}
    worst = sweep_design(data)
    worst = worst if worst.get("load_N") is not None else None
    width, height = SIZES["loadmap"]
    fig = new_figure((width, 2 * height))
    top_ax, bottom_ax = fig.subplots(2, 1)

    top = np.isfinite(design)
    lo, hi = (float(np.nanmin(design)), float(np.nanmax(design))) if top.any() else (0.0, 1.0)
    if hi <= lo:
        lo, hi = lo - 0.5, hi + 0.5
    label = f"design value ({headline} model) [N]"
    _panel(fig, top_ax, train, elevation, design, colormap("viridis"),
           mcolors.Normalize(lo, hi), label, worst, limit=limit)
    if headline == "capstan":
        _mark_slack(top_ax, loadmap, train, elevation)
    complete = envelope.get("complete", True)
    title = ("Design value: the worst load over the branches the guides can reach"
             + ("" if complete else " (INCOMPLETE: a fold's landing was assumed)"))
    if limit is not None:
        found = cells_above(data.loadmap, limit, headline, models)
        count = 0 if found is None else len(found[0])
        top_ax.plot([], [], color=LIMIT_COLOUR, lw=2, ls="--",
                    label=f"design limit {limit:g} N ({count} cells above)")
        title += f"; {count} cells above the limit {limit:g} N"
    if top_ax.get_legend_handles_labels()[1]:
        top_ax.legend(fontsize=9, loc="best")
    top_ax.set_title(title, fontsize=12)

    finite = np.isfinite(excess)
    span = float(np.nanmax(np.abs(excess))) if finite.any() else 0.0
    span = span if span > 1e-9 else 1.0
    _panel(fig, bottom_ax, train, elevation, excess, colormap("RdBu_r"),
           mcolors.TwoSlopeNorm(vcenter=0.0, vmin=-span, vmax=span),
           f"envelope minus lowest-branch total ({headline} model) [N]", worst, excess=True)
    assembly = envelope.get("assembly") or {}
    cells = figures.get("cells_above_lowest")
    bottom_ax.set_title("Design value minus the lowest-branch map (assembly at train "
                        f"{assembly.get('train_deg', 0):g}°, elevation "
                        f"{assembly.get('elevation_deg', 0):g}°)"
                        + (f"; above it at {cells} cells" if cells is not None else ""),
                        fontsize=12)
    return fig


def _mark_slack(ax, loadmap, train, elevation) -> None:
    """Hatch the cells where the belt goes slack on some pair of reachable branches (their
    design value is over the taut pairs only, or none: a slack belt's tension is not a
    load), with a legend entry."""
    flags = slack_grid(loadmap, train, elevation, "envelope_slack")
    if flags is None or not flags.any() or train.size < 2 or elevation.size < 2:
        return
    below_t, above_t = half_steps(train)
    below_e, above_e = half_steps(elevation)
    x_edges = np.concatenate([train - below_t, [train[-1] + above_t[-1]]])
    y_edges = np.concatenate([elevation - below_e, [elevation[-1] + above_e[-1]]])
    count = int(flags.sum())
    mark_cells(ax, flags, x_edges, y_edges, SLACK_COLOUR, "\\\\", "")
    # an empty area carries the legend entry (the axes legend lists labelled artists)
    ax.fill_between([], [], [], facecolor="none", edgecolor=SLACK_COLOUR, hatch="\\\\",
                    label=f"slack belt on a reachable pair: only taut pairs counted "
                          f"({count} cell{'s' * (count != 1)})")


def _panel(fig, ax, train, elevation, values, cmap, norm, label, worst, limit=None,
           excess=False):
    """One map (a curve when an axis has one angle), the design value's cell starred."""
    cmap = cmap.with_extremes(bad=BAD_COLOUR)
    if train.size > 1 and elevation.size > 1:
        below_t, above_t = half_steps(train)
        below_e, above_e = half_steps(elevation)
        x_edges = np.concatenate([train - below_t, [train[-1] + above_t[-1]]])
        y_edges = np.concatenate([elevation - below_e, [elevation[-1] + above_e[-1]]])
        image = ax.pcolormesh(x_edges, y_edges, np.ma.masked_invalid(values.T), cmap=cmap,
                              norm=norm, rasterized=True)
        fig.colorbar(image, ax=ax, pad=0.01, fraction=0.05).set_label(label, fontsize=10)
        finite = np.isfinite(values)
        if limit is not None and finite.any() and np.nanmin(values) < limit < np.nanmax(values):
            ax.contour(train, elevation, np.ma.masked_invalid(values.T), levels=[limit],
                       colors=LIMIT_COLOUR, linewidths=2.0, linestyles="--", zorder=6)
        if worst:
            ax.plot([worst["train_deg"]], [worst["elevation_deg"]], marker="*", ms=17,
                    mfc="#ffd700", mec="black", ls="none", zorder=7)
            annotate_point(ax, worst["train_deg"], worst["elevation_deg"],
                           f"design value {worst['load_N']:.1f} N\n"
                           f"train {worst['train_deg']:g}°, elev. {worst['elevation_deg']:g}°",
                           (x_edges[0], x_edges[-1]), (y_edges[0], y_edges[-1]))
        ax.set_xlim(x_edges[0], x_edges[-1])
        ax.set_ylim(y_edges[0], y_edges[-1])
        ax.set_xlabel("train [deg]", fontsize=11)
        ax.set_ylabel("elevation [deg]", fontsize=11)
        return
    along_train = train.size > 1 or elevation.size == 1
    x = train if along_train else elevation
    y = values[:, 0] if along_train else values[0, :]
    if excess:
        ax.axhline(0.0, color="grey", lw=0.8)
    ax.plot(x, y, color="#b2182b" if excess else "#21918c", lw=2,
            marker="o" if x.size <= MARKER_LIMIT else None)
    if limit is not None:
        ax.axhline(limit, color=LIMIT_COLOUR, lw=2, ls="--")
    if worst and not excess:
        at = worst["train_deg"] if along_train else worst["elevation_deg"]
        ax.plot([at], [worst["load_N"]], marker="*", ms=17, mfc="#ffd700", mec="black",
                ls="none", zorder=7, label=f"design value {worst['load_N']:.1f} N")
    ax.set_xlabel(f"{'train' if along_train else 'elevation'} [deg]", fontsize=11)
    ax.set_ylabel(label, fontsize=10)
    ax.grid(alpha=0.3)
