"""O(n) stability test of a constrained equilibrium: the inertia of its KKT matrix.

An equilibrium of docs/model.md section 4 is a minimum when the Hessian of the Lagrangian is
positive definite on the tangent space of the 6 end-pose constraints (joint coordinates
held at a stop are fixed, i.e. left out). Along a curve q(t) that keeps the end pose,
the world twist of the end, sum_c xi_c(q) qdot_c, stays zero; differentiating it once
more (the twist of coordinate c is moved by every coordinate k before it,
d xi_c / d q_k = [xi_k, xi_c]) and using k q = J^T lambda gives the second variation

    Q(u) = sum_c k_c u_c^2 - sum_{k<c} u_k u_c lambda . [xi_k, xi_c],   J u = 0.

With the partial sums s_c = sum_{k<=c} xi_k u_k (a twist, the "state") the cross terms are
s_{c-1}^T W xi_c u_c, W the antisymmetric form lambda . [., .], and J u = s_N: a chain.
The KKT form  F(u, nu) = Q(u) + 2 nu^T s_N  has, by Sylvester's law of inertia and the
Haynsworth additivity of Schur complements, the inertia

    In(F) = sum_c In(a_c) + In(P_0[nu, nu]),

where a_c are the pivots of eliminating u_N, u_{N-1}, ... one at a time (a backward
Riccati recursion of a 12 x 12 matrix P on (s, nu)). When J has full rank,
In(F) = In(Q on the tangent space) + (6, 6, 0), so the number of negative directions of
the reduced Hessian is (negative pivots) + (negative eigenvalues of P_0[nu, nu]) - 6. The
cost is O(N) with N = 4 (n - 1) coordinates.

The recursion does not pivot, so a pivot that is tiny next to its scale makes the count
untrustworthy; :func:`reduced_inertia` then says so (``ill_conditioned``) and the caller
decides with the dense reduced Hessian instead.
"""

import numpy as np
from numba import njit

#: a pivot below this fraction of its own scale (k_c plus the size of the tail's term)
#: counts as ill-conditioned: the O(n) count is not used there
PIVOT_RTOL = 1e-7


@njit(cache=True, nogil=True)
def _bracket_form(lam, xi, out):
    """out = W xi with W the antisymmetric 6 x 6 form xi_1^T W xi_2 = lam . [xi_1, xi_2].

    Twists are (v, omega) referred to the point where ``lam`` = (F, M) is referred:
    [xi_1, xi_2] = (omega_1 x v_2 - omega_2 x v_1, omega_1 x omega_2), so
    lam . [xi_1, xi_2] = v_1 . (omega_2 x F) + omega_1 . (v_2 x F + omega_2 x M).
    """
    F0, F1, F2 = lam[0], lam[1], lam[2]
    M0, M1, M2 = lam[3], lam[4], lam[5]
    v0, v1, v2 = xi[0], xi[1], xi[2]
    w0, w1, w2 = xi[3], xi[4], xi[5]
    # omega_2 x F
    out[0] = w1 * F2 - w2 * F1
    out[1] = w2 * F0 - w0 * F2
    out[2] = w0 * F1 - w1 * F0
    # v_2 x F + omega_2 x M
    out[3] = (v1 * F2 - v2 * F1) + (w1 * M2 - w2 * M1)
    out[4] = (v2 * F0 - v0 * F2) + (w2 * M0 - w0 * M2)
    out[5] = (v0 * F1 - v1 * F0) + (w0 * M1 - w1 * M0)


@njit(cache=True, nogil=True)
def _symmetric_inertia(A):
    """(negative, zero) eigenvalue counts of a small symmetric matrix, and its smallest
    |eigenvalue| relative to its largest."""
    values = np.linalg.eigvalsh(A)
    scale = 0.0
    for v in values:
        scale = max(scale, abs(v))
    negative = 0
    zero = 0
    smallest = np.inf
    for v in values:
        smallest = min(smallest, abs(v))
        if abs(v) <= 1e-12 * scale:
            zero += 1
        elif v < 0.0:
            negative += 1
    return negative, zero, smallest / max(scale, 1e-300)


@njit(cache=True, nogil=True)
def reduced_inertia(jac, lam, k_diag, held):
    """Negative and zero directions of the reduced Hessian, in O(N).

    Parameters
    ----------
    jac : (6, N) pose Jacobian: column c is the twist of coordinate c, velocity of the
        end point [m] then world angular velocity [rad], per unit of the coordinate
    lam : (6,) end wrench on the guide, force [N] then moment about the end point [N m]
    k_diag : (N,) joint stiffness of every coordinate [N m/rad] or [N/m]
    held : (N,) bool, True for coordinates held at a stop (fixed, left out)

    Returns
    -------
    negative : int  Negative eigenvalues of the reduced Hessian (-1 when unknown)
    zero : int  Zero eigenvalues (numerically) of it
    ill_conditioned : bool  A pivot was too small for the counts to be trusted
    """
    wrenches = np.empty((jac.shape[1] // 4, 6))
    for j in range(wrenches.shape[0]):
        wrenches[j] = lam
    return _kkt_inertia(jac, wrenches, np.empty((0, 3)), np.empty((0, 3)), k_diag, held)


@njit(cache=True, nogil=True)
def reduced_inertia_heavy(jac, wrenches, weights, centres, k_diag, held):
    """:func:`reduced_inertia` of a guide whose pieces have weight, in O(N).

    The loads beyond a joint now change from joint to joint: coordinate c's bracket term
    takes its joint's wrench (``wrenches`` (n-1, 6), the end wrench plus the weights
    beyond, about the end centre). Each weight W_i also adds, through its point's
    acceleration, the state term -W_i . (omega x (v + omega x d_i)) at the twist
    s = (v, omega) of its piece (d_i = p_i - r_end): a term of P where the recursion passes
    the piece. ``weights`` (n, 3) [N], ``centres`` (n, 3) [m].
    """
    return _kkt_inertia(jac, wrenches, weights, centres, k_diag, held)


@njit(cache=True, nogil=True)
def _add_piece_term(P, weight, offset):
    """P[s, s] += the symmetric form of -W . (omega x (v + omega x d)) on s = (v, omega)."""
    W0, W1, W2 = weight[0], weight[1], weight[2]
    # omega^T [W]x v, split evenly between the (omega, v) and (v, omega) blocks
    cross = ((0.0, -W2, W1), (W2, 0.0, -W0), (-W1, W0, 0.0))
    for a in range(3):
        for b in range(3):
            P[3 + a, b] += 0.5 * cross[a][b]
            P[b, 3 + a] += 0.5 * cross[a][b]
    wd = W0 * offset[0] + W1 * offset[1] + W2 * offset[2]
    for a in range(3):
        P[3 + a, 3 + a] += wd
        for b in range(3):
            P[3 + a, 3 + b] -= 0.5 * (weight[a] * offset[b] + offset[a] * weight[b])


@njit(cache=True, nogil=True)
def _kkt_inertia(jac, wrenches, weights, centres, k_diag, held):
    """The backward Riccati recursion of the module docstring; coordinate c's bracket form
    is against ``wrenches[c // 4]``; ``weights`` empty: no pieces' terms."""
    N = jac.shape[1]
    heavy = weights.shape[0] > 0
    # P on z = (s, nu): at the end V_N = 2 nu . s
    P = np.zeros((12, 12))
    for i in range(6):
        P[i, 6 + i] = 1.0
        P[6 + i, i] = 1.0
    xi = np.empty(6)
    b = np.empty(6)
    g = np.empty(12)
    offset = np.empty(3)
    end = N // 4
    negative_pivots = 0
    for c in range(N - 1, -1, -1):
        if heavy and c % 4 == 3 and c // 4 + 1 < end:
            # the state is now the twist of piece c // 4 + 1: its weight's term
            piece = c // 4 + 1
            for i in range(3):
                offset[i] = centres[piece, i] - centres[end, i]
            _add_piece_term(P, weights[piece], offset)
        if held[c]:
            continue
        for i in range(6):
            xi[i] = jac[i, c]
        _bracket_form(wrenches[c // 4], xi, b)
        # g = P e - b / 2 with e = (xi, 0); a = k + xi^T P_ss xi
        quad = 0.0
        for r in range(12):
            acc = 0.0
            for i in range(6):
                acc += P[r, i] * xi[i]
            g[r] = acc
        for i in range(6):
            quad += xi[i] * g[i]
            g[i] -= 0.5 * b[i]
        a = k_diag[c] + quad
        if not abs(a) > PIVOT_RTOL * (k_diag[c] + abs(quad)):
            return -1, 0, True
        if a < 0.0:
            negative_pivots += 1
        inv = 1.0 / a
        for r in range(12):
            gr = g[r] * inv
            for t in range(12):
                P[r, t] -= gr * g[t]
    nu_block = np.empty((6, 6))
    for i in range(6):
        for j in range(6):
            nu_block[i, j] = 0.5 * (P[6 + i, 6 + j] + P[6 + j, 6 + i])
    negative_nu, zero_nu, smallest = _symmetric_inertia(nu_block)
    if zero_nu > 0 or smallest < 1e-12:
        # J rank-deficient on the free coordinates: the formula's "- 6" does not hold
        return -1, zero_nu, True
    return negative_pivots + negative_nu - 6, 0, False
