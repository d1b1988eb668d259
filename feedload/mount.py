"""The mount: both guides at a firing direction, and the load on the feed mechanism.

Plain library API (the CLI calls these):

- :func:`feedload.config.load_config` loads a config;
- :func:`solve_guide_at` solves one guide at one angle;
- :func:`evaluate_direction` solves both guides for a (train, elevation) and returns the
  loads of docs/model.md sections 5 and 6 with every guide's certificate.
"""

from __future__ import annotations

import numpy as np

from . import kinematics, loads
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


def turret_gravity(config, train_deg):
    """Gravity in the turret frame [m/s^2], (..., 3): ship gravity turned back by train."""
    train = np.radians(np.atleast_1d(np.asarray(train_deg, dtype=float)))
    axis = config.mount.train_axis.direction
    g = np.asarray(config.gravity, dtype=float)
    out = np.empty((train.size, 3))
    for i, angle in enumerate(train):
        out[i] = kinematics.axis_rotation(axis, angle).T @ g
    return out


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
            _, centres = kinematics.forward_kinematics(problem, solution.joints)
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


def capstan_tensions(config, lower_centres, upper_centres, train_deg):
    """Tension marches of docs/model.md section 6 for both guides.

    Parameters
    ----------
    lower_centres : (N, n, 3)  Lower guide centres at each train angle [m], ship frame
    upper_centres : (M, m, 3)  Upper guide centres at each elevation angle [m], turret frame
    train_deg : (N,)  Train angles [deg], to turn gravity into the turret frame

    Returns
    -------
    (lower, upper) : loads.TensionResult over (N,) and (N, M)
    """
    chain = config.chain
    entry = loads.entry_force(chain.linear_density, chain.speed, chain.fixed_guide_force)
    lower = loads.tension_march(lower_centres, entry, chain.linear_density, chain.speed,
                                chain.friction, np.asarray(config.gravity, dtype=float))
    gravity = turret_gravity(config, train_deg)[:, None, :]          # (N, 1, 3)
    upper = loads.tension_march(upper_centres[None, :, :, :], lower.exit_tension[:, None],
                                chain.linear_density, chain.speed, chain.friction, gravity)
    return lower, upper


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
    if ok and "paper" in models:
        result["paper_total_load_N"] = records["lower"]["load_N"] + records["upper"]["load_N"]
    if ok and "capstan" in models:
        centres = {name: kinematics.forward_kinematics(probs[name], solutions[name].joints)[1]
                   for name in GUIDES}
        lower, upper = capstan_tensions(config, centres["lower"][None], centres["upper"][None],
                                        [train_deg])
        for name, march in (("lower", lower), ("upper", upper)):
            records[name].update({
                "entry_tension_N": float(np.ravel(march.entry_tension)[0]),
                "exit_tension_N": float(np.ravel(march.exit_tension)[0]),
                "tension_rise_N": float(np.ravel(march.rise)[0]),
                "max_normal_force_N": float(np.ravel(march.max_normal_force)[0]),
                "slack": bool(np.ravel(march.slack)[0]),
            })
        result["tension_N"] = records["upper"]["exit_tension_N"]
        result["slack"] = records["lower"]["slack"] or records["upper"]["slack"]
    if ok:
        # the headline load is the first model's: the config's, or paper when 'both'
        result["total_load_N"] = (result["paper_total_load_N"] if models[0] == "paper"
                                  else result["tension_N"])
    return result
