"""Equilibria of a guide on its stops, in the joint coordinates (docs/solver.md, "Across
changes of stop contact").

Shooting on the end wrench (:mod:`feedload.solver.kernels.damped_newton`) has 6 unknowns,
but its Jacobian grows like exp(L sqrt(T / EI)) with the guide's tension T: a guide pulled
taut against its slide stops (hundreds of newtons on a guide of EI ~ 2 N m^2) leaves Newton
a basin far smaller than a continuation step, and the walk stalls although the branch goes
on. The same equilibrium in the joint coordinates is well conditioned:

    k_i q_i - (J^T lambda)_i = 0     for every coordinate i off its stop (free)
    q_i = stop_i                     for every coordinate held on a stop
    end pose(q) = target             (6 equations)

:func:`solve` is Newton on this system (the Lagrangian Hessian is the certificate's
analytic one) with a primal active set: a step that would carry a free coordinate past its
stop is cut there and the coordinate held; once Newton has converged, a held coordinate
whose stop pulls instead of pushes (its reaction has the wrong sign) is released, and
Newton runs on. :func:`walk_on`
follows a branch with it along the angle where the compiled walk stalls, through every
change of contact, and tells where the branch ends: a fold (stability lost, or the step
cannot be made) or the edge of the guide's reach (past it no shape inside the limits holds
the end pose: nothing to land on).
"""

from __future__ import annotations

import numpy as np

from feedload.solver import kernels, pieces
from feedload.solver.certify import certified_minimum

#: Newton iterations of one solve, and further ones for its changes of the held set
NEWTON_ITERATIONS = 40
ACTIVE_SET_CHANGES = 60
#: end-pose tolerance [m] and [rad] (Newton's own, docs/solver.md) and the relative
#: stationarity a converged point must have
POSE_TOL = 1e-12
STATIONARITY_TOL = 1e-11
#: a coordinate this close to its stop (relative to the stop) counts as on it
ON_STOP = 1e-12


def _bounds(problem):
    return np.tile(problem.lower, problem.n_joints), np.tile(problem.upper, problem.n_joints)


def _kkt_step(problem, screws, lam, x, free, k):
    """Newton step (dx over the free coordinates, d lambda) of the equilibrium with the
    other coordinates held, or None when the KKT matrix is singular (the free coordinates
    no longer move the end in all six ways)."""
    J, residual = screws.jacobian, screws.residual
    hess = pieces.lagrangian_hessian(problem, screws, lam)
    n_free = int(free.sum())
    Jf = J[:, free]
    kkt = np.zeros((n_free + 6, n_free + 6))
    kkt[:n_free, :n_free] = hess[np.ix_(free, free)]
    kkt[:n_free, n_free:] = -Jf.T
    kkt[n_free:, :n_free] = Jf
    rhs = -np.concatenate([(k * x - J.T @ lam - pieces.weight_forces(problem, screws))[free],
                           residual])
    try:
        step = np.linalg.solve(kkt, rhs)
    except np.linalg.LinAlgError:
        return None
    return step if np.isfinite(step).all() else None


def solve(problem, target, joints, wrench, on_stop=ON_STOP):
    """The equilibrium near ``joints`` (n-1, 4) and ``wrench`` (6,) with its end on
    ``target`` (a :class:`feedload.solver.kernels.Target`), every coordinate off its stops
    or held on one by a stop that pushes.

    A primal active-set Newton: the coordinates within ``on_stop`` (relative) of a stop
    start held on it; a Newton step that would carry a free coordinate past its stop is
    cut there and that coordinate is held; once Newton has converged with the held set,
    the held coordinate whose stop pulls hardest (a reaction of the wrong sign) is released,
    until none pulls. Returns (wrench (6,), joints (n-1, 4), iterations), or None when
    Newton fails or the set does not settle. Stability is left to the certificate
    (:func:`feedload.solver.certify.certified_minimum`).
    """
    lo, hi = _bounds(problem)
    k = np.tile(problem.stiffness, problem.n_joints)
    x = np.clip(np.ravel(np.asarray(joints, dtype=float)), lo, hi)
    lam = np.asarray(wrench, dtype=float).copy()
    # the band about each finite stop (an infinite one has none: its inf - inf is not used)
    band_lo = np.where(np.isfinite(lo), on_stop * np.maximum(1.0, np.abs(lo)), 0.0)
    band_hi = np.where(np.isfinite(hi), on_stop * np.maximum(1.0, np.abs(hi)), 0.0)
    near_lo = np.isfinite(lo) & (x <= lo + band_lo)
    near_hi = np.isfinite(hi) & (x >= hi - band_hi)
    side = np.where(near_hi, 1, np.where(near_lo, -1, 0))
    released = {}
    for iteration in range(NEWTON_ITERATIONS + ACTIVE_SET_CHANGES):
        x[side < 0] = lo[side < 0]
        x[side > 0] = hi[side > 0]
        free = side == 0
        if free.sum() < 6:
            return None
        screws = pieces.chain_screws(problem, x.reshape(-1, 4), target)
        residual = screws.residual
        if not np.isfinite(residual).all():
            return None
        generalised = screws.jacobian.T @ lam + pieces.weight_forces(problem, screws)
        scale = max(float(np.abs(generalised).max()), float(np.abs(k * x).max()), 1e-300)
        if np.linalg.norm(residual[:3]) <= POSE_TOL * max(1.0, problem.length) \
                and np.linalg.norm(residual[3:]) <= POSE_TOL \
                and np.abs((k * x - generalised)[free]).max(initial=0.0) <= STATIONARITY_TOL * scale:
            # converged with this held set: does every stop push?
            reaction = generalised - k * x
            pulling = np.where(side > 0, -reaction, np.where(side < 0, reaction, -np.inf))
            worst = int(np.argmax(pulling))
            if pulling[worst] <= 1e-9 * scale:
                return lam, x.reshape(-1, 4), iteration
            released[worst] = released.get(worst, 0) + 1
            if released[worst] > 2:
                return None  # the set cycles
            side[worst] = 0
            continue
        step = _kkt_step(problem, screws, lam, x, free, k)
        if step is None:
            return None
        dx = np.zeros_like(x)
        dx[free] = step[:free.sum()]
        # cut the step where a free coordinate would pass its stop, and hold it there
        with np.errstate(divide="ignore", invalid="ignore"):
            to_lo = np.where(free & (dx < 0) & np.isfinite(lo), (lo - x) / dx, np.inf)
            to_hi = np.where(free & (dx > 0) & np.isfinite(hi), (hi - x) / dx, np.inf)
        block = np.minimum(to_lo, to_hi)
        first = int(np.argmin(block))
        alpha = min(1.0, max(0.0, float(block[first])))
        x += alpha * dx
        lam += alpha * step[free.sum():]
        if alpha < 1.0:
            side[first] = -1 if to_lo[first] <= to_hi[first] else 1
    return None


#: how far past a branch's end [deg] the reach is probed: the walk's halvings put the end
#: within 1/4096 of a step of where the branch stops, and this is the folds' resolution
REACH_PROBE_DEG = 0.005


def walk_on(problem, goals_rad, angle_rad, wrench, joints, max_joint_step, max_halvings):
    """Follow a branch from the equilibrium (``wrench``, ``joints``) at ``angle_rad`` [rad]
    through the angles ``goals_rad`` (in walk order), by :func:`solve`, each step halved
    until it converges to a certified minimum that moves no joint coordinate by more than
    ``max_joint_step`` [rad] (after ``max_halvings`` halvings the branch ends).

    Returns (list of (position in ``goals_rad``, Minimum), end angle [rad], how it ended:
    ``kernels.WALK_DONE``, ``WALK_FOLD`` or ``WALK_REACH_EDGE``, end wrench, end joints).
    A branch that ends where the pose just past is out of reach inside the limits (the
    bounded least squares of :func:`feedload.solver.bounded.closest_pose`) ends at the edge
    of the guide's reach; otherwise the end is a fold, and the descent past it decides.
    """
    reached = []
    current = float(angle_rad)
    lam, q = np.asarray(wrench, dtype=float).copy(), np.asarray(joints, dtype=float).copy()
    previous = None  # (angle, wrench, joints) of the point before: the secant predictor
    for position, goal in enumerate(np.asarray(goals_rad, dtype=float).tolist()):
        sub = goal - current
        halvings = 0
        while True:
            trial = goal if abs(goal - (current + sub)) <= 1e-12 else current + sub
            h = trial - current
            guess_q, guess_lam = q, lam
            if previous is not None and previous[0] != current:
                ratio = h / (current - previous[0])
                guess_q = q + (q - previous[2]) * ratio
                guess_lam = lam + (lam - previous[1]) * ratio
            targets = problem.targets([trial])
            result = solve(problem, kernels.Target(targets.R[0], targets.r[0]),
                           guess_q, guess_lam)
            minimum = None
            if result is not None and np.abs(result[1] - q).max() <= max_joint_step:
                minimum = certified_minimum(problem, trial, result[0], result[1], result[2])
            if minimum is not None:
                previous = (current, lam, q)
                current, lam, q = trial, minimum.wrench, minimum.joints
                if trial == goal:
                    reached.append((position, minimum))
                    break
                continue
            sub *= 0.5
            halvings += 1
            if halvings > max_halvings:
                return reached, current, _end_reason(problem, current, goal, q), lam, q
    return reached, current, kernels.WALK_DONE, lam, q


def _end_reason(problem, angle_rad, goal_rad, joints):
    """WALK_REACH_EDGE when the pose REACH_PROBE_DEG past ``angle_rad`` (towards
    ``goal_rad``) is out of reach inside the joint limits, else WALK_FOLD."""
    from feedload.solver import bounded  # scipy.optimize: loaded where a branch ends

    direction = 1.0 if goal_rad >= angle_rad else -1.0
    past = angle_rad + direction * np.radians(REACH_PROBE_DEG)
    position_error, rotation_error, _ = bounded.closest_pose(problem, past, [joints])
    if max(position_error, rotation_error) > bounded.UNREACHABLE_ERROR:
        return kernels.WALK_REACH_EDGE
    return kernels.WALK_FOLD
