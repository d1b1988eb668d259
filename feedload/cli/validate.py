"""``feedload validate``: check a config before a long run, without solving for minima."""

from __future__ import annotations

import sys

import click

from feedload.cli.common import load_or_usage_error
from feedload.cli.group import main
from feedload.cli.options import config_input
from feedload.config import (
    ConfigError,
    check_load_model,
)


@main.command()
@config_input(required=True)
def validate(config_path):
    """Check a config and the reach of each guide before a long run."""
    from feedload.workflows.reach import (
        limit_reach,
        reach_report,
        sanity_warnings,
        search_envelope_warnings,
        weight_report,
    )
    config = load_or_usage_error(config_path)
    report = reach_report(config)
    limits = {check.guide: check for check in limit_reach(config)}
    click.echo(f"config {config_path}: valid")
    try:
        check_load_model(config, "capstan")
    except ConfigError as err:
        click.echo(f"capstan load model (--model capstan/both): not available: {err}")
    for row in report:
        check = limits.get(row["guide"])
        click.echo(
            f"{row['guide']} guide: {row['pieces']} pieces x {row['piece_length_m']:g} m, "
            f"straight length {row['length_m']:.4f} m; moves with {row['moves_with']} over "
            f"{row['angle_min_deg']:g}..{row['angle_max_deg']:g} deg; end-to-end distance "
            f"{row['distance_min_m']:.4f}..{row['distance_max_m']:.4f} m; available "
            f"{row['available_m']:.4f} m ({row['slide_note']}): "
            + ("reachable" if row["reachable"] else
               f"UNREACHABLE at {row['worst_angle_deg']:g} deg (needs "
               f"{row['distance_max_m']:.4f} m)")
            + ("" if check is None else "; " + _limits_verdict(check)))
    _echo_weight(config, weight_report(config))
    for text in sanity_warnings(config):
        click.echo(f"warning: {text}")
    for name, warnings in search_envelope_warnings(config).items():
        for text in warnings:
            click.echo(f"warning: {name} guide: {text}; results outside the tested envelope "
                       "are less certain (see search_support)")
    for check in limits.values():
        if check.refusals and not check.refused:
            shown = ", ".join(f"{a:g}" for a in check.refusals)
            first, message = next(iter(check.refusals.items()))
            click.echo(f"warning: {check.guide} guide (guides.{check.guide}.limits): cannot "
                       f"hold its end pose inside its joint limits at {check.axis} {shown} deg "
                       f"({len(check.refusals)} of {len(check.angles_deg)} angles checked; "
                       f"reachable at the assembly, {check.assembly_deg:g} deg): point "
                       "refuses those directions and the sweep writes their cells as failed; "
                       f"at {first:g} deg: {message}")
    refused = [check for check in limits.values() if check.refused]
    for check in refused:
        at = (check.assembly_deg if check.assembly_deg in check.refusals
              else next(iter(check.refusals)))
        where = " (the assembly angle)" if at == check.assembly_deg else ""
        scope = ("at every one of the" if len(check.refusals) == len(check.angles_deg)
                 else f"at {len(check.refusals)} of the")
        click.echo(f"Error: {check.guide} guide at {check.axis} {at:g} deg{where}: "
                   f"{check.refusals[at]}; {scope} {len(check.angles_deg)} {check.axis} angles "
                   f"checked (guides.{check.guide}.limits)", err=True)
    if refused or not all(row["reachable"] for row in report):
        sys.exit(1)


def _echo_weight(config, report) -> None:
    """Each guide's weight against its Euler load, when a guide has weight; a line for each
    guide whose weight dominates, and whether the upper guide is solved per train angle."""
    if not report:
        return
    from feedload.text import format_value
    for name, record in report["weight"]["guides"].items():
        click.echo(f"{name} guide: weight {format_value(record['weight_N'], '.4g')} N, Euler "
                   f"load 4 pi^2 EI/L^2 {format_value(record['euler_load_N'], '.4g')} N, "
                   f"weight/Euler {format_value(record['weight_to_euler'], '.3g')}")
    for note in report["weight"]["notes"]:
        click.echo(note)
    if report["upper_per_train"]:
        click.echo("upper guide: it has weight and gravity is not along the train axis, so "
                   "its shape depends on train too: "
                   f"{config.grid.train.count} x {config.grid.elevation.count} shapes, not "
                   f"{config.grid.train.count} + {config.grid.elevation.count}; feedload "
                   "point solves it at a direction's own train, while sweeps, paths and "
                   "studies of such a mount are refused (not built yet)")


def _limits_verdict(check) -> str:
    """The joint-limit part of a guide's line."""
    span = (f"{len(check.angles_deg)} {check.axis} angles checked "
            f"({min(check.angles_deg):g}..{max(check.angles_deg):g} deg, assembly "
            f"{check.assembly_deg:g})") if check.angles_deg else "no angle checked"
    if not check.refusals:
        return f"within joint limits at all {span}"
    if not check.refused:  # a warning, not a refusal: the word in capitals is the verdict
        return (f"not within joint limits at {len(check.refusals)} of {span}: "
                + ", ".join(f"{a:g}" for a in check.refusals) + " deg")
    return f"UNREACHABLE within joint limits at {len(check.refusals)} of {span}"
