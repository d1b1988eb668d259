"""Joint limits (docs/model.md section 4, the domain D): bounded answers whose structure is
known without the code (a limit that does not bind, a planar S-bend whose ends sit on their
stops, a circular arc that theta alone cannot make), a sweep that crosses from free to
limited and back, agreement with scipy SLSQP *with bounds* from many starts on the energy
to 1e-7 (relative), and the limit that binds named when nothing can reach within them.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from conftest import (
    make_config,
    pose,
)

from feedload import mount
from feedload.solver import COORDINATES, equilibrium
from feedload.testing import kinematics
from feedload.testing.reference import slsqp_minimum

Z_AXIS = [0.0, 0.0, 1.0]


X_AXIS = [1.0, 0.0, 0.0]


L_PIECE = 0.08  # example piece length [m]


K_Y = 30.0  # example bend_y stiffness [N m/rad] (theta)


POSE_TOL = 1e-9  # docs/model.md section 4: what counts as holding the end pose [m], [rad]


ENERGY_RTOL = 1e-7  # the issue: agreement with SLSQP on the energy


SEED = 20261214


def lower_problem(**fields):
    """Solver problem of the example's lower guide with some fields replaced."""
    config = make_config({f"guides.lower.{key}": value for key, value in fields.items()})
    return mount.problems(config)["lower"]


def chain_end(n, theta_rad):
    """End pose of an n-piece guide from the origin along z (normal x) whose joints bend
    by ``theta_rad`` (array of n-1) about y, everything else zero: forward kinematics
    of docs/model.md section 3 (the plain numpy one, not the compiled solver)."""
    straight = lower_problem(pieces=n, start=pose([0, 0, 0], Z_AXIS, X_AXIS),
                             end=pose([0, 0, (n - 1) * L_PIECE], Z_AXIS, X_AXIS))
    joints = np.zeros((n - 1, 4))
    joints[:, 0] = theta_rad
    frames, centres = kinematics.forward_kinematics(straight, joints)
    return pose(centres[-1], frames[-1][:, 2], frames[-1][:, 0])


def bent_problem(n, theta_rad, limits=None):
    fields = {"pieces": n, "start": pose([0, 0, 0], Z_AXIS, X_AXIS),
              "end": chain_end(n, theta_rad)}
    if limits is not None:
        fields["limits"] = limits
    return lower_problem(**fields)


def solve_at(problem, angle_deg=0.0):
    (solution,) = equilibrium.solve_guide(problem, [angle_deg])
    assert solution.success, solution.message
    return solution


def feasible_slsqp_energies(problem, angle_deg, starts):
    """Energies [J] of the SLSQP runs (bounds from ``problem.lower/upper``) that end at a
    configuration inside the limits holding the end pose, checked here afresh by forward
    kinematics (SLSQP's own success flag is not needed: 'Positive directional derivative
    in linesearch' at a feasible point of the same energy is common at ftol 1e-14)."""
    angle = math.radians(angle_deg)
    target_R, target_r = kinematics.target_pose(problem, angle)
    lower = np.tile(problem.lower, (problem.n_joints, 1))
    upper = np.tile(problem.upper, (problem.n_joints, 1))
    energies = []
    for x0 in starts:
        result = slsqp_minimum(problem, angle, x0)
        q = result.joints
        frames, centres = kinematics.forward_kinematics(problem, q)
        holds = (np.linalg.norm(centres[-1] - target_r) <= POSE_TOL
                 and np.linalg.norm(frames[-1] - target_R) <= POSE_TOL)
        inside = np.all(q >= lower - 1e-12) and np.all(q <= upper + 1e-12)
        if holds and inside:
            energies.append(kinematics.energy(problem, q))
    return energies


def random_starts(problem, count, spread=0.1, around=None):
    """The zero start, then ``count - 1`` starts: joint rotations Normal(0, spread) [rad]
    (added to ``around`` when given), dz = 0."""
    rng = np.random.default_rng(SEED)
    starts = [np.zeros((problem.n_joints, 4)) if around is None else np.array(around)]
    for _ in range(count - 1):
        x0 = np.zeros((problem.n_joints, 4)) if around is None else np.array(around)
        x0[:, :3] += rng.normal(0.0, spread, (problem.n_joints, 3))
        starts.append(x0)
    return starts


def assert_agrees_with_slsqp(problem, solution, starts):
    energies = feasible_slsqp_energies(problem, solution.angle_deg, starts)
    assert energies, "no SLSQP start reached a feasible point"
    best = min(energies)
    # nothing SLSQP finds inside the limits is lower than feedload's minimum ...
    assert best >= solution.energy_J * (1.0 - ENERGY_RTOL), (best, solution.energy_J)
    # ... and from some start it finds the same minimum
    assert best == pytest.approx(solution.energy_J, rel=ENERGY_RTOL)


def test_a_limit_that_does_not_bind_changes_nothing():
    # a circular arc: 12 pieces, every joint bent by 3 deg about y (33 deg in all). The
    # free answer is the arc itself (test_physics: a pure moment bends every joint by
    # M / k_y), 3 deg < the 3.5 deg limit, so the bounded minimum is the free one:
    # E = 1/2 k_y (n-1) theta^2, no active limit
    n, theta = 12, math.radians(3.0)
    problem = bent_problem(n, np.full(n - 1, theta), limits={"bend_y": 3.5})
    solution = solve_at(problem)
    np.testing.assert_allclose(solution.joints[:, 0], theta, rtol=0, atol=1e-9)
    assert np.abs(solution.joints[:, 1:3]).max() <= 1e-12
    assert solution.active_limits == []
    assert solution.energy_J == pytest.approx(0.5 * K_Y * (n - 1) * theta**2, rel=1e-9)


# The S-bend. A guide of 12 pieces from the origin along z to the end of the planar chain
# theta_j = 6 deg cos(pi (j - 1/2) / 11), j = 1..11 (psi = phi = dz = 0): same end
# direction as the start, offset sideways in x. The free minimum bends most at both ends
# (|theta_1| = |theta_11| = 6.28 deg). Why the bounded answer is known:
# - planar: the target lies in the x-z plane and the cheapest bend (k_y) is in it; a
#   bend out of the plane (psi, k_x) or a twist only adds energy;
# - antisymmetric, theta_j = -theta_{n-j}: the cumulative angles Theta_j of a profile with
#   sum 0 are mapped by j -> n-j, theta -> -theta onto Theta_{n-1-j}, so the set of
#   segment directions, hence the end pose, and the energy are unchanged; the map takes
#   the bounded problem into itself, and its (single) minimum is antisymmetric;
# - a symmetric limit |theta| <= L below 6.28 deg clips the ends: the first m joints sit
#   at exactly +L and the last m at exactly -L (equal angles at the limit), the others
#   inside; a lower L needs more joints at the limit;
# - each stop pushes outward: the reaction (generalised force minus spring force) has
#   the sign of the joint's angle, and by the envelope theorem dE*/dL = -sum |reaction|
#   (a symmetric limit enters every at-limit constraint with +1).
S_BEND_PIECES = 12


S_BEND_THETA = np.radians(6.0) * np.cos(np.pi * (np.arange(1, S_BEND_PIECES) - 0.5)
                                        / (S_BEND_PIECES - 1))


def s_bend(limit_deg=None):
    limits = None if limit_deg is None else {"bend_y": float(limit_deg)}
    return bent_problem(S_BEND_PIECES, S_BEND_THETA, limits)


def test_s_bend_free_minimum_exceeds_the_limits_used_below():
    solution = solve_at(s_bend())
    theta = solution.joints[:, 0]
    assert np.degrees(np.abs(theta).max()) > 6.0  # above both limits used below
    assert np.abs(theta + theta[::-1]).max() <= 1e-9  # antisymmetric (see above)
    assert solution.active_limits == []


@pytest.mark.slow
def test_s_bend_ends_sit_on_their_stops():
    at_limit = {}
    for limit_deg in (5.5, 5.0):
        problem = s_bend(limit_deg)
        solution = solve_at(problem)
        q = solution.joints
        limit = math.radians(limit_deg)
        # planar (psi = phi = 0) and antisymmetric
        assert np.abs(q[:, 1:3]).max() <= 1e-9
        assert np.abs(q[:, 0] + q[::-1, 0]).max() <= 1e-9
        # the first m joints exactly at +L, the last m exactly at -L, the rest inside
        on_stop = np.abs(np.abs(q[:, 0]) - limit) <= 1e-12
        m = int(np.argmin(on_stop))  # length of the leading run at the stop
        assert m >= 1
        expected = np.zeros(S_BEND_PIECES - 1, dtype=bool)
        expected[:m] = expected[-m:] = True
        assert list(on_stop) == list(expected)
        assert np.all(q[:m, 0] == pytest.approx(limit, abs=1e-12))
        assert np.all(q[-m:, 0] == pytest.approx(-limit, abs=1e-12))
        assert np.abs(q[~on_stop, 0]).max() < limit - 1e-6
        # the active limits are exactly these joints' theta, each pushing outward
        listed = {(joint, coordinate) for joint, coordinate, _ in solution.active_limits}
        assert listed == {(j + 1, "theta") for j in np.flatnonzero(on_stop)}
        for joint, _, reaction in solution.active_limits:
            assert np.sign(reaction) == np.sign(q[joint - 1, 0])
            assert abs(reaction) > 1e-6
        # envelope theorem: dE*/dL = -sum |reaction|, central difference over +-0.01 deg
        # (the active set does not change there; O(delta^2) error ~1e-5 relative)
        delta = 0.01
        e_plus = solve_at(s_bend(limit_deg + delta)).energy_J
        e_minus = solve_at(s_bend(limit_deg - delta)).energy_J
        slope = (e_plus - e_minus) / (2.0 * math.radians(delta))
        total = sum(abs(reaction) for _, _, reaction in solution.active_limits)
        assert -slope == pytest.approx(total, rel=1e-3)
        # the limit costs energy: the bounded minimum is above the free one
        assert solution.energy_J > solve_at(s_bend()).energy_J
        assert_agrees_with_slsqp(problem, solution, random_starts(problem, 6))
        at_limit[limit_deg] = m
    # a lower limit puts more joints on their stops
    assert at_limit[5.0] > at_limit[5.5]


@pytest.mark.slow
def test_arc_that_theta_alone_cannot_make_agrees_with_slsqp():
    # the 33 deg arc of 12 pieces (3 deg per joint) with |theta| <= 2.5 deg: theta alone
    # turns the end by at most 11 x 2.5 = 27.5 deg, so the guide must also bend out of
    # its plane (psi) and twist (phi); no closed form, but every theta joint is needed
    # at its stop, and the shape's mirror image in the x-z plane is a second minimum of
    # the same energy
    n, limit = 12, math.radians(2.5)
    problem = bent_problem(n, np.full(n - 1, math.radians(3.0)), limits={"bend_y": 2.5})
    solution = solve_at(problem)
    q = solution.joints
    np.testing.assert_allclose(q[:, 0], limit, rtol=0, atol=1e-12)
    assert np.abs(q[:, 1]).max() > math.radians(0.5)  # out of the plane
    assert {(j, c) for j, c, _ in solution.active_limits} == {(j, "theta") for j in range(1, n)}
    assert all(reaction > 0 for _, _, reaction in solution.active_limits)
    assert solution.n_minima >= 2
    assert solution.minima_J[1] == pytest.approx(solution.minima_J[0], rel=1e-9)
    assert solution.energy_J > 0.5 * K_Y * (n - 1) * math.radians(3.0) ** 2  # above free
    assert_agrees_with_slsqp(problem, solution, random_starts(problem, 6))


def test_sweep_from_free_to_limited_and_back():
    # the example's upper guide bends its joints by 23..25.4 deg over elevation -10..15
    # (largest 25.42 deg at 3 deg, 24.65 deg at 10 deg); with |theta|, |psi| <= 24.8 deg
    # it is free at the ends of the range and limited in between
    angles = np.arange(-10.0, 16.0, 1.0)
    free_problem = mount.problems(make_config())["upper"]
    limited_problem = mount.problems(make_config(
        {"guides.upper.limits": {"bend_y": 24.8, "bend_x": 24.8}}))["upper"]
    free = equilibrium.solve_guide(free_problem, angles)
    limited = equilibrium.solve_guide(limited_problem, angles)
    assert all(s.success for s in free + limited)
    limit = math.radians(24.8)
    kinds = []
    for f, s in zip(free, limited):
        rotations = np.abs(s.joints[:, :2])
        assert rotations.max() <= limit + 1e-12  # inside the domain D
        if np.abs(f.joints[:, :2]).max() <= limit:
            # the free minimum is inside D, so it is the bounded one as well
            assert s.energy_J == pytest.approx(f.energy_J, rel=1e-9)
            assert s.active_limits == []
            kinds.append("free")
        else:
            assert s.active_limits, s.angle_deg
            for joint, coordinate, reaction in s.active_limits:
                column = COORDINATES.index(coordinate)
                value = s.joints[joint - 1, column]
                assert abs(abs(value) - limit) <= 1e-12
                assert np.sign(reaction) == np.sign(value)  # the stop pushes back
            assert s.energy_J >= f.energy_J * (1.0 - 1e-12)  # the limit costs energy
            kinds.append("limited")
    # free, then limited, then free again
    runs = [kind for i, kind in enumerate(kinds) if i == 0 or kind != kinds[i - 1]]
    assert runs == ["free", "limited", "free"], kinds
    # the energy is continuous through both transitions: no 1-deg step jumps by more
    # than 3 % (the free curve's own steps are below 2 %), and the limit's cost stays
    # below 1 % of the energy
    energy = np.array([s.energy_J for s in limited])
    assert np.max(np.abs(np.diff(energy)) / energy[:-1]) < 0.03
    extra = energy - np.array([f.energy_J for f in free])
    assert np.max(extra / energy) < 0.01
    # two limited points against SLSQP with bounds: around feedload's shape and from
    # random starts
    for s in (limited[12], limited[14]):  # 2 and 4 deg
        assert s.active_limits
        starts = (random_starts(limited_problem, 3, spread=0.05, around=s.joints)
                  + random_starts(limited_problem, 3, spread=0.3)[1:])
        assert_agrees_with_slsqp(limited_problem, s, starts)


def test_unreachable_within_limits_says_which_limit_binds():
    problem = mount.problems(make_config(
        {"guides.upper.limits": {"bend_x": 0.5, "bend_y": 0.5}}))["upper"]
    (solution,) = equilibrium.solve_guide(problem, [0.0])
    assert not solution.success
    assert solution.message.startswith("unreachable within joint limits")
    assert re.search(r"bend|theta|psi", solution.message.split(":", 1)[1]), solution.message
