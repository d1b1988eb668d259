"""The records of ``point --json``: one guide's solution, and the whole document."""

from __future__ import annotations

from feedload.fittings import finite_or_none, fitting_reactions, tightest_bend


def guide_fields(solution, friction_N=None, load_N=None, centres=None, weights=None) -> dict:
    """The per-guide record of ``point --json`` (and a row of ``lower``/``upper.parquet``)
    of a :class:`feedload.solver.GuideSolution` with its paper friction and load [N].

    A failed solution gets ``ok = False``, its ``status`` and ``message``, and None for
    every number. The reactions at both fittings and the tightest bend
    (:mod:`feedload.fittings`) use ``centres`` (n, 3) [m], by default the solution's
    own, which every solved shape carries; a straight guide's bend radius is None
    (infinite)."""
    record = {
        "angle_deg": solution.angle_deg,
        "ok": bool(solution.success),
        "message": solution.message,
        "status": solution.status.value,
        "energy_J": None, "friction_N": None, "load_N": None,
        "n_minima": int(solution.n_minima),
        "energy_gap_J": solution.energy_gap_J,
        "minima_J": list(solution.minima_J),
        "constraint_residual": None, "position_error_m": None, "rotation_error_rad": None,
        "stationarity_residual": None,
        "stable": bool(solution.stable), "converged": bool(solution.converged),
        "iterations": int(solution.iterations),
        "reaction_force_N": None, "reaction_moment_Nm": None,
        "start_reaction_force_N": None, "start_reaction_moment_Nm": None,
        "min_bend_radius_m": None, "min_bend_piece": None,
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
    record.update({
        "energy_J": solution.energy_J,
        "friction_N": friction_N,
        "load_N": load_N,
        "constraint_residual": solution.constraint_residual,
        "position_error_m": solution.position_error_m,
        "rotation_error_rad": solution.rotation_error_rad,
        "stationarity_residual": solution.stationarity_residual,
        "max_joint_deg": solution.max_joint_deg,
    })
    record.update(shape_fields(solution, centres, weights))
    return record


def shape_fields(solution, centres=None, weights=None) -> dict:
    """The reactions at both fittings and the tightest bend of a solved
    :class:`feedload.solver.GuideSolution` with piece centres ``centres`` (n, 3) [m]
    (None: the solution's own) and piece weights ``weights`` (n, 3) [N] (None: massless), as
    :func:`guide_fields` holds them."""
    centres = solution.centres if centres is None else centres
    if centres is None:
        raise ValueError(f"the solution at {solution.angle_deg:g} deg has no piece centres")
    start_F, start_M, end_F, end_M = fitting_reactions(solution.wrench, centres[0],
                                                       centres[-1], centres, weights)
    radius, piece = tightest_bend(centres)
    radius = finite_or_none(radius)
    return {"reaction_force_N": end_F.tolist(), "reaction_moment_Nm": end_M.tolist(),
            "start_reaction_force_N": start_F.tolist(),
            "start_reaction_moment_Nm": start_M.tolist(),
            "min_bend_radius_m": radius,
            "min_bend_piece": None if radius is None else int(piece)}


#: keys of a branch in a ``point --json`` guide record's ``branches``
BRANCH_KEYS = ("branch_id", "energy_J", "friction_N", "load_N", "max_joint_deg",
               "min_bend_radius_m")


def point_json(result) -> dict:
    """The ``point --json`` document of a :class:`feedload.workflows.point.PointResult`."""
    records = {}
    for name, guide in result.guides.items():
        weights = guide.problem.weights
        record = guide_fields(guide.solution, guide.friction_N, guide.load_N, weights=weights)
        record["branches"] = [
            {key: fields[key] for key in BRANCH_KEYS}
            for fields in (guide_fields(m.solution, m.friction_N, m.load_N, weights=weights)
                           for m in guide.branches)]
        record.update(guide.tensions)
        records[name] = record
    document = {
        "model": result.model,
        "train_deg": result.train_deg, "elevation_deg": result.elevation_deg,
        "F0_N": result.F0_N, "F1_N": result.F1_N,
        "ok": bool(result.success),
        "status": result.status.value,
        "message": result.message,
        "total_load_N": result.total_load_N,
        **records,
    }
    if result.success:
        if "paper" in result.models:
            document["paper_total_load_N"] = result.paper_total_load_N
        if "capstan" in result.models:
            document["tension_N"] = result.tension_N
            document["slack"] = result.slack
    return document
