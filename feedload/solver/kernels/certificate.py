"""The certificate of an equilibrium, recomputed from its joint coordinates (docs/solver.md,
"The certificate"): every coordinate's screw (world axis and pivot), the end-pose
Jacobian, the Lagrangian Hessian and the dense stability oracle, and the certificate row.
"""

import numpy as np
from numba import njit

from feedload.solver import stability
from feedload.solver.kernels._linalg import cholesky_is_pd, null_space_basis
from feedload.solver.kernels._rotations import cross3, rotation_vector_to
from feedload.solver.kernels.records import (
    CERT_ACTIVE_LIMITS,
    CERT_DUAL_FEASIBLE,
    CERT_ENERGY,
    CERT_LARGEST_REACTION,
    CERT_POSITION_ERROR,
    CERT_ROTATION_ERROR,
    CERT_STABLE,
    CERT_STATIONARITY,
    Screws,
    Target,
)
from feedload.solver.kernels.shooting import forward_kinematics, potential_energy


@njit(cache=True, nogil=True)
def joint_screws(q, frames, centres, axes, pivots, is_rotation):
    """Axis (world) and pivot of every coordinate, in guide order.

    Rotation coordinates turn everything after them about ``axes`` through ``pivots``;
    an axial slide translates everything after it along ``axes``.
    """
    for j in range(q.shape[0]):
        Rprev = frames[j]
        c, s = np.cos(q[j, 0]), np.sin(q[j, 0])
        for i in range(3):
            axes[4 * j, i] = Rprev[i, 1]                            # theta: R_{j-1} e_y
            axes[4 * j + 1, i] = Rprev[i, 0] * c - Rprev[i, 2] * s  # psi: R_{j-1} Ry e_x
            axes[4 * j + 2, i] = frames[j + 1, i, 2]                # phi: R_j e_z
            axes[4 * j + 3, i] = frames[j + 1, i, 2]                # dz: along R_j e_z
            for k in range(4):
                pivots[4 * j + k, i] = centres[j, i]
        is_rotation[4 * j] = True
        is_rotation[4 * j + 1] = True
        is_rotation[4 * j + 2] = True
        is_rotation[4 * j + 3] = False


@njit(cache=True, nogil=True)
def pose_jacobian(axes, pivots, is_rotation, end_r, jac):
    """Analytic Jacobian (6, N) of the end pose: rows position [m], world rotation [rad]."""
    tmp = np.empty(3)
    arm = np.empty(3)
    for c in range(axes.shape[0]):
        if is_rotation[c]:
            for i in range(3):
                arm[i] = end_r[i] - pivots[c, i]
            cross3(axes[c], arm, tmp)
            for i in range(3):
                jac[i, c] = tmp[i]
                jac[3 + i, c] = axes[c, i]
        else:
            for i in range(3):
                jac[i, c] = axes[c, i]
                jac[3 + i, c] = 0.0


@njit(cache=True, nogil=True)
def lagrangian_hessian(axes, pivots, is_rotation, end_r, lam, stiffness_diag, hess):
    """Hessian (N, N) of E - lambda . g with lambda held fixed (analytic).

    Coordinate k before coordinate j moves j's axis and pivot rigidly; any coordinate
    moves the end point. The result equals the true Lagrangian Hessian on the tangent
    space of the constraints, which is all that the stability test uses.
    """
    n = axes.shape[0]
    F = lam[0:3]
    M = lam[3:6]
    arm = np.empty(3)
    wrench_moment = np.empty(3)
    tmp = np.empty(3)
    tmp2 = np.empty(3)
    da = np.empty(3)
    d_end = np.empty(3)
    for j in range(n):
        if is_rotation[j]:
            for i in range(3):
                arm[i] = end_r[i] - pivots[j, i]
            cross3(arm, F, tmp)
            for i in range(3):
                wrench_moment[i] = tmp[i] + M[i]
        for k in range(n):
            value = 0.0
            # how coordinate k moves the end point
            if is_rotation[k]:
                for i in range(3):
                    tmp[i] = end_r[i] - pivots[k, i]
                cross3(axes[k], tmp, d_end)
            else:
                for i in range(3):
                    d_end[i] = axes[k, i]
            if k < j:
                if is_rotation[k]:
                    cross3(axes[k], axes[j], da)
                    if is_rotation[j]:
                        # d(a_j . ((r_end - p_j) x F + M)), with r_end - p_j turning too
                        cross3(axes[k], arm, tmp)
                        cross3(tmp, F, tmp2)
                        value = (da[0] * wrench_moment[0] + da[1] * wrench_moment[1]
                                 + da[2] * wrench_moment[2]
                                 + axes[j, 0] * tmp2[0] + axes[j, 1] * tmp2[1]
                                 + axes[j, 2] * tmp2[2])
                    else:
                        value = da[0] * F[0] + da[1] * F[1] + da[2] * F[2]
            else:
                if is_rotation[j]:
                    cross3(d_end, F, tmp)
                    value = axes[j, 0] * tmp[0] + axes[j, 1] * tmp[1] + axes[j, 2] * tmp[2]
            hess[j, k] = -value
        hess[j, j] += stiffness_diag[j]


@njit(cache=True, nogil=True)
def weight_hessian(axes, pivots, is_rotation, centres, weights, hess):
    """Add gravity's Hessian -sum_i W_i . d^2 p_i / dq_j dq_k to ``hess`` (N, N), exact.

    A rotation k before a rotation j turns j's axis a_j and the arm p_i - p_j of every piece
    beyond: d^2 p_i = a_k x (a_j x (p_i - p_j)) = a_j (a_k . x_i) - x_i (a_k . a_j). Summed
    over the pieces beyond joint j with the suffix sums S = sum W_i and A = sum W_i p_i^T
    that is a_j^T (A - S p_j^T) a_k - tr(A - S p_j^T) a_k . a_j, O(1) a pair. A rotation k
    before a slide j gives S . (a_k x t_j); a slide moves nothing's axis: 0.
    """
    N = axes.shape[0]
    n_joints = N // 4
    suffix_S = np.zeros((n_joints, 3))
    suffix_A = np.zeros((n_joints, 3, 3))
    S = np.zeros(3)
    A = np.zeros((3, 3))
    for j in range(n_joints - 1, -1, -1):
        suffix_S[j] = S
        suffix_A[j] = A
        for a in range(3):  # piece B_j is beyond every joint before it
            S[a] += weights[j, a]
            for b in range(3):
                A[a, b] += weights[j, a] * centres[j, b]
    B = np.empty((3, 3))
    tmp = np.empty(3)
    for j in range(N):
        joint = j // 4
        Sj = suffix_S[joint]
        for a in range(3):
            for b in range(3):
                B[a, b] = suffix_A[joint, a, b] - Sj[a] * pivots[j, b]
        trace = B[0, 0] + B[1, 1] + B[2, 2]
        for k in range(j + 1):
            if not is_rotation[k]:
                continue
            if is_rotation[j]:
                value = -trace * (axes[k, 0] * axes[j, 0] + axes[k, 1] * axes[j, 1]
                                  + axes[k, 2] * axes[j, 2])
                for a in range(3):
                    for b in range(3):
                        value += axes[j, a] * B[a, b] * axes[k, b]
            else:
                cross3(axes[k], axes[j], tmp)
                value = Sj[0] * tmp[0] + Sj[1] * tmp[1] + Sj[2] * tmp[2]
            hess[j, k] -= value
            if k != j:
                hess[k, j] -= value


@njit(cache=True, nogil=True)
def dense_reduced_hessian(axes, pivots, is_rotation, end_r, lam, k_diag, jac, held):
    """Reduced Hessian on the null space of the free (not ``held``) columns of J, O(n^3)."""
    return dense_reduced_hessian_heavy(axes, pivots, is_rotation, end_r, lam, k_diag, jac,
                                       held, np.empty((0, 3)), np.empty((0, 3)))


@njit(cache=True, nogil=True)
def dense_reduced_hessian_heavy(axes, pivots, is_rotation, end_r, lam, k_diag, jac, held,
                                centres, weights):
    """:func:`dense_reduced_hessian` with gravity's Hessian of the piece ``weights`` (n, 3)
    [N] at ``centres`` (n, 3) [m] (:func:`weight_hessian`; empty arrays: massless)."""
    N = axes.shape[0]
    n_free = 0
    for c in range(N):
        if not held[c]:
            n_free += 1
    free = np.empty(n_free, dtype=np.int64)
    idx = 0
    for c in range(N):
        if not held[c]:
            free[idx] = c
            idx += 1
    hess = np.empty((N, N))
    lagrangian_hessian(axes, pivots, is_rotation, end_r, lam, k_diag, hess)
    if weights.shape[0] > 0:
        weight_hessian(axes, pivots, is_rotation, centres, weights, hess)
    Jf = np.empty((6, n_free))
    Hf = np.empty((n_free, n_free))
    for a in range(n_free):
        for i in range(6):
            Jf[i, a] = jac[i, free[a]]
        for b in range(n_free):
            Hf[a, b] = hess[free[a], free[b]]
    Z = null_space_basis(Jf)
    reduced = Z.T @ (Hf @ Z)
    return 0.5 * (reduced + reduced.T)


@njit(cache=True, nogil=True)
def dense_stable(axes, pivots, is_rotation, end_r, lam, k_diag, jac, held):
    """The dense stability test: Cholesky of :func:`dense_reduced_hessian`."""
    return cholesky_is_pd(dense_reduced_hessian(axes, pivots, is_rotation, end_r, lam,
                                                 k_diag, jac, held))


@njit(cache=True, nogil=True)
def joint_wrenches(lam, weights, centres, out):
    """The loads beyond each joint as one wrench about the end centre, ``out`` (n-1, 6): the
    end wrench ``lam`` plus the weights (n, 3) [N] of the pieces beyond the joint, at their
    ``centres`` (n, 3) [m] (joint j, row j - 1, carries B_j ... B_{n-2}). A joint
    coordinate's generalised force is its twist (a column of the pose Jacobian) against its
    joint's row."""
    n_joints = out.shape[0]
    end = centres[n_joints]
    tmp = np.empty(3)
    arm = np.empty(3)
    for i in range(6):
        out[n_joints - 1, i] = lam[i]
    for j in range(n_joints - 2, -1, -1):
        piece = j + 1
        for i in range(3):
            arm[i] = centres[piece, i] - end[i]
        cross3(arm, weights[piece], tmp)
        for i in range(3):
            out[j, i] = out[j + 1, i] + weights[piece, i]
            out[j, 3 + i] = out[j + 1, 3 + i] + tmp[i]


@njit(cache=True, nogil=True)
def empty_screws(n_joints):
    """A :class:`Screws` of a guide of ``n_joints`` joints, to be filled (:func:`shape_screws`)."""
    N = 4 * n_joints
    return Screws(np.empty((n_joints + 1, 3, 3)), np.empty((n_joints + 1, 3)), np.empty((N, 3)),
                  np.empty((N, 3)), np.empty(N, dtype=np.bool_), np.empty((6, N)), np.empty(6))


@njit(cache=True, nogil=True)
def shape_screws(guide, q, target, screws):
    """Everything the certificate and the descent differentiate at the shape ``q``
    (n-1, 4), into ``screws`` (:class:`Screws`), the residual against the target pose
    ``target.R``, ``target.r``."""
    frames, centres, axes, pivots, is_rotation, jac, residual = screws
    n = q.shape[0] + 1
    forward_kinematics(q, guide.start_R, guide.start_r, guide.piece_length, frames, centres)
    joint_screws(q, frames, centres, axes, pivots, is_rotation)
    pose_jacobian(axes, pivots, is_rotation, centres[n - 1], jac)
    for i in range(3):
        residual[i] = centres[n - 1, i] - target.r[i]
    turn = np.empty((3, 3))
    for a in range(3):
        for b in range(3):
            turn[a, b] = (frames[n - 1, a, 0] * target.R[b, 0]
                          + frames[n - 1, a, 1] * target.R[b, 1]
                          + frames[n - 1, a, 2] * target.R[b, 2])
    rotation_vector_to(turn, residual[3:6])


@njit(cache=True, nogil=True)
def certify_one(guide, q, lam, target, out):
    """Certificate of one solution, recomputed from its joint coordinates.

    ``out`` (CERT_SIZE,): the slots CERT_ENERGY ... CERT_LARGEST_REACTION (read them with
    :class:`Certificate`).
    """
    n = q.shape[0] + 1
    certify_shape(guide, q, lam, target, out, np.empty((n, 3, 3)),
                  np.empty((n, 3)))


@njit(cache=True, nogil=True)
def certify_shape(guide, q, lam, target, out, frames, centres):
    """:func:`certify_one`, also keeping the piece frames (n, 3, 3) and centres (n, 3) [m]
    it computes (:func:`forward_kinematics`) in ``frames`` and ``centres``."""
    n_joints = q.shape[0]
    n = n_joints + 1
    N = 4 * n_joints
    screws = Screws(frames, centres, np.empty((N, 3)), np.empty((N, 3)),
                    np.empty(N, dtype=np.bool_), np.empty((6, N)), np.empty(6))
    shape_screws(guide, q, target, screws)
    _, _, axes, pivots, is_rotation, jac, residual = screws
    end_r = centres[n - 1]
    pos = residual[0] ** 2 + residual[1] ** 2 + residual[2] ** 2
    rv = residual[3:6]
    k_diag = np.empty(N)
    energy = 0.0
    heavy = guide.heavy
    wrenches = np.empty((n_joints, 6))
    if heavy:
        joint_wrenches(lam, guide.weights, centres, wrenches)
    active = np.zeros(N, dtype=np.bool_)
    n_active = 0
    dual_ok = True
    worst_mu = 0.0
    gen_force_scale = 0.0
    stationarity = 0.0
    for c in range(N):
        kk = guide.stiffness[c % 4]
        k_diag[c] = kk
        qc = q[c // 4, c % 4]
        # E term by term as (k q) q: the reported energy; elastic_energy's k (q q) can
        # round differently in the last bit
        energy += 0.5 * kk * qc * qc
        gen_force = 0.0
        if heavy:
            for i in range(6):
                gen_force += jac[i, c] * wrenches[c // 4, i]
        else:
            for i in range(6):
                gen_force += jac[i, c] * lam[i]
        gen_force_scale = max(gen_force_scale, abs(gen_force), abs(kk * qc))
        lo = guide.lower[c % 4]
        hi = guide.upper[c % 4]
        at_hi = np.isfinite(hi) and qc >= hi - 1e-12 * max(1.0, abs(hi))
        at_lo = np.isfinite(lo) and qc <= lo + 1e-12 * max(1.0, abs(lo))
        if at_hi or at_lo:
            mu = gen_force - kk * qc  # the stop's reaction, N m or N
            active[c] = True
            n_active += 1
            worst_mu = max(worst_mu, abs(mu))
            if (at_hi and mu < -1e-9 * max(1.0, abs(gen_force))) or (
                    at_lo and mu > 1e-9 * max(1.0, abs(gen_force))):
                dual_ok = False
        else:
            stationarity = max(stationarity, abs(kk * qc - gen_force))
    if gen_force_scale > 0.0:
        stationarity /= gen_force_scale
    if heavy:
        energy += potential_energy(guide.weights, centres)
    # stability: O(n) inertia of the KKT matrix; the dense test only where that is unsure
    stable = True
    if N - n_active > 6:
        if heavy:
            negative, zero, unsure = stability.reduced_inertia_heavy(
                jac, wrenches, guide.weights, centres, k_diag, active)
        else:
            negative, zero, unsure = stability.reduced_inertia(jac, lam, k_diag, active)
        if unsure:
            if heavy:
                stable = cholesky_is_pd(dense_reduced_hessian_heavy(
                    axes, pivots, is_rotation, end_r, lam, k_diag, jac, active, centres,
                    guide.weights))
            else:
                stable = dense_stable(axes, pivots, is_rotation, end_r, lam, k_diag, jac,
                                      active)
        else:
            stable = negative == 0 and zero == 0
    out[CERT_ENERGY] = energy
    out[CERT_POSITION_ERROR] = np.sqrt(pos)
    out[CERT_ROTATION_ERROR] = np.sqrt(rv[0] ** 2 + rv[1] ** 2 + rv[2] ** 2)
    out[CERT_STATIONARITY] = stationarity
    out[CERT_STABLE] = 1.0 if stable else 0.0
    out[CERT_ACTIVE_LIMITS] = n_active
    out[CERT_DUAL_FEASIBLE] = 1.0 if dual_ok else 0.0
    out[CERT_LARGEST_REACTION] = worst_mu


@njit(cache=True, nogil=True)
def certify_batch(guide, q, lam, target_index, targets, out, frames, centres):
    """:func:`certify_shape` for every row of ``q`` (B, n-1, 4), into ``out``
    (B, CERT_SIZE), ``frames`` (B, n, 3, 3) and ``centres`` (B, n, 3); row i's target is
    ``target_index[i]``."""
    for b in range(q.shape[0]):
        k = target_index[b]
        certify_shape(guide, q[b], lam[b], Target(targets.R[k], targets.r[k]), out[b], frames[b],
                      centres[b])
