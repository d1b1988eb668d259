"""The guide as the solver takes it, and the reach it has (docs/solver.md, "Joint limits").

:class:`GuideProblem` is one guide ready for the solver (radians and metres);
:func:`guide_problem` builds it from a config guide. :func:`available_length` and
:func:`reach_refusals` refuse the angles whose end the guide cannot stretch to before any
solve, and :func:`no_minimum_message` says why an angle was left without a minimum;
:func:`active_limits` lists the stops a shape is in contact with.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from feedload.solver import kernels, pieces

COORDINATES = ("theta", "psi", "phi", "dz")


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
    #: (n, 3) weight [N] of each piece, in the guide's frame (docs/model.md section 4,
    #: "Heavy guides"); None: a massless guide. Rows 0 and n-1 must be zero: the held end
    #: pieces' weights go straight to their fittings.
    weights: np.ndarray | None = None

    def __post_init__(self):
        # refused here, in one line naming the field, rather than deep in a kernel
        from feedload import arguments
        if not isinstance(self.name, str):
            raise arguments.ArgumentError("name", f"must be text, got {self.name!r}")
        arguments.integer(self.n_pieces, "n_pieces", 2)
        arguments.positive(self.piece_length, "piece_length", "[m]")
        checked = {
            "stiffness": ((4,), "(k_y, k_x, k_z, k_d)", True),
            "lower": ((4,), "lower joint limits (theta, psi, phi, dz)", False),
            "upper": ((4,), "upper joint limits (theta, psi, phi, dz)", False),
            "start_R": ((3, 3), "a frame", True), "end_R": ((3, 3), "a frame", True),
            "start_r": ((3,), "a position [m]", True), "end_r": ((3,), "a position [m]", True),
            "axis_point": ((3,), "a point [m]", True),
            "axis_direction": ((3,), "a direction", True)}
        for key, (shape, what, finite) in checked.items():
            object.__setattr__(self, key, arguments.array(getattr(self, key), key, shape,
                                                          what, finite))
        if not (self.stiffness > 0).all():
            raise arguments.ArgumentError("stiffness", "must be > 0 in every coordinate, got "
                                          f"{self.stiffness.tolist()}")
        if (self.lower > self.upper).any():
            raise arguments.ArgumentError("lower", "must be <= upper in every coordinate, got "
                                          f"{self.lower.tolist()} and {self.upper.tolist()}")
        if not np.linalg.norm(self.axis_direction) > 0:
            raise arguments.ArgumentError("axis_direction", "must be a non-zero vector")
        weights = np.zeros((self.n_pieces, 3)) if self.weights is None else \
            arguments.array(self.weights, "weights", (self.n_pieces, 3),
                            "piece weights [N], one row per piece", True)
        if np.any(weights[0]) or np.any(weights[-1]):
            raise arguments.ArgumentError("weights", "the held end pieces B_0 and B_{n-1} "
                                          "carry no weight of the guide's (rows 0 and n-1 "
                                          "must be zero)")
        object.__setattr__(self, "weights", weights)

    @property
    def n_joints(self) -> int:
        return self.n_pieces - 1

    @property
    def has_limits(self) -> bool:
        """Whether any coordinate has a joint stop (a finite lower or upper limit)."""
        return bool(np.isfinite(self.lower).any() or np.isfinite(self.upper).any())

    @property
    def is_heavy(self) -> bool:
        """Whether any piece has weight (the energy then has gravity's potential)."""
        return bool(np.any(self.weights))

    def without_weight(self) -> "GuideProblem":
        """The same guide with massless pieces (itself when it is massless)."""
        return dataclasses.replace(self, weights=None) if self.is_heavy else self

    @property
    def length(self) -> float:
        """Straight centre-line length B_0 to B_{n-1} [m]."""
        return self.n_joints * self.piece_length

    @cached_property
    def arrays(self) -> kernels.GuideArrays:
        """The guide as the kernels take it (built once; Newton's length scale is
        :attr:`length`)."""
        def array(value):
            return np.ascontiguousarray(value, dtype=float)
        return kernels.GuideArrays(
            start_R=array(self.start_R), start_r=array(self.start_r),
            end_R=array(self.end_R), end_r=array(self.end_r),
            axis_point=array(self.axis_point), axis_direction=array(self.axis_direction),
            stiffness=array(self.stiffness), lower=array(self.lower), upper=array(self.upper),
            piece_length=float(self.piece_length), length_scale=float(self.length),
            weights=array(self.weights), heavy=self.is_heavy)

    def energy(self, joints) -> float:
        """Energy E [J] of the joint coordinates ``joints`` (n-1, 4): the springs'
        1/2 sum k q^2, and for a heavy guide gravity's potential -sum W_i . (p_i - p_0)
        (docs/model.md section 4); the kernels' is :func:`feedload.solver.kernels.energy`."""
        springs = 0.5 * float(np.sum(self.stiffness * joints**2))
        if not self.is_heavy:
            return springs
        centres = pieces.piece_frames(self, joints)[1]
        return springs - float(np.sum(self.weights * (centres - centres[0])))

    def targets(self, angles_rad) -> kernels.Target:
        """Target poses of B_{n-1} at ``angles_rad``: a :class:`feedload.solver.kernels.Target`
        of frames R (A, 3, 3) and centres r (A, 3) [m] (it unpacks as ``R, r``)."""
        angles = np.ascontiguousarray(np.atleast_1d(angles_rad), dtype=float)
        targets = kernels.Target(np.empty((angles.size, 3, 3)), np.empty((angles.size, 3)))
        kernels.targets_batch(self.arrays, angles, targets)
        return targets


def guide_problem(guide, axis, piece_weight=None) -> GuideProblem:
    """Build a :class:`GuideProblem` from a config guide and the axis it moves about.

    Parameters
    ----------
    guide : feedload.config.Guide
    axis : feedload.config.Axis
        Train axis for a guide that moves with train, elevation axis otherwise.
    piece_weight : array_like (3,), optional
        Weight [N] of each interior piece B_1 ... B_{n-2}, in the guide's frame (mass times
        gravity); None or zero: a massless guide.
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
        weights=piece_weights(int(guide.pieces), piece_weight),
    )


def piece_weights(n_pieces, piece_weight):
    """(n, 3) weights [N] of a guide's pieces: ``piece_weight`` (3,) on each interior piece,
    zero on the held B_0 and B_{n-1}; None when ``piece_weight`` is None or zero."""
    if piece_weight is None or not np.any(piece_weight):
        return None
    weights = np.zeros((n_pieces, 3))
    weights[1:-1] = np.asarray(piece_weight, dtype=float)
    return weights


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


def no_minimum_message(problem: GuideProblem, seeds, angle_deg, stop_message=None) -> str:
    """Why the angle ``angle_deg`` [deg] has no minimum after ``seeds`` starts per anchor:
    on a guide with stops, the stops' own evidence (``stop_message``, from
    :func:`feedload.solver.stops.stops_last_resort`) or a bound on how far the limits let
    the guide turn."""
    if problem.has_limits:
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
