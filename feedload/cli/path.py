"""``feedload path``: a slew with history (guides that snap at folds)."""

from __future__ import annotations

import sys
from pathlib import Path

import click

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
              help="CSV with columns time_s, train_deg, elevation_deg instead of a slew.")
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

    from feedload.io import file_metadata, write_table
    from feedload.workflows.slew import TrajectoryError, check_trajectory, run_path, slew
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
        try:
            points = check_trajectory(points)
        except TrajectoryError as err:
            raise click.BadParameter(str(err), param_hint="--trajectory") from None
    else:
        if train_points is None or elev_points is None:
            raise click.UsageError("give --train-waypoints and --elev-waypoints, "
                                   "or --trajectory")
        if steps < 2:
            raise click.BadParameter(f"must be >= 2, got {steps}", param_hint="--steps")
        legs_train = parse_waypoints(train_points, "--train-waypoints")
        legs_elev = parse_waypoints(elev_points, "--elev-waypoints")
        if len(legs_train) > 1 and len(legs_elev) > 1 and len(legs_train) != len(legs_elev):
            raise click.BadParameter("needs as many waypoints as --train-waypoints (or just "
                                     "one)", param_hint="--elev-waypoints")
        points = slew(legs_train, legs_elev, steps)
    refuse_existing(output, "--output", overwrite)
    config = load_or_usage_error(config_path)
    check_model(config, model, config_path)
    warn_outside_grid(config, "path:", points["train_deg"], points["elevation_deg"])
    from feedload.io import check_writable
    check_writable(output, "--output")  # now, not after the solve
    with Progress("path", parts=2, quiet=quiet, log_json=log_json) as progress:
        table = run_path(config, points, model=model, workers=parse_jobs(jobs),
                         progress=progress.batch)
    model_name = "both" if model == "both" else (model or config.load_model)
    write_table(table, output, file_metadata(model_name, config.source_text), table="path")
    snaps = table[table["snap"]]
    click.echo(f"{len(table)} points; snaps at {len(snaps)}")
    wrote(progress, output)
    progress.result({"points": len(table), "snaps": len(snaps),
                     "failed_points": int((~table["ok"]).sum()), "output": str(output)})
    columns = {"paper": "paper_total_load_N", "capstan": "tension_N"}
    shown = [m for m in ("paper", "capstan") if columns[m] in table]
    for row in snaps.to_dict("records"):
        which = [g for g in ("lower", "upper") if row[f"{g}_snap"]]
        load = (", ".join(f"total load ({m}) {row[columns[m]]:.3f} N" for m in shown)
                if row["ok"] else f"failed: {row['message']}")
        click.echo(f"  snap ({', '.join(which)} guide) reaching train {row['train_deg']:g} "
                   f"deg, elevation {row['elevation_deg']:g} deg: {load}")
    failed = table[~table["ok"]]
    if len(failed):
        click.echo(f"failed points: {len(failed)}")
        for row in failed.head(20).to_dict("records"):
            click.echo(f"  train {row['train_deg']:g} deg, elevation {row['elevation_deg']:g} "
                       f"deg: {row['message']}")
        if len(failed) > 20:
            click.echo(f"  ... {len(failed) - 20} more in {output}")
        sys.exit(1)
