"""Can each guide reach its targets? Geometry checks made before any solve."""

from __future__ import annotations

import numpy as np

from feedload.mount import problems
from feedload.solver import available_length
from feedload.solver.resolution import envelope_warnings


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
        _, target_r = problem.targets(np.radians(guide_angles))
        distance = np.linalg.norm(target_r - problem.start_r, axis=1)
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


def search_envelope_warnings(config) -> dict[str, list[str]]:
    """Per guide: the ways in which its problem lies outside what the search has been
    tested on (:func:`feedload.solver.resolution.envelope_warnings`), none for most."""
    return {name: envelope_warnings(problem) for name, problem in problems(config).items()}
