"""Loads along a slew, history included: each guide stays on its branch until it folds.

A guide with several stable shapes follows the one it is on as the mount moves. Where
that branch ends (a fold) the guide snaps: it descends in energy to another minimum
(:func:`feedload.solver.descent.descend`) and carries on from there. So the load at a direction
depends on the way the mount came to it: out and back over a bistable range differ.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from feedload import arguments
from feedload.arguments import (  # noqa: F401 - the trajectory's rules, re-exported here
    TRAJECTORY_COLUMNS,
    TrajectoryError,
    check_trajectory,
)
from feedload.io import schema
from feedload.io.cache import cached_branches
from feedload.io.schema import apply_dtypes
from feedload.loadmap import slack_column
from feedload.mount import (
    GUIDES,
    check_train_independent_upper,
    guide_angle,
    guide_loads,
    models_for,
    mount_loads,
    problems,
    search_range,
)
from feedload.solver import (
    FOLD_RESOLUTION_DEG,
    SAME_MINIMUM_TOL,
    pieces,
    reach_refusals,
    refine_walk_end,
    same_shape,
    walk,
)
from feedload.workflows.point import solve_guide_direction
from feedload.workflows.progress import for_guide

#: snaps allowed between two consecutive path points before the point is given up
MAX_SNAPS_PER_STEP = 8


@dataclass
class GuideTrack:
    """One guide along a path: per point its shape, the end wrench that holds it, its
    branch and whether it snapped.

    ``wrench`` is the solve's own (F, M) [N, N m]: on a joint at a stop the springs do not
    balance it (the stop carries the rest), so it cannot be recovered from the shape.
    """

    joints: list
    energy_J: np.ndarray
    branch_id: list
    snap: np.ndarray
    ok: np.ndarray
    message: list
    wrench: list = None

    def __post_init__(self):
        if self.wrench is None:
            self.wrench = [None] * len(self.joints)


#: the rule for the waypoint counts of a slew with several legs
WAYPOINT_COUNTS = "needs as many waypoints as the train's (or just one)"


def slew(waypoints_train, waypoints_elevation, steps):
    """Angles [deg] of a straight slew through waypoints, ``steps`` points per leg.

    Parameters
    ----------
    waypoints_train, waypoints_elevation : sequence of float  Waypoints [deg]; a single
        value holds that axis still. With several legs both need the same count (or one).
    steps : int  Points per leg, both ends included (>= 2)

    Raises
    ------
    feedload.errors.ArgumentError  a waypoint that is no finite angle, counts that do not
        match, ``steps`` below 2
    """
    train = np.asarray(arguments.waypoints(waypoints_train, "waypoints_train"))
    elevation = np.asarray(arguments.waypoints(waypoints_elevation, "waypoints_elevation"))
    steps = arguments.integer(steps, "steps", 2)
    legs = max(train.size, elevation.size) - 1
    if legs == 0:
        return pd.DataFrame({"train_deg": train, "elevation_deg": elevation})
    if train.size == 1:
        train = np.repeat(train, legs + 1)
    if elevation.size == 1:
        elevation = np.repeat(elevation, legs + 1)
    if train.size != elevation.size:
        raise arguments.ArgumentError("waypoints_elevation", WAYPOINT_COUNTS)
    if legs * (steps - 1) + 1 > arguments.MAX_PATH_POINTS:
        raise arguments.ArgumentError("steps", f"{steps} points per leg over {legs} leg"
                                      f"{'s' if legs > 1 else ''} make "
                                      f"{legs * (steps - 1) + 1:,} points; a path may have "
                                      f"at most {arguments.MAX_PATH_POINTS:,}")
    fraction = np.linspace(0.0, 1.0, steps)
    parts = []
    for leg in range(legs):
        part = np.column_stack([train[leg] + fraction * (train[leg + 1] - train[leg]),
                                elevation[leg] + fraction * (elevation[leg + 1] - elevation[leg])])
        parts.append(part if leg == 0 else part[1:])
    points = np.vstack(parts)
    return pd.DataFrame({"train_deg": points[:, 0], "elevation_deg": points[:, 1]})


def follow(problem, angles_deg, workers=-1, search_range_deg=None, progress=None,
           start=None) -> GuideTrack:
    """Follow one guide along ``angles_deg`` [deg], starting on the lowest minimum.

    Between consecutive points the current shape is continued; where its branch ends the
    guide descends from the fold to the minimum it reaches, flags ``snap``, and goes on.
    ``progress``: callable(stage, done, total) or None, as for ``solve_branches``.
    ``start``: the lowest minimum at the first angle (a GuideSolution), when solved
    already; else it is solved at that angle alone.
    """
    from feedload.solver import descent  # numba code: compiled on the first slew, not on import
    angles = np.asarray(angles_deg, dtype=float)
    first = start or cached_branches(problem, [angles[0]], workers=workers, folds=False,
                                     search_range_deg=search_range_deg,
                                     progress=progress).solutions[0]
    count = angles.size
    track = GuideTrack(joints=[None] * count, energy_J=np.full(count, np.nan),
                       branch_id=[None] * count, snap=np.zeros(count, bool),
                       ok=np.zeros(count, bool), message=[""] * count)
    if not first.success:
        track.message[0] = first.message
        return _fail_rest(track, 0, problem, angles)
    lam, q = first.wrench.copy(), first.joints.copy()
    track.joints[0], track.wrench[0], track.energy_J[0], track.ok[0] = q, lam, first.energy_J, True
    step = np.radians(3.0)
    for i in range(1, count):
        current, goal = np.radians(angles[i - 1]), np.radians(angles[i])
        for _ in range(MAX_SNAPS_PER_STEP + 1):
            walked = walk(problem, np.array([current, goal]), 0, 1, lam, q, step)
            if walked.last == 1:
                lam, q = walked.reached.wrench, walked.reached.joints
                break
            # finer steps, over stalls of Newton's small basin, as the sweep's folds are found
            refined = refine_walk_end(problem, walked.end_angle_rad, goal, walked.end_wrench,
                                      walked.end_joints, step)
            end_angle, end_q = refined.angle_rad, refined.joints
            if refined.reached is not None:
                lam, q = refined.reached.wrench, refined.reached.joints
                break
            if refined.stalled:
                track.message[i] = (f"the continuation stalls at {np.degrees(end_angle):.3f} "
                                    "deg (Newton on the end wrench fails there; no snap seen)")
                break
            # the branch ends at end_angle: snap to where descent leads
            direction = 1.0 if goal > current else -1.0
            past = end_angle + direction * np.radians(FOLD_RESOLUTION_DEG)
            landing = descent.descend(problem, past, end_q)
            track.snap[i] = True
            if not landing.success:
                track.message[i] = f"snap at {np.degrees(end_angle):.3f} deg: {landing.message}"
                break
            current, lam, q = past, landing.wrench, landing.joints
        else:
            track.message[i] = "too many snaps between two path points"
        if track.message[i]:
            return _fail_rest(track, i, problem, angles)
        track.joints[i], track.wrench[i], track.ok[i] = q, lam, True
        track.energy_J[i] = problem.energy(q)
        if progress is not None:
            progress("following the path", i, count - 1)
    return track


def _fail_rest(track, index, problem, angles_deg):
    """Fail the points from ``index`` on with its reason, or, at a point out of the guide's
    reach, with that (the reason a point gives on its own)."""
    unreachable = reach_refusals(problem, angles_deg[index:])
    reason = track.message[index]
    for j in range(index, len(track.ok)):
        track.ok[j] = False
        track.message[j] = unreachable.get(float(angles_deg[j]), reason)
    return track


def label_branches(problem, angles_deg, track, workers=-1, search_range_deg=None, progress=None,
                   solved=None):
    """Give each tracked shape the branch id of a solve over the path's angle range.

    The branches are ``solved`` = (GuideBranches, its angles [deg]) when given and its
    angles cover the path (``run_path`` gives the guide's solve over the config's grid, the
    sweep's, so that the ids are the sweep's and ``point``'s); else those of
    :func:`feedload.solver.equilibrium.solve_branches` on a 1 deg grid covering the path
    (searched over ``search_range_deg`` too). A shape is continued, from the wrench that
    holds it, to the nearest solved angle and matched there. A solved point
    whose shape matches nothing there (the walk to the grid angle stalls at a stop) keeps
    the branch of the point before when it was continued from it without a snap: that is
    what a branch is (minima joined by continuation, docs/solver.md "Terms").
    """
    angles = np.asarray(angles_deg, dtype=float)
    if solved is not None and solved[1].min() <= angles.min() \
            and angles.max() <= solved[1].max():
        branches, grid = solved[0], np.asarray(solved[1], dtype=float)
    else:
        lo, hi = np.floor(angles.min()), np.ceil(angles.max())
        grid = np.arange(lo, hi + 0.5, 1.0)
        branches = cached_branches(problem, grid, workers=workers, folds=False,
                                   search_range_deg=search_range_deg, progress=progress)
    for i, (angle, joints, wrench) in enumerate(zip(angles, track.joints, track.wrench)):
        if joints is None or not track.ok[i]:
            continue
        # continue the shape to the nearest grid angle (or, past a fold, the next nearest)
        # and compare joint by joint with the minima there
        for nearest in np.argsort(np.abs(grid - angle), kind="stable")[:2]:
            target = np.radians([angle, grid[nearest]])
            walked = walk(problem, target, 0, 1, wrench, joints, np.radians(3.0))
            if walked.last != 1:
                continue
            shape = walked.reached.joints
            match = [m.branch_id for m in branches.minima[nearest]
                     if m.branch_id is not None
                     and same_shape(m.joints, shape, max(1e-5, 100 * SAME_MINIMUM_TOL))]
            if match:
                track.branch_id[i] = int(match[0])
                break
        if track.branch_id[i] is None and i > 0 and track.ok[i - 1] and not track.snap[i]:
            track.branch_id[i] = track.branch_id[i - 1]
    return track


def run_path(config, points: pd.DataFrame, model=None, workers=-1, progress=None,
             options=None) -> pd.DataFrame:
    """Loads along a path of (train_deg, elevation_deg) points, with history.

    Parameters
    ----------
    config : feedload.config.Config
    points : DataFrame with ``train_deg`` and ``elevation_deg`` (or ``elev_deg``) [deg] and
        optionally ``time_s`` [s], checked as a trajectory file is
        (:func:`feedload.arguments.check_trajectory`: finite values, time increasing)
    model : {'paper', 'capstan', 'both'} or None
    workers : int or map-like callable  Threads (-1: every core); results do not depend on it
    progress : callable(guide, stage, done, total) or None  Called as work finishes
        (:mod:`feedload.workflows.progress`)
    options : feedload.solver.options.SolverOptions, mapping or None  The solver's knobs of
        the guides' solves (None: the defaults)

    Each guide starts on the lowest minimum at the first point, from the solve ``point``
    makes there (:func:`feedload.workflows.point.solve_guide_direction`), and its branch ids
    are that solve's: on the config's grid, the sweep's.

    Returns
    -------
    DataFrame: ``time_s`` (when given), both angles, per guide ``branch`` id, ``energy_J``,
    ``load_N`` and ``snap``, the ``total_load_N``, ``snap`` (either guide), ``ok`` and
    ``message``; with the capstan model also ``tension_N`` and ``slack`` (null where a
    guide failed; where true the tension is not a load, feedload.loadmap.SLACK_NOTE).
    ``attrs['run_id']``: the path's run id (:func:`path_run_id`); ``attrs['units']``: the
    columns' units.

    Raises
    ------
    feedload.errors.ArgumentError  before any solve: ``points`` that is no DataFrame, lacks
        a column, holds a non-finite value or a ``time_s`` that does not increase
        (:class:`feedload.arguments.TrajectoryError`), or another bad argument
    """
    config = arguments.config(config)
    check_train_independent_upper(config, "a path")
    out = check_trajectory(points, require_time=False)
    model, workers = arguments.model(model), arguments.workers(workers, map_ok=True)
    progress = arguments.progress(progress)
    models = models_for(config, model)
    probs = problems(config)
    tracks = {}
    for name in GUIDES:
        angles = guide_angle(config, name, out["train_deg"].to_numpy(),
                             out["elevation_deg"].to_numpy())
        report = for_guide(progress, name)
        start = solve_guide_direction(config, name, angles[0], workers, report, options)
        track = follow(probs[name], angles, workers=workers,
                       search_range_deg=search_range(config, name), progress=report,
                       start=start.solution)
        tracks[name] = label_branches(probs[name], angles, track, workers=workers,
                                      search_range_deg=search_range(config, name),
                                      progress=report,
                                      solved=(start.branches, start.angles_deg))
        out[f"{name}_branch"] = pd.array(track.branch_id, dtype="Int64")
        out[f"{name}_energy_J"] = np.where(track.ok, track.energy_J, np.nan)
        out[f"{name}_load_N"] = [float(guide_loads(config, probs[name], c)) if ok else np.nan
                                 for c, ok in zip(_centres(probs[name], track), track.ok)]
        out[f"{name}_snap"] = track.snap
    ok = {name: tracks[name].ok for name in GUIDES}
    centres = None
    if "capstan" in models:
        centres = {name: _centres(probs[name], tracks[name]) for name in GUIDES}
    mount = mount_loads(config, models, out["train_deg"].to_numpy(), ok,
                        load_N={name: out[f"{name}_load_N"].to_numpy(dtype=float)
                                for name in GUIDES},
                        centres=centres,
                        messages={name: np.array(tracks[name].message, dtype=object)
                                  for name in GUIDES})
    out["snap"] = out["lower_snap"] | out["upper_snap"]
    if "paper" in models:
        out["paper_total_load_N"] = mount.paper_total_load_N
    if "capstan" in models:
        out["tension_N"] = mount.tension_N
        out["slack"] = slack_column(mount.slack, mount.ok)  # null where a guide failed
    out["total_load_N"] = mount.total_load_N
    out["ok"] = mount.ok
    out["message"] = ["" if mount.message is None else mount.message[i] for i in range(len(out))]
    out.attrs["run_id"] = path_run_id(config, out, models, options)
    # the schema's dtypes: branch ids nullable integers (a CSV cell 3, or empty), not floats
    apply_dtypes(out, "path")
    out.attrs["units"] = schema.units("path", out.columns)
    return out


def path_run_key(config, points, models, options=None) -> dict:
    """What a path's results depend on (its run id is the digest of this, as a sweep's is
    of :func:`feedload.workflows.sweep.run_key`): the feedload version, the config text,
    the trajectory (its times when given, and angles [deg], exactly), the load models and
    the solver options."""
    from feedload import __version__
    from feedload.solver.options import resolve as resolve_options
    return {"feedload_version": __version__, "config": config.canonical_text,
            "trajectory": {column: [float(v).hex() for v in points[column]]
                           for column in TRAJECTORY_COLUMNS if column in points},
            "models": list(models), "solver_options": resolve_options(options).as_dict()}


def path_run_id(config, points, models, options=None) -> str:
    """The run id of a path (:func:`path_run_key`), as ``feedload path`` writes it into the
    table's metadata; :func:`run_path` puts it in the table's ``attrs['run_id']``."""
    from feedload.io.sweepdir import run_id
    return run_id(path_run_key(config, points, models, options))


#: the load columns of a path table, by model
LOAD_COLUMNS = {"paper": "paper_total_load_N", "capstan": "tension_N"}


def _where(table, index) -> dict:
    """Row ``index`` of a path table: its number (from 1, as a trajectory's rows are
    counted), time [s] (None without one) and angles [deg]."""
    row = table.iloc[index]
    return {"row": int(index) + 1,
            "time_s": float(row["time_s"]) if "time_s" in table else None,
            "train_deg": float(row["train_deg"]), "elevation_deg": float(row["elevation_deg"])}


def path_summary(table: pd.DataFrame) -> dict:
    """What a path run says in brief (JSON-ready): the points, the snaps, the largest load
    of each model along the solved rows and where, and where the path ends.

    Parameters
    ----------
    table : DataFrame  :func:`run_path`'s

    Returns
    -------
    dict: ``points``; ``snaps`` (count) and ``snap_rows`` (each a row's place, which guides
    snapped, ``total_load_N`` or None where the row failed); ``failed_points``;
    ``slack_points``: rows where the belt goes slack (None without the capstan model);
    ``max_load``: model -> {``load_N`` [N], row, ``time_s``, ``train_deg``,
    ``elevation_deg``}, the peak over the solved rows (the capstan tension's over the taut
    ones), or None when there is none; ``end``: the last row's
    place and ``total_load_N`` when every row solved (``complete`` True), else the last
    solved row (None when none) with ``complete`` False and ``stops_at`` the first failed
    row with its message
    """
    ok = table["ok"].to_numpy(dtype=bool)
    snaps = np.flatnonzero(table["snap"].to_numpy(dtype=bool))
    out = {"points": len(table), "snaps": int(snaps.size), "failed_points": int((~ok).sum())}
    out["snap_rows"] = [
        {**_where(table, i),
         "guides": [g for g in GUIDES if bool(table[f"{g}_snap"].iloc[i])],
         "total_load_N": float(table["total_load_N"].iloc[i]) if ok[i] else None}
        for i in snaps]
    # a slack row's tension is not a load on the mechanism: the peak is over taut rows
    slack = (table["slack"].fillna(False).to_numpy(dtype=bool) if "slack" in table
             else np.zeros(len(table), dtype=bool))
    out["slack_points"] = int(slack.sum()) if "slack" in table else None
    out["max_load"] = {}
    for model, column in LOAD_COLUMNS.items():
        if column not in table:
            continue
        counted = ok & ~slack if model == "capstan" else ok
        values = np.where(counted, table[column].to_numpy(dtype=float), np.nan)
        if np.isfinite(values).any():
            top = int(np.nanargmax(values))
            out["max_load"][model] = {"load_N": float(values[top]), **_where(table, top)}
        else:
            out["max_load"][model] = None
    solved = np.flatnonzero(ok)
    complete = bool(ok.all())
    last = len(table) - 1 if complete else (int(solved[-1]) if solved.size else None)
    end = {"complete": complete, "solved": None if last is None else {
        **_where(table, last), "total_load_N": float(table["total_load_N"].iloc[last])}}
    if not complete:
        first = int(np.flatnonzero(~ok)[0])
        end["stops_at"] = {**_where(table, first), "message": str(table["message"].iloc[first])}
    out["end"] = end
    return out


def _centres(problem, track):
    """Piece centres (A, n, 3) [m] along a track; NaN where it has no shape."""
    centres = np.full((len(track.joints), problem.n_pieces, 3), np.nan)
    for i, (joints, good) in enumerate(zip(track.joints, track.ok)):
        if good:
            centres[i] = pieces.piece_frames(problem, joints)[1]
    return centres

