"""What the fittings and the links of each guide see over a sweep: the largest reactions at
both fittings and the tightest bend, over the branches the guide can be on
(docs/solver.md, "Reachable branches and the design envelope").

Like the design value, both are taken over every reachable minimum at each angle, not the
lowest one only: a guide keeps its branch until that branch folds, so any reachable shape
is one it can be in. A sweep without an envelope (no folds) has no reach; it is then taken
over the lowest minima, and says so (``over``).

Each minimum's reactions and bend come from :mod:`feedload.fittings`; they depend on the
shapes alone, so :func:`feedload.workflows.envelope.guide_envelope` builds them once per
branch set (:func:`feedload.workflows.derived.per_branch_set`). The bend limit
(``guides.*.min_bend_radius``) is applied here, afresh for each config.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from feedload.fittings import fitting_reactions, tightest_bend
from feedload.mount import GUIDES
from feedload.solver.pieces import solution_centres

#: ``over`` of the summaries: which minima the extremes are taken over
OVER_REACHABLE = "every minimum of the branches reachable from the assembly"
OVER_LOWEST = ("the lowest minimum at each angle (the sweep has no design envelope, so the "
               "reachable branches are not known)")

#: ties between values that agree to this (relative) are mirror twins, computed in
#: round-off (as LOAD_TIE_RTOL of the envelope)
TIE_RTOL = 1e-9

#: each fitting, the rows of :attr:`GuideShapes.reactions` of its force, and the piece its
#: moment is about
FITTINGS = (("start", 0, "B_0"), ("end", 2, "B_{n-1}"))

#: the frame each guide's vectors are in (docs/model.md section 2)
FRAMES = {"lower": "ship", "upper": "turret"}


@dataclass
class GuideShapes:
    """The minima a guide can be on, one row each, with what its fittings and its links
    see (:mod:`feedload.fittings`): the reachable minima of every angle, or the lowest
    minimum of each angle for a sweep without an envelope.

    Attributes
    ----------
    index : ndarray of int (R,)  The swept angle of each row
    branch : list (R,)  Its branch id (None: not known)
    reactions : ndarray (R, 4, 3)  What the guide puts on its fittings: start force [N],
        start moment [N m] about B_0's centre, end force [N], end moment [N m] about
        B_{n-1}'s centre
    radius : ndarray (R,)  Smallest three-point bend radius [m] (inf: straight)
    piece : ndarray of int (R,)  Where it is (the circle's middle piece)
    """

    index: np.ndarray
    branch: list
    reactions: np.ndarray
    radius: np.ndarray
    piece: np.ndarray


def _shapes_of(indices, branch_ids, minima, centres, weights=None) -> GuideShapes:
    if not minima:
        return GuideShapes(np.zeros(0, dtype=int), [], np.zeros((0, 4, 3)), np.zeros(0),
                           np.zeros(0, dtype=int))
    centres = np.asarray(centres, dtype=float)
    reactions = np.stack(fitting_reactions(np.stack([m.wrench for m in minima]),
                                           centres[:, 0], centres[:, -1], centres, weights),
                         axis=1)
    radius, piece = tightest_bend(centres)
    return GuideShapes(np.asarray(indices, dtype=int), list(branch_ids), reactions, radius,
                       piece)


def candidate_shapes(branches, candidates, weights=None) -> GuideShapes:
    """:class:`GuideShapes` of the reachable minima of a branch set: ``candidates`` are
    (angle index, rank, branch id, centres (n, 3) [m]) as the envelope lists them."""
    minima = [branches.minima[i][rank] for i, rank, _, _ in candidates]
    return _shapes_of([c[0] for c in candidates], [c[2] for c in candidates], minima,
                      [c[3] for c in candidates], weights)


def lowest_shapes(problem, solutions) -> GuideShapes:
    """:class:`GuideShapes` of the lowest minimum at each angle (``solutions``, one per
    swept angle; the failed ones have no row)."""
    solved = [i for i, s in enumerate(solutions) if s.success]
    minima = [solutions[i] for i in solved]
    centres = solution_centres(problem, minima) if minima else []
    return _shapes_of(solved, [None if m.branch_id is None else int(m.branch_id)
                               for m in minima], minima, centres, problem.weights)


def _best(values, rows, prefer=None) -> int:
    """The row of ``rows`` with the largest of ``values``; among rows equal to TIE_RTOL
    (mirror twins) the one ``prefer(row)`` sorts first, then the first row."""
    top = float(np.max(values[rows]))
    tied = [r for r in rows if values[r] >= top - TIE_RTOL * abs(top)]
    return min(tied, key=lambda r: ((prefer(r) if prefer else ()), r))


def tightest_per_angle(shapes: GuideShapes, count, prefer=None):
    """Per swept angle (``count`` of them), the smallest bend radius over the rows there:
    radius [m] (NaN: no row there; inf: straight), and its branch and piece (None where
    there is no row or the shape is straight). ``prefer``: as :func:`_best`."""
    radius = np.full(count, np.nan)
    branch, piece = [None] * count, [None] * count
    for i in np.unique(shapes.index):
        rows = [int(r) for r in np.flatnonzero(shapes.index == i)]
        row = _best(-shapes.radius, rows, prefer) if np.isfinite(shapes.radius[rows]).any() \
            else rows[0]
        radius[i] = shapes.radius[row]
        if np.isfinite(radius[i]):
            branch[i], piece[i] = shapes.branch[row], int(shapes.piece[row])
    return radius, branch, piece


def fitting_summary(shapes: GuideShapes, angles, axis, frame, over, prefer=None) -> dict:
    """summary.json's ``fitting_reactions`` of one guide: per fitting the largest |F| [N]
    and |M| [N m] over the rows of ``shapes``, each with the guide angle [deg] and branch
    where it occurs and the vector there."""
    out = {"axis": axis, "frame": frame, "over": over}
    rows = list(range(len(shapes.index)))
    for name, k, piece in FITTINGS:
        record = {"moment_about": f"centre of {piece}"}
        for what, offset, unit in (("force", 0, "N"), ("moment", 1, "Nm")):
            vectors = shapes.reactions[:, k + offset]
            size = np.linalg.norm(vectors, axis=1)
            keys = (f"max_{what}_{unit}", f"max_{what}_at_angle_deg", f"max_{what}_branch",
                    f"max_{what}_vector_{unit}")
            if not rows:
                record.update(dict.fromkeys(keys))
                continue
            row = _best(size, rows, prefer)
            record.update(zip(keys, (float(size[row]), float(angles[shapes.index[row]]),
                                     shapes.branch[row], [float(x) for x in vectors[row]])))
        out[name] = record
    return out


def _ranges(angles, flags) -> list:
    """[[first, last], ...] [deg] of the runs of consecutive flagged angles."""
    out = []
    for i in np.flatnonzero(flags):
        if out and out[-1][2] == i - 1:
            out[-1][1:] = [float(angles[i]), i]
        else:
            out.append([float(angles[i]), float(angles[i]), i])
    return [r[:2] for r in out]


def bend_summary(shapes: GuideShapes, angles, axis, over, limit, too_tight,
                 prefer=None) -> dict:
    """summary.json's ``bend_radius`` of one guide: its limit [m], the smallest radius
    [m] over the rows of ``shapes`` with its guide angle [deg], branch and piece, and the
    angles that bend tighter than the limit (count and ranges [deg])."""
    finite = [r for r in range(len(shapes.index)) if np.isfinite(shapes.radius[r])]
    out = {"min_bend_radius_limit_m": limit, "axis": axis, "over": over,
           "min_radius_m": None, "at_angle_deg": None, "branch": None, "piece": None}
    if finite:
        row = _best(-shapes.radius, finite, prefer)
        out.update({"min_radius_m": float(shapes.radius[row]),
                    "at_angle_deg": float(angles[shapes.index[row]]),
                    "branch": shapes.branch[row], "piece": int(shapes.piece[row])})
    out["angles_below_limit"] = None if too_tight is None else int(np.sum(too_tight))
    out["below_limit_ranges_deg"] = None if too_tight is None else _ranges(angles, too_tight)
    return out


def point_bend(config, name, reachable) -> dict:
    """The bend check of one guide at one direction (``point --json``): the smallest bend
    radius [m] over its ``reachable`` minima there, given as (branch id, centres (n, 3)
    [m]), that minimum's branch and piece, the guide's ``min_bend_radius`` [m] and whether
    the guide can bend tighter (None without a limit or a reachable minimum)."""
    limit = config.guides[name].min_bend_radius
    out = {"reachable_min_bend_radius_m": None, "reachable_min_bend_branch": None,
           "reachable_min_bend_piece": None, "min_bend_radius_limit_m": limit,
           "bend_too_tight": None}
    if not reachable:
        return out
    radius, piece = tightest_bend(np.stack([c for _, c in reachable]))
    row = int(np.argmin(radius))
    if np.isfinite(radius[row]):
        out.update({"reachable_min_bend_radius_m": float(radius[row]),
                    "reachable_min_bend_branch": reachable[row][0],
                    "reachable_min_bend_piece": int(piece[row])})
    if limit is not None:
        out["bend_too_tight"] = bool(radius[row] < limit)
    return out


@dataclass
class ShapeChecks:
    """What a sweep adds for the fittings and bends: columns and summary."""

    guide_columns: dict    # name -> {column: values per swept angle}
    cell_columns: dict     # column -> values per map cell (train-major)
    summary: dict          # {'fitting_reactions': ..., 'bend_radius': ...}


def _row_preference(key, branches):
    """``key`` (branch id -> sort key) as a sort key of a row, whose branch is
    ``branches[row]``; None for no preference."""
    if key is None:
        return None
    return lambda row: key(branches[row])


def sweep_shape_checks(config, shapes, axes, reachable, prefer=None) -> ShapeChecks:
    """The fittings' largest reactions and the guides' tightest bends of a sweep.

    Parameters
    ----------
    config : feedload.config.Config  Its ``guides.*.min_bend_radius`` [m] are the limits
    shapes : dict name -> GuideShapes  Each guide's reachable minima, or its lowest ones
    axes : dict {'train', 'elevation'} -> ndarray [deg]  The swept angles
    reachable : bool  ``shapes`` are the reachable minima (else the lowest)
    prefer : dict name -> callable(branch id) -> sort key, or None  Among equal values
        (mirror twins), the branch to name (the envelope's :func:`preference`)
    """
    import pandas as pd
    over = OVER_REACHABLE if reachable else OVER_LOWEST
    moves = {name: config.guides[name].moves_with for name in GUIDES}
    guide_columns, flags = {}, {}
    reactions, bends = {}, {}
    for name in GUIDES:
        angles, guide = axes[moves[name]], shapes[name]
        choose = _row_preference(prefer.get(name) if prefer else None, guide.branch)
        radius, branch, piece = tightest_per_angle(guide, angles.size, choose)
        limit = config.guides[name].min_bend_radius
        too_tight = None if limit is None else np.nan_to_num(radius, nan=np.inf) < limit
        columns = {}
        if reachable:
            columns["reachable_min_bend_radius_m"] = np.where(np.isfinite(radius), radius,
                                                              np.nan)
            columns["reachable_min_bend_branch"] = pd.array(branch, dtype="Int64")
            columns["reachable_min_bend_piece"] = pd.array(piece, dtype="Int64")
        columns["bend_too_tight"] = pd.array(
            [None] * angles.size if too_tight is None else too_tight.tolist(), dtype="boolean")
        guide_columns[name] = columns
        flags[name] = too_tight
        reactions[name] = fitting_summary(guide, angles, moves[name], FRAMES[name], over,
                                          choose)
        bends[name] = bend_summary(guide, angles, moves[name], over, limit, too_tight,
                                   choose)
    shape = (axes["train"].size, axes["elevation"].size)
    cells = None
    for name in GUIDES:
        if flags[name] is None:
            continue
        pick = (slice(None), None) if moves[name] == "train" else (None, slice(None))
        here = np.broadcast_to(flags[name][pick], shape)
        cells = here if cells is None else cells | here
    count = shape[0] * shape[1]
    cell_columns = {"bend_too_tight": pd.arrays.BooleanArray(
        np.zeros(count, dtype=bool) if cells is None else np.ascontiguousarray(cells.ravel()),
        np.full(count, cells is None))}
    bends["cells_below_limit"] = None if cells is None else int(cells.sum())
    return ShapeChecks(guide_columns, cell_columns,
                       {"fitting_reactions": reactions, "bend_radius": bends})
