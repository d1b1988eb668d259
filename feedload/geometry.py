"""Geometry of a guide's piece centres and of rotations, shared by the solver and the loads.

Plain numpy. The solver breaks ties between equally low minima by the curvature of their
centres (:func:`circle_curvature`), and the paper load model is proportional to it
(docs/model.md section 5); neither imports the other.
"""

from __future__ import annotations

import numpy as np


def axis_rotation(direction, angle):
    """Rotation matrix (3, 3) by ``angle`` [rad] about the unit vector ``direction``
    (right-hand rule; Rodrigues' formula)."""
    a = np.asarray(direction, dtype=float)
    a = a / np.linalg.norm(a)
    K = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    return np.eye(3) + np.sin(angle) * K + (1.0 - np.cos(angle)) * K @ K


def circle_curvature(centres):
    """Curvature of the circle through every three consecutive piece centres (model section 5).

    For interior centre i = 1 ... n-2, with ``a = c[i-1] - c[i]`` and ``b = c[i+1] - c[i]``,

        kappa_i = 1 / r_i = 2 |a x b| / (|a| |b| |a - b|)

    which is exactly 0 for collinear centres and needs no division by a small radius.

    Parameters
    ----------
    centres : array_like, shape (..., n, 3)
        Piece centres r_0 ... r_{n-1} [m].

    Returns
    -------
    numpy.ndarray, shape (..., n-2)
        Curvature kappa_i = 1/r_i [1/m]; empty along the last axis when n < 3.

    Notes
    -----
    When two of the three centres coincide the circle is undefined; the curvature is then
    returned as 0 (no warning, no NaN). A solved guide never has coinciding centres, so a
    caller that may pass such shapes must check for them itself.
    """
    centres = as_centres(centres)
    centre = centres[..., 1:-1, :]
    before = centres[..., :-2, :] - centre  # a = c_{i-1} - c_i
    after = centres[..., 2:, :] - centre  # b = c_{i+1} - c_i
    twice_area = norm3(np.cross(before, after))  # |a x b|
    sides = norm3(before) * norm3(after) * norm3(before - after)  # |a| |b| |a - b|
    # kappa_i = 2 |a x b| / (|a| |b| |a - b|); 0 when two centres coincide
    return np.divide(2.0 * twice_area, sides, out=np.zeros_like(sides), where=sides > 0)


def curvature_sum(centres):
    """Summed curvature sum_i 1/r_i [1/m] of the interior centres, shape (...): the part
    of a guide's paper friction that depends on its shape alone (model section 5); see
    :func:`circle_curvature`."""
    return circle_curvature(centres).sum(axis=-1)


def as_centres(centres):
    """Centres as a float array of shape (..., n, 3), or ValueError."""
    centres = np.asarray(centres, dtype=float)
    if centres.ndim < 2 or centres.shape[-1] != 3:
        raise ValueError(f"centres must have shape (..., n, 3), got {centres.shape}")
    return centres


def dot3(a, b):
    """Dot product over the last axis (length 3), broadcasting the leading ones."""
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2]


def norm3(vectors):
    """Euclidean norm over the last axis."""
    return np.sqrt(dot3(vectors, vectors))


def unit3(vectors):
    """Unit vectors and norms over the last axis; the zero vector stays zero."""
    norm = norm3(vectors)
    unit = np.divide(vectors, norm[..., None], out=np.zeros(np.shape(vectors)),
                     where=norm[..., None] > 0)
    return unit, norm
