"""feedload against the independent scipy SLSQP reference (feedload.testing.reference).

The issue's requirement: at several angles of the example and of a second config written
here, SLSQP with analytic derivatives, started from many points, finds no lower energy
than feedload, and the two agree on the lowest energy to 1e-7 relative.
"""

from __future__ import annotations

import dataclasses
import functools
import json
from pathlib import Path

import numpy as np
import pytest

from feedload import loads
from feedload.config import example_config_path, load_config, parse_config
from feedload.mount import problems
from feedload.solver import solve_guide
from feedload.testing.kinematics import forward_kinematics, rot_z, target_pose
from feedload.testing.reference import (
    ORIENTATIONS,
    _error_quaternion,
    multistart_minima,
    pose_constraint,
    pose_constraint_jacobian,
    slsqp_minimum,
)

# A second mount, unlike the example: 14 and 12 pieces of other lengths and stiffnesses
# (bend_y stiffer than bend_x on the lower guide), tilted start and end directions, ends
# offset sideways, a slightly tilted train axis, a tilted elevation axis, and joint limits
# on the lower guide that are in contact at the angles tested (bend_x 9 deg; twist 12 deg).
SECOND_CONFIG = """
chain: {linear_density: 12.0, speed: 4.2, friction: 0.22}
mount:
  train_axis:     {point: [0.03, -0.02, 0], direction: [0.05, 0.03, 1]}
  elevation_axis: {point: [0.02, 0, 1.75], direction: [0.15, -1, 0.1]}
guides:
  lower:
    moves_with: train
    pieces: 14
    piece_length: 0.07
    stiffness: {bend_x: 45.0, bend_y: 65.0, twist: 15.0, axial: 2.0e5}
    limits: {bend_x: 9.0, twist: 12.0}
    start: {position: [0.16, 0.02, 0], direction: [0.1, 0, 1], normal: [1, 0.2, 0]}
    end:   {position: [0.04, 0.07, 0.84], direction: [0, 0.15, 1], normal: [1, 0, 0]}
  upper:
    moves_with: elevation
    pieces: 12
    piece_length: 0.09
    stiffness: {bend_x: 120.0, bend_y: 40.0, twist: 35.0, axial: 8.0e5}
    start: {position: [0.04, 0.07, 0.84], direction: [0, 0.15, 1], normal: [1, 0, 0]}
    end:   {position: [-0.12, 0.34, 1.66], direction: [-0.2, -0.7, 0.7], normal: [1, 0, 0.3]}
grid:
  train:     {start: -180, stop: 180, step: 5}
  elevation: {start: -10,  stop: 80,  step: 5}
"""

CONFIGS = {"example": load_config(example_config_path()), "second": parse_config(SECOND_CONFIG)}
PROBLEMS = {key: problems(config) for key, config in CONFIGS.items()}

# (config, guide, angle [deg]). Example: the angles the issue names. Second config: a
# bistable angle with limits in contact (-150), a mild one with limits in contact (70), and
# the upper guide about the tilted elevation axis (50).
CASES = [("example", "lower", 45.0), ("example", "lower", -120.0),
         ("example", "upper", 30.0), ("example", "upper", 85.0),
         ("second", "lower", -150.0), ("second", "lower", 70.0), ("second", "upper", 50.0)]

# SLSQP starts per case (zero + random). 24 find the lowest minimum at every case with
# room to spare (the lowest is hit by several starts each); raise it, never the tolerance.
STARTS = 24
# feedload's and SLSQP's lowest energies must agree to this (the requirement). Both
# converge to round-off (end pose to ~1e-15, energy change to 1e-14 J), so 1e-7 is loose.
ENERGY_RTOL = 1e-7
POSE_TOL = 1e-9  # docs/model.md section 4: the end pose holds to 1e-9 m and 1e-9 rad


@functools.cache
def feedload_solution(config, guide, angle_deg):
    return solve_guide(PROBLEMS[config][guide], [angle_deg], seeds=192)[0]


@functools.cache
def reference_minima(config, guide, angle_deg):
    return multistart_minima(PROBLEMS[config][guide], np.radians(angle_deg), starts=STARTS,
                             workers=2)


def central_differences(f, x, h=1e-6):
    return np.column_stack([(f(x + h * e) - f(x - h * e)) / (2 * h) for e in np.eye(x.size)])


@pytest.mark.parametrize("orientation", ORIENTATIONS)
@pytest.mark.parametrize("config, guide, angle_deg",
                         [("example", "lower", -120.0), ("second", "upper", 50.0)])
def test_constraint_jacobian_matches_central_differences(config, guide, angle_deg,
                                                         orientation):
    problem = PROBLEMS[config][guide]
    rng = np.random.default_rng(7)
    x = np.column_stack([rng.normal(0.0, 0.2, (problem.n_joints, 3)),
                         rng.normal(0.0, 1e-3, problem.n_joints)]).ravel()
    angle = np.radians(angle_deg)
    jac = pose_constraint_jacobian(problem, x, angle, orientation)
    fd = central_differences(lambda y: pose_constraint(problem, y, angle, orientation), x)
    # central differences with h = 1e-6 are good to ~1e-10 here (h^2 truncation, eps/h
    # round-off) against entries of order 1, so 1e-7 relative leaves a wide margin
    for rows in (slice(0, 3), slice(3, 6)):  # position [m], then orientation [-]
        scale = np.abs(jac[rows]).max()
        np.testing.assert_allclose(jac[rows], fd[rows], rtol=1e-7, atol=1e-7 * scale)


def test_error_quaternion_is_the_forward_kinematics_rotation():
    """The quaternion chain and the matrix chain give the same A = R_target^T R_end."""
    problem = PROBLEMS["example"]["upper"]
    joints = np.random.default_rng(3).normal(0.0, 0.3, (problem.n_joints, 4))
    target_R, _ = target_pose(problem, np.radians(30.0))
    w, x, y, z = _error_quaternion(problem, joints, target_R)
    quaternion_matrix = np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
    frames, _ = forward_kinematics(problem, joints)
    np.testing.assert_allclose(quaternion_matrix, target_R.T @ frames[-1], atol=1e-13)


def test_a_half_turn_orientation_error_is_not_a_success():
    """The skew constraint vanishes at a 180-degree error; such a point must be rejected."""
    problem = PROBLEMS["example"]["upper"]
    angle = np.radians(85.0)
    solved = slsqp_minimum(problem, angle)
    assert solved.success
    # the same end position with the end frame turned half round its z axis: the solved
    # joints satisfy the skew constraint exactly and miss the orientation by pi
    flipped = dataclasses.replace(problem, end_R=problem.end_R @ rot_z(np.pi))
    assert np.abs(pose_constraint(flipped, solved.joints.ravel(), angle, "skew")).max() < 1e-12
    result = slsqp_minimum(flipped, angle, solved.joints, orientation="skew")
    assert not result.success
    assert result.rotation_error_rad > 3.0


def test_finite_difference_baseline_finds_the_same_minimum():
    problem = PROBLEMS["example"]["upper"]
    angle = np.radians(85.0)
    analytic = slsqp_minimum(problem, angle)
    baseline = slsqp_minimum(problem, angle, derivatives="finite-difference")
    assert analytic.success and baseline.success
    assert baseline.position_error_m <= POSE_TOL and baseline.rotation_error_rad <= POSE_TOL
    # 2-point gradients carry ~1e-8 relative noise; the converged energies differ by ~1e-11
    assert baseline.energy_J == pytest.approx(analytic.energy_J, rel=1e-8)


@pytest.mark.parametrize("config, guide, angle_deg", CASES)
@pytest.mark.slow
def test_slsqp_finds_no_lower_energy_than_feedload(config, guide, angle_deg):
    solution = feedload_solution(config, guide, angle_deg)
    assert solution.success, solution.message
    assert solution.position_error_m <= POSE_TOL
    assert solution.rotation_error_rad <= POSE_TOL
    minima = reference_minima(config, guide, angle_deg)
    assert minima, "SLSQP found no minimum"
    assert all(m.position_error_m <= POSE_TOL and m.rotation_error_rad <= POSE_TOL
               for m in minima)
    energies = [m.energy_J for m in minima]
    assert min(energies) >= solution.energy_J * (1 - ENERGY_RTOL), (
        f"SLSQP found {min(energies)!r} J below feedload's {solution.energy_J!r} J "
        f"(feedload minima {solution.minima_J}, SLSQP minima {energies})")
    assert min(energies) == pytest.approx(solution.energy_J, rel=ENERGY_RTOL)


# Independent minima for the example mount, from outside the project (shared/reference/):
# SLSQP with analytic derivatives from 17 starts, end pose to 1e-9, made for
# configs/naval30.yaml, which is the packaged example (configs/ links to the packaged copy).
REFERENCE_FILE = (Path(__file__).resolve().parents[2].parent / "shared" / "reference"
                  / "naval30_minima.json")
REFERENCE = json.loads(REFERENCE_FILE.read_text()) if REFERENCE_FILE.exists() else None


@pytest.mark.skipif(REFERENCE is None, reason=f"no reference file {REFERENCE_FILE}")
@pytest.mark.parametrize("guide", ["lower", "upper"])
def test_example_matches_shared_reference_minima(guide):
    config = CONFIGS["example"]
    chain = config.chain
    problem = PROBLEMS["example"][guide]
    mismatches = []
    for entry in REFERENCE[guide]:
        solution = feedload_solution("example", guide, float(entry["angle_deg"]))
        assert solution.success, solution.message
        _, centres = forward_kinematics(problem, solution.joints)
        friction = float(loads.paper_friction(centres, chain.linear_density, chain.speed,
                                              chain.friction, problem.piece_length))
        # tolerances as the file states them: 1e-6 relative on energy, 1e-5 on friction
        # (friction, a sum of curvatures, is more sensitive to the joints than the energy)
        if solution.energy_J != pytest.approx(entry["energy_J"], rel=1e-6):
            mismatches.append(f"{entry['angle_deg']} deg: energy {solution.energy_J!r} J, "
                              f"reference {entry['energy_J']!r} J")
        if friction != pytest.approx(entry["friction_N"], rel=1e-5):
            mismatches.append(f"{entry['angle_deg']} deg: friction {friction!r} N, "
                              f"reference {entry['friction_N']!r} N")
    assert not mismatches, "; ".join(mismatches)
