"""The guides' shapes that the attitude pictures draw, solved where no table holds them.

The pictures never solve (:mod:`feedload.viz`): a command asks this module for the
:class:`~feedload.reading.Attitude` of each direction to draw, then hands it to the picture.

- :func:`sweep_attitudes`: the directions of a sweep's pictures. A grid direction is read
  from ``attitudes.parquet``; a direction off the grid (``--at``) is solved afresh from the
  config that the sweep's files carry.
- :func:`point_attitude`: the direction that ``feedload point`` has just solved.
"""

from __future__ import annotations

from feedload.io.sweepdir import GUIDES, SweepData
from feedload.reading import Attitude, stop_pairs, stored_attitude


def solved_shapes(solved) -> dict:
    """Both guides' per-piece tables of :func:`feedload.workflows.point.solve_direction`'s result
    (None for a failed guide)."""
    from feedload.workflows.sweep import attitude_frame
    shapes = {}
    for name in GUIDES:
        problem, solution = solved[name]
        frame = attitude_frame(problem, [solution])
        shapes[name] = frame if len(frame) else None
    return shapes


def solved_stops(solved) -> dict:
    """Each guide's joints on a stop in :func:`feedload.workflows.point.solve_direction`'s
    result: guide name -> (joint, coordinate) pairs (empty for a failed guide)."""
    stops = {}
    for name in GUIDES:
        _, solution = solved[name]
        stops[name] = stop_pairs(solution.active_limits) if solution.success else []
    return stops


def result_loads(result) -> dict:
    """The loads of :func:`feedload.workflows.point.evaluate_direction`'s result for a picture: guide
    loads and totals of every model it holds, and each failed guide's reason."""
    out = {name: result[name]["load_N"] for name in GUIDES}
    out["paper"] = result.get("paper_total_load_N")
    out["capstan"] = result.get("tension_N")
    out["failed"] = {name: result[name]["message"] for name in GUIDES
                     if not result[name]["ok"]}
    return out


def unweighted_shapes(config, train_deg, elevation_deg, workers=-1, progress=None) -> dict:
    """The per-piece tables of each heavy guide's lowest minimum at one direction with the
    same mount but massless guides: guide name -> table (None where it failed), for the
    heavy guides only ({} for a massless mount). What ``feedload point --plot`` draws
    dashed beside the heavy shapes, to show the sag."""
    from feedload.mount import piece_mass
    from feedload.workflows.point import solve_guides
    heavy = [name for name in GUIDES if piece_mass(config, name) > 0]
    if not heavy:
        return {}
    massless = config.with_values({**{f"guides.{name}.mass_per_piece": 0.0 for name in heavy},
                                   **{f"guides.{name}.carries_belt_weight": False
                                      for name in heavy}})
    guides = solve_guides(massless, train_deg, elevation_deg, workers=workers,
                          progress=progress)
    shapes = solved_shapes({name: (g.problem, g.solution) for name, g in guides.items()})
    return {name: shapes[name] for name in heavy}


def point_attitude(train_deg, elevation_deg, solved, result) -> Attitude:
    """The attitude of one direction solved by ``feedload point``.

    ``solved`` is :func:`feedload.workflows.point.solve_direction`'s result and ``result``
    :func:`feedload.workflows.point.evaluate_direction`'s.
    """
    return Attitude(train_deg, elevation_deg, solved_shapes(solved), result_loads(result),
                    solved_stops(solved))


def sweep_attitude(data: SweepData, train_deg, elevation_deg, workers=1) -> Attitude:
    """One direction of a sweep: from its tables, each guide they lack solved afresh.

    Where the load map has no cell there, the loads are those of the fresh solve.
    """
    stored = stored_attitude(data, train_deg, elevation_deg)
    if all(shape is not None for shape in stored.shapes.values()):
        return stored
    from feedload.workflows.point import evaluate_direction, solve_direction
    config = data.config
    solved = solve_direction(config, train_deg, elevation_deg, workers=workers)
    fresh, fresh_stops = solved_shapes(solved), solved_stops(solved)
    shapes = {name: stored.shapes[name] if stored.shapes[name] is not None else fresh[name]
              for name in GUIDES}
    stops = {name: stored.stops.get(name, []) if stored.shapes[name] is not None
             else fresh_stops[name] for name in GUIDES}
    loads = stored.loads
    if all(loads.get(model) is None for model in data.models):
        result = evaluate_direction(config, train_deg, elevation_deg,
                                    model=data.metadata.get("load_model"), solved=solved)
        loads = result_loads(result)
    return Attitude(train_deg, elevation_deg, shapes, loads, stops)


def sweep_attitudes(data: SweepData, directions, workers=1, progress=None) -> list[Attitude]:
    """The attitude of each of ``directions`` ((train, elevation) [deg], e.g.
    :func:`feedload.reading.attitude_directions`) of a sweep.

    ``progress``: callable(stage) or None, called as each direction is done.
    """
    attitudes = []
    for train_deg, elevation_deg in directions:
        attitudes.append(sweep_attitude(data, train_deg, elevation_deg, workers=workers))
        if progress is not None:
            progress("attitudes")
    return attitudes
