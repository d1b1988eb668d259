"""What a solve returns: the lowest minimum per angle, every minimum and the folds
(docs/solver.md, "Search" and "Branches, folds and snaps").

:class:`GuideSolution` is one certified minimum (or why none was found) at one angle,
:class:`Fold` a fold with where the guide lands, and :class:`GuideBranches` a guide's
solutions, minima and folds over the requested angles.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class GuideSolution:
    """The lowest minimum found for one guide at one angle, with its certificate.

    Attributes
    ----------
    angle_deg : float  Guide angle (train or elevation) [deg]
    success : bool  A certified minimum was found
    message : str  Why not, when ``success`` is False ('' when it is True)
    status : feedload.status.Status  (property) ``success`` and ``message`` as an enum
    energy_J : float  Elastic energy E [J]
    joints : ndarray (n-1, 4)  theta, psi, phi [rad] and dz [m] per joint
    wrench : ndarray (6,)  Force [N] and moment [N m] that the end fitting applies to the
        guide (the multipliers), moment about the end piece's centre
    position_error_m, rotation_error_rad : float  End-pose constraint residual
    stationarity_residual : float  max |k q - J^T lambda| over free coordinates, relative
        to the largest generalised force [-]
    stable : bool  Reduced Hessian positive definite on the constraint tangent space
    converged : bool  Newton converged to the pose tolerance
    iterations : int  Newton iterations that produced this solution
    n_minima : int  Distinct stable minima found at this angle
    energy_gap_J : float or None  Next minimum's energy minus this one [J]
    minima_J : list of float  Energies of all minima found, lowest first [J]
    active_limits : list of (joint, coordinate, reaction)  Joint limits in contact;
        reaction in [N m] or [N]
    branch_id : int or None  Branch of minima (connected by continuation) it belongs to
    search_support : int  Basin count: independent starts that reached this minimum's
        branch (direct multi-start starts at every anchor, plus coarse-twin starts whose
        minimum continuation in resolution carried onto it); 0 when only a fold landing
        or a bounded last-resort solve found it
    search_agree : bool or None  Both the direct and the coarse-twin searches reached the
        branch (None: the guide is too coarse for a twin, only the direct search ran)
    search_weak : bool  Weakly supported: ``search_support < WEAK_SUPPORT``
        (:data:`WEAK_SUPPORT`); ``search_agree`` says apart whether both searches reached it
    all_minima : list of GuideSolution  When filled in: every minimum found at this angle
    frames : ndarray (n, 3, 3) or None  Piece frames of the shape [-], as the solver's
        kinematics computes them (:func:`feedload.solver.pieces.piece_frames`)
    centres : ndarray (n, 3) or None  Piece centres [m], likewise
    curvature_sum : float or None  Summed curvature sum_i 1/r_i [1/m] of the centres, once
        computed (:func:`feedload.solver.pieces.curvature_sums`)
    """

    angle_deg: float
    success: bool
    message: str
    energy_J: float = float("nan")
    joints: np.ndarray | None = None
    wrench: np.ndarray | None = None
    position_error_m: float = float("nan")
    rotation_error_rad: float = float("nan")
    stationarity_residual: float = float("nan")
    stable: bool = False
    converged: bool = False
    iterations: int = 0
    n_minima: int = 0
    energy_gap_J: float | None = None
    minima_J: list = field(default_factory=list)
    active_limits: list = field(default_factory=list)
    branch_id: int | None = None
    search_support: int = 0
    search_agree: bool | None = None
    search_weak: bool = True
    all_minima: list = field(default_factory=list, repr=False)
    frames: np.ndarray | None = field(default=None, repr=False)
    centres: np.ndarray | None = field(default=None, repr=False)
    curvature_sum: float | None = field(default=None, repr=False)

    @property
    def status(self):
        """How the solve ended, a :class:`feedload.status.Status` named from ``success``
        and ``message``."""
        from feedload.status import status_of
        return status_of(self.success, self.message)

    @property
    def constraint_residual(self) -> float:
        """Largest end-pose error, metres and radians taken alike."""
        return max(self.position_error_m, self.rotation_error_rad)

    @property
    def max_joint_deg(self) -> float:
        """Largest joint rotation |theta|, |psi|, |phi| [deg]."""
        if self.joints is None:
            return float("nan")
        return float(np.degrees(np.abs(self.joints[:, :3]).max()))


@dataclass
class Fold:
    """Where a branch of minima ends as the angle moves on, and where the guide lands.

    Attributes
    ----------
    angle_deg : float  Fold angle [deg], to within ``FOLD_RESOLUTION_DEG``
    direction : int  +1 when the branch ends moving to larger angles, -1 to smaller
    branch_id : int  The branch that ends
    lands_on_branch_id : int or None  Branch reached by descent from the fold (None: a
        minimum that no branch of the sweep holds, or the descent failed)
    energy_before_J, energy_after_J : float  Energy of the fold shape carried onto the end
        pose FOLD_RESOLUTION_DEG past the fold (where the guide starts to snap), and of the
        minimum landed on, at that same angle [J]
    joints_before, joints_after : ndarray (n-1, 4)  The two shapes
    message : str  Notes on the landing
    stalled : bool  No fold seen: the continuation stalls here (Newton on the end wrench
        fails) without a snap or a loss of stability; the branch is not followed further
    reach_edge : bool  The branch ends at the edge of the guide's reach: just past it no
        shape inside the joint limits holds the end pose, so there is nothing to land on
        (the mount cannot turn further with the guide on this branch)
    centres_before, centres_after : ndarray (n, 3) or None  Piece centres [m] of the two
        shapes (:func:`feedload.solver.pieces.with_shapes`)
    """

    angle_deg: float
    direction: int
    branch_id: int
    lands_on_branch_id: int | None
    energy_before_J: float
    energy_after_J: float
    joints_before: np.ndarray
    joints_after: np.ndarray | None
    message: str = ""
    stalled: bool = False
    reach_edge: bool = False
    centres_before: np.ndarray | None = field(default=None, repr=False)
    centres_after: np.ndarray | None = field(default=None, repr=False)

    @property
    def energy_released_J(self) -> float:
        return self.energy_before_J - self.energy_after_J


@dataclass
class GuideBranches:
    """Every minimum found at every requested angle, grouped into branches, and the folds.

    Attributes
    ----------
    solutions : list of GuideSolution  The lowest minimum per requested angle
    minima : list of list of GuideSolution  All minima per requested angle, lowest first,
        each with ``branch_id`` (certified in full: stable and converged)
    folds : list of Fold  Folds inside the requested range
    success : bool  (property) Every requested angle has a certified minimum
    status : feedload.status.Status  (property) OK; PARTIAL when some angles failed; or
        the status of the first angle when every angle failed
    message : str  (property) '' or how many angles failed and the first one's reason
    """

    solutions: list
    minima: list
    folds: list

    @property
    def success(self) -> bool:
        return all(s.success for s in self.solutions)

    @property
    def status(self):
        from feedload.status import Status
        failed = [s for s in self.solutions if not s.success]
        if not failed:
            return Status.OK
        return failed[0].status if len(failed) == len(self.solutions) else Status.PARTIAL

    @property
    def message(self) -> str:
        failed = [s for s in self.solutions if not s.success]
        if not failed:
            return ""
        return (f"{len(failed)} of {len(self.solutions)} angles failed; first at "
                f"{failed[0].angle_deg:g} deg: {failed[0].message}")

    def bistable_ranges(self):
        """Angle ranges [deg] (inclusive, on the grid) with more than one minimum."""
        ranges, current = [], None
        for solution, minima in zip(self.solutions, self.minima):
            if len(minima) > 1:
                current = [solution.angle_deg, solution.angle_deg] if current is None \
                    else [current[0], solution.angle_deg]
            elif current is not None:
                ranges.append(current)
                current = None
        if current is not None:
            ranges.append(current)
        return ranges
