"""Options shared by the commands, parsed into typed values (config input, grids, jobs, model, output flags)."""

from __future__ import annotations

import functools

import click

from feedload import arguments
from feedload.errors import ArgumentError
from feedload.workflows import available_cores

JOBS_HELP = ("Workers: threads that share the solver's work (default or -1: every core this "
             "process may use; more is capped to it, with a notice). Results do not depend on it.")


def checked(check, value, option, *args, **kwargs):
    """``check(value, option, ...)`` of :mod:`feedload.arguments` (the rule the library's
    argument follows), its ArgumentError as click's bad option: the same message."""
    try:
        return check(value, option, *args, **kwargs)
    except ArgumentError as err:
        raise click.BadParameter(err.message, param_hint=err.field) from None


def parse_grid_range(value, option):
    """A grid override ``START:STOP:STEP`` [deg] (:func:`feedload.arguments.grid_axis`)."""
    return checked(arguments.grid_axis, value, option)


def parse_jobs(value):
    """Worker count of ``--jobs``: None or -1 every core, capped at the cores (with a notice)."""
    cores = available_cores()
    if value is None or value == -1:
        return cores
    value = checked(arguments.workers, value, "--jobs")
    if value > cores:
        click.echo(f"notice: --jobs {value} is more than the {cores} cores this process may "
                   f"use; using {cores}", err=True)
        return cores
    return value


def one_config(positional, option, required):
    """The config path from CONFIG or --config FILE (the same thing, given once)."""
    if positional is not None and option is not None and positional != option:
        raise click.UsageError(f"config given twice ({positional} and --config {option}): "
                               "give CONFIG or --config FILE, not both")
    path = positional if positional is not None else option
    if path is None and required:
        raise click.UsageError("missing CONFIG: the mount config (YAML) as the first argument "
                               "(--config FILE works too)")
    return path


def config_input(required):
    """CONFIG as the first argument, ``--config FILE`` accepted as the same thing.

    The command receives ``config_path`` (None when optional and not given: the packaged
    example).
    """
    def decorate(function):
        @functools.wraps(function)
        def run(*args, config_arg=None, config_opt=None, **kwargs):
            return function(*args, config_path=one_config(config_arg, config_opt, required),
                            **kwargs)
        default = "" if required else (" Default: the packaged example mount, "
                                       "configs/naval30.yaml.")
        run = click.option("--config", "config_opt", type=click.Path(dir_okay=False),
                           default=None, metavar="FILE",
                           help="Same as the CONFIG argument." + default)(run)
        return click.argument("config_arg", metavar="CONFIG" if required else "[CONFIG]",
                              required=False, type=click.Path(dir_okay=False))(run)
    return decorate


jobs_option = click.option("--jobs", "-j", type=int, default=None, metavar="N", help=JOBS_HELP)
model_option = click.option(
    "--model", default=None, metavar="[paper|capstan|both]",
    callback=lambda ctx, param, value: checked(arguments.model, value, "--model"),
    help="Load model: paper, capstan or both (default: the config's load_model).")
quiet_option = click.option("--quiet", "-q", is_flag=True,
                            help="No progress bar (it is drawn only when stderr is a terminal).")
log_json_option = click.option("--log-json", "log_json", is_flag=True,
                               help="Progress and the result as JSON lines on stderr.")
overwrite_option = click.option("--overwrite", is_flag=True,
                                help="Replace output files that exist.")
train_range_option = click.option("--train", "train_range", default=None,
                                  metavar="START:STOP:STEP",
                                  help="Train grid override [deg], START:STOP:STEP, inclusive.")
elev_range_option = click.option("--elev", "elev_range", default=None, metavar="START:STOP:STEP",
                                 help="Elevation grid override [deg], START:STOP:STEP, "
                                 "inclusive.")


def no_cache_callback(ctx, param, value):
    """--no-cache: FEEDLOAD_NO_CACHE=1 (read by feedload.io.cache, inherited by study
    workers) for this command only."""
    if value:
        import os
        previous = os.environ.get("FEEDLOAD_NO_CACHE")
        os.environ["FEEDLOAD_NO_CACHE"] = "1"

        def restore():
            if previous is None:
                os.environ.pop("FEEDLOAD_NO_CACHE", None)
            else:
                os.environ["FEEDLOAD_NO_CACHE"] = previous
        ctx.call_on_close(restore)


cache_option = click.option("--no-cache", is_flag=True, expose_value=False, callback=no_cache_callback,
                            help="Solve afresh; neither read nor write the solve cache.")


def parse_directions(ctx, param, values):
    """``--at TRAIN,ELEV`` values as (train, elevation) [deg] pairs."""
    out = []
    for value in values:
        try:
            train, elev = (float(v) for v in value.split(","))
        except ValueError:
            raise click.BadParameter(f"must be TRAIN,ELEV in deg, e.g. 45,30; got {value!r}",
                                     param_hint="--at") from None
        out.append((checked(arguments.angle, train, "--at"),
                    checked(arguments.angle, elev, "--at")))
    return out


dir_argument = click.argument("directory", metavar="DIR",
                              type=click.Path(exists=True, file_okay=False))
at_option = click.option("--at", "at", multiple=True, metavar="TRAIN,ELEV",
                         callback=parse_directions, help="Also draw the guides' attitude at this "
                         "direction [deg] (repeatable; --at=-30,10 for a negative train).")
limit_option = click.option("--limit", type=float, default=None, metavar="N",
                            help="Design limit of the total load [N]: a dashed line on the "
                            "maps (or study plot); the report checks each cell's design value "
                            "(the envelope) against it, lists the cells above it and exits 1 "
                            "unless it passes.")


def parse_limit(value):
    if value is not None:
        checked(arguments.positive, value, "--limit", "[N]")
    return value


def parse_waypoints(value, option):
    if value is None:
        return None
    try:
        points = [float(part) for part in value.split(":")]
    except ValueError:
        raise click.BadParameter(f"expected waypoints A:B[:C...] in degrees, got {value!r}",
                                 param_hint=option) from None
    return checked(arguments.waypoints, points, option)
