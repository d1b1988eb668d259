"""``feedload sweep``: the train x elevation grid into a sweep directory."""

from __future__ import annotations

import sys

import click

from feedload.cli.common import (
    check_grid,
    check_model,
    load_or_usage_error,
    warn_outside_grid,
    warn_slips,
)
from feedload.cli.group import main
from feedload.cli.options import (
    cache_option,
    config_input,
    elev_range_option,
    jobs_option,
    log_json_option,
    model_option,
    parse_grid_range,
    parse_jobs,
    quiet_option,
    train_range_option,
)
from feedload.cli.plot import draw
from feedload.cli.progress import Progress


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
    from feedload.io import Checkpoint, outdir
    from feedload.io.sweepdir import SWEEP_FILES
    from feedload.mount import check_train_independent_upper
    train = parse_grid_range(train_range, "--train")
    elevation = parse_grid_range(elev_range, "--elev")
    workers = parse_jobs(jobs)
    config = load_or_usage_error(config_path)
    check_model(config, model, config_path)
    check_grid(config, train, elevation, model)
    check_train_independent_upper(config, "a sweep")  # before the output directory
    warn_outside_grid(config, "grid override:", train.values() if train else (),
                       elevation.values() if elevation else ())
    warn_slips(config, {axis: (value, f"--{option}") for axis, value, option in
                        (("train", train, "train"), ("elevation", elevation, "elev")) if value})
    out = outdir.check_not_a_file(output_dir)
    progress = Progress("sweep", parts=2, quiet=quiet, log_json=log_json)
    with outdir.claim(out, notify=lambda line: click.echo(line, err=True)):
        checkpoint = Checkpoint(out)
        outdir.check_existing(out, [n for n in SWEEP_FILES if (out / n).exists()],
                              resume=resume, overwrite=overwrite,
                              resumable=checkpoint.exists())
        result = _sweep_into(out, checkpoint, config, progress, resume, train=train,
                             elevation=elevation, model=model, workers=workers)
    for line in checkpoint.ignored:
        click.echo(f"note: {line}", err=True)
    click.echo(_sweep_summary(result.summary, out))
    for name in _written(result.summary):
        progress.wrote(out / name)
    progress.result(result.summary)
    if with_plots:
        draw(out, (), workers, report=True, quiet=quiet, log_json=log_json)
    if result.summary["failed_cells"]:
        sys.exit(1)


def _sweep_into(out, checkpoint, config, progress, resume, **options):
    """Solve (keeping each guide's solve in the checkpoint) and write the set; on a
    failed write the checkpoint stays for ``--resume``."""
    from feedload.errors import OutputError
    from feedload.io.sweepdir import write_sweep
    from feedload.workflows.sweep import run_sweep
    if not resume:
        checkpoint.clear()
    try:
        checkpoint.start({"config": config.canonical_text})
        with progress:  # its "done" line once the set is written, not before
            result = run_sweep(config, progress=progress.sweep(), checkpoint=checkpoint,
                               **options)
            write_sweep(out, result)
    except OutputError as err:
        raise OutputError(f"{err}; once it can be written, the same command with --resume "
                          "reuses the finished solves") from None
    checkpoint.clear()
    return result


def _written(summary) -> list:
    """The files of a sweep's set, as written (the witness slew only when there is one)."""
    from feedload.io.sweepdir import SWEEP_FILES, WITNESS
    witness = (summary.get("envelope") or {}).get("witness_slew", {}).get("points")
    return list(SWEEP_FILES) + ([WITNESS] if witness else [])


def _sweep_summary(summary, out) -> str:
    grid = summary["grid"]
    solves = summary["attitude_solves"]
    heading = (f"grid: {grid['train']} train x {grid['elevation']} elevation = "
               f"{grid['cells']} cells ({solves['lower']} + {solves['upper']} attitude solves); "
               f"model {', '.join(summary['models'])}")
    lines = _design_lines(summary) + _slack_lines(summary) + [
        heading, f"wall time: {summary['wall_time_s']:.2f} s (solve and combine)"]
    extremes = summary.get("load_extremes") or {}
    for model in summary["models"]:
        for key in ("max", "min"):
            extreme = extremes.get(model, {}).get(key)
            if extreme:
                lines.append(f"lowest-branch {key} total load ({model}; not the design value): "
                             f"{extreme['load_N']:.4f} N at train {extreme['train_deg']:g} deg, "
                             f"elevation {extreme['elevation_deg']:g} deg")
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
    edges = sum(bool(fold.get("reach_edge")) for fold in folds)
    lines.append(f"folds (a branch ends, the guide snaps): {len(folds) - stalled - edges}"
                 + (f"; branches that end at the edge of the reach: {edges}" if edges else "")
                 + (f"; continuations that stalled (not folds): {stalled}" if stalled else ""))
    for fold in folds:
        if fold.get("stalled") or fold.get("reach_edge"):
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
    lines += _fitting_lines(summary)
    lines.append(f"failed cells: {summary['failed_cells']}")
    for failure in summary["failed_points"][:20]:
        lines.append(f"  {failure['guide']} guide at {failure['angle_deg']:g} deg: "
                     f"{failure['message']}")
    if len(summary["failed_points"]) > 20:
        lines.append(f"  ... {len(summary['failed_points']) - 20} more in summary.json")
    lines += [f"wrote {out / name}" for name in _written(summary)]
    return "\n".join(lines)


def _design_lines(summary) -> list:
    """The design value first: the headline model's, then each other model's."""
    from feedload.loadmap import design_headline
    design = summary["design_load"]
    lines = [design_headline(design)]
    for model, figures in (design.get("models") or {}).items():
        if model != design["model"] and not figures and design.get("available"):
            lines.append(f"design value ({model}): NOT AVAILABLE (no cell has one"
                         + ("; at every solved cell the belt goes slack on every reachable "
                            "pair" if ((summary.get("slack") or {}).get(model) or {}).get(
                                "envelope_count") else "") + ")")
        if model != design["model"] and figures:
            branches = figures["branches"]
            lines.append(f"design value ({model}): {figures['load_N']:.4f} N at train "
                         f"{figures['train_deg']:g} deg, elevation "
                         f"{figures['elevation_deg']:g} deg (lower branch "
                         f"{branches['lower']}, upper branch {branches['upper']})")
    return lines


def _slack_lines(summary) -> list:
    """Where the belt goes slack (capstan model), beside the design value: those cells'
    tension is not a load. Nothing for the paper model, which has no tension."""
    from feedload.loadmap import slack_text
    lines = []
    for model, record in (summary.get("slack") or {}).items():
        line = slack_text(record)
        if line:
            lines.append(line)
        if record and record.get("envelope_count"):
            lines.append(f"  on some pair of reachable branches the belt goes slack at "
                         f"{record['envelope_count']} cells: their design value ({model}) "
                         "is the largest tension over the taut pairs only, or none")
    return lines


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
            lines.append(f"envelope ({model}) above the lowest-branch map at "
                         f"{figures['cells_above_lowest']} cells" + (f", by up to {excess['excess_N']:.4f} N at train "
                                    f"{excess['train_deg']:g} deg, elevation "
                                    f"{excess['elevation_deg']:g} deg" if excess else "")
                         + f"; below it (lowest branch unreachable) at "
                           f"{figures['cells_below_lowest']} cells")
    return lines


def _fitting_lines(summary) -> list:
    """Per guide, the largest force and moment on each fitting and the tightest bend (over
    the reachable branches), and the cells that bend tighter than min_bend_radius."""
    lines = []
    bends = summary.get("bend_radius") or {}
    for name, guide in (summary.get("fitting_reactions") or {}).items():
        parts = []
        for fitting in ("start", "end"):
            record = guide.get(fitting) or {}
            if record.get("max_force_N") is not None:
                parts.append(f"{fitting} fitting |F| {record['max_force_N']:.4g} N "
                             f"({guide['axis']} "
                             f"{record['max_force_at_angle_deg']:g} deg), |M| "
                             f"{record['max_moment_Nm']:.4g} N m ({guide['axis']} "
                             f"{record['max_moment_at_angle_deg']:g} deg)")
        bend = bends.get(name) or {}
        if bend.get("min_radius_m") is not None:
            parts.append(f"tightest bend {bend['min_radius_m']:.4g} m ({guide['axis']} "
                         f"{bend['at_angle_deg']:g} deg, piece {bend['piece']})"
                         + ("" if bend.get("min_bend_radius_limit_m") is None else
                            f", {bend['angles_below_limit']} angles under min_bend_radius "
                            f"{bend['min_bend_radius_limit_m']:g} m"))
        over = ("the reachable branches" if guide.get("over", "").startswith("every minimum")
                else "the lowest minima")
        if parts:
            lines.append(f"{name} guide, largest over {over}: " + "; ".join(parts))
    if bends.get("cells_below_limit") is not None:
        lines.append(f"cells bending tighter than min_bend_radius: {bends['cells_below_limit']}")
    return lines
