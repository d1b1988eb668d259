"""A guide whose end pose is its start pose (or near it): each point is certified or refused,
never a crash, a division by zero or a NaN load marked ok; the closed guide is no higher
than the circle, and its fold is a certified minimum.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from conftest import (
    config_text,
    invoke,
    make_config,
    no_traceback,
    pose,
)

from feedload import mount
from feedload.solver import equilibrium, kernels
from feedload.testing import kinematics

Z_AXIS = [0.0, 0.0, 1.0]


X_AXIS = [1.0, 0.0, 0.0]


K_Y = 30.0  # example bend_y stiffness [N m/rad] (theta)


POSE_TOL = 1e-9  # docs/model.md section 4: what counts as holding the end pose [m], [rad]


def lower_problem(**fields):
    """Solver problem of the example's lower guide with some fields replaced."""
    config = make_config({f"guides.lower.{key}": value for key, value in fields.items()})
    return mount.problems(config)["lower"]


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
    kernels.certify_one(problem.arrays, FOLD, lam, kernels.Target(target_R[0], target_r[0]), row)
    cert = kernels.Certificate.from_row(row)
    assert cert.holds_pose(1e-12) and cert.stable


def test_closed_three_piece_guide_is_not_reported_crushed():
    problem, bound = closed_energy_bound(3, FOLD)
    (solution,) = equilibrium.solve_guide(problem, [0.0])
    # either a clear per-point failure, or an answer no higher than the certified fold
    assert not solution.success or solution.energy_J <= bound * (1 + 1e-9), (
        solution.energy_J, bound)
