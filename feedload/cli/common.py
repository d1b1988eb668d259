"""What the command bodies share: loading the config with a usage error, warnings, checks of the grid and the load model, output-file guards."""

from __future__ import annotations

import json
from pathlib import Path

import click
import numpy as np

from feedload.config import (
    ConfigError,
    check_load_model,
    example_config_path,
    load_config,
)


def load_or_usage_error(path) -> object:
    try:
        return load_config(path if path is not None else example_config_path())
    except ConfigError as err:
        raise click.UsageError(f"config {path or 'example'}: {err}") from None


def warn(text):
    """A ``warning:`` line on stderr; with --log-json a JSON ``warning`` line instead, as
    the progress lines (stderr then holds JSON lines only)."""
    ctx = click.get_current_context(silent=True)
    if ctx is not None and ctx.params.get("log_json"):
        click.echo(json.dumps({"event": "warning", "command": ctx.info_name,
                               "message": text}), err=True)
    else:
        click.echo(f"warning: {text}", err=True)


def warn_outside_grid(config, what, train=(), elevation=()):
    """One line on stderr per axis whose angles [deg] reach outside the config's grid: the
    search for minima then spans another range than the config's sweep."""
    for name, values in (("train", train), ("elevation", elevation)):
        values = np.asarray(values, dtype=float)
        if not values.size:
            continue
        axis = getattr(config.grid, name)
        lo, hi = float(values.min()), float(values.max())
        if lo < axis.start - 1e-9 or hi > axis.stop + 1e-9:
            shown = f"{lo:g}" if lo == hi else f"{lo:g}..{hi:g}"
            warn(f"{what} {name} {shown} deg reaches outside the config's grid.{name} "
                  f"({axis.start:g}..{axis.stop:g} deg): minima are searched over "
                  f"{min(lo, axis.start):g}..{max(hi, axis.stop):g} deg instead, so results "
                  "may differ from the config's sweep")


def warn_slips(config, grid=None, fitted_on_grid=True):
    """One ``warning:`` line on stderr per number of the config that is most likely a
    slip (:func:`feedload.workflows.reach.sanity_warnings`; ``grid``: the swept axes when
    they are not the config's)."""
    from feedload.workflows.reach import sanity_warnings
    for text in sanity_warnings(config, grid, fitted_on_grid=fitted_on_grid):
        warn(text)


def check_grid(config, train, elevation, model):
    """Refuse, before any solve, a grid whose load map would not fit in memory."""
    from feedload.mount import models_for
    from feedload.workflows.sweep import grid_problem
    problem = grid_problem((train or config.grid.train).count,
                           (elevation or config.grid.elevation).count,
                           models_for(config, model))
    if problem:
        hint = "--train/--elev" if train or elevation else "grid.train/grid.elevation"
        raise click.BadParameter(problem, param_hint=hint)


def check_model(config, model, path):
    """The load model fits the config (capstan: lower guide on train, upper on elevation)."""
    try:
        check_load_model(config, model)
    except ConfigError as err:
        raise click.UsageError(f"config {path or 'example'}: {err}"
                               + (f" (--model {model})" if model else "")) from None


def refuse_existing(path, option, overwrite):
    """A usage error when the output file ``path`` exists and --overwrite is not given."""
    if path is not None and Path(path).exists() and not overwrite:
        raise click.UsageError(f"{path} exists; pass --overwrite to replace it "
                               f"(or choose another {option})")


def wrote(progress, path, err=False):
    """One line for a file written (stderr when stdout carries JSON)."""
    click.echo(f"wrote {path}", err=err)
    progress.wrote(path)
