"""Folds: where a branch ends, and where the guide lands past it (docs/solver.md,
"Branches, folds and snaps").

:func:`located_folds` tells the walk ends that are folds from stalls by walking them on
finely (:func:`refine_walk_end`), :func:`land_past_fold` descends past a fold to the minimum the
guide lands on, the stage :func:`follow_folds` follows new landings across the grid, and
:func:`fold_records` makes the :class:`Fold` records.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from feedload.solver import kernels
from feedload.solver._parallel import run_tasks
from feedload.solver.continuation import continue_branches, walk
from feedload.solver.options import DEFAULT_OPTIONS
from feedload.solver.records import LANDED_TOL, FineWalk, LocatedFold, Search, WalkTask, same_shape
from feedload.solver.results import Fold

#: folds are located to this [deg] (the walk halves its step to far below it)
FOLD_RESOLUTION_DEG = 0.005


#: a walk on from a fold or a stall takes FOLD_RESOLUTION_DEG steps over this span [deg],
#: then steps of at most FINE_WALK_STEP_DEG (a sweep's 1 deg grid, halved where needed)
FINE_WALK_SPAN_DEG = 1.0


FINE_WALK_STEP_DEG = 1.0


def fine_grid(start, stop):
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


def past_fold(angle_deg, direction):
    """The angle [rad] FOLD_RESOLUTION_DEG past a walk's end at ``angle_deg`` [deg], where
    the guide is descended from (:func:`refine_walk_end` and :func:`land_past_fold` alike, so
    that a landing can reuse the refinement's descent)."""
    return float(np.radians(angle_deg + direction * FOLD_RESOLUTION_DEG))


def located_folds(search: Search, branch_of, continued=None, refined=None) -> list[LocatedFold]:
    """Walk ends (``search.ends``) that are folds inside the requested range.

    Every end is walked again on a FOLD_RESOLUTION_DEG sub-grid to the next grid angle: a
    walk can stall where Newton's basin is small although the branch goes on. Such an end is
    no fold; when ``continued`` is a list it receives (node, grid index past the end,
    direction, Minimum there) to link. ``refined``: a dict that keeps each end's
    FineWalk between calls (it costs a fine walk, and a descent per stall); the ends
    not refined yet are refined as independent work items (``search.workers``).

    Returns a LocatedFold per fold; its ``stalled``: the walk could not be carried on, but no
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
    for end, _, _, key in candidates:
        if end.reason == kernels.WALK_REACH_EDGE and key not in refined:
            # the walk found the edge of the reach already: nothing past it to refine
            refined[key] = FineWalk(float(end.angle_rad), end.wrench, end.joints, None, False,
                                    reach_edge=True)
    missing = list({key: (end, beyond, key) for end, _, beyond, key in candidates
                    if key not in refined}.values())
    for (_, _, key), result in zip(missing, run_tasks(
            [(lambda e=end, b=beyond: refine_walk_end(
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
        found.append(LocatedFold(angle_deg, branch, end.direction, fine.wrench, fine.joints,
                                 beyond, end.node, fine.stalled, fine.snap, fine.reach_edge))
    return found


def refine_walk_end(problem, start, stop, lam, q, step, options=None) -> FineWalk:
    """Walk on from a walk's end at ``start`` to ``stop`` [rad] on the fine sub-grid.

    Newton's basin on the wrench can be so small that a walk stalls on a branch that goes
    on. Where the fine walk stalls, a descent FOLD_RESOLUTION_DEG further decides: a minimum
    within the walk's joint step of the stalled shape is the branch itself (the walk's own
    criterion), and the walk goes on from it; anything else is a fold.

    Returns a FineWalk: a ``reached`` minimum means that the branch reaches ``stop``,
    and the end was no fold; ``stalled`` that the walk ended without a snap or a loss of
    stability (the descent past it failed, or ``options.max_stalls`` were stepped over).
    """
    options = DEFAULT_OPTIONS if options is None else options
    direction = 1.0 if stop > start else -1.0
    for _ in range(options.max_stalls):
        fine = fine_grid(start, stop)
        walked = walk(problem, fine, 0, fine.size - 1, lam, q, step, options,
                      last_only=True)
        end = (walked.end_angle_rad, walked.end_wrench, walked.end_joints)
        if walked.last == fine.size - 1 and walked.reason == kernels.WALK_DONE \
                and walked.minima:
            return FineWalk(*end, walked.reached, False)
        if walked.reason == kernels.WALK_REACH_EDGE:
            return FineWalk(*end, None, False, reach_edge=True)
        past = past_fold(float(np.degrees(walked.end_angle_rad)), direction)
        if walked.reason != kernels.WALK_FOLD or (past - stop) * direction >= 0:
            return FineWalk(*end, None, False)
        from feedload.solver import descent  # compiled: loaded where a fold is met
        onward = descent.descend(problem, past, walked.end_joints, options=options)
        if not onward.success:
            return FineWalk(*end, None, True, onward)   # why: the descent's message
        if not same_shape(onward.joints, walked.end_joints, step):
            return FineWalk(*end, None, False, onward)   # a snap: a fold
        start, lam, q = past, onward.wrench, onward.joints
    return FineWalk(*end, None, True)


def land_past_fold(search: Search, fold: LocatedFold):
    """Descend from the fold shape just past the fold and follow the minimum reached to the
    next grid angle: (DescentResult, Minimum there or None).

    The descent starts from the fold shape carried onto the end pose at the landing angle,
    so that ``start_energy_J`` and ``energy_J`` are energies at one angle.
    """
    problem, options = search.problem, search.options
    angle_deg = fold.angle_deg
    past = past_fold(angle_deg, fold.direction)
    if fold.reach_edge:
        return reach_edge_landing(problem, fold.joints, angle_deg, fold.direction), None
    if fold.snap is not None:
        landing = dataclasses.replace(fold.snap)  # the refinement made this very descent
    else:
        from feedload.solver import descent  # compiled: loaded where a fold is met
        landing = descent.descend(problem, past, fold.joints, options=options)
    if fold.stalled:
        # why it stalls: neither Newton on the end wrench nor the one in the joint
        # coordinates (on a guide with stops) steps on, and the descent past it says
        why = (f"the descent {FOLD_RESOLUTION_DEG:g} deg past it failed: {fold.snap.message}"
               if fold.snap is not None and not fold.snap.success else
               f"{options.max_stalls} stalls stepped over, each back on the branch")
        landing.success = False
        landing.message = (f"not a fold: the continuation stalls at {angle_deg:.3f} deg "
                           f"(Newton fails there, no snap seen: {why}), the branch is not "
                           "followed further")
        return landing, None
    if not landing.success:
        landing.message = f"descent from the fold failed: {landing.message}"
        return landing, None
    path = fine_grid(past, search.grid[fold.beyond])
    walked = walk(problem, path, 0, path.size - 1, landing.wrench, landing.joints,
                  search.step, options, last_only=True)
    return landing, (walked.reached if walked.last == path.size - 1 else None)


def reach_edge_landing(problem, joints, angle_deg, direction):
    """The DescentResult of a branch that ends at the edge of the guide's reach at
    ``angle_deg`` [deg]: none, with the reason."""
    from feedload.solver.descent import DescentResult  # the record only; nothing compiles
    energy = problem.energy(joints)
    return DescentResult(
        success=False, joints=joints, wrench=np.full(6, np.nan), energy_J=float("nan"),
        iterations=0, start_energy_J=energy,
        message=(f"the guide's reach ends at {angle_deg:.3f} deg moving "
                 f"{'up' if direction > 0 else 'down'}: just past it no shape inside the "
                 "joint limits holds the end pose (bounded least squares), so the branch "
                 "has nowhere to go; the mount cannot turn further with the guide on it"))


def follow_folds(search: Search):
    """Stage 3: locate the folds, descend to where the guide lands past each, and follow
    landings and stalled walks that no branch holds yet, for up to ``fold_rounds`` rounds.

    Returns ({LocatedFold.key: (DescentResult, Minimum past the fold or None)}, the walk-end
    refinements {walk end key: FineWalk}) for :func:`fold_records`.
    """
    grid, nodes = search.grid, search.nodes
    landings, refined = {}, {}
    for _ in range(search.options.fold_rounds):
        branch_of = nodes.branch_ids()
        tasks, continued = [], []
        fold_ends = located_folds(search, branch_of, continued, refined)
        for node, beyond, direction, minimum in continued:
            # a stalled walk, not a fold: join the branch past it and walk it on
            nodes.link(node, nodes.node(beyond, minimum))
            tasks.append(WalkTask(beyond, grid.size - 1 if direction > 0 else 0, minimum))
        missing = [fold for fold in fold_ends if fold.key not in landings]
        for fold, result in zip(missing, run_tasks(
                [(lambda f=fold: land_past_fold(search, f)) for fold in missing],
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
        continue_branches(search, tasks)
    return landings, refined


def fold_records(search: Search, branch_of, landings, refined) -> list[Fold]:
    """Stage 5: a :class:`Fold` per fold inside the requested range, with the branch the
    guide lands on, ordered by branch and angle."""
    problem, nodes = search.problem, search.nodes
    fold_list = []
    for fold in located_folds(search, branch_of, refined=refined):
        landing, minimum = landings[fold.key] if fold.key in landings else \
            land_past_fold(search, fold)
        landed = None
        if minimum is not None:
            for kk, other in enumerate(nodes.minima[fold.beyond]):
                if same_shape(minimum.joints, other.joints, LANDED_TOL):
                    landed = branch_of[(fold.beyond, kk)]
        message = landing.message
        if landing.success and landed is None:
            message = "landed on a minimum that no branch of this run holds"
        before = landing.start_energy_J if np.isfinite(landing.start_energy_J) else \
            problem.energy(fold.joints)
        fold_list.append(Fold(fold.angle_deg, fold.direction, branch_of[fold.node], landed,
                              before, landing.energy_J, fold.joints,
                              landing.joints if landing.success else None, message,
                              fold.stalled, fold.reach_edge))
    fold_list.sort(key=lambda f: (f.branch_id, f.angle_deg))
    return fold_list
