"""The mount: both guides at a firing direction, and the load on the feed mechanism.

Plain library API (the CLI calls these):

- :func:`feedload.config.load_config` loads a config;
- :func:`solve_guide_at` solves one guide at one angle;
- :func:`evaluate_direction` solves both guides for a (train, elevation) and returns the
  loads of docs/model.md sections 5 and 6 with every guide's certificate.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import loads, pieces
from .config import check_load_model
from .equilibrium import GuideProblem, GuideSolution, guide_problem, solve_guide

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


def solve_guide_at(config, name, angle_deg, n_jobs=1) -> GuideSolution:
    """Lowest certified minimum of guide ``name`` at ``angle_deg`` [deg]."""
    return solve_guide(problems(config)[name], [angle_deg], seeds=POINT_SEEDS, n_jobs=n_jobs,
                       search_range_deg=search_range(config, name))[0]


def models_for(config, model=None):
    """Load models to report: ``model`` of 'paper' | 'capstan' | 'both', or the config's."""
    model = model or config.load_model
    check_load_model(config, model)
    return LOAD_MODELS if model == "both" else (model,)


def axis_rotation(direction, angle):
    """Rotation matrix (3, 3) by ``angle`` [rad] about the unit vector ``direction``
    (right-hand rule; Rodrigues' formula)."""
    a = np.asarray(direction, dtype=float)
    a = a / np.linalg.norm(a)
    K = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    return np.eye(3) + np.sin(angle) * K + (1.0 - np.cos(angle)) * K @ K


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


def guide_record(config, problem: GuideProblem, solution: GuideSolution, centres=None,
                 friction=None) -> dict:
    """Per-guide result fields (the keys of ``point --json``), paper friction included.

    Failed solutions get ``ok = False``, their message, and None for every number.
    """
    chain = config.chain
    record = {
        "angle_deg": solution.angle_deg,
        "ok": bool(solution.success),
        "message": solution.message,
        "energy_J": None, "friction_N": None, "load_N": None,
        "n_minima": int(solution.n_minima),
        "energy_gap_J": solution.energy_gap_J,
        "minima_J": list(solution.minima_J),
        "constraint_residual": None, "position_error_m": None, "rotation_error_rad": None,
        "stationarity_residual": None,
        "stable": bool(solution.stable), "converged": bool(solution.converged),
        "iterations": int(solution.iterations),
        "reaction_force_N": None, "reaction_moment_Nm": None,
        "max_joint_deg": None,
        "active_limits": [
            {"joint": j, "coordinate": c, "reaction": r} for j, c, r in solution.active_limits],
        "branch_id": solution.branch_id,
        "search_support": int(solution.search_support) if solution.success else None,
        "search_agree": solution.search_agree if solution.success else None,
        "search_weak": bool(solution.search_weak) if solution.success else None,
    }
    if not solution.success:
        return record
    if friction is None:
        if centres is None:
            centres = pieces.solution_centres(problem, [solution])[0]
        friction = float(loads.paper_friction(centres, chain.linear_density, chain.speed,
                                              chain.friction, problem.piece_length))
    record.update({
        "energy_J": solution.energy_J,
        "friction_N": friction,
        "load_N": friction + guide_entry_load(config, problem.name),
        "constraint_residual": solution.constraint_residual,
        "position_error_m": solution.position_error_m,
        "rotation_error_rad": solution.rotation_error_rad,
        "stationarity_residual": solution.stationarity_residual,
        # the guide pushes on its fitting with minus the wrench the fitting applies to it
        "reaction_force_N": [float(x) for x in -solution.wrench[:3]],
        "reaction_moment_Nm": [float(x) for x in -solution.wrench[3:]],
        "max_joint_deg": solution.max_joint_deg,
    })
    return record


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


def solve_direction(config, train_deg, elevation_deg, n_jobs=1, progress=None) -> dict:
    """Both guides' lowest minima at one firing direction: name -> (problem, solution).

    Every minimum found is in ``solution.all_minima`` (lowest first). ``progress``:
    callable(guide, stage, done, total) or None, as in :func:`feedload.sweep.run_sweep`.
    """
    from .cache import cached_branches, lookup
    probs = problems(config)
    out = {}
    for name in GUIDES:
        report = None if progress is None else (
            lambda stage, done, total, n=name: progress(n, stage, done, total))
        angle = guide_angle(config, name, train_deg, elevation_deg)
        # a sweep of the config's grid solved this guide already: take its answer
        grid = (config.grid.train if config.guides[name].moves_with == "train"
                else config.grid.elevation).values()
        found, index = None, np.flatnonzero(np.round(grid, 10) == round(float(angle), 10))
        if index.size:
            found = lookup(probs[name], grid, search_range_deg=search_range(config, name))
        if found is None:
            found, index = cached_branches(
                probs[name], [angle], seeds=POINT_SEEDS, n_jobs=n_jobs, folds=False,
                progress=report, search_range_deg=search_range(config, name)), [0]
        solution = found.solutions[index[0]]
        solution.all_minima = found.minima[index[0]]
        out[name] = (probs[name], solution)
    return out


def evaluate_direction(config, train_deg, elevation_deg, model=None, n_jobs=1,
                       solved=None) -> dict:
    """Both guides solved for one firing direction, with loads and certificates.

    Parameters
    ----------
    config : feedload.config.Config
    train_deg, elevation_deg : float  Firing direction [deg]
    model : {'paper', 'capstan', 'both'} or None  Load model; None takes the config's
    solved : dict or None  The result of :func:`solve_direction`, when already at hand

    Returns
    -------
    dict with the keys of ``feedload point --json`` (see README): ``model``, ``train_deg``,
    ``elevation_deg``, ``F0_N``, ``F1_N``, ``total_load_N``, ``ok``, and ``lower`` / ``upper``
    per-guide records; with the capstan model also ``tension_N`` and tension fields per
    guide. Loads are None when a guide failed.
    """
    chain = config.chain
    models = models_for(config, model)
    solved = solved or solve_direction(config, train_deg, elevation_deg, n_jobs=n_jobs)
    probs = {name: solved[name][0] for name in GUIDES}
    solutions = {name: solved[name][1] for name in GUIDES}
    records = {name: guide_record(config, probs[name], solutions[name]) for name in GUIDES}
    for name in GUIDES:
        # every branch found at this direction, lowest first
        records[name]["branches"] = []
        for minimum in solutions[name].all_minima or [solutions[name]]:
            if minimum.success:
                record = guide_record(config, probs[name], minimum)
                records[name]["branches"].append({
                    key: record[key] for key in ("branch_id", "energy_J", "friction_N",
                                                 "load_N", "max_joint_deg")})
    ok = all(records[name]["ok"] for name in GUIDES)
    result = {
        "model": "both" if len(models) > 1 else models[0],
        "train_deg": float(train_deg), "elevation_deg": float(elevation_deg),
        "F0_N": float(loads.momentum_flux(chain.linear_density, chain.speed)),
        "F1_N": float(loads.entry_force(chain.linear_density, chain.speed,
                                        chain.fixed_guide_force)),
        "ok": ok,
        "total_load_N": None,
        "lower": records["lower"], "upper": records["upper"],
    }
    if ok:
        centres = None
        if "capstan" in models:
            centres = {name: pieces.solution_centres(probs[name], [solutions[name]])
                       for name in GUIDES}
        mount = mount_loads(config, models, train_deg,
                            ok={name: np.array([True]) for name in GUIDES},
                            load_N={name: np.array([records[name]["load_N"]]) for name in GUIDES},
                            centres=centres)
        if "paper" in models:
            result["paper_total_load_N"] = float(mount.paper_total_load_N[0])
        if "capstan" in models:
            for name in GUIDES:
                records[name].update({key: (bool(value[0]) if key == "slack" else float(value[0]))
                                      for key, value in mount.guides[name].items()})
            result["tension_N"] = float(mount.tension_N[0])
            result["slack"] = bool(mount.slack[0])
        # the headline load is the first model's: the config's, or paper when 'both'
        result["total_load_N"] = float(mount.total_load_N[0])
    return result
