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
their one namespace: the solver's other modules use ``kernels.NAME``. A submodule is
imported on the first use of one of its names (a plain import, safe across threads), so
that a process answered from the solve cache never loads numba.
"""

from feedload.lazy import lazy_names

#: public name -> submodule that defines it; each submodule is imported on first use of
#: one of its names, so that importing this package compiles or loads nothing
_EXPORTS = {
    "CERT_ACTIVE_LIMITS": "records", "CERT_DUAL_FEASIBLE": "records", "CERT_ENERGY": "records",
    "CERT_LARGEST_REACTION": "records", "CERT_POSITION_ERROR": "records",
    "CERT_ROTATION_ERROR": "records", "CERT_SIZE": "records", "CERT_STABLE": "records",
    "CERT_STATIONARITY": "records", "CONVERGED": "records", "Certificate": "records",
    "GuideArrays": "records", "MAX_ITERATIONS": "records", "NewtonSettings": "records",
    "SINGULAR": "records", "STALLED": "records", "Screws": "records", "Target": "records",
    "WALK_DONE": "records", "WALK_FOLD": "records", "WALK_UNSTABLE": "records",
    "WALK_REACH_EDGE": "records",
    "WalkOutput": "records", "WalkSettings": "records",
    "cholesky_is_pd": "_linalg", "null_space_basis": "_linalg", "same_shape": "_linalg",
    "rotation_vector": "_rotations",
    "MARCH_SCRATCH_SIZE": "shooting", "elastic_energy": "shooting",
    "guide_energy": "shooting", "march_heavy": "shooting", "potential_energy": "shooting",
    "forward_kinematics": "shooting", "forward_kinematics_batch": "shooting",
    "march": "shooting", "march_soft": "shooting", "target_pose": "shooting",
    "targets_batch": "shooting",
    "POSE_TOL": "damped_newton", "newton": "damped_newton", "newton_batch": "damped_newton",
    "newton_solve": "damped_newton",
    "certify_batch": "certificate", "certify_one": "certificate",
    "certify_shape": "certificate", "dense_reduced_hessian": "certificate",
    "dense_stable": "certificate", "empty_screws": "certificate",
    "joint_screws": "certificate", "lagrangian_hessian": "certificate",
    "joint_wrenches": "certificate", "weight_hessian": "certificate",
    "dense_reduced_hessian_heavy": "certificate",
    "pose_jacobian": "certificate", "shape_screws": "certificate",
    "walk": "continuation_walk",
}

__all__ = [
    "CERT_ACTIVE_LIMITS", "CERT_DUAL_FEASIBLE", "CERT_ENERGY", "CERT_LARGEST_REACTION",
    "CERT_POSITION_ERROR", "CERT_ROTATION_ERROR", "CERT_SIZE", "CERT_STABLE", "CERT_STATIONARITY",
    "CONVERGED", "Certificate", "GuideArrays", "MARCH_SCRATCH_SIZE", "MAX_ITERATIONS", "NewtonSettings", "POSE_TOL",
    "SINGULAR", "STALLED", "Screws", "Target", "WALK_DONE", "WALK_FOLD", "WALK_UNSTABLE", "WALK_REACH_EDGE", "WalkOutput",
    "WalkSettings", "certify_batch", "certify_one", "certify_shape", "cholesky_is_pd",
    "dense_reduced_hessian", "dense_stable", "elastic_energy", "guide_energy",
    "march_heavy", "potential_energy", "empty_screws", "forward_kinematics", "forward_kinematics_batch",
    "joint_screws", "joint_wrenches", "lagrangian_hessian", "march", "march_soft", "newton", "newton_batch",
    "newton_solve",
    "null_space_basis", "pose_jacobian", "rotation_vector", "same_shape", "shape_screws",
    "target_pose", "targets_batch", "walk", "weight_hessian", "dense_reduced_hessian_heavy",
]


__getattr__, __dir__ = lazy_names(__name__, _EXPORTS)
