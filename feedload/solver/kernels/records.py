"""The records and codes the compiled kernels share (docs/solver.md, "One equilibrium:
shooting on the end wrench" and "The certificate").

:class:`GuideArrays` is a guide's fixed description as the kernels take it, :class:`Target`
a target pose of its end piece,
:class:`Certificate` reads a certificate row by its slots (``CERT_*``), and
:class:`WalkSettings` and :class:`WalkOutput` are a continuation walk's settings and
output arrays, and :class:`Screws` the kinematics of one shape; also Newton's status
codes and how a walk ended.
"""

from typing import NamedTuple

import numpy as np

# status codes of newton_solve
CONVERGED = 0


MAX_ITERATIONS = 1


SINGULAR = 2


STALLED = 3


# how a continuation walk ended
WALK_DONE = 0


WALK_FOLD = 1


WALK_UNSTABLE = 2


# (set by the Python walk on a guide with stops, never by the kernel) the branch runs
# into the edge of the guide's reach: past it no shape inside the limits holds the pose
WALK_REACH_EDGE = 3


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
    """A certificate row (:func:`feedload.solver.kernels.certificate.certify_one`) read by name.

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


class Target(NamedTuple):
    """A target pose of the end piece B_{n-1}; of a batch of A targets when ``R`` is
    (A, 3, 3) and ``r`` (A, 3) (:meth:`feedload.solver.problem.GuideProblem.targets`)."""

    R: np.ndarray  #: (3, 3) frame [-]
    r: np.ndarray  #: (3,) centre [m]


class NewtonSettings(NamedTuple):
    """How :func:`feedload.solver.kernels.damped_newton.newton_solve` runs."""

    max_iterations: int  #: Newton iterations before it gives up [-]
    softness: float      #: 0: hard stops (retried by homotopy where Newton stalls on them);
    #: > 0: stops rounded over this fraction of their range, no homotopy [-]
    lazy: bool           #: keep the last iterate but one's Jacobian when the last step converged


class GuideArrays(NamedTuple):
    """A guide's fixed description, as the kernels take it (built once per guide by
    :attr:`feedload.solver.problem.GuideProblem.arrays`).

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
    weights: np.ndarray       #: (n, 3) weight of each piece [N] (zero rows at the held ends)
    heavy: bool               #: any weight: gravity's potential is in the energy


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


class Screws(NamedTuple):
    """The kinematics of one shape that the certificate, the descent and the bounded solve
    differentiate (n pieces, N = 4(n-1) coordinates; columns theta, psi, phi, dz per
    joint), filled by :func:`feedload.solver.kernels.certificate.shape_screws`."""

    frames: np.ndarray       #: (n, 3, 3) piece frames [-]
    centres: np.ndarray      #: (n, 3) piece centres [m]
    axes: np.ndarray         #: (N, 3) every coordinate's world axis [-]
    pivots: np.ndarray       #: (N, 3) every coordinate's pivot [m]
    is_rotation: np.ndarray  #: (N,) bool, False for an axial slide
    jacobian: np.ndarray     #: (6, N) end pose over the coordinates: position [m], rotation
    residual: np.ndarray     #: (6,) end position error [m], rotation vector of R_end R_t^T
