"""``feedload report``: the HTML report of a sweep directory."""

from __future__ import annotations

from pathlib import Path

from feedload.cli.group import main
from feedload.cli.options import (
    at_option,
    cache_option,
    dir_argument,
    jobs_option,
    limit_option,
    log_json_option,
    parse_jobs,
    parse_limit,
    quiet_option,
)
from feedload.cli.plot import draw


@main.command()
@dir_argument
@at_option
@limit_option
@jobs_option
@cache_option
@quiet_option
@log_json_option
def report(directory, at, jobs, limit=None, quiet=False, log_json=False):
    """Write DIR/report.html: one self-contained file for a design review.

    With --limit N, each cell's design value (the worst load over the branches the guides
    can reach) is checked against N: the verdict and the cells above are printed, and the
    command exits 1 unless it is PASS."""
    draw(Path(directory), at, parse_jobs(jobs), report=True, quiet=quiet, log_json=log_json,
          limit=parse_limit(limit))
