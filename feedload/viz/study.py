"""The picture of a study: a metric of study.parquet against each varied field."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from feedload.errors import StudyError
from feedload.io import atomic_path
from feedload.io.sweepdir import read_table, table_metadata
from feedload.viz.figure import new_figure

#: axis names with units of the study columns and of the fields most often varied
AXIS_NAMES = {
    "design_load_N": "design value: worst load over the reachable branches [N]",
    "paper_design_load_N": "design value, paper model [N]",
    "capstan_design_load_N": "design value, capstan model [N]",
    "max_total_load_N": "largest lowest-branch total load [N]", "min_total_load_N": "smallest total load [N]",
    "paper_max_total_load_N": "largest lowest-branch total load, paper model [N]",
    "capstan_max_total_load_N": "largest lowest-branch belt tension, capstan model [N]",
    "chain.speed": "chain speed v [m/s]", "chain.linear_density": "chain density rho [kg/m]",
    "chain.friction": "friction coefficient f [-]",
    "chain.fixed_guide_force": "fixed guide force F_f [N]",
    "max_joint_deg": "largest joint angle [deg]",
}
#: units of the last word of a dotted config field, for the fields not in AXIS_NAMES
FIELD_UNITS = {"pieces": "-", "piece_length": "m", "bend_x": "N m/rad", "bend_y": "N m/rad",
               "twist": "N m/rad", "axial": "N/m", "start": "deg", "stop": "deg",
               "step": "deg"}


def axis_name(column: str) -> str:
    """A study column or varied field as an axis label with its unit."""
    if column in AXIS_NAMES:
        return AXIS_NAMES[column]
    unit = FIELD_UNITS.get(column.rsplit(".", 1)[-1])
    return f"{column} [{unit}]" if unit else column


def plot_study(directory, metric="design_load_N", output=None, limit=None) -> list[Path]:
    """Draw ``metric`` of a study against each varied field, and a 2D map when two vary.

    Reads ``directory/study.parquet`` and writes ``study-<metric>.png`` there (or to
    ``output``); returns the written paths. ``limit``: a design limit of
    the metric [N], drawn as a line. With both load models, each model's value is drawn
    (of the design value, or of the lowest-branch maximum). The default metric is the
    design value: the worst load over the branches the guides can reach.
    """
    directory = Path(directory)
    path = directory / "study.parquet"
    table = read_table(path)
    fields = (table_metadata(path).get("study") or {}).get("fields")
    if not isinstance(fields, list) or not all(f in table for f in fields):
        raise StudyError(f"{path} does not name its varied fields in its metadata; run the "
                         "study again to write it")
    if metric not in table:
        raise StudyError(f"{path} has no column {metric!r}")
    numeric = [f for f in fields if pd.api.types.is_numeric_dtype(table[f])]
    two_d = len(numeric) == 2
    panels = len(fields) + (1 if two_d else 0)
    figure = new_figure((4.2 * panels, 3.6))
    axes = figure.subplots(1, panels, squeeze=False)
    # with both models, each one's (the metric column holds the first model's)
    per_model = {"design_load_N": "{}_design_load_N", "max_total_load_N": "{}_max_total_load_N"}
    pattern = per_model.get(metric)
    models = [(pattern.format(m), f"{m} model") for m in ("paper", "capstan")
              if pattern and pattern.format(m) in table
              and table[pattern.format(m)].notna().any()]
    curves = models if len(models) == 2 else [(metric, None)]
    for ax, name in zip(axes[0], fields):
        others = [f for f in fields if f != name]
        for column, model in curves:
            style = "o-" if model != "capstan model" else "s--"
            if len(others) == 1 and table[others[0]].nunique() <= 8:
                for level, group in table.groupby(others[0], sort=True):
                    group = group.sort_values(name)
                    text = (f"{others[0]}={level:g}" if isinstance(level, float)
                            else f"{others[0]}={level}")
                    ax.plot(group[name], group[column], style,
                            label=text + (f", {model}" if model else ""))
            else:
                ordered = table.sort_values(name)
                ax.plot(ordered[name], ordered[column], style if not others else style[0],
                        label=model)
        if limit is not None:
            ax.axhline(limit, color="#b2182b", lw=1.4, ls="--",
                       label=f"design limit {limit:g} N")
        if ax.get_legend_handles_labels()[1]:
            ax.legend(fontsize=7)
        ax.set_xlabel(axis_name(name))
        ax.set_ylabel(axis_name(metric))
        ax.grid(True, alpha=0.3)
    if two_d:
        ax = axes[0][-1]
        x, y = numeric
        grid = table.pivot_table(index=y, columns=x, values=metric)
        if grid.notna().all().all() and grid.size == len(table):
            mesh = ax.pcolormesh(grid.columns, grid.index, grid.to_numpy(), shading="nearest")
        else:
            mesh = ax.scatter(table[x], table[y], c=table[metric])
        bar = figure.colorbar(mesh, ax=ax, label=axis_name(metric))
        if limit is not None and grid.notna().all().all() and grid.size == len(table):
            ax.contour(grid.columns, grid.index, grid.to_numpy(), levels=[limit],
                       colors="#b2182b", linestyles="--")
            bar.ax.axhline(limit, color="#b2182b", lw=2)
        ax.set_xlabel(axis_name(x))
        ax.set_ylabel(axis_name(y))
    figure.suptitle(f"{axis_name(metric)}: {directory}"
                    + (f" (design limit {limit:g} N dashed)" if limit is not None else ""),
                    fontsize=9)
    target = Path(output) if output else directory / f"study-{metric}.png"
    with atomic_path(target) as temporary:
        figure.savefig(temporary, format="png", dpi=120)
    return [target]
