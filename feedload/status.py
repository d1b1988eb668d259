"""How a solve ended: one :class:`Status` for the whole package.

Every result (a guide's :class:`~feedload.solver.GuideSolution`, a firing
direction's :class:`~feedload.workflows.point.PointResult`, a
:class:`~feedload.workflows.sweep.SweepResult`) carries ``success``, ``status`` and
``message``, as :class:`scipy.optimize.OptimizeResult` does.
The solver writes its reasons as messages (docs/cli.md, "Points that cannot be solved");
:func:`status_of` names them. The status's value is the text written to the ``status``
column and key of the outputs.
"""

from __future__ import annotations

import enum


class Status(str, enum.Enum):
    """How a solve ended (the value is what the outputs write)."""

    #: a certified lowest minimum was found (a point or sweep: every guide, every cell)
    OK = "ok"
    #: the end fitting is farther than the guide can stretch (checked before any solve)
    NOT_REACHABLE = "not_reachable"
    #: within reach, but not with every joint inside its limits
    NOT_REACHABLE_WITHIN_LIMITS = "not_reachable_within_limits"
    #: the search found no stable minimum (no equilibrium to report)
    NO_EQUILIBRIUM = "no_equilibrium"
    #: the best candidate does not hold the end pose to the certificate's tolerance
    POSE_NOT_HELD = "pose_not_held"
    #: the candidate is stationary but not a minimum (reduced Hessian not positive definite)
    NOT_CERTIFIED = "not_certified"
    #: the minimum stretches a joint with no axial limit by more than 5 % of a piece
    UNPHYSICAL = "unphysical"
    #: some guides or cells failed and others did not (a sweep)
    PARTIAL = "partial"

    def __str__(self) -> str:
        return self.value


#: message prefix -> status, most specific first (the solver's reasons, equilibrium.py and
#: reach checks)
_PREFIXES = (
    ("unreachable within joint limits", Status.NOT_REACHABLE_WITHIN_LIMITS),
    ("unreachable", Status.NOT_REACHABLE),
    ("no stable minimum found", Status.NO_EQUILIBRIUM),
    ("no certified minimum found", Status.NO_EQUILIBRIUM),
    ("no configuration inside the limits", Status.NOT_REACHABLE_WITHIN_LIMITS),
    ("end pose misses", Status.POSE_NOT_HELD),
    ("not a minimum", Status.NOT_CERTIFIED),
    ("unphysical", Status.UNPHYSICAL),
)


def status_of(success: bool, message: str) -> Status:
    """The :class:`Status` of a guide solve that ended with ``success`` and ``message``.

    A failure whose message is none of the solver's known reasons is
    :attr:`Status.NO_EQUILIBRIUM` (nothing certified was found)."""
    if success:
        return Status.OK
    text = (message or "").strip()
    for prefix, status in _PREFIXES:
        if text.startswith(prefix):
            return status
    return Status.NO_EQUILIBRIUM


def first_failure(statuses) -> Status:
    """One status for the parts of a result (the guides of a point, lower first): OK when
    every part is, else the first failing part's."""
    failing = [s for s in statuses if s is not Status.OK]
    return failing[0] if failing else Status.OK
