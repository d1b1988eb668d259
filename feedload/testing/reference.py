"""Independent reference solver: scipy SLSQP on the energy problem of docs/model.md section 4.

It shares only the plain numpy kinematics (:mod:`feedload.testing.kinematics`) with the rest of
the package, not the compiled solver (:mod:`feedload.solver.kernels`), so that the two can check
each other. It is slow (about a second per start) and meant for tests and benchmarks.

Six equality constraints hold the end pose: the end position error [m] and three
orientation equations [-] in terms of ``A = R_target^T R_end``. With the world angular
velocity ``w`` of the end piece, ``dA = [u]x A`` where ``u = R_target^T w``. Two forms:

- ``'quaternion'`` (default): the vector part ``v`` of the error quaternion
  ``(s, v) = conj(q_target) q_end``, with ``q_end`` the product of the joints' own
  quaternions (continuous in the joints). ``v = 0`` means ``A = I`` exactly, since
  ``q = -1`` is the identity too; ``dv = 0.5 (s I - [v]x) u``.
- ``'skew'``: ``c = vee(0.5 (A - A^T))``, ``dc = 0.5 (tr(A) I - A) u``. ``c`` also
  vanishes at a 180-degree error, where its Jacobian is singular. Starts more than 90 deg
  off the target are drawn there: for the example's lower guide at train -120 deg, 11 of
  12 starts ended at a half-turn error and were rejected. Kept for comparison.

Every result is checked with :func:`feedload.testing.kinematics.rotation_vector` afterwards.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from joblib import Parallel, delayed
from scipy.optimize import minimize
from scipy.spatial.transform import Rotation

from feedload.testing.kinematics import (
    energy,
    forward_kinematics,
    pose_jacobian,
    rotation_vector,
    target_pose,
)

POSE_TOL = 1e-9  # end pose tolerance, docs/model.md section 4 [m] and [rad]
SAME_ENERGY_RTOL = 1e-9  # two results are one minimum when energies agree to this [-] ...
SAME_JOINTS_TOL = 1e-6  # ... and no joint coordinate differs by more than this [rad] or [m]
START_SPREAD_RAD = 0.1  # standard deviation of random start joint rotations [rad]
ORIENTATIONS = ("quaternion", "skew")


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


def _qmul(a, b):
    """Hamilton product of quaternions (w, x, y, z)."""
    return np.array([a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
                     a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
                     a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
                     a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0]])


def _error_quaternion(problem, joints, target_R):
    """conj(q_target) q_start prod_j qy(theta_j) qx(psi_j) qz(phi_j), (w, x, y, z)."""
    x, y, z, w = Rotation.from_matrix(target_R.T @ problem.start_R).as_quat()
    q = np.array([w, x, y, z])
    for theta, psi, phi, _dz in joints:
        q = _qmul(q, [np.cos(0.5 * theta), 0.0, np.sin(0.5 * theta), 0.0])
        q = _qmul(q, [np.cos(0.5 * psi), np.sin(0.5 * psi), 0.0, 0.0])
        q = _qmul(q, [np.cos(0.5 * phi), 0.0, 0.0, np.sin(0.5 * phi)])
    return q


def pose_constraint(problem, x, angle_rad, orientation="quaternion"):
    """End-pose equality constraints (6,): position error [m], then orientation [-].

    Parameters
    ----------
    problem : feedload.solver.GuideProblem
    x : array_like (4(n-1),)  Joints, raveled in (theta, psi, phi, dz) order [rad], [m]
    angle_rad : float  Guide angle [rad]
    orientation : {'quaternion', 'skew'}  Orientation equations (module docstring)
    """
    joints = np.reshape(x, (-1, 4))
    target_R, target_r = target_pose(problem, angle_rad)
    frames, centres = forward_kinematics(problem, joints)
    if orientation == "quaternion":
        rotation = _error_quaternion(problem, joints, target_R)[1:]
    else:
        A = target_R.T @ frames[-1]
        rotation = 0.5 * np.array([A[2, 1] - A[1, 2], A[0, 2] - A[2, 0], A[1, 0] - A[0, 1]])
    return np.concatenate([centres[-1] - target_r, rotation])


def pose_constraint_jacobian(problem, x, angle_rad, orientation="quaternion"):
    """Exact Jacobian (6, 4(n-1)) of :func:`pose_constraint` over ``x``."""
    joints = np.reshape(x, (-1, 4))
    target_R, _ = target_pose(problem, angle_rad)
    jac = pose_jacobian(problem, joints)
    if orientation == "quaternion":
        s, v = np.split(_error_quaternion(problem, joints, target_R), [1])
        d = s[0] * np.eye(3) - np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]],
                                         [-v[1], v[0], 0.0]])
    else:
        A = target_R.T @ forward_kinematics(problem, joints)[0][-1]
        d = np.trace(A) * np.eye(3) - A
    jac[3:] = 0.5 * d @ target_R.T @ jac[3:]
    return jac


def slsqp_minimum(problem, angle_rad, x0=None, *, derivatives="analytic", maxiter=500,
                  ftol=1e-14, orientation="quaternion") -> ReferenceResult:
    """Minimise the elastic energy subject to the end pose with scipy SLSQP, from one start.

    Parameters
    ----------
    problem : feedload.solver.GuideProblem
    angle_rad : float  Guide angle (train or elevation) [rad]
    x0 : array_like (n-1, 4) or (4(n-1),), optional  Start joints [rad], [m]; zero if None.
        Clipped into the joint limits (``problem.lower``, ``problem.upper``).
    derivatives : {'analytic', 'finite-difference'}
        'analytic' passes exact gradients of the energy and the constraints;
        'finite-difference' passes none, so scipy differentiates both by 2-point
        differences (a baseline).
    maxiter : int  SLSQP iteration limit
    ftol : float  SLSQP's precision goal on the energy [J]
    orientation : {'quaternion', 'skew'}  Orientation equations (module docstring)

    Returns
    -------
    ReferenceResult
    """
    if derivatives not in ("analytic", "finite-difference"):
        raise ValueError(f"derivatives must be 'analytic' or 'finite-difference', "
                         f"got {derivatives!r}")
    if orientation not in ORIENTATIONS:
        raise ValueError(f"orientation must be one of {ORIENTATIONS}, got {orientation!r}")
    analytic = derivatives == "analytic"
    k = np.tile(problem.stiffness, problem.n_joints)
    lower = np.tile(problem.lower, problem.n_joints)
    upper = np.tile(problem.upper, problem.n_joints)
    x0 = np.zeros(k.size) if x0 is None else np.clip(np.ravel(x0).astype(float), lower, upper)
    constraint = {"type": "eq", "fun": lambda x: pose_constraint(problem, x, angle_rad,
                                                                 orientation)}
    if analytic:
        constraint["jac"] = lambda x: pose_constraint_jacobian(problem, x, angle_rad,
                                                               orientation)
    bounds = None
    if np.isfinite(lower).any() or np.isfinite(upper).any():
        bounds = [(lo if np.isfinite(lo) else None, hi if np.isfinite(hi) else None)
                  for lo, hi in zip(lower, upper)]
    res = minimize(lambda x: 0.5 * float(np.dot(k, x * x)), x0,
                   jac=(lambda x: k * x) if analytic else None, method="SLSQP",
                   bounds=bounds, constraints=[constraint],
                   options={"maxiter": maxiter, "ftol": ftol})
    joints = res.x.reshape(-1, 4)
    frames, centres = forward_kinematics(problem, joints)
    target_R, target_r = target_pose(problem, angle_rad)
    position_error = float(np.linalg.norm(centres[-1] - target_r))
    rotation_error = float(np.linalg.norm(rotation_vector(frames[-1] @ target_R.T)))
    # rotation_vector cannot tell 0 from 180 deg when the skew part is exactly 0
    flipped = np.trace(target_R.T @ frames[-1]) <= 1.0
    holds = position_error <= POSE_TOL and rotation_error <= POSE_TOL and not flipped
    message = str(res.message)
    if res.success and not holds:
        message = (f"end pose misses by {position_error:.3g} m, {rotation_error:.3g} rad"
                   + (" (rotation error above 90 deg)" if flipped else ""))
    return ReferenceResult(success=bool(res.success and holds), energy_J=energy(problem, joints),
                           joints=joints, position_error_m=position_error,
                           rotation_error_rad=rotation_error, iterations=int(res.nit),
                           message=message)


def multistart_minima(problem, angle_rad, starts=17, seed=0, derivatives="analytic",
                      orientation="quaternion", workers=1) -> list[ReferenceResult]:
    """Distinct successful SLSQP results from ``starts`` starts, lowest energy first.

    The first start is the straight guide (all joints zero); the others draw joint rotations
    from Normal(0, 0.1 rad) with ``numpy.random.default_rng(seed)`` and start every dz at 0.
    Two results are the same minimum unless their energies differ by more than 1e-9
    relative or a joint coordinate by more than 1e-6. The results are the KKT points SLSQP
    converged to; no second-order check is made.

    Parameters
    ----------
    problem : feedload.solver.GuideProblem
    angle_rad : float  Guide angle [rad]
    starts : int  Number of starts, the zero start included
    seed : int  Seed of the random starts
    derivatives, orientation : str  As in :func:`slsqp_minimum`
    workers : int  Worker processes (joblib); the result does not depend on it. Workers
        run single-threaded BLAS, which SLSQP's small dense algebra is faster with.

    Returns
    -------
    list of ReferenceResult
    """
    rng = np.random.default_rng(seed)
    x0 = np.zeros((max(starts, 1), problem.n_joints, 4))
    x0[1:, :, :3] = rng.normal(0.0, START_SPREAD_RAD, (x0.shape[0] - 1, problem.n_joints, 3))
    runs = Parallel(n_jobs=workers)(
        delayed(slsqp_minimum)(problem, angle_rad, x, derivatives=derivatives,
                               orientation=orientation) for x in x0)
    kept = []
    for result in sorted((r for r in runs if r.success), key=lambda r: r.energy_J):
        if not any(abs(result.energy_J - other.energy_J) <= SAME_ENERGY_RTOL * other.energy_J
                   and np.abs(result.joints - other.joints).max() <= SAME_JOINTS_TOL
                   for other in kept):
            kept.append(result)
    return kept
