"""``feedload path``: a slew with history (guides that snap at folds)."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from feedload import arguments
from feedload.cli.common import (
    check_model,
    load_or_usage_error,
    refuse_existing,
    warn_outside_grid,
    wrote,
)
from feedload.cli.group import main
from feedload.cli.options import (
    cache_option,
    checked,
    config_input,
    jobs_option,
    log_json_option,
    model_option,
    overwrite_option,
    parse_jobs,
    parse_waypoints,
    quiet_option,
)
from feedload.cli.progress import Progress


@main.command()
@config_input(required=False)
@click.option("--train-waypoints", "--train", "train_points", default=None, metavar="A:B[:C...]",
              help="Train waypoints [deg] of a straight slew, colon-separated (A alone: "
              "held). --train: the same.")
@click.option("--elev-waypoints", "--elev", "elev_points", default=None, metavar="C:D[:E...]",
              help="Elevation waypoints [deg] of a straight slew, colon-separated (C alone: "
              "held). --elev: the same.")
@click.option("--steps", type=int, default=181, show_default=True, metavar="N",
              help="Points per slew leg, both ends included.")
@click.option("--trajectory", type=click.Path(exists=True, dir_okay=False), default=None,
              metavar="FILE.csv",
              help="CSV with columns time_s, train_deg, elevation_deg (or elev_deg) instead "
              "of a slew.")
@click.option("-o", "--output", type=click.Path(dir_okay=False), default="path.parquet",
              show_default=True, metavar="FILE.parquet|FILE.csv",
              help="Output table (.parquet or .csv).")
@overwrite_option
@model_option
@jobs_option
@cache_option
@quiet_option
@log_json_option
def path(config_path, train_points, elev_points, steps, trajectory, output, model, jobs,
         overwrite=False, quiet=False, log_json=False):
    """Loads along a slew, each guide following its branch and snapping at folds (CONFIG:
    default the packaged example)."""
    import pandas as pd

    from feedload.arguments import check_trajectory
    from feedload.io import file_metadata, write_table
    from feedload.workflows.slew import WAYPOINT_COUNTS, path_summary, run_path, slew
    if Path(output).suffix.lower() not in (".parquet", ".csv"):
        raise click.BadParameter("must end in .parquet or .csv", param_hint="--output")
    if trajectory is not None:
        if train_points is not None or elev_points is not None:
            raise click.UsageError("give either --trajectory or --train-waypoints/"
                                   "--elev-waypoints, not both")
        try:
            # as text: an error can then quote the value as written
            points = pd.read_csv(trajectory, dtype=str, keep_default_na=False)
        except (OSError, ValueError, pd.errors.ParserError) as err:
            raise click.BadParameter(f"cannot read CSV: {err}", param_hint="--trajectory") \
                from None
        points = checked(check_trajectory, points, "--trajectory")
    else:
        if train_points is None or elev_points is None:
            raise click.UsageError("give --train-waypoints and --elev-waypoints, "
                                   "or --trajectory")
        steps = checked(arguments.integer, steps, "--steps", 2)
        legs_train = parse_waypoints(train_points, "--train-waypoints")
        legs_elev = parse_waypoints(elev_points, "--elev-waypoints")
        if len(legs_train) > 1 and len(legs_elev) > 1 and len(legs_train) != len(legs_elev):
            raise click.BadParameter(WAYPOINT_COUNTS, param_hint="--elev-waypoints")
        try:
            points = slew(legs_train, legs_elev, steps)
        except arguments.ArgumentError as err:  # e.g. more points than a path may have
            options = {"steps": "--steps", "waypoints_train": "--train-waypoints",
                       "waypoints_elevation": "--elev-waypoints"}
            raise click.BadParameter(err.message, param_hint=options.get(err.field, err.field)) \
                from None
    refuse_existing(output, "--output", overwrite)
    config = load_or_usage_error(config_path)
    check_model(config, model, config_path)
    warn_outside_grid(config, "path:", points["train_deg"], points["elevation_deg"])
    from feedload.io import check_writable
    check_writable(output, "--output")  # now, not after the solve
    with Progress("path", parts=2, quiet=quiet, log_json=log_json) as progress:
        table = run_path(config, points, model=model, workers=parse_jobs(jobs),
                         progress=progress.sweep())
    model_name = "both" if model == "both" else (model or config.load_model)
    write_table(table, output, file_metadata(model_name, config.canonical_text, None,
                                             {"run_id": table.attrs["run_id"]}), table="path")
    brief = path_summary(table)
    for line in summary_lines(brief, table):
        click.echo(line)
    _say_slack(table)
    wrote(progress, output)
    progress.result({**brief, "output": str(output)})
    failed = table[~table["ok"]]
    if len(failed):
        click.echo(f"failed points: {len(failed)}")
        for row in failed.head(20).to_dict("records"):
            click.echo(f"  train {row['train_deg']:g} deg, elevation {row['elevation_deg']:g} "
                       f"deg: {row['message']}")
        if len(failed) > 20:
            click.echo(f"  ... {len(failed) - 20} more in {output}")
        sys.exit(1)


#: how the summary lines name each model's load
_LABELS = {"paper": "total load (paper)", "capstan": "belt tension at the automat (capstan)"}


def summary_lines(brief, table) -> list[str]:
    """What ``path`` prints after the run (from :func:`path_summary`'s ``brief``): the
    points and the snaps as a count, each snap with its guides, place and load; the peak
    load of each model with its place; where the path ends."""
    count = brief["snaps"]
    lines = [f"{brief['points']} points; "
             + (f"{count} snap{'' if count == 1 else 's'}:" if count else "no snaps")]
    for snap in brief["snap_rows"]:
        row = table.iloc[snap["row"] - 1]
        load = (_loads(row) if row["ok"] else f"failed: {row['message']}")
        lines.append(f"  {' and '.join(snap['guides'])} guide snapped arriving at "
                     f"{_place(snap)}: {load}")
    for name, top in brief["max_load"].items():
        if top is not None:
            lines.append(f"peak {_LABELS[name]} along the path: {top['load_N']:.6f} N at "
                         f"{_place(top)}"
                         + ("" if brief["end"]["complete"] else "; over the solved rows only")
                         + ("; over the taut points only" if name == "capstan"
                            and brief.get("slack_points") else ""))
        elif name == "capstan" and brief.get("slack_points"):
            lines.append(f"peak {_LABELS[name]} along the path: none, the belt is slack at "
                         "every solved point")
    end = brief["end"]
    if end["complete"]:
        lines.append(f"the path ends at {_place(end['solved'])}: {_loads(table.iloc[-1])}")
    else:
        stop = end["stops_at"]
        lines.append(f"the path does not reach its end (row {brief['points']}): it stops at "
                     f"{_place(stop)}: {stop['message']}")
        rows = (f"row {stop['row']} is" if stop["row"] == brief["points"]
                else f"rows {stop['row']}..{brief['points']} are")
        lines.append(f"  {rows} not solved; "
                     + ("no row solved" if end["solved"] is None else
                        f"the last solved is {_place(end['solved'])}: "
                        f"{_loads(table.iloc[end['solved']['row'] - 1])}"))
    return lines


def _place(where) -> str:
    """A row of the path in words: number, then time and angles."""
    time = "" if where.get("time_s") is None else f"time {where['time_s']:g} s, "
    return (f"row {where['row']} ({time}train {where['train_deg']:g} deg, elevation "
            f"{where['elevation_deg']:g} deg)")


def _loads(row) -> str:
    """The loads of a solved row, each model's."""
    from feedload.workflows.slew import LOAD_COLUMNS
    return ", ".join(f"{_LABELS[m]} {row[c]:.6f} N" for m, c in LOAD_COLUMNS.items()
                     if c in row.index)


def _say_slack(table) -> None:
    """Say where the belt goes slack along the path (capstan model): those rows' tension is
    not a load (the ``slack`` column)."""
    from feedload.loadmap import slack_summary, slack_text
    line = slack_text(slack_summary(table, "capstan"), "points")
    if line:
        click.echo(line)
