"""Reliability: joint limits, geometry that cannot work, bad input, interrupted runs.

The four parts of the reliability issue, in order:

1. *Joint limits* (docs/model.md section 4, the domain D). Bounded answers whose structure is
   known without the code (a limit that does not bind, a planar S-bend whose ends sit on
   their stops, a circular arc that theta alone cannot make), a sweep that crosses from
   free to limited and back, and agreement with scipy SLSQP *with bounds* from many
   starts, on the energy to 1e-7 (relative).
2. *Geometry that cannot work*: targets out of reach, unreachable within the limits, and
   degenerate input (parallel normal and direction, a zero axis, 2 pieces, identical start
   and end).
3. *Bad input from every door*: a hypothesis property test over mutated configs (loader
   and ``feedload validate``), numeric edge cases, and bad CLI options.
4. *Interrupted and repeated runs*: atomic writes, a sweep killed with SIGKILL and
   resumed, and ``--jobs 1`` against ``--jobs 2``.

Library bugs found while writing these tests were fixed; the tests that found them stay as
regression tests.
"""

from __future__ import annotations

import copy
import json
import math
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
import yaml
from click.testing import CliRunner
from conftest import (
    config_text,
    count_solves,
    error_lines,
    example_data,
    make_config,
    no_traceback,
    pose,
)
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from feedload import io, mount
from feedload.cli.group import main
from feedload.config import ConfigError, example_config_path, parse_config
from feedload.solver import equilibrium, kernels
from feedload.testing import kinematics
from feedload.testing.reference import slsqp_minimum

EXAMPLE_PATH = str(example_config_path())
Z_AXIS = [0.0, 0.0, 1.0]
X_AXIS = [1.0, 0.0, 0.0]
L_PIECE = 0.08  # example piece length [m]
K_Y = 30.0  # example bend_y stiffness [N m/rad] (theta)
POSE_TOL = 1e-9  # docs/model.md section 4: what counts as holding the end pose [m], [rad]
ENERGY_RTOL = 1e-7  # the issue: agreement with SLSQP on the energy
SEED = 20261214
SWEEP_NAMES = ("loadmap.parquet", "lower.parquet", "upper.parquet", "attitudes.parquet",
               "branches.parquet")


def invoke(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def one_line_error(result, *fragments):
    """Exit code 2, no traceback, exactly one ``Error:`` line holding every fragment."""
    assert result.exit_code == 2, result.output
    no_traceback(result)
    (line,) = error_lines(result)
    for fragment in fragments:
        assert fragment in line, line
    return line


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


# ============================================================================ 1. joint limits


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
                column = equilibrium.COORDINATES.index(coordinate)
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


# ============================================================ 2. geometry that cannot work

UPPER_START = np.array([0.10, 0.0, 1.80])


def upper_target(end_position, elevation_deg):
    """The example's elevation axis (point (0, 0, 2.6), direction -y) turning a point by
    the right-hand rule (Rodrigues, written out here)."""
    k = np.array([0.0, -1.0, 0.0])
    p = np.array([0.0, 0.0, 2.6])
    v = np.asarray(end_position, dtype=float) - p
    a = math.radians(elevation_deg)
    return p + v * math.cos(a) + np.cross(k, v) * math.sin(a) + k * (k @ v) * (1 - math.cos(a))


@pytest.mark.parametrize("case", ["unlimited slide", "axial limit"])
def test_target_out_of_reach_is_refused_per_point_with_the_numbers(tmp_path, case):
    if case == "unlimited slide":
        # the upper end 1 m higher; straight length 11 x 0.08 = 0.88 m, plus 5 %
        end, limits, available = [-0.15, 0.25, 3.45], None, 0.88 * 1.05
    else:
        # 0.27 m higher, slide limited to +-1 mm per joint: 0.88 + 11 x 0.001 m
        end, limits, available = [-0.15, 0.25, 2.72], {"axial": [-0.001, 0.001]}, 0.891
    changes = {"guides.upper.end": pose(end, [0, -0.6, 0.8], [1, 0, 0])}
    if limits:
        changes["guides.upper.limits"] = limits
    path = tmp_path / "far.yaml"
    path.write_text(config_text(changes))
    out = tmp_path / "out"
    result = invoke("sweep", path, "-o", out, "--train", "0:10:10", "--elev", "0:20:10",
                    "--jobs", 2, "--quiet")
    assert result.exit_code == 1, result.output  # failed cells
    no_traceback(result)
    loadmap = pd.read_parquet(out / "loadmap.parquet")
    assert len(loadmap) == 2 * 3 and not loadmap["ok"].any()
    assert loadmap["total_load_N"].isna().all()  # no load, never a NaN passed as one
    upper = pd.read_parquet(out / "upper.parquet")
    for row in upper.itertuples():
        distance = np.linalg.norm(upper_target(end, row.angle_deg) - UPPER_START)
        assert distance > available
        assert not row.ok and row.load_N != row.load_N  # null load
        assert "unreachable" in row.message
        assert f"{distance:.4f} m" in row.message and f"{available:.4f} m" in row.message
        assert ("axial limit" in row.message) == (case == "axial limit")
        cells = loadmap[loadmap["elevation_deg"] == row.angle_deg]
        assert all(row.message in message for message in cells["message"])
    # feedload validate says the same before any solve
    result = invoke("validate", path)
    assert result.exit_code == 1, result.output
    no_traceback(result)
    (line,) = [x for x in result.output.splitlines() if x.startswith("upper guide")]
    assert "UNREACHABLE" in line and f"available {available:.4f} m" in line
    grid = np.arange(-10.0, 86.0, 1.0)  # the config grid of the example
    worst = max(np.linalg.norm(upper_target(end, a) - UPPER_START) for a in grid)
    assert f"needs {worst:.4f} m" in line


TIGHT = {"bend_x": 0.5, "bend_y": 0.5, "twist": 0.5}


def test_limits_that_nothing_can_reach_within_fail_per_point(tmp_path):
    # the upper guide must turn its end by 36.9 deg (direction (0, -0.6, 0.8)) and
    # more with elevation; 11 joints of at most 0.5 deg in every rotation cannot
    path = tmp_path / "tight.yaml"
    path.write_text(config_text({"guides.upper.limits": TIGHT}))
    out = tmp_path / "out"
    result = invoke("sweep", path, "-o", out, "--train", "0:0:1", "--elev", "0:20:10",
                    "--jobs", 2, "--quiet")
    assert result.exit_code == 1, result.output
    no_traceback(result)
    upper = pd.read_parquet(out / "upper.parquet")
    assert len(upper) == 3 and not upper["ok"].any() and upper["load_N"].isna().all()
    assert all(m.startswith("unreachable within joint limits") for m in upper["message"])
    assert (upper["status"] == "not_reachable_within_limits").all()
    lower = pd.read_parquet(out / "lower.parquet")
    assert lower["ok"].all() and (lower["status"] == "ok").all()  # the other guide is fine
    loadmap = pd.read_parquet(out / "loadmap.parquet")
    assert not loadmap["ok"].any() and loadmap["total_load_N"].isna().all()
    assert all("upper: unreachable within joint limits" in m for m in loadmap["message"])
    assert (loadmap["status"] == "not_reachable_within_limits").all()


def test_unreachable_within_limits_says_which_limit_binds():
    problem = mount.problems(make_config(
        {"guides.upper.limits": {"bend_x": 0.5, "bend_y": 0.5}}))["upper"]
    (solution,) = equilibrium.solve_guide(problem, [0.0])
    assert not solution.success
    assert solution.message.startswith("unreachable within joint limits")
    assert re.search(r"bend|theta|psi", solution.message.split(":", 1)[1]), solution.message


DEGENERATE = [
    ({"guides.upper.start.normal": [0, 0, 2]}, "guides.upper.start.normal",
     "must not be parallel to direction"),
    ({"guides.lower.end.normal": [0, 0, -1]}, "guides.lower.end.normal",
     "must not be parallel to direction"),
    ({"mount.train_axis.direction": [0, 0, 0]}, "mount.train_axis.direction",
     "must be a non-zero vector"),
    ({"mount.elevation_axis.direction": [0.0, 0.0, 0.0]}, "mount.elevation_axis.direction",
     "must be a non-zero vector"),
    ({"guides.lower.start.direction": [0, 0, 0]}, "guides.lower.start.direction",
     "must be a non-zero vector"),
    ({"guides.upper.pieces": 2}, "guides.upper.pieces", "must be an integer >= 3"),
]


@pytest.mark.parametrize("changes, field, message", DEGENERATE,
                         ids=[case[1] for case in DEGENERATE])
def test_degenerate_geometry_is_a_clear_error_from_every_door(tmp_path, changes, field,
                                                              message):
    text = config_text(changes)
    with pytest.raises(ConfigError) as caught:
        parse_config(text)
    assert caught.value.field == field and message in caught.value.message
    path = tmp_path / "degenerate.yaml"
    path.write_text(text)
    for args in (["validate", path],
                 ["sweep", path, "-o", tmp_path / "out"],
                 ["point", "--config", path, "--train", 0, "--elev", 0]):
        one_line_error(invoke(*args), f"{field}: {message}")
    assert not (tmp_path / "out").exists()


CLOSED = pose([0.2, 0.0, 0.0], Z_AXIS, X_AXIS)  # the lower guide's start pose


@pytest.mark.parametrize("pieces", [3, 12])
def test_guide_closing_on_itself_gives_an_answer_or_a_clear_failure(tmp_path, pieces):
    # end pose = start pose at train 0 (a distance of 0); at train 10 the end is 35 mm
    # away. Each point must be certified or refused: no crash, no division by zero, no
    # NaN load marked ok
    path = tmp_path / "closed.yaml"
    path.write_text(config_text({"guides.lower.pieces": pieces, "guides.lower.end": CLOSED}))
    result = invoke("validate", path)  # 3 pieces cannot reach the end at train 180
    assert result.exit_code in (0, 1), result.output
    no_traceback(result)
    out = tmp_path / "out"
    result = invoke("sweep", path, "-o", out, "--train", "0:10:10", "--elev", "0:0:1",
                    "--jobs", 2, "--quiet")
    assert result.exit_code in (0, 1), result.output
    no_traceback(result)
    lower = pd.read_parquet(out / "lower.parquet")
    assert list(lower["angle_deg"]) == [0.0, 10.0]
    for row in lower.itertuples():
        if row.ok:
            assert np.isfinite([row.energy_J, row.load_N, row.friction_N]).all()
            assert row.constraint_residual <= POSE_TOL
        else:
            assert row.message and row.load_N != row.load_N
    loadmap = pd.read_parquet(out / "loadmap.parquet")
    good = loadmap[loadmap["ok"]]
    assert np.isfinite(good[["lower_load_N", "upper_load_N", "total_load_N"]].to_numpy()).all()
    assert loadmap.loc[~loadmap["ok"], "total_load_N"].isna().all()


def closed_energy_bound(pieces, joints):
    """Energy [J] of a configuration known in closed form to close the guide on itself
    (checked here by forward kinematics), and the problem."""
    problem = lower_problem(pieces=pieces, end=CLOSED)
    frames, centres = kinematics.forward_kinematics(problem, joints)
    assert np.abs(centres[-1] - CLOSED["position"]).max() <= 1e-12
    assert np.abs(frames[-1] - np.eye(3)).max() <= 1e-12
    return problem, kinematics.energy(problem, joints)


def test_closed_guide_of_25_pieces_is_no_higher_than_the_circle():
    # 24 joints of 15 deg each about y make a closed regular 24-gon: E = 1/2 k_y 24
    # (pi/12)^2 = 24.674 J. The solver's lowest minimum can be no higher (it is the
    # circle itself, or a lower one); not the guide crushed to zero length (38400 J)
    circle = np.zeros((24, 4))
    circle[:, 0] = 2.0 * math.pi / 24
    problem, bound = closed_energy_bound(25, circle)
    (solution,) = equilibrium.solve_guide(problem, [0.0])
    assert solution.success, solution.message
    assert solution.energy_J <= bound * (1 + 1e-9), (solution.energy_J, bound)


FOLD = np.array([[math.pi, 0, 0, 0], [-math.pi, 0, 0, 0]])  # 3 pieces folded back


def test_the_fold_of_a_closed_three_piece_guide_is_a_certified_minimum():
    # theta_1 = 180 deg sends piece 1 back along -z, theta_2 = -180 deg turns it forward
    # again: r_2 = r_0 - l e_z + l e_z = r_0 and R_2 = I, E = 1/2 k_y 2 pi^2 = 296.09 J.
    # Its multipliers solve k q = J^T lambda; feedload's own certificate calls it a
    # stable minimum (reduced Hessian positive definite)
    problem, energy = closed_energy_bound(3, FOLD)
    assert energy == pytest.approx(K_Y * math.pi**2, rel=1e-12)
    jac = kinematics.pose_jacobian(problem, FOLD)
    k_q = np.tile(problem.stiffness, 2) * FOLD.ravel()
    lam = np.linalg.lstsq(jac.T, k_q, rcond=None)[0]
    assert np.abs(jac.T @ lam - k_q).max() <= 1e-9 * np.abs(k_q).max()
    target_R, target_r = problem.targets([0.0])
    row = np.empty(kernels.CERT_SIZE)
    kernels.certify_one(problem.chain, FOLD, lam, target_R[0], target_r[0], row)
    cert = kernels.Certificate.from_row(row)
    assert cert.holds_pose(1e-12) and cert.stable


def test_closed_three_piece_guide_is_not_reported_crushed():
    problem, bound = closed_energy_bound(3, FOLD)
    (solution,) = equilibrium.solve_guide(problem, [0.0])
    # either a clear per-point failure, or an answer no higher than the certified fold
    assert not solution.success or solution.energy_J <= bound * (1 + 1e-9), (
        solution.energy_J, bound)


# ===================================================================== 3. bad input

EXAMPLE = example_data()


def _paths(node, prefix=""):
    """Every dotted path of the example (mappings and list elements)."""
    out = []
    items = node.items() if isinstance(node, dict) else (
        enumerate(node) if isinstance(node, list) else ())
    for key, value in items:
        path = f"{prefix}.{key}" if prefix else str(key)
        out.append(path)
        out += _paths(value, path)
    return out


PATHS = _paths(EXAMPLE)
_nan, _inf = float("nan"), float("inf")
numbers = st.one_of(
    st.floats(min_value=-1e12, max_value=1e12),
    st.integers(min_value=-10**12, max_value=10**12),
    st.sampled_from([0, 0.0, -0.0, -1, 1, 2, 3, 180, 181, 1e-300, -1e-12, _nan, _inf, -_inf]),
)
values = st.one_of(
    numbers,
    st.sampled_from([None, True, False, "", "abc", "1.0", "nan", "train", "elevation",
                     "paper", "capstan", [], {}, [0, 0, 0], [1, 0, 0], [0, 0, 1],
                     [1, 2], [1, 2, 3, 4], [_nan, 0, 1], [0, "x", 1]]),
    st.text(max_size=8),
    st.lists(numbers, max_size=4),
    st.dictionaries(st.sampled_from(["start", "stop", "step", "point", "direction",
                                     "position", "normal", "bend_x", "bend_y", "twist",
                                     "axial", "x"]), numbers, max_size=4),
)
KEYS = st.text(alphabet="abcdefghijklmnopqrstuvwxyz_", min_size=1, max_size=8)
mutation = st.one_of(
    st.tuples(st.just("set"), st.sampled_from(PATHS), values),
    st.tuples(st.just("delete"), st.sampled_from(PATHS), st.none()),
    st.tuples(st.just("add"), st.sampled_from([""] + PATHS), st.tuples(KEYS, values)),
)


def _node(data, parts):
    node = data
    for part in parts:
        if isinstance(node, dict) and part in node:
            node = node[part]
        elif isinstance(node, list) and part.isdigit() and int(part) < len(node):
            node = node[int(part)]
        else:
            return None
    return node


def _apply(data, kind, path, payload):
    """Apply one mutation; the dotted path it touched, or None if it no longer applies."""
    parts = path.split(".") if path else []
    if kind == "add":
        node = _node(data, parts)
        key, value = payload
        if not isinstance(node, dict) or key in node:
            return None
        node[key] = value
        return f"{path}.{key}" if path else key
    parent = _node(data, parts[:-1])
    last = parts[-1]
    if isinstance(parent, dict) and last in parent:
        if kind == "set":
            parent[last] = payload
        else:
            del parent[last]
        return path
    if isinstance(parent, list) and last.isdigit() and int(last) < len(parent):
        if kind == "set":
            parent[int(last)] = payload
        else:
            del parent[int(last)]
        return path
    return None


def _related(field, touched):
    """The error names a touched field, one inside or around it, or a sibling (a cross
    check such as 'normal parallel to direction' or 'stop < start')."""
    def parent(path):
        return path.rsplit(".", 1)[0] if "." in path else ""
    for path in touched:
        if (field == path or field.startswith(path + ".") or path.startswith(field + ".")
                or parent(field) == parent(path)):
            return True
    return False


WHOLE_FILE = ("invalid YAML", "the configuration is empty", "the top level must be a mapping")


@pytest.fixture(scope="module")
def scratch(tmp_path_factory):
    return tmp_path_factory.mktemp("configs") / "config.yaml"


def _check_loader_and_validate(text, path, touched):
    """parse_config and `feedload validate` agree; both answer in one line, never crash."""
    try:
        config = parse_config(text)
        error = None
    except ConfigError as err:
        config, error = None, err
    if error is not None:
        text_of = str(error)
        assert "\n" not in text_of
        if error.field:
            assert text_of.startswith(f"{error.field}: ")
            if touched is not None:
                assert _related(error.field, touched), (error.field, touched)
        else:
            assert error.message.startswith(WHOLE_FILE), text_of
    path.write_text(text, encoding="utf-8")
    result = invoke("validate", path)
    no_traceback(result)
    if error is not None:
        line = one_line_error(result)
        assert line == f"Error: config {path}: {error}"
    else:
        assert result.exit_code in (0, 1), result.output
        assert result.output.startswith(f"config {path}: valid")
        assert (result.exit_code == 1) == ("UNREACHABLE" in result.output)
        assert config is not None


@settings(max_examples=150, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(mutations=st.lists(mutation, min_size=1, max_size=3),
       top=st.tuples(st.integers(0, 9), values))
def test_mutated_configs_succeed_or_fail_in_one_line(scratch, mutations, top):
    # numbers stay within +-1e12 here: larger magnitudes hit the overflow bugs pinned by
    # the xfail tests below, and would make this property fail for a known reason
    data = copy.deepcopy(EXAMPLE)
    touched = [p for kind, path, payload in mutations
               if (p := _apply(data, kind, path, payload)) is not None]
    if top[0] == 9:
        data, touched = top[1], None  # one time in ten: the whole document replaced
    text = yaml.safe_dump(data, sort_keys=False, allow_unicode=True)
    _check_loader_and_validate(text, scratch, touched)


YAML_NOISE = st.text(alphabet=":{}[]-#&*!|>'\"%@`, \t\n?\\abc019.", min_size=1, max_size=6)


@settings(max_examples=60, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(where=st.floats(min_value=0.0, max_value=1.0), noise=YAML_NOISE,
       cut=st.booleans())
def test_corrupted_yaml_succeeds_or_fails_in_one_line(scratch, where, noise, cut):
    text = config_text()
    at = int(where * len(text))
    text = text[:at] + noise + ("" if cut else text[at:])  # inserted noise, or truncated
    _check_loader_and_validate(text, scratch, None)


@pytest.mark.parametrize("text, message", [
    ("chain: [1, 2\n", "invalid YAML"),
    ("chain:\n  speed: 1\n  speed: 2\n", "invalid YAML: duplicate key 'speed'"),
    ("", "the configuration is empty"),
    ("- 1\n- 2\n", "the top level must be a mapping"),
    ("\tchain: 1\n", "invalid YAML"),
])
def test_malformed_yaml_is_one_line(tmp_path, text, message):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    one_line_error(invoke("validate", path), message)


@pytest.mark.parametrize("changes, field", [
    ({"chain.speed": "fast"}, "chain.speed"),
    ({"chain.speed": float("nan")}, "chain.speed"),
    ({"chain.linear_density": float("inf")}, "chain.linear_density"),
    ({"chain.linear_density": 0}, "chain.linear_density"),
    ({"guides.lower.piece_length": -0.08}, "guides.lower.piece_length"),
    ({"guides.lower.pieces": 25.0}, "guides.lower.pieces"),
    ({"guides.upper.stiffness.axial": None}, "guides.upper.stiffness.axial"),
    ({"guides.upper.start.position": [0, 0]}, "guides.upper.start.position"),
    ({"guides.upper.limits": {"bend_x": 0}}, "guides.upper.limits.bend_x"),
    ({"guides.upper.limits": {"axial": [0.01, 0.02]}}, "guides.upper.limits.axial"),
    ({"guides.upper.colour": "red"}, "guides.upper.colour"),
    ({"grid.train": {"start": 0, "stop": 0, "step": 0}}, "grid.train.step"),
    ({"grid.train": {"start": 0, "stop": 10, "step": 20}}, "grid.train.step"),
    ({"grid.elevation": {"start": 10, "stop": 0, "step": 1}}, "grid.elevation.stop"),
    ({"grid.elevation": {"start": 0, "stop": 10}}, "grid.elevation.step"),
    ({"load_model": "exact"}, "load_model"),
])
def test_bad_fields_name_the_field(tmp_path, changes, field):
    path = tmp_path / "bad.yaml"
    path.write_text(config_text(changes))
    one_line_error(invoke("validate", path), f"{field}: ")


def test_grid_whose_span_overflows_is_a_config_error():
    text = config_text({"grid.train": {"start": -1e308, "stop": 1e308, "step": 1.0}})
    with pytest.raises(ConfigError) as caught:
        parse_config(text)
    assert caught.value.field.startswith("grid.train")


def test_absurd_piece_count_is_a_config_error(tmp_path):
    path = tmp_path / "pieces.yaml"
    path.write_text(config_text({"guides.upper.pieces": 10**400}))
    one_line_error(invoke("validate", path), "guides.upper.pieces")


@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")
@pytest.mark.parametrize("field", ["mount.train_axis.direction",
                                   "guides.upper.start.direction",
                                   "guides.upper.start.normal"])
def test_huge_direction_is_a_unit_vector_or_an_error(field):
    text = config_text({field: [1e200, 1e200, 0.0] if field.endswith("normal")
                        else [0.0, 1e200, 1e200]})
    try:
        config = parse_config(text)
    except ConfigError as err:
        assert err.field == field
        return
    parts = field.split(".")
    if parts[0] == "mount":
        vector = getattr(config.mount, parts[1]).direction
    else:
        vector = getattr(config.guides[parts[1]].start, parts[3])
    assert np.linalg.norm(vector) == pytest.approx(1.0)


@pytest.mark.parametrize("option, value, hint", [
    ("--train", "10:0:1", "--train"),
    ("--train", "a:b", "--train"),
    ("--elev", "0:10:20", "--elev"),
    ("--train", "0:inf:1", "--train"),
    ("--jobs", "0", "--jobs"),
    ("--jobs", "-2", "--jobs"),
])
def test_bad_options_are_one_line_click_errors(tmp_path, option, value, hint):
    out = tmp_path / "out"
    one_line_error(invoke("sweep", EXAMPLE_PATH, "-o", out, option, value), hint)
    assert not out.exists()


@pytest.mark.parametrize("where", ["a file", "under a file"])
def test_output_that_cannot_be_a_directory_is_a_click_error(tmp_path, where):
    blocker = tmp_path / "somefile"
    blocker.write_text("not a directory\n")
    out = blocker if where == "a file" else blocker / "sub"
    one_line_error(invoke("sweep", EXAMPLE_PATH, "-o", out, "--train", "0:0:1",
                          "--elev", "0:0:1"), "--output")
    assert blocker.read_text() == "not a directory\n"


def _unwritable_directory(tmp_path):
    """An existing directory this process cannot create files in. Root ignores
    permission bits, so as root take /proc (procfs refuses new entries even to root)."""
    if os.geteuid() != 0:
        directory = tmp_path / "read-only"
        directory.mkdir()
        directory.chmod(0o555)
        return directory
    if Path("/proc/self").is_dir():
        return Path("/proc")
    pytest.skip("running as root without /proc: no directory is unwritable")


def test_unwritable_output_directory_is_a_click_error(tmp_path):
    out = _unwritable_directory(tmp_path)
    one_line_error(invoke("sweep", EXAMPLE_PATH, "-o", out, "--train", "0:0:1",
                          "--elev", "0:0:1", "--jobs", 1), "--output")


# =========================================================== 4. interrupted and repeated runs


def test_a_write_that_dies_midway_leaves_no_file_under_the_final_name(tmp_path, monkeypatch):
    frame = pd.DataFrame({"x": [1.0, 2.0]})
    target = tmp_path / "table.parquet"
    earlier = tmp_path / "earlier.parquet"
    io.write_table(frame, earlier, {"units": {}})
    before = earlier.read_bytes()

    def dies_midway(table, where, **kwargs):
        Path(where).write_bytes(b"PAR1 half a file")
        raise KeyboardInterrupt  # what a Ctrl-C in the middle of the write looks like

    monkeypatch.setattr(pq, "write_table", dies_midway)
    for path in (target, earlier):
        with pytest.raises(KeyboardInterrupt):
            io.write_table(frame * 2, path, {"units": {}})
    assert not target.exists()
    assert earlier.read_bytes() == before  # the earlier complete file is untouched
    assert sorted(p.name for p in tmp_path.iterdir()) == ["earlier.parquet"]  # no temp left


# upper guide on a 0.02 deg grid (4751 angles): several seconds of solving after the
# lower guide's checkpoint appears, so that the kill lands inside the upper solve
KILL_GRID = ("--train", "-20:20:1", "--elev", "-10:85:0.02")
PART = re.compile(r"^\.(loadmap|lower|upper|attitudes|branches)\.parquet\..+\.part$"
                  r"|^\.summary\.json\..+\.part$")


def _same_outputs(a, b):
    for name in SWEEP_NAMES:
        left, right = pq.read_table(a / name), pq.read_table(b / name)
        assert left.schema.metadata == right.schema.metadata, name
        pd.testing.assert_frame_equal(left.to_pandas(), right.to_pandas(), check_exact=True)
    assert (a / "loadmap.parquet").read_bytes() == (b / "loadmap.parquet").read_bytes()
    summaries = [json.loads((d / "summary.json").read_text()) for d in (a, b)]
    for summary in summaries:
        summary.pop("wall_time_s")
        summary.pop("created_utc")   # when each run wrote it
        summary.pop("checksum")      # the seal over both (feedload.io.SEAL)
    assert summaries[0] == summaries[1]


def test_sweep_killed_and_resumed_equals_an_uninterrupted_run(tmp_path, monkeypatch,
                                                              small_mount):
    monkeypatch.setenv("FEEDLOAD_NO_CACHE", "1")  # every run solves (a cache hit is vacuous)
    killed = tmp_path / "killed"
    process = subprocess.Popen(
        [sys.executable, "-m", "feedload", "sweep", small_mount, "-o", str(killed),
         *KILL_GRID, "--jobs", "2", "--quiet"],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    chunk = killed / ".feedload-checkpoint" / "lower.npz"
    try:
        deadline = time.monotonic() + 240
        while not chunk.exists() and process.poll() is None and time.monotonic() < deadline:
            time.sleep(0.02)
        assert chunk.exists(), "the lower guide's checkpoint never appeared"
        assert process.poll() is None, "the sweep ended before it could be killed"
        os.kill(process.pid, signal.SIGKILL)
        assert process.wait(timeout=30) == -signal.SIGKILL
    finally:
        if process.poll() is None:
            os.kill(process.pid, signal.SIGKILL)
            process.wait()
        process.stderr.close()
    # nothing half-written under a final name: the killed run was still solving, so
    # there is no output at all yet, only the checkpoint, the dead run's lock (and perhaps
    # temporary files)
    for entry in killed.iterdir():
        assert entry.name in (".feedload-checkpoint", ".feedload-lock") \
            or PART.match(entry.name), entry.name
    finished = {p.stem for p in (killed / ".feedload-checkpoint").glob("*.npz")}
    assert "lower" in finished

    # resume in this process, counting which guides are solved again
    solved = count_solves(monkeypatch)
    result = invoke("sweep", small_mount, "-o", killed, *KILL_GRID, "--jobs", 2, "--quiet",
                    "--resume")
    assert result.exit_code == 0, result.output
    assert "taking over the lock of a run that is gone" in result.output
    assert solved == [g for g in ("lower", "upper") if g not in finished]  # only the chunk
    assert not (killed / ".feedload-checkpoint").exists()  # cleared when done
    assert not [p for p in killed.iterdir() if p.name.endswith(".part")]

    reference = tmp_path / "reference"
    result = invoke("sweep", small_mount, "-o", reference, *KILL_GRID, "--jobs", 2,
                    "--quiet")
    assert result.exit_code == 0, result.output
    _same_outputs(killed, reference)


def test_sweeps_with_one_and_two_jobs_write_identical_bytes(tmp_path, monkeypatch,
                                                           small_mount):
    monkeypatch.setenv("FEEDLOAD_NO_CACHE", "1")  # every run solves (a cache hit is vacuous)
    outputs = []
    for jobs in (1, 2):
        out = tmp_path / f"jobs{jobs}"
        result = invoke("sweep", small_mount, "-o", out, "--train", "-40:40:10",
                        "--elev", "0:30:10", "--jobs", jobs, "--quiet")
        assert result.exit_code == 0, result.output
        outputs.append(out)
    for name in SWEEP_NAMES:  # no timestamp in the metadata: the files are the same bytes
        assert (outputs[0] / name).read_bytes() == (outputs[1] / name).read_bytes(), name
