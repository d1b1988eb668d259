"""``feedload`` command line: thin click commands that validate, call the library, print."""

from __future__ import annotations

import functools
import json
import re
import sys
from pathlib import Path

import click
import numpy as np

from . import __version__
from .config import (
    ConfigError,
    check_load_model,
    example_config_path,
    load_config,
    parse_range,
)
from .progress import Progress

JOBS_HELP = ("Workers: threads that share the solver's work (default or -1: every core this "
             "process may use; more is capped to it, with a notice). Results do not depend on it.")
#: commands that keep their finished work and continue it with --resume
RESUMABLE = ("sweep", "study")
INTERRUPTED = 130   # exit status of a run stopped by Ctrl-C (128 + SIGINT)

#: printed once, on stderr, when numba compiles feedload's kernels (no warm cache)
COMPILE_NOTICE = "compiling kernels, once (about a minute) ..."


def _compile_notice_listener():
    """A numba event listener that prints COMPILE_NOTICE at the first compile of a feedload
    kernel: numba fires 'numba:compile' only on a real compile, never on a cache load."""
    import threading

    from numba.core import event

    class Notice(event.Listener):
        def __init__(self):
            self.lock = threading.Lock()
            self.shown = False

        def on_start(self, ev):
            dispatcher = (ev.data or {}).get("dispatcher")
            module = getattr(getattr(dispatcher, "py_func", None), "__module__", "") or ""
            if not module.startswith("feedload"):
                return
            with self.lock:
                if not self.shown:
                    self.shown = True
                    click.echo(COMPILE_NOTICE, err=True)

        def on_end(self, ev):
            pass

    return Notice()


_NOTICE = None   # the compile-notice listener, registered once per process


def _register_compile_notice(_module=None):
    global _NOTICE
    if _NOTICE is None:
        from numba.core import event
        _NOTICE = _compile_notice_listener()
        event.register("numba:compile", _NOTICE)


class _AfterImport:
    """A ``sys.meta_path`` finder that calls ``callback(module)`` once ``name`` is imported,
    so that a command that never needs numba (a cache hit) never imports it."""

    def __init__(self, name, callback):
        self.name, self.callback = name, callback

    def find_spec(self, fullname, path=None, target=None):
        if fullname != self.name:
            return None
        import importlib.machinery
        sys.meta_path.remove(self)
        spec = importlib.machinery.PathFinder.find_spec(fullname, path)
        if spec is None or spec.loader is None:
            return spec
        loader, callback = spec.loader, self.callback

        class Loader:
            def create_module(self, spec):
                return loader.create_module(spec)

            def exec_module(self, module):
                loader.exec_module(module)
                callback(module)

        spec.loader = Loader()
        return spec


def _compile_notice_when_numba_loads():
    """Register the compile notice now if numba is loaded, else as soon as it is."""
    if "numba" in sys.modules:
        _register_compile_notice()
    elif not any(isinstance(f, _AfterImport) for f in sys.meta_path):
        sys.meta_path.insert(0, _AfterImport("numba", _register_compile_notice))


def available_cores() -> int:
    """Cores this process may run on (its CPU affinity where the OS has one)."""
    import os
    try:
        return len(os.sched_getaffinity(0)) or 1
    except AttributeError:  # no affinity on this OS
        return os.cpu_count() or 1


def _load(path) -> object:
    try:
        return load_config(path if path is not None else example_config_path())
    except ConfigError as err:
        raise click.UsageError(f"config {path or 'example'}: {err}") from None


def _warn(text):
    click.echo(f"warning: {text}", err=True)


def _warn_outside_grid(config, what, train=(), elevation=()):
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
            _warn(f"{what} {name} {shown} deg reaches outside the config's grid.{name} "
                  f"({axis.start:g}..{axis.stop:g} deg): minima are searched over "
                  f"{min(lo, axis.start):g}..{max(hi, axis.stop):g} deg instead, so results "
                  "may differ from the config's sweep")


def _check_grid(config, train, elevation, model):
    """Refuse, before any solve, a grid whose load map would not fit in memory."""
    from .mount import models_for
    from .sweep import grid_problem
    problem = grid_problem((train or config.grid.train).count,
                           (elevation or config.grid.elevation).count,
                           models_for(config, model))
    if problem:
        hint = "--train/--elev" if train or elevation else "grid.train/grid.elevation"
        raise click.BadParameter(problem, param_hint=hint)


def _check_model(config, model, path):
    """The load model fits the config (capstan: lower guide on train, upper on elevation)."""
    try:
        check_load_model(config, model)
    except ConfigError as err:
        raise click.UsageError(f"config {path or 'example'}: {err}"
                               + (f" (--model {model})" if model else "")) from None


def _range(value, option):
    if value is None:
        return None
    try:
        return parse_range(value, option)
    except ConfigError as err:
        raise click.BadParameter(err.message, param_hint=option) from None


def _jobs(value):
    """Worker count of ``--jobs``: None or -1 every core, capped at the cores (with a notice)."""
    cores = available_cores()
    if value is None or value == -1:
        return cores
    if value < 1:
        raise click.BadParameter(f"must be >= 1 (or -1 for every core), got {value}",
                                 param_hint="--jobs")
    if value > cores:
        click.echo(f"notice: --jobs {value} is more than the {cores} cores this process may "
                   f"use; using {cores}", err=True)
        return cores
    return value


def _one_config(positional, option, required):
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
            return function(*args, config_path=_one_config(config_arg, config_opt, required),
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
model_option = click.option("--model", type=click.Choice(["paper", "capstan", "both"]),
                            default=None, help="Load model (default: the config's load_model).")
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


def _no_cache(ctx, param, value):
    """--no-cache: FEEDLOAD_NO_CACHE=1 (read by feedload.cache, inherited by study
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


cache_option = click.option("--no-cache", is_flag=True, expose_value=False, callback=_no_cache,
                            help="Solve afresh; neither read nor write the solve cache.")


class _Command(click.Command):
    """A command whose :class:`~feedload.errors.FeedloadError` or ``OSError`` becomes one
    ``Error:`` line and its exit code (2: with the command's usage), not a traceback."""

    def invoke(self, ctx):
        from .errors import FeedloadError, os_reason
        try:
            return super().invoke(ctx)
        except FeedloadError as err:
            if err.exit_code == 2:
                raise click.UsageError(str(err), ctx=ctx) from None
            raise _Failure(str(err), err.exit_code) from None
        except OSError as err:
            where = f"{err.filename}: " if getattr(err, "filename", None) else ""
            raise _Failure(f"{where}{os_reason(err)}", 1) from None


class _Failure(click.ClickException):
    """One ``Error:`` line and an exit code other than click's usage code 2."""

    def __init__(self, message, exit_code=1):
        super().__init__(message)
        self.exit_code = exit_code



class FeedloadGroup(click.Group):
    """click group whose errors are one line and whose Ctrl-C exits 130; every command is a
    :class:`_Command`."""

    command_class = _Command

    def main(self, args=None, prog_name=None, complete_var=None, standalone_mode=True, **extra):
        if not standalone_mode:
            return super().main(args, prog_name, complete_var, standalone_mode, **extra)
        argv = list(sys.argv[1:] if args is None else args)
        command = next((a for a in argv if a in self.commands), None)
        try:
            code = super().main(argv, prog_name or "feedload", complete_var,
                                standalone_mode=False, **extra)
        except click.ClickException as err:
            if type(err).__name__ == "NoArgsIsHelpError":   # bare `feedload`: the help
                click.echo(err.format_message())
                sys.exit(err.exit_code)
            message = re.sub(r"\s*\n\s*", " ", err.format_message().strip())  # one line
            click.echo(f"Error: {message}", err=True)
            sys.exit(err.exit_code)
        except (click.Abort, KeyboardInterrupt):
            hint = ("; run the same command with --resume to continue (finished work is kept)"
                    if command in RESUMABLE else "")
            click.echo(f"\nfeedload {command or ''}: interrupted{hint}".replace(" :", ":"),
                       err=True)
            sys.exit(INTERRUPTED)
        sys.exit(code if isinstance(code, int) else 0)


def _refuse_existing(path, option, overwrite):
    """A usage error when the output file ``path`` exists and --overwrite is not given."""
    if path is not None and Path(path).exists() and not overwrite:
        raise click.UsageError(f"{path} exists; pass --overwrite to replace it "
                               f"(or choose another {option})")


def _wrote(progress, path, err=False):
    """One line for a file written (stderr when stdout carries JSON)."""
    click.echo(f"wrote {path}", err=err)
    progress.wrote(path)


@click.group(cls=FeedloadGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="feedload")
def main():
    """Equilibrium attitude of a gun mount's flexible feed guides and the feed load."""
    _compile_notice_when_numba_loads()


@main.command()
@config_input(required=False)
@click.option("--train", type=float, required=True, metavar="DEG",
              help="Train angle [deg], one number.")
@click.option("--elev", type=float, required=True, metavar="DEG",
              help="Elevation angle [deg], one number.")
@model_option
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@click.option("--attitude", type=click.Path(dir_okay=False), default=None,
              metavar="FILE.parquet|FILE.csv",
              help="Write both guides' attitudes, one row per piece (.parquet or .csv).")
@click.option("--plot", "plot_path", type=click.Path(dir_okay=False), default=None,
              metavar="FILE.png", help="Draw both guides' attitudes in 3D (ship frame) as PNG.")
@overwrite_option
@jobs_option
@cache_option
@quiet_option
@log_json_option
def point(config_path, train, elev, model, as_json, attitude, plot_path, jobs, overwrite=False,
          quiet=False, log_json=False):
    """Solve and explain one firing direction (CONFIG: default the packaged example)."""
    from .io import point_json
    from .mount import solve_direction, solve_point
    if not (np.isfinite(train) and np.isfinite(elev)):
        raise click.BadParameter("angles must be finite", param_hint="--train/--elev")
    if attitude is not None and Path(attitude).suffix.lower() not in (".parquet", ".csv"):
        raise click.BadParameter("must end in .parquet or .csv", param_hint="--attitude")
    if plot_path is not None and Path(plot_path).suffix.lower() != ".png":
        raise click.BadParameter("must end in .png", param_hint="--plot")
    _refuse_existing(attitude, "--attitude", overwrite)
    _refuse_existing(plot_path, "--plot", overwrite)
    config = _load(config_path)
    _check_model(config, model, config_path)
    _warn_outside_grid(config, "--train/--elev:", [train], [elev])
    from .io import check_writable
    for target, option in ((attitude, "--attitude"), (plot_path, "--plot")):
        if target is not None:
            check_writable(target, option)  # now, not after the solve
    with Progress("point", parts=2, quiet=quiet, log_json=log_json) as progress:
        solved = solve_direction(config, train, elev, workers=_jobs(jobs),
                                 progress=progress.sweep())
        result = point_json(solve_point(config, train, elev, model=model, solved=solved))
        from .envelope import direction_reach, point_envelope
        from .mount import models_for
        result["envelope"] = point_envelope(
            config, result, solved, direction_reach(config, train, elev, workers=_jobs(jobs)),
            models_for(config, model))
    if as_json:  # the answer first: a file that then fails to write does not lose it
        click.echo(json.dumps(result, indent=2))
    else:
        click.echo(_point_report(config, result))
    progress.result(result)
    if attitude is not None:
        _write_point_attitude(config, solved, result, attitude)
        _wrote(progress, attitude, err=as_json)
    if plot_path is not None:
        from .plots import plot_point
        plot_point(config, train, elev, solved, result, plot_path)
        _wrote(progress, plot_path, err=as_json)
    if not result["ok"]:
        sys.exit(1)


def _write_point_attitude(config, solved, result, path):
    import pandas as pd

    from .io import file_metadata, write_table
    from .sweep import attitude_frame
    frames = [attitude_frame(problem, [solution]) for problem, solution in solved.values()]
    write_table(pd.concat(frames, ignore_index=True), path,
                file_metadata(result["model"], config.source_text), table="attitudes")


def _fmt(value, spec=".6g"):
    if value is None:
        return "-"
    if isinstance(value, str):
        return value
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(format(v, ".4g") for v in value) + "]"
    return format(value, spec)


def _tie(record):
    """``record`` with a round-off energy gap (two equal minima, e.g. mirror images) as a tie."""
    from .mount import TIE_GAP_J
    gap = record.get("energy_gap_J")
    if gap is not None and gap < TIE_GAP_J:
        return {**record, "energy_gap_J": "0 (tie)"}
    return record


def _point_report(config, result) -> str:
    lower, upper = _tie(result["lower"]), _tie(result["upper"])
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
                + ("" if b.get("reachable", True) else " (unreachable)")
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
    lines += _point_envelope_lines(result)
    return "\n".join(lines)


def _point_envelope_lines(result) -> list:
    envelope = result.get("envelope")
    if not envelope:
        return []
    assembly = envelope["assembly"]
    lines = ["", (f"design envelope (from the assembly at train {assembly['train_deg']:g} deg, "
                  f"elevation {assembly['elevation_deg']:g} deg; quasi-static snaps at folds):")]
    for name in ("lower", "upper"):
        minima = result[name].get("branches", [])
        reachable = [f"{b['load_N']:.5g} N" for b in minima if b.get("reachable")]
        lines.append(f"  {name} guide: {len(reachable)} of {len(minima)} minima here reachable"
                     + (f" (loads {', '.join(reachable)})" if reachable else ""))
    if envelope.get("paper_total_load_N") is not None:
        lines.append(f"  worst reachable total (paper)   {envelope['paper_total_load_N']:12.4f} N")
    if envelope.get("tension_N") is not None:
        lines.append(f"  worst reachable total (capstan) {envelope['tension_N']:12.4f} N")
    for note in envelope["notes"]:
        lines.append(f"  note: {note}")
    return lines


@main.command()
@config_input(required=True)
@click.option("-o", "--output", "output_dir", type=click.Path(file_okay=False),
              default="feedload-out", show_default=True, metavar="DIR", help="Output directory.")
@jobs_option
@cache_option
@train_range_option
@elev_range_option
@model_option
@click.option("--overwrite", is_flag=True, help="Replace the files of an earlier sweep in DIR.")
@click.option("--resume", is_flag=True,
              help="Continue a killed sweep in DIR, reusing the guides it had finished.")
@click.option("--plot", "--plots", "with_plots", is_flag=True,
              help="Also draw DIR/plots/*.png and write DIR/report.html (--plots: the same).")
@quiet_option
@log_json_option
def sweep(config_path, output_dir, jobs, train_range, elev_range, model, overwrite, resume, quiet,
          with_plots, log_json=False):
    """Solve the whole train x elevation grid of CONFIG and write Parquet load maps."""
    from . import outdir
    from .io import Checkpoint
    from .sweepdir import SWEEP_FILES
    train = _range(train_range, "--train")
    elevation = _range(elev_range, "--elev")
    workers = _jobs(jobs)
    config = _load(config_path)
    _check_model(config, model, config_path)
    _check_grid(config, train, elevation, model)
    _warn_outside_grid(config, "grid override:", train.values() if train else (),
                       elevation.values() if elevation else ())
    out = outdir.check_not_a_file(output_dir)
    progress = Progress("sweep", parts=2, quiet=quiet, log_json=log_json)
    with outdir.claim(out, notify=lambda line: click.echo(line, err=True)):
        checkpoint = Checkpoint(out)
        outdir.check_existing(out, [n for n in SWEEP_FILES if (out / n).exists()],
                              resume=resume, overwrite=overwrite,
                              resumable=checkpoint.exists())
        result = _sweep_into(out, checkpoint, config, progress, resume, train=train,
                             elevation=elevation, model=model, workers=workers)
    click.echo(_sweep_summary(result.summary, out))
    for name in _written(result.summary):
        progress.wrote(out / name)
    progress.result(result.summary)
    if with_plots:
        _draw(out, (), workers, report=True, quiet=quiet, log_json=log_json)
    if result.summary["failed_cells"]:
        sys.exit(1)


def _sweep_into(out, checkpoint, config, progress, resume, **options):
    """Solve (keeping each guide's solve in the checkpoint) and write the set; on a
    failed write the checkpoint stays for ``--resume``."""
    from .errors import OutputError
    from .sweep import run_metadata, run_sweep
    from .sweepdir import write_sweep
    if not resume:
        checkpoint.clear()
    try:
        checkpoint.start({"config": config.source_text})
        with progress:
            result = run_sweep(config, progress=progress.sweep(), checkpoint=checkpoint,
                               **options)
        result.summary.update(run_metadata(config, options["train"], options["elevation"]))
        write_sweep(out, result, config.source_text)
    except OutputError as err:
        raise OutputError(f"{err}; once it can be written, the same command with --resume "
                          "reuses the finished solves") from None
    checkpoint.clear()
    return result


def _written(summary) -> list:
    """The files of a sweep's set, as written (the witness slew only when there is one)."""
    from .sweepdir import SWEEP_FILES, WITNESS
    witness = (summary.get("envelope") or {}).get("witness_slew", {}).get("points")
    return list(SWEEP_FILES) + ([WITNESS] if witness else [])


def _sweep_summary(summary, out) -> str:
    grid = summary["grid"]
    solves = summary["attitude_solves"]
    heading = (f"grid: {grid['train']} train x {grid['elevation']} elevation = "
               f"{grid['cells']} cells ({solves['lower']} + {solves['upper']} attitude solves); "
               f"model {', '.join(summary['models'])}")
    lines = [heading,
             f"wall time: {summary['wall_time_s']:.2f} s (solve and combine)"]
    extremes = summary.get("load_extremes") or {}
    for model in summary["models"]:
        for key in ("max", "min"):
            extreme = extremes.get(model, {}).get(key)
            if extreme:
                lines.append(f"{key} total load ({model}): {extreme['load_N']:.4f} N at train "
                             f"{extreme['train_deg']:g} deg, elevation "
                             f"{extreme['elevation_deg']:g} deg")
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
    stalled = sum(bool(fold.get("stalled")) for fold in folds)
    lines.append(f"folds (a branch ends, the guide snaps): {len(folds) - stalled}"
                 + (f"; continuations that stalled (not folds): {stalled}" if stalled else ""))
    for fold in folds:
        if fold.get("stalled"):
            lines.append(f"  {fold['guide']} guide at {fold['angle_deg']:.3f} deg moving "
                         f"{fold['moving']}: branch {fold['branch_id']}: {fold['message']}")
            continue
        lands = fold["lands_on_branch_id"]
        jump = ("" if fold["load_jump_N"] is None else
                f", releases {fold['energy_released_J']:.4g} J, load jumps "
                f"{fold['load_jump_N']:+.3f} N")
        lines.append(f"  {fold['guide']} guide at {fold['angle_deg']:.3f} deg moving "
                     f"{fold['moving']}: branch {fold['branch_id']} ends, lands on "
                     f"{'branch ' + str(lands) if lands is not None else 'an unknown minimum'}"
                     f"{jump}")
    lines += _envelope_lines(summary.get("envelope"))
    lines.append(f"failed cells: {summary['failed_cells']}")
    for failure in summary["failed_points"][:20]:
        lines.append(f"  {failure['guide']} guide at {failure['angle_deg']:g} deg: "
                     f"{failure['message']}")
    if len(summary["failed_points"]) > 20:
        lines.append(f"  ... {len(summary['failed_points']) - 20} more in summary.json")
    lines += [f"wrote {out / name}" for name in _written(summary)]
    return "\n".join(lines)


def _envelope_lines(envelope) -> list:
    """The design envelope in the sweep summary: reachable branches, worst load, witness."""
    if not envelope:
        return []
    lines = []
    for name, guide in envelope["guides"].items():
        lines.append(f"{name} guide branches reachable from the assembly: "
                     f"{', '.join(map(str, guide['reachable_branches'])) or 'none'}; "
                     f"unreachable: {', '.join(map(str, guide['unreachable_stable_branches'])) or 'none'}")
        for text in guide["notes"] + guide["assumed"]:
            lines.append(f"  note: {text}")
    for model, figures in envelope["models"].items():
        worst = figures.get("max")
        if worst:
            lines.append(f"envelope max ({model}): {worst['load_N']:.4f} N at train "
                         f"{worst['train_deg']:g} deg, elevation {worst['elevation_deg']:g} deg "
                         f"(lower branch {worst['lower_branch']}, upper branch "
                         f"{worst['upper_branch']})")
        if "cells_above_lowest" in figures:
            excess = figures.get("max_excess")
            lines.append(f"envelope above the lowest-branch map at {figures['cells_above_lowest']} "
                         "cells" + (f", by up to {excess['excess_N']:.4f} N at train "
                                    f"{excess['train_deg']:g} deg, elevation "
                                    f"{excess['elevation_deg']:g} deg" if excess else "")
                         + f"; below it (lowest branch unreachable) at "
                           f"{figures['cells_below_lowest']} cells")
    return lines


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


def _draw(directory, at, workers, report, quiet=False, log_json=False, limit=None):
    """Draw DIR/plots/ (and DIR/report.html): the ``plot`` and ``report`` commands.

    Exits 1 when a guide failed at a direction asked for with ``--at`` (each reason printed).
    """
    from .plots import make_plots, read_sweep
    from .report import write_report
    command = "report" if report else "plot"
    progress = Progress(command, quiet=quiet, log_json=log_json)
    notes = []
    try:
        data = read_sweep(directory)
        if at and data.config is not None:
            _warn_outside_grid(data.config, "--at:", [a[0] for a in at], [a[1] for a in at])
        with progress:
            if report:
                written = write_report(directory, at=at, workers=workers, limit=limit,
                                       progress=progress.step, notes=notes)
            else:
                written = make_plots(directory, at=at, workers=workers, data=data,
                                     progress=progress.step, limit=limit, notes=notes)
    except FileNotFoundError as err:
        raise click.UsageError(str(err)) from None
    for path in written:
        _wrote(progress, path)
    progress.result({"written": [str(p) for p in written]})
    for train, elevation, guide, reason in notes:
        click.echo(f"attitude at train {train:g} deg, elevation {elevation:g} deg: {guide} "
                   f"guide failed: {reason}")
    asked = {(float(t), float(e)) for t, e in at}
    if any((train, elevation) in asked for train, elevation, _, _ in notes):
        sys.exit(1)


dir_argument = click.argument("directory", metavar="DIR",
                              type=click.Path(exists=True, file_okay=False))
at_option = click.option("--at", "at", multiple=True, metavar="TRAIN,ELEV",
                         callback=_directions, help="Also draw the guides' attitude at this "
                         "direction [deg] (repeatable; --at=-30,10 for a negative train).")
limit_option = click.option("--limit", type=float, default=None, metavar="N",
                            help="Design limit of the total load [N]: a dashed line on the "
                            "load map (or study plot); the report says pass or fail and lists "
                            "the cells above it.")


def _limit(value):
    if value is not None and not (np.isfinite(value) and value > 0):
        raise click.BadParameter(f"must be a load > 0 [N], got {value:g}", param_hint="--limit")
    return value


@main.command()
@dir_argument
@at_option
@limit_option
@jobs_option
@cache_option
@quiet_option
@log_json_option
def plot(directory, at, jobs, limit=None, quiet=False, log_json=False):
    """Draw the pictures of a sweep into DIR/plots/ (no re-solve), or of a study (DIR with
    study.parquet): DIR/study-max_total_load_N.png."""
    limit = _limit(limit)
    if (Path(directory) / "study.parquet").exists() and not at:
        from .study import StudyError, plot_study
        progress = Progress("plot", quiet=quiet, log_json=log_json)
        try:
            written = plot_study(directory, limit=limit)
        except StudyError as err:
            raise click.UsageError(str(err)) from None
        for path in written:
            _wrote(progress, path)
        progress.result({"written": [str(p) for p in written]})
        return
    _draw(Path(directory), at, _jobs(jobs), report=False, quiet=quiet, log_json=log_json,
          limit=limit)


@main.command()
@dir_argument
@at_option
@limit_option
@jobs_option
@cache_option
@quiet_option
@log_json_option
def report(directory, at, jobs, limit=None, quiet=False, log_json=False):
    """Write DIR/report.html: one self-contained file for a design review."""
    _draw(Path(directory), at, _jobs(jobs), report=True, quiet=quiet, log_json=log_json,
          limit=_limit(limit))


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

    from .io import file_metadata, write_table
    from .path import TrajectoryError, check_trajectory, run_path, slew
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
        legs_train = _waypoints(train_points, "--train-waypoints")
        legs_elev = _waypoints(elev_points, "--elev-waypoints")
        if len(legs_train) > 1 and len(legs_elev) > 1 and len(legs_train) != len(legs_elev):
            raise click.BadParameter("needs as many waypoints as --train-waypoints (or just "
                                     "one)", param_hint="--elev-waypoints")
        points = slew(legs_train, legs_elev, steps)
    _refuse_existing(output, "--output", overwrite)
    config = _load(config_path)
    _check_model(config, model, config_path)
    _warn_outside_grid(config, "path:", points["train_deg"], points["elevation_deg"])
    from .io import check_writable
    check_writable(output, "--output")  # now, not after the solve
    with Progress("path", parts=2, quiet=quiet, log_json=log_json) as progress:
        table = run_path(config, points, model=model, workers=_jobs(jobs),
                         progress=progress.batch)
    model_name = "both" if model == "both" else (model or config.load_model)
    write_table(table, output, file_metadata(model_name, config.source_text), table="path")
    snaps = table[table["snap"]]
    click.echo(f"{len(table)} points; snaps at {len(snaps)}")
    _wrote(progress, output)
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


@main.command()
@config_input(required=True)
def validate(config_path):
    """Check a config and the reach of each guide before a long run."""
    from .reach import reach_report
    config = _load(config_path)
    report = reach_report(config)
    click.echo(f"config {config_path}: valid")
    try:
        check_load_model(config, "capstan")
    except ConfigError as err:
        click.echo(f"capstan load model (--model capstan/both): not available: {err}")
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
    """Run a sweep per variant of CONFIG and tabulate the envelope (DIR/study.parquet)."""
    from . import study as studies
    train = _range(train_range, "--train")
    elevation = _range(elev_range, "--elev")
    if seed is not None and sample is None:
        raise click.BadParameter("needs --sample", param_hint="--seed")
    if resume and overwrite:
        raise click.UsageError("--resume and --overwrite exclude each other")
    config = _load(config_path)
    _check_model(config, model, config_path)
    _check_grid(config, train, elevation, model)
    _warn_outside_grid(config, "grid override:", train.values() if train else (),
                       elevation.values() if elevation else ())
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
    progress = Progress("study", quiet=quiet, log_json=log_json)
    try:
        with progress:
            outcome = studies.run_study(
                plan, output_dir, backend=backend or ("dask" if scheduler else "loky"),
                scheduler=scheduler, workers=jobs if scheduler else _jobs(jobs), unit=unit,
                summary_only=summary_only, resume=resume, overwrite=overwrite,
                echo=None if quiet or log_json else progress.echo,
                progress=lambda done, total: progress.step("variants", done, total))
    except studies.StudyError as err:
        raise click.UsageError(str(err)) from None
    if len(outcome.table):
        click.echo(studies.format_table(plan, outcome.table))
        count = len(outcome.table)
        click.echo(f"{count} variant{'s' * (count != 1)} ({len(outcome.ran)} run now, "
                   f"{len(outcome.reused)} from an earlier run)")
        _wrote(progress, outcome.path)
    progress.result({"variants": len(outcome.table), "ran": list(outcome.ran),
                     "reused": list(outcome.reused), "errors": dict(outcome.errors),
                     "output": str(outcome.path) if outcome.path else None})
    if outcome.errors:
        click.echo(f"{len(outcome.errors)} variant{'s' * (len(outcome.errors) != 1)} raised an "
                   "error and are not in study.parquet (--resume retries them): "
                   + ", ".join(outcome.errors))
        sys.exit(1)
    if int(outcome.table["failed_cells"].sum()):
        sys.exit(1)


if __name__ == "__main__":  # pragma: no cover
    main()


@main.group()
def cache():
    """The solve cache: every guide's branch set, kept so that it is solved once."""


@cache.command("info")
def cache_info():
    """Where the cache is, and how many entries it holds."""
    from .cache import BranchCache
    info = BranchCache().info()
    click.echo(f"{info['directory']}: {info['entries']} entries, "
               f"{info['bytes'] / 1e6:.3g} MB")


@cache.command("clear")
def cache_clear():
    """Remove every cache entry."""
    from .cache import BranchCache
    store = BranchCache()
    click.echo(f"removed {store.clear()} entries from {store.directory}")
