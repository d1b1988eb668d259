"""The README's slew: on ``configs/buckled-strip.yaml`` it snaps, where the sweep's folds say.

Reference: the folds of a ``feedload sweep`` of the same config (``summary.json`` ``folds``),
found by the sweep's own continuation over its 2 deg grid, independently of the path's
1 deg walk. A path follows its branch until the branch ends, so each snap must come at the
first path point past a fold, moving the way the fold is crossed: the fold angle lies
within the one path step that ends at the snap row. The load jumps there as the fold's
``load_jump_N`` says, give or take what the load changes over one step on either side of
the fold (bounded by the largest change between two path points without a snap).
The README's printed output is what the command prints.
"""

from __future__ import annotations

import json
import re
import shlex
from pathlib import Path

import numpy as np
import pandas as pd
from conftest import invoke

from feedload.io import read_metadata
from feedload.viz.figure import png_run_id

ROOT = Path(__file__).resolve().parents[2]
README = ROOT / "README.md"


def readme_slew():
    """(arguments, printed lines) of the README's ``$ feedload path configs/...`` block."""
    lines = README.read_text(encoding="utf-8").splitlines()
    (start,) = [i for i, line in enumerate(lines)
                if line.startswith("$ feedload path configs/buckled-strip.yaml")]
    printed = []
    for line in lines[start + 1:]:
        if line.startswith("$ ") or line.startswith("```"):
            break
        printed.append(line)
    return shlex.split(lines[start][2:])[1:], printed


def test_readme_slew_snaps_at_the_sweeps_folds(tmp_path):
    args, printed = readme_slew()
    config = str(ROOT / args[1])
    sweep = invoke("sweep", config, "-o", tmp_path / "sweep")
    assert sweep.exit_code == 0, sweep.output
    summary = json.loads((tmp_path / "sweep" / "summary.json").read_text())
    folds = [f for f in summary["folds"] if f["guide"] == "lower"
             and not f["stalled"] and not f.get("reach_edge")]
    assert len(folds) == 2    # the strip's two bows, each ending at one fold

    output = tmp_path / "slew.parquet"
    at = args.index("-o")
    result = invoke("path", config, *args[2:at], "-o", output, *args[at + 2:])
    assert result.exit_code == 0, result.output
    table = pd.read_parquet(output)
    train = table["train_deg"].to_numpy()
    load = table["lower_load_N"].to_numpy()
    snaps = np.flatnonzero(table["lower_snap"].to_numpy())
    assert snaps.size == 2 and not table["upper_snap"].any()
    quiet = np.setdiff1d(np.arange(1, len(table)), snaps)
    slope = np.abs(load[quiet] - load[quiet - 1]).max()   # N per path step
    for row in snaps:
        before, after = train[row - 1], train[row]
        moving = "up" if after > before else "down"
        crossed = [f for f in folds if f["moving"] == moving
                   and min(before, after) <= f["angle_deg"] <= max(before, after)]
        assert len(crossed) == 1, (row, before, after, folds)
        jump = load[row] - load[row - 1]
        assert abs(jump - crossed[0]["load_jump_N"]) <= 2 * slope, (jump, crossed, slope)

    # what the README shows is what the command prints (its output path aside)
    shown = [line for line in printed if not line.startswith("wrote ")]
    got = [line for line in result.stdout.splitlines() if not line.startswith("wrote ")]
    assert got == shown
    assert re.fullmatch(r"\d+ points; 2 snaps:", got[0])

    # the README's picture of it, tagged with the table's run id
    drawn = invoke("plot", output)
    assert drawn.exit_code == 0, drawn.output
    assert png_run_id(output.with_suffix(".png")) == read_metadata(output)["run_id"]
