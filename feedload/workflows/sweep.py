"""The train x elevation sweep: N + M attitude solves combined into an N x M load map.

The lower guide sees only train and the upper guide only elevation (docs/model.md section
1), so each guide is solved once per angle of its own axis and the map cells combine
them. With the capstan model the tension march runs once per cell, vectorised.
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass

import numpy as np
import pandas as pd

from feedload import __version__, arguments, loads
from feedload.fittings import fitting_reactions, tightest_bend
from feedload.geometry import curvature_sum
from feedload.io import guide_fields, schema
from feedload.io.cache import branches_from_arrays, branches_to_arrays, cached_branches, lookup
from feedload.loadmap import (
    SLACK_LEFT_OUT,
    SLACK_NOTE,
    design_load,
    load_extremes,
    slack_column,
    slack_mask,
    slack_summary,
)
from feedload.mount import (
    GUIDES,
    MountLoads,
    check_train_independent_upper,
    guide_entry_load,
    models_for,
    mount_loads,
    problems,
    search_range,
)
from feedload.solver import (
    COORDINATES,
    Fold,
    GuideBranches,
    GuideSolution,
    solve_branches,
)
from feedload.solver.options import resolve as resolve_options
from feedload.solver.pieces import curvature_sums, fold_centres, solution_centres, solution_shapes
from feedload.status import Status
from feedload.workflows.derived import per_branch_set
from feedload.workflows.envelope import preference, sweep_envelope
from feedload.workflows.fittings import ShapeChecks, lowest_shapes, sweep_shape_checks
from feedload.workflows.progress import for_guide
from feedload.workflows.reach import weight_report

#: most cells one load map may hold (about 6 GiB with both load models, see map_bytes)
MAX_MAP_CELLS = 20_000_000


def map_bytes(cells, models) -> float:
    """Estimated peak memory [bytes] of a load map of ``cells`` cells: 8-byte columns (6,
    and 6 more for the capstan model), each held about three times while the map is built
    and written (the arrays, the table, the Parquet buffers)."""
    columns = 6 + (6 if "capstan" in models else 0)
    return float(cells) * 8 * columns * 3


def grid_problem(train_count, elevation_count, models) -> str | None:
    """Why a train x elevation grid is too big to sweep (cells and memory), or None."""
    cells = int(train_count) * int(elevation_count)
    if cells <= MAX_MAP_CELLS:
        return None
    return (f"{train_count} x {elevation_count} = {cells:.3g} cells need about "
            f"{map_bytes(cells, models) / 2**30:.3g} GiB; the limit is {MAX_MAP_CELLS:,} "
            f"cells (about {map_bytes(MAX_MAP_CELLS, models) / 2**30:.2g} GiB): take a "
            "coarser step or a smaller range")


@dataclass
class SweepResult:
    """Everything a sweep produces: its status, tables ready to write and a summary.

    The columns of every table, with their units, are in :mod:`feedload.io.schema`
    (docs/outputs.md).

    Attributes
    ----------
    models : tuple of {'paper', 'capstan'}  The load models; the first is the headline
    loadmap : DataFrame  One row per (train, elevation) cell: loads [N], ``ok``,
        ``message``, ``status`` (schema table ``loadmap``)
    guides : dict  'lower', 'upper' -> DataFrame, one row per angle of that guide: the
        lowest minimum, its loads [N] and certificate (schema table ``guide``)
    attitudes : DataFrame  One row per guide, angle and piece: centres [m], axes, joints
        [deg], [m] (schema table ``attitudes``; empty without attitudes)
    summary : dict  What ``summary.json`` holds: first the design value
        (``design_load``, :func:`feedload.loadmap.design_load`), then grid, wall time [s],
        lowest-branch extremes [N], failed points, folds, bistable ranges, envelope, and
        the run's own record (:func:`run_metadata`: ``created_utc``, ``config``,
        ``grid_deg``) and ``run_id``
    branches : DataFrame  Every minimum at every angle, with its branch id
    run_id : str  Digest of the inputs (:func:`feedload.io.sweepdir.run_id`), also in
        ``summary['run_id']``
    witness : DataFrame or None  The slew [deg], [s] to the worst envelope cell
    mount : MountLoads  The loads of every cell (:func:`feedload.mount.mount_loads`)
    success : bool  Every cell solved
    status : feedload.status.Status  OK; PARTIAL when some cells failed; when every cell
        failed, the status of the first failed guide angle (lower first)
    message : str  '' or how many cells failed and the first failed guide angle's reason
    config : feedload.config.Config  What was solved (:func:`feedload.write_sweep` stores it)

    Every table's ``attrs['units']`` maps its columns to their units, as the Parquet
    files' metadata does.
    """

    models: tuple
    loadmap: pd.DataFrame
    guides: dict
    attitudes: pd.DataFrame
    summary: dict
    branches: pd.DataFrame = None
    run_id: str = ""
    witness: pd.DataFrame = None
    mount: MountLoads = None
    success: bool = True
    status: Status = Status.OK
    message: str = ""
    config: object = None


def run_key(config, axes, models, with_folds, with_attitudes, options=None) -> dict:
    """What a sweep's results depend on: its run id is the digest of this."""
    return {"feedload_version": __version__, "config": config.canonical_text,
            "train": [float(a) for a in axes["train"]],
            "elevation": [float(a) for a in axes["elevation"]],
            "models": list(models), "folds": bool(with_folds),
            "attitudes": bool(with_attitudes),
            "solver_options": resolve_options(options).as_dict()}


def _checkpointed(stored, problem, angles) -> GuideBranches | None:
    """The guide solve in a checkpoint piece, or None when it is not this guide's.

    A piece holds the solve cache's arrays of the branch set
    (:func:`feedload.io.cache.branches_to_arrays`: numbers and text only, far quicker to
    write than the objects themselves; docs/performance.md)."""
    if not isinstance(stored, dict):
        return None
    try:
        branches = branches_from_arrays(stored)
    except (KeyError, IndexError, TypeError, ValueError, AttributeError):
        return None
    return branches if _fits(branches, problem, angles) else None


def _fits(branches, problem, angles) -> bool:
    """A checkpointed solve has one solution per requested angle, shapes of this guide."""
    try:
        if not (len(branches.solutions) == len(branches.minima) == len(angles)):
            return False
        shape = (problem.n_joints, 4)
        for solution, angle in zip(branches.solutions, angles):
            if round(float(solution.angle_deg), 10) != round(float(angle), 10):
                return False
        everything = list(branches.solutions) + [m for ms in branches.minima for m in ms]
        for item in everything:
            if not (isinstance(item, GuideSolution) and _arrays_fit(item.joints, shape)
                    and _arrays_fit(item.wrench, (6,)) and isinstance(item.success, bool)
                    and isinstance(item.message, str) and isinstance(item.minima_J, list)
                    and isinstance(item.active_limits, list) and _numbers(
                        item.angle_deg, item.energy_J, item.position_error_m,
                        item.rotation_error_rad, item.stationarity_residual,
                        item.iterations, item.n_minima, *item.minima_J)):
                return False
        for fold in branches.folds:
            if not (isinstance(fold, Fold) and _arrays_fit(fold.joints_before, shape, False)
                    and _arrays_fit(fold.joints_after, shape) and _numbers(
                        fold.angle_deg, fold.direction, fold.energy_before_J,
                        fold.energy_after_J)):
                return False
    except (AttributeError, TypeError, ValueError):
        return False
    return True


def _arrays_fit(value, shape, may_be_none=True) -> bool:
    if value is None:
        return may_be_none
    return isinstance(value, np.ndarray) and value.dtype.kind == "f" and value.shape == shape


def _numbers(*values) -> bool:
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)


def _guide_shape_frame(problem, solutions) -> tuple[pd.DataFrame, list, list]:
    """:func:`guide_frame` without its loads: the table with ``friction_N`` and ``load_N``
    empty, the centres per angle (None where it failed) and the indices of the solved."""
    solved = [i for i, s in enumerate(solutions) if s.success]
    centres = [None] * len(solutions)
    if solved:
        for i, c in zip(solved, solution_centres(problem, [solutions[i] for i in solved])):
            centres[i] = c
    rows = []
    for solution, c in zip(solutions, centres):
        record = guide_fields(solution, centres=c, weights=problem.weights)
        for key, unit_key in VECTOR_COLUMNS:
            vector = record.pop(key) or [None, None, None]
            for axis, value in zip("xyz", vector):
                record[unit_key.format(axis)] = value
        rows.append(record)
    return schema.apply_dtypes(pd.DataFrame(rows), "guide"), centres, solved


#: the vectors of a ``point --json`` guide record and the table columns they flatten into
VECTOR_COLUMNS = (("reaction_force_N", "reaction_force_{}_N"),
                  ("reaction_moment_Nm", "reaction_moment_{}_Nm"),
                  ("start_reaction_force_N", "start_reaction_force_{}_N"),
                  ("start_reaction_moment_Nm", "start_reaction_moment_{}_Nm"))


def minimum_frictions(config, problem, branches) -> list[np.ndarray]:
    """Paper friction F2 [N] of every minimum of a branch set, per angle in the solver's
    order (``branches.minima``), for the config's belt.

    Computed once per sweep and read by the guide table, the branch table and the envelope,
    which all show loads of the same minima.
    """
    flat = [m for minima in branches.minima for m in minima]
    if not flat:
        return [np.empty(0) for _ in branches.minima]
    chain = config.chain
    friction = loads.curvature_friction(curvature_sums(problem, flat), chain.linear_density,
                                        chain.speed, chain.friction, problem.piece_length)
    ends = np.cumsum([len(minima) for minima in branches.minima])[:-1]
    return np.split(np.asarray(friction, dtype=float), ends)


def guide_frame(config, problem, branches, frictions) -> tuple[pd.DataFrame, list]:
    """Per-angle table of one guide's lowest minima (flattened ``point --json`` fields)
    and their centres (n, 3) [m] (None where the guide failed); ``frictions`` is
    :func:`minimum_frictions` of the branch set."""
    solutions = branches.solutions
    shape, centres, solved = per_branch_set(problem, branches, "guide",
                                         lambda: _guide_shape_frame(problem, solutions))
    frame = shape.copy()
    if solved:
        friction = np.full(len(solutions), np.nan)
        friction[solved] = [_lowest_friction(config, problem, branches, frictions, i)
                            for i in solved]
        frame["friction_N"] = friction
        frame["load_N"] = friction + guide_entry_load(config, problem.name)
    return frame, list(centres)


def _lowest_friction(config, problem, branches, frictions, index) -> float:
    """The friction [N] of the lowest minimum at angle ``index``: the first of the angle's
    minima, unless the branch set holds it apart (a solve that keeps no minima lists)."""
    minima = branches.minima[index] if index < len(branches.minima) else []
    if minima and minima[0] is branches.solutions[index]:
        return float(frictions[index][0])
    chain = config.chain
    return float(loads.curvature_friction(
        curvature_sums(problem, [branches.solutions[index]]), chain.linear_density,
        chain.speed, chain.friction, problem.piece_length)[0])


def attitude_frame(problem, solutions) -> pd.DataFrame:
    """Long per-piece table: centre, direction, normal and the joint before each piece.

    Joint j sits between pieces j-1 and j; piece 0 (the start fitting) has no joint and
    its joint columns are NaN.
    """
    solved = [s for s in solutions if s.success]
    n = problem.n_pieces
    if not solved:
        return pd.DataFrame()
    frames, centres = solution_shapes(problem, solved)
    frames = frames.reshape(-1, 3, 3)
    centres = centres.reshape(-1, 3)
    no_joint = np.full((1, 4), np.nan)
    joints = np.concatenate([np.vstack([no_joint, s.joints]) for s in solved])
    columns = {
        "guide": np.full(len(solved) * n, problem.name),
        "angle_deg": np.repeat([s.angle_deg for s in solved], n),
        "piece": np.tile(np.arange(n), len(solved)),
        "x_m": centres[:, 0], "y_m": centres[:, 1], "z_m": centres[:, 2],
    }
    for k, axis in enumerate("xyz"):
        columns[f"direction_{axis}"] = frames[:, k, 2]
    for k, axis in enumerate("xyz"):
        columns[f"normal_{axis}"] = frames[:, k, 0]
    for c, name in enumerate(COORDINATES[:3]):
        columns[f"{name}_deg"] = np.degrees(joints[:, c])
    columns["dz_m"] = joints[:, 3]
    return pd.DataFrame(columns)


def run_sweep(config, train=None, elevation=None, model=None, workers=-1, progress=None,
              with_attitudes=True, with_folds=True, checkpoint=None,
              options=None) -> SweepResult:
    """Solve a mount over its train x elevation grid.

    Parameters
    ----------
    config : feedload.config.Config
    train, elevation : feedload.GridAxis, (start, stop, step) or 'START:STOP:STEP' or None
        Grid overrides [deg], inclusive, checked as ``--train``/``--elev`` are
        (:func:`feedload.arguments.grid_axis`); None takes the config's ``grid``.
    model : {'paper', 'capstan', 'both'} or None  Load model; None takes the config's
    workers : int or map-like callable  Threads (-1: every core), or a map like
        ``ThreadPoolExecutor().map`` (see :func:`feedload.solver.equilibrium.solve_branches`); results
        do not depend on it
    progress : callable(guide, stage, done, total) or None  Called as solver work finishes
    with_attitudes : bool  Build the per-piece attitude table
    with_folds : bool  Locate the folds of every branch and where the guide lands
    checkpoint : feedload.io.Checkpoint or None  Where each guide's finished solve is kept
        (and taken from, when a killed run left it)
    options : feedload.solver.options.SolverOptions or None  The solver's knobs (None: the
        defaults); they enter the solve-cache and checkpoint keys and the summary

    Returns
    -------
    SweepResult
    """
    start_time = time.perf_counter()
    config, train, elevation, model, workers, progress = sweep_arguments(
        config, train, elevation, model, workers, progress, with_attitudes, with_folds)
    if checkpoint is not None and not all(hasattr(checkpoint, f) for f in ("load", "save")):
        raise arguments.ArgumentError("checkpoint", "must be a feedload.io.Checkpoint (of a "
                                      "sweep's output directory) or None, got "
                                      f"{arguments.shown(checkpoint)}")
    options = resolve_options(options)
    models = models_for(config, model)
    axes = {"train": (train or config.grid.train).values(),
            "elevation": (elevation or config.grid.elevation).values()}
    probs = problems(config)
    frames, centres, solutions, branches, frictions = {}, {}, {}, {}, {}
    for name in GUIDES:
        angles = axes[config.guides[name].moves_with]
        report = for_guide(progress, name)
        searched = search_range(config, name)
        key = {"guide": name, "angles": [float(a) for a in angles], "folds": with_folds,
               "config": config.canonical_text, "feedload_version": __version__,
               "search_range_deg": None if searched is None else [float(a) for a in searched],
               "solver_options": options.as_dict()}
        branches[name] = None if checkpoint is None else _checkpointed(
            checkpoint.load(name, key), probs[name], angles)
        if branches[name] is None:
            # the solve cache's answer needs no checkpoint: a resumed run reads it again
            branches[name] = lookup(probs[name], angles, folds=with_folds,
                                    search_range_deg=searched, options=options)
            if branches[name] is not None and report is not None:
                report("from the solve cache", 1, 1)  # a warm run still says where it is
            if branches[name] is None:
                branches[name] = cached_branches(probs[name], angles, workers=workers,
                                                 progress=report, folds=with_folds,
                                                 search_range_deg=searched,
                                                 solver=solve_branches, options=options)
                if checkpoint is not None:
                    checkpoint.save(name, key,
                                    branches_to_arrays(branches[name], probs[name].n_joints))
        solutions[name] = branches[name].solutions
        frictions[name] = minimum_frictions(config, probs[name], branches[name])
        frames[name], centres[name] = guide_frame(config, probs[name], branches[name],
                                                  frictions[name])

    train_deg, elevation_deg = axes["train"], axes["elevation"]
    # which row of each guide's table serves each map cell
    pick = {name: (np.arange(train_deg.size)[:, None]
                   if config.guides[name].moves_with == "train"
                   else np.arange(elevation_deg.size)[None, :]) for name in GUIDES}
    shape = (train_deg.size, elevation_deg.size)
    ok = {name: frames[name]["ok"].to_numpy(dtype=bool)[pick[name]] for name in GUIDES}
    nowhere = {name: np.full((problem.n_pieces, 3), np.nan) for name, problem in probs.items()}
    mount = mount_loads(
        config, models, train_deg[:, None], ok,
        load_N={name: frames[name]["load_N"].to_numpy(dtype=float)[pick[name]]
                for name in GUIDES},
        centres=None if "capstan" not in models else {
            name: np.stack([nowhere[name] if c is None else c for c in centres[name]])[pick[name]]
            for name in GUIDES},
        messages={name: frames[name]["message"].to_numpy(dtype=object)[pick[name]]
                  for name in GUIDES}, shape=shape)
    cells = {
        "train_deg": np.repeat(train_deg, elevation_deg.size),
        "elevation_deg": np.tile(elevation_deg, train_deg.size),
    }
    if "paper" in models:
        for name in GUIDES:
            cells[f"{name}_load_N"] = np.broadcast_to(
                frames[name]["load_N"].to_numpy(dtype=float)[pick[name]], shape).ravel()
        cells["total_load_N"] = mount.total_load_N.ravel()
    if "capstan" in models:
        cells["lower_exit_tension_N"] = mount.guides["lower"]["exit_tension_N"].ravel()
        cells["lower_max_normal_force_N"] = mount.guides["lower"]["max_normal_force_N"].ravel()
        cells["upper_tension_rise_N"] = mount.guides["upper"]["tension_rise_N"].ravel()
        cells["upper_max_normal_force_N"] = mount.guides["upper"]["max_normal_force_N"].ravel()
        cells["tension_N"] = mount.tension_N.ravel()
        cells["slack"] = slack_column(mount.slack, mount.ok)  # null where a guide failed
        cells["total_load_N"] = mount.total_load_N.ravel()
    cells["ok"] = mount.ok.ravel()
    cells["message"] = (mount.message.ravel() if mount.message is not None else
                        pd.Categorical.from_codes(np.zeros(mount.ok.size, dtype=np.int8), [""]))
    loadmap = pd.DataFrame(cells)
    if loadmap["message"].dtype != "category":
        loadmap["message"] = loadmap["message"].astype("category")
    loadmap["status"] = pd.Categorical(cell_status(frames, pick, shape).ravel())
    envelope = sweep_envelope(config, probs, branches, frictions, axes, models, loadmap) \
        if with_folds else None
    if envelope is not None:
        for name in GUIDES:
            for column, values in envelope.guide_columns[name].items():
                frames[name][column] = values
        for column, values in envelope.cell_columns.items():
            loadmap[column] = values
    checks = shape_checks(config, probs, branches, axes, envelope)
    for name in GUIDES:
        for column, values in checks.guide_columns[name].items():
            frames[name][column] = values
    for column, values in checks.cell_columns.items():
        loadmap[column] = values
    attitudes = (pd.concat([per_branch_set(probs[name], branches[name], "attitudes",
                                        lambda n=name: attitude_frame(probs[n], solutions[n]))
                            for name in GUIDES], ignore_index=True)
                 if with_attitudes else pd.DataFrame())
    branch_table = pd.concat([branch_frame(config, probs[name], branches[name], frictions[name])
                              for name in GUIDES], ignore_index=True)
    summary = summarise(loadmap, frames, time.perf_counter() - start_time, models)
    summary["folds"] = [record for name in GUIDES
                        for record in fold_records(config, probs[name], branches[name])]
    summary["bistable_ranges"] = {name: branches[name].bistable_ranges() for name in GUIDES}
    summary["solver_options"] = options.as_dict()
    if envelope is not None:
        summary["envelope"] = envelope.summary
    summary.update(checks.summary)
    summary.update(weight_report(config, solutions))  # nothing for a massless mount
    # the headline: first in summary.json, as on stdout
    summary = {"design_load": design_load(loadmap, models, None if envelope is None
                                          else envelope.summary), **summary}
    from feedload.io.sweepdir import SCHEMA_TABLE, run_id
    identity = run_id(run_key(config, axes, models, with_folds, with_attitudes, options))
    summary.update(run_metadata(config, train, elevation), run_id=identity)
    tables = {"loadmap": loadmap, **frames, "attitudes": attitudes, "branches": branch_table}
    for table, frame in tables.items():
        frame.attrs["units"] = schema.units(SCHEMA_TABLE[table], frame.columns)
    return SweepResult(models=models, loadmap=loadmap, guides=frames, attitudes=attitudes,
                       summary=summary, branches=branch_table, run_id=identity,
                       witness=None if envelope is None else envelope.witness, mount=mount,
                       config=config, **sweep_status(loadmap, solutions))


def sweep_arguments(config, train, elevation, model, workers, progress, with_attitudes,
                    with_folds) -> tuple:
    """:func:`run_sweep`'s arguments checked (:mod:`feedload.arguments`), before any solve:
    (config, train, elevation, model, workers, progress), the grid overrides as GridAxis."""
    config = arguments.config(config)
    check_train_independent_upper(config, "a sweep")
    train, elevation = arguments.grid_axis(train, "train"), arguments.grid_axis(elevation,
                                                                               "elevation")
    arguments.flag(with_attitudes, "with_attitudes")
    arguments.flag(with_folds, "with_folds")
    model = arguments.model(model)
    problem = grid_problem((train or config.grid.train).count,
                           (elevation or config.grid.elevation).count, models_for(config, model))
    if problem:
        raise arguments.ArgumentError("train, elevation" if train or elevation
                                      else "grid.train, grid.elevation", problem)
    return (config, train, elevation, model, arguments.workers(workers, map_ok=True),
            arguments.progress(progress))


def shape_checks(config, probs, branches, axes, envelope) -> ShapeChecks:
    """The largest reactions at the fittings and the tightest bends of a sweep
    (:func:`feedload.workflows.fittings.sweep_shape_checks`): over the reachable minima
    when the sweep has an envelope, else over the lowest minima."""
    if envelope is not None:
        shapes = {name: envelope.guides[name].shapes for name in GUIDES}
        prefer = {name: functools.partial(preference, envelope.guides[name].reach)
                  for name in GUIDES}
    else:
        shapes = {name: per_branch_set(probs[name], branches[name], "lowest shapes",
                                       lambda n=name: lowest_shapes(probs[n],
                                                                    branches[n].solutions))
                  for name in GUIDES}
        prefer = None
    return sweep_shape_checks(config, shapes, axes, envelope is not None, prefer)


def cell_status(frames, pick, shape) -> np.ndarray:
    """Per cell the status text (feedload.status.Status values): 'ok', or the lower
    guide's status where it failed, else the upper's."""
    out = np.full(shape, Status.OK.value, dtype=object)
    for name in reversed(GUIDES):  # the lower guide's reason wins, as in the messages
        status = frames[name]["status"].to_numpy(dtype=object)[pick[name]]
        out = np.where(status != Status.OK.value, np.broadcast_to(status, shape), out)
    return out


def sweep_status(loadmap, solutions) -> dict:
    """``success``, ``status`` and ``message`` of a sweep (see :class:`SweepResult`)."""
    failed_cells = int((~loadmap["ok"]).sum())
    if not failed_cells:
        return {"success": True, "status": Status.OK, "message": ""}
    guide, first = next((name, s) for name in GUIDES for s in solutions[name]
                        if not s.success)
    status = first.status if failed_cells == len(loadmap) else Status.PARTIAL
    return {"success": False, "status": status,
            "message": f"{failed_cells} of {len(loadmap)} cells failed; first: {guide} "
                       f"at {first.angle_deg:g} deg: {first.message}"}


def guide_solves(config, train=None, elevation=None, with_folds=True) -> dict:
    """The solve :func:`run_sweep` asks of each guide: name -> (problem, angles [deg],
    solver options); what its cache key is made of (see feedload.io.cache)."""
    probs = problems(config)
    axes = {"train": (train or config.grid.train).values(),
            "elevation": (elevation or config.grid.elevation).values()}
    return {name: (probs[name], axes[config.guides[name].moves_with],
                   {"folds": with_folds, "search_range_deg": search_range(config, name)})
            for name in GUIDES}


def _branch_shape_frame(problem, branches) -> tuple[pd.DataFrame, list]:
    """:func:`branch_frame` without its loads (``friction_N`` and ``load_N`` empty), and its
    minima in row order."""
    everything = [(rank, m) for minima in branches.minima for rank, m in enumerate(minima)]
    if not everything:
        return pd.DataFrame(), []
    # GuideSolution.max_joint_deg, for every minimum in one call
    largest = np.degrees(np.abs(np.stack([m.joints for _, m in everything])[:, :, :3])
                         .max(axis=(1, 2)))
    minima = [m for _, m in everything]
    shapes = shape_columns(problem, minima)
    return pd.DataFrame({
        "guide": problem.name,
        "branch_id": [int(m.branch_id) for _, m in everything],
        "angle_deg": [m.angle_deg for _, m in everything],
        "energy_J": [m.energy_J for _, m in everything],
        "friction_N": np.nan, "load_N": np.nan,
        "lowest": [rank == 0 for rank, _ in everything],
        "stable": [bool(m.stable) for _, m in everything],
        "converged": [bool(m.converged) for _, m in everything],
        "iterations": [int(m.iterations) for _, m in everything],
        "constraint_residual": [m.constraint_residual for _, m in everything],
        "position_error_m": [m.position_error_m for _, m in everything],
        "rotation_error_rad": [m.rotation_error_rad for _, m in everything],
        "stationarity_residual": [m.stationarity_residual for _, m in everything],
        "max_joint_deg": largest,
        **shapes,
    }), minima


def shape_columns(problem, minima) -> dict:
    """The reactions at both fittings, flattened per axis, and the tightest bend of solved
    minima (:mod:`feedload.fittings`), as columns of the branch table: {column: values}."""
    centres = solution_centres(problem, minima)
    reactions = fitting_reactions(np.stack([m.wrench for m in minima]), centres[:, 0],
                                  centres[:, -1], centres, problem.weights)
    # fitting_reactions returns start force, start moment, end force, end moment
    order = dict(zip(("start_reaction_force_N", "start_reaction_moment_Nm",
                      "reaction_force_N", "reaction_moment_Nm"), reactions))
    columns = {}
    for key, template in VECTOR_COLUMNS:
        for k, axis in enumerate("xyz"):
            columns[template.format(axis)] = order[key][:, k]
    radius, piece = tightest_bend(centres)
    straight = ~np.isfinite(radius)
    columns["min_bend_radius_m"] = np.where(straight, np.nan, radius)
    columns["min_bend_piece"] = pd.arrays.IntegerArray(piece.astype(np.int64), straight)
    return columns


def branch_frame(config, problem, branches, frictions) -> pd.DataFrame:
    """Every minimum at every angle: guide, branch id, energy, friction, load, certificate;
    ``frictions`` is :func:`minimum_frictions` of the branch set."""
    shape, minima = per_branch_set(problem, branches, "branches",
                                lambda: _branch_shape_frame(problem, branches))
    if not minima:
        return pd.DataFrame()
    frame = shape.copy()
    entry = guide_entry_load(config, problem.name)
    load = np.concatenate(frictions) + entry
    frame["friction_N"] = load - entry
    frame["load_N"] = load
    return frame


def _fold_curvatures(problem, fold) -> tuple:
    """The summed curvature [1/m] of a fold's shape before and after (None: it did not
    land)."""
    return tuple(None if c is None else curvature_sum(c) for c in fold_centres(problem, fold))


def fold_records(config, problem, branches) -> list[dict]:
    """The folds of a branch set as the summary lists them (:func:`fold_record`)."""
    curvatures = per_branch_set(problem, branches, "folds", lambda: [
        _fold_curvatures(problem, fold) for fold in branches.folds])
    return [fold_record(config, problem, fold, curvature)
            for fold, curvature in zip(branches.folds, curvatures)]


def fold_record(config, problem, fold, curvatures) -> dict:
    """A fold as the summary lists it: where, which branch ends, where it lands, the jump.
    ``curvatures``: :func:`_fold_curvatures` of the fold."""
    chain = config.chain
    entry = guide_entry_load(config, problem.name)
    before, after = (None if c is None else float(loads.curvature_friction(
        c, chain.linear_density, chain.speed, chain.friction, problem.piece_length) + entry)
        for c in curvatures)
    return {
        "guide": problem.name, "angle_deg": round(fold.angle_deg, 4),
        "moving": "up" if fold.direction > 0 else "down",
        "branch_id": fold.branch_id, "lands_on_branch_id": fold.lands_on_branch_id,
        "energy_released_J": None if after is None else fold.energy_released_J,
        "load_before_N": before, "load_after_N": after,
        "load_jump_N": None if after is None else after - before,
        "message": fold.message, "stalled": bool(getattr(fold, "stalled", False)),
        "reach_edge": bool(getattr(fold, "reach_edge", False)),
    }


def summarise(loadmap, frames, wall_time_s, models) -> dict:
    """Grid size, wall time, load extremes and where they occur, failed points."""
    good = loadmap[loadmap["ok"]]
    summary = {
        "models": list(models),
        "grid": {"train": int(loadmap["train_deg"].nunique()),
                 "elevation": int(loadmap["elevation_deg"].nunique()),
                 "cells": len(loadmap)},
        "attitude_solves": {name: len(frames[name]) for name in GUIDES},
        "wall_time_s": round(float(wall_time_s), 3),
        "failed_cells": int((~loadmap["ok"]).sum()),
        "failed_points": [
            {"guide": name, "angle_deg": float(angle), "message": message}
            for name in GUIDES for angle, message in frames[name].loc[
                ~frames[name]["ok"], ["angle_deg", "message"]].itertuples(index=False)],
    }
    # the headline is the first model's; every model's extremes are in load_extremes (every
    # key is there when no cell solved: the extremes empty, the headline null)
    summary["load_extremes"] = {model: load_extremes(loadmap, model) if len(good) else {}
                                for model in models}
    for key in ("max", "min"):
        summary[f"{key}_total_load"] = summary["load_extremes"][models[0]].get(key)
    summary["slack"] = {model: sweep_slack(loadmap, model) for model in models}
    summary["bistable_angles"] = {
        name: int((frames[name]["n_minima"] > 1).sum()) for name in GUIDES}
    summary["weakly_supported_angles"] = {
        name: [float(a) for a in frames[name].loc[
            frames[name]["search_weak"].fillna(False).astype(bool), "angle_deg"]]
        if "search_weak" in frames[name] else [] for name in GUIDES}
    return summary


def sweep_slack(loadmap, model) -> dict | None:
    """A model's slack cells in ``summary.json`` (:func:`feedload.loadmap.slack_summary`,
    null for the paper model), with ``envelope_count``: the cells where the belt goes
    slack on some pair of reachable branches (null without an envelope)."""
    record = slack_summary(loadmap, model, note=f"{SLACK_NOTE}; {SLACK_LEFT_OUT}")
    if record is not None:
        record["envelope_count"] = (int(slack_mask(loadmap, "envelope_slack").sum())
                                    if "envelope_slack" in loadmap else None)
    return record


def run_metadata(config, train=None, elevation=None, config_name=None) -> dict:
    """What a sweep's summary.json says about the run itself.

    Returns ``feedload_version``, ``created_utc`` (ISO 8601), ``config`` (its absolute
    path, :func:`feedload.config.mapping.config_origin`, or ``config_name``),
    ``config_sha256`` (:attr:`feedload.config.Config.sha256`, of the values solved) and
    ``grid_deg``: per axis ``start``, ``stop``, ``step`` [deg] and ``count``. ``train``,
    ``elevation``: the grid overrides (None: the config's grid).
    """
    import datetime

    from feedload import __version__
    from feedload.config.mapping import config_origin
    axes = (("train", train or config.grid.train),
            ("elevation", elevation or config.grid.elevation))
    return {
        "feedload_version": __version__,
        "created_utc": datetime.datetime.now(datetime.timezone.utc).isoformat(
            timespec="seconds"),
        "config": config_name or config_origin(config),
        "config_sha256": config.sha256,
        "grid_deg": {name: {"start": axis.start, "stop": axis.stop, "step": axis.step,
                            "count": axis.count} for name, axis in axes},
    }
