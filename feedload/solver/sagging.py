"""A massless minimum let down under its guide's weight (docs/solver.md, "Heavy guides").

:func:`sag` follows an equilibrium from the guide without weight to the guide with its full
weight, by continuation in the fraction s of the weight (0 to 1) with Newton on the end
wrench at each step: each step's start is the wrench extrapolated from the last two, so
it stays inside the shooting's basin even where weight makes that basin tiny; where the
shooting cannot make a step, the Newton in the joint coordinates tries it. A branch that
folds on the way (the shape snaps as the weight grows) ends the continuation; the descent
in the joint coordinates can then take the last shape reached down under the full weight
(:func:`descended`). Every result is certified. :func:`follow_weight` follows a minimum
as the weight changes with any parameter, to where it folds.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from feedload.solver import kernels
from feedload.solver.certify import certified_minimum

#: first step of the weight fraction, its smallest (the walk halves down to it) and its
#: growth after a success
FIRST_STEP = 0.125
SMALLEST_STEP = 1.0 / 4096.0
GROWTH = 1.5
#: Newton iterations per step
STEP_ITERATIONS = 30
#: failed steps in the joint coordinates after which a continuation uses the shooting alone
JOINT_FAILURES = 8


def sag(problem, angle_rad, wrench, joints, options, descend=True):
    """The certified minimum of the heavy guide ``problem`` at ``angle_rad`` [rad] that its
    massless equilibrium (``wrench`` (6,), ``joints`` (n-1, 4)) becomes under the weight,
    and the last shape the continuation reached (n-1, 4); the minimum is None when there
    is none.

    Continuation in the weight fraction s from 0 (:mod:`this module's docstring
    <feedload.solver.sagging>`); where it stalls before s = 1 and ``descend``, the descent
    (:func:`feedload.solver.descent.descend`) from the last shape reached.
    """
    targets = problem.targets([angle_rad])
    target = kernels.Target(targets.R[0], targets.r[0])
    full = problem.arrays
    lam, q = np.asarray(wrench, dtype=float).copy(), np.asarray(joints, dtype=float).copy()
    previous = None  # (s, lam) of the point before the current one
    s, step, joint_failures = 0.0, FIRST_STEP, 0
    while s < 1.0:
        trial = min(1.0, s + step)
        guess = lam if previous is None else \
            lam + (lam - previous[1]) * (trial - s) / (s - previous[0])
        guide = full._replace(weights=full.weights * trial, heavy=True)
        found = _shooting_step(problem, guide, guess, q, target)
        if found is None and joint_failures < JOINT_FAILURES:
            found = _joint_step(problem, trial, guess, q, target)
            joint_failures += found is None
        if found is not None:
            previous, s, (lam, q) = (s, lam), trial, found
            step *= GROWTH
            continue
        step *= 0.5
        if step < SMALLEST_STEP:
            break
    if s >= 1.0:
        minimum = certified_minimum(problem, angle_rad, lam, q, 0)
        if minimum is not None:
            return minimum, q
    return (descended(problem, angle_rad, q, options) if descend else None), q


def _shooting_step(problem, guide, guess, joints, target):
    """One step of the continuation by Newton on the end wrench: the equilibrium (wrench,
    joints) of ``guide`` (the kernels' record at the step's weight) near ``joints``, or
    None."""
    status, _, lam, q = kernels.newton(guide, problem.n_joints, guess, target,
                                       STEP_ITERATIONS)
    if status == kernels.CONVERGED and np.abs(q - joints).max() <= 0.5:
        return lam, q
    return None


def _joint_step(problem, fraction, guess, joints, target):
    """:func:`_shooting_step` by the Newton in the joint coordinates
    (:func:`feedload.solver.active_set.solve`) at the weight ``fraction``: where a guide is
    soft beside its weight the shooting's sensitivity grows like (T l / k)^n and its basin
    vanishes, while this stays well conditioned. It costs O(n^3) a step, so a continuation
    tries it only until it has failed JOINT_FAILURES times (at a true fold it fails)."""
    from feedload.solver import active_set
    scaled = dataclasses.replace(problem, weights=problem.weights * fraction)
    solved = active_set.solve(scaled, target, joints, guess)
    if solved is None or np.abs(solved[1] - joints).max() > 0.5:
        return None
    return solved[0], solved[1]


def descended(problem, angle_rad, joints, options):
    """The certified minimum the descent in the joint coordinates reaches from ``joints``
    under the full weight (:func:`feedload.solver.descent.descend`), or None."""
    from feedload.solver import descent

    sagged = descent.descend(problem, angle_rad, joints, options)
    if not sagged.success:
        return None
    return certified_minimum(problem, angle_rad, sagged.wrench, sagged.joints,
                             sagged.iterations)


def follow_weight(problem, angle_rad, wrench, joints, weights_at, start, stop,
                  resolution=1e-4):
    """Follow a certified minimum of ``problem`` at ``angle_rad`` [rad] as its pieces'
    weights change with a parameter x from ``start`` to ``stop``, until it folds.

    ``weights_at(x)`` gives the (n, 3) weights [N] at x; (``wrench``, ``joints``) is the
    minimum at ``start``. Continuation in x with Newton on the end wrench, as :func:`sag`,
    each step certified: a step that Newton cannot make, or whose equilibrium is not a
    minimum, is halved, down to ``resolution`` times the range.

    Returns
    -------
    reached : float  The last x at which the branch is a certified minimum
    folded : bool  The branch ended before ``stop`` (it loses stability at a fold there,
        to the resolution)
    """
    targets = problem.targets([angle_rad])
    target = kernels.Target(targets.R[0], targets.r[0])
    base = problem.arrays
    lam, q = np.asarray(wrench, dtype=float).copy(), np.asarray(joints, dtype=float).copy()
    span = float(stop) - float(start)
    if span == 0.0:
        return float(start), False
    x, step, previous = float(start), FIRST_STEP * span, None
    row = np.empty(kernels.CERT_SIZE)
    while (stop - x) * span > 0.0:
        trial = x + step
        if (trial - stop) * span > 0.0:
            trial = float(stop)
        guess = lam if previous is None else \
            lam + (lam - previous[1]) * (trial - x) / (x - previous[0])
        weights = np.ascontiguousarray(weights_at(trial), dtype=float)
        guide = base._replace(weights=weights, heavy=bool(np.any(weights)))
        status, _, trial_lam, trial_q = kernels.newton(guide, problem.n_joints, guess, target,
                                                       STEP_ITERATIONS)
        ok = status == kernels.CONVERGED and np.abs(trial_q - q).max() <= 0.5
        if ok:
            kernels.certify_one(guide, trial_q, trial_lam, target, row)
            ok = kernels.Certificate.from_row(row).is_minimum
        if ok:
            previous, x, lam, q = (x, lam), trial, trial_lam, trial_q
            step *= GROWTH
            continue
        step *= 0.5
        if abs(step) < resolution * abs(span):
            return x, True
    return x, False
