"""Damped Newton on the six end-wrench unknowns (docs/solver.md, "One equilibrium:
shooting on the end wrench"), with the soft-to-hard homotopy across changes of the
stops' active set (docs/solver.md, "Joint limits").
"""

import numpy as np
from numba import njit

from feedload.solver.kernels._linalg import lu_solve
from feedload.solver.kernels.records import (
    CONVERGED,
    MAX_ITERATIONS,
    SINGULAR,
    STALLED,
    NewtonSettings,
    Target,
)
from feedload.solver.kernels.shooting import MARCH_SCRATCH_SIZE, march_soft

# end pose tolerance targeted by Newton [m] and [rad]; docs/model.md section 4 asks for 1e-9
POSE_TOL = 1e-12


# step halvings in one Newton line search before the start is given up as stalled
MAX_BACKTRACKS = 10


@njit(cache=True, nogil=True)
def _merit(residual, length_scale):
    acc = 0.0
    for i in range(3):
        acc += (residual[i] / length_scale) ** 2 + residual[3 + i] ** 2
    return np.sqrt(acc)


@njit(cache=True, nogil=True)
def pose_errors(residual):
    pos = np.sqrt(residual[0] ** 2 + residual[1] ** 2 + residual[2] ** 2)
    rot = np.sqrt(residual[3] ** 2 + residual[4] ** 2 + residual[5] ** 2)
    return pos, rot


@njit(cache=True, nogil=True)
def newton_solve(guide, lam0, target, settings, lam, q, residual, jacobian):
    """Damped Newton on the 6 end-wrench unknowns from ``lam0`` towards ``target``.

    ``settings`` (:class:`NewtonSettings`): with hard stops (``softness`` 0) on a guide
    with joint limits, a Newton that fails (it stalls where the clipped spring law changes
    its active set) is retried by homotopy from soft to hard stops (:func:`_homotopy`).
    Writes the solution wrench to ``lam``, its joint coordinates to ``q``, and the end-pose
    ``residual`` (6,) and its Jacobian (6, 6) d residual / d lam at the returned ``lam``,
    as :func:`march` gives them there; with ``settings.lazy``, the Jacobian of the last
    iterate but one when the last step converged (that step's march then skips it: a
    continuation step from a good predictor converges in one step, and the two Jacobians
    differ by round-off). Returns (status, iterations).
    """
    status, iterations = _damped_newton(guide, lam0, target, settings.max_iterations, lam, q,
                                        settings.softness, residual, jacobian, settings.lazy)
    if status == CONVERGED or settings.softness > 0.0 \
            or not _has_limits(guide.lower, guide.upper):
        return status, iterations
    status2, more = _homotopy(guide, lam0, target, settings.max_iterations, lam, q,
                              residual, jacobian, settings.lazy)
    return status2, iterations + more


@njit(cache=True, nogil=True)
def _has_limits(lower, upper):
    for c in range(4):
        if np.isfinite(lower[c]) or np.isfinite(upper[c]):
            return True
    return False


# soft-to-hard homotopy of the joint stops: each stop is rounded over this fraction of its
# range (see the march's rounded stops), from wide (a smooth problem Newton solves from
# afar) to round-off
SOFTNESS_LADDER = (0.3, 0.1, 0.03, 0.01, 3e-3, 1e-3, 3e-4, 1e-4, 3e-5, 1e-5, 1e-6, 1e-7,
                   1e-9, 1e-11)


@njit(cache=True, nogil=True)
def _homotopy(guide, lam0, target, max_iterations, lam, q, residual, jacobian, lazy):
    """Newton across changes of the active set of the joint stops, by homotopy.

    Solves the guide with rounded stops (a smooth problem, every coordinate strictly
    inside its limits) for decreasing roundness, each level started from the previous
    level's wrench, then with the hard stops. A level that fails is skipped (the next,
    harder one starts from the last success). ``residual`` and ``jacobian`` receive those
    of the returned ``lam`` (see :func:`newton_solve`, also for ``lazy``). Returns
    (status, iterations).
    """
    current = lam0.copy()
    trial = np.empty(6)
    trial_q = np.empty_like(q)
    total = 0
    solved = False
    for softness in SOFTNESS_LADDER:
        status, its = _damped_newton(guide, current, target, max_iterations, trial, trial_q,
                                     softness, np.empty(6), np.empty((6, 6)), False)
        total += its
        if status == CONVERGED:
            current[:] = trial
            solved = True
        elif not solved:
            return status, total  # not even the smooth problem is solved from this start
    status, its = _damped_newton(guide, current, target, max_iterations, lam, q,
                                 0.0, residual, jacobian, lazy)
    return status, total + its


@njit(cache=True, nogil=True)
def _damped_newton(guide, lam0, target, max_iterations, lam, q, softness, residual, jacobian,
                   lazy):
    """Damped Newton with stops of the given ``softness`` (0: hard), no homotopy (see
    :func:`newton_solve`).

    A backtracking trial is marched without the Jacobian, and the accepted one again with
    it: a rejected trial's Jacobian is never used, and each march gives the same numbers
    with or without it. The full step is marched with it only while full steps are
    accepted (from a poor start most are refused, and the Jacobian costs 2 to 3 marches).
    """
    trial_res = np.empty(6)
    trial_jac = np.empty((6, 6))
    trial_q = np.empty_like(q)
    step = np.empty(6)
    trial = np.empty(6)
    scratch = np.empty(MARCH_SCRATCH_SIZE)
    lam[:] = lam0
    march_soft(guide, lam, target, q, residual, jacobian, True, softness, scratch)
    merit = _merit(residual, guide.length_scale)
    # march the full step with the Jacobian only while full steps are being taken: far
    # from a solution most are refused, and a refused trial's Jacobian is thrown away
    speculate = True
    for iteration in range(max_iterations + 1):
        pos, rot = pose_errors(residual)
        if pos <= POSE_TOL and rot <= POSE_TOL:
            return CONVERGED, iteration
        if iteration == max_iterations or not np.isfinite(merit):
            return MAX_ITERATIONS, iteration
        neg = -residual
        if not lu_solve(jacobian, neg, step):
            return SINGULAR, iteration
        alpha = 1.0
        accepted = False
        have_jacobian = False
        for backtrack in range(MAX_BACKTRACKS):
            for i in range(6):
                trial[i] = lam[i] + alpha * step[i]
            have_jacobian = backtrack == 0 and speculate and not lazy
            march_soft(guide, trial, target, trial_q, trial_res, trial_jac,
                       have_jacobian, softness, scratch)
            trial_merit = _merit(trial_res, guide.length_scale)
            if trial_merit < (1.0 - 1e-4 * alpha) * merit:
                accepted = True
                trial_pos, trial_rot = pose_errors(trial_res)
                converged = trial_pos <= POSE_TOL and trial_rot <= POSE_TOL
                if not have_jacobian and not (lazy and converged):
                    march_soft(guide, trial, target, trial_q, trial_res,
                               trial_jac, True, softness, scratch)
                    have_jacobian = True
                speculate = backtrack == 0
                break
            alpha *= 0.5
        if not accepted:
            # round-off floor: no further decrease is possible
            if pos <= 1e-10 and rot <= 1e-10:
                return CONVERGED, iteration
            return STALLED, iteration
        lam[:] = trial
        q[:, :] = trial_q
        residual[:] = trial_res
        if have_jacobian:
            jacobian[:, :] = trial_jac
        merit = trial_merit
    return MAX_ITERATIONS, max_iterations


@njit(cache=True, nogil=True)
def newton_batch(guide, lam0, target_index, targets, max_iterations, lam_out,
                 q_out, status_out, iterations_out):
    """:func:`newton_solve` with hard stops for every row of ``lam0``; row i aims at target
    ``target_index[i]``."""
    settings = NewtonSettings(max_iterations, 0.0, False)
    for b in range(lam0.shape[0]):
        k = target_index[b]
        status, iterations = newton_solve(guide, lam0[b], Target(targets.R[k], targets.r[k]),
                                          settings, lam_out[b], q_out[b], np.empty(6),
                                          np.empty((6, 6)))
        status_out[b] = status
        iterations_out[b] = iterations


def newton(guide, n_joints, lam0, target, max_iterations):
    """:func:`newton_solve` with hard stops called from Python: (status, iterations,
    lam (6,), q (n-1, 4)).

    It runs as :func:`newton_batch` of one row, so that a process loads the machine code of
    one Newton kernel rather than two."""
    lam, q = np.empty((1, 6)), np.empty((1, n_joints, 4))
    status, iterations = np.empty(1, dtype=np.int64), np.empty(1, dtype=np.int64)
    one = np.ascontiguousarray  # C-contiguous float64, the layout the kernel is compiled for
    targets = Target(one(target.R, dtype=float).reshape(1, 3, 3),
                     one(target.r, dtype=float).reshape(1, 3))
    newton_batch(guide, one(lam0, dtype=float).reshape(1, 6), np.zeros(1, dtype=np.int64),
                 targets, max_iterations, lam, q, status, iterations)
    return int(status[0]), int(iterations[0]), lam[0], q[0]
