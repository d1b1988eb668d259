"""Search on coarse twins of a guide and continuation in resolution.

The 6 unknowns of the shooting problem (the end wrench) converge as the pieces are
refined at fixed length and rigidity: a guide of n pieces of length l and joint
stiffness k is a discretisation of a rod of length L = (n-1) l with bending and twisting
rigidities EI = k_bend l, GJ = k_twist l and axial rigidity EA = k_axial l. A *coarse
twin* is the same rod cut into fewer, longer pieces: same start and end poses (they do
not depend on the piece count), same L, EI, GJ and EA, and joint limits that are the
same limits on curvature and strain (a limit per joint scales with the piece length).

On a twin of a few pieces the Newton basins of the minima are wide and starts are cheap,
so the multi-start search finds branches there that a direct search at a fine
resolution misses. Each twin minimum is then carried to the real piece count by Newton
on the wrench, refining the pieces step by step (at most ``resolution_step`` times more
joints per step), and certified there. The twins searched, their starts and the steps are
solver options (:class:`feedload.solver.options.SolverOptions`).
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import numpy as np

from feedload.solver import kernels
from feedload.solver.options import DEFAULT_OPTIONS

#: a joint rotation limit of a coarse twin is capped here [rad] (a joint turns < 180 deg)
MAX_TWIN_ROTATION_LIMIT = np.radians(170.0)


def coarse_twin(problem, n_joints: int):
    """The same guide cut into ``n_joints`` joints (``n_joints + 1`` pieces).

    Same start, end and axis; piece length L / n_joints; joint stiffness scaled by
    l / l_twin (same EI, GJ, EA); joint limits scaled by l_twin / l (same curvature and
    strain limits); a heavy guide's piece weight scaled by l_twin / l (same weight per
    length).
    """
    if n_joints == problem.n_joints:
        return problem
    piece_length = problem.length / n_joints
    ratio = piece_length / problem.piece_length
    scale = np.array([ratio, ratio, ratio, ratio])
    lower = problem.lower * scale
    upper = problem.upper * scale
    lower[:3] = np.maximum(lower[:3], -MAX_TWIN_ROTATION_LIMIT)
    upper[:3] = np.minimum(upper[:3], MAX_TWIN_ROTATION_LIMIT)
    weights = None
    if problem.is_heavy:
        weights = np.zeros((n_joints + 1, 3))
        weights[1:-1] = problem.weights[1:-1].mean(axis=0) * ratio
    return dataclasses.replace(problem, n_pieces=n_joints + 1, piece_length=piece_length,
                               stiffness=problem.stiffness / ratio, lower=lower, upper=upper,
                               weights=weights)


def twin_joint_counts(problem, options=DEFAULT_OPTIONS) -> list[int]:
    """Joint counts of the coarse twins worth searching for ``problem`` (may be empty):
    ``options.coarse_joints`` at most 1 / ``options.resolution_step`` of the guide's."""
    return [n for n in options.coarse_joints
            if n * options.resolution_step <= problem.n_joints]


def rungs(n_from: int, n_to: int, step: float = DEFAULT_OPTIONS.resolution_step) -> list[int]:
    """Joint counts from ``n_from`` (excluded) to ``n_to`` (included), each at most
    ``step`` times the one before, in near-equal ratios."""
    steps = max(1, int(np.ceil(np.log(n_to / n_from) / np.log(step) - 1e-9)))
    counts, current = [], n_from
    for k in range(1, steps + 1):
        wanted = round(float(n_from * (n_to / n_from) ** (k / steps)))
        current = max(current + 1, min(wanted, int(current * step), n_to))
        counts.append(current)
    while counts[-1] < n_to:
        counts.append(min(n_to, int(counts[-1] * step)))
    return counts


class Carried(NamedTuple):
    """An equilibrium reached by Newton on a rung (or carried to the real resolution)."""

    converged: bool     #: Newton converged (else wrench and joints are its last iterate)
    wrench: np.ndarray  #: (6,) force [N] then moment [N m]
    joints: np.ndarray  #: (n-1, 4) joint coordinates [rad] and [m]
    iterations: int     #: Newton iterations spent [-]


def _newton(problem, angle_rad, lam0, max_iterations) -> Carried:
    target_R, target_r = problem.targets([angle_rad])
    status, its, lam, q = kernels.newton(problem.arrays, problem.n_joints, lam0,
                                         kernels.Target(target_R[0], target_r[0]),
                                         max_iterations)
    return Carried(status == kernels.CONVERGED, lam, q, its)


def carry(problem, twin_joints: int, angle_rad: float, lam,
          options=DEFAULT_OPTIONS) -> Carried | None:
    """Carry a twin's equilibrium (its wrench ``lam``) to ``problem``'s resolution.

    Returns the Carried equilibrium at the real resolution (``iterations``: all rungs'),
    or None when a rung cannot be reached (the branch does not persist under refinement).
    The result is not certified here.
    """
    lam = np.asarray(lam, dtype=float).copy()
    current = twin_joints
    total = 0
    q = None
    iterations = options.anchor_iterations
    for target in rungs(twin_joints, problem.n_joints, options.resolution_step):
        splits = 0
        while current < target:
            rung = _newton(coarse_twin(problem, target), angle_rad, lam, iterations)
            q = rung.joints
            total += rung.iterations
            if rung.converged:
                lam, current = rung.wrench, target
                break
            splits += 1
            mid = round(float(np.sqrt(current * target)))
            if splits > options.max_rung_splits or mid in (current, target):
                return None
            rung = _newton(coarse_twin(problem, mid), angle_rad, lam, iterations)
            q = rung.joints
            total += rung.iterations
            if not rung.converged:
                return None
            lam, current = rung.wrench, mid
    if q is None or current != problem.n_joints:
        return None
    return Carried(True, lam, q, total)


#: what the search has been tested on (tests/test_search.py, tests/test_branches.py):
#: piece counts of the refinement ladders and the example
TESTED_PIECES = (12, 97)
#: largest ratio between the rotation stiffnesses bend_x, bend_y, twist of one guide [-]
TESTED_STIFFNESS_RATIO = 5.0
#: joint stops tested only on guides of at most this many pieces ...
TESTED_LIMITED_PIECES = 12
#: ... with bend limits of at least this much per metre of guide (curvature) [deg/m]
TESTED_BEND_LIMIT_DEG_PER_M = 137.0


def envelope_warnings(problem) -> list[str]:
    """Ways in which ``problem`` lies outside what the search has been tested on."""
    out = []
    lo, hi = TESTED_PIECES
    if not lo <= problem.n_pieces <= hi:
        out.append(f"{problem.n_pieces} pieces: the search is tested on {lo}..{hi} pieces")
    rotation = problem.stiffness[:3]
    ratio = float(rotation.max() / rotation.min())
    if ratio > TESTED_STIFFNESS_RATIO:
        out.append(f"rotation stiffness ratio {ratio:.3g} (bend_x, bend_y, twist): the "
                   f"search is tested up to {TESTED_STIFFNESS_RATIO:g}")
    if problem.has_limits:
        if problem.n_pieces > TESTED_LIMITED_PIECES:
            out.append(f"joint limits on {problem.n_pieces} pieces: stops are tested on "
                       f"guides of up to {TESTED_LIMITED_PIECES} pieces")
        bend = np.degrees(np.minimum(problem.upper[:2], -problem.lower[:2]).min())
        per_metre = bend / problem.piece_length
        if np.isfinite(per_metre) and per_metre < TESTED_BEND_LIMIT_DEG_PER_M:
            out.append(f"bend limit {per_metre:.3g} deg/m of guide: stops are tested down to "
                       f"{TESTED_BEND_LIMIT_DEG_PER_M:g} deg/m")
    return out
