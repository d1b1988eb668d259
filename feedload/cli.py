"""``feedload`` command line: thin click commands that validate, call the library, print."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import click
import numpy as np

from . import __version__
from .config import ConfigError, example_config_path, load_config, parse_range

JOBS_HELP = "Worker threads (default: every core). Results do not depend on it."


def _load(path) -> object:
    try:
        return load_config(path if path is not None else example_config_path())
    except ConfigError as err:
        raise click.UsageError(f"config {path or 'example'}: {err}") from None


def _range(value, option):
    if value is None:
        return None
    try:
        return parse_range(value, option)
    except ConfigError as err:
        raise click.BadParameter(err.message, param_hint=option) from None


def _jobs(value):
    if value is None or value == -1:
        import os
        return os.cpu_count() or 1
    if value < 1:
        raise click.BadParameter(f"must be >= 1 (or -1 for every core), got {value}",
                                 param_hint="--jobs")
    return value


config_option = click.option("--config", "config_path", type=click.Path(dir_okay=False),
                             default=None, help="Mount config (YAML). Default: the packaged "
                             "example mount, configs/naval30.yaml.")
jobs_option = click.option("--jobs", "-j", type=int, default=None, help=JOBS_HELP)
model_option = click.option("--model", type=click.Choice(["paper", "capstan", "both"]),
                            default=None, help="Load model (default: the config's load_model).")
quiet_option = click.option("--quiet", "-q", is_flag=True, help="No progress on stderr.")
train_range_option = click.option("--train", "train_range", default=None,
                                  metavar="START:STOP:STEP",
                                  help="Train grid override [deg], inclusive.")
elev_range_option = click.option("--elev", "elev_range", default=None, metavar="START:STOP:STEP",
                                 help="Elevation grid override [deg], inclusive.")


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="feedload")
def main():
    """Equilibrium attitude of a gun mount's flexible feed guides and the feed load."""


@main.command()
@config_option
@click.option("--train", type=float, required=True, help="Train angle [deg].")
@click.option("--elev", type=float, required=True, help="Elevation angle [deg].")
@model_option
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@click.option("--attitude", type=click.Path(dir_okay=False), default=None,
              help="Write both guides' attitudes, one row per piece (.parquet or .csv).")
@click.option("--plot", "plot_path", type=click.Path(dir_okay=False), default=None,
              metavar="FILE.png", help="Draw both guides' attitudes in 3D (ship frame) as PNG.")
@jobs_option
def point(config_path, train, elev, model, as_json, attitude, plot_path, jobs):
    """Solve and explain one firing direction."""
    from .mount import evaluate_direction, solve_direction
    if not (np.isfinite(train) and np.isfinite(elev)):
        raise click.BadParameter("angles must be finite", param_hint="--train/--elev")
    if attitude is not None and Path(attitude).suffix.lower() not in (".parquet", ".csv"):
        raise click.BadParameter("must end in .parquet or .csv", param_hint="--attitude")
    if plot_path is not None and Path(plot_path).suffix.lower() != ".png":
        raise click.BadParameter("must end in .png", param_hint="--plot")
    config = _load(config_path)
    solved = solve_direction(config, train, elev, n_jobs=_jobs(jobs))
    result = evaluate_direction(config, train, elev, model=model, solved=solved)
    if attitude is not None:
        _write_point_attitude(config, solved, result, attitude)
    if plot_path is not None:
        from .plots import plot_point
        plot_point(config, train, elev, solved, result, plot_path)
    if as_json:
        click.echo(json.dumps(result, indent=2))
    else:
        click.echo(_point_report(config, result))
    if not result["ok"]:
        sys.exit(1)


def _write_point_attitude(config, solved, result, path):
    import pandas as pd

    from .io import file_metadata, write_table
    from .sweep import UNITS, attitude_frame
    frames = [attitude_frame(problem, [solution]) for problem, solution in solved.values()]
    write_table(pd.concat(frames, ignore_index=True), path,
                file_metadata(result["model"], config.source_text, UNITS))


def _fmt(value, spec=".6g"):
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(format(v, ".4g") for v in value) + "]"
    return format(value, spec)


def _point_report(config, result) -> str:
    lower, upper = result["lower"], result["upper"]
    rows = [
        ("angle [deg]", "angle_deg", ".3f"), ("energy [J]", "energy_J", ".6g"),
        ("friction F2 [N]", "friction_N", ".6g"), ("load [N]", "load_N", ".6g"),
        ("minima found", "n_minima", "d"), ("energy gap to next [J]", "energy_gap_J", ".4g"),
        ("reaction force [N]", "reaction_force_N", ""),
        ("reaction moment [N m]", "reaction_moment_Nm", ""),
        ("largest joint angle [deg]", "max_joint_deg", ".4g"),
        ("end position error [m]", "position_error_m", ".2e"),
        ("end rotation error [rad]", "rotation_error_rad", ".2e"),
        ("stationarity residual [-]", "stationarity_residual", ".2e"),
        ("stable (minimum)", "stable", ""), ("converged", "converged", ""),
        ("Newton iterations", "iterations", "d"),
        ("search support (starts)", "search_support", "d"),
        ("coarse and direct agree", "search_agree", ""),
    ]
    if "exit_tension_N" in lower:
        rows += [("capstan entry tension [N]", "entry_tension_N", ".6g"),
                 ("capstan exit tension [N]", "exit_tension_N", ".6g"),
                 ("capstan tension rise [N]", "tension_rise_N", ".6g"),
                 ("largest normal force [N]", "max_normal_force_N", ".4g"),
                 ("slack belt", "slack", "")]
    source = config.source_path or "packaged example"
    heading = (f"feedload {__version__}: train {result['train_deg']:g} deg, elevation "
               f"{result['elevation_deg']:g} deg; model {result['model']}; config {source}")
    lines = [heading, "", f"{'':28s}{'lower guide':>30s}{'upper guide':>30s}"]
    for label, key, spec in rows:
        lines.append(f"{label:28s}{_fmt(lower.get(key), spec):>30s}{_fmt(upper.get(key), spec):>30s}")
    for name, record in (("lower", lower), ("upper", upper)):
        if len(record.get("branches", [])) > 1:
            lines.append(f"{name} guide minima found (branch: energy, load): " + "; ".join(
                f"{b['branch_id']}: {b['energy_J']:.5g} J, {b['load_N']:.5g} N"
                for b in record["branches"]))
        if record["active_limits"]:
            limits = ", ".join(f"joint {a['joint']} {a['coordinate']} ({a['reaction']:.3g})"
                               for a in record["active_limits"])
            lines.append(f"{name} guide active limits: {limits}")
        if not record["ok"]:
            lines.append(f"{name} guide FAILED: {record['message']}")
        elif record.get("search_weak"):
            lines.append(f"{name} guide WEAKLY SUPPORTED: few independent starts reached "
                         "this minimum, or the coarse and direct searches disagree; a lower "
                         "minimum may exist")
    lines += ["", ("reaction: force and moment (about the end piece's centre) that the guide "
                   "puts on its end fitting;"),
              "  lower guide in the ship frame, upper in the turret frame.",
              "", f"F0 = rho v^2        {result['F0_N']:12.4f} N",
              f"F1 = F0 + F_f       {result['F1_N']:12.4f} N"]
    if "paper_total_load_N" in result:
        lines.append(f"total load (paper)  {result['paper_total_load_N']:12.4f} N  "
                     "= lower load + upper load")
    if "tension_N" in result:
        lines.append(f"total load (capstan){result['tension_N']:12.4f} N  "
                     "= belt tension at the automat" + ("  SLACK BELT" if result["slack"] else ""))
    if not result["ok"]:
        lines.append("total load          not available: a guide failed (see above)")
    return "\n".join(lines)


@main.command()
@click.argument("config_path", metavar="CONFIG", type=click.Path(dir_okay=False))
@click.option("-o", "--output", "output_dir", type=click.Path(file_okay=False),
              default="feedload-out", show_default=True, help="Output directory.")
@jobs_option
@train_range_option
@elev_range_option
@model_option
@click.option("--overwrite", is_flag=True, help="Replace the files of an earlier sweep in DIR.")
@click.option("--resume", is_flag=True,
              help="Continue a killed sweep in DIR, reusing the guides it had finished.")
@click.option("--plots", "with_plots", is_flag=True,
              help="Also draw DIR/plots/*.png and write DIR/report.html.")
@quiet_option
def sweep(config_path, output_dir, jobs, train_range, elev_range, model, overwrite, resume, quiet,
          with_plots):
    """Solve the whole train x elevation grid and write Parquet load maps."""
    from .io import Checkpoint, file_metadata, write_json, write_table
    from .sweep import UNITS, run_sweep
    train = _range(train_range, "--train")
    elevation = _range(elev_range, "--elev")
    n_jobs = _jobs(jobs)
    config = _load(config_path)
    out = Path(output_dir)
    names = ("loadmap.parquet", "lower.parquet", "upper.parquet", "attitudes.parquet",
             "branches.parquet", "summary.json")
    if out.exists() and not out.is_dir():
        raise click.BadParameter(f"{out} exists and is not a directory", param_hint="--output")
    existing = [n for n in names if (out / n).exists()]
    checkpoint = Checkpoint(out)
    if resume and not checkpoint.exists() and existing:
        raise click.UsageError(f"{out} holds a finished sweep and nothing to resume; "
                               "pass --overwrite to run it again")
    if existing and not (overwrite or resume):
        raise click.UsageError(f"{out} already holds {', '.join(existing)}; "
                               "pass --overwrite to replace them")
    try:
        out.mkdir(parents=True, exist_ok=True)
        # a write into DIR now, not after the solve
        import tempfile
        with tempfile.NamedTemporaryFile(dir=out, prefix=".feedload-write-test-"):
            pass
    except OSError as err:
        raise click.BadParameter(f"cannot write into {out}: {err.strerror or err}",
                                 param_hint="--output") from None
    show = not quiet and sys.stderr.isatty()

    def progress(guide, stage, done, total):
        if show:
            width = 30
            filled = int(width * done / max(total, 1))
            bar = "#" * filled + "-" * (width - filled)
            click.echo(f"\r{guide} guide {stage:>12s} [{bar}] {done}/{total}".ljust(72),
                       err=True, nl=False)

    if not resume:
        checkpoint.clear()
    result = run_sweep(config, train=train, elevation=elevation, model=model, n_jobs=n_jobs,
                       progress=progress, checkpoint=checkpoint)
    if show:
        click.echo("\r" + " " * 72 + "\r", err=True, nl=False)
    model_name = "both" if len(result.models) > 1 else result.models[0]
    meta = file_metadata(model_name, config.source_text, UNITS)
    write_table(result.loadmap, out / "loadmap.parquet", meta)
    for name, frame in result.guides.items():
        write_table(frame, out / f"{name}.parquet", meta)
    write_table(result.attitudes, out / "attitudes.parquet", meta)
    write_table(result.branches, out / "branches.parquet", meta)
    write_json(result.summary, out / "summary.json")
    checkpoint.clear()
    click.echo(_sweep_summary(result.summary, out))
    if with_plots:
        _draw(out, (), n_jobs, report=True)
    if result.summary["failed_cells"]:
        sys.exit(1)


def _sweep_summary(summary, out) -> str:
    grid = summary["grid"]
    solves = summary["attitude_solves"]
    heading = (f"grid: {grid['train']} train x {grid['elevation']} elevation = "
               f"{grid['cells']} cells ({solves['lower']} + {solves['upper']} attitude solves); "
               f"model {', '.join(summary['models'])}")
    lines = [heading,
             f"wall time: {summary['wall_time_s']:.2f} s (solve and combine)"]
    for key in ("max", "min"):
        extreme = summary.get(f"{key}_total_load")
        if extreme:
            lines.append(f"{key} total load: {extreme['load_N']:.4f} N at train "
                         f"{extreme['train_deg']:g} deg, elevation {extreme['elevation_deg']:g} deg")
    bistable = summary["bistable_angles"]
    lines.append(f"angles with more than one minimum: lower {bistable['lower']}, "
                 f"upper {bistable['upper']}")
    weak = summary.get("weakly_supported_angles", {})
    if any(weak.values()):
        lines.append("WEAKLY SUPPORTED lowest minima (few starts reached them, or the coarse "
                     "and direct searches disagree): " + ", ".join(
                         f"{name} {len(angles)}" for name, angles in weak.items() if angles)
                     + " angles (search_weak in the guide tables)")
    for name, ranges in summary.get("bistable_ranges", {}).items():
        text = ", ".join(f"{a:g}..{b:g}" for a, b in ranges) or "none"
        lines.append(f"{name} guide bistable (more than one minimum) over [deg]: {text}")
    folds = summary.get("folds", [])
    lines.append(f"folds (a branch ends, the guide snaps): {len(folds)}")
    for fold in folds:
        lands = fold["lands_on_branch_id"]
        jump = ("" if fold["load_jump_N"] is None else
                f", releases {fold['energy_released_J']:.4g} J, load jumps "
                f"{fold['load_jump_N']:+.3f} N")
        lines.append(f"  {fold['guide']} guide at {fold['angle_deg']:.3f} deg moving "
                     f"{fold['moving']}: branch {fold['branch_id']} ends, lands on "
                     f"{'branch ' + str(lands) if lands is not None else 'an unknown minimum'}"
                     f"{jump}")
    lines.append(f"failed cells: {summary['failed_cells']}")
    for failure in summary["failed_points"][:20]:
        lines.append(f"  {failure['guide']} guide at {failure['angle_deg']:g} deg: "
                     f"{failure['message']}")
    if len(summary["failed_points"]) > 20:
        lines.append(f"  ... {len(summary['failed_points']) - 20} more in summary.json")
    lines.append(f"wrote {out}/: loadmap.parquet lower.parquet upper.parquet attitudes.parquet "
                 "branches.parquet summary.json")
    return "\n".join(lines)


def _directions(ctx, param, values):
    """``--at TRAIN,ELEV`` values as (train, elevation) [deg] pairs."""
    out = []
    for value in values:
        try:
            train, elev = (float(v) for v in value.split(","))
        except ValueError:
            raise click.BadParameter(f"must be TRAIN,ELEV in deg, e.g. 45,30; got {value!r}",
                                     param_hint="--at") from None
        if not (np.isfinite(train) and np.isfinite(elev)):
            raise click.BadParameter(f"angles must be finite, got {value!r}", param_hint="--at")
        out.append((train, elev))
    return out


def _draw(directory, at, n_jobs, report):
    """Draw DIR/plots/ (and DIR/report.html): the ``plot`` and ``report`` commands."""
    from .plots import make_plots
    from .report import write_report
    try:
        if report:
            path = write_report(directory, at=at, n_jobs=n_jobs)
            click.echo(f"wrote {directory}/plots/ and {path}")
        else:
            written = make_plots(directory, at=at, n_jobs=n_jobs)
            click.echo(f"wrote {directory}/plots/: " + " ".join(p.name for p in written))
    except FileNotFoundError as err:
        raise click.UsageError(str(err)) from None


dir_argument = click.argument("directory", metavar="DIR",
                              type=click.Path(exists=True, file_okay=False))
at_option = click.option("--at", "at", multiple=True, metavar="TRAIN,ELEV",
                         callback=_directions, help="Also draw the guides' attitude at this "
                         "direction [deg] (repeatable; --at=-30,10 for a negative train).")


@main.command()
@dir_argument
@at_option
@jobs_option
def plot(directory, at, jobs):
    """Draw the pictures of a sweep into DIR/plots/ (no re-solve), or of a study (DIR with
    study.parquet): DIR/study-max_total_load_N.png."""
    if (Path(directory) / "study.parquet").exists() and not at:
        from .study import StudyError, plot_study
        try:
            written = plot_study(directory)
        except StudyError as err:
            raise click.UsageError(str(err)) from None
        click.echo("wrote " + " ".join(str(p) for p in written))
        return
    _draw(Path(directory), at, _jobs(jobs), report=False)


@main.command()
@dir_argument
@at_option
@jobs_option
def report(directory, at, jobs):
    """Write DIR/report.html: one self-contained file for a design review."""
    _draw(Path(directory), at, _jobs(jobs), report=True)


def _waypoints(value, option):
    if value is None:
        return None
    try:
        points = [float(part) for part in value.split(":")]
    except ValueError:
        raise click.BadParameter(f"expected waypoints A:B[:C...] in degrees, got {value!r}",
                                 param_hint=option) from None
    if not all(np.isfinite(points)):
        raise click.BadParameter("waypoints must be finite", param_hint=option)
    return points


@main.command()
@config_option
@click.option("--train", "train_points", default=None, metavar="A:B[:C...]",
              help="Train waypoints [deg] of a straight slew (A alone: held).")
@click.option("--elev", "elev_points", default=None, metavar="C:D[:E...]",
              help="Elevation waypoints [deg] of a straight slew (C alone: held).")
@click.option("--steps", type=int, default=181, show_default=True,
              help="Points per slew leg, both ends included.")
@click.option("--trajectory", type=click.Path(exists=True, dir_okay=False), default=None,
              help="CSV with columns time_s, train_deg, elevation_deg instead of a slew.")
@click.option("-o", "--output", type=click.Path(dir_okay=False), default="path.parquet",
              show_default=True, help="Output table (.parquet or .csv).")
@model_option
@jobs_option
def path(config_path, train_points, elev_points, steps, trajectory, output, model, jobs):
    """Loads along a slew, each guide following its branch and snapping at folds."""
    import pandas as pd

    from .io import file_metadata, write_table
    from .path import run_path, slew
    from .sweep import UNITS
    if Path(output).suffix.lower() not in (".parquet", ".csv"):
        raise click.BadParameter("must end in .parquet or .csv", param_hint="--output")
    if trajectory is not None:
        if train_points is not None or elev_points is not None:
            raise click.UsageError("give either --trajectory or --train/--elev, not both")
        try:
            points = pd.read_csv(trajectory)
        except (OSError, ValueError, pd.errors.ParserError) as err:
            raise click.BadParameter(f"cannot read CSV: {err}", param_hint="--trajectory") \
                from None
        missing = {"time_s", "train_deg", "elevation_deg"} - set(points.columns)
        if missing:
            raise click.BadParameter(f"missing columns: {', '.join(sorted(missing))}",
                                     param_hint="--trajectory")
        try:
            points = points[["time_s", "train_deg", "elevation_deg"]].astype(float)
        except ValueError:
            raise click.BadParameter("time_s, train_deg, elevation_deg must be numbers",
                                     param_hint="--trajectory") from None
        if len(points) < 1 or not np.isfinite(points.to_numpy()).all():
            raise click.BadParameter("needs at least one row of finite numbers",
                                     param_hint="--trajectory")
    else:
        if train_points is None or elev_points is None:
            raise click.UsageError("give --train and --elev waypoints, or --trajectory")
        if steps < 2:
            raise click.BadParameter(f"must be >= 2, got {steps}", param_hint="--steps")
        legs_train = _waypoints(train_points, "--train")
        legs_elev = _waypoints(elev_points, "--elev")
        if len(legs_train) > 1 and len(legs_elev) > 1 and len(legs_train) != len(legs_elev):
            raise click.BadParameter("needs as many waypoints as --train (or just one)",
                                     param_hint="--elev")
        points = slew(legs_train, legs_elev, steps)
    config = _load(config_path)
    table = run_path(config, points, model=model, n_jobs=_jobs(jobs))
    model_name = "both" if model == "both" else (model or config.load_model)
    write_table(table, output, file_metadata(model_name, config.source_text, UNITS))
    snaps = table[table["snap"]]
    click.echo(f"{len(table)} points; snaps at {len(snaps)}; wrote {output}")
    for row in snaps.itertuples():
        which = [g for g in ("lower", "upper") if getattr(row, f"{g}_snap")]
        click.echo(f"  snap ({', '.join(which)} guide) reaching train {row.train_deg:g} deg, "
                   f"elevation {row.elevation_deg:g} deg: total load {row.total_load_N:.3f} N")
    if not table["ok"].all():
        click.echo(f"failed points: {(~table['ok']).sum()}", err=True)
        sys.exit(1)


@main.command()
@click.argument("config_path", metavar="CONFIG", type=click.Path(dir_okay=False))
def validate(config_path):
    """Check a config and the reach of each guide before a long run."""
    from .reach import reach_report
    config = _load(config_path)
    report = reach_report(config)
    click.echo(f"config {config_path}: valid")
    for row in report:
        click.echo(
            f"{row['guide']} guide: {row['pieces']} pieces x {row['piece_length_m']:g} m, "
            f"straight length {row['length_m']:.4f} m; moves with {row['moves_with']} over "
            f"{row['angle_min_deg']:g}..{row['angle_max_deg']:g} deg; end-to-end distance "
            f"{row['distance_min_m']:.4f}..{row['distance_max_m']:.4f} m; available "
            f"{row['available_m']:.4f} m ({row['slide_note']}): "
            + ("reachable" if row["reachable"] else
               f"UNREACHABLE at {row['worst_angle_deg']:g} deg (needs "
               f"{row['distance_max_m']:.4f} m)"))
    from .mount import problems
    from .resolution import envelope_warnings
    for name, problem in problems(config).items():
        for text in envelope_warnings(problem):
            click.echo(f"warning: {name} guide: {text}; results outside the tested envelope "
                       "are less certain (see search_support)")
    if not all(row["reachable"] for row in report):
        sys.exit(1)


@main.command()
@click.argument("config_path", metavar="CONFIG", type=click.Path(dir_okay=False))
@click.option("--vary", "varies", multiple=True, required=True, metavar="FIELD=VALUES",
              help="Config field (dotted path, e.g. chain.speed) and its values, "
              "START:STOP:STEP or a comma list. Several: their Cartesian product.")
@click.option("--sample", type=int, default=None, metavar="N",
              help="Latin hypercube of N variants over the --vary ranges instead.")
@click.option("--seed", type=int, default=None, help="Seed of --sample (default 0).")
@click.option("-o", "--output", "output_dir", type=click.Path(file_okay=False),
              default="feedload-study", show_default=True, help="Output directory.")
@click.option("--backend", type=click.Choice(["loky", "dask"]), default=None,
              help="joblib backend: loky (local cores, default) or dask.")
@click.option("--scheduler", default=None, metavar="ADDRESS",
              help="dask scheduler, e.g. tcp://host:8786 (implies --backend dask); "
              "without it dask starts a LocalCluster of --jobs workers.")
@click.option("--jobs", "-j", type=int, default=None,
              help="Workers (default: every core; with --scheduler every worker thread).")
@click.option("--unit", type=click.Choice(["auto", "variant", "sweep"]), default="auto",
              show_default=True, help="Work unit: a variant, or one sweep's solver work "
              "spread over the workers; auto: variant when enough are pending.")
@train_range_option
@elev_range_option
@model_option
@click.option("--summary-only", is_flag=True, help="Keep only study.parquet, not the maps.")
@click.option("--resume", is_flag=True, help="Keep finished variants, run the others.")
@click.option("--overwrite", is_flag=True, help="Delete an earlier study in DIR first.")
@click.option("--quiet", "-q", is_flag=True, help="No line per finished variant.")
def study(config_path, varies, sample, seed, output_dir, backend, scheduler, jobs, unit,
          train_range, elev_range, model, summary_only, resume, overwrite, quiet):
    """Run a sweep per variant of CONFIG and tabulate the envelope (DIR/study.parquet)."""
    from . import study as studies
    train = _range(train_range, "--train")
    elevation = _range(elev_range, "--elev")
    if seed is not None and sample is None:
        raise click.BadParameter("needs --sample", param_hint="--seed")
    if resume and overwrite:
        raise click.UsageError("--resume and --overwrite exclude each other")
    config = _load(config_path)
    try:
        plan = studies.plan_study(config, list(varies), sample=sample, seed=seed, train=train,
                                  elevation=elevation, model=model)
    except ConfigError as err:
        raise click.BadParameter(err.message, param_hint=err.field) from None
    axes = [(train or config.grid.train).count, (elevation or config.grid.elevation).count]
    design = plan.design if sample else " x ".join(f"{v.field} {len(v.values)}"
                                                  for v in plan.varies)
    click.echo(f"study: {len(plan.variants)} variant{'s' * (len(plan.variants) != 1)} "
               f"({design}) of {config.source_path}; grid {axes[0]} train x {axes[1]} "
               f"elevation; model {plan.model_name()}")
    if plan.invalid:
        click.echo(f"skipped {len(plan.invalid)} invalid variant"
                   f"{'s' * (len(plan.invalid) != 1)}:")
        for variant in plan.invalid:
            click.echo(f"  {variant.id}  {studies.values_text(variant.values)}: "
                       f"{variant.reason}")
    try:
        outcome = studies.run_study(
            plan, output_dir, backend=backend or ("dask" if scheduler else "loky"),
            scheduler=scheduler, n_jobs=jobs, unit=unit, summary_only=summary_only,
            resume=resume, overwrite=overwrite, echo=None if quiet else click.echo)
    except studies.StudyError as err:
        raise click.UsageError(str(err)) from None
    if len(outcome.table):
        click.echo(studies.format_table(plan, outcome.table))
        count = len(outcome.table)
        click.echo(f"wrote {outcome.path}: {count} variant{'s' * (count != 1)} "
                   f"({len(outcome.ran)} run now, {len(outcome.reused)} from an earlier run)")
    if outcome.errors:
        click.echo(f"{len(outcome.errors)} variant{'s' * (len(outcome.errors) != 1)} raised an "
                   "error and are not in study.parquet (--resume retries them): "
                   + ", ".join(outcome.errors))
        sys.exit(1)
    if int(outcome.table["failed_cells"].sum()):
        sys.exit(1)


if __name__ == "__main__":  # pragma: no cover
    main()
