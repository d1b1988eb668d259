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

The certificate (:func:`feedload.solver.kernels.certificate.certify_one`) is computed afresh
from the joint coordinates by
forward kinematics and the analytic pose Jacobian, not from the march's internals.

Everything here is numba-compiled, ``nogil`` so that the solver's threads run in parallel.
Coordinate order inside a joint row: (theta, psi, phi, dz).

The kernels are split by job: ``records`` (the records and codes they share), ``_linalg``
and ``_rotations`` (small dense algebra), ``shooting`` (the march and the forward
kinematics), ``damped_newton``, ``certificate`` and ``continuation_walk``. This package is
their one namespace: the solver's other modules use ``kernels.NAME``.
"""

from feedload.solver.kernels._linalg import cholesky_is_pd, null_space_basis, same_shape
from feedload.solver.kernels._rotations import rotation_vector
from feedload.solver.kernels.certificate import (
    certify_batch,
    certify_one,
    certify_shape,
    dense_reduced_hessian,
    dense_stable,
    empty_screws,
    joint_screws,
    lagrangian_hessian,
    pose_jacobian,
    shape_screws,
)
from feedload.solver.kernels.continuation_walk import walk
from feedload.solver.kernels.damped_newton import (
    POSE_TOL,
    newton,
    newton_batch,
    newton_solve,
)
from feedload.solver.kernels.records import (
    CERT_ACTIVE_LIMITS,
    CERT_DUAL_FEASIBLE,
    CERT_ENERGY,
    CERT_LARGEST_REACTION,
    CERT_POSITION_ERROR,
    CERT_ROTATION_ERROR,
    CERT_SIZE,
    CERT_STABLE,
    CERT_STATIONARITY,
    CONVERGED,
    MAX_ITERATIONS,
    SINGULAR,
    STALLED,
    WALK_DONE,
    WALK_FOLD,
    WALK_UNSTABLE,
    Certificate,
    GuideArrays,
    NewtonSettings,
    Screws,
    Target,
    WalkOutput,
    WalkSettings,
)
from feedload.solver.kernels.shooting import (
    MARCH_SCRATCH_SIZE,
    elastic_energy,
    forward_kinematics,
    forward_kinematics_batch,
    march,
    march_soft,
    target_pose,
    targets_batch,
)

__all__ = [
    "CERT_ACTIVE_LIMITS", "CERT_DUAL_FEASIBLE", "CERT_ENERGY", "CERT_LARGEST_REACTION",
    "CERT_POSITION_ERROR", "CERT_ROTATION_ERROR", "CERT_SIZE", "CERT_STABLE", "CERT_STATIONARITY",
    "CONVERGED", "Certificate", "GuideArrays", "MARCH_SCRATCH_SIZE", "MAX_ITERATIONS", "NewtonSettings", "POSE_TOL",
    "SINGULAR", "STALLED", "Screws", "Target", "WALK_DONE", "WALK_FOLD", "WALK_UNSTABLE", "WalkOutput",
    "WalkSettings", "certify_batch", "certify_one", "certify_shape", "cholesky_is_pd",
    "dense_reduced_hessian", "dense_stable", "elastic_energy", "empty_screws", "forward_kinematics", "forward_kinematics_batch",
    "joint_screws", "lagrangian_hessian", "march", "march_soft", "newton", "newton_batch",
    "newton_solve",
    "null_space_basis", "pose_jacobian", "rotation_vector", "same_shape", "shape_screws",
    "target_pose", "targets_batch", "walk",
]
