"""Slew trajectories from a file: a bad row is refused naming the row, good rows are taken as
floats. The path's output: every solved row names its branch (on joint stops too), branch
ids are integers in a CSV, the largest load and the end of the path are reported.
"""

from __future__ import annotations

import copy
import csv
import json
import math
import re
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest
from conftest import (
    ISSUE_27_STOPS_CHANGES,
    error_lines,
    invoke,
    make_config,
    no_traceback,
)

from feedload.io.cache import cached_branches
from feedload.mount import problems, search_range
from feedload.workflows.slew import (
    TrajectoryError,
    check_trajectory,
    follow,
    label_branches,
    run_path,
    slew,
)


@pytest.mark.parametrize("rows, row, words", [
    ([(0, 0, 10), (2, 5, 10), (1, 10, 10)], 3, "comes before the previous row's 2"),
    ([(0, 0, 10), (1, 5, 10), (1, 10, 10)], 3, "repeats the previous row's 1"),
    ([(-1, 0, 10), (1, 5, 10)], 1, "negative"),
    ([(0, 0, 10), (1, "nan", 10)], 2, "train_deg is 'nan'"),
    ([(0, 0, 10), (1, 5, "")], 2, "elevation_deg is empty"),
    ([(0, 0, 10), ("soon", 5, 10)], 2, "time_s is 'soon'"),
])
def test_bad_trajectory_is_refused_naming_the_row(tmp_path, rows, row, words):
    path = tmp_path / "t.csv"
    path.write_text("time_s,train_deg,elevation_deg\n"
                    + "".join(",".join(str(v) for v in r) + "\n" for r in rows))
    result = invoke("path", "--trajectory", path, "-o", tmp_path / "o.parquet")
    assert result.exit_code == 2, result.output
    no_traceback(result)
    (line,) = error_lines(result)
    assert "--trajectory" in line and f"row {row} (line {row + 1})" in line, line
    assert words in line, line
    assert not (tmp_path / "o.parquet").exists()


def test_good_trajectory_is_taken_as_floats():
    table = pd.DataFrame({"time_s": [0, 0.5, 2], "train_deg": [0, 1, 2],
                          "elevation_deg": ["10", 11, 12.5]})
    checked = check_trajectory(table)
    assert checked.dtypes.tolist() == [np.float64] * 3
    assert checked["elevation_deg"].tolist() == [10.0, 11.0, 12.5]
    with pytest.raises(TrajectoryError, match="missing columns: time_s"):
        check_trajectory(table.drop(columns="time_s"))
    assert math.isfinite(checked.to_numpy().sum())


# ----------------------------------------------------------------------------- path output

def test_rows_on_the_stops_name_their_branch():
    # Reference: the solver's own branch graph on the 1 deg grid that path labels with
    # (the same call, so the same branch ids): at every row of a slew over that grid the
    # shape path holds has the energy of its named branch's minimum there (1e-9 relative:
    # the same certified minimum reached by continuation and by the search), and from 57
    # deg on those minima sit on stops (issue 27's mount). A wrench rebuilt from the springs
    # alone is wrong at a stop: before the fix the rows from 57 deg on came out solved but
    # without a branch.
    config = make_config(ISSUE_27_STOPS_CHANGES)
    table = run_path(config, slew([30.0], [50.0, 60.0], steps=11))
    assert table["ok"].all()
    assert table["upper_branch"].notna().all()
    grid = np.arange(50.0, 61.0)
    graph = cached_branches(problems(config)["upper"], grid, folds=False,
                            search_range_deg=search_range(config, "upper"))
    on_stops = []
    for row, minima in zip(table.itertuples(), graph.minima):
        (named,) = [m for m in minima if m.branch_id == row.upper_branch]
        assert row.upper_energy_J == pytest.approx(named.energy_J, rel=1e-9)
        on_stops.append(bool(named.active_limits))
    assert on_stops[-4:] == [True] * 4


def test_a_row_continued_without_a_snap_keeps_its_branch(monkeypatch):
    # Reference: the definition of a branch (minima joined by continuation, docs/solver.md
    # "Terms"). Where the shape cannot be walked to the labelling grid (made to fail here
    # from 57 deg), a row that path continued from the row before without a snap is on
    # that row's branch; after a snap nothing is carried.
    from feedload.workflows import slew as module

    config = make_config(ISSUE_27_STOPS_CHANGES)
    problem = problems(config)["upper"]
    angles = np.array([56.0, 57.0, 58.0])
    track = follow(problem, angles, search_range_deg=search_range(config, "upper"))
    real = module.walk

    def no_walk_from_57_degrees(problem, angles_rad, *args, **kwargs):
        if abs(np.degrees(angles_rad[0]) - 57.0) < 1e-9:
            return SimpleNamespace(last=0)
        return real(problem, angles_rad, *args, **kwargs)

    monkeypatch.setattr(module, "walk", no_walk_from_57_degrees)
    kept = label_branches(problem, angles, copy.deepcopy(track),
                          search_range_deg=search_range(config, "upper"))
    assert kept.branch_id[0] is not None and kept.branch_id[1] == kept.branch_id[0]
    snapped = copy.deepcopy(track)
    snapped.snap[1] = True
    snapped = label_branches(problem, angles, snapped,
                             search_range_deg=search_range(config, "upper"))
    assert snapped.branch_id[1] is None and snapped.branch_id[2] is not None


def test_path_output_integers_largest_load_and_an_honest_end(small_mount, tmp_path):
    # Reference: docs/model.md section 4 "Reach": at elevation 300 deg the upper guide's
    # end lies farther from its start than the guide stretches, so the path solves rows 1
    # and 2 and stops at row 3. Branch ids are written as integers, empty where there is
    # none; the largest load is over the solved rows; the end says where the path stopped.
    out = tmp_path / "slew.csv"
    result = invoke("path", small_mount, "--train", "0:20:20", "--elev", "0:10:300",
                    "--steps", 2, "-o", out, "--log-json")
    assert result.exit_code == 1, result.output
    with open(out, newline="", encoding="utf-8") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 3
    assert all(re.fullmatch(r"\d+", row["lower_branch"]) for row in rows)
    assert [bool(re.fullmatch(r"\d+", row["upper_branch"])) for row in rows] == [
        True, True, False]
    assert rows[2]["upper_branch"] == "" and rows[2]["ok"] == "False"
    table = pd.read_csv(out, dtype={"lower_branch": "Int64", "upper_branch": "Int64"})
    solved = table["total_load_N"][:2]
    top = int(solved.idxmax())
    assert (f"peak total load (paper) along the path: {solved.max():.6f} N at row "
            f"{top + 1} (train {table['train_deg'][top]:g} deg, elevation "
            f"{table['elevation_deg'][top]:g} deg); over the solved rows only") in result.stdout
    assert ("the path does not reach its end (row 3): it stops at row 3 (train 20 deg, "
            "elevation 300 deg): upper: unreachable") in result.stdout
    assert ("row 3 is not solved; the last solved is row 2 (train 20 deg, elevation 10 "
            "deg): total load (paper) ") in result.stdout
    # (the grid warning on stderr is plain text, not a JSON line)
    (event,) = [e for e in map(json.loads, (line for line in result.stderr.splitlines()
                                             if line.startswith("{")))
                if e["event"] == "result"]
    assert event["max_load"]["paper"]["load_N"] == pytest.approx(solved.max(), abs=1e-9)
    assert event["max_load"]["paper"]["row"] == top + 1
    end = event["end"]
    assert end["complete"] is False and end["solved"]["row"] == 2
    assert end["stops_at"]["row"] == 3 and "unreachable" in end["stops_at"]["message"]
    assert "3 points; no snaps" in result.stdout
