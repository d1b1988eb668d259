"""Energy descent on the constraint manifold: where a guide goes when its branch ends.

Past a fold the guide's shape is no longer an equilibrium; it snaps, moving downhill in
energy while its end fitting holds it, until it comes to rest in another minimum. This
module follows that descent with a line-search SQP method whose Hessian is shifted to be
positive definite on the constraints' tangent space (so every step goes downhill) and
which steps along directions of negative curvature when it meets them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from feedload.solver import kernels
from feedload.solver.options import DEFAULT_OPTIONS


@dataclass
class DescentResult:
    """A minimum reached by descent.

    Attributes
    ----------
    success : bool  Converged to a certified minimum
    joints : ndarray (n-1, 4)  theta, psi, phi [rad], dz [m]
    wrench : ndarray (6,)  End wrench on the guide, force [N] then moment [N m]
    energy_J : float  Elastic energy [J]
    iterations : int
    message : str
    start_energy_J : float  Energy of the start shape brought onto the end pose [J]: the
        energy the guide has at this angle before it descends (never below ``energy_J``)
    """

    success: bool
    joints: np.ndarray
    wrench: np.ndarray
    energy_J: float
    iterations: int
    message: str
    start_energy_J: float = float("nan")


#: machine epsilon; lstsq's rcond is EPS times the larger dimension, as numpy's default
EPS = float(np.finfo(np.float64).eps)

#: how :func:`_descend` ended, and the message of each failure
DESCENT_DONE = 0
DESCENT_NOT_ON_POSE = 1
DESCENT_NOT_POLISHED = 2
DESCENT_NOT_A_MINIMUM = 3
DESCENT_NOT_CONVERGED = 4
MESSAGES = {
    DESCENT_DONE: "",
    DESCENT_NOT_ON_POSE: "the start shape cannot be brought onto the end pose",
    DESCENT_NOT_POLISHED: "descent ended but Newton could not polish it",
    DESCENT_NOT_A_MINIMUM: "descent ended on a point that is not a minimum",
    DESCENT_NOT_CONVERGED: "descent did not converge",
}


def descend(problem, angle_rad, joints, options=None) -> DescentResult:
    """Follow the energy downhill from ``joints`` with the end held at ``angle_rad``.

    Each iteration takes a Newton step on the energy within the constraint manifold (the
    reduced Hessian shifted to be positive definite, plus a step along negative curvature
    where there is some), projects back onto the manifold and accepts only a decrease.

    Parameters
    ----------
    problem : feedload.solver.GuideProblem  With joint limits the descent is made inside
        them (:func:`_descend_within_limits`)
    angle_rad : float  Guide angle [rad]
    joints : array_like (n-1, 4)  Starting shape, need not satisfy the end pose
    options : feedload.solver.options.SolverOptions or None  ``descent_iterations``,
        ``descent_backtracks`` and ``polish_iterations`` (None: the defaults)
    """
    options = DEFAULT_OPTIONS if options is None else options
    if problem.has_limits:
        return _descend_within_limits(problem, angle_rad, joints)
    targets = problem.targets([angle_rad])
    start = np.array(joints, dtype=float).reshape(-1, 4)
    q = np.empty_like(start)
    lam = np.empty(6)
    status, energy, iterations, start_energy = _descend(
        problem.arrays, kernels.Target(targets.R[0], targets.r[0]), start,
        options.descent_iterations, options.descent_backtracks, options.polish_iterations, q,
        lam)
    result = DescentResult(status == DESCENT_DONE, q, lam, float(energy), int(iterations),
                           MESSAGES[status], float(start_energy))
    if result.success and result.energy_J > result.start_energy_J + 1e-12 * max(
            1.0, abs(result.start_energy_J)):
        # the polish is Newton on the wrench: it must not climb to another equilibrium
        result.success = False
        result.message = (f"descent ended {result.energy_J - result.start_energy_J:.3g} J "
                          "above its start (Newton's polish left the basin)")
    return result


def _descend_within_limits(problem, angle_rad, joints) -> DescentResult:
    """:func:`descend` for a guide with stops: the energy minimised inside the limits from
    the start shape brought onto the end pose
    (:func:`feedload.solver.bounded.descend_within_limits`, bounded SLSQP), certified."""
    from feedload.solver import bounded  # scipy.optimize: loaded where a stopped guide snaps
    from feedload.solver.certify import certified_minimum

    found = bounded.descend_within_limits(problem, angle_rad, joints)
    failed = DescentResult(False, np.array(joints, dtype=float).reshape(-1, 4),
                           np.full(6, np.nan), float("nan"), 0,
                           "descent inside the joint limits found no certified minimum")
    if found is None:
        return failed
    lam, q, start_energy = found
    minimum = certified_minimum(problem, angle_rad, lam, q, 0)
    if minimum is None:
        return failed
    if minimum.energy_J > start_energy + 1e-12 * max(1.0, abs(start_energy)):
        failed.message = (f"descent inside the joint limits ended "
                          f"{minimum.energy_J - start_energy:.3g} J above its start")
        return failed
    return DescentResult(True, minimum.joints, minimum.wrench, minimum.energy_J, 0, "",
                         start_energy)


@njit(cache=True, nogil=True)
def _project(guide, q, target, work, iterations=20):
    """Nearest shape to ``q`` (Gauss-Newton, minimum-norm steps) that holds the end pose,
    written over ``q``; False when there is none within ``iterations``."""
    jac, residual = work.jacobian, work.residual
    rcond = EPS * max(jac.shape[0], jac.shape[1])
    for _ in range(iterations):
        kernels.shape_screws(guide, q, target, work)
        if np.abs(residual).max() <= 1e-13:
            return True
        step = np.linalg.lstsq(jac, residual, rcond)[0]
        for c in range(step.shape[0]):
            q[c // 4, c % 4] -= step[c]
    kernels.shape_screws(guide, q, target, work)
    return np.abs(residual).max() <= 1e-11


@njit(cache=True, nogil=True)
def _descend(guide, target, start, max_iterations, max_backtracks,
             polish_iterations, q_out, lam_out):
    """:func:`descend` compiled: writes the shape and wrench where it ended to ``q_out``
    and ``lam_out``; returns (DESCENT_* status, energy [J], iterations, start energy [J])."""
    n_joints = start.shape[0]
    N = 4 * n_joints
    work = kernels.empty_screws(n_joints)
    _, centres, axes, pivots, is_rotation, jac, _ = work
    k = guide.stiffness
    k_diag = np.empty(N)
    for c in range(N):
        k_diag[c] = k[c % 4]
    rcond = EPS * N
    q = start.copy()
    lam_out[:] = 0.0
    if not _project(guide, q, target, work):
        q_out[:, :] = start
        return DESCENT_NOT_ON_POSE, np.nan, 0, np.nan
    energy = start_energy = kernels.guide_energy(guide, q)
    heavy = guide.heavy
    beyond = np.empty((n_joints, 6))
    no_wrench = np.zeros(6)
    lam = np.zeros(6)
    grad = np.empty(N)
    hess = np.empty((N, N))
    trial = np.empty_like(q)
    for iteration in range(max_iterations):
        kernels.shape_screws(guide, q, target, work)
        for c in range(N):
            grad[c] = k_diag[c] * q[c // 4, c % 4]
        if heavy:  # gravity's gradient: minus the weights' generalised forces
            kernels.joint_wrenches(no_wrench, guide.weights, centres, beyond)
            for c in range(N):
                for i in range(6):
                    grad[c] -= jac[i, c] * beyond[c // 4, i]
        lam[:] = np.linalg.lstsq(np.ascontiguousarray(jac.T), grad, rcond)[0]
        kernels.lagrangian_hessian(axes, pivots, is_rotation, centres[n_joints], lam, k_diag,
                                   hess)
        if heavy:
            kernels.weight_hessian(axes, pivots, is_rotation, centres, guide.weights, hess)
        hess = 0.5 * (hess + hess.T)
        Z = kernels.null_space_basis(jac)
        reduced = (Z.T @ hess) @ Z
        reduced = 0.5 * (reduced + reduced.T)
        reduced_grad = Z.T @ grad
        size = reduced.shape[0]
        scale = 1e-12  # Gershgorin bound of the reduced Hessian's spectrum
        for r in range(size):
            scale = max(scale, np.abs(reduced[r]).sum())
        if kernels.cholesky_is_pd(reduced):
            # in a convex basin: Newton on the end wrench finishes it quadratically
            status, energy_done = _finish(guide, target, q, lam, polish_iterations,
                                          q_out, lam_out)
            if status == DESCENT_DONE:
                return status, energy_done, iteration, start_energy
            tangent = -np.linalg.solve(reduced + 1e-8 * scale * np.eye(size), reduced_grad)
        else:
            values, vectors = np.linalg.eigh(reduced)
            lowest = values[0]
            along = vectors[:, 0].copy()
            tangent = -np.linalg.solve(reduced + (1e-4 * scale - lowest) * np.eye(size),
                                       reduced_grad)
            if lowest < 0:
                # negative curvature: move along it too, downhill
                if along @ reduced_grad > 0:
                    along = -along
                tangent = tangent + 0.1 * along / max(np.abs(Z @ along).max(), 1e-300)
        step = Z @ tangent
        alpha = 1.0
        accepted = False
        trial_energy = energy
        for _ in range(max_backtracks):
            for c in range(N):
                trial[c // 4, c % 4] = q[c // 4, c % 4] + alpha * step[c]
            if _project(guide, trial, target, work):
                trial_energy = kernels.guide_energy(guide, trial)
                if trial_energy < energy:
                    accepted = True
                    break
            alpha *= 0.5
        if not accepted:
            status, energy_done = _finish(guide, target, q, lam, polish_iterations,
                                          q_out, lam_out)
            return status, energy_done, iteration, start_energy
        q[:, :] = trial
        energy = trial_energy
    q_out[:, :] = q
    lam_out[:] = lam
    return DESCENT_NOT_CONVERGED, energy, max_iterations, start_energy


@njit(cache=True, nogil=True)
def _finish(guide, target, q, lam, polish_iterations, q_out, lam_out):
    """Polish into an exact equilibrium with Newton on the wrench, then certify: (DESCENT_*
    status, energy [J]); ``q_out``, ``lam_out`` get the polished shape (or ``q``, ``lam``
    when the polish fails)."""
    status, _ = kernels.newton_solve(guide, lam, target,
                                     kernels.NewtonSettings(polish_iterations, 0.0, False),
                                     lam_out, q_out, np.empty(6), np.empty((6, 6)))
    if status != kernels.CONVERGED or np.abs(q_out - q).max() > 1e-2:
        q_out[:, :] = q
        lam_out[:] = lam
        return DESCENT_NOT_POLISHED, np.nan
    row = np.empty(kernels.CERT_SIZE)
    kernels.certify_one(guide, q_out, lam_out, target, row)
    if row[kernels.CERT_STABLE] < 0.5:
        return DESCENT_NOT_A_MINIMUM, row[kernels.CERT_ENERGY]
    return DESCENT_DONE, row[kernels.CERT_ENERGY]
