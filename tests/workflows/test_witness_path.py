"""The witness slew replayed by ``feedload path``: every test mount's ``witness_slew.csv``,
run unchanged, ends at the design value; and the witness writer and its reader on a
hand-made branch graph.

Reference for the replay: ``summary.json`` ``design_load.load_N``, the envelope's worst
cell (docs/solver.md "Reachable branches"). ``feedload path`` reaches it by continuation and
descent along the slew, without the envelope code, so agreement is a check of both. The
tolerance is 1e-9 N: at the last row both hold the same certified minima, each to 1e-12 of
the end pose, so their loads differ in round-off only (seen: below 3e-11 N on loads of
about 410-436 N).

The mounts: the example on a coarse grid; the small mount of tests/conftest.py; the
example with the joint stops of tests/solver/test_limits.py on its upper guide (limited
between about -10 and 15 deg elevation); the asymmetric strip of
tests/workflows/test_envelope.py, the one whose witness holds a fold; and the mount of
issue 27 (tests/conftest.py: stops on the upper guide, pulled taut towards the edge of its
reach at 66.06 deg elevation), over elevation 50..60 deg, where it comes onto its stops,
and over its whole range. On every mount with stops no branch stalls (the continuation
crosses changes of stop contact, docs/solver.md), so the design value is complete.
"""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest
from conftest import (
    ISSUE_27_CHANGES,
    ISSUE_27_STOPS_CHANGES,
    SMALL_MOUNT_CHANGES,
    asymmetric_strip,
    config_text,
    invoke,
)

from feedload.config import parse_config
from feedload.solver import Fold, GuideBranches
from feedload.viz.report import _envelope_section
from feedload.workflows.envelope import reach_record, reachable_branches
from feedload.workflows.slew import check_trajectory, run_path
from feedload.workflows.witness import guide_route, witness_slew

DESIGN_TOL_N = 1e-9   # module docstring: the same minima by two code paths

#: name -> (config changes, has joint stops, sweep exit code)
MOUNTS = {
    "example": ({"grid.train": {"start": -180.0, "stop": 180.0, "step": 30.0},
                 "grid.elevation": {"start": -10.0, "stop": 80.0, "step": 30.0}}, False, 0),
    "small mount": (SMALL_MOUNT_CHANGES, False, 0),
    "upper stops": ({**SMALL_MOUNT_CHANGES,
                     "grid.elevation": {"start": -10.0, "stop": 15.0, "step": 5.0},
                     "guides.upper.limits": {"bend_y": 24.8, "bend_x": 24.8}}, True, 0),
    "strip": (asymmetric_strip(), False, 0),
    "issue 27, 50..60 deg": (ISSUE_27_STOPS_CHANGES, True, 0),
    # exit 1: elevation 80 deg is out of reach within the stops (the bounded least squares
    # misses by 0.08 m); the upper guide's branch ends at the edge of its reach at 66.06 deg
    "issue 27": (ISSUE_27_CHANGES, True, 1),
}


#: from a cold solve cache the example (its +-180 deg search, and path's own 1 deg grid
#: over the witness) takes about 25 s, issue 27's over its whole range about as long
SLOW = {"example", "issue 27"}


@pytest.fixture(scope="module", params=[
    pytest.param(name, marks=[pytest.mark.slow] if name in SLOW else []) for name in MOUNTS])
def swept(request, tmp_path_factory):
    """``feedload sweep`` of one mount: (name, config file, output directory, summary)."""
    changes, _, code = MOUNTS[request.param]
    root = tmp_path_factory.mktemp("witness")
    config = root / "mount.yaml"
    config.write_text(config_text(changes), encoding="utf-8")
    result = invoke("sweep", config, "-o", root / "out", "-j", 1, "--quiet")
    assert result.exit_code == code, result.output
    summary = json.loads((root / "out" / "summary.json").read_text(encoding="utf-8"))
    return request.param, config, root / "out", summary


def test_witness_slew_replayed_by_path_ends_at_the_design_value(swept, tmp_path):
    name, config, out, summary = swept
    design = summary["design_load"]
    witness = out / "witness_slew.csv"
    assert witness.exists() and design["available"]
    # the file as written is a valid trajectory (time_s strictly increasing, no repeat)
    points = check_trajectory(pd.read_csv(witness, dtype=str, keep_default_na=False))
    assert (np.diff(points["time_s"]) > 0).all()
    assert points.iloc[-1]["train_deg"] == design["train_deg"]
    assert points.iloc[-1]["elevation_deg"] == design["elevation_deg"]

    # no branch of a mount with stops stalls (issue 27 item 3): the design value is complete
    assert design["complete"], summary["envelope"]
    assert not [f for f in summary["folds"] if f["stalled"]], summary["folds"]
    table = run_path(parse_config(config.read_text(encoding="utf-8")), points)
    assert not [m for m in table["message"] if "continuation stalls" in m]
    assert table["ok"].all(), table.loc[~table["ok"], "message"].tolist()
    assert abs(table["total_load_N"].iloc[-1] - design["load_N"]) <= DESIGN_TOL_N
    # every solved row names both guides' branches
    assert table["lower_branch"].notna().all() and table["upper_branch"].notna().all()
    if MOUNTS[name][1]:
        # a mount with stops covers them: a stop is in contact somewhere along the witness
        upper = pd.read_parquet(out / "upper.parquet")
        on_path = upper[upper["angle_deg"].isin(points["elevation_deg"].unique())]
        assert on_path["active_limits"].map(len).gt(0).any()  # a list of stop records

    # the same file through the command line, unchanged
    result = invoke("path", config, "--trajectory", witness, "-o", tmp_path / "slew.csv",
                    "-j", 1, "--log-json")
    assert result.exit_code == 0, result.output
    written = pd.read_csv(tmp_path / "slew.csv")
    assert abs(written["total_load_N"].iloc[-1] - design["load_N"]) <= DESIGN_TOL_N
    # the envelope is the worst over the reachable branches and the witness visits grid
    # cells on them: the largest load along it is the design value
    (event,) = [e for e in map(json.loads, result.stderr.splitlines())
                if e["event"] == "result"]
    top = event["max_load"][design["model"]]
    assert abs(top["load_N"] - design["load_N"]) <= DESIGN_TOL_N
    assert event["end"]["complete"] and event["end"]["solved"]["row"] == len(points)
    assert f"the path ends at row {len(points)} (time {points['time_s'].iloc[-1]:g} s" \
        in result.stdout


# ----------------------------------------------------------------------------- the writer


def _graph():
    """A hand-made branch graph on one guide (no solve), shaped as issue 27's upper guide:
    angles 0..4 [deg]; branch 0 on 1..3 is fitted at 2, ends moving down at 0.7 with a
    landing the descent did not find, so the guide is assumed to land on branch 1 (the
    one present at 0); branch 1 on 0..2 ends moving up at 2.5 and lands on branch 2,
    present on 3..4. The worst cell is branch 2 at 3 deg: the first angle past that fold."""
    def minimum(branch, energy):
        return SimpleNamespace(branch_id=branch, energy_J=energy)

    minima = [[minimum(1, 1.0)],
              [minimum(0, 0.5), minimum(1, 1.0)],
              [minimum(0, 0.5), minimum(1, 1.0)],
              [minimum(0, 0.5), minimum(2, 0.8)],
              [minimum(2, 0.8)]]
    down = Fold(0.7, -1, 0, None, 1.2, float("nan"), np.zeros((2, 4)), None,
                "descent from the fold failed")
    up = Fold(2.5, 1, 1, 2, 1.1, 0.2, np.zeros((2, 4)), None, "")
    graph = GuideBranches(solutions=[m[0] for m in minima], minima=minima, folds=[down, up])
    return reachable_branches(graph, [0.0, 1.0, 2.0, 3.0, 4.0], 2.0)


def test_witness_writer_leaves_out_a_repeated_waypoint_and_time():
    # Reference: the rule by hand. From 2 the guide goes down past the fold at 0.7 (to 0,
    # where branch 1 is), up past the fold at 2.5 (to 3, where branch 2 is), and the worst
    # cell is 3 itself: waypoints 2 -> 0 -> 3, not 2 -> 0 -> 3 -> 3; the slew at the
    # grid step (1 deg, the axis at a nominal 1 deg/s) then has times 0..5 s, each once.
    reach = _graph()
    assert reach.reachable == [0, 1, 2] and not reach.complete
    assert guide_route(reach, 2, 3.0) == [2.0, 0.0, 3.0]
    other = _graph()
    other.witness = {0: []}
    other.witness_start = {0: 0}
    other.start_branches = [0]
    guides = {"lower": SimpleNamespace(reach=other), "upper": SimpleNamespace(reach=reach)}
    config = SimpleNamespace(
        guides={"lower": SimpleNamespace(moves_with="train"),
                "upper": SimpleNamespace(moves_with="elevation")},
        assembly=SimpleNamespace(train=2.0, elevation=2.0))
    worst = {"train_deg": 2.0, "elevation_deg": 3.0, "load_N": 400.0,
             "lower_branch": 0, "upper_branch": 2}
    axes = {"train": np.arange(0.0, 5.0), "elevation": np.arange(0.0, 5.0)}
    table, route = witness_slew(config, guides, worst, axes)
    assert table["elevation_deg"].tolist() == [2.0, 1.0, 0.0, 1.0, 2.0, 3.0]
    assert table["time_s"].tolist() == [0.0, 1.0, 2.0, 3.0, 4.0, 5.0]
    check_trajectory(table)   # what feedload path takes
    upper = route["guides"]["upper"]
    assert upper["waypoints_deg"] == [2.0, 0.0, 3.0]
    # each fold names the branch the witness goes on with, the assumed landing too
    assert [(f["from_branch"], f["to_branch"], f["landing"]) for f in upper["folds"]] == [
        (0, 1, "assumed"), (1, 2, "descent")]
    assert reach_record(reach)["witness"]["2"]["folds"] == upper["folds"]


def test_report_names_the_landing_and_each_waypoint_once():
    # A summary written before the witness recorded assumed landings (to_branch null) and
    # with a repeated waypoint, as issue 27's: the report names the branch the witness goes
    # on with (the next fold's, or the branch it ends on) and shows each waypoint once.
    envelope = {"witness_slew": {
        "train_deg": 30.0, "elevation_deg": 65.0, "expected_total_load_N": 430.0,
        "points": 12, "branches": {"lower": 5, "upper": 2},
        "guides": {"upper": {"axis": "elevation", "waypoints_deg": [20.0, -10.0, 65.0, 65.0],
                             "start_branch": 0, "folds": [
                                 {"angle_deg": -9.3, "moving": "down", "from_branch": 0,
                                  "to_branch": None},
                                 {"angle_deg": 64.9, "moving": "up", "from_branch": 1,
                                  "to_branch": None}]}}}}
    html = _envelope_section(envelope)
    assert "None" not in html
    assert "waypoints 20 → -10 → 65 deg (" in html
    assert "from branch 0 to branch 1 (landing assumed" in html
    assert "from branch 1 to branch 2 (landing assumed" in html
