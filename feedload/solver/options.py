"""The solver's knobs, each with its default defined once (:class:`SolverOptions`).

Library users pass a record to :func:`feedload.solver.equilibrium.solve_branches`::

    from feedload.solver.options import SolverOptions
    branches = solve_branches(problem, angles, options=SolverOptions(seeds=192))

The options (as a plain dict, :meth:`SolverOptions.as_dict`) enter the solve-cache key and
the sweep's checkpoint key, and a sweep records them in ``summary.json``
(``solver_options``), so that results made with other options are never reused.
"""

from __future__ import annotations

import dataclasses
import functools
import numbers
import os
from collections.abc import Mapping
from dataclasses import dataclass

from feedload.errors import SolverOptionError

__all__ = ["DEFAULT_OPTIONS", "SolverOptionError", "SolverOptions", "available_cores", "resolve",
           "thread_count"]

@dataclass(frozen=True)
class SolverOptions:
    """Every knob of the search for the lowest minimum (docs/model.md section 4).

    Attributes
    ----------
    seeds : int  Newton starts per anchor angle on the guide itself [-]
    coarse_seeds : int  Newton starts per anchor on each coarse twin; 0 switches the
        coarse-twin search off [-]
    coarse_joints : tuple of int  Joint counts of the coarse twins searched, those at most
        1 / ``resolution_step`` of the guide's (:mod:`feedload.solver.resolution`) [-]
    resolution_step : float  Largest ratio of joint counts between two rungs of the
        continuation in resolution [-]
    max_rung_splits : int  A rung that Newton cannot reach is split in two at most this
        many times [-]
    anchor_spacing_deg : float  Spacing of the anchor lattice where the multi-start runs [deg]
    max_joint_step_deg : float  Largest change of any joint rotation accepted in one
        continuation step [deg]
    anchor_iterations : int  Newton iterations per start at an anchor, and per rung of the
        continuation in resolution [-]
    walk_iterations : int  Newton iterations per continuation step [-]
    walk_halvings : int  Halvings of a continuation step before the walk ends there [-]
    fold_rounds : int  Rounds of fold location, landing and new walks from the landings [-]
    certificate_chunks : int  Work items the final certificates are shared out in (does
        not change the result) [-]
    max_stalls : int  Stalls of a walk that one refinement of a walk's end steps over [-]
    descent_iterations : int  Iterations of the energy descent from a fold [-]
    descent_backtracks : int  Step halvings of one descent iteration's line search [-]
    polish_iterations : int  Newton iterations that polish a descent's end [-]
    """

    seeds: int = 96
    coarse_seeds: int = 192
    coarse_joints: tuple = (6, 12, 24)
    resolution_step: float = 1.5
    max_rung_splits: int = 4
    anchor_spacing_deg: float = 30.0
    max_joint_step_deg: float = 3.0
    anchor_iterations: int = 40
    walk_iterations: int = 20
    walk_halvings: int = 12
    fold_rounds: int = 4
    certificate_chunks: int = 16
    max_stalls: int = 200
    descent_iterations: int = 400
    descent_backtracks: int = 40
    polish_iterations: int = 30

    def __post_init__(self):
        for name in ("seeds", "anchor_iterations", "walk_iterations", "certificate_chunks",
                     "descent_iterations", "descent_backtracks", "polish_iterations"):
            _check_int(name, getattr(self, name), 1)
        for name in ("coarse_seeds", "max_rung_splits", "walk_halvings", "fold_rounds",
                     "max_stalls"):
            _check_int(name, getattr(self, name), 0)
        for name in ("anchor_spacing_deg", "max_joint_step_deg"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, numbers.Real) \
                    or not 0.0 < value <= 180.0:
                raise SolverOptionError(f"solver option {name}: {value!r} is not a number in "
                                        "(0, 180] [deg]")
        step = self.resolution_step
        if isinstance(step, bool) or not isinstance(step, numbers.Real) or not step > 1.0:
            raise SolverOptionError(f"solver option resolution_step: {step!r} is not a number "
                                    "above 1")
        joints = self.coarse_joints
        if not isinstance(joints, (tuple, list)) or any(
                isinstance(n, bool) or not isinstance(n, numbers.Integral)
                or not 1 <= n <= MAX_COUNT for n in joints):
            raise SolverOptionError(f"solver option coarse_joints: {joints!r} is not a list of "
                                    f"integers in [1, {MAX_COUNT}]")
        object.__setattr__(self, "coarse_joints", tuple(joints))

    @classmethod
    def names(cls) -> tuple[str, ...]:
        """The option names, in their order of definition."""
        return tuple(f.name for f in dataclasses.fields(cls))

    @classmethod
    def from_dict(cls, mapping) -> SolverOptions:
        """Options from a mapping of some names to values; the rest take their defaults.

        Raises
        ------
        SolverOptionError  A key that is no option (the message names the known ones)
        """
        if not isinstance(mapping, Mapping):
            raise SolverOptionError(f"solver options: must be a mapping of option names to "
                                    f"values, got {type(mapping).__name__}")
        _refuse_unknown(mapping)
        return cls(**dict(mapping))

    def replace(self, **changes) -> SolverOptions:
        """A copy with ``changes``; unknown names are refused (:class:`SolverOptionError`)."""
        _refuse_unknown(changes)
        return dataclasses.replace(self, **changes) if changes else self

    def as_dict(self) -> dict:
        """The options as a plain JSON-ready dict (tuples as lists)."""
        return {name: list(value) if isinstance(value, tuple) else value
                for name, value in dataclasses.asdict(self).items()}


_dataclass_init = SolverOptions.__init__


@functools.wraps(_dataclass_init)
def _init(self, *args, **kwargs):
    # an unknown keyword (seeds misspelt) is a SolverOptionError naming it, not a TypeError
    _refuse_unknown(kwargs)
    if len(args) > len(SolverOptions.names()):
        raise SolverOptionError(f"SolverOptions takes at most {len(SolverOptions.names())} "
                                f"options, got {len(args)} positional; name them "
                                f"({', '.join(SolverOptions.names())})")
    _dataclass_init(self, *args, **kwargs)


SolverOptions.__init__ = _init


#: largest value of a count option (starts, iterations, rounds): far past any useful
#: search, it keeps a typo (seeds=10**12) from asking for terabytes of starts
MAX_COUNT = 100_000


def _check_int(name, value, smallest):
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) \
            or not smallest <= value <= MAX_COUNT:
        raise SolverOptionError(f"solver option {name}: {value!r} is not an integer in "
                                f"[{smallest}, {MAX_COUNT}]")


def _refuse_unknown(mapping):
    unknown = sorted(set(mapping) - set(SolverOptions.names()))
    if unknown:
        raise SolverOptionError(
            f"unknown solver option{'s' if len(unknown) > 1 else ''} "
            f"{', '.join(map(repr, unknown))}; known: {', '.join(SolverOptions.names())}")


def resolve(options=None, **changes) -> SolverOptions:
    """``options`` (None: the defaults) with ``changes`` applied, unknown names refused."""
    if options is None:
        options = DEFAULT_OPTIONS
    elif not isinstance(options, SolverOptions):
        if not isinstance(options, Mapping) or not all(isinstance(k, str) for k in options):
            raise SolverOptionError(f"options: must be a SolverOptions, a dict of option "
                                    f"names to values, or None, got {type(options).__name__}")
        options = SolverOptions.from_dict(options)
    return options.replace(**changes)


#: the defaults, shared (the record is frozen)
DEFAULT_OPTIONS = SolverOptions()


def available_cores() -> int:
    """Cores this process may run on (its CPU affinity where the OS has one)."""
    try:
        return len(os.sched_getaffinity(0)) or 1
    except AttributeError:  # no affinity on this OS
        return os.cpu_count() or 1


def thread_count(workers: int) -> int:
    """Threads for ``workers`` as joblib counts them: n, or -1 every core, -2 all but
    one, and so on (at least 1). 0 is refused (ValueError), as joblib refuses it."""
    if workers == 0:
        raise ValueError("workers: 0 threads; give n >= 1, or -1 for every core")
    return workers if workers > 0 else max(1, available_cores() + 1 + workers)
