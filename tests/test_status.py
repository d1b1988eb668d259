"""The status of a failed point: the enum, ``success is False`` and a message naming why.

The failures are made geometrically, with the numbers worked out here by hand:

- *not reachable*: the upper guide's end fitting moved 1 m up, to (-0.15, 0.25, 3.45) m,
  from its start (0.10, 0, 1.80) m. The distance is sqrt(0.25^2 + 0.25^2 + 1.65^2) =
  1.6875 m; the guide is 11 joints x 0.08 m = 0.88 m straight and may slide 5 % more
  (0.924 m) with no axial limit, so no shape can hold the end pose.
- *no equilibrium*: a search starved to one Newton iteration per start (and no coarse
  twin) cannot bring any start to the 1e-9 pose tolerance, so nothing is certified at a
  reachable direction of the example;
- *not reachable within the limits*: the example's upper end must turn the piece axis from
  (0, 0, 1) to (0, -0.6, 0.8), by acos(0.8) = 36.87 deg at elevation 0; 11 joints bending
  by at most 0.5 + 0.5 deg tilt it by at most 11 deg.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest
from conftest import make_config, pose

from feedload import io, mount
from feedload.solver import equilibrium
from feedload.solver.options import SolverOptions
from feedload.status import Status, status_of
from feedload.workflows.point import solve_direction, solve_point

FAR_END = [-0.15, 0.25, 3.45]
UPPER_START = np.array([0.10, 0.0, 1.80])
#: straight length plus the 5 % an unlimited slide may add [m]
AVAILABLE_M = 11 * 0.08 * 1.05
TIGHT = {"bend_x": 0.5, "bend_y": 0.5, "twist": 0.5}


@pytest.fixture(scope="module")
def far_point():
    config = make_config({"guides.upper.end": pose(FAR_END, [0, -0.6, 0.8], [1, 0, 0])})
    return solve_point(config, 0.0, 0.0, model="both")


@pytest.fixture(scope="module")
def tight_point():
    config = make_config({"guides.upper.limits": TIGHT})
    return solve_point(config, 0.0, 0.0, model="paper")


def test_unreachable_point_is_failed_with_its_status_and_the_distances(far_point):
    distance = float(np.linalg.norm(np.array(FAR_END) - UPPER_START))
    assert distance == pytest.approx(1.68745, abs=1e-5) and distance > AVAILABLE_M
    upper = far_point.guides["upper"]
    assert upper.success is False and upper.status is Status.NOT_REACHABLE
    assert upper.load_N is None and upper.friction_N is None  # no number posing as a load
    assert f"{distance:.4f} m" in upper.message and f"{AVAILABLE_M:.4f} m" in upper.message
    # the lower guide is untouched and solved
    lower = far_point.guides["lower"]
    assert lower.success is True and lower.status is Status.OK and lower.message == ""
    # the point: failed, the upper guide's status, a message naming the guide and why
    assert far_point.success is False and far_point.status is Status.NOT_REACHABLE
    assert far_point.message.startswith("upper: unreachable")
    assert far_point.total_load_N is None and far_point.tension_N is None


def test_unreachable_point_json_carries_the_status(far_point):
    document = io.point_json(far_point)
    json.dumps(document, allow_nan=False)  # no NaN anywhere
    assert document["ok"] is False and document["status"] == "not_reachable"
    assert document["message"] == far_point.message
    assert document["upper"]["status"] == "not_reachable" and document["upper"]["ok"] is False
    assert document["lower"]["status"] == "ok"
    assert document["total_load_N"] is None and "tension_N" not in document


def test_point_beyond_its_limits_fails_with_the_binding_limit(tight_point):
    tilt = math.degrees(math.acos(0.8))
    assert tilt == pytest.approx(36.87, abs=0.01) and 11 * (0.5 + 0.5) < tilt
    upper = tight_point.guides["upper"]
    assert upper.success is False and upper.status is Status.NOT_REACHABLE_WITHIN_LIMITS
    assert upper.message.startswith("unreachable within joint limits")
    assert "bend limits" in upper.message and f"{tilt:.3g} deg" in upper.message
    assert tight_point.success is False
    assert tight_point.status is Status.NOT_REACHABLE_WITHIN_LIMITS
    assert tight_point.message.startswith("upper: unreachable within joint limits")


def test_point_without_an_equilibrium_is_failed_with_its_status():
    config = make_config()
    problem = mount.problems(config)["upper"]
    starved = SolverOptions(anchor_iterations=1, coarse_seeds=0)
    (failed,) = equilibrium.solve_branches(problem, [0.0], options=starved,
                                           folds=False).solutions
    assert failed.success is False and failed.status is Status.NO_EQUILIBRIUM
    assert failed.message.startswith("no stable minimum found")
    solved = solve_direction(config, 0.0, 0.0)
    solved["upper"] = (problem, failed)
    point = solve_point(config, 0.0, 0.0, model="paper", solved=solved)
    assert point.success is False and point.status is Status.NO_EQUILIBRIUM
    assert point.message.startswith("upper: no stable minimum found")
    assert point.guides["lower"].status is Status.OK
    assert point.total_load_N is None and point.guides["upper"].load_N is None
    document = io.point_json(point)
    assert document["status"] == "no_equilibrium" and document["ok"] is False
    assert document["upper"]["status"] == "no_equilibrium"


def test_solved_point_is_ok_and_its_loads_add_up():
    point = solve_point(make_config(), 0.0, 0.0, model="paper")
    assert point.success is True and point.status is Status.OK and point.message == ""
    lower, upper = point.guides["lower"], point.guides["upper"]
    # paper model (docs/model.md section 5): total = (F1 + F2 lower) + F2 upper
    assert lower.load_N == pytest.approx(point.F1_N + lower.friction_N, rel=1e-15)
    assert upper.load_N == pytest.approx(upper.friction_N, rel=1e-15)
    assert point.total_load_N == pytest.approx(lower.load_N + upper.load_N, rel=1e-15)
    assert point.paper_total_load_N == point.total_load_N


@pytest.mark.parametrize(("message", "status"), [
    # the solver's other reasons as it writes them (feedload/solver/equilibrium.py, docs/cli.md),
    # the ones no small geometry above makes
    ("no certified minimum found inside the limits, although a configuration inside them "
     "comes within 0.001 m, 0.002 rad of the end pose", Status.NO_EQUILIBRIUM),
    ("end pose misses by 1e-06 m, 2e-07 rad", Status.POSE_NOT_HELD),
    ("not a minimum (reduced Hessian not positive definite)", Status.NOT_CERTIFIED),
    ("unphysical: joint 3 slides 0.005 m, more than 5% of the piece length (no axial limit)",
     Status.UNPHYSICAL),
])
def test_each_reason_of_the_solver_has_its_status(message, status):
    assert status_of(False, message) is status
    assert status_of(True, "") is Status.OK



def test_a_sweep_status_counts_its_failed_cells(far_point):
    from feedload.workflows.sweep import sweep_status

    solutions = {name: [far_point.guides[name].solution] for name in ("lower", "upper")}
    everywhere = sweep_status(pd.DataFrame({"ok": [False, False]}), solutions)
    assert everywhere["success"] is False and everywhere["status"] is Status.NOT_REACHABLE
    assert everywhere["message"].startswith("2 of 2 cells failed; first: upper at 0 deg: "
                                            "unreachable")
    some = sweep_status(pd.DataFrame({"ok": [True, False]}), solutions)
    assert some["success"] is False and some["status"] is Status.PARTIAL
    assert sweep_status(pd.DataFrame({"ok": [True]}), solutions) == {
        "success": True, "status": Status.OK, "message": ""}


def test_a_sweep_where_every_cell_fails_still_has_every_summary_key():
    # the far upper end (module docstring) is out of reach at every angle: no cell solves,
    # so there are no extremes, and the summary says so with empty entries and nulls
    # rather than leaving the keys out
    from feedload.config import GridAxis
    from feedload.workflows.sweep import run_sweep

    config = make_config({"guides.upper.end": pose(FAR_END, [0, -0.6, 0.8], [1, 0, 0])})
    result = run_sweep(config, train=GridAxis(0.0, 10.0, 10.0),
                       elevation=GridAxis(0.0, 10.0, 10.0), model="both", workers=1)
    summary = json.loads(json.dumps(result.summary, default=str))
    assert summary["failed_cells"] == summary["grid"]["cells"] == 4
    assert summary["load_extremes"] == {"paper": {}, "capstan": {}}
    assert summary["max_total_load"] is None and summary["min_total_load"] is None
