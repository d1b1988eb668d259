"""Where a guide's lowest branch loses stability as its weight grows (issue 29, "Done
means" 6: ``study --vary guides.lower.mass_per_piece=0:0.5:0.05`` on the example).

The reference is the normal form of a fold, known without feedload: along a branch of
minima that ends at a fold at the parameter m*, the smallest eigenvalue of the reduced
Hessian vanishes like sqrt(m* - m). So, with the fold located by the continuation, the
smallest eigenvalue of the dense reduced Hessian (the test oracle of the certificate:
Householder null-space basis, gravity's exact Hessian) at m* - 4 d is twice that at
m* - d, to the order of the next term of the expansion (relative O(sqrt(d)), a few %
at these d; the tolerance 15 % leaves room for the fold's location error, 1e-4 of the
range). Past the fold the branch has no minimum: Newton from the last wrench either
fails or lands on a different shape.
"""

from __future__ import annotations

import numpy as np
import pytest

from feedload import load_config
from feedload.mount import guide_gravity
from feedload.solver import kernels
from feedload.solver.problem import piece_weights
from feedload.solver.sagging import follow_weight
from feedload.workflows.point import solve_guide_direction
from tests.conftest import invoke

EXAMPLE = "configs/naval30.yaml"
TRAIN_DEG = 180.0  # where the example's lowest lower-guide minimum folds near 0.2 kg


def _smallest_reduced_eigenvalue(problem, angle_rad, weights, wrench, joints):
    guide = problem.arrays._replace(weights=weights, heavy=True)
    targets = problem.targets([angle_rad])
    target = kernels.Target(targets.R[0], targets.r[0])
    status, _, lam, q = kernels.newton(guide, problem.n_joints, wrench, target, 40)
    assert status == kernels.CONVERGED
    screws = kernels.empty_screws(problem.n_joints)
    kernels.shape_screws(guide, q, target, screws)
    N = 4 * problem.n_joints
    reduced = kernels.dense_reduced_hessian_heavy(
        screws.axes, screws.pivots, screws.is_rotation, screws.centres[-1], lam,
        np.tile(problem.stiffness, problem.n_joints), screws.jacobian,
        np.zeros(N, dtype=bool), screws.centres, weights)
    return float(np.linalg.eigvalsh(reduced)[0]), lam, q


@pytest.fixture(scope="module")
def lowest_at_180():
    config = load_config(EXAMPLE)
    direction = solve_guide_direction(config, "lower", TRAIN_DEG, workers=1)
    gravity = guide_gravity(config, "lower")
    problem = direction.problem
    return problem, direction.solution, lambda m: piece_weights(problem.n_pieces, m * gravity)


def test_the_lowest_branch_folds_and_its_stiffness_vanishes_like_a_square_root(
        lowest_at_180):
    problem, solution, weights_at = lowest_at_180
    angle = np.radians(TRAIN_DEG)
    reached, folded = follow_weight(problem, angle, solution.wrench, solution.joints,
                                    weights_at, 0.0, 0.5, resolution=1e-5)
    assert folded and 0.1 < reached < 0.3
    # walk up to the fold along the branch, then read the smallest eigenvalue
    values = {}
    lam, q = solution.wrench, solution.joints
    for d in (0.04, 0.01):
        for m in np.linspace(0.0, reached - d, 40)[1:]:
            value, lam, q = _smallest_reduced_eigenvalue(problem, angle, weights_at(m), lam,
                                                         q)
        values[d] = value
    assert values[0.04] > values[0.01] > 0.0
    assert values[0.04] / values[0.01] == pytest.approx(2.0, rel=0.15)


def test_past_the_fold_the_branch_has_no_minimum(lowest_at_180):
    problem, solution, weights_at = lowest_at_180
    angle = np.radians(TRAIN_DEG)
    reached, _ = follow_weight(problem, angle, solution.wrench, solution.joints, weights_at,
                               0.0, 0.5, resolution=1e-5)
    before, _ = follow_weight(problem, angle, solution.wrench, solution.joints, weights_at,
                              0.0, reached, resolution=1e-5)
    assert before == pytest.approx(reached)
    # the same continuation asked to go 2 % past the fold stops at it
    again, folded = follow_weight(problem, angle, solution.wrench, solution.joints,
                                  weights_at, 0.0, reached * 1.02, resolution=1e-5)
    assert folded and again == pytest.approx(reached, rel=1e-3)


def test_study_reports_where_the_lowest_branch_folds(tmp_path):
    from feedload.workflows import study
    vary, grid = "guides.lower.mass_per_piece=0:0.5:0.25", ("150:180:15", "0:30:30")
    plan = study.plan_study(load_config(EXAMPLE), [vary], train=grid[0], elevation=grid[1])
    (record,) = study.weight_folds(plan, workers=1)
    assert (record.field, record.guide, record.axis, record.angles) == (
        "guides.lower.mass_per_piece", "lower", "train", 3)
    folds = dict(record.folds)
    # the branch the first test follows folds there too, at the same mass
    assert 0.1 < folds[TRAIN_DEG] < 0.3
    assert record.first[1] == min(folds.values())
    result = invoke("study", EXAMPLE, "--vary", vary, "--train", grid[0], "--elev", grid[1],
                    "-o", tmp_path / "study")
    assert result.exit_code == 0, result.output
    assert study.weight_fold_text(record) in result.output.splitlines()
