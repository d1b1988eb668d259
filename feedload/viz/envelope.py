"""``envelope.png`` (when the sweep has the design envelope): the envelope minus the
lowest-branch total over the map, the worst reachable cell starred."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib import colors as mcolors

from feedload.io.sweepdir import SweepData
from feedload.viz.figure import (
    BAD_COLOUR,
    MARKER_LIMIT,
    SIZES,
    annotate_point,
    colormap,
    half_steps,
    new_figure,
    save_png,
)
from feedload.viz.loadmap import load_grid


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
        below_t, above_t = half_steps(train)
        below_e, above_e = half_steps(elevation)
        x_edges = np.concatenate([train - below_t, [train[-1] + above_t[-1]]])
        y_edges = np.concatenate([elevation - below_e, [elevation[-1] + above_e[-1]]])
        image = ax.pcolormesh(x_edges, y_edges, np.ma.masked_invalid(excess.T), cmap=cmap,
                              norm=norm, rasterized=True)
        fig.colorbar(image, ax=ax, pad=0.01, fraction=0.05).set_label(label, fontsize=11)
        if worst:
            ax.plot([worst["train_deg"]], [worst["elevation_deg"]], marker="*", ms=17,
                    mfc="#ffd700", mec="black", ls="none", zorder=7)
            annotate_point(ax, worst["train_deg"], worst["elevation_deg"],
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
    return save_png(fig, path, run_id=data.run_id)
