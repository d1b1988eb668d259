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

from feedload.solver import kernels, pieces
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


def _state(problem, q, target_R, target_r):
    """Constraint residual (6,), Jacobian (6, N) and the screws of the chain at ``q``."""
    frames, centres, axes, pivots, is_rotation, jac = pieces.chain_screws(problem, q)
    residual = np.concatenate([centres[-1] - target_r,
                               kernels.rotation_vector(frames[-1] @ target_R.T)])
    return residual, jac, (axes, pivots, is_rotation, centres[-1].copy())


def _project(problem, q, target_R, target_r, iterations=20):
    """Nearest shape (Gauss-Newton, minimum-norm steps) that holds the end pose, or None."""
    for _ in range(iterations):
        residual, jac, _ = _state(problem, q, target_R, target_r)
        if np.abs(residual).max() <= 1e-13:
            return q
        q = q - np.linalg.lstsq(jac, residual, rcond=None)[0].reshape(q.shape)
    residual, _, _ = _state(problem, q, target_R, target_r)
    return q if np.abs(residual).max() <= 1e-11 else None


def descend(problem, angle_rad, joints, options=None) -> DescentResult:
    """Follow the energy downhill from ``joints`` with the end held at ``angle_rad``.

    Each iteration takes a Newton step on the energy within the constraint manifold (the
    reduced Hessian shifted to be positive definite, plus a step along negative curvature
    where there is some), projects back onto the manifold and accepts only a decrease.

    Parameters
    ----------
    problem : feedload.solver.equilibrium.GuideProblem  (joint limits are not applied here)
    angle_rad : float  Guide angle [rad]
    joints : array_like (n-1, 4)  Starting shape, need not satisfy the end pose
    options : feedload.solver.options.SolverOptions or None  ``descent_iterations``,
        ``descent_backtracks`` and ``polish_iterations`` (None: the defaults)
    """
    options = DEFAULT_OPTIONS if options is None else options
    result = _descend(problem, angle_rad, joints, options)
    if result.success and result.energy_J > result.start_energy_J + 1e-12 * max(
            1.0, abs(result.start_energy_J)):
        # the polish is Newton on the wrench: it must not climb to another equilibrium
        result.success = False
        result.message = (f"descent ended {result.energy_J - result.start_energy_J:.3g} J "
                          "above its start (Newton's polish left the basin)")
    return result


def _descend(problem, angle_rad, joints, options):
    max_iterations = options.descent_iterations
    target_R, target_r = problem.targets([angle_rad])
    target_R, target_r = target_R[0], target_r[0]
    k = np.tile(problem.stiffness, problem.n_joints).reshape(-1, 4)
    N = k.size
    q = _project(problem, np.array(joints, dtype=float).reshape(-1, 4), target_R, target_r)
    if q is None:
        return DescentResult(False, np.asarray(joints), np.zeros(6), float("nan"), 0,
                             "the start shape cannot be brought onto the end pose")
    energy = start_energy = 0.5 * float(np.sum(k * q**2))
    lam = np.zeros(6)
    for iteration in range(max_iterations):
        _, jac, screws = _state(problem, q, target_R, target_r)
        grad = (k * q).ravel()
        lam = np.linalg.lstsq(jac.T, grad, rcond=None)[0]
        hess = np.empty((N, N))
        kernels.lagrangian_hessian(*screws, lam, k.ravel(), hess)
        hess = 0.5 * (hess + hess.T)
        Z = kernels.null_space_basis(jac)
        reduced = Z.T @ hess @ Z
        reduced = 0.5 * (reduced + reduced.T)
        reduced_grad = Z.T @ grad
        scale = max(np.abs(reduced).sum(axis=1).max(), 1e-12)  # Gershgorin bound
        if kernels._cholesky_is_pd(reduced):
            # in a convex basin: Newton on the end wrench finishes it quadratically
            finished = _finish(problem, angle_rad, q, lam, iteration, options)
            if finished.success:
                finished.start_energy_J = start_energy
                return finished
            tangent = -np.linalg.solve(reduced + 1e-8 * scale * np.eye(len(reduced)),
                                       reduced_grad)
        else:
            eigenvalues, vectors = np.linalg.eigh(reduced)
            lowest, along = eigenvalues[0], vectors[:, 0]
            shift = 1e-4 * scale - lowest
            tangent = -np.linalg.solve(reduced + shift * np.eye(len(reduced)), reduced_grad)
            if lowest < 0:
                # negative curvature: move along it too, downhill
                if along @ reduced_grad > 0:
                    along = -along
                tangent = tangent + 0.1 * along / max(np.abs(Z @ along).max(), 1e-300)
        step = (Z @ tangent).reshape(q.shape)
        alpha = 1.0
        accepted = False
        for _ in range(options.descent_backtracks):
            trial = _project(problem, q + alpha * step, target_R, target_r)
            if trial is not None:
                trial_energy = 0.5 * float(np.sum(k * trial**2))
                if trial_energy < energy:
                    accepted = True
                    break
            alpha *= 0.5
        if not accepted:
            finished = _finish(problem, angle_rad, q, lam, iteration, options)
            finished.start_energy_J = start_energy
            return finished
        q, energy = trial, trial_energy
    return DescentResult(False, q, lam, energy, max_iterations, "descent did not converge",
                         start_energy)


def _finish(problem, angle_rad, q, lam, iterations, options) -> DescentResult:
    """Polish into an exact equilibrium with Newton on the wrench, then certify."""
    target_R, target_r = problem.targets([angle_rad])
    wrench = np.empty(6)
    joints = np.empty_like(q)
    status, _ = kernels.newton_one(problem.chain, lam, target_R[0], target_r[0],
                                    options.polish_iterations, wrench, joints)
    if status != kernels.CONVERGED or np.abs(joints - q).max() > 1e-2:
        return DescentResult(False, q, lam, float("nan"), iterations,
                             "descent ended but Newton could not polish it")
    row = np.empty(kernels.CERT_SIZE)
    kernels.certify_one(problem.chain, joints, wrench, target_R[0], target_r[0], row)
    cert = kernels.Certificate.from_row(row)
    if not cert.stable:
        return DescentResult(False, joints, wrench, cert.energy_J, iterations,
                             "descent ended on a point that is not a minimum")
    return DescentResult(True, joints, wrench, cert.energy_J, iterations, "")
