"""The last resort for a guide with joint stops (docs/solver.md, "Joint limits").

:func:`stops_last_resort` shows a requested angle still without a minimum unreachable
(smallest end-pose error inside the limits, bounded least squares) or solves it by a
bounded solve warm-started from the nearest solved angle, and follows what it finds across
the grid.
"""

from __future__ import annotations

from feedload.solver.certify import certified_minimum
from feedload.solver.continuation import continue_branches
from feedload.solver.records import Search, WalkTask, distinct


def stops_last_resort(search: Search, lookup, refused):
    """Requested angles of a guide with stops where no minimum was found: show them
    unreachable (smallest end-pose error inside the limits, bounded least squares), or
    solve them with a bounded solve warm-started from the nearest solved angle and follow
    what it finds across the grid. Returns {angle [deg]: message} for the angles left."""
    from feedload.solver import bounded  # scipy.optimize: loaded where the last resort runs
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
                    minimum = certified_minimum(problem, grid[index], result[0], result[1], 0)
                    if minimum is not None:
                        found.append(minimum)
        if found:
            for minimum in distinct(found):
                nodes.node(index, minimum)
                continue_branches(search, [WalkTask(index, 0, minimum),
                                  WalkTask(index, grid.size - 1, minimum)])
            continue
        if worst > bounded.UNREACHABLE_ERROR:
            messages[angle] = bounded.unreachable_message(pos_err, rot_err)
        else:
            messages[angle] = (
                f"no certified minimum found inside the limits, although a configuration "
                f"inside them comes within {pos_err:.3g} m, {rot_err:.3g} rad of the end pose")
