"""The mount: both guides at a firing direction, and the load on the feed mechanism.

Plain library API (the CLI calls these):

- :func:`feedload.config.load_config` loads a config;
- :func:`solve_guide_at` solves one guide at one angle;
- :func:`evaluate_direction` solves both guides for a (train, elevation) and returns the
  loads of docs/model.md sections 5 and 6 with every guide's certificate.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from feedload import loads
from feedload.config import check_load_model
from feedload.geometry import axis_rotation
from feedload.solver import (
    GuideBranches,
    GuideProblem,
    GuideSolution,
    guide_problem,
    pieces,
    solve_guide,
)
from feedload.status import Status, first_failure

GUIDES = ("lower", "upper")
LOAD_MODELS = ("paper", "capstan")


def guide_axis(config, name):
    """The axis a guide's end turns about: train axis (ship frame) or elevation axis (turret)."""
    guide = config.guides[name]
    return config.mount.train_axis if guide.moves_with == "train" else config.mount.elevation_axis


def problems(config) -> dict[str, GuideProblem]:
    """Solver problem of each guide, by name."""
    return {name: guide_problem(config.guides[name], guide_axis(config, name)) for name in GUIDES}


def guide_angle(config, name, train_deg, elevation_deg):
    """The angle [deg] that moves a guide: train or elevation, by its ``moves_with``."""
    return train_deg if config.guides[name].moves_with == "train" else elevation_deg


#: Newton starts per anchor when one direction is solved
POINT_SEEDS = 96
#: an energy gap to the next minimum below this [J] is a tie: two minima of equal energy
#: (mirror images, say) whose gap is round-off, possibly below 0
TIE_GAP_J = 1e-9


def search_range(config, name):
    """Angle range [deg] over which minima are searched for one direction of a guide:
    the config's grid for the guide's axis, so that a point finds what a sweep finds."""
    axis = config.grid.train if config.guides[name].moves_with == "train" \
        else config.grid.elevation
    return (axis.start, axis.stop)


def solve_guide_at(config, name, angle_deg, workers=1) -> GuideSolution:
    """Lowest certified minimum of guide ``name`` at ``angle_deg`` [deg]."""
    return solve_guide(problems(config)[name], [angle_deg], seeds=POINT_SEEDS, workers=workers,
                       search_range_deg=search_range(config, name))[0]


def models_for(config, model=None):
    """Load models to report: ``model`` of 'paper' | 'capstan' | 'both', or the config's."""
    model = model or config.load_model
    check_load_model(config, model)
    return LOAD_MODELS if model == "both" else (model,)


def turret_gravity(config, train_deg):
    """Gravity in the turret frame [m/s^2], shape ``train_deg.shape + (3,)`` (a scalar
    angle gives (1, 3)): ship gravity turned back by train."""
    train = np.radians(np.asarray(train_deg, dtype=float))
    shape = train.shape or (1,)
    axis = config.mount.train_axis.direction
    g = np.asarray(config.gravity, dtype=float)
    out = np.empty((train.size, 3))
    for i, angle in enumerate(train.ravel()):
        out[i] = axis_rotation(axis, angle).T @ g
    return out.reshape(shape + (3,))


def guide_entry_load(config, name) -> float:
    """What a guide's load adds to its friction F2 [N] (docs/model.md section 5): F1 = F0 + F_f
    for the lower guide (lower load = F1 + F2), nothing for the upper (upper load = F2)."""
    if name != "lower":
        return 0.0
    chain = config.chain
    return float(loads.entry_force(chain.linear_density, chain.speed, chain.fixed_guide_force))


def guide_paper_loads(config, problem: GuideProblem, solution: GuideSolution):
    """(friction F2, load) [N] of a solved guide in the paper model (docs/model.md section
    5), (None, None) when it failed."""
    if not solution.success:
        return None, None
    chain = config.chain
    centres = pieces.solution_centres(problem, [solution])[0]
    friction = float(loads.paper_friction(centres, chain.linear_density, chain.speed,
                                          chain.friction, problem.piece_length))
    return friction, friction + guide_entry_load(config, problem.name)


def capstan_march(config, lower_centres, upper_centres, train_deg):
    """Tension marches of docs/model.md section 6 for both guides, at cells.

    Parameters
    ----------
    lower_centres : (..., n, 3)  Lower guide centres [m], ship frame
    upper_centres : (..., m, 3)  Upper guide centres [m], turret frame
    train_deg : float or array  Train angles [deg] of the cells, to turn gravity into the
        turret frame; it and both centres' leading axes broadcast to the cells

    Returns
    -------
    (lower, upper) : loads.TensionResult, the lower over its own leading shape (it does
    not depend on the elevation), the upper over the cells
    """
    chain = config.chain
    entry = loads.entry_force(chain.linear_density, chain.speed, chain.fixed_guide_force)
    lower = loads.tension_march(lower_centres, entry, chain.linear_density, chain.speed,
                                chain.friction, np.asarray(config.gravity, dtype=float))
    gravity = turret_gravity(config, train_deg)
    upper = loads.tension_march(upper_centres, lower.exit_tension, chain.linear_density,
                                chain.speed, chain.friction, gravity)
    return lower, upper


def capstan_tensions(config, lower_centres, upper_centres, train_deg):
    """:func:`capstan_march` over every pair: lower centres (N, n, 3) at train angles
    ``train_deg`` (N,) [deg] with upper centres (M, m, 3): (lower, upper) over (N, 1) and
    (N, M)."""
    return capstan_march(config, np.asarray(lower_centres)[:, None],
                         np.asarray(upper_centres)[None],
                         np.asarray(train_deg, dtype=float)[:, None])


def guide_loads(config, problem, centres):
    """Paper-model load [N] of guide shapes given their piece centres (..., n, 3) [m]:
    F1 + F2 for the lower guide, F2 for the upper (docs/model.md section 5)."""
    chain = config.chain
    centres = np.asarray(centres, dtype=float)
    load = loads.paper_friction(centres, chain.linear_density, chain.speed, chain.friction,
                                problem.piece_length)
    return np.asarray(load + guide_entry_load(config, problem.name)).reshape(centres.shape[:-2])


def solution_loads(config, problem, solutions) -> np.ndarray:
    """Paper-model load [N] (A,) of solved GuideSolutions, as :func:`guide_loads` of their
    centres, from each shape's summed curvature (:func:`feedload.solver.pieces.curvature_sums`,
    kept on the solution)."""
    chain = config.chain
    friction = loads.curvature_friction(pieces.curvature_sums(problem, solutions),
                                        chain.linear_density, chain.speed, chain.friction,
                                        problem.piece_length)
    return friction + guide_entry_load(config, problem.name)


def guide_load(config, problem, centres) -> float:
    """Paper-model load of one guide shape [N] (see :func:`guide_loads`)."""
    return float(guide_loads(config, problem, centres))


#: per-guide fields of the capstan march in :class:`MountLoads` ``guides`` [N], or bool
TENSION_FIELDS = ("entry_tension_N", "exit_tension_N", "tension_rise_N", "max_normal_force_N",
                  "slack")


@dataclass(frozen=True)
class MountLoads:
    """The loads on the feed mechanism at a set of cells (firing directions).

    Every array has the cells' shape (the broadcast of the inputs of :func:`mount_loads`).
    Where a cell is not ``ok`` (a guide failed there) every load is NaN and every flag
    False: a failed cell never carries a number that looks like a load.

    Attributes
    ----------
    models : tuple of {'paper', 'capstan'}  The models computed; the first is the headline
    ok : bool array  Both guides solved at the cell
    total_load_N : float array  Headline load [N]: ``paper_total_load_N`` when the first
        model is paper, else ``tension_N``
    paper_total_load_N : float array or None  Paper model, lower + upper guide load [N];
        there whenever the guides' paper loads were given, whatever the models
    tension_N : float array or None  Capstan model, belt tension at the automat [N]
    slack : bool array or None  Capstan model: the belt goes slack in either guide
    guides : dict  Guide name -> {field of :data:`TENSION_FIELDS`: array}, capstan only:
        entry and exit tension, rise, largest normal force [N] and slack of each guide
    message : object array or None  Per cell '' or which guide failed and why; None when
        every cell is ok
    """

    models: tuple
    ok: np.ndarray
    total_load_N: np.ndarray
    paper_total_load_N: np.ndarray | None = None
    tension_N: np.ndarray | None = None
    slack: np.ndarray | None = None
    guides: dict = field(default_factory=dict)
    message: np.ndarray | None = None


def mount_loads(config, models, train_deg, ok, load_N=None, centres=None,
                messages=None, shape=None) -> MountLoads:
    """Combine the two guides into the loads of the mount (docs/model.md sections 5 and 6).

    The one place where guides become mount loads: ``point``, ``sweep``, ``path`` and
    ``study`` all call it. Inputs are per guide and broadcast to the cells, so a sweep's
    lower guide of shape (N, 1) and upper of (1, M) give an (N, M) map, and a slew's
    guides of shape (K,) give K cells.

    Parameters
    ----------
    config : feedload.config.Config  Its chain and gravity; the capstan model needs the
        lower guide on train and the upper on elevation (:func:`check_load_model`)
    models : tuple of {'paper', 'capstan'}  From :func:`models_for`; the first is the headline
    train_deg : float or array  Train angle [deg] of the cells (turns gravity for the upper
        guide's march), broadcastable to the cells
    ok : dict  Guide name -> bool array: the guide solved
    load_N : dict or None  Guide name -> paper-model load of the guide [N] (NaN where it
        failed); needed with the paper model, and given, the paper total is always made
    centres : dict or None  Guide name -> piece centres (..., n, 3) [m] (anything where
        the guide failed); needed with the capstan model
    messages : dict or None  Guide name -> why the guide failed (str array, '' where ok)
    shape : tuple or None  The cells' shape; None: the broadcast of ``ok`` (and
        ``train_deg`` with the capstan model). Each guide's ``ok`` must broadcast to the
        leading shape of its ``centres``

    Returns
    -------
    MountLoads
    """
    lower_ok = np.asarray(ok["lower"], dtype=bool)
    upper_ok = np.asarray(ok["upper"], dtype=bool)
    cell_ok = lower_ok & upper_ok
    if shape is None:
        shape = np.broadcast_shapes(cell_ok.shape, np.shape(train_deg)) \
            if "capstan" in models else cell_ok.shape
    cell_ok = np.broadcast_to(cell_ok, shape)
    out = {"ok": cell_ok}
    if "paper" in models or load_N is not None:
        total = np.asarray(load_N["lower"], dtype=float) + np.asarray(load_N["upper"],
                                                                     dtype=float)
        out["paper_total_load_N"] = np.where(cell_ok, total, np.nan)
    if "capstan" in models:
        out.update(_capstan_loads(config, train_deg, lower_ok, upper_ok, centres, cell_ok))
    headline = out["paper_total_load_N"] if models[0] == "paper" else out["tension_N"]
    message = None
    if messages is not None and not cell_ok.all():
        message = _failure_messages(ok, messages, shape)
    return MountLoads(models=tuple(models), total_load_N=headline, message=message, **out)


def _capstan_loads(config, train_deg, lower_ok, upper_ok, centres, cell_ok) -> dict:
    """The capstan march of both guides at every cell, masked where a guide failed."""
    marched = {}
    for name, good in (("lower", lower_ok), ("upper", upper_ok)):
        c = np.asarray(centres[name], dtype=float)
        good = np.broadcast_to(good, c.shape[:-2])
        if not good.any():
            marched = None  # a guide failed everywhere: nothing to march
            break
        # failed shapes get a solved one as a stand-in; their cells are masked below
        stand_in = c[np.unravel_index(np.argmax(good), good.shape)]
        marched[name] = np.where(good[..., None, None], c, stand_in)
    nan = np.full(cell_ok.shape, np.nan)
    fields = {name: {key: (np.zeros(cell_ok.shape, bool) if key == "slack" else nan)
                     for key in TENSION_FIELDS} for name in GUIDES}
    if marched is None:
        return {"tension_N": nan, "slack": np.zeros(cell_ok.shape, bool), "guides": fields}
    lower, upper = capstan_march(config, marched["lower"], marched["upper"], train_deg)
    for name, march in (("lower", lower), ("upper", upper)):
        for key, value in (("entry_tension_N", march.entry_tension),
                           ("exit_tension_N", march.exit_tension),
                           ("tension_rise_N", march.rise),
                           ("max_normal_force_N", march.max_normal_force)):
            fields[name][key] = np.where(cell_ok, value, np.nan)
        fields[name]["slack"] = np.broadcast_to(march.slack, cell_ok.shape) & cell_ok
    return {"tension_N": fields["upper"]["exit_tension_N"],
            "slack": fields["lower"]["slack"] | fields["upper"]["slack"], "guides": fields}


def _failure_messages(ok, messages, shape):
    """Per cell: '' when both guides solved, else 'lower: why; upper: why' (object array)."""
    out = np.full(shape, "", dtype=object)
    for name in GUIDES:
        guide_ok = np.asarray(ok[name], dtype=bool)
        text = np.asarray(messages[name], dtype=object)
        part = np.broadcast_to(np.where(guide_ok, "", f"{name}: " + text.astype(str)).astype(
            object), shape)
        out = np.where(out == "", part, np.where(part == "", out, out + "; " + part))
    return out


class GuideDirection(NamedTuple):
    """One guide solved for one firing direction (:func:`solve_guides`)."""

    problem: GuideProblem      #: what was solved
    solution: GuideSolution    #: the lowest minimum at the direction, ``all_minima`` filled
    branches: GuideBranches    #: the solve it came from: branches and folds over the range
    angles_deg: np.ndarray     #: the angles of ``branches.solutions`` [deg]
    index: int                 #: where the direction's angle is in ``angles_deg``


def direction_angles(config, name, angle_deg) -> np.ndarray:
    """The angles [deg] a direction's solve answers at: the ends of the guide's grid range,
    its assembly angle and the direction's own angle. The branches and folds do not depend
    on them (every minimum found in the range is followed to each, and folds are located to
    FOLD_RESOLUTION_DEG wherever they are); they are the points the envelope needs."""
    lo, hi = search_range(config, name)
    assembly = getattr(config.assembly, config.guides[name].moves_with)
    return np.unique(np.round([lo, hi, assembly, float(angle_deg)], 10))


def solve_guides(config, train_deg, elevation_deg, workers=1, progress=None) -> dict:
    """Both guides at one firing direction: name -> :class:`GuideDirection`.

    One solve per guide serves the direction's minima and the reach from the assembly
    (:func:`feedload.workflows.envelope.direction_reach`): a sweep's solve of the config's
    grid when the solve cache has it and the direction and the assembly lie on that grid
    (a ``point`` after a sweep gives the sweep's answer), else a solve over the grid range
    answering at :func:`direction_angles` (cached as well). ``progress``:
    callable(guide, stage, done, total) or None, as in
    :func:`feedload.workflows.sweep.run_sweep`.
    """
    from feedload.io.cache import cached_branches, lookup
    probs = problems(config)
    out = {}
    for name in GUIDES:
        report = None if progress is None else (
            lambda stage, done, total, n=name: progress(n, stage, done, total))
        moves_with = config.guides[name].moves_with
        angle = round(float(guide_angle(config, name, train_deg, elevation_deg)), 10)
        assembly = round(float(getattr(config.assembly, moves_with)), 10)
        grid = np.round(getattr(config.grid, moves_with).values(), 10)
        found = None
        if angle in grid and assembly in grid:
            found = lookup(probs[name], grid, search_range_deg=search_range(config, name))
            angles = grid
        if found is None:
            angles = direction_angles(config, name, angle)
            found = cached_branches(probs[name], angles, workers=workers, progress=report,
                                    search_range_deg=search_range(config, name))
        index = int(np.flatnonzero(angles == angle)[0])
        solution = found.solutions[index]
        solution.all_minima = found.minima[index]
        out[name] = GuideDirection(probs[name], solution, found, angles, index)
    return out


def solve_direction(config, train_deg, elevation_deg, workers=1, progress=None) -> dict:
    """Both guides' lowest minima at one firing direction: name -> (problem, solution).

    Every minimum found is in ``solution.all_minima`` (lowest first). The solve is
    :func:`solve_guides`'s; ``progress`` as there.
    """
    return {name: (guide.problem, guide.solution) for name, guide in
            solve_guides(config, train_deg, elevation_deg, workers, progress).items()}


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
        :data:`TENSION_FIELDS` -> value [N], or bool for ``slack``; else empty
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


def solve_point(config, train_deg, elevation_deg, model=None, workers=1,
                solved=None) -> PointResult:
    """Both guides solved for one firing direction, with loads and certificates.

    Parameters
    ----------
    config : feedload.config.Config
    train_deg, elevation_deg : float  Firing direction [deg]
    model : {'paper', 'capstan', 'both'} or None  Load model; None takes the config's
    workers : int  Threads for the solve
    solved : dict or None  The result of :func:`solve_direction`, when already at hand

    Returns
    -------
    PointResult  Failed guides are in it with their status and message, and no load.
    """
    chain = config.chain
    models = models_for(config, model)
    solved = solved or solve_direction(config, train_deg, elevation_deg, workers=workers)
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


def evaluate_direction(config, train_deg, elevation_deg, model=None, workers=1,
                       solved=None) -> dict:
    """The ``point --json`` document of :func:`solve_point` (same parameters).

    Returns
    -------
    dict with the keys of ``feedload point --json`` (docs/outputs.md): ``model``,
    ``train_deg``, ``elevation_deg``, ``F0_N``, ``F1_N``, ``ok``, ``status``, ``message``,
    ``total_load_N``, and ``lower`` / ``upper`` per-guide records; with the capstan model
    also ``tension_N`` and tension fields per guide. Loads are None when a guide failed.
    """
    from feedload.io import point_json
    return point_json(solve_point(config, train_deg, elevation_deg, model=model,
                                  workers=workers, solved=solved))
