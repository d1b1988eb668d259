"""Independent reference solver: scipy SLSQP on the energy problem of MODEL.md section 4.

It shares only the plain numpy kinematics (:mod:`feedload.kinematics`) with the rest of
the package, not the compiled solver (:mod:`feedload.shooting`), so that the two can check
each other. It is slow (a fraction of a second per start) and meant for tests and
benchmarks, not for sweeps.

The six equality constraints are the end position error [m] and
``c = vee(0.5 (A - A^T))`` with ``A = R_target^T R_end`` [-] (the sine of the rotation
error times its axis). With the world angular velocity ``w`` of the end piece,
``dA = [u]x A`` where ``u = R_target^T w``, and then ``dc = 0.5 (tr(A) I - A) u``.
``c`` also vanishes at a 180-degree error, so every result is checked with
:func:`feedload.kinematics.rotation_vector` afterwards.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

from .kinematics import energy, forward_kinematics, pose_jacobian, rotation_vector, target_pose

POSE_TOL = 1e-9  # end pose tolerance, MODEL.md section 4 [m] and [rad]
SAME_ENERGY_RTOL = 1e-9  # two results are one minimum when energies agree to this [-] ...
SAME_JOINTS_TOL = 1e-6  # ... and no joint coordinate differs by more than this [rad] or [m]
START_SPREAD_RAD = 0.1  # standard deviation of random start joint rotations [rad]


@dataclass
class ReferenceResult:
    """One SLSQP run.

    Attributes
    ----------
    success : bool  SLSQP converged and the end pose holds to 1e-9 m and 1e-9 rad
    energy_J : float  Elastic energy E [J]
    joints : ndarray (n-1, 4)  theta, psi, phi [rad] and dz [m] per joint
    position_error_m : float  |r_end - r_target| [m]
    rotation_error_rad : float  Angle of R_end R_target^T [rad]
    iterations : int  SLSQP iterations
    message : str  SLSQP's message, or why the result was rejected
    """

    success: bool
    energy_J: float
    joints: np.ndarray
    position_error_m: float
    rotation_error_rad: float
    iterations: int
    message: str


def _vee_skew(A):
    """vee(0.5 (A - A^T)) (3,) of a 3x3 matrix."""
    return 0.5 * np.array([A[2, 1] - A[1, 2], A[0, 2] - A[2, 0], A[1, 0] - A[0, 1]])


def pose_constraint(problem, x, target):
    """End-pose equality constraints (6,): position error [m], then vee(skew(A)) [-].

    Parameters
    ----------
    problem : feedload.equilibrium.GuideProblem
    x : array_like (4(n-1),)  Joints, raveled in (theta, psi, phi, dz) order [rad], [m]
    target : (R_target (3, 3), r_target (3,) [m])  From :func:`kinematics.target_pose`
    """
    target_R, target_r = target
    frames, centres = forward_kinematics(problem, np.reshape(x, (-1, 4)))
    return np.concatenate([centres[-1] - target_r, _vee_skew(target_R.T @ frames[-1])])


def pose_constraint_jacobian(problem, x, target):
    """Exact Jacobian (6, 4(n-1)) of :func:`pose_constraint` over ``x``."""
    target_R, _ = target
    joints = np.reshape(x, (-1, 4))
    jac = pose_jacobian(problem, joints)
    A = target_R.T @ forward_kinematics(problem, joints)[0][-1]
    jac[3:] = 0.5 * (np.trace(A) * np.eye(3) - A) @ target_R.T @ jac[3:]
    return jac


def slsqp_minimum(problem, angle_rad, x0=None, *, derivatives="analytic", maxiter=500,
                  ftol=1e-14) -> ReferenceResult:
    """Minimise the elastic energy subject to the end pose with scipy SLSQP, from one start.

    Parameters
    ----------
    problem : feedload.equilibrium.GuideProblem
    angle_rad : float  Guide angle (train or elevation) [rad]
    x0 : array_like (n-1, 4) or (4(n-1),), optional  Start joints [rad], [m]; zero if None.
        Clipped into the joint limits.
    derivatives : {'analytic', 'finite-difference'}
        'analytic' passes exact gradients of the energy and the constraints; 'finite-difference'
        passes none, so scipy differentiates both by 2-point differences (a baseline).
    maxiter : int  SLSQP iteration limit
    ftol : float  SLSQP's precision goal on the energy [J]

    Returns
    -------
    ReferenceResult
    """
    if derivatives not in ("analytic", "finite-difference"):
        raise ValueError(f"derivatives must be 'analytic' or 'finite-difference', got {derivatives!r}")
    analytic = derivatives == "analytic"
    size = 4 * problem.n_joints
    k = np.tile(problem.stiffness, problem.n_joints)
    lower, upper = np.tile(problem.lower, problem.n_joints), np.tile(problem.upper, problem.n_joints)
    x0 = np.zeros(size) if x0 is None else np.clip(np.ravel(x0).astype(float), lower, upper)
    target = target_pose(problem, angle_rad)
    constraint = {"type": "eq", "fun": lambda x: pose_constraint(problem, x, target)}
    if analytic:
        constraint["jac"] = lambda x: pose_constraint_jacobian(problem, x, target)
    finite = np.isfinite(lower) | np.isfinite(upper)
    bounds = (list(zip(np.where(np.isfinite(lower), lower, None), np.where(np.isfinite(upper), upper, None)))
              if finite.any() else None)
    res = minimize(lambda x: 0.5 * float(np.dot(k, x * x)), x0,
                   jac=(lambda x: k * x) if analytic else None, method="SLSQP",
                   bounds=bounds, constraints=[constraint],
                   options={"maxiter": maxiter, "ftol": ftol})
    joints = res.x.reshape(-1, 4)
    frames, centres = forward_kinematics(problem, joints)
    target_R, target_r = target
    position_error = float(np.linalg.norm(centres[-1] - target_r))
    rotation_error = float(np.linalg.norm(rotation_vector(frames[-1] @ target_R.T)))
    message = str(res.message)
    flipped = np.trace(target_R.T @ frames[-1]) <= 1.0  # more than 90 deg off: the pi branch
    holds = position_error <= POSE_TOL and rotation_error <= POSE_TOL and not flipped
    if res.success and not holds:
        message = (f"end pose misses by {position_error:.3g} m, {rotation_error:.3g} rad"
                   + (" (rotation error near 180 deg)" if flipped else ""))
    return ReferenceResult(success=bool(res.success and holds), energy_J=energy(problem, joints),
                           joints=joints, position_error_m=position_error,
                           rotation_error_rad=rotation_error, iterations=int(res.nit),
                           message=message)


def multistart_minima(problem, angle_rad, starts=17, seed=0,
                      derivatives="analytic") -> list[ReferenceResult]:
    """Distinct successful SLSQP results from ``starts`` starts, lowest energy first.

    The first start is the straight guide (all joints zero); the others draw joint rotations
    from Normal(0, 0.1 rad) with ``numpy.random.default_rng(seed)`` and start every dz at 0.
    Two results are the same minimum unless their energies differ by more than 1e-9
    relative or a joint coordinate by more than 1e-6. The results are KKT points of the
    energy problem; no second-order check is made.

    Parameters
    ----------
    problem : feedload.equilibrium.GuideProblem
    angle_rad : float  Guide angle [rad]
    starts : int  Number of starts, the zero start included
    seed : int  Seed of the random starts
    derivatives : {'analytic', 'finite-difference'}  As in :func:`slsqp_minimum`

    Returns
    -------
    list of ReferenceResult
    """
    rng = np.random.default_rng(seed)
    x0 = np.zeros((starts, problem.n_joints, 4))
    x0[1:, :, :3] = rng.normal(0.0, START_SPREAD_RAD, (max(starts - 1, 0), problem.n_joints, 3))
    found = [r for r in (slsqp_minimum(problem, angle_rad, x, derivatives=derivatives) for x in x0)
             if r.success]
    kept = []
    for result in sorted(found, key=lambda r: r.energy_J):
        if not any(abs(result.energy_J - other.energy_J) <= SAME_ENERGY_RTOL * abs(other.energy_J)
                   and np.abs(result.joints - other.joints).max() <= SAME_JOINTS_TOL
                   for other in kept):
            kept.append(result)
    return kept
