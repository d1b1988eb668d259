"""The witness of a reachable branch, and the witness slew (docs/solver.md, "Reachable
branches and the design envelope").

For a branch of :class:`feedload.workflows.envelope.GuideReach`, its witness is the
shortest fold sequence from the assembly that reaches it; :func:`witness_steps` lists it
as summary.json does, :func:`guide_route` turns it into one guide's waypoints, and
:func:`witness_slew` samples both guides' routes into ``witness_slew.csv``, the slew from
the assembly to the design envelope's worst cell that ``feedload path`` replays.
"""

from __future__ import annotations

from itertools import pairwise
from typing import TYPE_CHECKING

import numpy as np

from feedload.mount import GUIDES
from feedload.solver import FOLD_RESOLUTION_DEG
from feedload.text import distinct_waypoints

if TYPE_CHECKING:
    from feedload.workflows.envelope import GuideReach


def witness_landings(reach: GuideReach, branch) -> list:
    """The branch the guide is on after each fold of ``branch``'s witness: the next fold's
    branch, and ``branch`` after the last. Where a fold's landing is not known the envelope
    assumed one (:func:`reachable_branches`); this is the one the witness goes on with."""
    folds = reach.witness[branch]
    return [int(f.branch_id) for f in folds[1:]] + ([int(branch)] if folds else [])


def witness_steps(reach: GuideReach, branch) -> list:
    """The folds of ``branch``'s witness as summary.json lists them: where, which way, from
    and to which branch, and whether that landing was found (``landing``: 'descent') or
    assumed for a fold whose landing is not known ('assumed')."""
    return [{"angle_deg": round(float(fold.angle_deg), 4),
             "moving": "up" if fold.direction > 0 else "down",
             "from_branch": int(fold.branch_id),
             "to_branch": landed,
             "landing": "descent" if fold.lands_on_branch_id is not None else "assumed"}
            for fold, landed in zip(reach.witness[branch], witness_landings(reach, branch))]


def guide_route(reach: GuideReach, branch, target_deg) -> list:
    """Waypoints [deg] of one guide's axis from the assembly to ``target_deg`` on ``branch``.

    For each fold of the branch's witness the guide moves to the first swept angle past the
    fold where the branch it lands on has a minimum (or just past the fold), then to the
    target. A waypoint equal to the one before it (the target is the first angle past the
    last fold) is left out: every leg moves.
    """
    angles = reach.angles_deg
    # where the envelope takes the guide as fitted (the assembly, or the swept angle nearest)
    points = [float(angles[reach.start_index])]
    start = reach.witness_start[branch]
    if start != reach.start_branches[0]:
        # a tied twin: feedload path takes the other one at the assembly, so the slew starts
        # at the nearest angle where this one is the lowest, over which it exists throughout
        for i in sorted(range(angles.size), key=lambda i: abs(angles[i] - points[0])):
            between = (angles - angles[i]) * (angles - points[0]) <= 0
            if reach.sole_lowest[i] == start and reach.present[start][between].all():
                points = [float(angles[i])]
                break
    for fold, landed in zip(reach.witness[branch], witness_landings(reach, branch)):
        past = np.flatnonzero(angles * fold.direction > fold.angle_deg * fold.direction)
        choices = sorted(past, key=lambda i: abs(angles[i] - fold.angle_deg))
        waypoint = fold.angle_deg + 2 * fold.direction * FOLD_RESOLUTION_DEG
        if choices and reach.present.get(landed, np.zeros(angles.size, bool))[choices[0]]:
            waypoint = float(angles[choices[0]])
        points.append(waypoint)
    points.append(float(target_deg))
    return distinct_waypoints(points)


def _leg(a, b, step):
    count = max(2, int(np.ceil(abs(b - a) / step - 1e-9)) + 1)
    return np.linspace(a, b, count)


def witness_slew(config, guides, worst, axes):
    """The slew (train, elevation) from the assembly that puts both guides on the branches
    of the largest envelope load, sampled at the sweep's steps: (DataFrame for
    ``feedload path --trajectory``, its description for summary.json)."""
    moves = {name: config.guides[name].moves_with for name in GUIDES}
    target = {"train": worst["train_deg"], "elevation": worst["elevation_deg"]}
    branch = {"lower": worst["lower_branch"], "upper": worst["upper_branch"]}
    route = {"train_deg": worst["train_deg"], "elevation_deg": worst["elevation_deg"],
             "expected_total_load_N": worst["load_N"], "branches": dict(branch)}
    if moves["lower"] == moves["upper"]:
        route["note"] = ("both guides move with the same angle: no witness slew (the envelope "
                         "combines their maxima and is an upper bound)")
        return None, route
    steps = {}
    for axis in ("train", "elevation"):
        values = axes[axis]
        steps[axis] = float(np.min(np.diff(values))) if values.size > 1 else 1.0
    position = {"train": config.assembly.train, "elevation": config.assembly.elevation}
    routes = {name: guide_route(guides[name].reach, branch[name], target[moves[name]])
              for name in GUIDES}
    for name in GUIDES:
        position[moves[name]] = routes[name][0]
    rows = [(position["train"], position["elevation"])]
    waypoints = {}
    for name in GUIDES:
        reach = guides[name].reach
        axis = moves[name]
        points = routes[name]
        waypoints[name] = {"axis": axis, "waypoints_deg": [round(p, 6) for p in points],
                           "start_branch": reach.witness_start[branch[name]],
                           "folds": witness_steps(reach, branch[name])}
        if reach.witness_start[branch[name]] != reach.start_branches[0]:
            twin = reach.witness_start[branch[name]]
            waypoints[name]["note"] = (
                f"starts on branch {twin}, which ties at the assembly with branch "
                f"{reach.start_branches[0]} (the one feedload path takes there)"
                + (f": the slew starts at {points[0]:g} deg, where branch {twin} is the "
                   "lowest minimum and which it reaches from the assembly without a fold"
                   if points[0] != reach.angles_deg[reach.start_index] else
                   ": no angle was found where it is the lowest, so feedload path will not "
                   "follow this witness"))
        for a, b in pairwise(points):
            for value in _leg(a, b, steps[axis])[1:]:
                position[axis] = float(value)
                rows.append((position["train"], position["elevation"]))
    import pandas as pd
    table = pd.DataFrame(rows, columns=["train_deg", "elevation_deg"])
    travel = np.abs(np.diff(table.to_numpy(), axis=0)).max(axis=1)
    # every leg moves (guide_route); a row that still repeats the one before is the same
    # point twice and goes, since feedload path takes time_s strictly increasing
    keep = np.concatenate([[True], travel > 0])
    table, travel = table[keep].reset_index(drop=True), travel[keep[1:]]
    # nominal slew rate 1 deg/s on the axis that moves
    table.insert(0, "time_s", np.concatenate([[0.0], np.cumsum(travel)]))
    route["guides"] = waypoints
    route["points"] = len(table)
    return table, route
