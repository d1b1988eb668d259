"""Continuation: every minimum followed along the angle axis (docs/solver.md, "Search",
item 2: "Continuation").

:func:`walk` is one walk of the compiled :func:`feedload.solver.kernels.walk`;
:func:`seed_branches` plans the walks from the anchors' minima, and the stage
:func:`continue_branches` makes them and links what they reach into branches.
"""

from __future__ import annotations

import numpy as np

from feedload.solver import active_set, kernels
from feedload.solver._parallel import run_tasks
from feedload.solver.options import DEFAULT_OPTIONS
from feedload.solver.records import SAME_MINIMUM_TOL, Minimum, Search, WalkEnd, WalkResult, WalkTask


def walk(problem, angles_rad, begin, stop, lam, q, max_joint_step_rad,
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
    last = kernels.walk(problem.arrays, settings, lam, q, angles_rad, begin, stop, out)
    order = np.flatnonzero(out.valid)
    if stop < begin:
        order = order[::-1]  # in walk order
    indices = order.tolist()
    minima = [Minimum(energy, out.lam[i].copy(), out.q[i].copy(), iterations)
              for i, energy, iterations in zip(order, out.cert[order, kernels.CERT_ENERGY].tolist(),
                                               out.iterations[order].tolist())]
    end_angle, reason, end_lam, end_q = float(out.end[0]), int(out.end[1]), out.end_lam, out.end_q
    if reason == kernels.WALK_FOLD and problem.has_limits:
        # on a guide with stops the shooting can stall where the branch goes on (a guide
        # pulled taut): follow it on in the joint coordinates, across contact changes
        direction = 1 if stop >= begin else -1
        goals = np.arange(last + direction, stop + direction, direction)
        more, end_angle, reason, end_lam, end_q = active_set.walk_on(
            problem, angles_rad[goals], end_angle, end_lam, end_q, settings.max_joint_step,
            settings.max_halvings)
        for position, minimum in more:
            indices.append(int(goals[position]))
            minima.append(minimum)
        if more:
            last = int(goals[more[-1][0]])
    if last_only:
        indices, minima = indices[-1:], minima[-1:]
    return WalkResult(last + first, [i + first for i in indices], minima, end_angle,
                      reason, end_lam, end_q)


def seed_branches(search: Search, anchor_index, searched):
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


def continue_branches(search: Search, tasks, anchor_index=None, anchor_minima=None):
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


def _walks(search: Search, tasks) -> list:
    """The WalkResult of every task, or None for a walk left out as a retrace.

    Ascending walks go first. A descending walk that starts from the minimum at which an
    ascending walk over the same stretch arrived would follow that branch back over the
    same points (continuation from a minimum is unique while the branch stays stable), so
    it is left out: between two anchors that both found a branch, the branch is walked
    once, not twice.
    """
    problem, grid = search.problem, search.grid

    def run(indices):
        return run_tasks([(lambda t=tasks[k]: walk(problem, grid, t.begin, t.stop,
                                                   t.start.wrench, t.start.joints, search.step,
                                                   search.options))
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


#: a grid angle and one a full turn on [deg] (to round-off) give the guide one end pose
FULL_TURN_DEG = 360.0


def share_full_turns(search: Search, rounds=2):
    """Give grid angles a full turn apart (the same end pose: train -180 and +180) the same
    minima: a minimum found at one and not at the other is put there too and walked on
    from there across the grid; repeated while that finds new ones (``rounds`` at most)."""
    grid_deg = np.degrees(search.grid)
    pairs = [(i, int(j)) for i, angle in enumerate(grid_deg.tolist())
             for j in np.flatnonzero(np.abs(grid_deg - angle - FULL_TURN_DEG) <= 1e-9)]
    nodes = search.nodes
    for _ in range(rounds):
        tasks = []
        for a, b in pairs:
            for here, there in ((a, b), (b, a)):
                for minimum in list(nodes.minima[here]):
                    if any(kernels.same_shape(minimum.joints, other.joints, SAME_MINIMUM_TOL)
                           for other in nodes.minima[there]):
                        continue
                    nodes.node(there, minimum)
                    tasks += [WalkTask(there, 0, minimum),
                              WalkTask(there, search.grid.size - 1, minimum)]
        if not tasks:
            return
        continue_branches(search, tasks)
