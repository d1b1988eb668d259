"""The shooting march: the joint coordinates that balance an end wrench, joint by joint from
B_0 outwards, with hard or rounded (soft) stops, and the end pose they reach
(docs/solver.md, "One equilibrium: shooting on the end wrench"); also the forward
kinematics of a shape and the target pose at a guide angle.
"""

import numpy as np
from numba import njit

from feedload.solver.kernels._linalg import matmul3
from feedload.solver.kernels._rotations import (
    cross3,
    joint_rotation,
    joint_rotation_cs,
    rotation_vector_to,
)
from feedload.solver.kernels.records import Target


@njit(cache=True, nogil=True)
def _softplus(u, width):
    """width * log(1 + exp(u / width)), without overflow, and its slope, the sigmoid of
    u / width (one exp serves both)."""
    if u > 0.0:
        e = np.exp(-u / width)
        return u + width * np.log1p(e), 1.0 / (1.0 + e)
    e = np.exp(u / width)
    return width * np.log1p(e), e / (1.0 + e)


@njit(cache=True, nogil=True)
def _clip(value, lo, hi, softness):
    """Spring law clipped to [lo, hi]: (coordinate, d coordinate / d value).

    ``softness`` 0 is the hard stop (slope 0 or 1). A positive ``softness`` rounds each
    stop over a width ``softness * (hi - lo)`` (or ``softness * |bound|`` when one side is
    free) with a _softplus: the law of a smooth, convex stop energy whose coordinate stays
    strictly inside [lo, hi] and tends to the hard law as ``softness`` goes to 0.
    """
    if hi <= lo:
        return lo, 0.0  # stops that meet lock the coordinate (no width to round over)
    lo_ok = softness > 0.0 and np.isfinite(lo)
    hi_ok = softness > 0.0 and np.isfinite(hi)
    if not (lo_ok or hi_ok):
        if value < lo:
            return lo, 0.0
        if value > hi:
            return hi, 0.0
        return value, 1.0
    if lo_ok and hi_ok:
        width = softness * (hi - lo)
        above_lo, slope_lo = _softplus(value - lo, width)
        above_hi, slope_hi = _softplus(value - hi, width)
        return lo + above_lo - above_hi, slope_lo - slope_hi
    if lo_ok:
        width = softness * max(abs(lo), 1e-12)
        above_lo, slope_lo = _softplus(value - lo, width)
        return lo + above_lo, slope_lo
    width = softness * max(abs(hi), 1e-12)
    below_hi, slope_hi = _softplus(hi - value, width)
    return hi - below_hi, slope_hi


#: floats of scratch one march works in (:func:`march_soft`): the Jacobian's angular
#: velocities and position derivatives (6, 3) each, four 3 x 3 matrices and fourteen
#: 3-vectors; the heavy march (:func:`march_heavy`) also needs the moments' derivatives
#: (6, 3) and up to twenty 3-vectors
MARCH_SCRATCH_SIZE = 3 * 18 + 4 * 9 + 20 * 3


@njit(cache=True, nogil=True)
def march(guide, lam, target, q, residual, jacobian, with_jacobian):
    """:func:`march_soft` with hard stops."""
    march_soft(guide, lam, target, q, residual, jacobian, with_jacobian, 0.0,
               np.empty(MARCH_SCRATCH_SIZE))


@njit(cache=True, nogil=True)
def march_soft(guide, lam, target, q, residual, jacobian, with_jacobian,
               softness, scratch):
    """Joint coordinates that balance the end wrench ``lam``; end-pose residual.

    Parameters
    ----------
    guide : GuideArrays  the guide (start pose, stiffness, limits, piece length)
    lam : (6,) end wrench on the guide, force [N] then moment about r_target [N m]
    target : Target  target pose of B_{n-1}: frame R (3, 3), centre r (3,) [m]
    q : (n-1, 4) output joint coordinates
    residual : (6,) output: end position error [m], end rotation vector error [rad]
    jacobian : (6, 6) output d residual / d lam (when ``with_jacobian``)
    softness : 0 for hard joint stops, > 0 for rounded ones (see :func:`_clip`)
    scratch : (MARCH_SCRATCH_SIZE,) work space, overwritten (a caller that marches many
        times allocates it once: the march itself is cheap beside an allocation)

    The Jacobian is marched in forward mode, one column per wrench component: the
    derivative of each frame as its world angular velocity w (dR = [w]x R) and of each
    centre as a vector. A joint Q = Ry(theta) Rx(psi) Rz(phi) turns about e_y, Ry e_x
    and the twist axis u = Ry Rx e_z of its parent frame, so w gains R (e_y dtheta +
    Ry e_x dpsi + u dphi) across it: three vectors a column instead of two 3 x 3 products.
    """
    n_joints = q.shape[0]
    lower = guide.lower
    upper = guide.upper
    piece_length = guide.piece_length
    F = lam[0:3]
    M = lam[3:6]
    w = scratch[0:18].reshape((6, 3))
    dr = scratch[18:36].reshape((6, 3))
    matrices = scratch[36:72].reshape((4, 3, 3))
    vectors = scratch[72:114].reshape((14, 3))
    R, Q, R_next, T1 = matrices[0], matrices[1], matrices[2], matrices[3]
    arm, Mj, m, tmp, dMj = vectors[0], vectors[1], vectors[2], vectors[3], vectors[4]
    dm, u, t, du, dt, r = (vectors[5], vectors[6], vectors[7], vectors[8], vectors[9],
                           vectors[10])
    v, omega, turn = vectors[11], vectors[12], vectors[13]
    if guide.heavy:
        march_heavy(guide, lam, target, q, residual, jacobian, with_jacobian, softness,
                    scratch)
        return
    R[:, :] = guide.start_R
    r[:] = guide.start_r
    w[:, :] = 0.0
    dr[:, :] = 0.0
    stiffness = guide.stiffness
    # compliances: a multiply is cheaper than a divide in the loop below
    cy, cx, cz, cd = (1.0 / stiffness[0], 1.0 / stiffness[1], 1.0 / stiffness[2],
                      1.0 / stiffness[3])
    for j in range(n_joints):
        # moment of the end wrench about this joint's pivot r_{j-1}
        for i in range(3):
            arm[i] = target.r[i] - r[i]
        cross3(arm, F, tmp)
        for i in range(3):
            Mj[i] = M[i] + tmp[i]
        for i in range(3):  # m = R_{j-1}^T M_j
            m[i] = R[0, i] * Mj[0] + R[1, i] * Mj[1] + R[2, i] * Mj[2]
        # spring laws, clipped to the box D: theta about y, psi about Ry x, phi about z_j
        theta, g_t = _clip(m[1] * cy, lower[0], upper[0], softness)
        c, s = np.cos(theta), np.sin(theta)
        psi, g_p = _clip((c * m[0] - s * m[2]) * cx, lower[1], upper[1], softness)
        cp, sp = np.cos(psi), np.sin(psi)
        u[0] = s * cp
        u[1] = -sp
        u[2] = c * cp
        phi, g_f = _clip((u[0] * m[0] + u[1] * m[1] + u[2] * m[2]) * cz, lower[2],
                         upper[2], softness)
        for i in range(3):
            t[i] = R[i, 0] * u[0] + R[i, 1] * u[1] + R[i, 2] * u[2]
        dz, g_d = _clip((t[0] * F[0] + t[1] * F[1] + t[2] * F[2]) * cd, lower[3], upper[3],
                        softness)
        if with_jacobian:
            for p in range(6):
                # d M_j = dM - dr x F + arm x dF
                cross3(dr[p], F, tmp)
                for i in range(3):
                    dMj[i] = -tmp[i]
                if p < 3:
                    dF_p = p
                    # arm x e_p
                    dMj[(p + 1) % 3] += arm[(p + 2) % 3]
                    dMj[(p + 2) % 3] -= arm[(p + 1) % 3]
                else:
                    dF_p = -1
                    dMj[p - 3] += 1.0
                # dm = dR^T M_j + R^T dM_j = R^T (dM_j - w x M_j)
                cross3(w[p], Mj, tmp)
                for i in range(3):
                    v[i] = dMj[i] - tmp[i]
                for i in range(3):
                    dm[i] = R[0, i] * v[0] + R[1, i] * v[1] + R[2, i] * v[2]
                dth = g_t * dm[1] * cy
                dps = g_p * (c * dm[0] - s * dm[2] - (s * m[0] + c * m[2]) * dth) * cx
                du[0] = c * cp * dth - s * sp * dps
                du[1] = -cp * dps
                du[2] = -s * cp * dth - c * sp * dps
                dph = g_f * (u[0] * dm[0] + u[1] * dm[1] + u[2] * dm[2]
                             + du[0] * m[0] + du[1] * m[1] + du[2] * m[2]) * cz
                # dt = dR u + R du = w x t + R du
                cross3(w[p], t, tmp)
                for i in range(3):
                    dt[i] = tmp[i] + R[i, 0] * du[0] + R[i, 1] * du[1] + R[i, 2] * du[2]
                ddz = dt[0] * F[0] + dt[1] * F[1] + dt[2] * F[2]
                if dF_p >= 0:
                    ddz += t[dF_p]
                ddz = g_d * ddz * cd
                # the joint's angular velocity in its parent frame, then in the world
                omega[0] = c * dps + u[0] * dph
                omega[1] = dth + u[1] * dph
                omega[2] = -s * dps + u[2] * dph
                for i in range(3):
                    turn[i] = R[i, 0] * omega[0] + R[i, 1] * omega[1] + R[i, 2] * omega[2]
                for i in range(3):
                    w[p, i] += turn[i]
                    dr[p, i] += dt[i] * (piece_length + dz) + t[i] * ddz
        joint_rotation_cs(c, s, cp, sp, np.cos(phi), np.sin(phi), Q)
        matmul3(R, Q, R_next)
        R[:, :] = R_next
        for i in range(3):
            r[i] += t[i] * (piece_length + dz)
        q[j, 0] = theta
        q[j, 1] = psi
        q[j, 2] = phi
        q[j, 3] = dz
    # R_end R_target^T, world frame
    _pose_error(R, r, target.R, target.r, w, dr, residual, jacobian, with_jacobian, T1)


@njit(cache=True, nogil=True)
def _pose_error(R, r, goal_R, goal_r, w, dr, residual, jacobian, with_jacobian, turn):
    """A march's residual: position r - goal_r [m], rotation vector of R goal_R^T [rad]
    (world frame); its Jacobian from the marched derivatives (``dr``, and ``w``, for
    vee(dR R^T) = w). ``turn`` (3, 3) is scratch."""
    for i in range(3):
        residual[i] = r[i] - goal_r[i]
    for a in range(3):
        for b in range(3):
            turn[a, b] = R[a, 0] * goal_R[b, 0] + R[a, 1] * goal_R[b, 1] + R[a, 2] * goal_R[b, 2]
    rotation_vector_to(turn, residual[3:6])
    if with_jacobian:
        for p in range(6):
            for i in range(3):
                jacobian[i, p] = dr[p, i]
                jacobian[3 + i, p] = w[p, i]


@njit(cache=True, nogil=True)
def march_heavy(guide, lam, target, q, residual, jacobian, with_jacobian, softness,
                scratch):
    """:func:`march_soft` for a guide whose pieces have weight, marched from the end.

    The end wrench ``lam`` (force, moment about r_target) and the target pose fix the last
    joint: its piece B_{n-1} is at the target, and the loads beyond it are ``lam`` alone.
    Going inwards, joint j's slide dz is the force along B_j's axis t over k_d, which puts
    its pivot r_{j-1} = r_j - (l + dz) t; the twist axis is t, and with the twist known the
    axes of psi and theta follow from B_j's frame (R_{j-1} Ry e_x = R_j Rz(-phi) e_x,
    R_{j-1} e_y = R_j Rz(-phi) Rx(-psi) e_y), each coordinate its clipped spring law under
    the moment about the pivot. Stepping to B_{j-1} adds its weight (at its centre) to the
    loads beyond. ``residual`` is then B_0's pose error against the start pose: position
    [m] and rotation vector of R_0 R_start^T [rad]; ``jacobian`` its derivative over ``lam``
    (forward mode, as in :func:`march_soft`). A massless guide marches outwards instead, so
    that its numbers do not change (docs/solver.md, "Heavy guides").
    """
    n_joints = q.shape[0]
    lower = guide.lower
    upper = guide.upper
    piece_length = guide.piece_length
    weights = guide.weights
    w = scratch[0:18].reshape((6, 3))
    dr = scratch[18:36].reshape((6, 3))
    dMc = scratch[36:54].reshape((6, 3))
    matrices = scratch[54:90].reshape((4, 3, 3))
    vectors = scratch[90:150].reshape((20, 3))
    R, Q, R_prev, T1 = matrices[0], matrices[1], matrices[2], matrices[3]
    r, F, M, t, Mp = vectors[0], vectors[1], vectors[2], vectors[3], vectors[4]
    a_psi, a_th, tmp, tmp2, dt = vectors[5], vectors[6], vectors[7], vectors[8], vectors[9]
    dMp, dFc, da_psi, da_th, omega = (vectors[10], vectors[11], vectors[12], vectors[13],
                                      vectors[14])
    dv, turn, tF = vectors[15], vectors[16], vectors[17]
    R[:, :] = target.R
    for i in range(3):
        r[i] = target.r[i]
        F[i] = lam[i]
        M[i] = lam[3 + i]
    w[:, :] = 0.0
    dr[:, :] = 0.0
    dMc[:, :] = 0.0
    for p in range(3, 6):
        dMc[p, p - 3] = 1.0
    stiffness = guide.stiffness
    cy, cx, cz, cd = (1.0 / stiffness[0], 1.0 / stiffness[1], 1.0 / stiffness[2],
                      1.0 / stiffness[3])
    for j in range(n_joints - 1, -1, -1):
        for i in range(3):
            t[i] = R[i, 2]
        dz, g_d = _clip((t[0] * F[0] + t[1] * F[1] + t[2] * F[2]) * cd, lower[3], upper[3],
                        softness)
        arm_length = piece_length + dz
        cross3(t, F, tF)
        for i in range(3):
            Mp[i] = M[i] + arm_length * tF[i]  # moment about the pivot r_{j-1}
        phi, g_f = _clip((t[0] * Mp[0] + t[1] * Mp[1] + t[2] * Mp[2]) * cz, lower[2],
                         upper[2], softness)
        cf, sf = np.cos(phi), np.sin(phi)
        for i in range(3):
            a_psi[i] = R[i, 0] * cf - R[i, 1] * sf
        psi, g_p = _clip((a_psi[0] * Mp[0] + a_psi[1] * Mp[1] + a_psi[2] * Mp[2]) * cx,
                         lower[1], upper[1], softness)
        cp, sp = np.cos(psi), np.sin(psi)
        for i in range(3):
            a_th[i] = R[i, 0] * cp * sf + R[i, 1] * cp * cf - R[i, 2] * sp
        theta, g_t = _clip((a_th[0] * Mp[0] + a_th[1] * Mp[1] + a_th[2] * Mp[2]) * cy,
                           lower[0], upper[0], softness)
        c, s = np.cos(theta), np.sin(theta)
        joint_rotation_cs(c, s, cp, sp, cf, sf, Q)
        for a in range(3):  # R_{j-1} = R_j Q^T
            for b in range(3):
                R_prev[a, b] = R[a, 0] * Q[b, 0] + R[a, 1] * Q[b, 1] + R[a, 2] * Q[b, 2]
        if with_jacobian:
            for p in range(6):
                for i in range(3):
                    dFc[i] = 0.0
                if p < 3:
                    dFc[p] = 1.0
                cross3(w[p], t, dt)
                ddz = g_d * cd * (dt[0] * F[0] + dt[1] * F[1] + dt[2] * F[2]
                                  + t[0] * dFc[0] + t[1] * dFc[1] + t[2] * dFc[2])
                # d Mp = dM + ddz t x F + L (dt x F + t x dF)
                cross3(dt, F, tmp)
                cross3(t, dFc, tmp2)
                for i in range(3):
                    dMp[i] = dMc[p, i] + ddz * tF[i] + arm_length * (tmp[i] + tmp2[i])
                dph = g_f * cz * (dt[0] * Mp[0] + dt[1] * Mp[1] + dt[2] * Mp[2]
                                  + t[0] * dMp[0] + t[1] * dMp[1] + t[2] * dMp[2])
                # d a = w x a + R d(local axis)
                cross3(w[p], a_psi, tmp)
                for i in range(3):
                    da_psi[i] = tmp[i] + (-R[i, 0] * sf - R[i, 1] * cf) * dph
                dps = g_p * cx * (da_psi[0] * Mp[0] + da_psi[1] * Mp[1] + da_psi[2] * Mp[2]
                                  + a_psi[0] * dMp[0] + a_psi[1] * dMp[1]
                                  + a_psi[2] * dMp[2])
                dv[0] = -sp * sf * dps + cp * cf * dph
                dv[1] = -sp * cf * dps - cp * sf * dph
                dv[2] = -cp * dps
                cross3(w[p], a_th, tmp)
                for i in range(3):
                    da_th[i] = tmp[i] + R[i, 0] * dv[0] + R[i, 1] * dv[1] + R[i, 2] * dv[2]
                dth = g_t * cy * (da_th[0] * Mp[0] + da_th[1] * Mp[1] + da_th[2] * Mp[2]
                                  + a_th[0] * dMp[0] + a_th[1] * dMp[1] + a_th[2] * dMp[2])
                # the joint's angular velocity in the parent frame R_{j-1}, as outwards
                omega[0] = c * dps + s * cp * dph
                omega[1] = dth - sp * dph
                omega[2] = -s * dps + c * cp * dph
                for i in range(3):
                    turn[i] = (R_prev[i, 0] * omega[0] + R_prev[i, 1] * omega[1]
                               + R_prev[i, 2] * omega[2])
                for i in range(3):
                    w[p, i] -= turn[i]
                    dr[p, i] -= ddz * t[i] + arm_length * dt[i]
                    dMc[p, i] = dMp[i]
        R[:, :] = R_prev
        for i in range(3):
            r[i] -= arm_length * t[i]
            M[i] = Mp[i]
            F[i] += weights[j, i]  # B_{j-1}'s weight joins the loads beyond joint j-1
        q[j, 0] = theta
        q[j, 1] = psi
        q[j, 2] = phi
        q[j, 3] = dz
    # R_0 R_start^T, world frame
    _pose_error(R, r, guide.start_R, guide.start_r, w, dr, residual, jacobian, with_jacobian,
                T1)


@njit(cache=True, nogil=True)
def potential_energy(weights, centres):
    """Gravity's potential -sum_i W_i . (p_i - p_0) [J] of piece weights ``weights`` (n, 3)
    [N] at piece centres ``centres`` (n, 3) [m] (measured from B_0's centre, so that it
    does not depend on where the ship's origin is)."""
    total = 0.0
    for i in range(1, centres.shape[0] - 1):
        for k in range(3):
            total -= weights[i, k] * (centres[i, k] - centres[0, k])
    return total


@njit(cache=True, nogil=True)
def guide_energy(guide, q):
    """Energy [J] of the joint coordinates ``q`` (n-1, 4): :func:`elastic_energy`, plus
    :func:`potential_energy` for a heavy guide (docs/model.md section 4)."""
    springs = elastic_energy(guide.stiffness, q)
    if not guide.heavy:
        return springs
    n = q.shape[0] + 1
    frames = np.empty((n, 3, 3))
    centres = np.empty((n, 3))
    forward_kinematics(q, guide.start_R, guide.start_r, guide.piece_length, frames, centres)
    return springs + potential_energy(guide.weights, centres)


@njit(cache=True, nogil=True)
def elastic_energy(stiffness, q):
    """Elastic energy E = 1/2 sum_j (k_y theta_j^2 + k_x psi_j^2 + k_z phi_j^2 + k_d dz_j^2)
    [J] of the joint coordinates ``q`` (n-1, 4), ``stiffness`` (4,) in coordinate order
    (docs/model.md section 4)."""
    total = 0.0
    for j in range(q.shape[0]):
        for c in range(4):
            total += stiffness[c] * q[j, c] ** 2
    return 0.5 * total


@njit(cache=True, nogil=True)
def forward_kinematics(q, start_R, start_r, piece_length, frames, centres):
    """Frames (n, 3, 3) and centres (n, 3) [m] of all pieces (docs/model.md section 3)."""
    Q = np.empty((3, 3))
    frames[0] = start_R
    centres[0] = start_r
    for j in range(q.shape[0]):
        joint_rotation(q[j, 0], q[j, 1], q[j, 2], Q)
        matmul3(frames[j], Q, frames[j + 1])
        for i in range(3):
            centres[j + 1, i] = centres[j, i] + frames[j + 1, i, 2] * (piece_length + q[j, 3])


@njit(cache=True, nogil=True)
def forward_kinematics_batch(q, start_R, start_r, piece_length, frames, centres):
    """:func:`forward_kinematics` of every shape of ``q`` (B, n-1, 4) into ``frames``
    (B, n, 3, 3) and ``centres`` (B, n, 3)."""
    for b in range(q.shape[0]):
        forward_kinematics(q[b], start_R, start_r, piece_length, frames[b], centres[b])


@njit(cache=True, nogil=True)
def target_pose(guide, angle, target):
    """The guide's end pose turned by ``angle`` [rad] about its axis (right-hand rule,
    Rodrigues)."""
    a = guide.axis_direction
    c, s = np.cos(angle), np.sin(angle)
    K = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    Rot = np.eye(3) + s * K + (1.0 - c) * (K @ K)
    target.R[:, :] = Rot @ guide.end_R
    target.r[:] = guide.axis_point + Rot @ (guide.end_r - guide.axis_point)


@njit(cache=True, nogil=True)
def targets_batch(guide, angles, targets):
    """:func:`target_pose` at every angle of ``angles`` [rad]."""
    for i in range(angles.shape[0]):
        target_pose(guide, angles[i], Target(targets.R[i], targets.r[i]))
