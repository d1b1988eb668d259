"""Certified minimum-energy attitude of one guide (docs/model.md section 4, docs/solver.md).

:func:`solve_branches` runs the search's stages on one guide, each in its own module:

1. the multi-start at anchors, direct and on coarse twins (:mod:`feedload.solver.multistart`);
2. continuation along the angle axis (:mod:`feedload.solver.continuation`), linking the
   minima into branches (:mod:`feedload.solver._branch_graph`);
3. with joint stops, the last resort at angles still without a minimum
   (:mod:`feedload.solver.stops`);
4. the folds and where the guide lands past each (:mod:`feedload.solver.folds`);
5. the certificate of every minimum at every requested angle, and the lowest
   (:mod:`feedload.solver.certify`).

Each work item (one anchor's starts, one walk) is independent of how the items are
shared out (:mod:`feedload.solver._parallel`), so the result does not depend on
``workers``. The knobs (``seeds``, ``anchor_spacing_deg``, ...) are the fields of
:class:`feedload.solver.options.SolverOptions`; the problem and result records are in
:mod:`feedload.solver.problem` and :mod:`feedload.solver.results`.
"""

from __future__ import annotations

import numpy as np

from feedload import arguments
from feedload.solver import pieces
from feedload.solver._branch_graph import BranchGraph
from feedload.solver.certify import requested_solutions
from feedload.solver.continuation import continue_branches, seed_branches, share_full_turns
from feedload.solver.folds import fold_records, follow_folds
from feedload.solver.multistart import anchor_angles, multi_start
from feedload.solver.options import SolverOptions
from feedload.solver.options import resolve as resolve_options
from feedload.solver.problem import GuideProblem, reach_refusals
from feedload.solver.records import Search
from feedload.solver.results import Fold, GuideBranches, GuideSolution
from feedload.solver.stops import stops_last_resort

__all__ = ["DEFAULT_SEARCH_HALF_WIDTH_DEG", "Fold", "GuideBranches", "GuideProblem",
           "GuideSolution", "solve_branches", "solve_guide"]


#: half-width [deg] of the range searched around a narrow request (see solve_branches)
DEFAULT_SEARCH_HALF_WIDTH_DEG = 180.0


def solve_guide(problem: GuideProblem, angles_deg, **options) -> list[GuideSolution]:
    """Lowest certified minimum of a guide at each angle (see :func:`solve_branches`).

    Returns
    -------
    list of GuideSolution, one per entry of ``angles_deg``, in order.
    """
    return solve_branches(problem, angles_deg, folds=False, **options).solutions


def solve_branches(problem: GuideProblem, angles_deg, *, options: SolverOptions | None = None,
                   workers: int = 1, progress=None, folds: bool = True,
                   search_range_deg=None, **changes) -> GuideBranches:
    """Every minimum a guide has at each angle, its branches and folds, and the lowest.

    The stages: :func:`feedload.solver.multistart.multi_start` at the anchors,
    :func:`feedload.solver.continuation.continue_branches` along the angle axis,
    :func:`feedload.solver.stops.stops_last_resort` (guides with stops),
    :func:`feedload.solver.folds.follow_folds`, then
    :func:`feedload.solver.certify.requested_solutions` and
    :func:`feedload.solver.folds.fold_records`.

    Parameters
    ----------
    problem : GuideProblem
    angles_deg : array_like
        Guide angles [deg] (train for a guide that moves with train, else elevation).
    options : SolverOptions or mapping or None
        The solver's knobs (None: the defaults, :class:`feedload.solver.options.SolverOptions`).
    workers : int or map-like callable
        Threads (-1: every core), or a callable ``workers(function, iterable)`` that maps
        like the built-in ``map``, e.g. ``concurrent.futures.ThreadPoolExecutor().map``.
        The work items are closures over the compiled kernels, so the map must run them in
        this process (threads, not processes). The result does not depend on it.
    progress : callable(stage, done, total) or None
        Called as each work item of a stage ('multi-start', 'continuation', 'folds',
        'certificates') finishes.
    folds : bool
        Locate folds and the minimum the guide lands on past each (costs one descent
        per fold).
    search_range_deg : (float, float) or None
        Range [deg] over which to search and continue minima even where no answer is
        requested: a single angle is then solved as robustly as within a sweep of that
        range (minima found anywhere in it are followed to the angle). None: the requested
        range, widened to DEFAULT_SEARCH_HALF_WIDTH_DEG either side of its centre when it is
        narrower than that.
    **changes
        Single options replacing those of ``options`` (e.g. ``seeds=192``); a name that is
        no option raises :class:`feedload.solver.options.SolverOptionError`.

    Returns
    -------
    GuideBranches
    """
    requested = arguments.branches_request(problem, angles_deg, workers, progress, folds,
                                           search_range_deg)  # refused before any solve
    options = resolve_options(options, **changes)
    requested = np.round(requested, 10)
    refused = reach_refusals(problem, requested)
    if refused and len(refused) == requested.size:
        return GuideBranches(
            solutions=[GuideSolution(angle_deg=float(a), success=False, message=refused[a])
                       for a in requested], minima=[[] for _ in requested], folds=[])
    if search_range_deg is None and np.ptp(requested) < 2 * DEFAULT_SEARCH_HALF_WIDTH_DEG:
        centre = 0.5 * (requested.min() + requested.max())
        search_range_deg = (centre - DEFAULT_SEARCH_HALF_WIDTH_DEG,
                            centre + DEFAULT_SEARCH_HALF_WIDTH_DEG)
    span = requested if search_range_deg is None else np.concatenate(
        [requested, np.asarray(search_range_deg, dtype=float)])
    anchors = anchor_angles(span, options.anchor_spacing_deg)
    grid_deg = np.unique(np.concatenate([requested, anchors]))
    anchor_index = np.searchsorted(grid_deg, anchors)
    graph = BranchGraph(grid_deg.size, problem.n_joints * float(np.sum(problem.stiffness)))
    search = Search(problem, options, np.radians(grid_deg), requested, graph, [],
                    np.radians(options.max_joint_step_deg), workers, progress)

    searched = multi_start(search, anchor_index)
    support, tasks = seed_branches(search, anchor_index, searched)
    continue_branches(search, tasks, anchor_index,
                      [[hit.minimum for hit in found] for found in searched])
    share_full_turns(search)
    stop_messages = {}
    if problem.has_limits:
        stop_messages = stops_last_resort(search, lookup_index(grid_deg), refused)
    landings, refined = follow_folds(search) if folds else ({}, {})
    share_full_turns(search)  # the landings' branches too
    branch_of = search.nodes.branch_ids()
    solutions, all_minima = requested_solutions(search, lookup_index(grid_deg), branch_of,
                                                support, refused, stop_messages)
    fold_list = fold_records(search, branch_of, landings, refined) if folds else []
    return pieces.with_shapes(problem, GuideBranches(solutions=solutions, minima=all_minima,
                                                     folds=fold_list))


def lookup_index(grid_deg):
    """Grid index of each grid angle [deg]."""
    return {value: i for i, value in enumerate(grid_deg)}
