"""``feedload study``: parameter studies."""

from __future__ import annotations

import sys

import click

from feedload import arguments
from feedload.cli.common import (
    check_grid,
    check_model,
    load_or_usage_error,
    warn_outside_grid,
    wrote,
)
from feedload.cli.group import main
from feedload.cli.options import (
    cache_option,
    checked,
    config_input,
    elev_range_option,
    log_json_option,
    model_option,
    parse_grid_range,
    parse_jobs,
    train_range_option,
)
from feedload.cli.progress import Progress
from feedload.config import (
    ConfigError,
)
from feedload.errors import ArgumentError


@main.command()
@config_input(required=True)
@click.option("--vary", "varies", multiple=True, required=True, metavar="FIELD=VALUES",
              help="Config field (dotted path, e.g. chain.speed) and its values, "
              "START:STOP:STEP or a comma list. Several: their Cartesian product.")
@click.option("--sample", type=int, default=None, metavar="N",
              help="Latin hypercube of N variants over the --vary ranges instead.")
@click.option("--seed", type=int, default=None, help="Seed of --sample (default 0).")
@click.option("-o", "--output", "output_dir", type=click.Path(file_okay=False),
              default="feedload-study", show_default=True, metavar="DIR",
              help="Output directory.")
@click.option("--backend", type=click.Choice(["loky", "dask"]), default=None,
              help="joblib backend: loky (local cores, default) or dask.")
@click.option("--scheduler", default=None, metavar="ADDRESS",
              help="dask scheduler, e.g. tcp://host:8786 (implies --backend dask); "
              "without it dask starts a LocalCluster of --jobs workers.")
@click.option("--jobs", "-j", type=int, default=None, metavar="N",
              help="Workers: processes, or dask workers (default or -1: every core this "
              "process may use, more is capped to it with a notice; with --scheduler every "
              "worker thread of the cluster). Results do not depend on it.")
@click.option("--unit", type=click.Choice(["auto", "variant", "sweep"]), default="auto",
              show_default=True, help="Work unit: a variant, or one sweep's solver work "
              "spread over the workers; auto: variant when enough are pending.")
@train_range_option
@elev_range_option
@model_option
@click.option("--summary-only", is_flag=True, help="Keep only study.parquet, not the maps.")
@click.option("--resume", is_flag=True, help="Keep finished variants, run the others.")
@click.option("--overwrite", is_flag=True, help="Delete an earlier study in DIR first.")
@click.option("--quiet", "-q", is_flag=True,
              help="No progress bar and no line per finished variant.")
@log_json_option
@cache_option
def study(config_path, varies, sample, seed, output_dir, backend, scheduler, jobs, unit,
          train_range, elev_range, model, summary_only, resume, overwrite, quiet,
          log_json=False):
    """Run a sweep per variant of CONFIG and tabulate its design value, the envelope's worst
    load, with the lowest-branch extremes (DIR/study.parquet)."""
    from feedload.workflows import study as studies
    from feedload.workflows.study.plan import check_sample
    train = parse_grid_range(train_range, "--train")
    elevation = parse_grid_range(elev_range, "--elev")
    checked(check_sample, sample, "--sample", seed, "--seed")
    jobs = checked(arguments.workers, jobs, "--jobs", none_ok=True)
    if resume and overwrite:
        raise click.UsageError("--resume and --overwrite exclude each other")
    config = load_or_usage_error(config_path)
    check_model(config, model, config_path)
    check_grid(config, train, elevation, model)
    warn_outside_grid(config, "grid override:", train.values() if train else (),
                       elevation.values() if elevation else ())
    try:
        plan = studies.plan_study(config, list(varies), sample=sample, seed=seed, train=train,
                                  elevation=elevation, model=model)
    except (ConfigError, ArgumentError) as err:
        raise click.BadParameter(err.message, param_hint=err.field) from None
    axes = [(train or config.grid.train).count, (elevation or config.grid.elevation).count]
    design = plan.design if sample else " x ".join(f"{v.field} {len(v.values)}"
                                                  for v in plan.varies)
    click.echo(f"study: {len(plan.variants)} variant{'s' * (len(plan.variants) != 1)} "
               f"({design}) of {config.source_path}; grid {axes[0]} train x {axes[1]} "
               f"elevation; model {plan.model_name()}")
    if plan.valid:
        click.echo(studies.shaping_text(plan))
    if plan.invalid:
        click.echo(f"skipped {len(plan.invalid)} invalid variant"
                   f"{'s' * (len(plan.invalid) != 1)}:")
        for variant in plan.invalid:
            click.echo(f"  {variant.id}  {studies.values_text(variant.values)}: "
                       f"{variant.reason}")
    progress = Progress("study", quiet=quiet, log_json=log_json)
    try:
        with progress:
            outcome = studies.run_study(
                plan, output_dir, backend=backend or ("dask" if scheduler else "loky"),
                scheduler=scheduler, workers=jobs if scheduler else parse_jobs(jobs), unit=unit,
                summary_only=summary_only, resume=resume, overwrite=overwrite,
                echo=None if quiet else progress.echo,
                progress=lambda done, total: progress.step("variants", done, total))
    except studies.StudyError as err:
        raise click.UsageError(str(err)) from None
    if len(outcome.table):
        click.echo(studies.format_table(plan, outcome.table))
        count = len(outcome.table)
        click.echo(f"{count} variant{'s' * (count != 1)} ({len(outcome.ran)} run now, "
                   f"{len(outcome.reused)} from an earlier run)")
        wrote(progress, outcome.path)
    folds = []
    if outcome.table is not None and len(outcome.table) and studies.mass_fields(plan):
        folds = studies.weight_folds(plan, workers=parse_jobs(jobs) if not scheduler else -1)
        for record in folds:
            click.echo(studies.weight_fold_text(record))
    progress.result({"variants": len(outcome.table), "ran": list(outcome.ran),
                     "reused": list(outcome.reused), "errors": dict(outcome.errors),
                     "output": str(outcome.path) if outcome.path else None,
                     "weight_folds": [{"field": r.field, "guide": r.guide, "axis": r.axis,
                                       "start_kg": r.start_kg, "stop_kg": r.stop_kg,
                                       "angles": r.angles,
                                       "folds": [{"angle_deg": a, "mass_kg": m}
                                                 for a, m in r.folds]} for r in folds]})
    if outcome.errors:
        click.echo(f"{len(outcome.errors)} variant{'s' * (len(outcome.errors) != 1)} raised an "
                   "error and are not in study.parquet (--resume retries them): "
                   + ", ".join(outcome.errors))
        sys.exit(1)
    if int(outcome.table["failed_cells"].sum()):
        sys.exit(1)
