"""``<guide>_vs_<angle>.png`` (``lower_vs_train.png``, ``upper_vs_elevation.png``): each
guide's load and elastic energy against its angle: the lowest minimum, the other minima
found, every branch and fold when ``branches.parquet`` / ``summary.json`` hold them, and
the energy gap to the next minimum."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib import colors as mcolors
from matplotlib.figure import Figure

from feedload.io.sweepdir import SweepData
from feedload.reading import TIE_GAP_J
from feedload.viz.figure import (
    FAILED_COLOUR,
    MARKER_LIMIT,
    SIZES,
    colormap,
    fitted_legend,
    half_steps,
    new_figure,
    runs,
    save_png,
)


def guide_plot_name(data: SweepData, name) -> str:
    """File name of a guide's picture: ``<guide>_vs_<angle>.png``."""
    return f"{name}_vs_{data.moves_with(name)}.png"


def plot_guide(data: SweepData, name, path) -> Path:
    """``<guide>_vs_<angle>.png``: :func:`guide_figure` saved to ``path``."""
    return save_png(guide_figure(data, name), path, run_id=data.run_id)


def guide_figure(data: SweepData, name) -> Figure:
    """The figure of a guide's load and energy against its angle."""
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
             if f.get("guide") == name and not f.get("stalled") and not f.get("reach_edge")]
    # shaded: where the guide has more minima than at its other angles (all or none: no
    # shading, it would say nothing)
    count = (pd.to_numeric(frame["n_minima"], errors="coerce").to_numpy(dtype=float)
             if "n_minima" in frame else np.zeros(angle.size))
    fewest = np.nanmin(count[good]) if good.any() else 0
    more = good & (count > fewest)
    ranges = [] if more.all() or not more.any() else runs(more)
    for ax in axes:
        for a, b in ranges:
            lo_half, hi_half = half_steps(angle)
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
            for a, b in runs(~good):
                lo_half, hi_half = half_steps(angle)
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
        fitted_legend(fig, legend.values(), legend.keys(), 6 if len(legend) <= 12 else 4,
                      loc="outside lower center", fontsize=9, frameon=False)
    fig.suptitle(f"{name.capitalize()} guide against {axis_name} "
                 f"({angle.size} angles, {int((frame['n_minima'] > 1).sum()) if 'n_minima' in frame else 0} "
                 "with more than one minimum)", fontsize=13)
    return fig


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
