"""The records the stages of the search pass on (docs/solver.md, "Search").

A :class:`Minimum` found by the multi-start or a walk, a :class:`SearchHit` of the
multi-start, a :class:`WalkTask` to make and the :class:`WalkResult` it gives, a
:class:`WalkEnd` where a walk stopped short, a :class:`FineWalk` when that end is walked
on finely, and a :class:`LocatedFold` where it is a fold; :class:`Search` is what one
guide's stages share. Also the tolerances that tell minima apart and :func:`same_shape`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np

if TYPE_CHECKING:
    from feedload.solver._branch_graph import BranchGraph
    from feedload.solver.options import SolverOptions
    from feedload.solver.problem import GuideProblem


# two minima are the same when no joint coordinate differs by more than this [rad] or [m]
SAME_MINIMUM_TOL = 1e-6


#: a landing is on a branch when its shape is within this of the branch's [rad] or [m]
LANDED_TOL = 1e-5


#: a certified solution holds the end pose to this [m] and [rad] (docs/model.md section 4)
CERTIFIED_POSE_TOL = 1e-9


def same_shape(q_a, q_b, tolerance=SAME_MINIMUM_TOL) -> bool:
    """Whether two joint arrays (n-1, 4) are one shape: no coordinate differs by more
    than ``tolerance`` [rad] or [m] (NaN differs).

    The one definition of the test: the kernels compile it as
    :func:`feedload.solver.kernels.same_shape` for their hot loops, and code that must not
    load numba (a point answered from the solve cache) calls it as it is."""
    for j in range(q_a.shape[0]):
        for k in range(q_a.shape[1]):
            if not abs(q_a[j, k] - q_b[j, k]) <= tolerance:
                return False
    return True


def distinct(found):
    """Drop repeats (same joint coordinates), keep the lowest energy first."""
    found = sorted(found, key=lambda minimum: minimum.energy_J)
    kept = []
    for minimum in found:
        if not any(same_shape(minimum.joints, other.joints) for other in kept):
            kept.append(minimum)
    return kept


class Minimum(NamedTuple):
    """A certified stable equilibrium at one angle, as the search finds and links it."""

    energy_J: float                    #: elastic energy E [J]
    wrench: np.ndarray                 #: (6,) end wrench, force [N] then moment [N m]
    joints: np.ndarray                 #: (n-1, 4) theta, psi, phi [rad] and dz [m]
    iterations: int                    #: Newton iterations that produced it [-]


class SearchHit(NamedTuple):
    """A distinct minimum of a multi-start search and the starts that reached it."""

    minimum: Minimum
    direct_starts: int   #: starts on the guide itself that converged to it [-]
    coarse_starts: int   #: coarse-twin starts whose minimum was carried onto it [-]


class WalkResult(NamedTuple):
    """One continuation walk (:func:`feedload.solver.kernels.walk`) over a grid of angles."""

    last: int               #: grid index of the last point reached [-]
    indices: list           #: grid indices of the points reached, in walk order [-]
    minima: list            #: the Minimum reached at each of those points
    end_angle_rad: float    #: angle where the walk ended [rad]
    reason: int             #: how it ended: kernels.WALK_DONE, WALK_FOLD, WALK_UNSTABLE
                            #: or WALK_REACH_EDGE
    end_wrench: np.ndarray  #: (6,) wrench where it ended, force [N] then moment [N m]
    end_joints: np.ndarray  #: (n-1, 4) joints where it ended [rad] and [m]

    @property
    def reached(self) -> Minimum | None:
        """The minimum at the last grid point reached (None: not one step was made)."""
        return self.minima[-1] if self.minima else None


class Search(NamedTuple):
    """What one guide's search shares between its stages (see
    :func:`feedload.solver.equilibrium.solve_branches`)."""

    problem: GuideProblem
    options: SolverOptions
    grid: np.ndarray             #: every angle searched, ascending [rad]
    requested: np.ndarray        #: the angles asked for [deg]
    nodes: BranchGraph           #: minima per grid point, linked into branches
    ends: list                   #: WalkEnd of every walk that ended before its goal
    step: float                  #: largest joint step of a continuation step [rad]
    workers: object              #: int or map-like callable (see solve_branches)
    progress: object             #: callable(stage, done, total) or None

    def reporter(self, stage):
        """The progress callback of one stage, or None."""
        progress = self.progress
        return None if progress is None else (
            lambda done, total: progress(stage, done, total))


class WalkTask(NamedTuple):
    """A walk to make: from a minimum at one grid point towards another grid point."""

    begin: int       #: grid index it starts at [-]
    stop: int        #: grid index it goes to [-]
    start: Minimum   #: the minimum it starts from


class WalkEnd(NamedTuple):
    """Where a walk ended before reaching its goal (a fold, a loss of stability, a stall)."""

    last: int               #: grid index of the last point reached [-]
    direction: int          #: +1 walking to larger angles, -1 to smaller
    angle_rad: float        #: angle where it ended [rad]
    reason: int             #: kernels.WALK_FOLD, WALK_UNSTABLE or WALK_REACH_EDGE
    wrench: np.ndarray      #: (6,) wrench there, force [N] then moment [N m]
    joints: np.ndarray      #: (n-1, 4) joints there [rad] and [m]
    node: tuple             #: node (grid index, minimum number) of the last point


class FineWalk(NamedTuple):
    """A walk's end walked on over the fine sub-grid (:func:`refine_walk_end`)."""

    angle_rad: float          #: angle where the fine walk ended [rad]
    wrench: np.ndarray        #: (6,) wrench there, force [N] then moment [N m]
    joints: np.ndarray        #: (n-1, 4) joints there [rad] and [m]
    reached: Minimum | None   #: the minimum at the goal: the branch goes on, no fold
    stalled: bool             #: ended without a snap or a loss of stability
    snap: object = None       #: the DescentResult past a snap, where the guide lands
    reach_edge: bool = False  #: the branch ends at the edge of the guide's reach


class LocatedFold(NamedTuple):
    """A walk's end that is a fold inside the requested range (:func:`located_folds`)."""

    angle_deg: float        #: fold angle [deg], to within FOLD_RESOLUTION_DEG
    branch_id: int          #: the branch that ends [-]
    direction: int          #: +1 when it ends moving to larger angles, -1 to smaller
    wrench: np.ndarray      #: (6,) wrench of the fold shape, force [N], moment [N m]
    joints: np.ndarray      #: (n-1, 4) the fold shape [rad] and [m]
    beyond: int             #: grid index of the first grid angle past the fold [-]
    node: tuple             #: node (grid index, minimum number) the branch ends at
    stalled: bool           #: no snap seen: the continuation stalls (not followed on)
    snap: object = None     #: the descent past it, when the fine walk made it (FineWalk)
    reach_edge: bool = False  #: past it no shape inside the limits holds the end pose

    @property
    def key(self) -> tuple:
        """What identifies a fold between the rounds of :func:`follow_folds` and in
        :func:`fold_records`: the node its branch ends at, not the branch's number (the
        numbers change as rounds link branches, and a fold keyed by one was descended
        from again)."""
        return (self.node, self.direction, round(self.angle_deg, 6))
