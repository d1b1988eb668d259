"""The O(n) stability certificate against two dense reduced Hessians.

References, both O(n^3) and computed from the joint coordinates:

- the dense reduced Hessian that certify_one used before the O(n) route
  (kernels.dense_reduced_hessian: analytic Lagrangian Hessian, Householder null space);
- an independent numpy one: forward kinematics written here from docs/model.md section 3, the
  Hessian of the Lagrangian by central differences of its gradient K q - J(q)^T lambda,
  scipy's null space of the free columns of J, numpy's eigvalsh.

States: equilibria that Newton on the end wrench reaches from many pseudo-random wrenches
(minima and saddles with up to dozens of negative directions), on the example's guides, on
guides of 5 to 200 pieces, and with joint limits that hold coordinates at a stop. The
counts of negative eigenvalues must agree exactly. Only eigenvalues away from zero can be
counted: states whose smallest |eigenvalue| is within 1e-10 of the largest (1e-6 for the
finite differences) are left out of the count comparison (the number kept is asserted).
The stable/unstable verdict of certify_one is compared with the dense test on all.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import make_config
from scipy.linalg import null_space

from feedload.mount import guide_axis
from feedload.solver import guide_problem, kernels, solve_branches, stability
from feedload.solver.multistart import wrench_seeds

# eigenvalues this close to zero (relative to the largest) are not counted [-]: the dense
# eigenvalues carry round-off ~ 1e-16 of the largest, the finite-difference ones ~ 1e-9
COUNT_GAP = 1e-10
NUMPY_GAP = 1e-6
# central-difference step for the numpy Hessian [rad] or [m]: truncation ~ h^2, round-off
# ~ 1e-16 / h, both far below COUNT_GAP
FD_STEP = 1e-6


def _rot(axis, angle):
    c, s = np.cos(angle), np.sin(angle)
    if axis == 0:
        return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    if axis == 1:
        return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def _world_jacobian(problem, q):
    """(6, N) end-point velocity and world angular velocity per coordinate (numpy)."""
    R = problem.start_R.copy()
    r = problem.start_r.copy()
    axes, pivots, rotation = [], [], []
    for theta, psi, phi, dz in q:
        y_axis = R[:, 1]
        R1 = R @ _rot(1, theta)
        x_axis = R1[:, 0]
        R2 = R1 @ _rot(0, psi) @ _rot(2, phi)
        for axis in (y_axis, x_axis, R2[:, 2]):
            axes.append(axis)
            pivots.append(r.copy())
            rotation.append(True)
        axes.append(R2[:, 2])
        pivots.append(r.copy())
        rotation.append(False)
        r = r + R2[:, 2] * (problem.piece_length + dz)
        R = R2
    jac = np.empty((6, len(axes)))
    for c, (a, p, rot) in enumerate(zip(axes, pivots, rotation)):
        jac[:3, c] = np.cross(a, r - p) if rot else a
        jac[3:, c] = a if rot else 0.0
    return jac


def _held(problem, q):
    """Coordinates at a stop, by certify_one's rule."""
    flat = q.ravel()
    lo = np.tile(problem.lower, q.shape[0])
    hi = np.tile(problem.upper, q.shape[0])
    with np.errstate(invalid="ignore"):
        at_hi = np.isfinite(hi) & (flat >= hi - 1e-12 * np.maximum(1.0, np.abs(hi)))
        at_lo = np.isfinite(lo) & (flat <= lo + 1e-12 * np.maximum(1.0, np.abs(lo)))
    return at_hi | at_lo


def numpy_reduced_eigenvalues(problem, q, lam):
    """Eigenvalues of the reduced Hessian, independent of the package's kernels."""
    k = np.tile(problem.stiffness, q.shape[0])
    flat = q.ravel()
    N = flat.size
    hess = np.empty((N, N))
    for c in range(N):
        step = np.zeros(N)
        step[c] = FD_STEP
        plus = _world_jacobian(problem, (flat + step).reshape(q.shape)).T @ lam
        minus = _world_jacobian(problem, (flat - step).reshape(q.shape)).T @ lam
        hess[:, c] = -(plus - minus) / (2 * FD_STEP)
    hess = 0.5 * (hess + hess.T) + np.diag(k)
    free = ~_held(problem, q)
    Z = null_space(_world_jacobian(problem, q)[:, free])
    return np.linalg.eigvalsh(Z.T @ hess[np.ix_(free, free)] @ Z)


def kernel_inputs(problem, q):
    n, N = q.shape[0] + 1, q.size
    frames, centres = np.empty((n, 3, 3)), np.empty((n, 3))
    kernels.forward_kinematics(q, problem.start_R, problem.start_r, problem.piece_length,
                                frames, centres)
    axes, pivots = np.empty((N, 3)), np.empty((N, 3))
    is_rotation = np.empty(N, dtype=np.bool_)
    kernels.joint_screws(q, frames, centres, axes, pivots, is_rotation)
    jac = np.empty((6, N))
    kernels.pose_jacobian(axes, pivots, is_rotation, centres[-1], jac)
    return axes, pivots, is_rotation, centres[-1].copy(), jac


def equilibria(problem, angle_deg, count, scale=1.0):
    """Distinct equilibria that Newton reaches from ``count`` start wrenches at
    ``angle_deg``: list of (target_R, target_r, q, lam)."""
    target_R, target_r = problem.targets([np.radians(angle_deg)])
    found = []
    for start in wrench_seeds(problem, count) * scale:
        lam, q = np.empty(6), np.empty((problem.n_joints, 4))
        status, _ = kernels.newton_solve(problem.arrays, start,
                                         kernels.Target(target_R[0], target_r[0]),
                                         kernels.NewtonSettings(40, 0.0, False), lam, q,
                                         np.empty(6), np.empty((6, 6)))
        if status == kernels.CONVERGED and not any(
                np.abs(q - other[2]).max() < 1e-6 for other in found):
            found.append((target_R[0], target_r[0], q, lam))
    return found


def marched_equilibria(problem, count, scale=1.0):
    """Equilibria for any n: the march balances a given end wrench joint by joint (the
    spring laws, clipped at the stops), so (q, lam) is an equilibrium of the end pose it
    reaches. list of (target_R, target_r, q, lam)."""
    found = []
    for lam in wrench_seeds(problem, count)[1:] * scale:
        q = np.empty((problem.n_joints, 4))
        kernels.march(problem.arrays, lam, kernels.Target(problem.end_R, problem.end_r), q,
                      np.empty(6), np.empty((6, 6)), False)
        frames = np.empty((problem.n_pieces, 3, 3))
        centres = np.empty((problem.n_pieces, 3))
        kernels.forward_kinematics(q, problem.start_R, problem.start_r, problem.piece_length,
                                    frames, centres)
        # the march refers the moment to problem.end_r; certify_one to the end it reached
        moment = lam[3:] + np.cross(problem.end_r - centres[-1], lam[:3])
        found.append((frames[-1].copy(), centres[-1].copy(), q,
                      np.concatenate([lam[:3], moment])))
    return found


def compare(problem, states, with_numpy=6):
    """Assert that every route counts the same negative directions; return the counts.

    The numpy reference runs on the first ``with_numpy`` states (None: all)."""
    counts = []
    k = np.tile(problem.stiffness, problem.n_joints)
    for number, (target_R, target_r, q, lam) in enumerate(states):
        axes, pivots, is_rotation, end_r, jac = kernel_inputs(problem, q)
        held = _held(problem, q)
        negative, zero, unsure = stability.reduced_inertia(jac, lam, k, held)
        dense = np.linalg.eigvalsh(kernels.dense_reduced_hessian(
            axes, pivots, is_rotation, end_r, lam, k, jac, held))
        gap = np.abs(dense).min() / np.abs(dense).max()
        row = np.empty(kernels.CERT_SIZE)
        kernels.certify_one(problem.arrays, q, lam, kernels.Target(target_R, target_r), row)
        cert = kernels.Certificate.from_row(row)
        assert cert.position_error_m < 1e-9 and cert.rotation_error_rad < 1e-9 \
            and cert.stationarity < 1e-8  # an equilibrium
        assert cert.dual_feasible  # the stops push, never pull
        # the certificate's verdict is the dense Cholesky test's, always
        dense_ok = kernels.dense_stable(axes, pivots, is_rotation, end_r, lam, k, jac, held)
        assert cert.stable == dense_ok
        assert cert.n_active_limits == int(held.sum())
        if gap < COUNT_GAP:
            continue
        assert not unsure
        assert zero == 0
        assert negative == int((dense < 0).sum()), dense[:4]
        if (with_numpy is None or number < with_numpy) and gap >= NUMPY_GAP:
            reference = numpy_reduced_eigenvalues(problem, q, lam)
            assert negative == int((reference < 0).sum()), reference[:4]
            np.testing.assert_allclose(reference, dense, rtol=1e-5,
                                       atol=1e-5 * np.abs(dense).max())
        counts.append(negative)
    return counts


def _problem(changes, name="lower"):
    config = make_config(changes)
    return guide_problem(config.guides[name], guide_axis(config, name))


@pytest.mark.parametrize("name", ["lower", "upper"])
def test_example_minima_and_saddles(name):
    """The example's minima at 45 deg and the saddles Newton finds beside them."""
    problem = _problem({}, name)
    minima = solve_branches(problem, [45.0], seeds=24, search_range_deg=(15.0, 75.0),
                            folds=False).minima[0]
    assert minima
    target_R, target_r = problem.targets([np.radians(45.0)])
    states = [(target_R[0], target_r[0], m.joints, m.wrench) for m in minima]
    assert compare(problem, states) == [0] * len(minima)
    states = []
    for angle in (-100.0, 20.0, 45.0, 80.0):
        for scale in (0.3, 1.0):
            states += equilibria(problem, angle, 32, scale)
    counts = compare(problem, states)
    assert len(counts) >= 0.8 * len(states)
    assert max(counts) >= 2 and 0 in counts  # saddles of several indices were tested


@pytest.mark.parametrize("pieces", [5, 12, 40, 80])
def test_refined_guides(pieces):
    """Guides of the example's length cut into 5 ... 80 pieces (k scaled as EI / l)."""
    length = 24 * 0.08
    scale = 0.08 / (length / (pieces - 1))
    stiffness = {"bend_x": 80.0 * scale, "bend_y": 30.0 * scale, "twist": 25.0 * scale,
                 "axial": 5.0e5 * scale}
    problem = _problem({"guides.lower.pieces": pieces,
                        "guides.lower.piece_length": length / (pieces - 1),
                        "guides.lower.stiffness": stiffness})
    states = marched_equilibria(problem, 13, scale=0.5) + marched_equilibria(problem, 13, 2.0)
    counts = compare(problem, states, with_numpy=None if pieces <= 12 else 3)
    assert len(counts) >= 0.7 * len(states)
    assert max(counts) >= 2 and 0 in counts


def test_two_hundred_pieces():
    """A 200-piece guide: the O(n) count against the dense and the numpy reduced Hessians."""
    length = 24 * 0.08
    scale = 0.08 / (length / 199)
    stiffness = {"bend_x": 80.0 * scale, "bend_y": 30.0 * scale, "twist": 25.0 * scale,
                 "axial": 5.0e5 * scale}
    problem = _problem({"guides.lower.pieces": 200, "guides.lower.piece_length": length / 199,
                        "guides.lower.stiffness": stiffness})
    states = marched_equilibria(problem, 7, scale=0.5)
    counts = compare(problem, states, with_numpy=1)
    assert len(counts) >= 4 and max(counts) >= 2


@pytest.mark.parametrize("limits", [{"bend_x": 4.0, "twist": 3.0},
                                    {"bend_y": 3.0, "axial": [-1e-4, 1e-4]}])
def test_active_limits(limits):
    """Coordinates at a stop are fixed: left out of the test, as certify_one does."""
    problem = _problem({"guides.lower.limits": limits})
    states = equilibria(problem, 20.0, 32) + marched_equilibria(problem, 25, 0.5)
    held = [int(_held(problem, q).sum()) for _, _, q, _ in states]
    assert max(held) >= 3  # some states really have coordinates at a stop
    counts = compare(problem, states)
    assert len(counts) >= 0.7 * len(states)
    assert max(counts) >= 2 and 0 in counts


def test_a_coordinate_without_a_stop_is_free_for_the_bounded_last_resort():
    """Regression: the free mask once computed -inf + 1e-9 * inf = NaN for a coordinate
    without a stop and so counted it as held, which starved the last resort's wrench fit."""
    from feedload.solver.bounded import free_coordinates
    inf = np.inf
    lo = np.array([-inf, -0.1, -0.1, -inf])
    hi = np.array([inf, 0.1, inf, 0.2])
    x = np.array([5.0, 0.1, -0.05, 0.2])     # free, at its upper stop, free, at its stop
    with np.errstate(invalid="raise"):
        np.testing.assert_array_equal(free_coordinates(x, lo, hi), [True, False, True, False])
