"""Branches followed across changes of stop contact, to the edge of the guide's reach
(docs/solver.md, "Across changes of stop contact").

The guide is issue 27's upper guide: 14 pieces of 0.07 m, bend stops of 25 deg, a twist
stop of 15 deg and slides of +-1 mm. Towards elevation 66 deg its end moves away until
the guide, its slides on their stops, is pulled taut; just past 66.064 deg no shape inside
the limits holds the end pose. Before this the continuation stalled at 65.27 deg (Newton on
the end wrench fails: the shooting's Jacobian grows like exp(L sqrt(T/EI)) with the
tension), and the envelope had to assume a landing.

The references are independent of the solver: the reach edge is bisected with scipy's
bounded least squares on the plain-numpy pose constraint of
:mod:`feedload.testing.reference` (quaternion orientation rows), and the energies are
checked against scipy SLSQP with bounds on that same constraint.
"""

import numpy as np
import pytest
from conftest import ISSUE_27_CHANGES, make_config
from scipy.optimize import least_squares

from feedload.mount import problems
from feedload.solver import solve_branches
from feedload.testing.reference import pose_constraint, pose_constraint_jacobian, slsqp_minimum

ANGLES = np.arange(56.0, 70.0, 1.0)       # 67.. deg are out of reach


@pytest.fixture(scope="module")
def upper():
    problem = problems(make_config(ISSUE_27_CHANGES))["upper"]
    return problem, solve_branches(problem, ANGLES, search_range_deg=(50.0, 70.0))


def _pose_error(problem, angle_deg, x0):
    """Smallest end-pose error [m or rad] inside the limits from ``x0`` (bounded least
    squares on the plain-numpy constraint), and the shape reaching it."""
    lo, hi = np.tile(problem.lower, problem.n_joints), np.tile(problem.upper, problem.n_joints)
    angle = np.radians(angle_deg)
    fit = least_squares(lambda x: pose_constraint(problem, x, angle),
                        np.clip(x0, lo, hi),
                        jac=lambda x: pose_constraint_jacobian(problem, x, angle),
                        bounds=(lo, hi), xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=400)
    return float(np.abs(fit.fun).max()), fit.x


def _reach_edge_deg(problem, reachable_deg, unreachable_deg, x0, steps=14):
    """Bisect the angle [deg] where the end pose leaves the reach inside the limits."""
    x = np.ravel(x0)
    for _ in range(steps):
        middle = 0.5 * (reachable_deg + unreachable_deg)
        error, fit = _pose_error(problem, middle, x)
        if error < 1e-9:
            reachable_deg, x = middle, fit
        else:
            unreachable_deg = middle
    return reachable_deg, unreachable_deg


def test_taut_guide_is_followed_to_its_reach_edge_without_a_stall(upper):
    problem, branches = upper
    assert not [f for f in branches.folds if f.stalled], [f.message for f in branches.folds]
    edges = [f for f in branches.folds if f.reach_edge]
    assert len(edges) == 1 and edges[0].direction == 1
    edge = edges[0]
    assert edge.lands_on_branch_id is None and "reach ends" in edge.message
    # the edge, bisected independently from the last solved shape: the walk halves its
    # steps to 1/4096 of a 1 deg step and probes 0.005 deg past (REACH_PROBE_DEG)
    last = branches.solutions[int(np.flatnonzero(ANGLES == 66.0)[0])]
    assert last.success, last.message
    lo, hi = _reach_edge_deg(problem, 66.0, 67.0, last.joints)
    assert hi - lo < 1e-3
    assert lo - 0.006 <= edge.angle_deg <= hi
    # every angle before it is solved, every one after it refused as out of reach
    for angle, solution in zip(ANGLES, branches.solutions):
        if angle <= 66.0:
            assert solution.success, (angle, solution.message)
        else:
            assert not solution.success and "unreachable within joint limits" in solution.message


def test_the_stops_change_contact_along_the_branch(upper):
    # the walk crosses changes of the contact set: slides come onto their stops one after
    # another as the guide is pulled taut
    _, branches = upper
    solved = [s for s in branches.solutions if s.success]
    contact = [frozenset((j, c) for j, c, _ in s.active_limits) for s in solved]
    assert sum(a != b for a, b in zip(contact, contact[1:])) >= 3
    assert len(contact[-1]) > len(contact[0])
    assert len({s.branch_id for s in solved}) == 1     # one branch throughout
    # every stop in contact pushes (a reaction of the coordinate's sign)
    for s in solved:
        for joint, coordinate, reaction in s.active_limits:
            value = s.joints[joint - 1, ("theta", "psi", "phi", "dz").index(coordinate)]
            assert np.sign(reaction) == np.sign(value)


@pytest.mark.slow
@pytest.mark.parametrize("angle", [65.0, 66.0])
def test_taut_shapes_are_the_bounded_minimum(upper, angle):
    # at 65.3..66.06 deg no shooting start converges; the energies are SLSQP's with bounds
    # (on the quaternion constraint), started from feedload's shape and from the zero shape
    # brought into reach: 1e-7 relative is far above SLSQP's ftol 1e-14 on ~40 J
    problem, branches = upper
    solution = branches.solutions[int(np.flatnonzero(ANGLES == angle)[0])]
    assert solution.success
    # round-off: the shooting ends at 1e-12, the taut guide leaves a few times that
    assert solution.position_error_m < 1e-10 and solution.rotation_error_rad < 1e-10
    _, start = _pose_error(problem, angle, np.zeros(4 * problem.n_joints))
    references = [slsqp_minimum(problem, np.radians(angle), x0, maxiter=3000)
                  for x0 in (solution.joints, start)]
    energies = [r.energy_J for r in references if r.success]
    assert energies, [r.message for r in references]
    assert solution.energy_J <= min(energies) * (1 + 1e-7)
    assert solution.energy_J == pytest.approx(min(energies), rel=1e-7)


@pytest.mark.slow   # about 35 s: 96 elevations, 20 folds, each landed by a bounded descent
def test_folds_on_the_stops_are_found_with_their_landings():
    # the example's upper guide on the stops of tests/solver/test_search.py (most joints
    # on a stop at every elevation, out of reach past about 62 deg): before issue 27 four
    # of its branch ends stalled (the descent past a fold ignored the stops). Now every
    # end is a fold with a certified landing inside the limits, or the reach edge.
    problem = problems(make_config({"guides.upper.limits": {
        "bend_x": 14.4, "bend_y": 13.2, "twist": 20.0, "axial": [-0.001, 0.001]}}))["upper"]
    branches = solve_branches(problem, np.arange(-10.0, 86.0, 1.0))
    assert not [f for f in branches.folds if f.stalled], [
        (f.angle_deg, f.message) for f in branches.folds if f.stalled]
    snaps = [f for f in branches.folds if not f.reach_edge]
    assert snaps and all(f.lands_on_branch_id is not None for f in snaps), [
        (f.angle_deg, f.message) for f in snaps if f.lands_on_branch_id is None]
    lo, hi = np.tile(problem.lower, problem.n_joints), np.tile(problem.upper, problem.n_joints)
    for fold in snaps:
        # the guide releases energy and lands inside its limits
        assert fold.energy_after_J < fold.energy_before_J
        after = np.ravel(fold.joints_after)
        assert (after >= lo - 1e-12).all() and (after <= hi + 1e-12).all()
    assert [f for f in branches.folds if f.reach_edge]
