"""Physics of the guide equilibrium (docs/model.md sections 3-5) against answers known without the code.

Each reference value carries a comment saying where it comes from and why its tolerance is
what it is. Recurring tolerance arguments:

- Newton stops at an end-pose error of 1e-12 m / 1e-12 rad (``kernels.POSE_TOL``); the
  joint coordinates of a well-conditioned problem are then right to about 1e-12 rad, so
  1e-9 leaves three orders of margin while still failing any real error (a wrong branch or
  a wrong formula moves them by > 1e-3).
- "Exactly zero" quantities (joints of a straight guide, off-plane components of a planar
  problem) are round-off: 1e-12 is ~1e4 ulps of the O(1) quantities involved.
- Central finite differences with step h have truncation O(h^2) and round-off O(eps/h);
  with h ~ 1e-6 both are ~1e-10 relative, so 1e-7 .. 1e-6 is safe.

Configs are built as YAML text from the example (conftest.py) and parsed by parse_config.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from conftest import make_config, pose
from scipy.linalg import null_space

from feedload import loads, mount
from feedload.solver import equilibrium, kernels, multistart, pieces
from feedload.testing import kinematics

EXAMPLE = make_config()
EXAMPLE_PROBLEMS = mount.problems(EXAMPLE)
CHAIN = EXAMPLE.chain
K = EXAMPLE_PROBLEMS["lower"].stiffness  # (k_y, k_x, k_z, k_d) of the example's lower guide
L_PIECE = 0.08  # example piece length [m]
Z_AXIS = np.array([0.0, 0.0, 1.0])
X_AXIS = np.array([1.0, 0.0, 0.0])


def lower_problem(**fields):
    """Problem of the example's lower guide with some of its fields replaced."""
    config = make_config({f"guides.lower.{key}": value for key, value in fields.items()})
    return mount.problems(config)["lower"]


def solve_one(problem, angle_deg, seeds=48):
    (solution,) = equilibrium.solve_guide(problem, [angle_deg], seeds=seeds)
    assert solution.success, solution.message
    return solution


def friction_of(problem, joints):
    """Paper-model F2 [N] of a solved guide (model section 5)."""
    _, centres = kinematics.forward_kinematics(problem, joints)
    return float(loads.paper_friction(centres, CHAIN.linear_density, CHAIN.speed,
                                      CHAIN.friction, problem.piece_length))


def rotation_vector(R):
    return kinematics.rotation_vector(R)


# ----------------------------------------------------------------------------- 1. straight guide


def test_straight_guide_has_zero_energy_zero_joints_and_no_friction():
    # a tilted straight guide: end = start + (n-1) l d, same frame as the start
    n = 25
    direction = np.array([1.0, 2.0, 3.0]) / np.linalg.norm([1.0, 2.0, 3.0])
    start = np.array([0.2, -0.1, 0.3])
    end = start + (n - 1) * L_PIECE * direction
    problem = lower_problem(pieces=n, start=pose(start, direction, Z_AXIS),
                            end=pose(end, direction, Z_AXIS))
    solution = solve_one(problem, 0.0)
    # reference: the straight guide is the unique zero of E >= 0 that meets the end pose,
    # so E = 0 and every joint is 0; what is left is round-off of forming the target
    assert solution.energy_J < 1e-20
    assert np.abs(solution.joints).max() <= 1e-12
    assert solution.energy_J == min(solution.minima_J)
    # reference: collinear centres contribute nothing to F2 (model section 5); |a x b| of
    # round-off-collinear centres is ~1e-17 m^2, so F2 ~ 1e-14 N at most
    assert friction_of(problem, solution.joints) <= 1e-12


# ----------------------------------------------------------------------------- 2. circular arc


def arc_problem(n=12, alpha_deg=60.0):
    """Guide from the origin along z (normal x) whose end is the end of an equal-angle
    chain bending alpha in total about y: the prescribed planar bend of a circular arc."""
    start = pose([0.0, 0.0, 0.0], Z_AXIS, X_AXIS)
    straight = pose([0.0, 0.0, (n - 1) * L_PIECE], Z_AXIS, X_AXIS)
    placeholder = lower_problem(pieces=n, start=start, end=straight)
    theta = math.radians(alpha_deg) / (n - 1)
    joints = np.zeros((n - 1, 4))
    joints[:, 0] = theta
    frames, centres = kinematics.forward_kinematics(placeholder, joints)
    problem = lower_problem(pieces=n, start=start,
                            end=pose(centres[-1], frames[-1][:, 2], frames[-1][:, 0]))
    return problem, theta


def test_planar_bend_is_a_circular_arc_of_equal_joint_angles():
    problem, theta = arc_problem()
    solution = solve_one(problem, 0.0)
    q = solution.joints
    # reference: a pure moment M e_y (F = 0) bends every joint by M / k_y about the same
    # axis and meets this end pose exactly; with no force along the guide dz = 0, and no
    # twist or out-of-plane bend is needed (psi = phi = 0). Small bends make this uniform
    # moment solution the lowest minimum. Tolerances: see the module docstring.
    np.testing.assert_allclose(q[:, 0], theta, rtol=0, atol=1e-9)
    assert np.abs(q[:, 1:3]).max() <= 1e-12
    # reference: the end wrench is the pure moment k_y theta about y, no force
    k_y = problem.stiffness[0]
    np.testing.assert_allclose(solution.wrench, [0, 0, 0, 0, k_y * theta, 0],
                               rtol=0, atol=1e-9 * k_y * theta)
    # reference: the axial spring law dz_j = F . t_j / k_d (model section 4), t_j = R_j e_z; with
    # F ~ 0 it is tiny: |F| <= 1e-9 k_y theta ~ 3e-9 N over k_d = 5e5 N/m gives < 1e-14 m
    frames, centres = kinematics.forward_kinematics(problem, q)
    spring = frames[1:, :, 2] @ solution.wrench[:3] / problem.stiffness[3]
    np.testing.assert_allclose(q[:, 3], spring, rtol=0, atol=1e-15)
    assert np.abs(q[:, 3]).max() <= 1e-12
    # reference: energy 1/2 k_y (n-1) theta^2 (model section 4 with theta the only coordinate);
    # the joints are right to ~1e-12 rad (Newton's pose tolerance), ~1e-11 of theta, so
    # the energy to ~2e-11 relative; 1e-9 leaves margin
    assert solution.energy_J == pytest.approx(0.5 * k_y * q.shape[0] * theta**2, rel=1e-9)

    # centres: the chain is planar (y = 0) and consecutive centres are chords of length
    # l + dz turning by theta each, so they lie on one circle of radius
    # R = (l + dz) / (2 sin(theta / 2)) (chord geometry)
    assert np.abs(centres[:, 1]).max() <= 1e-12
    radius = (problem.piece_length + q[:, 3].mean()) / (2.0 * math.sin(theta / 2.0))
    # fitted circle (algebraic least squares in the x-z plane): x^2 + z^2 + D x + E z + F = 0
    x, z = centres[:, 0], centres[:, 2]
    A = np.column_stack([x, z, np.ones_like(x)])
    D, E, _ = np.linalg.lstsq(A, -(x**2 + z**2), rcond=None)[0]
    centre = np.array([-D / 2.0, -E / 2.0])
    distances = np.hypot(x - centre[0], z - centre[1])
    # 1e-10 m: the centres are right to ~1e-12 m; the radius is ~0.84 m
    np.testing.assert_allclose(distances, radius, rtol=0, atol=1e-10)
    # reference: the first chord leaves the origin at angle theta from z towards +x
    # (Ry(theta) e_z = (sin, 0, cos)); a chord turns by half its subtended angle from the
    # tangent, so the circle's tangent at the origin is at theta/2 and its centre lies at
    # R (cos(theta/2), -sin(theta/2)) in (x, z)
    expected_centre = radius * np.array([math.cos(theta / 2.0), -math.sin(theta / 2.0)])
    np.testing.assert_allclose(centre, expected_centre, rtol=0, atol=1e-10)
    # reference: circle through three consecutive centres = the same circle: kappa = 1/R;
    # the curvature formula is exact up to round-off of |a x b| (~1e-15 relative here)
    np.testing.assert_allclose(loads.circle_curvature(centres), 1.0 / radius, rtol=1e-9)


# ----------------------------------------------------------------------------- 3. pure twist


def test_pure_twist_about_the_guide_axis_spreads_equally():
    # a straight guide lying on the train axis (z through the origin): turning its end by
    # train beta twists it about its own axis; the end centre stays put
    n, beta_deg = 25, 60.0
    problem = lower_problem(pieces=n, start=pose([0, 0, 0], Z_AXIS, X_AXIS),
                            end=pose([0, 0, (n - 1) * L_PIECE], Z_AXIS, X_AXIS))
    solution = solve_one(problem, beta_deg)
    q = solution.joints
    beta = math.radians(beta_deg)
    k_y, k_x, k_z, _ = problem.stiffness
    # reference: a pure torque T about z turns every joint by T / k_z about the same axis
    # (a uniform shaft), theta = psi = dz = 0 exactly; sum phi_j = beta
    np.testing.assert_allclose(q[:, 2], beta / (n - 1), rtol=0, atol=1e-9)
    assert np.abs(q[:, [0, 1, 3]]).max() <= 1e-12
    bending = 0.5 * float(np.sum(k_y * q[:, 0] ** 2 + k_x * q[:, 1] ** 2))
    assert bending <= 1e-20
    # reference: E = 1/2 k_z (n-1) (beta/(n-1))^2 = 1/2 k_z beta^2 / (n-1); the reaction
    # is the shaft's torque k_z beta / (n-1) about z (GJ beta / L of a continuous shaft)
    assert solution.energy_J == pytest.approx(0.5 * k_z * beta**2 / (n - 1), rel=1e-9)
    np.testing.assert_allclose(solution.wrench, [0, 0, 0, 0, 0, k_z * beta / (n - 1)],
                               rtol=0, atol=1e-9 * k_z * beta)


# ----------------------------------------------------------------------------- 4. symmetry


def test_lower_guide_is_mirror_symmetric_in_train():
    problem = EXAMPLE_PROBLEMS["lower"]
    # precondition of the reference: start, end and train axis are symmetric about y = 0
    assert problem.start_r[1] == 0.0 and problem.end_r[1] == 0.0
    np.testing.assert_array_equal(problem.start_R, np.eye(3))  # direction z, normal x
    np.testing.assert_array_equal(problem.end_R, np.eye(3))
    np.testing.assert_array_equal(problem.axis_point, [0, 0, 0])
    np.testing.assert_array_equal(problem.axis_direction, [0, 0, 1])
    angles = [30.0, -30.0, 45.0, -45.0, 100.0, -100.0, 150.0, -150.0]
    solutions = equilibrium.solve_guide(problem, angles)
    assert all(s.success for s in solutions)
    # reference: the mirror y -> -y maps the target at +a onto the target at -a and every
    # admissible shape onto one of equal energy (E is even in each coordinate) and equal
    # centre geometry, so the lowest minima and F2 agree. 1e-9: two independent Newton
    # solves, each exact to ~1e-12
    for plus, minus in zip(solutions[::2], solutions[1::2]):
        assert plus.energy_J == pytest.approx(minus.energy_J, rel=1e-9)
        assert friction_of(problem, plus.joints) == pytest.approx(
            friction_of(problem, minus.joints), rel=1e-9)
        # and the -a shape is the +a shape mirrored: y of every centre flips
        _, centres_plus = kinematics.forward_kinematics(problem, plus.joints)
        _, centres_minus = kinematics.forward_kinematics(problem, minus.joints)
        np.testing.assert_allclose(centres_minus, centres_plus * [1.0, -1.0, 1.0],
                                   rtol=0, atol=1e-9)


# ----------------------------------------------------------------------------- 5. derivatives


def random_joints(problem, seed=7):
    rng = np.random.default_rng(seed)
    q = rng.normal(0.0, 0.15, (problem.n_joints, 4))
    q[:, 3] = rng.normal(0.0, 1e-3, problem.n_joints)
    return q


def end_pose(problem, q):
    frames, centres = kinematics.forward_kinematics(problem, q)
    return frames[-1], centres[-1]


def test_numpy_pose_jacobian_matches_finite_differences():
    problem = EXAMPLE_PROBLEMS["lower"]
    q = random_joints(problem)
    jac = kinematics.pose_jacobian(problem, q)
    fd = np.empty_like(jac)
    h = 1e-6
    flat = q.ravel()
    for c in range(flat.size):
        step = np.zeros_like(flat)
        step[c] = h
        R_plus, r_plus = end_pose(problem, (flat + step).reshape(q.shape))
        R_minus, r_minus = end_pose(problem, (flat - step).reshape(q.shape))
        fd[:3, c] = (r_plus - r_minus) / (2 * h)
        # world angular velocity: R(q+h) R(q-h)^T = exp(2 h [w]x) + O(h^3)
        fd[3:, c] = rotation_vector(R_plus @ R_minus.T) / (2 * h)
    # reference: finite differences of model section 3's forward kinematics; central differences
    # with h = 1e-6 are good to ~1e-10 relative
    assert np.abs(fd - jac).max() <= 1e-7 * np.abs(jac).max()
    # each column is 1e-7-right on its own too, not just the largest entries
    col_err = np.abs(fd - jac).max(axis=0)
    assert np.all(col_err <= 1e-7 * np.maximum(np.abs(jac).max(axis=0), 1e-3))


def numba_kinematics(problem, q):
    """The compiled kinematics as production calls it: frames, centres, screws, Jacobian."""
    return pieces.chain_screws(problem, q)


def test_compiled_kinematics_agree_with_numpy():
    problem = EXAMPLE_PROBLEMS["upper"]
    q = random_joints(problem, seed=11)
    frames, centres, _, _, is_rotation, jac, _ = numba_kinematics(problem, q)
    ref_frames, ref_centres = kinematics.forward_kinematics(problem, q)
    # reference: the numpy kinematics, itself checked against finite differences above;
    # two implementations of the same products differ by round-off only (~1e-15)
    np.testing.assert_allclose(frames, ref_frames, rtol=0, atol=1e-13)
    np.testing.assert_allclose(centres, ref_centres, rtol=0, atol=1e-13)
    ref_jac = kinematics.pose_jacobian(problem, q)
    assert np.abs(jac - ref_jac).max() <= 1e-12 * np.abs(ref_jac).max()
    np.testing.assert_array_equal(is_rotation, np.tile([True, True, True, False], q.shape[0]))


def run_march(problem, lam, target_R, target_r, lower=None, upper=None):
    if lower is not None:
        problem = dataclasses.replace(problem, lower=lower, upper=upper)
    q = np.empty((problem.n_joints, 4))
    residual = np.empty(6)
    jacobian = np.empty((6, 6))
    kernels.march(problem.arrays, np.asarray(lam, dtype=float),
                  kernels.Target(target_R, target_r), q, residual, jacobian, True)
    return q, residual, jacobian


WRENCH_STEPS = np.array([1e-5, 1e-5, 1e-5, 1e-6, 1e-6, 1e-6])  # [N], [N m]


@pytest.mark.parametrize("limited", [False, True], ids=["free", "limited"])
def test_march_jacobian_matches_finite_differences(limited):
    problem = EXAMPLE_PROBLEMS["lower"]
    target_R, target_r = kinematics.target_pose(problem, math.radians(45.0))
    rng = np.random.default_rng(5)
    lam = np.concatenate([rng.normal(0.0, 20.0, 3), rng.normal(0.0, 3.0, 3)])
    lower = upper = None
    if limited:
        # tight stops so that some coordinates are clipped (their derivative is 0)
        lower = np.radians([-4.0, -90.0, -2.0, 0.0])
        upper = np.radians([4.0, 90.0, 2.0, 0.0])
        lower[3], upper[3] = -2e-5, 2e-5
    q, _, jacobian = run_march(problem, lam, target_R, target_r, lower, upper)
    if limited:
        clipped = np.isclose(q, lower) | np.isclose(q, upper)
        assert clipped.sum() >= 5 and (~clipped).sum() >= 5
    fd = np.empty((6, 6))
    for p in range(6):
        step = np.zeros(6)
        step[p] = WRENCH_STEPS[p]
        q_plus, res_plus, _ = run_march(problem, lam + step, target_R, target_r, lower, upper)
        q_minus, res_minus, _ = run_march(problem, lam - step, target_R, target_r, lower, upper)
        fd[:3, p] = (res_plus[:3] - res_minus[:3]) / (2 * step[p])
        # the rotation rows are the end piece's world angular velocity (vee(dR R^T)), which
        # equals d(residual) only where the residual is zero; difference the end frames
        R_plus, _ = end_pose(problem, q_plus)
        R_minus, _ = end_pose(problem, q_minus)
        fd[3:, p] = rotation_vector(R_plus @ R_minus.T) / (2 * step[p])
    # reference: central differences of the march itself (h ~ 1e-6 relative to the wrench)
    scale = np.abs(jacobian).max(axis=0)
    assert np.all(np.abs(fd - jacobian).max(axis=0) <= 1e-6 * scale)


def test_march_jacobian_is_the_residual_derivative_at_a_solution():
    problem = EXAMPLE_PROBLEMS["lower"]
    solution = solve_one(problem, 45.0)
    target_R, target_r = kinematics.target_pose(problem, math.radians(45.0))
    q, residual, jacobian = run_march(problem, solution.wrench, target_R, target_r)
    # the march from the solution's wrench reproduces the solution
    assert np.abs(residual).max() <= 1e-9
    np.testing.assert_allclose(q, solution.joints, rtol=0, atol=1e-12)
    fd = np.empty((6, 6))
    for p in range(6):
        step = np.zeros(6)
        step[p] = WRENCH_STEPS[p]
        _, res_plus, _ = run_march(problem, solution.wrench + step, target_R, target_r)
        _, res_minus, _ = run_march(problem, solution.wrench - step, target_R, target_r)
        fd[:, p] = (res_plus - res_minus) / (2 * step[p])
    scale = np.abs(jacobian).max(axis=0)
    assert np.all(np.abs(fd - jacobian).max(axis=0) <= 1e-6 * scale)


def library_hessian(problem, q, lam):
    _, centres, axes, pivots, is_rotation, _, _ = numba_kinematics(problem, q)
    N = axes.shape[0]
    hess = np.empty((N, N))
    kernels.lagrangian_hessian(axes, pivots, is_rotation, centres[-1], np.asarray(lam, float),
                                np.tile(problem.stiffness, problem.n_joints), hess)
    return hess


def fd_lagrangian_hessian(problem, q, lam, h=1e-6):
    """d/dq (k q - J(q)^T lambda) by central differences of kinematics.generalised_forces."""
    k = np.tile(problem.stiffness, problem.n_joints)
    flat = q.ravel()

    def gradient(x):
        return k * x - kinematics.generalised_forces(problem, x.reshape(q.shape), lam).ravel()

    out = np.empty((flat.size, flat.size))
    for c in range(flat.size):
        step = np.zeros_like(flat)
        step[c] = h
        out[:, c] = (gradient(flat + step) - gradient(flat - step)) / (2 * h)
    return out


def test_lagrangian_hessian_matches_finite_differences_at_a_random_point():
    problem = EXAMPLE_PROBLEMS["upper"]
    q = random_joints(problem, seed=3)
    rng = np.random.default_rng(4)
    lam = np.concatenate([rng.normal(0.0, 20.0, 3), rng.normal(0.0, 3.0, 3)])
    hess = library_hessian(problem, q, lam)
    fd = fd_lagrangian_hessian(problem, q, lam)
    # reference: FD of the generalised forces (round-off ~1e-10 of the axial 5e5 N/m
    # diagonal); the rotation blocks are ~10-100, so compare entrywise with an absolute
    # floor of 1e-6 relative to the largest bending stiffness
    assert np.abs(hess - fd).max() <= 1e-6 * problem.stiffness[:3].max()


def test_reduced_hessian_at_a_minimum_is_symmetric_and_matches_finite_differences():
    problem = EXAMPLE_PROBLEMS["lower"]
    solution = solve_one(problem, 45.0)
    q, lam = solution.joints, solution.wrench
    Z = null_space(kinematics.pose_jacobian(problem, q))
    assert Z.shape == (q.size, q.size - 6)
    reduced = Z.T @ library_hessian(problem, q, lam) @ Z
    # reference: a second derivative is symmetric; on the constraints' tangent space the
    # Lagrangian Hessian is the energy's second variation along the constraint manifold
    assert np.abs(reduced - reduced.T).max() <= 1e-8 * np.abs(reduced).max()
    fd = Z.T @ fd_lagrangian_hessian(problem, q, lam) @ Z
    assert np.abs(reduced - fd).max() <= 1e-6 * np.abs(fd).max()
    # and it is a minimum: positive definite (its smallest eigenvalue well above round-off)
    eig = np.linalg.eigvalsh(0.5 * (fd + fd.T))
    assert eig[0] > 1e-6 * eig[-1]


# ----------------------------------------------------------------------------- 6. stability


def test_certificate_separates_stable_and_unstable_equilibria():
    problem = EXAMPLE_PROBLEMS["lower"]
    angle = math.radians(45.0)
    target_R, target_r = problem.targets([angle])
    seeds = multistart.wrench_seeds(problem, 192)
    count = seeds.shape[0]
    lam = np.empty_like(seeds)
    q = np.empty((count, problem.n_joints, 4))
    status = np.empty(count, dtype=np.int64)
    iterations = np.empty(count, dtype=np.int64)
    index = np.zeros(count, dtype=np.int64)
    kernels.newton_batch(problem.arrays, seeds, index, kernels.Target(target_R, target_r), 40,
                         lam, q, status, iterations)
    converged = np.flatnonzero(status == kernels.CONVERGED)
    # distinct equilibria only (same joints to 1e-6)
    distinct = []
    for b in converged:
        if not any(np.abs(q[b] - q[d]).max() <= 1e-6 for d in distinct):
            distinct.append(b)
    verdicts = {True: 0, False: 0}
    stable_energies = []
    row = np.empty(kernels.CERT_SIZE)
    for b in distinct:
        kernels.certify_one(problem.arrays, q[b], lam[b],
                            kernels.Target(target_R[0], target_r[0]), row)
        cert = kernels.Certificate.from_row(row)
        assert cert.holds_pose(1e-9)  # an equilibrium that meets the end pose
        # independent reduced Hessian: scipy null space of the numpy pose Jacobian and a
        # finite-difference Hessian of the numpy generalised forces
        Z = null_space(kinematics.pose_jacobian(problem, q[b]))
        reduced = Z.T @ fd_lagrangian_hessian(problem, q[b], lam[b]) @ Z
        eig = np.linalg.eigvalsh(0.5 * (reduced + reduced.T))
        # the verdict must not hinge on round-off: |smallest| well clear of FD noise
        assert abs(eig[0]) > 1e-6 * eig[-1], (b, eig[0], eig[-1])
        stable = cert.stable
        # reference: second-order condition -- a minimum has a positive definite reduced
        # Hessian, a saddle a negative eigenvalue
        assert stable == (eig[0] > 0.0), (b, cert.energy_J, eig[0])
        verdicts[stable] += 1
        if stable:
            stable_energies.append(cert.energy_J)
    # the seeds find both kinds (the bistable guide has saddles between its minima)
    assert verdicts[True] >= 2 and verdicts[False] >= 2, verdicts
    # the solver's answer is no higher than any minimum found here (model section 4: the lowest)
    assert solve_one(problem, 45.0).energy_J <= min(stable_energies) * (1 + 1e-9)


# ----------------------------------------------------------------------------- 7. refinement

# A fixed 3D bend + twist of a guide of total length L = 1 m, with stiffnesses of a
# continuous rod (k = EI / l etc.) so that the chain has a continuum limit.
ROD_LENGTH = 1.0  # [m]
EI_Y, EI_X, GJ, EA = 2.4, 4.8, 2.0, 4.0e4  # [N m^2], [N m^2], [N m^2], [N]
ROD_END_R = kinematics.rot_z(math.radians(25)) @ kinematics.rot_y(math.radians(50)) \
    @ kinematics.rot_x(math.radians(-20))
ROD_END_POSITION = np.array([0.35, 0.10, 0.85])
REFINEMENT = (7, 13, 25, 49)


def rod_problem(n, end_position):
    piece = ROD_LENGTH / (n - 1)
    stiffness = {"bend_x": EI_X / piece, "bend_y": EI_Y / piece, "twist": GJ / piece,
                 "axial": EA / piece}
    return lower_problem(pieces=n, piece_length=piece, stiffness=stiffness,
                         start=pose([0, 0, 0], Z_AXIS, X_AXIS),
                         end=pose(end_position, ROD_END_R[:, 2], ROD_END_R[:, 0]))


def half_piece_shift(n):
    """model section 3 puts joint j at the start of piece j and gives the last piece the end frame,
    so r_end = sum_j l R_j e_z is a one-sided (right-endpoint) rule for int t ds: it
    differs from the continuum rod's end by (l/2) (t_end - t_start) + O(l^2). Aiming the
    chain at the continuum target plus this shift removes the O(l) error."""
    return 0.5 * ROD_LENGTH / (n - 1) * (ROD_END_R[:, 2] - Z_AXIS)


@pytest.mark.slow
def test_energy_converges_at_second_order_with_the_half_piece_end_correction():
    energies = []
    for n in REFINEMENT:
        problem = rod_problem(n, ROD_END_POSITION + half_piece_shift(n))
        energies.append(solve_one(problem, 0.0, seeds=192).energy_J)
    diffs = np.abs(np.diff(energies))
    # reference: a consistent second-order discretisation of the Kirchhoff rod: halving l
    # divides the energy error by ~4 (observed 4.1 .. 4.5); >= 2 per halving is the
    # requirement, and it fails for a first-order or non-converging scheme
    assert np.all(diffs[1:] <= diffs[:-1] / 2.0), (energies, diffs)
    assert diffs[-1] <= 1e-3 * energies[-1]


@pytest.mark.slow
def test_energy_converges_at_first_order_without_the_correction():
    """Aiming every chain at the same centre-line end point converges only at first order,
    with the leading error predicted by the multipliers: dE/d(target) = lambda_F (the end
    force is the sensitivity of the minimum energy to the target position), so
    E(uncorrected) - E(corrected) = -lambda_F . (l/2)(t_end - t_start) + O(l^2)."""
    plain, shifted = [], []
    for n in REFINEMENT:
        plain.append(solve_one(rod_problem(n, ROD_END_POSITION), 0.0, seeds=192))
        shifted.append(solve_one(rod_problem(n, ROD_END_POSITION + half_piece_shift(n)), 0.0,
                                 seeds=192))
    diffs = np.abs(np.diff([s.energy_J for s in plain]))
    # reference: first order -> the differences shrink, by about 2 per halving asymptotically
    assert np.all(diffs[1:] < diffs[:-1]), diffs
    ratios = diffs[:-1] / diffs[1:]
    assert 1.3 <= ratios[-1] <= 3.0, ratios
    # the O(l) part is the multiplier's prediction; the rest (second order in the shift and
    # O(l^2) discretisation) is ~60 % at n = 7, ~8 % at n = 13 and below 1 % from n = 25 on
    # (observed 0.45 %, 0.54 %); 2 % fails a wrong sign, a wrong factor 1/2 or a multiplier
    # that is not the energy's sensitivity
    errors = []
    for n, a, b in zip(REFINEMENT, plain, shifted):
        predicted = -float(np.dot(b.wrench[:3], half_piece_shift(n)))
        errors.append(abs((a.energy_J - b.energy_J) - predicted) / abs(predicted))
    assert max(errors[2:]) <= 0.02, errors
    assert errors[0] > errors[1] > errors[2], errors


# ----------------------------------------------------------------------------- 8. workers


def test_results_do_not_depend_on_workers():
    """``workers`` as 1, 2 threads or a map-like callable (scipy.optimize's convention)."""
    from concurrent.futures import ThreadPoolExecutor
    problem = EXAMPLE_PROBLEMS["lower"]
    angles = np.arange(-90.0, 101.0, 10.0)
    assert angles.size == 20
    one = equilibrium.solve_guide(problem, angles, workers=1)
    two = equilibrium.solve_guide(problem, angles, workers=2)
    calls = []
    with ThreadPoolExecutor(2) as pool:
        def mapper(function, items):
            items = list(items)
            calls.append(len(items))
            return pool.map(function, items)
        mapped = equilibrium.solve_guide(problem, angles, workers=mapper)
    assert calls and max(calls) > 1   # the map-like did the work
    # reference: every work item is independent of how items are shared out (the solver's
    # contract), so the arithmetic is the same: exact equality
    for angle, a, b, c in zip(angles, one, two, mapped):
        np.testing.assert_array_equal(a.joints, c.joints)
        assert a.energy_J == c.energy_J and a.minima_J == c.minima_J
        assert a.success and b.success
        # and they are solutions: the end pose holds (model section 4, 1e-9 m / rad)
        position_error, rotation_error = kinematics.end_pose_error(problem, a.joints,
                                                                   math.radians(angle))
        assert np.abs(position_error).max() <= 1e-9 and np.abs(rotation_error).max() <= 1e-9
        assert a.energy_J == b.energy_J
        np.testing.assert_array_equal(a.joints, b.joints)
        np.testing.assert_array_equal(a.wrench, b.wrench)
        assert a.minima_J == b.minima_J


# ----------------------------------------------------------------------------- library bugs


def test_anchor_lattice_reaches_beyond_both_ends():
    # the docstring's promise: "The lattice reaches one multiple beyond each end"
    for angle in (0.0, 30.0, -60.0, 45.0):
        anchors = multistart.anchor_angles(np.array([angle]), 30.0)
        assert anchors.min() < angle < anchors.max(), (angle, anchors)


def test_single_angle_solve_finds_the_lowest_minimum_at_train_zero():
    problem = EXAMPLE_PROBLEMS["lower"]
    # the low branch, by continuation through a neighbourhood of 0
    by_continuation = equilibrium.solve_guide(problem, [-5.0, 0.0, 5.0], seeds=192)[1]
    single = solve_one(problem, 0.0, seeds=192)
    assert single.energy_J <= by_continuation.energy_J * (1 + 1e-9), (
        single.energy_J, by_continuation.energy_J)


@pytest.mark.slow
def test_default_seeds_find_the_lowest_minimum_of_a_finely_divided_guide():
    problem = rod_problem(49, ROD_END_POSITION)
    many = solve_one(problem, 0.0, seeds=192)
    default = solve_one(problem, 0.0)
    assert default.energy_J <= many.energy_J * (1 + 1e-9), (default.energy_J, many.energy_J)
