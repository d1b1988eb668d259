"""``feedload validate``: check a config without solving."""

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
    from feedload.workflows.reach import reach_report, search_envelope_warnings
    config = load_or_usage_error(config_path)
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
    for name, warnings in search_envelope_warnings(config).items():
        for text in warnings:
            click.echo(f"warning: {name} guide: {text}; results outside the tested envelope "
                       "are less certain (see search_support)")
    if not all(row["reachable"] for row in report):
        sys.exit(1)
