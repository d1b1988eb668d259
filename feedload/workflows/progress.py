"""The one progress convention of the workflows.

Every workflow that solves both guides (``solve_point``, ``run_sweep``, ``run_path``) takes
``progress`` as a callable ``progress(guide, stage, done, total)``: ``guide`` is 'lower' or
'upper', ``stage`` names the work ('multi-start', 'continuation', 'folds', 'following the
path', ...), and ``done`` of ``total`` items of that stage have finished. A stage may run
more than once (its count starts again from 1). The solver's own callback has no guide:
``progress(stage, done, total)`` (:func:`feedload.solver.equilibrium.solve_branches`).
"""

from __future__ import annotations


def for_guide(progress, name):
    """The solver's ``progress(stage, done, total)`` that reports to a workflow's
    ``progress(guide, stage, done, total)`` for guide ``name`` (None stays None)."""
    if progress is None:
        return None
    return lambda stage, done, total: progress(name, stage, done, total)
