"""Last resort for guides with joint stops: bounded solves in the joint coordinates.

Newton on the end wrench (with the soft-to-hard homotopy of the stops) is the solver.
Where it finds no minimum at an angle of a guide with limits, two bounded problems in
the 4(n-1) joint coordinates, with analytic derivatives from the compiled kinematics,
decide what is true:

- :func:`closest_pose`: the smallest end-pose error reachable inside the limits
  (bounded least squares, several starts). Only when it is clearly above the pose
  tolerance is the angle refused as unreachable, with that error in the message.
- :func:`bounded_minimum`: the energy minimum inside the limits (SLSQP with bounds),
  warm-started from a neighbouring angle's solution or the closest pose, then polished by
  Newton on the wrench (or, where that fails, by the active-set Newton in the joint
  coordinates of :mod:`feedload.solver.active_set`) so that the end pose holds to
  round-off, and certified.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import least_squares, minimize

from feedload.solver import active_set, kernels, pieces

#: an end-pose error (max of metres and radians) above this, with every start of the
#: bounded least squares, is shown unreachable (1e3 times the 1e-9 pose tolerance)
UNREACHABLE_ERROR = 1e-6
#: starts of the bounded least squares: zero, the warm starts, then random ones
CLOSEST_POSE_RANDOM_STARTS = 4
#: standard deviation of the random start rotations, as a fraction of each limit [-]
START_SPREAD = 0.5
SLSQP_MAX_ITERATIONS = 500
#: rounds of SLSQP_MAX_ITERATIONS before a bounded minimum is given up
SLSQP_ROUNDS = 10


def free_coordinates(x, lo, hi) -> np.ndarray:
    """Mask of the coordinates ``x`` that are off their stops ``lo``, ``hi`` (by more than
    1e-9, relative to the stop); a coordinate without a stop (an infinite bound) is free."""
    x, lo, hi = (np.asarray(a, dtype=float) for a in (x, lo, hi))
    # the margin of a missing stop is 0, not 1e-9 * inf (-inf + inf would be NaN: not free)
    margin_lo = np.where(np.isfinite(lo), 1e-9 * np.maximum(1.0, np.abs(lo)), 0.0)
    margin_hi = np.where(np.isfinite(hi), 1e-9 * np.maximum(1.0, np.abs(hi)), 0.0)
    return (x > lo + margin_lo) & (x < hi - margin_hi)


def _kinematics(problem, x, target):
    """Residual (6,): position [m], skew part of R_t^T R_end [-]; Jacobian (6, N), against
    ``target`` (a :class:`feedload.solver.kernels.Target` of one pose)."""
    target_R, target_r = target
    screws = pieces.chain_screws(problem, np.reshape(x, (-1, 4)), target)
    frames, centres, jac = screws.frames, screws.centres, screws.jacobian
    A = target_R.T @ frames[-1]
    skew = 0.5 * np.array([A[2, 1] - A[1, 2], A[0, 2] - A[2, 0], A[1, 0] - A[0, 1]])
    jac[3:] = 0.5 * (np.trace(A) * np.eye(3) - A) @ target_R.T @ jac[3:]
    return np.concatenate([centres[-1] - target_r, skew]), jac, np.trace(A)


def _bounds(problem):
    return np.tile(problem.lower, problem.n_joints), np.tile(problem.upper, problem.n_joints)


def pose_errors(problem, angle_rad, joints):
    """End position error [m] and rotation error [rad] of ``joints`` at ``angle_rad``."""
    target_R, target_r = problem.targets([angle_rad])
    frames, centres = pieces.piece_frames(problem, np.reshape(joints, (-1, 4)))
    rot = kernels.rotation_vector(np.ascontiguousarray(frames[-1] @ target_R[0].T))
    return float(np.linalg.norm(centres[-1] - target_r[0])), float(np.linalg.norm(rot))


def unreachable_message(position_error, rotation_error) -> str:
    """Why an angle is refused when :func:`closest_pose` misses its end pose by more than
    ``UNREACHABLE_ERROR``: position [m] and rotation [rad] of that miss."""
    return ("unreachable within joint limits: the closest end pose inside the limits misses "
            f"by {position_error:.3g} m, {rotation_error:.3g} rad (bounded least squares)")


def closest_pose(problem, angle_rad, warm_starts=(), seed=0):
    """Smallest end-pose error reachable inside the joint limits.

    Returns (position error [m], rotation error [rad], joints (n-1, 4)) of the best of
    several bounded least-squares solves (position scaled by the guide's length).
    """
    targets = problem.targets([angle_rad])
    target = kernels.Target(targets.R[0], targets.r[0])
    lo, hi = _bounds(problem)
    rng = np.random.default_rng(seed)
    spread = np.where(np.isfinite(hi), START_SPREAD * np.minimum(hi, -lo), 0.1)
    spread[3::4] = 0.0
    starts = [np.zeros(lo.size)] + [np.ravel(w) for w in warm_starts]
    starts += [rng.normal(0.0, 1.0, lo.size) * spread for _ in range(CLOSEST_POSE_RANDOM_STARTS)]
    best = None
    for x0 in starts:
        x = _fit_pose(problem, target, x0)
        errors = pose_errors(problem, angle_rad, x)
        if best is None or max(errors) < max(best[:2]):
            best = (errors[0], errors[1], x.reshape(-1, 4))
        if max(best[:2]) <= 1e-12:
            break
    return best


def _fit_pose(problem, target, x0):
    """A shape inside the limits whose end is as close to ``target`` as the bounded least
    squares from ``x0`` gets (position scaled by the guide's length); flat (N,)."""
    lo, hi = _bounds(problem)
    scale = np.array([1.0 / problem.length] * 3 + [1.0] * 3)

    def fun(x):
        return scale * _kinematics(problem, x, target)[0]

    def jac(x):
        return scale[:, None] * _kinematics(problem, x, target)[1]

    # least_squares wants lo < hi: a locked coordinate (stops that meet) gets a round-off gap
    locked = hi <= lo
    if locked.any():
        hi = hi.copy()
        hi[locked] = lo[locked] + 1e-12 * np.maximum(1.0, np.abs(lo[locked]))
    return least_squares(fun, np.clip(np.ravel(x0), lo, hi), jac=jac, bounds=(lo, hi),
                         xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=200).x


def descend_within_limits(problem, angle_rad, joints):
    """Where a guide with stops goes from the shape ``joints`` (n-1, 4) with its end moved
    to the pose at ``angle_rad`` [rad]: the shape is first brought onto that pose inside the
    limits (bounded least squares from it: the nearest such shape), then the energy is
    minimised inside the limits from there (:func:`bounded_minimum`).

    Returns (wrench (6,), joints (n-1, 4), energy of the start shape on the pose [J]) or
    None when the start cannot be brought onto the pose or no minimum is polished.
    """
    targets = problem.targets([angle_rad])
    target = kernels.Target(targets.R[0], targets.r[0])
    start = _fit_pose(problem, target, joints)
    if max(pose_errors(problem, angle_rad, start)) > UNREACHABLE_ERROR:
        return None
    found = bounded_minimum(problem, angle_rad, start)
    if found is None:
        return None
    return found[0], found[1], problem.energy(start.reshape(-1, 4))


def bounded_minimum(problem, angle_rad, x0):
    """Energy minimum inside the limits from ``x0`` (SLSQP, bounds, analytic derivatives),
    polished by Newton on the wrench or, where that fails, by the active-set Newton in
    the joint coordinates.

    SLSQP runs in rounds of SLSQP_MAX_ITERATIONS, each from the last one's point, until a
    polish succeeds (its tolerance is never met at round-off; near a snap on the stops it
    can need thousands of iterations to settle the active set). Returns (wrench (6,),
    joints (n-1, 4)) or None.
    """
    targets = problem.targets([angle_rad])
    target = kernels.Target(targets.R[0], targets.r[0])
    k = np.tile(problem.stiffness, problem.n_joints)
    lo, hi = _bounds(problem)
    bounds = [(a if np.isfinite(a) else None, b if np.isfinite(b) else None)
              for a, b in zip(lo, hi)]
    constraint = {"type": "eq",
                  "fun": lambda x: _kinematics(problem, x, target)[0],
                  "jac": lambda x: _kinematics(problem, x, target)[1]}
    x = np.clip(np.ravel(x0), lo, hi)
    energy, gradient = _energy(problem, k)
    for _ in range(SLSQP_ROUNDS):
        result = minimize(energy, x, jac=gradient,
                          method="SLSQP", bounds=bounds, constraints=[constraint],
                          options={"maxiter": SLSQP_MAX_ITERATIONS, "ftol": 1e-15})
        x = np.clip(result.x, lo, hi)
        polished = _polish(problem, target, x, k, lo, hi)
        if polished is not None or result.success:
            return polished
    return None


def _energy(problem, k):
    """The energy [J] of flat joints and its gradient: the springs' 1/2 k x^2, plus
    gravity's potential for a heavy guide (its gradient minus the weights' forces)."""
    if not problem.is_heavy:
        return (lambda x: 0.5 * float(np.dot(k, x * x))), (lambda x: k * x)

    def energy(x):
        return problem.energy(np.reshape(x, (-1, 4)))

    def gradient(x):
        screws = pieces.chain_screws(problem, np.reshape(x, (-1, 4)))
        return k * x - pieces.weight_forces(problem, screws)

    return energy, gradient


def _polish(problem, target, x, k, lo, hi):
    """(wrench, joints) of the equilibrium that the bounded point ``x`` (flat) approximates,
    holding the end pose to round-off, or None."""
    residual, jac, trace = _kinematics(problem, x, target)
    if trace <= 1.0 or np.abs(residual).max() > 1e-5:
        return None
    # the wrench that balances the free coordinates: J_free^T lam = k q_free
    free = free_coordinates(x, lo, hi)
    if free.sum() < 6:
        return None
    loads = k * x
    if problem.is_heavy:
        loads = loads - pieces.weight_forces(problem, pieces.chain_screws(problem,
                                                                          x.reshape(-1, 4)))
    lam0 = np.linalg.lstsq(jac[:, free].T, loads[free], rcond=None)[0]
    lam0[3:] = target.R @ lam0[3:]  # the skew rows measure rotation in the target frame
    status, _, lam, q = kernels.newton(problem.arrays, problem.n_joints, lam0, target, 40)
    if status == kernels.CONVERGED and np.abs(q.ravel() - x).max() <= 1e-4:
        return lam, q
    # a guide pulled taut: the shooting's basin is too small; polish in the joint coordinates
    # (SLSQP leaves a coordinate on its stop only to about its own tolerance)
    polished = active_set.solve(problem, target, x.reshape(-1, 4), lam0, on_stop=1e-7)
    if polished is None or np.abs(polished[1].ravel() - x).max() > 1e-4:
        return None
    return polished[0], polished[1]
