"""Compiled kernels: the equilibrium of one guide as a 6-unknown shooting problem.

docs/model.md section 4 asks for the minimum of

    E = 1/2 sum_j (k_x psi_j^2 + k_y theta_j^2 + k_z phi_j^2 + k_d dz_j^2)

subject to the 6 end-pose equations. Its KKT conditions say that every joint
coordinate balances the end wrench lambda = (F, M) (the force and moment that the end
fitting applies to the guide, moment about the end piece's centre):

    k q = J(q)^T lambda - mu             (mu: multipliers of active joint limits)

For a rotation coordinate with world axis a and pivot p, (J^T lambda) = a . M_p with
M_p = M + (r_end - p) x F, the wrench's moment about the pivot; for the axial slide
(J^T lambda) = F . t (t: the piece's axis). Because the axis of each rotation depends
only on the coordinates before it (R_j = R_{j-1} Ry(theta) Rx(psi) Rz(phi), docs/model.md
section 3), a given wrench fixes theta_j, then psi_j, then phi_j, then dz_j, joint by
joint from B_0 outwards (the "march"). With a box domain D the separable energy makes
each coordinate the clipped spring law. The end pose of the marched chain minus the
target is a function of 6 unknowns, solved here by damped Newton with the exact
(forward-mode) Jacobian: O(n) per iteration.

The certificate (:func:`certify_one`) is computed afresh from the joint coordinates by
forward kinematics and the analytic pose Jacobian, not from the march's internals.

Everything here is numba-compiled, ``nogil`` so that joblib's threads run in parallel.
Coordinate order inside a joint row: (theta, psi, phi, dz).
"""

from typing import NamedTuple

import numpy as np
from numba import njit

from feedload.solver import stability

# status codes of newton_one
CONVERGED = 0
MAX_ITERATIONS = 1
SINGULAR = 2
STALLED = 3

# end pose tolerance targeted by Newton [m] and [rad]; docs/model.md section 4 asks for 1e-9
POSE_TOL = 1e-12
# how a continuation walk ended
WALK_DONE = 0
WALK_FOLD = 1
WALK_UNSTABLE = 2

# step halvings in one Newton line search before the start is given up as stalled
MAX_BACKTRACKS = 10
#: angles closer than this [rad] are one angle to the walk (a sum of halved steps)
ANGLE_ROUND_OFF = 1e-12

# slots of the certificate row that certify_one writes (CERT_SIZE floats); the kernels
# write them by these names and Python code reads them through Certificate
CERT_ENERGY = 0           # elastic energy E [J]
CERT_POSITION_ERROR = 1   # end position error [m]
CERT_ROTATION_ERROR = 2   # end rotation error [rad]
CERT_STATIONARITY = 3     # max |k q - J^T lambda| over free coordinates, relative [-]
CERT_STABLE = 4           # reduced Hessian positive definite (1/0)
CERT_ACTIVE_LIMITS = 5    # number of coordinates on a joint stop [-]
CERT_DUAL_FEASIBLE = 6    # every stop pushes the right way (1/0)
CERT_LARGEST_REACTION = 7  # largest |stop reaction| [N m] or [N]
CERT_SIZE = 8


class Certificate(NamedTuple):
    """A certificate row (:func:`certify_one`) read by name.

    A continuation point's row (:func:`walk`) fills only the energy, the pose errors and
    ``stable``; the rest stay 0.
    """

    energy_J: float               #: elastic energy E [J]
    position_error_m: float       #: end position error [m]
    rotation_error_rad: float     #: end rotation error [rad]
    stationarity: float           #: max |k q - J^T lambda| on free coordinates, relative [-]
    stable: bool                  #: reduced Hessian positive definite on the tangent space
    n_active_limits: int          #: coordinates on a joint stop [-]
    dual_feasible: bool           #: every stop's reaction pushes the right way
    largest_reaction: float       #: largest |stop reaction| [N m] or [N]

    @classmethod
    def from_row(cls, row) -> "Certificate":
        """The record of one certificate row (CERT_SIZE floats)."""
        return cls(float(row[CERT_ENERGY]), float(row[CERT_POSITION_ERROR]),
                   float(row[CERT_ROTATION_ERROR]), float(row[CERT_STATIONARITY]),
                   bool(row[CERT_STABLE] > 0.5), int(row[CERT_ACTIVE_LIMITS]),
                   bool(row[CERT_DUAL_FEASIBLE] > 0.5), float(row[CERT_LARGEST_REACTION]))

    @classmethod
    def from_rows(cls, rows) -> list:
        """:meth:`from_row` of every row of ``rows`` (B, CERT_SIZE)."""
        return [cls(row[CERT_ENERGY], row[CERT_POSITION_ERROR], row[CERT_ROTATION_ERROR],
                    row[CERT_STATIONARITY], row[CERT_STABLE] > 0.5, int(row[CERT_ACTIVE_LIMITS]),
                    row[CERT_DUAL_FEASIBLE] > 0.5, row[CERT_LARGEST_REACTION])
                for row in np.asarray(rows, dtype=float).tolist()]

    @property
    def is_minimum(self) -> bool:
        """Stable with dual-feasible stops: a local minimum inside the limits."""
        return self.stable and self.dual_feasible

    def holds_pose(self, tolerance) -> bool:
        """Both end-pose errors within ``tolerance`` [m] and [rad]."""
        return self.position_error_m <= tolerance and self.rotation_error_rad <= tolerance


class Chain(NamedTuple):
    """A guide's fixed description, as the kernels take it (built once per guide by
    :attr:`feedload.solver.equilibrium.GuideProblem.chain`).

    Arrays of four are in coordinate order (theta, psi, phi, dz). numba compiles a kernel
    for this record's field types, so every field has the dtype and shape given here
    (C-contiguous float64 arrays, floats).
    """

    start_R: np.ndarray       #: (3, 3) frame of B_0 [-]
    start_r: np.ndarray       #: (3,) centre of B_0 [m]
    end_R: np.ndarray         #: (3, 3) frame of B_{n-1} at guide angle 0 [-]
    end_r: np.ndarray         #: (3,) centre of B_{n-1} at guide angle 0 [m]
    axis_point: np.ndarray    #: (3,) a point of the axis the end turns about [m]
    axis_direction: np.ndarray  #: (3,) unit direction of that axis [-]
    stiffness: np.ndarray     #: (4,) k_y, k_x, k_z [N m/rad], k_d [N/m]
    lower: np.ndarray         #: (4,) lower joint limits [rad], [m] (-inf when free)
    upper: np.ndarray         #: (4,) upper joint limits [rad], [m] (+inf when free)
    piece_length: float       #: l, centre-to-centre length of a piece [m]
    length_scale: float       #: Newton's merit divides position errors by it, (n-1) l [m]


class WalkSettings(NamedTuple):
    """How a continuation walk (:func:`walk`) steps."""

    max_joint_step: float  #: largest change of any joint coordinate in one step [rad] or [m]
    max_halvings: int      #: step halvings before the walk ends as a fold [-]
    max_iterations: int    #: Newton iterations per try [-]


class WalkOutput(NamedTuple):
    """Where :func:`walk` writes (W: grid points, n-1: joints); the caller allocates it."""

    lam: np.ndarray         #: (W, 6) wrench at each grid point reached, [N] then [N m]
    q: np.ndarray           #: (W, n-1, 4) joint coordinates there [rad] and [m]
    cert: np.ndarray        #: (W, CERT_SIZE) certificate rows: energy, pose errors, stable
    iterations: np.ndarray  #: (W,) int64 Newton iterations spent reaching each point [-]
    valid: np.ndarray       #: (W,) bool, True where the walk recorded a solution
    end: np.ndarray         #: (2,) angle where the walk ended [rad], how (WALK_*)
    end_lam: np.ndarray     #: (6,) wrench where it ended
    end_q: np.ndarray       #: (n-1, 4) joint coordinates where it ended


@njit(cache=True, nogil=True)
def _matmul(A, B, out):
    for i in range(3):
        for j in range(3):
            out[i, j] = A[i, 0] * B[0, j] + A[i, 1] * B[1, j] + A[i, 2] * B[2, j]


@njit(cache=True, nogil=True)
def _joint_rotation(theta, psi, phi, Q):
    """Q = Ry(theta) Rx(psi) Rz(phi) (docs/model.md section 3), written to ``Q`` (3, 3)."""
    _joint_rotation_cs(np.cos(theta), np.sin(theta), np.cos(psi), np.sin(psi), np.cos(phi),
                       np.sin(phi), Q)


@njit(cache=True, nogil=True)
def _joint_rotation_cs(c, s, cp, sp, cf, sf, Q):
    """:func:`_joint_rotation` from the cosines and sines of theta, psi and phi."""
    Q[0, 0] = c * cf + s * sp * sf
    Q[0, 1] = -c * sf + s * sp * cf
    Q[0, 2] = s * cp
    Q[1, 0] = cp * sf
    Q[1, 1] = cp * cf
    Q[1, 2] = -sp
    Q[2, 0] = -s * cf + c * sp * sf
    Q[2, 1] = s * sf + c * sp * cf
    Q[2, 2] = c * cp


@njit(cache=True, nogil=True)
def rotation_vector(R):
    """Rotation vector (axis * angle) [rad] of a rotation matrix, robust near 0 and pi."""
    out = np.empty(3)
    _rotation_vector_to(R, out)
    return out


@njit(cache=True, nogil=True)
def _rotation_vector_to(R, out):
    """:func:`rotation_vector` of ``R``, written to ``out`` (3,)."""
    v0 = 0.5 * (R[2, 1] - R[1, 2])
    v1 = 0.5 * (R[0, 2] - R[2, 0])
    v2 = 0.5 * (R[1, 0] - R[0, 1])
    cos_angle = 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)
    sin_angle = np.sqrt(v0 ** 2 + v1 ** 2 + v2 ** 2)
    angle = np.arctan2(sin_angle, cos_angle)
    if cos_angle > 0.0 or sin_angle > 1e-4:
        scale = 1.0 if sin_angle < 1e-300 else angle / sin_angle
        out[0] = v0 * scale
        out[1] = v1 * scale
        out[2] = v2 * scale
        return
    # near pi the skew part vanishes: take the axis from the symmetric part
    axis = out
    for i in range(3):
        axis[i] = np.sqrt(max(0.5 * (R[i, i] + 1.0) / max(1.0 - cos_angle, 1e-300), 0.0))
    k = np.argmax(axis)
    for i in range(3):
        if i != k:
            axis[i] = np.copysign(axis[i], R[i, k] + R[k, i])
    if v0 * axis[0] + v1 * axis[1] + v2 * axis[2] < 0.0:
        for i in range(3):
            axis[i] = -axis[i]
    norm = np.sqrt(axis[0] ** 2 + axis[1] ** 2 + axis[2] ** 2)
    if not norm > 0.0:  # not a rotation (non-finite input): let the caller see NaN
        axis[:] = np.nan
        return
    scale = angle / norm
    for i in range(3):
        axis[i] = axis[i] * scale


@njit(cache=True, nogil=True)
def _cross(a, b, out):
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]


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
    free) with a softplus: the law of a smooth, convex stop energy whose coordinate stays
    strictly inside [lo, hi] and tends to the hard law as ``softness`` goes to 0.
    """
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
#: 3-vectors
MARCH_SCRATCH_SIZE = 2 * 18 + 4 * 9 + 14 * 3


@njit(cache=True, nogil=True)
def march(chain, lam, target_R, target_r, q, residual, jacobian, with_jacobian):
    """:func:`march_soft` with hard stops."""
    march_soft(chain, lam, target_R, target_r, q, residual, jacobian, with_jacobian, 0.0,
               np.empty(MARCH_SCRATCH_SIZE))


@njit(cache=True, nogil=True)
def march_soft(chain, lam, target_R, target_r, q, residual, jacobian, with_jacobian,
               softness, scratch):
    """Joint coordinates that balance the end wrench ``lam``; end-pose residual.

    Parameters
    ----------
    chain : Chain  the guide (start pose, stiffness, limits, piece length)
    lam : (6,) end wrench on the guide, force [N] then moment about r_target [N m]
    target_R, target_r : target pose of B_{n-1}, (3, 3) and (3,) [m]
    q : (n-1, 4) output joint coordinates
    residual : (6,) output: end position error [m], end rotation vector error [rad]
    jacobian : (6, 6) output d residual / d lam (when ``with_jacobian``)
    softness : 0 for hard joint stops, > 0 for rounded ones (see :func:`_clip`)
    scratch : (MARCH_SCRATCH_SIZE,) work space, overwritten (a caller that marches many
        times allocates it once: the march itself is a few microseconds)

    The Jacobian is marched in forward mode, one column per wrench component: the
    derivative of each frame as its world angular velocity w (dR = [w]x R) and of each
    centre as a vector. A joint Q = Ry(theta) Rx(psi) Rz(phi) turns about e_y, Ry e_x
    and the twist axis u = Ry Rx e_z of its parent frame, so w gains R (e_y dtheta +
    Ry e_x dpsi + u dphi) across it: three vectors a column instead of two 3 x 3 products.
    """
    n_joints = q.shape[0]
    lower = chain.lower
    upper = chain.upper
    piece_length = chain.piece_length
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
    R[:, :] = chain.start_R
    r[:] = chain.start_r
    w[:, :] = 0.0
    dr[:, :] = 0.0
    stiffness = chain.stiffness
    # compliances: a multiply is cheaper than a divide in the loop below
    cy, cx, cz, cd = (1.0 / stiffness[0], 1.0 / stiffness[1], 1.0 / stiffness[2],
                      1.0 / stiffness[3])
    for j in range(n_joints):
        # moment of the end wrench about this joint's pivot r_{j-1}
        for i in range(3):
            arm[i] = target_r[i] - r[i]
        _cross(arm, F, tmp)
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
                _cross(dr[p], F, tmp)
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
                _cross(w[p], Mj, tmp)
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
                _cross(w[p], t, tmp)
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
        _joint_rotation_cs(c, s, cp, sp, np.cos(phi), np.sin(phi), Q)
        _matmul(R, Q, R_next)
        R[:, :] = R_next
        for i in range(3):
            r[i] += t[i] * (piece_length + dz)
        q[j, 0] = theta
        q[j, 1] = psi
        q[j, 2] = phi
        q[j, 3] = dz
    for i in range(3):
        residual[i] = r[i] - target_r[i]
    for a in range(3):
        for b in range(3):
            T1[a, b] = R[a, 0] * target_R[b, 0] + R[a, 1] * target_R[b, 1] + R[a, 2] * target_R[b, 2]
    _rotation_vector_to(T1, residual[3:6])  # R_end R_target^T, world frame
    if with_jacobian:
        for p in range(6):
            for i in range(3):
                jacobian[i, p] = dr[p, i]
                jacobian[3 + i, p] = w[p, i]  # vee(dR R^T) = w


#: a pivot must exceed this fraction of the matrix's largest entry (else: singular)
PIVOT_FLOOR = 1e-14


@njit(cache=True, nogil=True)
def _lu_factor(M, perm):
    """LU factorisation with partial pivoting of the square ``M``, in place.

    Afterwards U is on and above the diagonal of ``M``, the multipliers of L below it, and
    ``perm[k]`` is the row swapped with row k at step k. Returns the sign of det(M) (+1 or
    -1), or 0 when ``M`` has a non-finite entry or a pivot not above PIVOT_FLOOR times its
    largest entry (numerically singular; ``M`` is then left part-factored).
    """
    n = M.shape[0]
    scale = 0.0
    for i in range(n):
        for j in range(n):
            if not np.isfinite(M[i, j]):
                return 0
            scale = max(scale, abs(M[i, j]))
    sign = 1
    for k in range(n):
        p = k
        for i in range(k + 1, n):
            if abs(M[i, k]) > abs(M[p, k]):
                p = i
        if not abs(M[p, k]) > max(PIVOT_FLOOR * scale, 1e-250):
            return 0
        perm[k] = p
        if p != k:
            for j in range(n):
                M[k, j], M[p, j] = M[p, j], M[k, j]
            sign = -sign
        if M[k, k] < 0.0:
            sign = -sign
        for i in range(k + 1, n):
            f = M[i, k] / M[k, k]
            M[i, k] = f
            for j in range(k + 1, n):
                M[i, j] -= f * M[k, j]
    return sign


@njit(cache=True, nogil=True)
def _solve(A, b, x):
    """x = A^{-1} b by :func:`_lu_factor`; False if singular or not finite."""
    n = b.shape[0]
    for i in range(n):
        if not np.isfinite(b[i]):
            return False
    M = A.copy()
    perm = np.empty(n, dtype=np.int64)
    if _lu_factor(M, perm) == 0:
        return False
    y = b.copy()
    for k in range(n):
        p = perm[k]
        if p != k:
            y[k], y[p] = y[p], y[k]
    for k in range(n):
        for i in range(k + 1, n):
            y[i] -= M[i, k] * y[k]
    for k in range(n - 1, -1, -1):
        acc = y[k]
        for j in range(k + 1, n):
            acc -= M[k, j] * x[j]
        x[k] = acc / M[k, k]
    return True


@njit(cache=True, nogil=True)
def _det_sign(A):
    """Sign of det(A) by :func:`_lu_factor` (0 when numerically singular)."""
    perm = np.empty(A.shape[0], dtype=np.int64)
    return _lu_factor(A.copy(), perm)


@njit(cache=True, nogil=True)
def same_shape(q_a, q_b, tolerance):
    """Whether two joint arrays (n-1, 4) are one shape: no coordinate differs by more than
    ``tolerance`` [rad] or [m] (NaN differs). The solver's hot loops compare thousands of
    shapes; :func:`feedload.solver.equilibrium.same_shape` is the same test in numpy."""
    for j in range(q_a.shape[0]):
        for k in range(q_a.shape[1]):
            if not abs(q_a[j, k] - q_b[j, k]) <= tolerance:
                return False
    return True


@njit(cache=True, nogil=True)
def _merit(residual, length_scale):
    acc = 0.0
    for i in range(3):
        acc += (residual[i] / length_scale) ** 2 + residual[3 + i] ** 2
    return np.sqrt(acc)


@njit(cache=True, nogil=True)
def _pose_errors(residual):
    pos = np.sqrt(residual[0] ** 2 + residual[1] ** 2 + residual[2] ** 2)
    rot = np.sqrt(residual[3] ** 2 + residual[4] ** 2 + residual[5] ** 2)
    return pos, rot


@njit(cache=True, nogil=True)
def newton_one(chain, lam0, target_R, target_r, max_iterations, lam, q):
    """Damped Newton on the 6 end-wrench unknowns from ``lam0``, hard joint stops.

    Where joint limits are given and the plain Newton fails (it stalls where the clipped
    spring law changes its active set), it is retried by homotopy from soft to hard stops
    (:func:`newton_stops`). Writes the solution wrench to ``lam`` and its joint
    coordinates to ``q``. Returns (status, iterations).
    """
    return newton_one_at(chain, lam0, target_R, target_r, max_iterations, lam, q,
                         np.empty(6), np.empty((6, 6)), False)


@njit(cache=True, nogil=True)
def newton_one_at(chain, lam0, target_R, target_r, max_iterations, lam, q, residual,
                  jacobian, lazy):
    """:func:`newton_one`, also writing the end-pose ``residual`` (6,) and its Jacobian
    (6, 6) d residual / d lam at the returned ``lam`` (hard stops), as :func:`march` gives
    them there; with ``lazy``, the Jacobian of the last iterate but one when the last
    step converged (that step's march then skips it: a continuation step from a good
    predictor converges in one step, and the two Jacobians differ by round-off)."""
    status, iterations = newton_soft_at(chain, lam0, target_R, target_r, max_iterations, lam,
                                        q, 0.0, residual, jacobian, lazy)
    if status == CONVERGED or not _has_limits(chain.lower, chain.upper):
        return status, iterations
    status2, more = newton_stops(chain, lam0, target_R, target_r, max_iterations, lam, q,
                                 residual, jacobian, lazy)
    return status2, iterations + more


@njit(cache=True, nogil=True)
def _has_limits(lower, upper):
    for c in range(4):
        if np.isfinite(lower[c]) or np.isfinite(upper[c]):
            return True
    return False


# soft-to-hard homotopy of the joint stops: each stop is rounded over this fraction of its
# range (see _clip), from wide (a smooth problem Newton solves from afar) to round-off
SOFTNESS_LADDER = (0.3, 0.1, 0.03, 0.01, 3e-3, 1e-3, 3e-4, 1e-4, 3e-5, 1e-5, 1e-6, 1e-7,
                   1e-9, 1e-11)


@njit(cache=True, nogil=True)
def newton_stops(chain, lam0, target_R, target_r, max_iterations, lam, q, residual,
                 jacobian, lazy):
    """Newton across changes of the active set of the joint stops, by homotopy.

    Solves the guide with rounded stops (a smooth problem, every coordinate strictly
    inside its limits) for decreasing roundness, each level started from the previous
    level's wrench, then with the hard stops. A level that fails is skipped (the next,
    harder one starts from the last success). ``residual`` and ``jacobian`` receive those
    of the returned ``lam`` (see :func:`newton_one_at`, also for ``lazy``). Returns
    (status, iterations).
    """
    current = lam0.copy()
    trial = np.empty(6)
    trial_q = np.empty_like(q)
    total = 0
    solved = False
    for softness in SOFTNESS_LADDER:
        status, its = newton_soft(chain, current, target_R, target_r, max_iterations, trial,
                                  trial_q, softness)
        total += its
        if status == CONVERGED:
            current[:] = trial
            solved = True
        elif not solved:
            return status, total  # not even the smooth problem is solved from this start
    status, its = newton_soft_at(chain, current, target_R, target_r, max_iterations, lam, q,
                                 0.0, residual, jacobian, lazy)
    return status, total + its


@njit(cache=True, nogil=True)
def newton_soft(chain, lam0, target_R, target_r, max_iterations, lam, q, softness):
    """Damped Newton on the 6 end-wrench unknowns from ``lam0`` with stops of the given
    ``softness`` (0: hard, see :func:`_clip`).

    Writes the solution wrench to ``lam`` and its joint coordinates to ``q``.
    Returns (status, iterations).
    """
    return newton_soft_at(chain, lam0, target_R, target_r, max_iterations, lam, q, softness,
                          np.empty(6), np.empty((6, 6)), False)


@njit(cache=True, nogil=True)
def newton_soft_at(chain, lam0, target_R, target_r, max_iterations, lam, q, softness,
                   residual, jacobian, lazy):
    """:func:`newton_soft`, also writing the end-pose ``residual`` and its Jacobian at the
    returned ``lam`` (see :func:`newton_one_at`, also for ``lazy``).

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
    march_soft(chain, lam, target_R, target_r, q, residual, jacobian, True, softness, scratch)
    merit = _merit(residual, chain.length_scale)
    # march the full step with the Jacobian only while full steps are being taken: far
    # from a solution most are refused, and a refused trial's Jacobian is thrown away
    speculate = True
    for iteration in range(max_iterations + 1):
        pos, rot = _pose_errors(residual)
        if pos <= POSE_TOL and rot <= POSE_TOL:
            return CONVERGED, iteration
        if iteration == max_iterations or not np.isfinite(merit):
            return MAX_ITERATIONS, iteration
        neg = -residual
        if not _solve(jacobian, neg, step):
            return SINGULAR, iteration
        alpha = 1.0
        accepted = False
        have_jacobian = False
        for backtrack in range(MAX_BACKTRACKS):
            for i in range(6):
                trial[i] = lam[i] + alpha * step[i]
            have_jacobian = backtrack == 0 and speculate and not lazy
            march_soft(chain, trial, target_R, target_r, trial_q, trial_res, trial_jac,
                       have_jacobian, softness, scratch)
            trial_merit = _merit(trial_res, chain.length_scale)
            if trial_merit < (1.0 - 1e-4 * alpha) * merit:
                accepted = True
                trial_pos, trial_rot = _pose_errors(trial_res)
                converged = trial_pos <= POSE_TOL and trial_rot <= POSE_TOL
                if not have_jacobian and not (lazy and converged):
                    march_soft(chain, trial, target_R, target_r, trial_q, trial_res,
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
def newton_batch(chain, lam0, target_index, target_R, target_r, max_iterations, lam_out,
                 q_out, status_out, iterations_out):
    """:func:`newton_one` for every row of ``lam0``; row i aims at target ``target_index[i]``."""
    for b in range(lam0.shape[0]):
        k = target_index[b]
        status, iterations = newton_one(chain, lam0[b], target_R[k], target_r[k],
                                        max_iterations, lam_out[b], q_out[b])
        status_out[b] = status
        iterations_out[b] = iterations


def newton(chain, n_joints, lam0, target_R, target_r, max_iterations):
    """:func:`newton_one` called from Python: (status, iterations, lam (6,), q (n-1, 4)).

    It runs as :func:`newton_batch` of one row, so that a process loads the machine code of
    one Newton kernel rather than two (tens of ms each, on its first call)."""
    lam, q = np.empty((1, 6)), np.empty((1, n_joints, 4))
    status, iterations = np.empty(1, dtype=np.int64), np.empty(1, dtype=np.int64)
    one = np.ascontiguousarray  # C-contiguous float64, the layout the kernel is compiled for
    newton_batch(chain, one(lam0, dtype=float).reshape(1, 6), np.zeros(1, dtype=np.int64),
                 one(target_R, dtype=float).reshape(1, 3, 3),
                 one(target_r, dtype=float).reshape(1, 3), max_iterations, lam, q, status,
                 iterations)
    return int(status[0]), int(iterations[0]), lam[0], q[0]


@njit(cache=True, nogil=True)
def forward_kinematics(q, start_R, start_r, piece_length, frames, centres):
    """Frames (n, 3, 3) and centres (n, 3) [m] of all pieces (docs/model.md section 3)."""
    Q = np.empty((3, 3))
    frames[0] = start_R
    centres[0] = start_r
    for j in range(q.shape[0]):
        _joint_rotation(q[j, 0], q[j, 1], q[j, 2], Q)
        _matmul(frames[j], Q, frames[j + 1])
        for i in range(3):
            centres[j + 1, i] = centres[j, i] + frames[j + 1, i, 2] * (piece_length + q[j, 3])


@njit(cache=True, nogil=True)
def forward_kinematics_batch(q, start_R, start_r, piece_length, frames, centres):
    """:func:`forward_kinematics` of every shape of ``q`` (B, n-1, 4) into ``frames``
    (B, n, 3, 3) and ``centres`` (B, n, 3)."""
    for b in range(q.shape[0]):
        forward_kinematics(q[b], start_R, start_r, piece_length, frames[b], centres[b])


@njit(cache=True, nogil=True)
def joint_screws(q, frames, centres, axes, pivots, is_rotation):
    """Axis (world) and pivot of every coordinate, in chain order.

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
            _cross(axes[c], arm, tmp)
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
            _cross(arm, F, tmp)
            for i in range(3):
                wrench_moment[i] = tmp[i] + M[i]
        for k in range(n):
            value = 0.0
            # how coordinate k moves the end point
            if is_rotation[k]:
                for i in range(3):
                    tmp[i] = end_r[i] - pivots[k, i]
                _cross(axes[k], tmp, d_end)
            else:
                for i in range(3):
                    d_end[i] = axes[k, i]
            if k < j:
                if is_rotation[k]:
                    _cross(axes[k], axes[j], da)
                    if is_rotation[j]:
                        # d(a_j . ((r_end - p_j) x F + M)), with r_end - p_j turning too
                        _cross(axes[k], arm, tmp)
                        _cross(tmp, F, tmp2)
                        value = (da[0] * wrench_moment[0] + da[1] * wrench_moment[1]
                                 + da[2] * wrench_moment[2]
                                 + axes[j, 0] * tmp2[0] + axes[j, 1] * tmp2[1]
                                 + axes[j, 2] * tmp2[2])
                    else:
                        value = da[0] * F[0] + da[1] * F[1] + da[2] * F[2]
            else:
                if is_rotation[j]:
                    _cross(d_end, F, tmp)
                    value = axes[j, 0] * tmp[0] + axes[j, 1] * tmp[1] + axes[j, 2] * tmp[2]
            hess[j, k] = -value
        hess[j, j] += stiffness_diag[j]


@njit(cache=True, nogil=True)
def null_space_basis(A):
    """Orthonormal basis (N, N - 6) of the null space of A (6, N), by Householder QR of A^T."""
    m = A.shape[1]
    k_rows = A.shape[0]
    work = np.ascontiguousarray(A.T).copy()
    vs = np.zeros((k_rows, m))
    for k in range(k_rows):
        norm = 0.0
        for i in range(k, m):
            norm += work[i, k] ** 2
        norm = np.sqrt(norm)
        if norm == 0.0:
            continue
        alpha = -norm if work[k, k] >= 0.0 else norm
        for i in range(k, m):
            vs[k, i] = work[i, k]
        vs[k, k] -= alpha
        vnorm = 0.0
        for i in range(k, m):
            vnorm += vs[k, i] ** 2
        vnorm = np.sqrt(vnorm)
        for i in range(k, m):
            vs[k, i] /= vnorm
        for c in range(k, k_rows):
            dot = 0.0
            for i in range(k, m):
                dot += vs[k, i] * work[i, c]
            for i in range(k, m):
                work[i, c] -= 2.0 * vs[k, i] * dot
    # Z = H_0 ... H_{k-1} [0; I]
    Z = np.zeros((m, m - k_rows))
    for c in range(m - k_rows):
        Z[k_rows + c, c] = 1.0
    for k in range(k_rows - 1, -1, -1):
        for c in range(m - k_rows):
            dot = 0.0
            for i in range(k, m):
                dot += vs[k, i] * Z[i, c]
            for i in range(k, m):
                Z[i, c] -= 2.0 * vs[k, i] * dot
    return Z


@njit(cache=True, nogil=True)
def _cholesky_is_pd(A):
    """True when the symmetric matrix A is positive definite (relative pivot test)."""
    n = A.shape[0]
    L = A.copy()
    scale = 0.0
    for i in range(n):
        scale = max(scale, abs(A[i, i]))
    if n == 0:
        return True
    tol = 1e-11 * max(scale, 1e-300)
    for k in range(n):
        d = L[k, k]
        for p in range(k):
            d -= L[k, p] * L[k, p]
        if not d > tol:
            return False
        d = np.sqrt(d)
        L[k, k] = d
        for i in range(k + 1, n):
            acc = L[i, k]
            for p in range(k):
                acc -= L[i, p] * L[k, p]
            L[i, k] = acc / d
    return True


@njit(cache=True, nogil=True)
def dense_reduced_hessian(axes, pivots, is_rotation, end_r, lam, k_diag, jac, held):
    """Reduced Hessian on the null space of the free (not ``held``) columns of J, O(n^3)."""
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
    return _cholesky_is_pd(dense_reduced_hessian(axes, pivots, is_rotation, end_r, lam,
                                                 k_diag, jac, held))


@njit(cache=True, nogil=True)
def shape_screws(chain, q, target_R, target_r, frames, centres, axes, pivots, is_rotation, jac,
                 residual):
    """Everything the certificate and the descent differentiate at the shape ``q``
    (n-1, 4), into the arrays given: the piece frames (n, 3, 3) and centres (n, 3) [m],
    every coordinate's world axis and pivot (N, 3) with ``is_rotation`` (N,), the end
    pose's Jacobian (6, N), and the end-pose ``residual`` (6,): position [m], then the
    rotation vector of R_end R_target^T [rad]."""
    n = q.shape[0] + 1
    forward_kinematics(q, chain.start_R, chain.start_r, chain.piece_length, frames, centres)
    joint_screws(q, frames, centres, axes, pivots, is_rotation)
    pose_jacobian(axes, pivots, is_rotation, centres[n - 1], jac)
    for i in range(3):
        residual[i] = centres[n - 1, i] - target_r[i]
    turn = np.empty((3, 3))
    for a in range(3):
        for b in range(3):
            turn[a, b] = (frames[n - 1, a, 0] * target_R[b, 0]
                          + frames[n - 1, a, 1] * target_R[b, 1]
                          + frames[n - 1, a, 2] * target_R[b, 2])
    _rotation_vector_to(turn, residual[3:6])


@njit(cache=True, nogil=True)
def certify_one(chain, q, lam, target_R, target_r, out):
    """Certificate of one solution, recomputed from its joint coordinates.

    ``out`` (CERT_SIZE,): the slots CERT_ENERGY ... CERT_LARGEST_REACTION (read them with
    :class:`Certificate`).
    """
    n = q.shape[0] + 1
    certify_shape(chain, q, lam, target_R, target_r, out, np.empty((n, 3, 3)),
                  np.empty((n, 3)))


@njit(cache=True, nogil=True)
def certify_shape(chain, q, lam, target_R, target_r, out, frames, centres):
    """:func:`certify_one`, also keeping the piece frames (n, 3, 3) and centres (n, 3) [m]
    it computes (:func:`forward_kinematics`) in ``frames`` and ``centres``."""
    n_joints = q.shape[0]
    n = n_joints + 1
    N = 4 * n_joints
    axes = np.empty((N, 3))
    pivots = np.empty((N, 3))
    is_rotation = np.empty(N, dtype=np.bool_)
    jac = np.empty((6, N))
    residual = np.empty(6)
    shape_screws(chain, q, target_R, target_r, frames, centres, axes, pivots, is_rotation, jac,
                 residual)
    end_r = centres[n - 1]
    pos = residual[0] ** 2 + residual[1] ** 2 + residual[2] ** 2
    rv = residual[3:6]
    k_diag = np.empty(N)
    energy = 0.0
    active = np.zeros(N, dtype=np.bool_)
    n_active = 0
    dual_ok = True
    worst_mu = 0.0
    gen_force_scale = 0.0
    stationarity = 0.0
    for c in range(N):
        kk = chain.stiffness[c % 4]
        k_diag[c] = kk
        qc = q[c // 4, c % 4]
        energy += 0.5 * kk * qc * qc
        gen_force = 0.0
        for i in range(6):
            gen_force += jac[i, c] * lam[i]
        gen_force_scale = max(gen_force_scale, abs(gen_force), abs(kk * qc))
        lo = chain.lower[c % 4]
        hi = chain.upper[c % 4]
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
    # stability: O(n) inertia of the KKT matrix; the dense test only where that is unsure
    stable = True
    if N - n_active > 6:
        negative, zero, unsure = stability.reduced_inertia(jac, lam, k_diag, active)
        if unsure:
            stable = dense_stable(axes, pivots, is_rotation, end_r, lam, k_diag, jac, active)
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
def certify_batch(chain, q, lam, target_index, target_R, target_r, out, frames, centres):
    """:func:`certify_shape` for every row of ``q`` (B, n-1, 4), into ``out``
    (B, CERT_SIZE), ``frames`` (B, n, 3, 3) and ``centres`` (B, n, 3); row i's target is
    ``target_index[i]``."""
    for b in range(q.shape[0]):
        k = target_index[b]
        certify_shape(chain, q[b], lam[b], target_R[k], target_r[k], out[b], frames[b],
                      centres[b])


@njit(cache=True, nogil=True)
def target_pose(chain, angle, target_R, target_r):
    """The chain's end pose turned by ``angle`` [rad] about its axis (right-hand rule,
    Rodrigues)."""
    a = chain.axis_direction
    c, s = np.cos(angle), np.sin(angle)
    K = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    Rot = np.eye(3) + s * K + (1.0 - c) * (K @ K)
    target_R[:, :] = Rot @ chain.end_R
    target_r[:] = chain.axis_point + Rot @ (chain.end_r - chain.axis_point)


@njit(cache=True, nogil=True)
def _branch_tangent(chain, lam, jacobian, target_r, tangent):
    """d lam / d angle [N/rad, N m/rad] along a branch, at the equilibrium ``lam`` whose
    end-pose Jacobian d residual / d lam is ``jacobian`` and whose target centre is
    ``target_r``.

    Turning the target by d angle about the axis (a, p) moves it by v = a x (r - p) and
    turns it by a; lam's moment is about the target, so the joints' moments move as if M
    moved by v x F. The wrench undoes both: J t = (v, a) - J (0, v x F), i.e.
    t = J^-1 (v, a) - (0, v x F). False when J is singular (at a fold): the walk then
    extrapolates without it.
    """
    a = chain.axis_direction
    arm = np.empty(3)
    for i in range(3):
        arm[i] = target_r[i] - chain.axis_point[i]
    rhs = np.empty(6)
    v = np.empty(3)
    _cross(a, arm, v)
    for i in range(3):
        rhs[i] = v[i]
        rhs[3 + i] = a[i]
    if not _solve(jacobian, rhs, tangent):
        return False
    shift = np.empty(3)
    _cross(v, lam[0:3], shift)
    for i in range(3):
        tangent[3 + i] -= shift[i]
    return True


@njit(cache=True, nogil=True)
def walk(chain, settings, lam_start, q_start, angles, begin, stop, out):
    """Follow one equilibrium branch of ``chain`` by continuation from ``angles[begin]`` to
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
    stiffness = chain.stiffness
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
    target_R = np.empty((3, 3))
    target_r = np.empty(3)
    trial_residual = np.empty(6)
    trial_jacobian = np.empty((6, 6))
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
    target_pose(chain, angles[begin], target_R, target_r)
    march(chain, lam, target_R, target_r, trial_q, residual, jacobian, True)
    have_tangent = _branch_tangent(chain, lam, jacobian, target_r, tangent)
    sign = _det_sign(jacobian)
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
            target_pose(chain, trial_angle, target_R, target_r)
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
            status, its = newton_one_at(chain, pred, target_R, target_r,
                                        settings.max_iterations, trial_lam, trial_q,
                                        trial_residual, trial_jacobian, True)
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
                have_tangent = _branch_tangent(chain, lam, jacobian, target_r, tangent)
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
        new_sign = _det_sign(jacobian)
        if new_sign == 0 or new_sign != sign:
            certify_one(chain, q, lam, target_R, target_r, full)
            if full[CERT_STABLE] < 0.5 or full[CERT_DUAL_FEASIBLE] < 0.5:
                out_end[1] = WALK_UNSTABLE
                return last
            sign = new_sign
        energy = 0.0
        for j in range(n_joints):
            for k in range(4):
                energy += 0.5 * stiffness[k] * q[j, k] ** 2
        out.cert[i, CERT_ENERGY] = energy
        out.cert[i, CERT_POSITION_ERROR], out.cert[i, CERT_ROTATION_ERROR] = \
            _pose_errors(residual)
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


@njit(cache=True, nogil=True)
def targets_batch(chain, angles, target_R, target_r):
    """:func:`target_pose` at every angle of ``angles`` [rad]."""
    for i in range(angles.shape[0]):
        target_pose(chain, angles[i], target_R[i], target_r[i])
