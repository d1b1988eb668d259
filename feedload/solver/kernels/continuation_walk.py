"""One continuation walk along a branch of minima over a grid of angles, with the branch's
tangent as predictor and halved steps where needed (docs/solver.md, "Search", item 2:
"Continuation").
"""

import numpy as np
from numba import njit

from feedload.solver.kernels._linalg import det_sign, lu_solve
from feedload.solver.kernels._rotations import cross3
from feedload.solver.kernels.certificate import certify_one
from feedload.solver.kernels.damped_newton import newton_solve, pose_errors
from feedload.solver.kernels.records import (
    CERT_DUAL_FEASIBLE,
    CERT_ENERGY,
    CERT_POSITION_ERROR,
    CERT_ROTATION_ERROR,
    CERT_SIZE,
    CERT_STABLE,
    CONVERGED,
    WALK_DONE,
    WALK_FOLD,
    WALK_UNSTABLE,
    NewtonSettings,
    Target,
)
from feedload.solver.kernels.shooting import guide_energy, march, target_pose

#: angles closer than this [rad] are one angle to the walk (a sum of halved steps)
ANGLE_ROUND_OFF = 1e-12


@njit(cache=True, nogil=True)
def _heavy_tangent(guide, lam, jacobian, angle, tangent):
    """:func:`_branch_tangent` of a heavy guide: the weights do not turn with the end, so
    the branch does not move as a rigid body; d residual / d angle at fixed ``lam`` is
    taken by central differences of two marches (the predictor needs no more), and
    t = -J^-1 d residual / d angle."""
    step = 1e-6
    target = Target(np.empty((3, 3)), np.empty(3))
    q = np.empty((guide.weights.shape[0] - 1, 4))
    ahead = np.empty(6)
    behind = np.empty(6)
    unused = np.empty((6, 6))
    target_pose(guide, angle + step, target)
    march(guide, lam, target, q, ahead, unused, False)
    target_pose(guide, angle - step, target)
    march(guide, lam, target, q, behind, unused, False)
    rhs = np.empty(6)
    for i in range(6):
        rhs[i] = -(ahead[i] - behind[i]) / (2.0 * step)
    return lu_solve(jacobian, rhs, tangent)


@njit(cache=True, nogil=True)
def _branch_tangent(guide, lam, jacobian, target_centre, angle, tangent):
    """d lam / d angle [N/rad, N m/rad] along a branch, at the equilibrium ``lam`` whose
    end-pose Jacobian d residual / d lam is ``jacobian`` and whose target centre is
    ``target_centre`` [m], at the guide angle ``angle`` [rad].

    Turning the target by d angle about the axis (a, p) moves it by v = a x (r - p) and
    turns it by a; lam's moment is about the target, so the joints' moments move as if M
    moved by v x F. The wrench undoes both: J t = (v, a) - J (0, v x F), i.e.
    t = J^-1 (v, a) - (0, v x F). False when J is singular (at a fold): the walk then
    extrapolates without it.
    """
    if guide.heavy:
        return _heavy_tangent(guide, lam, jacobian, angle, tangent)
    a = guide.axis_direction
    arm = np.empty(3)
    for i in range(3):
        arm[i] = target_centre[i] - guide.axis_point[i]
    rhs = np.empty(6)
    v = np.empty(3)
    cross3(a, arm, v)
    for i in range(3):
        rhs[i] = v[i]
        rhs[3 + i] = a[i]
    if not lu_solve(jacobian, rhs, tangent):
        return False
    shift = np.empty(3)
    cross3(v, lam[0:3], shift)
    for i in range(3):
        tangent[3 + i] -= shift[i]
    return True


@njit(cache=True, nogil=True)
def walk(guide, settings, lam_start, q_start, angles, begin, stop, out):
    """Follow one equilibrium branch of ``guide`` by continuation from ``angles[begin]`` to
    ``angles[stop]`` (``angles`` [rad]), from the equilibrium ``lam_start``, ``q_start``.

    Each grid step is tried whole, from a predictor (the branch's tangent, bent through the
    previous point: third order in the step), and halved when Newton fails
    or a joint coordinate moves by more than ``settings.max_joint_step``. The walk ends
    where the step cannot be made in ``settings.max_halvings`` halvings (a fold, or a
    branch that stops existing) or where the branch turns unstable. Newton gets
    ``settings.max_iterations`` per try. Solutions are recorded in ``out``
    (:class:`WalkOutput`) at grid points ``begin + direction ... stop`` (``out.valid`` marks
    them; ``out.cert`` rows hold CERT_ENERGY, the pose errors and CERT_STABLE). ``out.end``
    gets the angle [rad] where the walk ended and how (WALK_*), ``out.end_lam`` and
    ``out.end_q`` the equilibrium there. Returns the last grid index reached.
    """
    out_end = out.end
    end_lam = out.end_lam
    end_q = out.end_q
    direction = 1 if stop >= begin else -1
    n_joints = q_start.shape[0]
    lam = lam_start.copy()
    q = q_start.copy()
    prev_lam = lam_start.copy()
    prev_angle = angles[begin]
    have_prev = False
    cur_angle = angles[begin]
    trial_lam = np.empty(6)
    pred = np.empty(6)
    trial_q = np.empty((n_joints, 4))
    target = Target(np.empty((3, 3)), np.empty(3))
    trial_residual = np.empty(6)
    trial_jacobian = np.empty((6, 6))
    newton_settings = NewtonSettings(settings.max_iterations, 0.0, True)
    last = begin
    out_end[0] = cur_angle
    out_end[1] = WALK_DONE
    end_lam[:] = lam
    end_q[:, :] = q
    if begin == stop:
        return last
    residual = np.empty(6)
    jacobian = np.empty((6, 6))
    full = np.empty(CERT_SIZE)
    tangent = np.empty(6)
    target_pose(guide, angles[begin], target)
    march(guide, lam, target, trial_q, residual, jacobian, True)
    have_tangent = _branch_tangent(guide, lam, jacobian, target.r, angles[begin], tangent)
    sign = det_sign(jacobian)
    for i in range(begin + direction, stop + direction, direction):
        goal = angles[i]
        sub = goal - cur_angle
        halvings = 0
        iterations = 0
        while True:
            trial_angle = cur_angle + sub
            if (sub > 0 and trial_angle > goal) or (sub < 0 and trial_angle < goal) or \
                    abs(goal - trial_angle) <= ANGLE_ROUND_OFF:
                trial_angle = goal  # halved steps add up to the goal only to round-off
            target_pose(guide, trial_angle, target)
            h = trial_angle - cur_angle
            if have_tangent:
                # the branch's tangent here, bent to pass through the previous point
                for k in range(6):
                    pred[k] = lam[k] + tangent[k] * h
                back = prev_angle - cur_angle
                if have_prev and abs(back) > ANGLE_ROUND_OFF:
                    for k in range(6):
                        bend = (prev_lam[k] - lam[k] - tangent[k] * back) / (back * back)
                        pred[k] += bend * h * h
            elif have_prev and cur_angle != prev_angle:
                ratio = h / (cur_angle - prev_angle)
                for k in range(6):
                    pred[k] = lam[k] + (lam[k] - prev_lam[k]) * ratio
            else:
                pred[:] = lam
            status, its = newton_solve(guide, pred, target, newton_settings, trial_lam, trial_q,
                                       trial_residual, trial_jacobian)
            iterations += its
            ok = status == CONVERGED
            if ok:
                for j in range(n_joints):
                    for k in range(4):
                        if abs(trial_q[j, k] - q[j, k]) > settings.max_joint_step:
                            ok = False
            if ok:
                prev_lam[:] = lam
                prev_angle = cur_angle
                have_prev = True
                lam[:] = trial_lam
                q[:, :] = trial_q
                residual[:] = trial_residual
                jacobian[:, :] = trial_jacobian
                have_tangent = _branch_tangent(guide, lam, jacobian, target.r, trial_angle,
                                               tangent)
                cur_angle = trial_angle
                if cur_angle == goal:
                    break
            else:
                sub *= 0.5
                halvings += 1
                if halvings > settings.max_halvings:
                    out_end[0] = cur_angle
                    out_end[1] = WALK_FOLD
                    end_lam[:] = lam
                    end_q[:, :] = q
                    return last
        # Newton's residual is this point's, its (lazy) Jacobian this point's to round-off
        new_sign = det_sign(jacobian)
        if new_sign == 0 or new_sign != sign:
            certify_one(guide, q, lam, target, full)
            if full[CERT_STABLE] < 0.5 or full[CERT_DUAL_FEASIBLE] < 0.5:
                out_end[1] = WALK_UNSTABLE
                return last
            sign = new_sign
        out.cert[i, CERT_ENERGY] = guide_energy(guide, q)
        out.cert[i, CERT_POSITION_ERROR], out.cert[i, CERT_ROTATION_ERROR] = \
            pose_errors(residual)
        out.cert[i, CERT_STABLE] = 1.0
        out.lam[i] = lam
        out.q[i] = q
        out.iterations[i] = iterations
        out.valid[i] = True
        last = i
        out_end[0] = cur_angle
        end_lam[:] = lam
        end_q[:, :] = q
    return last
