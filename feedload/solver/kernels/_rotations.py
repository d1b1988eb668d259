"""Rotations for the compiled kernels: a joint's rotation Ry(theta) Rx(psi) Rz(phi)
(docs/model.md section 3), rotation vectors and the cross product.
"""

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def joint_rotation(theta, psi, phi, Q):
    """Q = Ry(theta) Rx(psi) Rz(phi) (docs/model.md section 3), written to ``Q`` (3, 3)."""
    joint_rotation_cs(np.cos(theta), np.sin(theta), np.cos(psi), np.sin(psi), np.cos(phi),
                       np.sin(phi), Q)


@njit(cache=True, nogil=True)
def joint_rotation_cs(c, s, cp, sp, cf, sf, Q):
    """:func:`joint_rotation` from the cosines and sines of theta, psi and phi."""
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
    rotation_vector_to(R, out)
    return out


@njit(cache=True, nogil=True)
def rotation_vector_to(R, out):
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
def cross3(a, b, out):
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]
