"""Design envelope: the branches a guide can really be on, and the worst load it can see.

A bistable guide stays on the branch its history put it on and snaps only where that
branch ends (a fold). The rule, applied to the branches and folds of a sweep
(:class:`feedload.solver.GuideBranches`):

- at the assembly direction each guide is on its lowest minimum (when two minima tie to
  ``TIE_RTOL`` both are taken as possible: either could be the one fitted);
- on a branch the guide can move to every angle of that branch's existence within the
  swept range (the mount's arc);
- at a fold it lands on the branch the energy descent from the fold shape finds
  (``Fold.lands_on_branch_id``). The snap is quasi-static: dynamic overshoot, which could
  carry the guide over an energy barrier to another minimum, is outside this model;
- the reachable branches are the closure of this rule.

The angle axes do not wrap: a train range of -180..180 is an arc with stops at both ends
(the lower guide would wind a further turn otherwise), just as ``feedload path`` moves.

A branch that ends at the edge of the guide's reach (``Fold.reach_edge``: past it no shape
inside the joint limits holds the end pose) has no landing and needs none; it is noted.

Where a fold's landing is unknown (the descent failed, or reached a minimum that no branch
of the sweep holds) the envelope assumes, conservatively, that the guide may land on every
branch present at the first swept angle past the fold, and says so (``complete`` False).

The first part of this module works on GuideBranches only; :func:`sweep_envelope` adds the
loads (paper: per-guide maxima summed; capstan: the tension marched for every combination
of reachable branches) and the witness slew; :func:`direction_reach` reads the branch
graph of ``feedload point``'s solve.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from feedload import loads
from feedload.mount import (
    GUIDES,
    capstan_tensions,
    guide_entry_load,
    search_range,
    upper_depends_on_train,
)
from feedload.solver import TIE_RTOL, same_shape
from feedload.solver.pieces import solution_centres
from feedload.workflows.derived import per_branch_set
from feedload.workflows.fittings import GuideShapes, candidate_shapes, point_bend
from feedload.workflows.point import solve_guides
from feedload.workflows.witness import witness_slew, witness_steps

if TYPE_CHECKING:  # pandas loads where a sweep's tables are made, not for ``point``
    import pandas as pd

#: what the envelope assumes, in words (summary.json, report)
ASSUMPTION = ("quasi-static snap: past a fold the guide lands where the energy descent from "
              "the fold shape takes it; dynamic overshoot is outside this model. Angles do not "
              "wrap: the swept range is the mount's arc, with stops at both ends.")

#: two shapes are the same minimum when no joint coordinate differs by more than this
MATCH_TOL = 1e-5

#: loads that agree to this (relative) are equal: mirror twins, computed in round-off
LOAD_TIE_RTOL = 1e-9


# ----------------------------------------------------------------------------- branch graph


@dataclass
class GuideReach:
    """Which branches of one guide are reachable from the assembly state, and how.

    Attributes
    ----------
    angles_deg : ndarray  Swept angles [deg]
    assembly_deg : float  Assembly angle [deg] (the config's)
    start_index : int  Swept angle that stands for the assembly (nearest to it)
    start_branches : list of int  Lowest minimum there; the first is the one the solver
        reports (and ``feedload path`` starts on), the others tie with it
    reachable : list of int  Branch ids, sorted
    unreachable : list of int  Stable branches found in the sweep that are not reachable
    witness : dict int -> list of Fold  For each reachable branch: the folds, in order,
        that take the guide there from its start branch (empty: a start branch)
    witness_start : dict int -> int  The start branch of each witness
    present : dict int -> ndarray of bool  Where (per swept angle) each branch has a minimum
    assumed : list of str  Folds whose landing is not known, and what was assumed
    notes : list of str
    known : list of int or None  When some landing was assumed: the branches reachable
        through folds whose landing is known only (what the envelope would be without
        the assumption); None when nothing was assumed
    sole_lowest : list of int or None  Per swept angle: the branch of the lowest minimum when
        no other minimum ties with it (where a slew that starts there starts)
    """

    angles_deg: np.ndarray
    assembly_deg: float
    start_index: int | None
    start_branches: list
    reachable: list
    unreachable: list
    witness: dict
    witness_start: dict
    present: dict
    assumed: list = field(default_factory=list)
    notes: list = field(default_factory=list)
    sole_lowest: list = field(default_factory=list)
    known: list | None = None  # reachable through folds of known landing only (None: all)

    @property
    def complete(self) -> bool:
        """Every fold met on the way has a known landing."""
        return not self.assumed

    def reachable_at(self, index) -> list:
        """Reachable branch ids with a minimum at swept angle ``index``."""
        return [b for b in self.reachable if self.present[b][index]]


def branch_presence(branches, count) -> dict:
    """Branch id -> bool array (count,): swept angles where the branch has a minimum."""
    present = {}
    for i, minima in enumerate(branches.minima):
        for m in minima:
            if m.branch_id is not None:
                present.setdefault(int(m.branch_id), np.zeros(count, dtype=bool))[i] = True
    return present


def fitted_index(angles_deg, assembly_deg, among=None) -> int:
    """The swept angle that stands for the assembly angle ``assembly_deg`` [deg]: the index
    of the nearest of ``angles_deg`` [deg] (the earlier one on a tie), among the indices
    ``among`` (default: every angle). The sweep and ``feedload validate`` both take it."""
    angles = np.asarray(angles_deg, dtype=float)
    among = range(angles.size) if among is None else among
    return min(among, key=lambda i: (abs(angles[i] - assembly_deg), i))


def reachable_branches(branches, angles_deg, assembly_deg) -> GuideReach:
    """The closure of the reach rule (module docstring) from the assembly angle.

    Parameters
    ----------
    branches : feedload.solver.GuideBranches  Of a sweep with folds located
    angles_deg : array_like  The swept angles [deg], in the order of ``branches.minima``
    assembly_deg : float  Angle [deg] at which the guide is fitted
    """
    angles = np.asarray(angles_deg, dtype=float)
    present = branch_presence(branches, angles.size)
    notes = []
    solved = [i for i, minima in enumerate(branches.minima) if minima]
    if not solved:
        return GuideReach(angles, float(assembly_deg), None, [], [], sorted(present), {}, {},
                          present, notes=["no minimum at any swept angle"])
    start = fitted_index(angles, assembly_deg, solved)
    if not angles.min() <= assembly_deg <= angles.max():
        notes.append(f"assembly angle {assembly_deg:g} deg lies outside the swept range "
                     f"{angles.min():g}..{angles.max():g} deg: the guide is taken as fitted at "
                     f"the nearest swept angle, {angles[start]:g} deg")
    elif abs(angles[start] - assembly_deg) > 1e-9:
        notes.append(f"assembly angle {assembly_deg:g} deg is not a swept angle with a "
                     f"minimum: the guide is taken as fitted at {angles[start]:g} deg, the "
                     "nearest one")
    minima = branches.minima[start]
    lowest = minima[0].energy_J
    starts = [int(m.branch_id) for m in minima
              if m.energy_J <= lowest * (1 + TIE_RTOL) + 1e-300 and m.branch_id is not None]
    if len(starts) > 1:
        notes.append(f"at the assembly angle branches {', '.join(map(str, starts))} tie for the "
                     "lowest minimum: each is taken as a possible assembly state")
    witness = {b: [] for b in starts}
    witness_start = {b: b for b in starts}
    assumed = []
    known = set(starts)  # reached through folds whose landing is known
    queue = deque(starts)
    while queue:
        branch = queue.popleft()
        for fold in branches.folds:
            if fold.branch_id != branch:
                continue
            if getattr(fold, "reach_edge", False):
                # no shape past it at all: nothing to land on, and nothing to assume
                notes.append(f"branch {branch} ends at the edge of the guide's reach at "
                             f"{fold.angle_deg:.3f} deg moving "
                             f"{'up' if fold.direction > 0 else 'down'}: past it no shape "
                             "inside the joint limits holds the end pose")
                continue
            if fold.lands_on_branch_id is not None:
                landings = [int(fold.lands_on_branch_id)]
            else:
                landings = _branches_past(fold, angles, present)
                assumed.append(
                    f"fold of branch {branch} at {fold.angle_deg:.3f} deg moving "
                    f"{'up' if fold.direction > 0 else 'down'}: landing not known "
                    f"({fold.message or 'no branch of the sweep holds it'}); assumed it may "
                    "land on any branch present past it: "
                    + (", ".join(map(str, landings)) or "none")
                    + " (a minimum that no branch holds is not in the envelope)")
            if fold.lands_on_branch_id is not None and branch in known:
                known.add(int(fold.lands_on_branch_id))
            for landed in landings:
                if landed not in witness:
                    witness[landed] = witness[branch] + [fold]
                    witness_start[landed] = witness_start[branch]
                    queue.append(landed)
    reachable = sorted(witness)
    unreachable = sorted(set(present) - set(reachable))
    sole = []
    for minima in branches.minima:
        unique = minima and minima[0].branch_id is not None and (
            len(minima) == 1
            or minima[1].energy_J > minima[0].energy_J * (1 + TIE_RTOL) + 1e-300)
        sole.append(int(minima[0].branch_id) if unique else None)
    # a branch first reached through an assumed landing can hand a known landing on: close
    # the known set over the folds once more
    grew = True
    while grew:
        grew = False
        for fold in branches.folds:
            if fold.branch_id in known and fold.lands_on_branch_id is not None \
                    and int(fold.lands_on_branch_id) not in known:
                known.add(int(fold.lands_on_branch_id))
                grew = True
    return GuideReach(angles, float(assembly_deg), start, starts, reachable, unreachable,
                      witness, witness_start, present, assumed, notes, sole,
                      None if not assumed else sorted(known))


def preference(reach: GuideReach, branch) -> tuple:
    """Sort key among branches of equal load: a witness from the branch ``feedload path``
    starts on first, then the fewest folds, then the branch id."""
    return (reach.witness_start[branch] != reach.start_branches[0],
            len(reach.witness[branch]), branch)


def _branches_past(fold, angles, present):
    """Branches with a minimum at the first swept angle past ``fold`` in its direction."""
    past = np.flatnonzero(angles * fold.direction > fold.angle_deg * fold.direction)
    if not past.size:
        return []
    index = past[np.argmin(np.abs(angles[past] - fold.angle_deg))]
    return sorted(b for b, where in present.items() if where[index] and b != fold.branch_id)


def reach_record(reach: GuideReach) -> dict:
    """A guide's reachable branches for summary.json (lists of its own: a sweep's reach
    may be shared, :func:`feedload.workflows.derived.per_branch_set`)."""
    return {
        "assembly_angle_deg": reach.assembly_deg,
        "start_angle_deg": (None if reach.start_index is None
                            else float(reach.angles_deg[reach.start_index])),
        "start_branches": list(reach.start_branches),
        "reachable_branches": list(reach.reachable),
        "unreachable_stable_branches": list(reach.unreachable),
        "witness": {str(b): {"start_branch": reach.witness_start[b],
                             "folds": witness_steps(reach, b)}
                    for b in reach.reachable},
        "complete": reach.complete,
        "assumed": list(reach.assumed),
        "notes": list(reach.notes),
    }


# ----------------------------------------------------------------------------- loads


@dataclass
class GuideEnvelope:
    """Per swept angle of one guide: the reachable minima, their shapes and paper loads."""

    reach: GuideReach
    centres: list      # per angle: list of (branch id, centres (n, 3), paper load [N])
    max_load_N: np.ndarray
    max_branch: list
    shapes: GuideShapes | None = None  # the reachable minima's reactions and bends

    @property
    def ok(self) -> np.ndarray:
        return np.isfinite(self.max_load_N)


def _candidates(problem, branches, reach) -> list:
    """The minima of reachable branches: (angle index, rank among the angle's minima,
    branch id, centres (n, 3) [m]) in angle order, then the solver's order."""
    candidates = []
    for i, minima in enumerate(branches.minima):
        allowed = set(reach.reachable_at(i))
        candidates += [(i, rank, int(m.branch_id), m) for rank, m in enumerate(minima)
                       if m.branch_id is not None and int(m.branch_id) in allowed]
    if not candidates:
        return []
    centres = solution_centres(problem, [m for _, _, _, m in candidates])
    return [(i, rank, branch, c) for (i, rank, branch, _), c in zip(candidates, centres)]


def guide_envelope(config, problem, branches, frictions, angles_deg,
                   assembly_deg) -> GuideEnvelope:
    """Reachable branches of one guide and, per angle, the largest paper load among them;
    ``frictions`` is the friction [N] of every minimum, per angle
    (:func:`feedload.workflows.sweep.minimum_frictions`)."""
    # the assembly angle is not the belt's: a study of chain.* reaches the same branches
    reach = per_branch_set(problem, branches, ("reach", float(assembly_deg)),
                       lambda: reachable_branches(branches, angles_deg, assembly_deg))
    candidates = per_branch_set(problem, branches, ("candidates", float(assembly_deg)),
                            lambda: _candidates(problem, branches, reach))
    entry = guide_entry_load(config, problem.name)
    best, best_branch = np.full(len(branches.minima), np.nan), []
    per_angle = [[] for _ in branches.minima]
    for i, rank, branch, c in candidates:
        per_angle[i].append((branch, c, float(frictions[i][rank]) + entry))
    for i, rows in enumerate(per_angle):
        if rows:
            top = max(r[2] for r in rows)
            # equal loads (mirror twins): the branch whose witness is easiest to follow
            tied = [r for r in rows if r[2] >= top - LOAD_TIE_RTOL * abs(top)]
            chosen = min(tied, key=lambda r: preference(reach, r[0]))
            best[i] = chosen[2]
            best_branch.append(chosen[0])
        else:
            best_branch.append(None)
    shapes = per_branch_set(problem, branches, ("shapes", float(assembly_deg)),
                            lambda: candidate_shapes(branches, candidates, problem.weights))
    return GuideEnvelope(reach, per_angle, best, best_branch, shapes)


@dataclass
class Envelope:
    """What a sweep adds for the envelope: per-guide columns, map columns, summary, witness."""

    guides: dict           # name -> GuideEnvelope
    guide_columns: dict    # name -> {column: values per swept angle}
    cell_columns: dict     # column -> values per map cell (train-major, as loadmap)
    summary: dict
    witness: pd.DataFrame | None


def _nullable_ints(values):
    """An object array of ints and None as a pandas Int64 array (None: missing)."""
    import pandas as pd
    missing = np.equal(values, None).astype(bool)
    return pd.arrays.IntegerArray(np.where(missing, 0, values).astype(np.int64), missing)


def sweep_envelope(config, probs, branches, frictions, axes, models, loadmap) -> Envelope:
    """The design envelope of a sweep.

    Parameters
    ----------
    config : feedload.config.Config
    probs : dict name -> GuideProblem
    branches : dict name -> GuideBranches  The sweep's, with folds located
    frictions : dict name -> list of ndarray  The friction [N] of every minimum, per angle
        (:func:`feedload.workflows.sweep.minimum_frictions`)
    axes : dict {'train', 'elevation'} -> ndarray [deg]  The swept angles
    models : tuple of 'paper' / 'capstan'  The first is the headline model
    loadmap : DataFrame  The sweep's map (lowest-branch totals, ``ok``), train-major

    Returns
    -------
    Envelope
    """
    import pandas as pd

    from feedload.loadmap import slack_column, slack_mask
    assembly = config.assembly
    moves = {name: config.guides[name].moves_with for name in GUIDES}
    guides = {name: guide_envelope(config, probs[name], branches[name], frictions[name],
                                   axes[moves[name]], getattr(assembly, moves[name]))
              for name in GUIDES}
    guide_columns = {name: {
        "reachable_max_load_N": g.max_load_N,
        "reachable_max_branch": pd.array(g.max_branch, dtype="Int64"),
        "reachable_branch_ids": [[b for b, _, _ in rows] for rows in g.centres],
    } for name, g in guides.items()}
    shape = (axes["train"].size, axes["elevation"].size)
    pick = {name: ((slice(None), None) if moves[name] == "train" else (None, slice(None)))
            for name in GUIDES}
    cell_ok = np.ones(shape, dtype=bool)
    for name in GUIDES:
        cell_ok &= np.broadcast_to(guides[name].ok[pick[name]], shape)
    cell_ok &= loadmap["ok"].to_numpy(dtype=bool).reshape(shape)
    totals, pairs = {}, {}
    if "paper" in models:
        total = np.zeros(shape)
        for name in GUIDES:
            total = total + guides[name].max_load_N[pick[name]]
        totals["paper"] = np.where(cell_ok, total, np.nan)
        pairs["paper"] = tuple(np.broadcast_to(
            np.array(guides[name].max_branch, dtype=object)[pick[name]], shape)
            for name in GUIDES)
    slack = None
    if "capstan" in models:
        totals["capstan"], pairs["capstan"], slack = _capstan_envelope(config, guides, axes,
                                                                       shape, cell_ok)
    headline = models[0]
    known_max = None
    if "paper" in models and any(g.reach.known is not None for g in guides.values()):
        # what the paper design value would be without the assumed landings: how much the
        # assumption can change it
        known_total = np.zeros(shape)
        for name, g in guides.items():
            allowed = set(g.reach.reachable if g.reach.known is None else g.reach.known)
            best = np.array([max((load for b, _, load in rows if b in allowed),
                                 default=np.nan) for rows in g.centres])
            known_total = known_total + best[pick[name]]
        known_total = np.where(cell_ok, known_total, np.nan)
        known_max = float(np.nanmax(known_total)) if np.isfinite(known_total).any() else None
    lowest = loadmap["total_load_N"].to_numpy(dtype=float).reshape(shape)
    # each model's lowest-branch map, to compare its envelope with; a slack cell's capstan
    # tension is not a load (feedload.loadmap.SLACK_NOTE), so it is compared with nothing
    lowest_of = {"paper": lowest} if "paper" in models else {}
    if "capstan" in models:
        lowest_of["capstan"] = np.where(
            slack_mask(loadmap).to_numpy().reshape(shape), np.nan,
            loadmap["tension_N"].to_numpy(dtype=float).reshape(shape))
        if headline == "capstan":
            lowest = lowest_of["capstan"]
    cells = {"envelope_total_load_N": totals[headline].ravel()}
    if len(models) > 1:
        cells["envelope_paper_total_load_N"] = totals["paper"].ravel()
        cells["envelope_tension_N"] = totals["capstan"].ravel()
    cells["envelope_excess_N"] = (totals[headline] - lowest).ravel()
    for k, name in enumerate(GUIDES):
        cells[f"envelope_{name}_branch"] = _nullable_ints(pairs[headline][k].ravel())
    cells["envelope_ok"] = cell_ok.ravel()
    if slack is not None:
        cells["envelope_slack"] = slack_column(slack, cell_ok)

    summary = {"assumption": ASSUMPTION,
               "assembly": {"train_deg": assembly.train, "elevation_deg": assembly.elevation},
               "train_wraps": False,
               "complete": all(g.reach.complete for g in guides.values()),
               "guides": {name: reach_record(g.reach) for name, g in guides.items()},
               "models": {}}
    for model in models:
        summary["models"][model] = _model_summary(totals[model], lowest_of[model],
                                                  pairs[model], axes, guides)
    if "paper" in models and not summary["complete"]:
        summary["models"]["paper"]["known_landings_max_N"] = known_max
    witness = None
    worst = summary["models"][headline].get("max")
    if worst is not None:
        witness, route = witness_slew(config, guides, worst, axes)
        summary["witness_slew"] = route
    return Envelope(guides, guide_columns, cells, summary, witness)


def _capstan_envelope(config, guides, axes, shape, cell_ok):
    """Largest capstan tension at each cell over every pair of reachable branches on which
    the belt stays taut (the lower guide on train, the upper on elevation:
    config.check_load_model sees to it), the pair, and where some reachable pair leaves
    the belt slack. A slack pair's tension is not a load (feedload.loadmap.SLACK_NOTE): it
    is not a candidate for the worst load, and a cell whose pairs are all slack has none."""
    lower, upper = guides["lower"], guides["upper"]
    widest = {name: max([len(r) for r in guides[name].centres] + [0]) for name in GUIDES}
    best = np.full(shape, -np.inf)
    slack = np.zeros(shape, dtype=bool)
    best_pair = (np.full(shape, None, dtype=object), np.full(shape, None, dtype=object))
    for k in range(widest["lower"]):
        lower_c, lower_b, lower_has = _slot(lower, k)
        if not lower_has.any():
            continue
        for p in range(widest["upper"]):
            upper_c, upper_b, upper_has = _slot(upper, p)
            if not upper_has.any():
                continue
            lower_march, march = capstan_tensions(config, lower_c, upper_c, axes["train"])
            both = lower_has[:, None] & upper_has[None, :]
            pair_slack = both & (np.asarray(lower_march.slack) | np.asarray(march.slack))
            slack |= pair_slack
            tension = np.where(both & ~pair_slack,
                               np.asarray(march.exit_tension, dtype=float), -np.inf)
            better = tension > best
            best = np.where(better, tension, best)
            best_pair[0][better] = np.broadcast_to(lower_b[:, None], shape)[better]
            best_pair[1][better] = np.broadcast_to(upper_b[None, :], shape)[better]
    best = np.where(cell_ok & np.isfinite(best), best, np.nan)
    return best, best_pair, slack & cell_ok


def _slot(guide, k):
    """The k-th reachable minimum per angle: centres (A, n, 3), branch ids, has-one mask."""
    rows = guide.centres
    template = next((r[0][1] for r in rows if r), None)
    has = np.array([len(r) > k for r in rows])
    centres = np.stack([r[k][1] if len(r) > k else np.zeros_like(template) for r in rows])
    branch = np.array([r[k][0] if len(r) > k else None for r in rows], dtype=object)
    return centres, branch, has


def _worst_cell(total, pair, guides):
    """(i, j) of the largest envelope load; among cells equal to round-off (a mirror pair)
    the one whose branches' witnesses ``feedload path`` can follow, with the fewest folds."""
    finite = np.isfinite(total)
    top = float(np.max(total[finite]))
    candidates = np.argwhere(finite & (total >= top - LOAD_TIE_RTOL * abs(top)))

    def key(cell):
        i, j = cell
        keys = [preference(guides[name].reach, int(pair[k][i, j]))
                for k, name in enumerate(GUIDES) if pair[k][i, j] is not None]
        return (sum(k[0] for k in keys), sum(k[1] for k in keys), i, j)

    return tuple(int(x) for x in min(candidates, key=key))


def _model_summary(total, lowest, pair, axes, guides) -> dict:
    """Largest envelope load, and where it exceeds the lowest-branch map (headline model)."""
    out = {}
    finite = np.isfinite(total)
    if not finite.any():
        return out
    i, j = _worst_cell(total, pair, guides)
    out["max"] = {"load_N": float(total[i, j]), "train_deg": float(axes["train"][i]),
                  "elevation_deg": float(axes["elevation"][j]),
                  "lower_branch": None if pair[0][i, j] is None else int(pair[0][i, j]),
                  "upper_branch": None if pair[1][i, j] is None else int(pair[1][i, j])}
    if lowest is not None:
        out["max"]["lowest_branch_total_load_N"] = float(lowest[i, j])
        excess = total - lowest
        good = np.isfinite(excess)
        # round-off: the same minimum's load computed twice agrees to far below 1e-9 N
        above = good & (excess > 1e-9 * np.maximum(1.0, np.abs(lowest)))
        below = good & (excess < -1e-9 * np.maximum(1.0, np.abs(lowest)))
        out["cells_above_lowest"] = int(above.sum())
        out["cells_below_lowest"] = int(below.sum())
        if above.any():
            a, b = np.unravel_index(int(np.argmax(np.where(above, excess, -np.inf))), total.shape)
            out["max_excess"] = {"excess_N": float(excess[a, b]),
                                 "train_deg": float(axes["train"][a]),
                                 "elevation_deg": float(axes["elevation"][b]),
                                 "envelope_load_N": float(total[a, b]),
                                 "lowest_branch_load_N": float(lowest[a, b])}
    return out


# ----------------------------------------------------------------------------- one direction


def direction_reach(config, train_deg, elevation_deg, workers=-1, guides=None,
                    options=None) -> dict:
    """Reachable branches at one firing direction (for ``feedload point``).

    Each guide's branches and folds come from :func:`feedload.workflows.point.solve_guides`
    (pass its result as ``guides`` when at hand; else it is called): the solve that gave
    the direction's minima, so the branch numbers are the same.

    Returns
    -------
    dict name -> {'angle_deg', 'reach' (GuideReach), 'minima' (list of GuideSolution at
    the angle), 'reachable'}
    """
    guides = guides or solve_guides(config, train_deg, elevation_deg, workers=workers,
                                    options=options)
    out = {}
    for name in GUIDES:
        axis_name = config.guides[name].moves_with
        angle = train_deg if axis_name == "train" else elevation_deg
        assembly = getattr(config.assembly, axis_name)
        lo, hi = search_range(config, name)
        guide = guides[name]
        reach = reachable_branches(guide.branches, guide.angles_deg, assembly)
        if not lo <= angle <= hi:
            reach.notes.append(f"{axis_name} {angle:g} deg is outside the mount's arc "
                               f"{lo:g}..{hi:g} deg")
        if name == "upper" and upper_depends_on_train(config):
            reach.notes.append(
                f"the upper guide's shape depends on train here (it has weight and gravity "
                f"is not along the train axis): its branches are followed along elevation "
                f"at train {train_deg:g} deg from those it has at the assembly elevation "
                f"there; how training from the assembly moves it is not followed")
        out[name] = {"angle_deg": float(angle), "reach": reach,
                     "minima": guide.branches.minima[guide.index],
                     "reachable": reach.reachable_at(guide.index)}
    return out


def point_envelope(config, result, solved, reach, models) -> dict:
    """Mark the minima of a ``point`` result reachable or not and add the envelope there.

    Parameters
    ----------
    config : feedload.config.Config
    result : dict  :func:`feedload.workflows.point.evaluate_direction` (changed in place: each
        ``branches`` entry gets ``reachable``, each guide ``reachable_max_load_N`` and the
        bend check, :func:`feedload.workflows.fittings.point_bend`)
    solved : dict  :func:`feedload.workflows.point.solve_direction`
    reach : dict  :func:`direction_reach`
    models : tuple of 'paper' / 'capstan'

    Returns
    -------
    dict for ``result['envelope']``
    """
    chain = config.chain
    rows = {}
    for name in GUIDES:
        problem = solved[name][0]
        entry = guide_entry_load(config, name)
        allowed = set(reach[name]["reachable"])
        graph = [m for m in reach[name]["minima"]
                 if m.branch_id is not None and int(m.branch_id) in allowed]
        rows[name] = []
        for m in graph:
            centres = solution_centres(problem, [m])[0]
            load = float(loads.paper_friction(centres, chain.linear_density, chain.speed,
                                              chain.friction, problem.piece_length)) + entry
            rows[name].append((m, centres, load))
        own = solved[name][1].all_minima or [solved[name][1]]
        for record, minimum in zip(result[name].get("branches", []),
                                   [m for m in own if m.success]):
            record["reachable"] = any(
                same_shape(np.asarray(minimum.joints), np.asarray(m.joints), MATCH_TOL)
                for m, _, _ in rows[name])
        result[name]["reachable_max_load_N"] = max((r[2] for r in rows[name]), default=None)
        result[name].update(point_bend(config, name, [(int(m.branch_id), c)
                                                      for m, c, _ in rows[name]]))
    out = {"assembly": {"train_deg": config.assembly.train,
                        "elevation_deg": config.assembly.elevation},
           "assumption": ASSUMPTION,
           "complete": all(reach[name]["reach"].complete for name in GUIDES),
           "notes": [f"{name}: {note}"
                     for name in GUIDES
                     for note in reach[name]["reach"].notes + reach[name]["reach"].assumed]}
    ok = all(rows[name] for name in GUIDES)
    if ok and "paper" in models:
        out["paper_total_load_N"] = sum(max(r[2] for r in rows[name]) for name in GUIDES)
    if ok and "capstan" in models:
        # as the sweep's envelope: the worst tension over the pairs on which the belt stays
        # taut (a slack belt's tension is not a load); ``slack`` says some pair is slack
        tension, slack = -np.inf, False
        for _, lower_c, _ in rows["lower"]:
            for _, upper_c, _ in rows["upper"]:
                lower_march, march = capstan_tensions(config, lower_c[None], upper_c[None],
                                                      [result["train_deg"]])
                if bool(np.ravel(lower_march.slack)[0] or np.ravel(march.slack)[0]):
                    slack = True
                    continue
                tension = max(tension, float(np.ravel(march.exit_tension)[0]))
        out["tension_N"] = tension if np.isfinite(tension) else None
        out["slack"] = slack
    out["total_load_N"] = (None if not ok else out["paper_total_load_N"]
                           if models[0] == "paper" else out["tension_N"])
    return out
