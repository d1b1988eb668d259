"""``feedload plot``: pictures of a sweep directory, a study or a slew."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from feedload.cli.common import warn_outside_grid, wrote
from feedload.cli.group import main
from feedload.cli.options import (
    at_option,
    cache_option,
    jobs_option,
    limit_option,
    log_json_option,
    parse_jobs,
    parse_limit,
    quiet_option,
)
from feedload.cli.progress import Progress


def draw(directory, at, workers, report, quiet=False, log_json=False, limit=None):
    """Draw DIR/plots/ (and DIR/report.html): the ``plot`` and ``report`` commands.

    Holds the directory's lock (:func:`feedload.io.outdir.claim`) while it reads and
    writes: a sweep into the same directory meanwhile is refused, and so is this while
    one runs. The attitudes are solved where the sweep's tables lack them
    (:mod:`feedload.workflows.attitude`), then drawn. Exits 1 when a guide failed at a
    direction asked for with ``--at`` (each reason printed), and for ``report --limit``
    unless the verdict is PASS (printed with the cells above the limit).
    """
    from feedload.io import outdir
    from feedload.io.sweepdir import read_sweep
    from feedload.reading import attitude_directions
    from feedload.viz.plots import make_plots, picture_names
    from feedload.viz.report import report_directions, write_report
    from feedload.workflows.attitude import sweep_attitudes
    command = "report" if report else "plot"
    progress = Progress(command, quiet=quiet, log_json=log_json)
    notes = []
    written = []
    try:
        with outdir.claim(directory, option="DIR",
                          notify=lambda line: click.echo(line, err=True)):
            data = read_sweep(directory)
            if at and data.config is not None:
                warn_outside_grid(data.config, "--at:", [a[0] for a in at],
                                  [a[1] for a in at])
            directions = (report_directions(directory, at, limit, data=data) if report
                          else attitude_directions(data, at))
            with progress:
                if directions is not None:
                    step = _counted(progress.step,
                                    len(directions) + len(picture_names(data, directions)))
                    attitudes = sweep_attitudes(data, directions, workers=workers,
                                                progress=step)
                    written = make_plots(directory, attitudes, data=data, notes=notes,
                                         progress=step, limit=limit)
                if report:
                    written.append(write_report(directory, data=data, limit=limit))
    except FileNotFoundError as err:
        raise click.UsageError(str(err)) from None
    for path in written:
        wrote(progress, path)
    progress.result({"written": [str(p) for p in written]})
    for train, elevation, guide, reason in notes:
        click.echo(f"attitude at train {train:g} deg, elevation {elevation:g} deg: {guide} "
                   f"guide failed: {reason}")
    if report:
        _say_slack(data)
    failed = report and limit is not None and not _limit_verdict(data, limit)
    asked = {(float(t), float(e)) for t, e in at}
    if failed or any((train, elevation) in asked for train, elevation, _, _ in notes):
        sys.exit(1)


#: cells above the design limit listed on stdout (the report lists the largest too)
LIMIT_LINES = 50


def _say_slack(data) -> None:
    """A report on a sweep where the belt goes slack says so (capstan model)."""
    from feedload.loadmap import slack_text
    from feedload.reading import sweep_slack
    for record in sweep_slack(data).values():
        line = slack_text(record)
        if line:
            click.echo(line)


def _limit_verdict(data, limit) -> bool:
    """Print ``report --limit``'s verdict and the cells above the limit; True on PASS."""
    from feedload.reading import check_limit
    check = check_limit(data, limit)
    click.echo(check.text())
    for row in check.above.head(LIMIT_LINES).itertuples():
        click.echo(f"  train {row.train_deg:g} deg, elevation {row.elevation_deg:g} deg: "
                   f"{row.design_load_N:.4f} N ({row.design_load_N - limit:+.4f} N)")
    if len(check.above) > LIMIT_LINES:
        click.echo(f"  ... {len(check.above) - LIMIT_LINES} more (loadmap.parquet holds them "
                   "all)")
    bends = check.bends if check.bends is not None else ()
    for row in bends.head(LIMIT_LINES).itertuples() if len(bends) else ():
        click.echo(f"  train {row.train_deg:g} deg, elevation {row.elevation_deg:g} deg: "
                   f"{row.guide} guide bends to {row.radius_m:.4f} m < min_bend_radius "
                   f"{row.limit_m:g} m (branch {row.branch}, piece {row.piece})")
    if len(bends) > LIMIT_LINES:
        click.echo(f"  ... {len(bends) - LIMIT_LINES} more (bend_too_tight in the guide "
                   "tables and loadmap.parquet)")
    return check.passed


def _counted(step, total):
    """A progress callback(stage, ...) that counts the steps of several callers as
    ``done`` of ``total`` for ``step(stage, done, total)``."""
    done = [0]

    def count(stage, *_):
        done[0] += 1
        step(stage, done[0], total)
    return count


def draw_slew(table_path, at, limit, quiet=False, log_json=False):
    """``plot SLEW.parquet``: the picture of a ``feedload path`` table, beside it as
    SLEW.png (:mod:`feedload.viz.slew`)."""
    from feedload.viz.slew import SlewTableError, plot_slew
    for option, given in (("--at", at), ("--limit", limit is not None)):
        if given:
            raise click.UsageError(f"{option} is for a sweep directory, not a slew table")
    if Path(table_path).suffix.lower() != ".parquet":
        raise click.UsageError(f"{table_path}: `plot` draws a slew from its Parquet table "
                               "(feedload path -o SLEW.parquet); a CSV has no metadata")
    progress = Progress("plot", quiet=quiet, log_json=log_json)
    try:
        written = plot_slew(table_path)
    except SlewTableError as err:
        raise click.UsageError(str(err)) from None
    click.echo(f"slew picture (load, branches and angles against "
               f"{'time' if _has_time(table_path) else 'row'}, snaps marked): {written}")
    wrote(progress, written)
    progress.result({"written": [str(written)]})


def _has_time(table_path) -> bool:
    import pyarrow.parquet as pq
    return "time_s" in pq.read_schema(table_path).names


@main.command()
@click.argument("directory", metavar="DIR|SLEW.parquet", type=click.Path(exists=True))
@at_option
@limit_option
@jobs_option
@cache_option
@quiet_option
@log_json_option
def plot(directory, at, jobs, limit=None, quiet=False, log_json=False):
    """Draw the pictures of a sweep into DIR/plots/ (no re-solve), or of a study (DIR with
    study.parquet): DIR/study-design_load_N.png, the design value against each varied field;
    or of a slew (a `feedload path` Parquet file): SLEW.png beside it."""
    limit = parse_limit(limit)
    if Path(directory).is_file():
        draw_slew(directory, at, limit, quiet=quiet, log_json=log_json)
        return
    if (Path(directory) / "study.parquet").exists() and not at:
        from feedload.viz.study import plot_study
        from feedload.workflows.study import StudyError
        progress = Progress("plot", quiet=quiet, log_json=log_json)
        try:
            written = plot_study(directory, limit=limit)
        except StudyError as err:
            raise click.UsageError(str(err)) from None
        for path in written:
            wrote(progress, path)
        progress.result({"written": [str(p) for p in written]})
        return
    draw(Path(directory), at, parse_jobs(jobs), report=False, quiet=quiet, log_json=log_json,
          limit=limit)
