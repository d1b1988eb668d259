"""feedload: minimum-energy attitude of flexible feed guides and the load on a gun's feed mechanism.

The physics it computes is written down in ``docs/model.md``; the README shows the commands.

The public API is :data:`__all__`. Each name is imported from its module on first use, so
that ``import feedload`` stays cheap (no numba, scipy, pandas or matplotlib) and changes
nothing in the interpreter (no environment variables, no matplotlib backend).
"""

from __future__ import annotations

from feedload.lazy import lazy_names

#: public name -> module (under feedload) that defines it
_EXPORTS = {
    # configuration
    "load_config": "config", "parse_config": "config", "Config": "config",
    "ConfigError": "config", "GridAxis": "config",
    # one firing direction
    "solve_direction": "workflows.point", "evaluate_direction": "workflows.point",
    "solve_guide_at": "workflows.point", "solve_point": "workflows.point",
    "PointResult": "workflows.point", "Status": "status",
    # loads of the mount
    "mount_loads": "mount", "MountLoads": "mount", "TensionResult": "loads",
    # the train x elevation sweep
    "run_sweep": "workflows.sweep", "SweepResult": "workflows.sweep",
    # a sweep directory: written as one set, read back whole
    "write_sweep": "io.sweepdir", "read_sweep": "io.sweepdir", "SweepData": "io.sweepdir",
    # a slew with history
    "run_path": "workflows.slew", "slew": "workflows.slew",
    # parameter studies
    "plan_study": "workflows.study", "run_study": "workflows.study",
    # the solver and its results
    "solve_branches": "solver", "GuideProblem": "solver", "GuideSolution": "solver",
    "GuideBranches": "solver", "Fold": "solver",
    "SolverOptions": "solver.options",
    # errors
    "FeedloadError": "errors", "ArgumentError": "errors",
}

__all__ = [  # noqa: RUF022 - grouped as _EXPORTS is
    "__version__",
    "load_config", "parse_config", "Config", "ConfigError", "GridAxis",
    "solve_direction", "evaluate_direction", "solve_guide_at",
    "solve_point", "PointResult", "Status",
    "mount_loads", "MountLoads", "TensionResult",
    "run_sweep", "SweepResult",
    "write_sweep", "read_sweep", "SweepData",
    "run_path", "slew",
    "plan_study", "run_study",
    "solve_branches", "GuideProblem", "GuideSolution", "GuideBranches", "Fold",
    "SolverOptions",
    "FeedloadError", "ArgumentError",
]


def _version() -> str:
    """The installed distribution's version, or the source tree's pyproject.toml's."""
    from importlib import metadata
    try:
        return metadata.version("feedload")
    except metadata.PackageNotFoundError:  # a source tree on sys.path, never installed
        import pathlib
        import re
        pyproject = pathlib.Path(__file__).resolve().parent.parent / "pyproject.toml"
        try:
            found = re.search(r'^version\s*=\s*"([^"]+)"', pyproject.read_text(),
                              re.MULTILINE)
        except OSError:
            found = None
        return found.group(1) if found else "0+unknown"


__version__ = _version()


__getattr__, __dir__ = lazy_names(__name__, _EXPORTS)
