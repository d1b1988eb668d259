"""One direction, every door: the library's solve_guide_at, solve_point and run_path, and
the CLI's point, sweep and path give the same minima, branch numbers and loads.

The reference is the sweep of the config's grid (its branches table lists every minimum at
every grid angle, with its branch id). Every door answers a direction from the same solve
of the guide (workflows.point.solve_guide_direction), so the minima are the same numbers:
energies agree to 1e-12 relative (the float64 round-off of one computation read through
different tables and JSON). The path continues its shape to the direction's angle by
Newton, which holds the pose to round-off; its energy and load then agree to 1e-9 relative
(Newton's own convergence, not the table's).
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from feedload import load_config, run_path, solve_guide_at, solve_point
from feedload.config import example_config_path
from feedload.io.sweepdir import read_sweep
from tests.conftest import invoke

SAME = 1e-12      # one computation, read through different doors
NEWTON = 1e-9     # a shape continued by Newton to the same angle


def _sweep_minima(data, name, angle):
    """(branch_id, energy_J, load_N) of every minimum of guide ``name`` at ``angle`` in a
    written sweep, lowest first."""
    table = data.branches
    rows = table[(table["guide"] == name) & np.isclose(table["angle_deg"], angle)]
    rows = rows.sort_values("energy_J")
    return list(zip(rows["branch_id"].astype(int), rows["energy_J"], rows["load_N"]))


def _same_minima(found, expected):
    assert [b for b, _, _ in found] == [b for b, _, _ in expected]
    for (_, energy, load), (_, energy_ref, load_ref) in zip(found, expected):
        assert energy == pytest.approx(energy_ref, rel=SAME)
        assert load == pytest.approx(load_ref, rel=SAME)


def test_every_door_answers_train_45_as_the_sweep(example_sweep):
    # issue 28: solve_guide_at reported 9 minima and branch 11 where point reported 10
    # minima and branch 10 at train 45 on the example
    directory, _ = example_sweep
    data = read_sweep(directory)
    config = load_config(example_config_path())
    expected = {"lower": _sweep_minima(data, "lower", 45.0),
                "upper": _sweep_minima(data, "upper", 30.0)}
    assert len(expected["lower"]) > 1  # bistable here: branch numbers are worth comparing

    point = solve_point(config, 45.0, 30.0)
    cli = json.loads(invoke("point", "--train", 45, "--elev", 30, "--json").output)
    for name, angle in (("lower", 45.0), ("upper", 30.0)):
        alone = solve_guide_at(config, name, angle)
        _same_minima([(m.branch_id, m.energy_J, load)
                      for m, load in zip(alone.all_minima,
                                         [b.load_N for b in point.guides[name].branches])],
                     expected[name])
        _same_minima([(b.solution.branch_id, b.solution.energy_J, b.load_N)
                      for b in point.guides[name].branches], expected[name])
        _same_minima([(b["branch_id"], b["energy_J"], b["load_N"])
                      for b in cli[name]["branches"]], expected[name])
        assert alone.branch_id == point.guides[name].solution.branch_id \
            == cli[name]["branch_id"] == expected[name][0][0]

    # a path that starts at the direction is on the lowest minima there, with the same ids
    table = run_path(config, pd.DataFrame({"train_deg": [45.0, 46.0],
                                           "elevation_deg": [30.0, 30.0]}))
    first = table.iloc[0]
    for name in ("lower", "upper"):
        assert first[f"{name}_branch"] == expected[name][0][0]
        assert first[f"{name}_energy_J"] == pytest.approx(expected[name][0][1], rel=SAME)
        assert first[f"{name}_load_N"] == pytest.approx(expected[name][0][2], rel=SAME)
    assert first["total_load_N"] == pytest.approx(point.total_load_N, rel=SAME)
    # one step on: the sweep's lowest branch at 46 (it does not fold there)
    at_46 = _sweep_minima(data, "lower", 46.0)
    second = table.iloc[1]
    assert second["lower_branch"] == at_46[0][0]
    assert second["lower_energy_J"] == pytest.approx(at_46[0][1], rel=NEWTON)
    assert second["lower_load_N"] == pytest.approx(at_46[0][2], rel=NEWTON)


def test_point_and_sweep_agree_without_the_cache(small_mount, tmp_path):
    """With the solve cache off, each process solves on its own: the answers still agree,
    because the solve is the same (the config's grid of each guide's axis)."""
    env = {"FEEDLOAD_NO_CACHE": "1", "PATH": "/usr/bin:/bin"}

    def run(*args):
        done = subprocess.run([sys.executable, "-m", "feedload", *map(str, args)],
                              capture_output=True, text=True, timeout=600, check=False,
                              env=env)
        assert done.returncode == 0, done.stderr
        return done.stdout

    out = tmp_path / "sweep"
    run("sweep", small_mount, "-o", out, "--quiet")
    data = read_sweep(out)
    point = json.loads(run("point", "--config", small_mount, "--train", 10, "--elev", 20,
                           "--json"))
    for name, angle in (("lower", 10.0), ("upper", 20.0)):
        expected = _sweep_minima(data, name, angle)
        _same_minima([(b["branch_id"], b["energy_J"], b["load_N"])
                      for b in point[name]["branches"]], expected)
    cell = data.loadmap[(data.loadmap["train_deg"] == 10) & (data.loadmap["elevation_deg"] == 20)]
    assert point["total_load_N"] == pytest.approx(float(cell["total_load_N"].iloc[0]), rel=SAME)
