"""Certified minimum-energy attitude of one guide (MODEL.md section 4).

The search for the lowest minimum at a set of angles has two parts:

1. *Multi-start at anchors.* At anchor angles (a fixed lattice, every
   ``anchor_spacing_deg``, plus the ends of the requested range) Newton on the end
   wrench starts from ``seeds`` deterministic pseudo-random wrenches. Every converged,
   stable solution is a minimum.
2. *Continuation.* Every minimum found is followed along the angle axis to the
   neighbouring anchors (:func:`feedload.shooting.walk`); a branch that arrives at an
   anchor where the multi-start did not find it walks on. Every grid angle then holds
   the distinct minima of all branches that reach it; the lowest is the answer.

Each work item (one anchor's starts, one walk) is independent of how the items are
shared out, so the result does not depend on ``n_jobs``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from joblib import Parallel, delayed

from . import shooting

# two minima are the same when no joint coordinate differs by more than this [rad] or [m]
SAME_MINIMUM_TOL = 1e-6
COORDINATES = ("theta", "psi", "phi", "dz")
SEED = 20261213


@dataclass(frozen=True)
class GuideProblem:
    """One guide, ready for the solver: all angles in radians, lengths in metres.

    Coordinate order in arrays of four is (theta, psi, phi, dz), stiffness
    (k_y, k_x, k_z, k_d) to match (MODEL.md section 4: k_y goes with theta, k_x with psi).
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

    def targets(self, angles_rad):
        """Target frames (A, 3, 3) and centres (A, 3) [m] of B_{n-1} at ``angles_rad``."""
        angles = np.ascontiguousarray(np.atleast_1d(angles_rad), dtype=float)
        target_R = np.empty((angles.size, 3, 3))
        target_r = np.empty((angles.size, 3))
        shooting.targets_batch(angles, self.axis_point, self.axis_direction, self.end_R,
                               self.end_r, target_R, target_r)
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
    message : str  Why not, when ``success`` is False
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

    The scale is what bends every joint by about 0.1 rad, spread over a factor of 3
    each way; the first start is the zero wrench.
    """
    rng = np.random.default_rng(SEED)
    moment_scale = 0.1 * float(np.mean(problem.stiffness[:3]))
    force_scale = moment_scale / (0.5 * problem.length)
    spread = np.array([1.0, 3.0, 1.0 / 3.0])[np.arange(count) % 3][:, None]
    seeds = np.hstack([rng.normal(0.0, force_scale, (count, 3)),
                       rng.normal(0.0, moment_scale, (count, 3))]) * spread
    seeds[0] = 0.0
    return seeds


def _anchor_search(problem, angle, seeds, max_iterations):
    """Distinct stable minima at one angle from all ``seeds``: list of (E, lam, q, cert, its)."""
    target_R, target_r = problem.targets([angle])
    count = seeds.shape[0]
    lam = np.empty_like(seeds)
    q = np.empty((count, problem.n_joints, 4))
    status = np.empty(count, dtype=np.int64)
    iterations = np.empty(count, dtype=np.int64)
    index = np.zeros(count, dtype=np.int64)
    shooting.newton_batch(seeds, index, problem.start_R, problem.start_r, target_R, target_r,
                          problem.stiffness, problem.lower, problem.upper, problem.piece_length,
                          problem.length, max_iterations, lam, q, status, iterations)
    ok = status == shooting.CONVERGED
    cert = np.empty((count, 8))
    shooting.certify_batch(q[ok], lam[ok], index[ok], problem.start_R, problem.start_r,
                           target_R, target_r, problem.stiffness, problem.lower, problem.upper,
                           problem.piece_length, cert[: ok.sum()])
    found = []
    for k, b in enumerate(np.flatnonzero(ok)):
        if cert[k, 4] > 0.5 and cert[k, 6] > 0.5:
            found.append((cert[k, 0], lam[b].copy(), q[b].copy(), cert[k].copy(), int(iterations[b])))
    return _distinct(found)


def _distinct(found):
    """Drop repeats (same joint coordinates), keep the lowest energy first."""
    found = sorted(found, key=lambda item: item[0])
    kept = []
    for item in found:
        if not any(np.abs(item[2] - other[2]).max() <= SAME_MINIMUM_TOL for other in kept):
            kept.append(item)
    return kept


def _walk(problem, angles_rad, begin, stop, lam, q, max_joint_step_rad):
    W = angles_rad.size
    out_lam = np.zeros((W, 6))
    out_q = np.zeros((W, problem.n_joints, 4))
    out_cert = np.zeros((W, 8))
    out_iterations = np.zeros(W, dtype=np.int64)
    out_valid = np.zeros(W, dtype=np.bool_)
    last = shooting.walk(lam, q, angles_rad, begin, stop, problem.axis_point,
                         problem.axis_direction, problem.end_R, problem.end_r, problem.start_R,
                         problem.start_r, problem.stiffness, problem.lower, problem.upper,
                         problem.piece_length, problem.length, max_joint_step_rad, 12,
                         out_lam, out_q, out_cert, out_iterations, out_valid)
    found = [(int(i), (out_cert[i, 0], out_lam[i].copy(), out_q[i].copy(), out_cert[i].copy(),
                       int(out_iterations[i])))
             for i in np.flatnonzero(out_valid)]
    return last, found


def _run(tasks, n_jobs):
    """Run independent tasks in joblib threads (the kernels release the GIL), in order."""
    if n_jobs == 1 or len(tasks) <= 1:
        return [task() for task in tasks]
    return Parallel(n_jobs=n_jobs, prefer="threads")(delayed(task)() for task in tasks)


def anchor_angles(angles_deg, spacing_deg):
    """Anchor lattice [deg]: multiples of ``spacing_deg`` covering the range, plus both ends.

    The lattice reaches one multiple beyond each end, so that even a single angle is
    approached by continuation from both sides.
    """
    lo, hi = float(np.min(angles_deg)), float(np.max(angles_deg))
    lattice = spacing_deg * np.arange(np.floor(lo / spacing_deg), np.ceil(hi / spacing_deg) + 1)
    return np.unique(np.round(np.concatenate([[lo, hi], lattice]), 10))


def solve_guide(problem: GuideProblem, angles_deg, *, seeds: int = 48,
                anchor_spacing_deg: float = 30.0, max_joint_step_deg: float = 3.0,
                n_jobs: int = 1, progress=None) -> list[GuideSolution]:
    """Lowest certified minimum of a guide at each angle.

    Parameters
    ----------
    problem : GuideProblem
    angles_deg : array_like
        Guide angles [deg] (train for a guide that moves with train, else elevation).
    seeds : int
        Newton starts per anchor angle.
    anchor_spacing_deg : float
        Spacing of the anchor lattice where the multi-start search runs [deg].
    max_joint_step_deg : float
        Largest change of any joint rotation accepted in one continuation step [deg].
    n_jobs : int
        Threads; the result does not depend on it.
    progress : callable(stage, items) or None
        Called after each stage ('multi-start' or 'continuation') with its item count.

    Returns
    -------
    list of GuideSolution, one per entry of ``angles_deg``, in order.
    """
    requested = np.round(np.asarray(angles_deg, dtype=float).ravel(), 10)
    anchors = anchor_angles(requested, anchor_spacing_deg)
    grid_deg = np.unique(np.concatenate([requested, anchors]))
    grid = np.radians(grid_deg)
    anchor_index = np.searchsorted(grid_deg, anchors)
    start_wrenches = wrench_seeds(problem, seeds)
    per_point = [[] for _ in grid_deg]

    anchor_minima = _run([(lambda a=a: _anchor_search(problem, grid[a], start_wrenches, 40))
                          for a in anchor_index], n_jobs)
    if progress is not None:
        progress("multi-start", len(anchor_index))
    # walks: (from grid index, lam, q, direction); each anchor's minima go both ways
    pending = []
    for position, (a, minima) in enumerate(zip(anchor_index, anchor_minima)):
        per_point[a].extend(minima)
        for item in minima:
            if position > 0:
                pending.append((a, anchor_index[position - 1], item))
            if position < len(anchor_index) - 1:
                pending.append((a, anchor_index[position + 1], item))
    step = np.radians(max_joint_step_deg)
    while pending:
        results = _run([(lambda w=w: _walk(problem, grid, w[0], w[1], w[2][1], w[2][2], step))
                        for w in pending], n_jobs)
        if progress is not None:
            progress("continuation", len(pending))
        arrivals = []
        for (begin, stop, _), (last, found) in zip(pending, results):
            for i, item in found:
                per_point[i].append(item)
            if last == stop and found:
                arrivals.append((stop, 1 if stop > begin else -1, found[-1][1]))
        pending = []
        for stop, direction, item in arrivals:
            own = anchor_minima[int(np.searchsorted(anchor_index, stop))]
            if any(np.abs(item[2] - other[2]).max() <= SAME_MINIMUM_TOL for other in own):
                continue  # the anchor's own search has this branch and walks it on
            position = int(np.searchsorted(anchor_index, stop)) + direction
            if 0 <= position < len(anchor_index):
                pending.append((stop, anchor_index[position], item))
    solutions = []
    lookup = {value: i for i, value in enumerate(grid_deg)}
    for angle in requested:
        solutions.append(_solution(problem, float(angle), _distinct(per_point[lookup[angle]]),
                                   seeds))
    return solutions


def _certified_lowest(problem, angle_deg, minima):
    """Full certificate of the lowest minimum; continuation points carry only part of one."""
    target_R, target_r = problem.targets([np.radians(angle_deg)])
    while minima:
        energy, lam, q, _, iterations = minima[0]
        cert = np.empty(8)
        shooting.certify_one(q, lam, problem.start_R, problem.start_r, target_R[0], target_r[0],
                             problem.stiffness, problem.lower, problem.upper,
                             problem.piece_length, cert)
        if cert[4] > 0.5 and cert[6] > 0.5:
            return [(energy, lam, q, cert, iterations)] + minima[1:]
        minima = minima[1:]
    return minima


def _solution(problem, angle_deg, minima, seeds) -> GuideSolution:
    minima = _certified_lowest(problem, angle_deg, minima)
    if not minima:
        return GuideSolution(
            angle_deg=angle_deg, success=False,
            message=f"no stable minimum found ({seeds} starts per anchor and continuation)")
    energy, lam, q, cert, iterations = minima[0]
    pos_err, rot_err = float(cert[1]), float(cert[2])
    holds = pos_err <= 1e-9 and rot_err <= 1e-9
    active = []
    if cert[5] > 0:
        active = active_limits(problem, q, lam)
    return GuideSolution(
        angle_deg=angle_deg, success=holds,
        message="" if holds else f"end pose misses by {pos_err:.3g} m, {rot_err:.3g} rad",
        energy_J=float(energy), joints=q, wrench=lam, position_error_m=pos_err,
        rotation_error_rad=rot_err, stationarity_residual=float(cert[3]), stable=True,
        converged=True, iterations=iterations, n_minima=len(minima),
        energy_gap_J=float(minima[1][0] - energy) if len(minima) > 1 else None,
        minima_J=[float(m[0]) for m in minima], active_limits=active)


def active_limits(problem: GuideProblem, joints, wrench):
    """Joint limits in contact: list of (joint number 1..n-1, coordinate, reaction [N m] or [N])."""
    from .kinematics import generalised_forces  # local: kinematics imports nothing of ours

    forces = generalised_forces(problem, joints, wrench)
    out = []
    for j in range(joints.shape[0]):
        for c in range(4):
            value = joints[j, c]
            for bound in (problem.lower[c], problem.upper[c]):
                if np.isfinite(bound) and abs(value - bound) <= 1e-12 * max(1.0, abs(bound)):
                    reaction = forces[j, c] - problem.stiffness[c] * value
                    out.append((j + 1, COORDINATES[c], float(reaction)))
    return out
