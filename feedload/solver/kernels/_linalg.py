"""Small dense linear algebra for the compiled kernels: 3 x 3 products, LU with partial
pivoting, its solve and determinant sign, a Cholesky positive-definiteness test, a null
space basis, and the shape comparison compiled.
"""

import numpy as np
from numba import njit

from feedload.solver import records


@njit(cache=True, nogil=True)
def matmul3(A, B, out):
    for i in range(3):
        for j in range(3):
            out[i, j] = A[i, 0] * B[0, j] + A[i, 1] * B[1, j] + A[i, 2] * B[2, j]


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
def lu_solve(A, b, x):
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
def det_sign(A):
    """Sign of det(A) by :func:`_lu_factor` (0 when numerically singular)."""
    perm = np.empty(A.shape[0], dtype=np.int64)
    return _lu_factor(A.copy(), perm)


@njit(cache=True, nogil=True)
def cholesky_is_pd(A):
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


#: :func:`feedload.solver.records.same_shape` compiled, for the hot loops that compare
#: thousands of shapes
same_shape = njit(cache=True, nogil=True)(records.same_shape)
