"""Baselines that bench/bench.py times against feedload's certified solver.

1. ``penalty_bfgs``: the source papers' method. The 6 end-pose equations become an exterior
   quadratic penalty added to the elastic energy, minimised by scipy BFGS with numerical
   (finite-difference) gradients, ``jac=None``, for increasing penalty weights, each stage
   warm-started from the last. Its end-pose residual shrinks like 1/weight and never
   reaches round-off: it is not a solution in the sense of docs/model.md section 4.
2. ``slsqp_fd`` and 3. ``slsqp_analytic``: SLSQP on the constrained problem, from
   :func:`feedload.testing.reference.slsqp_minimum` (written and owned elsewhere; imported lazily
   so this module loads before it exists).

No handicaps: the penalty objective uses a lean numpy forward kinematics (joint rotations
built for all joints at once, then one 3x3 product per joint) and the variables are
scaled by sqrt(k), so that the energy part of the objective is 1/2 |y|^2 and BFGS starts
from an identity Hessian that is exact for it. Every method starts from the same point,
the straight guide (all joint coordinates 0), which uses nothing from feedload's answer.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

from feedload.testing.kinematics import rotation_vector, target_pose

#: penalty weights [J/m^2 and J/rad^2], each BFGS stage warm-started from the previous
PENALTY_WEIGHTS = tuple(10.0**e for e in range(2, 9))


@dataclass
class BaselineResult:
    """What every baseline returns for one attitude (same fields as ReferenceResult)."""

    method: str
    success: bool
    energy_J: float
    joints: np.ndarray
    position_error_m: float
    rotation_error_rad: float
    iterations: int
    seconds: float
    message: str = ""
    function_evaluations: int = 0
    cpu: float = float("nan")  # CPU time of this process [s], filled in by bench.py

    @property
    def residual(self) -> float:
        """Largest end-pose error, metres and radians taken alike."""
        return max(self.position_error_m, self.rotation_error_rad)


def joint_rotations(q):
    """Ry(theta) Rx(psi) Rz(phi) for every joint at once: (m, 3, 3)."""
    ct, st = np.cos(q[:, 0]), np.sin(q[:, 0])
    cp, sp = np.cos(q[:, 1]), np.sin(q[:, 1])
    cf, sf = np.cos(q[:, 2]), np.sin(q[:, 2])
    out = np.empty((q.shape[0], 3, 3))
    # Ry Rx = [[ct, st sp, st cp], [0, cp, -sp], [-st, ct sp, ct cp]], then times Rz
    a00, a01, a02 = ct, st * sp, st * cp
    a10, a11, a12 = 0.0, cp, -sp
    a20, a21, a22 = -st, ct * sp, ct * cp
    out[:, 0, 0] = a00 * cf + a01 * sf
    out[:, 0, 1] = -a00 * sf + a01 * cf
    out[:, 0, 2] = a02
    out[:, 1, 0] = a10 * cf + a11 * sf
    out[:, 1, 1] = -a10 * sf + a11 * cf
    out[:, 1, 2] = a12
    out[:, 2, 0] = a20 * cf + a21 * sf
    out[:, 2, 1] = -a20 * sf + a21 * cf
    out[:, 2, 2] = a22
    return out


def end_pose(problem, q):
    """Frame (3, 3) and centre (3,) [m] of the last piece (docs/model.md section 3)."""
    Q = joint_rotations(q)
    reach = problem.piece_length + q[:, 3]
    R = problem.start_R.copy()
    r = problem.start_r.copy()
    for j in range(q.shape[0]):
        R = R @ Q[j]
        r = r + R[:, 2] * reach[j]
    return R, r


def end_pose_errors(problem, q, target_R, target_r):
    """Position error (3,) [m] and rotation vector error (3,) [rad]."""
    R, r = end_pose(problem, q)
    return r - target_r, rotation_vector(R @ target_R.T)


def penalty_bfgs(problem, angle_rad, x0=None, weights=PENALTY_WEIGHTS, gtol=1e-8,
                 maxiter=20_000) -> BaselineResult:
    """Exterior quadratic penalty + scipy BFGS with numerical gradients (the source papers' method).

    minimise  E(q) + w/2 (|r_end - r_target|^2 + |rotvec(R_end R_target^T)|^2)
    for w in ``weights``, warm-started. Joint limits are not handled (the example mount
    has none); a problem with limits is refused.
    """
    if np.isfinite(problem.lower).any() or np.isfinite(problem.upper).any():
        raise ValueError("penalty_bfgs: joint limits are not supported")
    start = time.perf_counter()
    m = problem.n_joints
    scale = 1.0 / np.sqrt(np.broadcast_to(problem.stiffness, (m, 4)).ravel())
    target_R, target_r = target_pose(problem, angle_rad)
    y = np.zeros(4 * m) if x0 is None else np.asarray(x0, dtype=float).ravel() / scale

    def objective(y, w):
        dr, dv = end_pose_errors(problem, (y * scale).reshape(m, 4), target_R, target_r)
        return 0.5 * (y @ y) + 0.5 * w * (dr @ dr + dv @ dv)

    iterations = evaluations = 0
    messages = []
    for w in weights:
        result = minimize(objective, y, args=(w,), method="BFGS", jac=None,
                          options={"gtol": gtol, "maxiter": maxiter})
        y = result.x
        iterations += int(result.nit)
        evaluations += int(result.nfev)
        messages.append(f"w={w:.0e}: {result.message}")
    q = (y * scale).reshape(m, 4)
    dr, dv = end_pose_errors(problem, q, target_R, target_r)
    pos, rot = float(np.linalg.norm(dr)), float(np.linalg.norm(dv))
    return BaselineResult(
        method="penalty+BFGS", success=pos <= 1e-9 and rot <= 1e-9,
        energy_J=0.5 * float(np.sum(problem.stiffness * q**2)), joints=q,
        position_error_m=pos, rotation_error_rad=rot, iterations=iterations,
        seconds=time.perf_counter() - start, message="; ".join(messages[-2:]),
        function_evaluations=evaluations)


def _reference():
    try:
        from feedload.testing import reference
    except ImportError as error:  # pragma: no cover - depends on another engineer's file
        raise RuntimeError("feedload/testing/reference.py (slsqp_minimum) is not available") from error
    return reference


def slsqp(problem, angle_rad, derivatives, x0=None) -> BaselineResult:
    """:func:`feedload.testing.reference.slsqp_minimum` from ``x0`` (None: its default start)."""
    reference = _reference()
    start = time.perf_counter()
    result = reference.slsqp_minimum(problem, angle_rad, x0=x0, derivatives=derivatives)
    seconds = time.perf_counter() - start
    joints = np.asarray(result.joints, dtype=float).reshape(problem.n_joints, 4)
    return BaselineResult(
        method=f"SLSQP {derivatives}", success=bool(result.success),
        energy_J=float(result.energy_J), joints=joints,
        position_error_m=float(result.position_error_m),
        rotation_error_rad=float(result.rotation_error_rad),
        iterations=int(result.iterations), seconds=seconds, message=str(result.message))


def slsqp_fd(problem, angle_rad, x0=None) -> BaselineResult:
    """SLSQP with finite-difference gradient and constraint Jacobian."""
    return slsqp(problem, angle_rad, "finite-difference", x0)


def slsqp_analytic(problem, angle_rad, x0=None) -> BaselineResult:
    """SLSQP with the analytic energy gradient and pose Jacobian."""
    return slsqp(problem, angle_rad, "analytic", x0)
