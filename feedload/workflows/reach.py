"""Can each guide reach its targets? Checks made before any solve: the geometry, the
joint limits (a bounded least squares), the sanity of the config's numbers, and how the
guides' weight compares with what they carry (:func:`weight_report`)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from feedload.geometry import axis_rotation
from feedload.mount import (
    GUIDES,
    guide_weights,
    piece_mass,
    problems,
    search_range,
    upper_depends_on_train,
    weight_note,
)
from feedload.solver import available_length, reach_refusals
from feedload.solver.resolution import envelope_warnings

#: a rotation limit under this is taken as a slip, radians typed for degrees [deg]
SMALL_LIMIT_DEG = 1.0
#: a straight length over this many times the largest end-to-end distance is taken as a
#: slip [-]: a guide bent into a half circle is pi/2 = 1.57 times its chord, a length in
#: millimetres or centimetres typed as metres 100 to 1000 times
LONG_GUIDE_RATIO = 2.0
#: ``validate`` checks a guide with joint limits at its grid angles at most this far
#: apart [deg] (more on a finer grid would cost time and add little: the reach inside the
#: limits changes slowly with the angle)
LIMIT_CHECK_SPACING_DEG = 15.0


def end_distances(problem, angles_deg) -> np.ndarray:
    """Distance [m] from the start fitting's centre to the end fitting's at each angle of
    ``angles_deg`` [deg]: the end turned about the guide's axis (as the kernels'
    ``target_pose`` turns it; in numpy here, so that a check before a solve, or a ``point``
    answered from the solve cache, loads no compiled code)."""
    arm = problem.end_r - problem.axis_point
    ends = np.array([problem.axis_point + axis_rotation(problem.axis_direction, a) @ arm
                     for a in np.radians(np.atleast_1d(np.asarray(angles_deg, dtype=float)))])
    return np.linalg.norm(ends - problem.start_r, axis=1)


def reach_report(config, angles=None) -> list[dict]:
    """Per guide: length, end-to-end distance range over its angles, and reachability.

    Parameters
    ----------
    config : feedload.config.Config
    angles : dict of {'train', 'elevation'} -> array [deg], optional  (default: config grid)
    """
    if angles is None:
        angles = {"train": config.grid.train.values(),
                  "elevation": config.grid.elevation.values()}
    rows = []
    for name, problem in problems(config).items():
        moves_with = config.guides[name].moves_with
        guide_angles = np.asarray(angles[moves_with], dtype=float)
        distance = end_distances(problem, guide_angles)
        available, note = available_length(problem)
        worst = int(np.argmax(distance))
        rows.append({
            "guide": name, "pieces": problem.n_pieces, "piece_length_m": problem.piece_length,
            "length_m": problem.length, "moves_with": moves_with,
            "angle_min_deg": float(guide_angles.min()), "angle_max_deg": float(guide_angles.max()),
            "distance_min_m": float(distance.min()), "distance_max_m": float(distance.max()),
            "available_m": available, "slide_note": note,
            "reachable": bool(distance.max() <= available),
            "worst_angle_deg": float(guide_angles[worst]),
        })
    return rows


def weight_report(config, solutions=None) -> dict:
    """What ``summary.json`` and ``validate`` say of the guides' weight: {} when both are
    massless (their output is then what it was before guides had weight), else

    - ``weight``: ``guides``, per guide ``weight_N``, ``euler_load_N`` and
      ``weight_to_euler`` (:func:`feedload.mount.guide_weights`), and ``notes``, one line
      per guide whose weight dominates (ratio over 1, :func:`feedload.mount.weight_note`);
      with a sweep's ``solutions`` (name -> the lowest minimum per angle), also per guide
      ``on_stops``, the angles whose lowest minimum rests on a joint stop, and a note for a
      guide whose weight dominates and holds it on its stops;
    - ``upper_per_train``: whether the upper guide's shape depends on train as well
      (:func:`feedload.mount.upper_depends_on_train`), so that it is solved per train angle.
    """
    if not any(piece_mass(config, name) > 0 for name in GUIDES):
        return {}
    records = guide_weights(config)
    notes = [note for name in GUIDES if (note := weight_note(name, records[name]))]
    for name in GUIDES if solutions is not None else ():
        solved = [s for s in solutions[name] if s.success]
        resting = sum(1 for s in solved if s.active_limits)
        records[name]["on_stops"] = resting
        if resting and records[name]["weight_to_euler"] > 1.0:
            notes.append(f"{name} guide: its lowest minimum rests on its joint stops at "
                         f"{resting} of {len(solved)} angles, its weight "
                         f"{records[name]['weight_to_euler']:.3g} times its Euler load: the "
                         "weight holds it on them")
    return {"weight": {"guides": records, "notes": notes},
            "upper_per_train": upper_depends_on_train(config)}


def search_envelope_warnings(config) -> dict[str, list[str]]:
    """Per guide: the ways in which its problem lies outside what the search has been
    tested on (:func:`feedload.solver.resolution.envelope_warnings`), none for most."""
    return {name: envelope_warnings(problem) for name, problem in problems(config).items()}


# ----------------------------------------------------------------------------- sanity


def sanity_warnings(config, grid=None, fitted_on_grid=True) -> list[str]:
    """Numbers in ``config`` that are valid but most likely slips, one line each naming
    the config field, its value and the likely cause (none for a sound config):

    - a rotation limit (``guides.G.limits.bend_x``, ``bend_y``, ``twist``) under
      ``SMALL_LIMIT_DEG``: radians typed for degrees?
    - a straight length over ``LONG_GUIDE_RATIO`` times the largest end-to-end distance
      over the guide's grid angles: a length unit slip, or a wrong piece count?
    - with ``fitted_on_grid`` (a sweep; not ``point``, which solves at the assembly angle
      itself), an ``assembly`` angle that is not a grid angle, and the grid angle the
      sweep takes instead (:func:`feedload.workflows.envelope.fitted_index`).

    Parameters
    ----------
    config : feedload.config.Config
    grid : dict of {'train', 'elevation'} -> (GridAxis, label), optional
        The swept axes and how to name them (default: the config's, ``grid.train``, ...)
    fitted_on_grid : bool  Warn of an assembly angle off the grid
    """
    grid = {axis: (getattr(config.grid, axis), f"grid.{axis}")
            for axis in ("train", "elevation")} | (grid or {})
    out = []
    for name in GUIDES:
        limits = config.guides[name].limits
        for key in ("bend_x", "bend_y", "twist"):
            value = None if limits is None else getattr(limits, key)
            if value is not None and value < SMALL_LIMIT_DEG:
                out.append(f"guides.{name}.limits.{key}: {value:g} deg is under "
                           f"{SMALL_LIMIT_DEG:g} deg: radians typed for degrees? ({value:g} "
                           f"rad would be {np.degrees(value):.4g} deg; limits are in degrees)")
    angles = {axis: spec[0].values() for axis, spec in grid.items()}
    for row in reach_report(config, angles):
        ratio = row["length_m"] / max(row["distance_max_m"], 1e-300)
        if ratio > LONG_GUIDE_RATIO:
            name = row["guide"]
            out.append(
                f"guides.{name}.piece_length: {row['piece_length_m']:g} m gives a straight "
                f"length of {row['length_m']:.6g} m ({row['pieces']} pieces), {ratio:.3g} "
                f"times the largest end-to-end distance {row['distance_max_m']:.4f} m over "
                f"{row['moves_with']} {row['angle_min_deg']:g}..{row['angle_max_deg']:g} "
                f"deg (more than {LONG_GUIDE_RATIO:g} times): millimetres or centimetres "
                f"typed as metres, or a wrong guides.{name}.pieces?")
    if fitted_on_grid:
        from feedload.workflows.envelope import fitted_index
        for axis in sorted({config.guides[name].moves_with for name in GUIDES}):
            spec, label = grid[axis]
            values = spec.values()
            assembly = float(getattr(config.assembly, axis))
            nearest = float(values[fitted_index(values, assembly)])
            if abs(nearest - assembly) > 1e-9:
                cause = ("a typo? (put the assembly on the grid)" if label.startswith("grid.")
                         else "the override leaves the assembly out")
                out.append(
                    f"assembly.{axis}: {assembly:g} deg is not on {label} "
                    f"({spec.start:g}..{spec.stop:g} step {spec.step:g} deg): the sweep "
                    f"takes the guides as fitted at {nearest:g} deg, the nearest {axis} "
                    f"angle of the grid; {cause}")
    return out


# ----------------------------------------------------------------------------- limits


@dataclass
class LimitReach:
    """Whether a guide with joint limits can hold its end pose inside them, checked by the
    bounded least squares the solver's last resort uses
    (:func:`feedload.solver.bounded.closest_pose`) at ``angles_deg``.

    Attributes
    ----------
    guide : str
    axis : str  'train' or 'elevation'
    angles_deg : list of float  The angles checked [deg], ascending
    assembly_deg : float  The assembly angle [deg] (one of ``angles_deg``)
    refusals : dict float -> str  Angle [deg] -> the message ``point`` gives there
    seconds : float  Wall time of the check [s]
    """

    guide: str
    axis: str
    angles_deg: list
    assembly_deg: float
    refusals: dict = field(default_factory=dict)
    seconds: float = 0.0

    @property
    def refused(self) -> bool:
        """The guide cannot be fitted: unreachable at the assembly or at every angle."""
        return bool(self.refusals) and (self.assembly_deg in self.refusals
                                        or len(self.refusals) == len(self.angles_deg))


def limit_check_angles(config, name) -> np.ndarray:
    """The angles [deg] at which ``validate`` checks a guide's reach inside its limits:
    its grid angles at most ``LIMIT_CHECK_SPACING_DEG`` apart (every one on a coarser
    grid), the ends of its search range and the assembly angle."""
    axis_name = config.guides[name].moves_with
    axis = getattr(config.grid, axis_name)
    every = max(1, int(np.floor(LIMIT_CHECK_SPACING_DEG / axis.step + 1e-9)))
    angles = list(axis.values()[::every]) + list(search_range(config, name))
    angles.append(float(getattr(config.assembly, axis_name)))
    return np.unique(np.round(angles, 10))


def limit_reach(config) -> list[LimitReach]:
    """Per guide with joint limits: where it cannot hold its end pose inside them, in the
    words ``point`` uses there (:func:`feedload.solver.problem.no_minimum_message` over
    :func:`feedload.solver.bounded.unreachable_message`). An angle counts as unreachable
    where the smallest end-pose error of the bounded least squares exceeds
    ``UNREACHABLE_ERROR``, as in the solver's last resort; the least squares there also
    starts from the nearest solved angles, here from the closest poses of the nearest
    angles found reachable. Angles the guide cannot stretch to are left to
    :func:`reach_report`."""
    import time

    from feedload.solver import bounded  # scipy.optimize: only where a guide has limits
    from feedload.solver.problem import no_minimum_message
    out = []
    for name, problem in problems(config).items():
        if not problem.has_limits:
            continue
        start = time.perf_counter()
        axis = config.guides[name].moves_with
        angles = limit_check_angles(config, name)
        too_far = reach_refusals(problem, angles)
        checked = [float(a) for a in angles if float(a) not in too_far]
        misses, poses = {}, {}   # angle -> (errors, the warm angles tried); angle -> joints
        # up, each angle from the closest poses of the two nearest angles found reachable;
        # then a miss again, down, from those nearest to it now (found above it)
        for angle in checked + checked[::-1]:
            warm = tuple(sorted(poses, key=lambda a, at=angle: abs(a - at))[:2])
            if angle in poses or (angle in misses and misses[angle][1] == warm):
                continue
            pos, rot, joints = bounded.closest_pose(problem, np.radians(angle),
                                                    [poses[a] for a in warm])
            if max(pos, rot) <= bounded.UNREACHABLE_ERROR:
                poses[angle] = joints
                misses.pop(angle, None)
            else:
                misses[angle] = ((pos, rot), warm)
        assembly = round(float(getattr(config.assembly, axis)), 10)
        refusals = {a: no_minimum_message(problem, None, a, bounded.unreachable_message(*e[0]))
                    for a, e in sorted(misses.items())}
        out.append(LimitReach(name, axis, checked, assembly, refusals,
                              time.perf_counter() - start))
    return out
