"""Certified minimum-energy attitude of one guide (docs/model.md section 4).

The search for the lowest minimum at a set of angles has two parts:

1. *Multi-start at anchors.* At anchor angles (a fixed lattice, every
   ``anchor_spacing_deg``, plus the ends of the requested range) Newton on the end
   wrench starts from ``seeds`` deterministic pseudo-random wrenches. Every converged,
   stable solution is a minimum.
   The same multi-start runs on coarse twins of the guide (same length and rigidities,
   few pieces: :mod:`feedload.solver.resolution`), whose minima are carried to the real piece
   count by continuation in resolution; the anchor holds the union. How many starts of
   either search reached a minimum's branch is its ``search_support``.
2. *Continuation.* Every minimum found is followed along the angle axis to the
   neighbouring anchors (:func:`feedload.solver.kernels.walk`); a branch that arrives at an
   anchor where the multi-start did not find it walks on. Every grid angle then holds
   the distinct minima of all branches that reach it; the lowest is the answer.

Each work item (one anchor's starts, one walk) is independent of how the items are
shared out, so the result does not depend on ``workers``. The knobs (``seeds``,
``anchor_spacing_deg``, ...) are the fields of :class:`feedload.solver.options.SolverOptions`.

What the stages pass on is named: a :class:`Minimum` (found by :func:`_anchor_search`
or a walk, linked into branches by ``_Nodes``), a :class:`WalkResult` per walk, a
:class:`WalkEnd` where a walk stopped short, a :class:`RefinedEnd` when that end is walked
again finely, and a :class:`FoldEnd` where it is a fold; a search's certificates are read
through :class:`feedload.solver.kernels.Certificate`, whose rule (stable, dual-feasible,
holding the pose) every acceptance uses.

With joint stops, Newton crosses changes of the active set by a soft-to-hard homotopy
(:func:`feedload.solver.kernels.newton_stops`); a requested angle still without a minimum gets
the bounded last resort of :mod:`feedload.solver.bounded`, and is refused as unreachable only
when the smallest end-pose error inside the limits is shown above tolerance.
"""

from __future__ import annotations

import dataclasses
import math
import threading
from dataclasses import dataclass, field
from functools import cached_property
from typing import NamedTuple

import numpy as np

from feedload.solver import bounded, descent, kernels, pieces, resolution
from feedload.solver.options import DEFAULT_OPTIONS, SolverOptions, thread_count
from feedload.solver.options import resolve as resolve_options

# two minima are the same when no joint coordinate differs by more than this [rad] or [m]
SAME_MINIMUM_TOL = 1e-6
#: a landing is on a branch when its shape is within this of the branch's [rad] or [m]
LANDED_TOL = 1e-5
#: a certified solution holds the end pose to this [m] and [rad] (docs/model.md section 4)
CERTIFIED_POSE_TOL = 1e-9
COORDINATES = ("theta", "psi", "phi", "dz")
SEED = 20261213


@dataclass(frozen=True)
class GuideProblem:
    """One guide, ready for the solver: all angles in radians, lengths in metres.

    Coordinate order in arrays of four is (theta, psi, phi, dz), stiffness
    (k_y, k_x, k_z, k_d) to match (docs/model.md section 4: k_y goes with theta, k_x with psi).
    """

    name: str
    n_pieces: int
    piece_length: float
    stiffness: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    start_R: np.ndarray
    start_r: np.ndarray
    end_R: np.ndarray
    end_r: np.ndarray
    axis_point: np.ndarray
    axis_direction: np.ndarray

    @property
    def n_joints(self) -> int:
        return self.n_pieces - 1

    @property
    def length(self) -> float:
        """Straight centre-line length B_0 to B_{n-1} [m]."""
        return self.n_joints * self.piece_length

    @cached_property
    def chain(self) -> kernels.Chain:
        """The guide as the kernels take it (built once; Newton's length scale is
        :attr:`length`)."""
        def array(value):
            return np.ascontiguousarray(value, dtype=float)
        return kernels.Chain(
            start_R=array(self.start_R), start_r=array(self.start_r),
            end_R=array(self.end_R), end_r=array(self.end_r),
            axis_point=array(self.axis_point), axis_direction=array(self.axis_direction),
            stiffness=array(self.stiffness), lower=array(self.lower), upper=array(self.upper),
            piece_length=float(self.piece_length), length_scale=float(self.length))

    def targets(self, angles_rad):
        """Target frames (A, 3, 3) and centres (A, 3) [m] of B_{n-1} at ``angles_rad``."""
        angles = np.ascontiguousarray(np.atleast_1d(angles_rad), dtype=float)
        target_R = np.empty((angles.size, 3, 3))
        target_r = np.empty((angles.size, 3))
        kernels.targets_batch(self.chain, angles, target_R, target_r)
        return target_R, target_r


def guide_problem(guide, axis) -> GuideProblem:
    """Build a :class:`GuideProblem` from a config guide and the axis it moves about.

    Parameters
    ----------
    guide : feedload.config.Guide
    axis : feedload.config.Axis
        Train axis for a guide that moves with train, elevation axis otherwise.
    """
    s = guide.stiffness
    stiffness = np.array([s.bend_y, s.bend_x, s.twist, s.axial], dtype=float)
    lower = np.full(4, -np.inf)
    upper = np.full(4, np.inf)
    limits = guide.limits
    if limits is not None:
        for index, value in ((0, limits.bend_y), (1, limits.bend_x), (2, limits.twist)):
            if value is not None:
                lower[index], upper[index] = -np.radians(value), np.radians(value)
        if limits.axial is not None:
            lower[3], upper[3] = limits.axial
    return GuideProblem(
        name=guide.name, n_pieces=int(guide.pieces), piece_length=float(guide.piece_length),
        stiffness=stiffness, lower=lower, upper=upper,
        start_R=np.ascontiguousarray(guide.start.frame, dtype=float),
        start_r=np.asarray(guide.start.position, dtype=float).copy(),
        end_R=np.ascontiguousarray(guide.end.frame, dtype=float),
        end_r=np.asarray(guide.end.position, dtype=float).copy(),
        axis_point=np.asarray(axis.point, dtype=float).copy(),
        axis_direction=np.asarray(axis.direction, dtype=float).copy(),
    )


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
        and ``message`` (derived, so that stored solves need no new field)."""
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


def wrench_seeds(problem: GuideProblem, count: int) -> np.ndarray:
    """Deterministic start wrenches (count, 6), force [N] then moment [N m].

    Two families of scales, alternating, each spread over a factor of 3 either way:
    from the guide's bending rigidity EI = k l and length L (moments ~ 4 EI / L, forces ~
    20 EI / L^2, the order of the clamped buckling load; these stay put as the pieces are
    refined), and from the joints (moments that bend each joint by 0.1 rad, forces that
    give that moment over half the length). The first start is the zero wrench; row i is
    the same for any ``count``.
    """
    rng = np.random.default_rng(SEED)
    k_mean = float(np.mean(problem.stiffness[:3]))
    rigidity = k_mean * problem.piece_length
    scales = np.array([
        [20.0 * rigidity / problem.length**2, 4.0 * rigidity / problem.length],
        [0.2 * k_mean / problem.length, 0.1 * k_mean],
    ])
    rows = np.arange(count)
    family = scales[rows % 2]                                     # (count, 2)
    spread = np.array([1.0, 3.0, 1.0 / 3.0])[(rows // 2) % 3][:, None]
    draws = rng.normal(0.0, 1.0, (count, 6))
    seeds = draws * np.repeat(family, 3, axis=1) * spread
    seeds[:1] = 0.0
    return seeds


#: reflection of a wrench (force, moment) through the ship's xz-plane (y -> -y); the
#: moment is an axial vector
MIRROR_WRENCH = np.array([1.0, -1.0, 1.0, -1.0, 1.0, -1.0])


def mirrored_seeds(problem: GuideProblem, count: int) -> np.ndarray:
    """``count`` start wrenches closed under the reflection y -> -y: the first half of
    :func:`wrench_seeds` and their mirror images. Mounts are often symmetric about the
    ship's xz-plane (the example is); Newton from mirrored starts then finds the mirror
    image of every branch at the mirrored angle, so branches and folds pair up."""
    half = wrench_seeds(problem, (count + 1) // 2)
    return np.concatenate([half, half[1:] * MIRROR_WRENCH])[:count]


def same_shape(q_a, q_b, tolerance=SAME_MINIMUM_TOL) -> bool:
    """Whether two joint arrays (n-1, 4) are one shape: no coordinate differs by more
    than ``tolerance`` [rad] or [m]."""
    return bool(np.abs(q_a - q_b).max() <= tolerance)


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
    reason: int             #: how it ended: kernels.WALK_DONE, WALK_FOLD or WALK_UNSTABLE
    end_wrench: np.ndarray  #: (6,) wrench where it ended, force [N] then moment [N m]
    end_joints: np.ndarray  #: (n-1, 4) joints where it ended [rad] and [m]

    @property
    def reached(self) -> Minimum | None:
        """The minimum at the last grid point reached (None: not one step was made)."""
        return self.minima[-1] if self.minima else None


class _Search(NamedTuple):
    """What one guide's search shares between its stages (see :func:`solve_branches`)."""

    problem: GuideProblem
    options: SolverOptions
    grid: np.ndarray             #: every angle searched, ascending [rad]
    requested: np.ndarray        #: the angles asked for [deg]
    nodes: _Nodes                #: minima per grid point, linked into branches
    ends: list                   #: WalkEnd of every walk that ended before its goal
    step: float                  #: largest joint step of a continuation step [rad]
    workers: object     # int or map-like callable (see solve_branches)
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
    reason: int             #: kernels.WALK_FOLD or WALK_UNSTABLE
    wrench: np.ndarray      #: (6,) wrench there, force [N] then moment [N m]
    joints: np.ndarray      #: (n-1, 4) joints there [rad] and [m]
    node: tuple             #: node (grid index, minimum number) of the last point


class RefinedEnd(NamedTuple):
    """A walk's end walked on over the fine sub-grid (:func:`_refine_walk_end`)."""

    angle_rad: float          #: angle where the fine walk ended [rad]
    wrench: np.ndarray        #: (6,) wrench there, force [N] then moment [N m]
    joints: np.ndarray        #: (n-1, 4) joints there [rad] and [m]
    reached: Minimum | None   #: the minimum at the goal: the branch goes on, no fold
    stalled: bool             #: ended without a snap or a loss of stability
    snap: object = None       #: the DescentResult past a snap, where the guide lands


class FoldEnd(NamedTuple):
    """A walk's end that is a fold inside the requested range (:func:`_fold_ends`)."""

    angle_deg: float        #: fold angle [deg], to within FOLD_RESOLUTION_DEG
    branch_id: int          #: the branch that ends [-]
    direction: int          #: +1 when it ends moving to larger angles, -1 to smaller
    wrench: np.ndarray      #: (6,) wrench of the fold shape, force [N], moment [N m]
    joints: np.ndarray      #: (n-1, 4) the fold shape [rad] and [m]
    beyond: int             #: grid index of the first grid angle past the fold [-]
    node: tuple             #: node (grid index, minimum number) the branch ends at
    stalled: bool           #: no snap seen: the continuation stalls (not followed on)
    snap: object = None     #: the descent past it, when the fine walk made it (RefinedEnd)

    @property
    def key(self) -> tuple:
        """What identifies a fold between the rounds of :func:`_follow_folds` and in
        :func:`_fold_records`: the node its branch ends at, not the branch's number (the
        numbers change as rounds link branches, and a fold keyed by one was descended
        from again)."""
        return (self.node, self.direction, round(self.angle_deg, 6))


def _certificates(problem, q, lam, index, target_R, target_r):
    """A Certificate per equilibrium of (B, n-1, 4), (B, 6) whose targets are
    ``target_R[index]``, ``target_r[index]``, and the piece frames (B, n, 3, 3) and
    centres (B, n, 3) [m] computed on the way."""
    rows = np.empty((index.size, kernels.CERT_SIZE))
    frames = np.empty((index.size, problem.n_pieces, 3, 3))
    centres = np.empty((index.size, problem.n_pieces, 3))
    kernels.certify_batch(problem.chain, q, lam, index, target_R, target_r, rows, frames,
                          centres)
    return kernels.Certificate.from_rows(rows), frames, centres


def _certificate(problem, angle, lam, q):
    """The full certificate of one equilibrium at ``angle`` [rad] (a batch of one: a
    process then loads one certificate kernel, not two)."""
    target_R, target_r = problem.targets([angle])
    one = np.ascontiguousarray  # the layout the kernel is compiled for
    certificates, _, _ = _certificates(problem, one(q, dtype=float)[None],
                                       one(lam, dtype=float)[None], np.zeros(1, dtype=np.int64),
                                       target_R, target_r)
    return certificates[0]


def _anchor_search(problem, angle, seeds, max_iterations) -> list[SearchHit]:
    """Distinct stable minima at one angle from all ``seeds``.

    Returns a SearchHit per minimum, lowest energy first, with how many of the starts
    converged to it (``direct_starts``; ``coarse_starts`` 0).
    """
    target_R, target_r = problem.targets([angle])
    count = seeds.shape[0]
    lam = np.empty_like(seeds)
    q = np.empty((count, problem.n_joints, 4))
    status = np.empty(count, dtype=np.int64)
    iterations = np.empty(count, dtype=np.int64)
    index = np.zeros(count, dtype=np.int64)
    kernels.newton_batch(problem.chain, seeds, index, target_R, target_r, max_iterations, lam,
                          q, status, iterations)
    # certify each distinct equilibrium once: many starts reach the same one
    unique, hits = [], []
    for b in np.flatnonzero(status == kernels.CONVERGED):
        for k, u in enumerate(unique):
            if kernels.same_shape(q[b], q[u], SAME_MINIMUM_TOL):
                hits[k] += 1
                break
        else:
            unique.append(b)
            hits.append(1)
    unique = np.array(unique, dtype=np.int64)
    certificates, _, _ = _certificates(problem, q[unique], lam[unique], index[unique],
                                       target_R, target_r)
    found = [SearchHit(minimum=Minimum(cert.energy_J, lam[b].copy(), q[b].copy(),
                                       int(iterations[b])),
                       direct_starts=hits[k], coarse_starts=0)
             for k, (b, cert) in enumerate(zip(unique, certificates)) if cert.is_minimum]
    found.sort(key=lambda hit: hit.minimum.energy_J)
    return found


def _certified_minimum(problem, angle, lam, q, iterations) -> Minimum | None:
    """The Minimum when (lam, q) is a certified minimum at ``angle``, else None."""
    cert = _certificate(problem, angle, lam, q)
    if cert.is_minimum and cert.holds_pose(CERTIFIED_POSE_TOL):
        return Minimum(cert.energy_J, lam, q, int(iterations))
    return None


def _anchor_minima(problem, angle, seeds, options) -> list[SearchHit]:
    """Union of the direct multi-start and the coarse-twin searches at one anchor.

    Returns a SearchHit per distinct minimum, lowest energy first: how many direct starts
    reached it and how many coarse-twin starts reached a twin minimum that continuation in
    resolution carried to it.
    """
    found = _anchor_search(problem, angle, seeds, options.anchor_iterations)
    minima = [hit.minimum for hit in found]
    direct = [hit.direct_starts for hit in found]
    coarse = [0] * len(found)

    def known(q, hits):
        for k, minimum in enumerate(minima):
            if kernels.same_shape(q, minimum.joints, SAME_MINIMUM_TOL):
                coarse[k] += hits
                return True
        return False

    for n_joints in resolution.twin_joint_counts(problem, options):
        twin = resolution.coarse_twin(problem, n_joints)
        for twin_hit in _anchor_search(twin, angle, mirrored_seeds(twin, options.coarse_seeds),
                                       options.anchor_iterations):
            carried = resolution.carry(problem, n_joints, angle, twin_hit.minimum.wrench,
                                       options)
            if carried is None:
                continue
            if known(carried.joints, twin_hit.direct_starts):
                continue  # certified once: many twin minima carry onto the same one
            minimum = _certified_minimum(problem, angle, carried.wrench, carried.joints,
                                         carried.iterations)
            if minimum is not None:
                minima.append(minimum)
                direct.append(0)
                coarse.append(twin_hit.direct_starts)
    hits = [SearchHit(minimum=minimum, direct_starts=d, coarse_starts=c)
            for minimum, d, c in zip(minima, direct, coarse)]
    hits.sort(key=lambda hit: hit.minimum.energy_J)
    return hits


def _distinct(found):
    """Drop repeats (same joint coordinates), keep the lowest energy first."""
    found = sorted(found, key=lambda minimum: minimum.energy_J)
    kept = []
    for minimum in found:
        if not any(same_shape(minimum.joints, other.joints) for other in kept):
            kept.append(minimum)
    return kept


def _walk(problem, angles_rad, begin, stop, lam, q, max_joint_step_rad,
          options=None, last_only=False) -> WalkResult:
    """One continuation walk from ``angles_rad[begin]`` towards ``angles_rad[stop]``;
    ``last_only``: keep only the last point reached in ``indices`` and ``minima``."""
    options = DEFAULT_OPTIONS if options is None else options
    first = min(begin, stop)  # the kernel gets the walk's part of the grid only
    angles_rad = angles_rad[first:max(begin, stop) + 1]
    begin, stop = begin - first, stop - first
    W = angles_rad.size
    out = kernels.WalkOutput(
        lam=np.zeros((W, 6)), q=np.zeros((W, problem.n_joints, 4)),
        cert=np.zeros((W, kernels.CERT_SIZE)), iterations=np.zeros(W, dtype=np.int64),
        valid=np.zeros(W, dtype=np.bool_), end=np.zeros(2), end_lam=np.zeros(6),
        end_q=np.zeros((problem.n_joints, 4)))
    settings = kernels.WalkSettings(max_joint_step=float(max_joint_step_rad),
                                     max_halvings=int(options.walk_halvings),
                                     max_iterations=int(options.walk_iterations))
    last = kernels.walk(problem.chain, settings, lam, q, angles_rad, begin, stop, out)
    order = np.flatnonzero(out.valid)
    if stop < begin:
        order = order[::-1]  # in walk order
    if last_only:
        order = order[-1:]
    minima = [Minimum(energy, out.lam[i].copy(), out.q[i].copy(), iterations)
              for i, energy, iterations in zip(order, out.cert[order, kernels.CERT_ENERGY].tolist(),
                                               out.iterations[order].tolist())]
    return WalkResult(last + first, (order + first).tolist(), minima, float(out.end[0]),
                      int(out.end[1]), out.end_lam, out.end_q)


def _call(task):
    return task()


def _run(tasks, workers, report=None):
    """Run independent tasks, in order: in threads when ``workers`` is an int (the kernels
    release the GIL), or through ``workers(function, tasks)`` when it is a map-like
    callable, as scipy.optimize's ``workers``.

    The threads are a ``concurrent.futures`` pool: a joblib ``Parallel`` call costs about
    12 ms to set up, and a point makes some 30 of these calls.

    ``report(done, total)`` is called as each task finishes (for a progress bar).
    """
    if report is not None:
        lock = threading.Lock()
        done = [0]

        def counted(task):
            def run():
                result = task()
                with lock:
                    done[0] += 1
                    report(done[0], len(tasks))
                return result
            return run

        tasks = [counted(task) for task in tasks]
    if callable(workers):
        kernels.walk, descent.descend  # noqa: B018 - lazy modules: load them before the threads
        return list(workers(_call, tasks))
    if workers == 1 or len(tasks) <= 1:
        return [task() for task in tasks]
    threads = min(thread_count(workers), len(tasks))
    if threads == 1:
        return [task() for task in tasks]
    from concurrent.futures import ThreadPoolExecutor
    kernels.walk, descent.descend  # noqa: B018 - lazy modules: load them before the threads
    with ThreadPoolExecutor(max_workers=threads) as pool:
        return list(pool.map(_call, tasks))


def anchor_angles(angles_deg, spacing_deg):
    """Anchor lattice [deg]: multiples of ``spacing_deg`` covering the range, plus both ends.

    The lattice reaches one multiple beyond each end, so that even a single angle is
    approached by continuation from both sides.
    """
    lo, hi = float(np.min(angles_deg)), float(np.max(angles_deg))
    first = np.floor(lo / spacing_deg - 1e-9)   # strictly below lo, even when lo is on it
    lattice = spacing_deg * np.arange(first, np.ceil(hi / spacing_deg + 1e-9) + 1)
    return np.unique(np.round(np.concatenate([[lo, hi], lattice]), 10))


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


#: a lowest minimum reached by fewer independent starts than this (direct and coarse-twin
#: starts together) is reported as weakly supported (search_weak). That only one of the two
#: searches reached it is reported apart (search_agree): on a finely divided guide the
#: direct search is expected to miss branches that the coarse twins reach many times over.
WEAK_SUPPORT = 3

#: half-width [deg] of the range searched around a narrow request (see solve_branches)
DEFAULT_SEARCH_HALF_WIDTH_DEG = 180.0

#: folds are located to this [deg] (the walk halves its step to far below it)
FOLD_RESOLUTION_DEG = 0.005


class _Nodes:
    """Distinct minima per grid point and the continuation links between them.

    ``stiffness_sum``: the sum of every coordinate's stiffness, K. Two shapes within
    SAME_MINIMUM_TOL of each other have energies within 0.5 tol (S_a + S_b), S = sum k |q|
    <= sqrt(2 K E) (Cauchy-Schwarz): minima whose energies differ by more are told apart
    without comparing their joints.
    """

    def __init__(self, size, stiffness_sum):
        self.minima = [[] for _ in range(size)]   # Minimum per grid point
        self.energies = [[] for _ in range(size)]  # (E, sqrt(E)) of each, for the energy test
        self.parent = {}
        self.slack = 0.5 * SAME_MINIMUM_TOL * float(np.sqrt(2.0 * stiffness_sum))

    def node(self, index, minimum: Minimum):
        """The node (grid index, number) of ``minimum``, added when it is new there."""
        energy = minimum.energy_J
        root = math.sqrt(max(energy, 0.0))
        slack, joints = self.slack, minimum.joints
        minima = self.minima[index]
        for k, (other_energy, other_root) in enumerate(self.energies[index]):
            # energies too far apart for the joints to be within the tolerance (the 1e-12
            # relative is the energies' own round-off)
            if abs(energy - other_energy) > slack * (root + other_root) \
                    + 1e-12 * (abs(energy) + abs(other_energy)):
                continue
            if kernels.same_shape(joints, minima[k].joints, SAME_MINIMUM_TOL):
                return (index, k)
        self.energies[index].append((energy, root))
        minima.append(minimum)
        key = (index, len(minima) - 1)
        self.parent[key] = key
        return key

    def find(self, key):
        while self.parent[key] != key:
            self.parent[key] = self.parent[self.parent[key]]
            key = self.parent[key]
        return key

    def link(self, a, b):
        ra, rb = self.find(a), self.find(b)
        if ra != rb:
            self.parent[max(ra, rb)] = min(ra, rb)

    def branch_ids(self):
        """Branch id per node: components ordered by first grid index, then energy."""
        roots, first = {}, {}
        parent = self.parent
        for key in sorted(parent):
            # a node's parent never comes after it (link hangs the later root under the
            # earlier one), so in key order the parent's root is already known
            up = parent[key]
            root = roots[key] = key if up == key else roots[up]
            if root not in first:
                first[root] = (key[0], self.minima[key[0]][key[1]].energy_J)
        number = {root: i for i, root in enumerate(sorted(first, key=first.get))}
        return {key: number[roots[key]] for key in self.parent}


def solve_guide(problem: GuideProblem, angles_deg, **options) -> list[GuideSolution]:
    """Lowest certified minimum of a guide at each angle (see :func:`solve_branches`).

    Returns
    -------
    list of GuideSolution, one per entry of ``angles_deg``, in order.
    """
    return solve_branches(problem, angles_deg, folds=False, **options).solutions


def _set_support(solution, counts, coarse_searched):
    """Fill in how well the search supports ``solution`` (see :data:`WEAK_SUPPORT`)."""
    direct, coarse = counts
    solution.search_support = int(direct + coarse)
    solution.search_agree = bool(direct > 0 and coarse > 0) if coarse_searched else None
    solution.search_weak = bool(solution.search_support < WEAK_SUPPORT)


def solve_branches(problem: GuideProblem, angles_deg, *, options: SolverOptions | None = None,
                   workers: int = 1, progress=None, folds: bool = True,
                   search_range_deg=None, **changes) -> GuideBranches:
    """Every minimum a guide has at each angle, its branches and folds, and the lowest.

    The stages: :func:`_multi_start` at the anchors, :func:`_continue` along the angle
    axis, :func:`_stops_last_resort` (guides with stops), :func:`_follow_folds`, then
    :func:`_certify` and :func:`_fold_records`.

    Parameters
    ----------
    problem : GuideProblem
    angles_deg : array_like
        Guide angles [deg] (train for a guide that moves with train, else elevation).
    options : SolverOptions or mapping or None
        The solver's knobs (None: the defaults, :class:`feedload.solver.options.SolverOptions`).
    workers : int or map-like callable
        Threads (-1: every core), or a callable ``workers(function, iterable)`` that maps
        like the built-in ``map``, e.g. ``concurrent.futures.ThreadPoolExecutor().map``.
        The work items are closures over the compiled kernels, so the map must run them in
        this process (threads, not processes). The result does not depend on it.
        Threads; the result does not depend on it.
    progress : callable(stage, done, total) or None
        Called as each work item of a stage ('multi-start', 'continuation', 'folds',
        'certificates') finishes.
    folds : bool
        Locate folds and the minimum the guide lands on past each (costs one descent
        per fold).
    search_range_deg : (float, float) or None
        Range [deg] over which to search and continue minima even where no answer is
        requested: a single angle is then solved as robustly as within a sweep of that
        range (minima found anywhere in it are followed to the angle). None: the requested
        range, widened to DEFAULT_SEARCH_HALF_WIDTH_DEG either side of its centre when it is
        narrower than that.
    **changes
        Single options replacing those of ``options`` (e.g. ``seeds=192``); a name that is
        no option raises :class:`feedload.solver.options.SolverOptionError`.

    Returns
    -------
    GuideBranches
    """
    options = resolve_options(options, **changes)
    requested = np.round(np.asarray(angles_deg, dtype=float).ravel(), 10)
    refused = reach_refusals(problem, requested)
    if refused and len(refused) == requested.size:
        return GuideBranches(
            solutions=[GuideSolution(angle_deg=float(a), success=False, message=refused[a])
                       for a in requested], minima=[[] for _ in requested], folds=[])
    if search_range_deg is None and np.ptp(requested) < 2 * DEFAULT_SEARCH_HALF_WIDTH_DEG:
        centre = 0.5 * (requested.min() + requested.max())
        search_range_deg = (centre - DEFAULT_SEARCH_HALF_WIDTH_DEG,
                            centre + DEFAULT_SEARCH_HALF_WIDTH_DEG)
    span = requested if search_range_deg is None else np.concatenate(
        [requested, np.asarray(search_range_deg, dtype=float)])
    anchors = anchor_angles(span, options.anchor_spacing_deg)
    grid_deg = np.unique(np.concatenate([requested, anchors]))
    anchor_index = np.searchsorted(grid_deg, anchors)
    search = _Search(problem, options, np.radians(grid_deg), requested,
                     _Nodes(grid_deg.size, problem.n_joints * float(np.sum(problem.stiffness))),
                     [], np.radians(options.max_joint_step_deg), workers, progress)

    searched = _multi_start(search, anchor_index)
    support, tasks = _seed_branches(search, anchor_index, searched)
    _continue(search, tasks, anchor_index, [[hit.minimum for hit in found]
                                            for found in searched])
    stop_messages = {}
    if np.isfinite(problem.lower).any() or np.isfinite(problem.upper).any():
        stop_messages = _stops_last_resort(search, lookup_index(grid_deg), refused)
    landings, refined = _follow_folds(search) if folds else ({}, {})
    branch_of = search.nodes.branch_ids()
    solutions, all_minima = _certify(search, lookup_index(grid_deg), branch_of, support,
                                     refused, stop_messages)
    fold_list = _fold_records(search, branch_of, landings, refined) if folds else []
    return pieces.with_shapes(problem, GuideBranches(solutions=solutions, minima=all_minima,
                                                     folds=fold_list))


def _multi_start(search: _Search, anchor_index) -> list[list[SearchHit]]:
    """Stage 1: the multi-start search (direct and coarse twins) at every anchor, one work
    item per anchor. Returns the SearchHits per anchor, lowest energy first.

    The end turns about the guide's axis, so anchors a whole turn apart (a range of 360 deg
    and more: -180 and 180, -210 and 150) have one end pose and one set of minima: the
    search runs at the first of them, and the others re-converge its minima at their own
    angle (:func:`_turned_hits`).
    """
    grid, options, problem = search.grid, search.options, search.problem
    start_wrenches = wrench_seeds(problem, options.seeds)
    turn = np.round(np.mod(np.round(np.degrees(grid[anchor_index]), 6), 360.0), 6)
    first = {}
    for position, attitude in enumerate(turn):
        first.setdefault(attitude, position)
    searched = sorted(first.values())
    found = dict(zip(searched, _run(
        [(lambda a=anchor_index[p]: _anchor_minima(problem, grid[a], start_wrenches, options))
         for p in searched], search.workers, search.reporter("multi-start"))))
    out = []
    for position, a in enumerate(anchor_index):
        source = first[turn[position]]
        hits = found[source] if source == position else _turned_hits(
            problem, grid[a], found[source], options)
        if hits is None:  # a minimum did not re-converge there: search this anchor too
            hits = _anchor_minima(problem, grid[a], start_wrenches, options)
        out.append(hits)
    return out


def _turned_hits(problem, angle, hits, options) -> list[SearchHit] | None:
    """The SearchHits of an anchor a whole turn from ``angle`` [rad], re-converged at
    ``angle`` by Newton from each minimum's wrench (the end pose is the same to
    round-off), with the same start counts; None when one does not re-converge to a
    certified minimum of the same shape."""
    target_R, target_r = problem.targets([angle])
    moved = []
    for hit in hits:
        status, _, lam, q = kernels.newton(problem.chain, problem.n_joints, hit.minimum.wrench,
                                           target_R[0], target_r[0], options.anchor_iterations)
        minimum = None if status != kernels.CONVERGED else _certified_minimum(
            problem, angle, lam, q, hit.minimum.iterations)
        if minimum is None or not kernels.same_shape(q, hit.minimum.joints,
                                                     SAME_MINIMUM_TOL):
            return None
        moved.append(hit._replace(minimum=minimum))
    return moved


def _seed_branches(search: _Search, anchor_index, searched):
    """Put every anchor minimum into the nodes and plan its walks to both neighbouring
    anchors.

    Returns ({anchor node: (direct starts, coarse-twin starts) that reached it}, the
    WalkTasks).
    """
    support = {}
    tasks = []
    for position, (a, found) in enumerate(zip(anchor_index, searched)):
        for hit in found:
            key = search.nodes.node(a, hit.minimum)
            old_direct, old_coarse = support.get(key, (0, 0))
            support[key] = (old_direct + hit.direct_starts, old_coarse + hit.coarse_starts)
            if position > 0:
                tasks.append(WalkTask(a, anchor_index[position - 1], hit.minimum))
            if position < len(anchor_index) - 1:
                tasks.append(WalkTask(a, anchor_index[position + 1], hit.minimum))
    return support, tasks


def _continue(search: _Search, tasks, anchor_index=None, anchor_minima=None):
    """Stage 2: make the walks of ``tasks`` (one work item each) and link what they reach.

    Every walk that ends before its goal is recorded in ``search.ends``. With
    ``anchor_index`` and ``anchor_minima`` (the minima of each anchor's own search), a
    walk that arrives at an anchor where that search did not find its branch walks on to
    the next anchor, and so on until no walk arrives with a new branch.
    """
    nodes = search.nodes
    while tasks:
        results = _walks(search, tasks)
        arrivals = []
        for task, walked in zip(tasks, results):
            if walked is None:
                continue  # it would only have retraced an ascending walk
            previous = nodes.node(task.begin, task.start)
            for i, minimum in zip(walked.indices, walked.minima):
                key = nodes.node(i, minimum)
                nodes.link(previous, key)
                previous = key
            direction = 1 if task.stop > task.begin else -1
            if walked.reason != kernels.WALK_DONE:
                search.ends.append(WalkEnd(walked.last, direction, walked.end_angle_rad,
                                           walked.reason, walked.end_wrench,
                                           walked.end_joints, previous))
            if anchor_index is not None and walked.last == task.stop and walked.minima:
                arrivals.append((task.stop, direction, walked.reached))
        tasks = []
        for stop, direction, minimum in arrivals:
            own = anchor_minima[int(np.searchsorted(anchor_index, stop))]
            if any(kernels.same_shape(minimum.joints, other.joints, SAME_MINIMUM_TOL)
                   for other in own):
                continue  # the anchor's own search has this branch and walks it on
            position = int(np.searchsorted(anchor_index, stop)) + direction
            if 0 <= position < len(anchor_index):
                tasks.append(WalkTask(stop, anchor_index[position], minimum))


def _walks(search: _Search, tasks) -> list:
    """The WalkResult of every task, or None for a walk left out as a retrace.

    Ascending walks go first. A descending walk that starts from the minimum at which an
    ascending walk over the same stretch arrived would follow that branch back over the
    same points (continuation from a minimum is unique while the branch stays stable), so
    it is left out: between two anchors that both found a branch, the branch is walked
    once, not twice.
    """
    problem, grid = search.problem, search.grid

    def run(indices):
        return _run([(lambda t=tasks[k]: _walk(problem, grid, t.begin, t.stop, t.start.wrench,
                                               t.start.joints, search.step, search.options))
                     for k in indices], search.workers, search.reporter("continuation"))

    results = [None] * len(tasks)
    ascending = [k for k, t in enumerate(tasks) if t.stop > t.begin]
    arrived = {}
    for k, walked in zip(ascending, run(ascending)):
        results[k] = walked
        task = tasks[k]
        if walked.last == task.stop and walked.reason == kernels.WALK_DONE and walked.minima:
            arrived.setdefault((task.stop, task.begin), []).append(walked.reached.joints)
    descending = [k for k, t in enumerate(tasks) if t.stop <= t.begin and not any(
        kernels.same_shape(t.start.joints, joints, SAME_MINIMUM_TOL)
        for joints in arrived.get((t.begin, t.stop), ()))]
    for k, walked in zip(descending, run(descending)):
        results[k] = walked
    return results


def _follow_folds(search: _Search):
    """Stage 3: locate the folds, descend to where the guide lands past each, and follow
    landings and stalled walks that no branch holds yet, for up to ``fold_rounds`` rounds.

    Returns ({FoldEnd.key: (DescentResult, Minimum past the fold or None)}, the walk-end
    refinements {walk end key: RefinedEnd}) for :func:`_fold_records`.
    """
    grid, nodes = search.grid, search.nodes
    landings, refined = {}, {}
    for _ in range(search.options.fold_rounds):
        branch_of = nodes.branch_ids()
        tasks, continued = [], []
        fold_ends = _fold_ends(search, branch_of, continued, refined)
        for node, beyond, direction, minimum in continued:
            # a stalled walk, not a fold: join the branch past it and walk it on
            nodes.link(node, nodes.node(beyond, minimum))
            tasks.append(WalkTask(beyond, grid.size - 1 if direction > 0 else 0, minimum))
        missing = [fold for fold in fold_ends if fold.key not in landings]
        for fold, result in zip(missing, _run(
                [(lambda f=fold: _landing(search, f)) for fold in missing],
                search.workers, search.reporter("folds"))):
            landings[fold.key] = result
        for fold in fold_ends:
            _, minimum = landings[fold.key]
            if minimum is not None and not any(
                    same_shape(minimum.joints, other.joints, LANDED_TOL)
                    for other in nodes.minima[fold.beyond]):
                # a minimum no branch holds: follow it across the whole grid
                tasks += [WalkTask(fold.beyond, 0, minimum),
                          WalkTask(fold.beyond, grid.size - 1, minimum)]
        if not tasks:
            break
        _continue(search, tasks)
    return landings, refined


def _certify(search: _Search, lookup, branch_of, support, refused, stop_messages):
    """Stage 4: the full certificate of every minimum at every requested angle (in
    ``certificate_chunks`` work items), its search support, and the lowest per angle.

    Returns (the lowest GuideSolution per requested angle, all minima per angle).
    """
    problem, nodes, requested = search.problem, search.nodes, search.requested
    branch_support = {}
    for key, (direct, coarse) in support.items():
        old_direct, old_coarse = branch_support.get(branch_of[key], (0, 0))
        branch_support[branch_of[key]] = (old_direct + direct, old_coarse + coarse)
    coarse_searched = bool(resolution.twin_joint_counts(problem, search.options))
    keyed = []
    for angle in requested:
        index = lookup[angle]
        energies = [energy for energy, _ in nodes.energies[index]]  # the minima's energy_J
        keyed.append([(index, k) for k in sorted(range(len(energies)),
                                                 key=energies.__getitem__)])
    chunks = np.array_split(np.arange(len(requested)),
                            max(1, min(len(requested), search.options.certificate_chunks)))
    certified = {}
    for chunk, result in zip(chunks, _run([
            (lambda c=c: _certified_chunk(problem, requested, c, keyed, nodes, branch_of))
            for c in chunks], search.workers, search.reporter("certificates"))):
        certified.update(zip(chunk, result))
    solutions, all_minima = [], []
    for position, angle in enumerate(requested):
        minima = _tie_break(problem, [m for m in certified[position] if m.success])
        _summarise_minima(minima)
        for m in minima:
            _set_support(m, branch_support.get(m.branch_id, (0, 0)), coarse_searched)
        all_minima.append(minima)
        if angle in refused:
            minima = []
            all_minima[-1] = minima
        solutions.append(minima[0] if minima else GuideSolution(
            angle_deg=float(angle), success=False,
            message=refused.get(angle) or _no_minimum_message(
                problem, search.options.seeds, angle, stop_messages.get(angle))))
    return solutions, all_minima


def _certified_chunk(problem, requested, chunk, keyed, nodes, branch_of):
    """The GuideSolutions of the minima ``keyed[a]`` at the requested angles ``a`` of
    ``chunk``: their certificates in one batch."""
    items = [(position, i, k) for position, a in enumerate(chunk) for i, k in keyed[a]]
    out = [[] for _ in chunk]
    if not items:
        return out
    target_R, target_r = problem.targets(np.radians(requested[chunk]))
    minima = [nodes.minima[i][k] for _, i, k in items]
    joints = np.array([m.joints for m in minima])
    certificates, frames, centres = _certificates(
        problem, joints, np.array([m.wrench for m in minima]),
        np.array([position for position, _, _ in items]), target_R, target_r)
    # an unlimited slide: pieces that stretch or shrink by more than 5 % are not guides
    unlimited = not np.isfinite(problem.upper[3]) or not np.isfinite(problem.lower[3])
    slides = (np.abs(joints[:, :, 3]).max(axis=1) if unlimited else np.zeros(len(items)))
    angles = requested[chunk].tolist()
    for (position, i, k), minimum, certificate, slide, f, c in zip(
            items, minima, certificates, slides.tolist(), frames, centres):
        solution = _full_solution(problem, angles[position], minimum, branch_of[(i, k)],
                                  certificate, slide)
        solution.frames, solution.centres = f, c  # as pieces.piece_frames computes them
        out[position].append(solution)
    return out


def _fold_records(search: _Search, branch_of, landings, refined) -> list[Fold]:
    """Stage 5: a :class:`Fold` per fold inside the requested range, with the branch the
    guide lands on, ordered by branch and angle."""
    problem, nodes = search.problem, search.nodes
    fold_list = []
    for fold in _fold_ends(search, branch_of, refined=refined):
        landing, minimum = landings[fold.key] if fold.key in landings else \
            _landing(search, fold)
        landed = None
        if minimum is not None:
            for kk, other in enumerate(nodes.minima[fold.beyond]):
                if same_shape(minimum.joints, other.joints, LANDED_TOL):
                    landed = branch_of[(fold.beyond, kk)]
        message = landing.message
        if landing.success and landed is None:
            message = "landed on a minimum that no branch of this run holds"
        before = landing.start_energy_J if np.isfinite(landing.start_energy_J) else \
            0.5 * float(np.sum(problem.stiffness * fold.joints**2))
        fold_list.append(Fold(fold.angle_deg, fold.direction, branch_of[fold.node], landed,
                              before, landing.energy_J, fold.joints,
                              landing.joints if landing.success else None, message,
                              fold.stalled))
    fold_list.sort(key=lambda f: (f.branch_id, f.angle_deg))
    return fold_list



#: with an unlimited axial slide, a stretch beyond this fraction of the guide's length is
#: taken as unphysical (guide pieces do not stretch 5 %)
UNLIMITED_SLIDE_FRACTION = 0.05


def available_length(problem: GuideProblem) -> tuple[float, str]:
    """Longest centre-to-centre reach of a guide [m] and what sets it."""
    slide = problem.upper[3]
    if np.isfinite(slide):
        return problem.length + problem.n_joints * slide, "straight length plus axial limit"
    return (problem.length * (1.0 + UNLIMITED_SLIDE_FRACTION),
            f"straight length plus {UNLIMITED_SLIDE_FRACTION:.0%} (unlimited slide)")


def reach_refusals(problem: GuideProblem, angles_deg) -> dict:
    """Angles [deg] whose target is farther than the guide can stretch: angle -> message."""
    angles = np.asarray(angles_deg, dtype=float)
    _, target_r = problem.targets(np.radians(angles))
    distance = np.linalg.norm(target_r - problem.start_r, axis=1)
    available, how = available_length(problem)
    return {float(a): (f"unreachable: the end is {d:.4f} m from the start, the guide reaches "
                       f"{available:.4f} m ({how})")
            for a, d in zip(angles, distance) if d > available}


def lookup_index(grid_deg):
    """Grid index of each grid angle [deg]."""
    return {value: i for i, value in enumerate(grid_deg)}


def _stops_last_resort(search: _Search, lookup, refused):
    """Requested angles of a guide with stops where no minimum was found: show them
    unreachable (smallest end-pose error inside the limits, bounded least squares), or
    solve them with a bounded solve warm-started from the nearest solved angle and follow
    what it finds across the grid. Returns {angle [deg]: message} for the angles left."""
    problem, grid, nodes = search.problem, search.grid, search.nodes
    messages = {}
    tried = set()
    while True:
        empty = [float(a) for a in search.requested if a not in refused and a not in tried
                 and not nodes.minima[lookup[a]]]
        if not empty:
            return messages
        angle = empty[0]
        tried.add(angle)
        index = lookup[angle]
        solved = [i for i in range(grid.size) if nodes.minima[i]]
        warm = [min(nodes.minima[i], key=lambda minimum: minimum.energy_J).joints
                for i in sorted(solved, key=lambda i: abs(i - index))[:2]]
        pos_err, rot_err, closest = bounded.closest_pose(problem, grid[index], warm)
        worst = max(pos_err, rot_err)
        found = []
        if worst <= bounded.UNREACHABLE_ERROR:
            for start in [closest] + warm:
                result = bounded.bounded_minimum(problem, grid[index], start)
                if result is not None:
                    minimum = _certified_minimum(problem, grid[index], result[0], result[1], 0)
                    if minimum is not None:
                        found.append(minimum)
        if found:
            for minimum in _distinct(found):
                nodes.node(index, minimum)
                _continue(search, [WalkTask(index, 0, minimum),
                                   WalkTask(index, grid.size - 1, minimum)])
            continue
        if worst > bounded.UNREACHABLE_ERROR:
            messages[angle] = (
                f"unreachable within joint limits: the closest end pose inside the limits "
                f"misses by {pos_err:.3g} m, {rot_err:.3g} rad (bounded least squares)")
        else:
            messages[angle] = (
                f"no certified minimum found inside the limits, although a configuration "
                f"inside them comes within {pos_err:.3g} m, {rot_err:.3g} rad of the end pose")


def _no_minimum_message(problem, seeds, angle_deg, stop_message=None):
    if np.isfinite(problem.lower).any() or np.isfinite(problem.upper).any():
        reason = ("no configuration inside the limits holds the end pose "
                  f"({seeds} starts per anchor and continuation)")
        if stop_message is not None:
            if not stop_message.startswith("unreachable"):
                return stop_message
            reason = stop_message.split(": ", 1)[1]
        # a joint turns by at most the sum of its three rotation limits
        per_joint = np.minimum(problem.upper[:3], -problem.lower[:3]).sum()
        target_R, _ = problem.targets([np.radians(angle_deg)])
        needed = float(np.linalg.norm(kernels.rotation_vector(
            np.ascontiguousarray(problem.start_R.T @ target_R[0]))))
        # the piece axis tilts by at most bend_x + bend_y per joint (twist does not tilt it)
        bend = np.minimum(problem.upper[:2], -problem.lower[:2]).sum()
        tilt = float(np.arccos(np.clip(problem.start_R[:, 2] @ target_R[0][:, 2], -1.0, 1.0)))
        if np.isfinite(bend) and problem.n_joints * bend < tilt:
            reason = (f"the bend limits (bend_x, bend_y) tilt the guide's axis by at most "
                      f"{np.degrees(problem.n_joints * bend):.3g} deg, the end needs "
                      f"{np.degrees(tilt):.3g} deg")
        elif np.isfinite(per_joint) and problem.n_joints * per_joint < needed:
            reason = (f"the rotation limits (bend_x, bend_y, twist) turn the guide by at most "
                      f"{np.degrees(problem.n_joints * per_joint):.3g} deg, the end needs "
                      f"{np.degrees(needed):.3g} deg")
        return f"unreachable within joint limits: {reason}"
    return f"no stable minimum found ({seeds} starts per anchor and continuation)"


def _full_solution(problem, angle_deg, minimum: Minimum, branch_id,
                   certificate: kernels.Certificate, largest_slide_m: float) -> GuideSolution:
    """A minimum with its full certificate, recomputed at ``angle_deg`` [deg] by
    :func:`_certified_chunk` (continuation points carry only part of one);
    ``largest_slide_m``: its largest |dz| [m] where the slide is unlimited, else 0."""
    lam, q = minimum.wrench, minimum.joints
    pos_err, rot_err = certificate.position_error_m, certificate.rotation_error_rad
    stable = certificate.is_minimum
    holds = certificate.holds_pose(CERTIFIED_POSE_TOL)
    message = ""
    physical = True
    if largest_slide_m > UNLIMITED_SLIDE_FRACTION * problem.piece_length:
        worst = int(np.argmax(np.abs(q[:, 3])))
        physical = False
        message = (f"unphysical: joint {worst + 1} slides {q[worst, 3]:.4g} m, more than "
                   f"{UNLIMITED_SLIDE_FRACTION:.0%} of the piece length (no axial limit)")
    if not holds:
        message = f"end pose misses by {pos_err:.3g} m, {rot_err:.3g} rad"
    elif not stable:
        message = "not a minimum (reduced Hessian not positive definite)"
    return GuideSolution(
        angle_deg=angle_deg, success=holds and stable and physical, message=message,
        energy_J=certificate.energy_J, joints=q, wrench=lam, position_error_m=pos_err,
        rotation_error_rad=rot_err, stationarity_residual=certificate.stationarity,
        stable=stable, converged=True, iterations=minimum.iterations, branch_id=branch_id,
        active_limits=(active_limits(problem, q, lam)
                       if certificate.n_active_limits > 0 else []))


#: minima whose energies agree to this (relative) are equally low: a mirror-image pair
TIE_RTOL = 1e-9


def _tie_break(problem, minima):
    """Among equally low minima put first the most curved one (sum of centre-circle
    curvatures, which the paper model's friction is proportional to): of shapes a guide is
    equally likely to take, report the one that loads the mechanism most."""
    if len(minima) < 2 or minima[1].energy_J > minima[0].energy_J * (1 + TIE_RTOL) + 1e-300:
        return minima
    from feedload.geometry import circle_curvature
    tied = [m for m in minima if m.energy_J <= minima[0].energy_J * (1 + TIE_RTOL) + 1e-300]

    def curvature(m):
        return float(np.sum(circle_curvature(pieces.piece_frames(problem, m.joints)[1])))

    tied.sort(key=curvature, reverse=True)
    return tied + minima[len(tied):]


def _summarise_minima(minima):
    """Give every minimum at one angle the count, the energies and the gap to the next."""
    energies = [m.energy_J for m in minima]
    for i, m in enumerate(minima):
        m.n_minima = len(minima)
        m.minima_J = list(energies)
        m.energy_gap_J = energies[i + 1] - energies[i] if i + 1 < len(energies) else None


def _fold_ends(search: _Search, branch_of, continued=None, refined=None) -> list[FoldEnd]:
    """Walk ends (``search.ends``) that are folds inside the requested range.

    Every end is walked again on a FOLD_RESOLUTION_DEG sub-grid to the next grid angle: a
    walk can stall where Newton's basin is small although the branch goes on. Such an end is
    no fold; when ``continued`` is a list it receives (node, grid index past the end,
    direction, Minimum there) to link. ``refined``: a dict that keeps each end's
    RefinedEnd between calls (it costs a fine walk, and a descent per stall); the ends
    not refined yet are refined as independent work items (``search.workers``).

    Returns a FoldEnd per fold; its ``stalled``: the walk could not be carried on, but no
    snap was seen either (the branch may go on; it is not followed further).
    """
    problem, grid, nodes = search.problem, search.grid, search.nodes
    lo, hi = float(search.requested.min()), float(search.requested.max())
    refined = {} if refined is None else refined
    candidates = []
    for end in search.ends:
        branch = branch_of[end.node]
        beyond = end.last + end.direction
        if not 0 <= beyond < grid.size or not lo <= np.degrees(grid[beyond]) <= hi:
            continue
        # a branch that goes on past this point (reached from the other side) has no fold
        if any(branch_of[(beyond, k)] == branch for k in range(len(nodes.minima[beyond]))):
            continue
        candidates.append((end, branch, beyond, (end.last, end.direction,
                                                 float(end.angle_rad), end.node)))
    missing = list({key: (end, beyond, key) for end, _, beyond, key in candidates
                    if key not in refined}.values())
    for (_, _, key), result in zip(missing, _run(
            [(lambda e=end, b=beyond: _refine_walk_end(
                problem, grid[e.last] if e.reason == kernels.WALK_UNSTABLE else e.angle_rad,
                grid[b], e.wrench, e.joints, search.step, search.options))
             for end, beyond, _ in missing], search.workers, search.reporter("folds"))):
        refined[key] = result
    found = []
    for end, branch, beyond, key in candidates:
        fine = refined[key]
        if fine.reached is not None:
            if continued is not None:
                continued.append((end.node, beyond, end.direction, fine.reached))
            continue
        angle_deg = float(np.degrees(fine.angle_rad))
        if not lo <= angle_deg <= hi:
            continue
        if any(f.branch_id == branch and f.direction == end.direction
               and abs(f.angle_deg - angle_deg) < 1e-3 for f in found):
            continue
        found.append(FoldEnd(angle_deg, branch, end.direction, fine.wrench, fine.joints,
                             beyond, end.node, fine.stalled, fine.snap))
    return found


#: a walk on from a fold or a stall takes FOLD_RESOLUTION_DEG steps over this span [deg],
#: then steps of at most FINE_WALK_STEP_DEG (a sweep's 1 deg grid, halved where needed)
FINE_WALK_SPAN_DEG = 1.0
FINE_WALK_STEP_DEG = 1.0


def _fine_grid(start, stop):
    """Angles [rad] from ``start`` to ``stop``, both included: FOLD_RESOLUTION_DEG apart
    over the first FINE_WALK_SPAN_DEG, then at most FINE_WALK_STEP_DEG apart (on a sparse
    grid the next grid angle can be tens of degrees away; a walk halves its steps where it
    needs to, and a stall there is refined on a fine grid again)."""
    span = abs(np.degrees(stop - start))
    near = min(span, FINE_WALK_SPAN_DEG)
    count = int(np.ceil(near / FOLD_RESOLUTION_DEG)) + 1
    direction = 1.0 if stop >= start else -1.0
    if span <= FINE_WALK_SPAN_DEG:
        return np.linspace(start, stop, max(count, 2))
    middle = start + direction * np.radians(near)
    rest = int(np.ceil((span - near) / FINE_WALK_STEP_DEG)) + 1
    return np.concatenate([np.linspace(start, middle, max(count, 2)),
                           np.linspace(middle, stop, max(rest, 2))[1:]])


def _past_fold(angle_deg, direction):
    """The angle [rad] FOLD_RESOLUTION_DEG past a walk's end at ``angle_deg`` [deg], where
    the guide is descended from (:func:`_refine_walk_end` and :func:`_landing` alike, so
    that a landing can reuse the refinement's descent)."""
    return float(np.radians(angle_deg + direction * FOLD_RESOLUTION_DEG))


def _refine_walk_end(problem, start, stop, lam, q, step, options=None) -> RefinedEnd:
    """Walk on from a walk's end at ``start`` to ``stop`` [rad] on the fine sub-grid.

    Newton's basin on the wrench can be so small that a walk stalls on a branch that goes
    on. Where the fine walk stalls, a descent FOLD_RESOLUTION_DEG further decides: a minimum
    within the walk's joint step of the stalled shape is the branch itself (the walk's own
    criterion), and the walk goes on from it; anything else is a fold.

    Returns a RefinedEnd: a ``reached`` minimum means that the branch reaches ``stop``,
    and the end was no fold; ``stalled`` that the walk ended without a snap or a loss of
    stability (the descent past it failed, or ``options.max_stalls`` were stepped over).
    """
    options = DEFAULT_OPTIONS if options is None else options
    direction = 1.0 if stop > start else -1.0
    for _ in range(options.max_stalls):
        fine = _fine_grid(start, stop)
        walked = _walk(problem, fine, 0, fine.size - 1, lam, q, step, options,
                       last_only=True)
        end = (walked.end_angle_rad, walked.end_wrench, walked.end_joints)
        if walked.last == fine.size - 1 and walked.reason == kernels.WALK_DONE \
                and walked.minima:
            return RefinedEnd(*end, walked.reached, False)
        past = _past_fold(float(np.degrees(walked.end_angle_rad)), direction)
        if walked.reason != kernels.WALK_FOLD or (past - stop) * direction >= 0:
            return RefinedEnd(*end, None, False)
        onward = descent.descend(problem, past, walked.end_joints, options=options)
        if not onward.success:
            return RefinedEnd(*end, None, True)
        if not same_shape(onward.joints, walked.end_joints, step):
            return RefinedEnd(*end, None, False, onward)   # a snap: a fold
        start, lam, q = past, onward.wrench, onward.joints
    return RefinedEnd(*end, None, True)


def _landing(search: _Search, fold: FoldEnd):
    """Descend from the fold shape just past the fold and follow the minimum reached to the
    next grid angle: (DescentResult, Minimum there or None).

    The descent starts from the fold shape carried onto the end pose at the landing angle,
    so that ``start_energy_J`` and ``energy_J`` are energies at one angle.
    """
    problem, options = search.problem, search.options
    angle_deg = fold.angle_deg
    past = _past_fold(angle_deg, fold.direction)
    if fold.snap is not None:
        landing = dataclasses.replace(fold.snap)  # the refinement made this very descent
    else:
        landing = descent.descend(problem, past, fold.joints, options=options)
    if fold.stalled:
        landing.success = False
        landing.message = (f"not a fold: the continuation stalls at {angle_deg:.3f} deg "
                           "(Newton on the end wrench fails there; no snap seen), the branch "
                           "is not followed further")
        return landing, None
    if not landing.success:
        landing.message = f"descent from the fold failed: {landing.message}"
        return landing, None
    path = _fine_grid(past, search.grid[fold.beyond])
    walked = _walk(problem, path, 0, path.size - 1, landing.wrench, landing.joints,
                   search.step, options, last_only=True)
    return landing, (walked.reached if walked.last == path.size - 1 else None)


def active_limits(problem: GuideProblem, joints, wrench):
    """Joint limits in contact: list of (joint number 1..n-1, coordinate, reaction [N m] or [N])."""
    forces = pieces.generalised_forces(problem, joints, wrench)
    out = []
    for j in range(joints.shape[0]):
        for c in range(4):
            value = joints[j, c]
            for bound in (problem.lower[c], problem.upper[c]):
                if np.isfinite(bound) and abs(value - bound) <= 1e-12 * max(1.0, abs(bound)):
                    reaction = forces[j, c] - problem.stiffness[c] * value
                    out.append((j + 1, COORDINATES[c], float(reaction)))
    return out
