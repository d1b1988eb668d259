"""``feedload point``: one firing direction."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import click

from feedload import __version__, arguments
from feedload.cli.common import (
    check_model,
    load_or_usage_error,
    refuse_existing,
    warn_outside_grid,
    warn_slips,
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
    quiet_option,
)
from feedload.cli.progress import Progress
from feedload.text import format_value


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
              metavar="FILE.png", help="Draw both guides' attitudes in 3D (ship frame) as "
              "PNG; a heavy guide's shape without its weight is drawn dashed beside it.")
@overwrite_option
@jobs_option
@cache_option
@quiet_option
@log_json_option
def point(config_path, train, elev, model, as_json, attitude, plot_path, jobs, overwrite=False,
          quiet=False, log_json=False):
    """Solve and explain one firing direction (CONFIG: default the packaged example)."""
    from feedload.io import point_json
    from feedload.workflows.point import solve_guides, solve_point
    train, elev = checked(arguments.angle, train, "--train"), checked(arguments.angle, elev,
                                                                     "--elev")
    if attitude is not None and Path(attitude).suffix.lower() not in (".parquet", ".csv"):
        raise click.BadParameter("must end in .parquet or .csv", param_hint="--attitude")
    if plot_path is not None and Path(plot_path).suffix.lower() != ".png":
        raise click.BadParameter("must end in .png", param_hint="--plot")
    refuse_existing(attitude, "--attitude", overwrite)
    refuse_existing(plot_path, "--plot", overwrite)
    config = load_or_usage_error(config_path)
    check_model(config, model, config_path)
    warn_outside_grid(config, "--train/--elev:", [train], [elev])
    warn_slips(config, fitted_on_grid=False)  # point solves at the assembly angle itself
    from feedload.io import check_writable
    for target, option in ((attitude, "--attitude"), (plot_path, "--plot")):
        if target is not None:
            check_writable(target, option)  # now, not after the solve
    with Progress("point", parts=2, quiet=quiet, log_json=log_json) as progress:
        guides = solve_guides(config, train, elev, workers=parse_jobs(jobs),
                              progress=progress.sweep())
        solved = {name: (guide.problem, guide.solution) for name, guide in guides.items()}
        result = point_json(solve_point(config, train, elev, model=model, solved=solved))
        from feedload.mount import models_for
        from feedload.workflows.envelope import direction_reach, point_envelope
        result["envelope"] = point_envelope(
            config, result, solved, direction_reach(config, train, elev, guides=guides),
            models_for(config, model))
    if as_json:  # the answer first: a file that then fails to write does not lose it
        click.echo(json.dumps(result, indent=2))
    else:
        click.echo(_point_report(config, result))
    progress.result(result)
    if attitude is not None:
        _write_point_attitude(config, solved, result, attitude)
        wrote(progress, attitude, err=as_json)
    if plot_path is not None:
        from feedload.viz.attitude import plot_attitude
        from feedload.workflows.attitude import point_attitude, unweighted_shapes
        drawn = point_attitude(train, elev, solved, result)
        plot_attitude(config, train, elev, drawn.shapes, plot_path, loads=drawn.loads,
                      stops=drawn.stops,
                      unweighted=unweighted_shapes(config, train, elev, parse_jobs(jobs)))
        wrote(progress, plot_path, err=as_json)
    if not result["ok"]:
        sys.exit(1)


def _write_point_attitude(config, solved, result, path):
    import pandas as pd

    from feedload.io import file_metadata, write_table
    from feedload.workflows.sweep import attitude_frame
    frames = [attitude_frame(problem, [solution]) for problem, solution in solved.values()]
    write_table(pd.concat(frames, ignore_index=True), path,
                file_metadata(result["model"], config.canonical_text), table="attitudes")


def _tie(record):
    """``record`` with a round-off energy gap (two equal minima, e.g. mirror images) as a tie."""
    from feedload.reading import TIE_GAP_J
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
        ("end reaction force [N]", "reaction_force_N", ""),
        ("end reaction moment [N m]", "reaction_moment_Nm", ""),
        ("start reaction force [N]", "start_reaction_force_N", ""),
        ("start reaction moment [N m]", "start_reaction_moment_Nm", ""),
        ("smallest bend radius [m]", "min_bend_radius_m", ".4g"),
        ("  at piece", "min_bend_piece", "d"),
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
        lines.append(f"{label:28s}{format_value(lower.get(key), spec):>30s}"
                     f"{format_value(upper.get(key), spec):>30s}")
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
    lines += ["", ("reaction: force and moment that the guide puts on its end fitting (moment "
                   "about the end piece's centre)"),
              "  and on its start fitting (about the start piece's centre);",
              "  lower guide in the ship frame, upper in the turret frame.",
              "", f"F0 = rho v^2        {result['F0_N']:12.4f} N",
              f"F1 = F0 + F_f       {result['F1_N']:12.4f} N"]
    if "paper_total_load_N" in result:
        lines.append(f"total load (paper)  {result['paper_total_load_N']:12.4f} N  "
                     "= lower load + upper load")
    if "tension_N" in result:
        lines.append(f"total load (capstan){result['tension_N']:12.4f} N  "
                     "= belt tension at the automat" + ("  SLACK BELT: not a load" if result["slack"] else ""))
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
        lines += _point_bend_lines(name, result[name])
    if envelope.get("paper_total_load_N") is not None:
        lines.append(f"  worst reachable total (paper)   {envelope['paper_total_load_N']:12.4f} N")
    if envelope.get("tension_N") is not None:
        lines.append(f"  worst reachable total (capstan) {envelope['tension_N']:12.4f} N"
                     + ("  (over the taut pairs only)" if envelope.get("slack") else ""))
    if envelope.get("slack"):
        lines.append("  SLACK BELT on some pair of reachable branches: a slack belt's "
                     "tension is not a load")
    for note in envelope["notes"]:
        lines.append(f"  note: {note}")
    return lines


def _point_bend_lines(name, record) -> list:
    """The bend check of one guide at the direction, when the config gives a limit."""
    limit = record.get("min_bend_radius_limit_m")
    if limit is None:
        return []
    radius = record.get("reachable_min_bend_radius_m")
    shown = ("straight" if radius is None else
             f"{radius:.4g} m (branch {record.get('reachable_min_bend_branch')}, piece "
             f"{record.get('reachable_min_bend_piece')})")
    verdict = ("BENDS TIGHTER than" if record.get("bend_too_tight") else "within")
    return [f"    tightest reachable bend {shown}: {verdict} min_bend_radius {limit:g} m"]
