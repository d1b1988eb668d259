"""One firing direction (the ``point`` command): both guides solved, their loads and the
mount's, every minimum with its certificate.

- :func:`solve_guide_direction` is the one solve of a guide at an angle that every door
  answers from (the config's grid of its axis, the sweep's); :func:`solve_guide_at` gives
  its lowest minimum;
- :func:`solve_guides` solves both guides at a direction (one solve per guide, which also
  serves the reach from the assembly);
- :func:`solve_point` adds the loads (:class:`PointResult`), and
  :func:`evaluate_direction` gives its ``point --json`` document.

Each takes ``options`` (:class:`feedload.solver.options.SolverOptions`; None: the
defaults), ``workers`` (-1: every core) and ``progress``
(:mod:`feedload.workflows.progress`), as :func:`feedload.workflows.sweep.run_sweep` does.
Each refuses a bad argument (a non-finite angle, a guide other than 'lower'/'upper',
``workers=0``) before any solve with an :class:`feedload.errors.ArgumentError` naming it
(:mod:`feedload.arguments`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from feedload import arguments, loads
from feedload.mount import (
    GUIDES,
    guide_angle,
    guide_paper_loads,
    models_for,
    mount_loads,
    problems,
    search_range,
    upper_depends_on_train,
)
from feedload.solver import pieces
from feedload.solver.equilibrium import GuideBranches, GuideProblem, GuideSolution
from feedload.solver.options import resolve as resolve_options
from feedload.status import Status, first_failure
from feedload.workflows.progress import for_guide


class GuideDirection(NamedTuple):
    """One guide solved for one firing direction (:func:`solve_guides`)."""

    problem: GuideProblem      #: what was solved
    solution: GuideSolution    #: the lowest minimum at the direction, ``all_minima`` filled
    branches: GuideBranches    #: the solve it came from: branches and folds over the range
    angles_deg: np.ndarray     #: the angles of ``branches.solutions`` [deg]
    index: int                 #: where the direction's angle is in ``angles_deg``


def guide_angles(config, name, angle_deg) -> np.ndarray:
    """The angles [deg] a guide's direction is answered at: the config's grid of the guide's
    axis (the sweep's), with the direction's angle and the assembly angle added when they are
    off it.

    The grid's ends are the search range, so every minimum found in the range is followed
    to each of these angles; on the grid the solve is the sweep's own, and so are its
    minima and branch numbers."""
    moves_with = config.guides[name].moves_with
    grid = np.round(getattr(config.grid, moves_with).values(), 10)
    extra = np.round([float(angle_deg), float(getattr(config.assembly, moves_with))], 10)
    return grid if np.isin(extra, grid).all() else np.union1d(grid, extra)


def solve_guide_direction(config, name, angle_deg, workers=-1, progress=None,
                          options=None, train_deg=None) -> GuideDirection:
    """One guide at one angle, solved as every door solves it (:class:`GuideDirection`).

    The solve is the guide's over :func:`guide_angles`, with folds, taken from the solve
    cache when it has it (a sweep of the config's grid leaves it there) and kept there.
    ``progress``: callable(stage, done, total) or None; ``options``: as for
    :func:`feedload.solver.equilibrium.solve_branches`. ``train_deg`` [deg]: the train
    angle, which the upper guide's shape depends on when it has weight and gravity is not
    along the train axis (:func:`feedload.mount.upper_depends_on_train`); required then.
    """
    from feedload.io.cache import cached_branches
    config, name = arguments.config(config), arguments.guide(name)
    angle_deg = arguments.angle(angle_deg, "angle_deg")
    workers = arguments.workers(workers, map_ok=True)
    progress, options = arguments.progress(progress), resolve_options(options)
    train = 0.0
    if name == "upper" and upper_depends_on_train(config):
        if train_deg is None:
            raise arguments.ArgumentError(
                "train_deg", "is needed: the upper guide has weight and gravity is not along "
                "the train axis, so its shape depends on train as well as elevation")
        train = arguments.angle(train_deg, "train_deg")
    problem = problems(config, train)[name]
    angle = round(float(angle_deg), 10)
    angles = guide_angles(config, name, angle)
    found = cached_branches(problem, angles, workers=workers, progress=progress,
                            search_range_deg=search_range(config, name),
                            options=options)
    index = int(np.flatnonzero(angles == angle)[0])
    solution = found.solutions[index]
    solution.all_minima = found.minima[index]
    return GuideDirection(problem, solution, found, angles, index)


def solve_guide_at(config, name, angle_deg, workers=-1, progress=None,
                   options=None, train_deg=None) -> GuideSolution:
    """Lowest certified minimum of guide ``name`` at ``angle_deg`` [deg], with every minimum
    found there in ``all_minima`` (lowest first).

    The same solve as :func:`solve_point` and ``feedload point`` make for that guide
    (:func:`solve_guide_direction`): the same minima, branch numbers and cache.

    Parameters
    ----------
    config : feedload.config.Config
    name : {'lower', 'upper'}  The guide
    angle_deg : float  The guide's angle [deg]: train for a guide that moves with train,
        else elevation
    workers : int or map-like callable  Threads (-1: every core); results do not depend on it
    progress : callable(stage, done, total) or None  Called as solver work finishes
    options : feedload.solver.options.SolverOptions, mapping or None  The solver's knobs
    train_deg : float or None  Train angle [deg], needed for the upper guide when its shape
        depends on train (:func:`feedload.mount.upper_depends_on_train`)
    """
    return solve_guide_direction(config, name, angle_deg, workers, progress, options,
                                 train_deg).solution


def solve_guides(config, train_deg, elevation_deg, workers=-1, progress=None,
                 options=None) -> dict:
    """Both guides at one firing direction: name -> :class:`GuideDirection`.

    Each guide is solved by :func:`solve_guide_direction`; one solve per guide serves the
    direction's minima and the reach from the assembly
    (:func:`feedload.workflows.envelope.direction_reach`). ``progress``:
    callable(guide, stage, done, total) or None, as in
    :func:`feedload.workflows.sweep.run_sweep`.
    """
    config, train_deg, elevation_deg, workers, progress = direction_arguments(
        config, train_deg, elevation_deg, workers, progress)
    return {name: solve_guide_direction(
        config, name, guide_angle(config, name, train_deg, elevation_deg), workers,
        for_guide(progress, name), options, train_deg) for name in GUIDES}


def direction_arguments(config, train_deg, elevation_deg, workers=-1, progress=None,
                        model=None, solved=None) -> tuple:
    """The arguments of one direction's functions, checked (:mod:`feedload.arguments`):
    (config, train_deg, elevation_deg, workers, progress); ``model`` and ``solved`` are
    checked and not returned."""
    arguments.model(model)
    if solved is not None:
        arguments.per_guide(solved, "solved", "(problem, solution) pairs (solve_direction's)")
        for name in GUIDES:
            pair = solved[name]
            if not (isinstance(pair, tuple) and len(pair) == 2
                    and isinstance(pair[0], GuideProblem) and isinstance(pair[1], GuideSolution)):
                raise arguments.ArgumentError(f"solved['{name}']", "must be a (GuideProblem, "
                                              "GuideSolution) pair (solve_direction's), got "
                                              f"{arguments.shown(pair)}")
    return (arguments.config(config), arguments.angle(train_deg, "train_deg"),
            arguments.angle(elevation_deg, "elevation_deg"),
            arguments.workers(workers, map_ok=True), arguments.progress(progress))


def solve_direction(config, train_deg, elevation_deg, workers=-1, progress=None,
                    options=None) -> dict:
    """Both guides' lowest minima at one firing direction: name -> (problem, solution).

    Every minimum found is in ``solution.all_minima`` (lowest first). The solve is
    :func:`solve_guides`'s; ``workers``, ``progress`` and ``options`` as there.
    """
    return {name: (guide.problem, guide.solution) for name, guide in
            solve_guides(config, train_deg, elevation_deg, workers, progress,
                         options).items()}


@dataclass(frozen=True)
class MinimumLoads:
    """One minimum of a guide with its paper-model loads.

    Attributes
    ----------
    solution : GuideSolution  The minimum and its certificate
    friction_N : float or None  Paper friction F2 [N]; None when the solve failed
    load_N : float or None  Paper load of the guide [N]: F1 + F2 lower, F2 upper
    """

    solution: GuideSolution
    friction_N: float | None
    load_N: float | None


@dataclass(frozen=True)
class GuidePoint:
    """One guide at a firing direction: its lowest minimum, its loads, every minimum.

    Attributes
    ----------
    name : {'lower', 'upper'}  The guide
    problem : GuideProblem  What was solved
    solution : GuideSolution  The lowest certified minimum (or why none), with
        ``success``, ``status`` and ``message``
    friction_N : float or None  Paper friction F2 [N]; None when the guide failed
    load_N : float or None  Paper load of the guide [N]; None when it failed
    branches : list of MinimumLoads  Every certified minimum at this direction, lowest first
    tensions : dict  Capstan model (when computed and both guides solved): field of
        :data:`feedload.mount.TENSION_FIELDS` -> value [N], or bool for ``slack``; else empty
    """

    name: str
    problem: GuideProblem
    solution: GuideSolution
    friction_N: float | None
    load_N: float | None
    branches: list = field(default_factory=list)
    tensions: dict = field(default_factory=dict)

    @property
    def success(self) -> bool:
        return bool(self.solution.success)

    @property
    def status(self):
        return self.solution.status

    @property
    def message(self) -> str:
        return self.solution.message


@dataclass(frozen=True)
class PointResult:
    """Both guides and the mount's loads at one firing direction (``feedload point``).

    :func:`feedload.io.point_json` makes the ``point --json`` document of it.

    Attributes
    ----------
    model : {'paper', 'capstan', 'both'}  The load model asked for
    models : tuple of {'paper', 'capstan'}  The models computed; the first is the headline
    train_deg, elevation_deg : float  The firing direction [deg]
    F0_N : float  Momentum flux of the belt, rho v^2 [N]
    F1_N : float  Entry force F1 = F0 + F_f [N]
    success : bool  Both guides solved
    status : feedload.status.Status  OK, or the first failing guide's status (lower first)
    message : str  '' or which guide failed and why ('lower: ...; upper: ...')
    total_load_N : float or None  Headline load [N] (the first model's); None on failure
    paper_total_load_N : float or None  Paper model: lower + upper guide load [N]
    tension_N : float or None  Capstan model: belt tension at the automat [N]
    slack : bool or None  Capstan model: the belt goes slack in either guide
    guides : dict  'lower', 'upper' -> GuidePoint
    """

    model: str
    models: tuple
    train_deg: float
    elevation_deg: float
    F0_N: float
    F1_N: float
    success: bool
    status: Status
    message: str
    total_load_N: float | None
    paper_total_load_N: float | None
    tension_N: float | None
    slack: bool | None
    guides: dict


def solve_point(config, train_deg, elevation_deg, model=None, workers=-1, progress=None,
                options=None, solved=None) -> PointResult:
    """Both guides solved for one firing direction, with loads and certificates.

    Parameters
    ----------
    config : feedload.config.Config
    train_deg, elevation_deg : float  Firing direction [deg]
    model : {'paper', 'capstan', 'both'} or None  Load model; None takes the config's
    workers : int or map-like callable  Threads (-1: every core); results do not depend on it
    progress : callable(guide, stage, done, total) or None  Called as solver work finishes
        (:mod:`feedload.workflows.progress`)
    options : feedload.solver.options.SolverOptions, mapping or None  The solver's knobs
        (None: the defaults)
    solved : dict or None  The result of :func:`solve_direction`, when already at hand

    Returns
    -------
    PointResult  Failed guides are in it with their status and message, and no load.
    """
    config, train_deg, elevation_deg, workers, progress = direction_arguments(
        config, train_deg, elevation_deg, workers, progress, model=model, solved=solved)
    chain = config.chain
    models = models_for(config, model)
    solved = solved or solve_direction(config, train_deg, elevation_deg, workers=workers,
                                       progress=progress, options=options)
    probs = {name: solved[name][0] for name in GUIDES}
    solutions = {name: solved[name][1] for name in GUIDES}
    paper = {name: guide_paper_loads(config, probs[name], solutions[name]) for name in GUIDES}
    branches = {name: [MinimumLoads(minimum, *guide_paper_loads(config, probs[name], minimum))
                       for minimum in solutions[name].all_minima or [solutions[name]]
                       if minimum.success] for name in GUIDES}
    ok = all(solutions[name].success for name in GUIDES)
    tensions = {name: {} for name in GUIDES}
    totals = {"total_load_N": None, "paper_total_load_N": None, "tension_N": None,
              "slack": None}
    if ok:
        centres = None
        if "capstan" in models:
            centres = {name: pieces.solution_centres(probs[name], [solutions[name]])
                       for name in GUIDES}
        mount = mount_loads(config, models, train_deg,
                            ok={name: np.array([True]) for name in GUIDES},
                            load_N={name: np.array([paper[name][1]]) for name in GUIDES},
                            centres=centres)
        if "paper" in models:
            totals["paper_total_load_N"] = float(mount.paper_total_load_N[0])
        if "capstan" in models:
            for name in GUIDES:
                tensions[name] = {key: (bool(value[0]) if key == "slack" else float(value[0]))
                                  for key, value in mount.guides[name].items()}
            totals["tension_N"] = float(mount.tension_N[0])
            totals["slack"] = bool(mount.slack[0])
        # the headline load is the first model's: the config's, or paper when 'both'
        totals["total_load_N"] = float(mount.total_load_N[0])
    message = "; ".join(f"{name}: {solutions[name].message}" for name in GUIDES
                        if not solutions[name].success)
    return PointResult(
        model="both" if len(models) > 1 else models[0], models=tuple(models),
        train_deg=float(train_deg), elevation_deg=float(elevation_deg),
        F0_N=float(loads.momentum_flux(chain.linear_density, chain.speed)),
        F1_N=float(loads.entry_force(chain.linear_density, chain.speed,
                                     chain.fixed_guide_force)),
        success=ok, status=first_failure(solutions[name].status for name in GUIDES),
        message=message,
        guides={name: GuidePoint(name, probs[name], solutions[name], *paper[name],
                                 branches=branches[name], tensions=tensions[name])
                for name in GUIDES},
        **totals)


def evaluate_direction(config, train_deg, elevation_deg, model=None, workers=-1,
                       progress=None, options=None, solved=None) -> dict:
    """The ``point --json`` document of :func:`solve_point` (same parameters).

    Returns
    -------
    dict with the keys of ``feedload point --json`` (docs/outputs.md): ``model``,
    ``train_deg``, ``elevation_deg``, ``F0_N``, ``F1_N``, ``ok``, ``status``, ``message``,
    ``total_load_N``, and ``lower`` / ``upper`` per-guide records; with the capstan model
    also ``tension_N`` and tension fields per guide. Loads are None when a guide failed.
    """
    from feedload.io import point_json
    direction_arguments(config, train_deg, elevation_deg, workers, progress, model=model,
                        solved=solved)
    return point_json(solve_point(config, train_deg, elevation_deg, model=model,
                                  workers=workers, progress=progress, options=options,
                                  solved=solved))
