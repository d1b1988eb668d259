"""``SLEW.png``: the picture of a slew (a ``feedload path`` Parquet table): the load of each
model against time, the branch each guide is on, the two angles, and every snap marked.

It reads the table and its metadata (:func:`feedload.io.read_metadata`) and draws what is
there: nothing here solves. Without a ``time_s`` column (a slew through waypoints) the
x axis is the row number, counted from 1 as ``feedload path`` counts rows.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from feedload.viz.figure import FAILED_COLOUR, MARKER_LIMIT, SIZES, new_figure, runs, save_png

#: load columns of a path table, by model, and their curve labels
LOAD_CURVES = (("paper_total_load_N", "total load (paper model) [N]"),
               ("tension_N", "belt tension at the automat (capstan model) [N]"))
GUIDE_STYLES = {"lower": {"color": "#1f77b4", "ls": "-"},
                "upper": {"color": "#2ca02c", "ls": (0, (5, 3))}}
SNAP_COLOUR = "#d95f02"
#: snaps labelled one by one on the picture; more are marked but not labelled
SNAP_LABELS = 12


class SlewTableError(ValueError):
    """A file that is no slew table (one line naming the file)."""


def is_path_table(metadata: dict) -> bool:
    """A Parquet file's feedload metadata says it is a ``feedload path`` table."""
    return isinstance(metadata, dict) and metadata.get("table") == "path"


def slew_picture_path(table_path) -> Path:
    """Where the picture of the slew in ``table_path`` goes: beside it, as ``.png``."""
    return Path(table_path).with_suffix(".png")


def plot_slew(table_path, output=None) -> Path:
    """Draw the slew in ``table_path`` (a ``feedload path`` Parquet file) into ``output``
    (default :func:`slew_picture_path`), atomically, tagged with the path's run id.

    Raises
    ------
    SlewTableError  when the file is no path table
    """
    from feedload.io import read_metadata
    table_path = Path(table_path)
    try:
        metadata = read_metadata(table_path)
    except (OSError, KeyError, ValueError) as err:
        raise SlewTableError(f"{table_path}: not a feedload Parquet table "
                             f"({type(err).__name__}: {err})") from None
    if not is_path_table(metadata):
        kind = metadata.get("table") if isinstance(metadata, dict) else None
        raise SlewTableError(f"{table_path}: not a slew table (its metadata names "
                             + (f"the table {kind!r}" if kind else "no table kind")
                             + "); `plot` draws a sweep directory, a study directory or a "
                             "`feedload path` Parquet file")
    table = pd.read_parquet(table_path)
    figure = slew_figure(table, title=str(table_path))
    return save_png(figure, output or slew_picture_path(table_path),
                    run_id=metadata.get("run_id"))


def slew_figure(table: pd.DataFrame, title="") -> Figure:
    """The figure of a path table: loads, branches and angles against time (or row), the
    snaps as vertical lines, the failed rows shaded."""
    timed = "time_s" in table
    x = (table["time_s"].to_numpy(dtype=float) if timed
         else np.arange(1, len(table) + 1, dtype=float))
    x_label = "time [s]" if timed else "row of the path (no time_s given)"
    ok = table["ok"].to_numpy(dtype=bool)
    marker = "o" if len(table) <= MARKER_LIMIT else None
    fig = new_figure(SIZES["slew"])
    ax_load, ax_branch, ax_angle = fig.subplots(3, 1, sharex=True, height_ratios=(3, 2, 2))

    for column, label in LOAD_CURVES:
        if column in table:
            values = np.where(ok, table[column].to_numpy(dtype=float), np.nan)
            ax_load.plot(x, values, marker=marker, ms=3, lw=1.5, label=label)
    ax_load.set_ylabel("load [N]")

    for name, style in GUIDE_STYLES.items():
        branch = pd.to_numeric(table[f"{name}_branch"], errors="coerce").to_numpy(dtype=float)
        ax_branch.step(x, branch, where="post", lw=1.6, label=f"{name} guide", **style)
    ax_branch.set_ylabel("branch id")
    ax_branch.yaxis.get_major_locator().set_params(integer=True)

    ax_angle.plot(x, table["train_deg"].to_numpy(dtype=float), lw=1.4, color="#7570b3",
                  label="train")
    ax_angle.plot(x, table["elevation_deg"].to_numpy(dtype=float), lw=1.4, color="#e7298a",
                  ls=(0, (5, 3)), label="elevation")
    ax_angle.set_ylabel("angle [deg]")
    ax_angle.set_xlabel(x_label)

    axes = (ax_load, ax_branch, ax_angle)
    half = np.diff(x).min() / 2 if x.size > 1 else 0.5
    for first, last in runs(~ok):
        for ax in axes:
            ax.axvspan(x[first] - half, x[last] + half, color=FAILED_COLOUR, alpha=0.15, lw=0,
                       label="failed rows" if ax is ax_load and first == runs(~ok)[0][0]
                       else None)
    _mark_snaps(table, x, timed, axes)
    for ax in axes:
        ax.grid(True, alpha=0.3)
        if ax.get_legend_handles_labels()[1]:
            ax.legend(fontsize=8, loc="best")
    snaps = int(table["snap"].sum())
    fig.suptitle(f"slew {title}: {len(table)} points, "
                 + (f"{snaps} snap{'s' * (snaps != 1)} (vertical lines)" if snaps
                    else "no snaps"), fontsize=10)
    return fig


def _mark_snaps(table, x, timed, axes):
    """A vertical line at each row where a guide snapped, labelled on the load axes with
    the guides and the row's angles."""
    rows = np.flatnonzero(table["snap"].to_numpy(dtype=bool))
    ax_load = axes[0]
    for count, i in enumerate(rows):
        for ax in axes:
            ax.axvline(x[i], color=SNAP_COLOUR, lw=1.6, ls=(0, (4, 2)),
                       label="snap" if ax is ax_load and count == 0 else None)
        if count >= SNAP_LABELS:
            continue
        guides = [g for g in GUIDE_STYLES if bool(table[f"{g}_snap"].iloc[i])]
        where = (f"t={x[i]:g} s" if timed else f"row {i + 1}")
        text = (f"{'+'.join(guides)} snaps, {where}\ntrain {table['train_deg'].iloc[i]:g}, "
                f"elev {table['elevation_deg'].iloc[i]:g} deg")
        # on the side of the line with more room, so the label stays inside the axes
        right = x[-1] == x[0] or (x[i] - x[0]) / (x[-1] - x[0]) < 0.6
        ax_load.annotate(text, xy=(x[i], 1.0), xycoords=("data", "axes fraction"),
                         xytext=(3 if right else -3, -4 - 22 * (count % 3)),
                         textcoords="offset points", ha="left" if right else "right",
                         va="top", fontsize=7, color=SNAP_COLOUR,
                         bbox={"boxstyle": "round,pad=0.2", "fc": "white", "ec": SNAP_COLOUR,
                               "alpha": 0.85})
