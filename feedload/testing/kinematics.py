"""Kinematics of one guide (docs/model.md section 3), in plain numpy.

The compiled solver (:mod:`feedload.solver.kernels`) has its own copy of these loops for
speed; this module is the readable one, used for output, for the independent reference
solver and to check the compiled kernels in the tests.
"""

from __future__ import annotations

import numpy as np


def rot_x(angle):
    """Active rotation matrix about x, angle [rad]."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(angle):
    """Active rotation matrix about y, angle [rad]."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(angle):
    """Active rotation matrix about z, angle [rad]."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def axis_rotation(direction, angle):
    """Rotation by ``angle`` [rad] about unit vector ``direction`` (right-hand rule)."""
    a = np.asarray(direction, dtype=float)
    a = a / np.linalg.norm(a)
    K = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    return np.eye(3) + np.sin(angle) * K + (1.0 - np.cos(angle)) * K @ K


def target_pose(problem, angle):
    """Target frame (3, 3) and centre (3,) [m] of the end piece at guide angle [rad]."""
    rotation = axis_rotation(problem.axis_direction, angle)
    centre = problem.axis_point + rotation @ (problem.end_r - problem.axis_point)
    return rotation @ problem.end_R, centre


def forward_kinematics(problem, joints):
    """Frames (n, 3, 3) and centres (n, 3) [m] of all pieces.

    R_j = R_{j-1} Ry(theta_j) Rx(psi_j) Rz(phi_j);  r_j = r_{j-1} + R_j [0, 0, l + dz_j]
    """
    joints = np.asarray(joints, dtype=float)
    n = joints.shape[0] + 1
    frames = np.empty((n, 3, 3))
    centres = np.empty((n, 3))
    frames[0] = problem.start_R
    centres[0] = problem.start_r
    for j, (theta, psi, phi, dz) in enumerate(joints, start=1):
        frames[j] = frames[j - 1] @ rot_y(theta) @ rot_x(psi) @ rot_z(phi)
        centres[j] = centres[j - 1] + frames[j][:, 2] * (problem.piece_length + dz)
    return frames, centres


def rotation_vector(R):
    """Rotation vector [rad] of a rotation matrix (not for angles within 1e-6 of pi)."""
    v = 0.5 * np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    sin_angle = np.linalg.norm(v)
    angle = np.arctan2(sin_angle, 0.5 * (np.trace(R) - 1.0))
    return v if sin_angle < 1e-300 else v * (angle / sin_angle)


def end_pose_error(problem, joints, angle):
    """End position error (3,) [m] and rotation error vector (3,) [rad] at angle [rad]."""
    frames, centres = forward_kinematics(problem, joints)
    target_R, target_r = target_pose(problem, angle)
    return centres[-1] - target_r, rotation_vector(frames[-1] @ target_R.T)


def pose_jacobian(problem, joints):
    """Analytic Jacobian (6, 4(n-1)) of the end pose over (theta, psi, phi, dz) per joint.

    Rows: end position [m], then world-frame rotation [rad]. A rotation about world axis
    a at pivot p moves the end by a x (r_end - p) and turns it by a; the slide dz_j moves
    it along R_j e_z.
    """
    joints = np.asarray(joints, dtype=float)
    frames, centres = forward_kinematics(problem, joints)
    end = centres[-1]
    jac = np.zeros((6, 4 * joints.shape[0]))
    for j, (theta, _psi, _phi, _dz) in enumerate(joints):
        previous = frames[j]
        axes = (previous[:, 1],                                         # theta: R_{j-1} e_y
                previous @ rot_y(theta)[:, 0],                          # psi: R_{j-1} Ry e_x
                frames[j + 1][:, 2])                                    # phi: R_j e_z
        for c, axis in enumerate(axes):
            jac[:3, 4 * j + c] = np.cross(axis, end - centres[j])
            jac[3:, 4 * j + c] = axis
        jac[:3, 4 * j + 3] = frames[j + 1][:, 2]
    return jac


def generalised_forces(problem, joints, wrench):
    """J^T lambda (n-1, 4): what the end wrench does on each coordinate [N m] or [N]."""
    joints = np.asarray(joints, dtype=float)
    return (pose_jacobian(problem, joints).T @ np.asarray(wrench, dtype=float)).reshape(-1, 4)


def energy(problem, joints):
    """Elastic energy E = 1/2 sum k q^2 [J] (docs/model.md section 4)."""
    joints = np.asarray(joints, dtype=float)
    return 0.5 * float(np.sum(problem.stiffness * joints**2))
