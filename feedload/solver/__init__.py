"""The solver: the compiled kernels, the search for every minimum of a guide, its branches and folds, the certificate, and the solver's options.

It reads no files and imports no click, YAML or plotting. The names below are what the
other layers use; each is imported from its module on first use, so that importing one
solver module does not import the whole solver.

The stages of :func:`solve_branches` (:mod:`feedload.solver.equilibrium`) each have a
module: ``multistart``, ``continuation``, ``stops``, ``folds`` and ``certify``, over the
records of ``problem``, ``results`` and ``records``.
"""

from __future__ import annotations

from feedload.lazy import lazy_names

#: public name -> module (under feedload.solver) that defines it
_EXPORTS = {
    # the problem and its reach
    "GuideProblem": "problem", "guide_problem": "problem", "COORDINATES": "problem",
    "available_length": "problem", "reach_refusals": "problem",
    # the results
    "GuideSolution": "results", "GuideBranches": "results", "Fold": "results",
    # the search
    "solve_branches": "equilibrium", "solve_guide": "equilibrium",
    "SolverOptions": "options", "SAME_MINIMUM_TOL": "records", "same_shape": "records",
    "TIE_RTOL": "certify", "FOLD_RESOLUTION_DEG": "folds",
    # one walk along a branch, and on past a walk's end (a slew follows its own branch)
    "walk": "continuation", "refine_walk_end": "folds",
}

__all__ = sorted(_EXPORTS)


__getattr__, __dir__ = lazy_names(__name__, _EXPORTS)
