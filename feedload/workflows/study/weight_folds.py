"""Where a guide's lowest branch loses stability as its weight grows (a study of
``guides.NAME.mass_per_piece``; docs/studies.md, "Heavier guides").

The variants of a study are solved one by one, each at its own mass, so a sequence of
them shows the lowest minimum changing but not why. :func:`weight_folds` follows, at each
angle of the guide's grid, the lowest minimum at the smallest mass of the range by
continuation in the mass (:func:`feedload.solver.sagging.follow_weight`) up to the largest:
an angle where it ends early is where that shape loses stability at a fold, and past that
mass the guide snaps to another shape there.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from feedload.mount import GUIDES, guide_gravity, piece_mass, problems, search_range
from feedload.solver.problem import piece_weights
from feedload.solver.sagging import follow_weight

#: the mass [kg] a fold is located to, as a fraction of the study's range
FOLD_RESOLUTION = 1e-4


@dataclass
class WeightFold:
    """How the lowest minimum of one guide fares as ``mass_per_piece`` grows."""

    field: str             #: the varied field, ``guides.NAME.mass_per_piece``
    guide: str             #: the guide's name
    axis: str              #: 'train' or 'elevation', the guide's axis
    start_kg: float        #: the smallest mass of the study's range [kg]
    stop_kg: float         #: the largest [kg]
    angles: int            #: grid angles followed (those with a minimum at start_kg)
    folds: list = field(default_factory=list)  #: (angle [deg], fold mass [kg]), by mass

    @property
    def first(self):
        """(angle [deg], mass [kg]) of the smallest fold mass, or None."""
        return self.folds[0] if self.folds else None


def mass_fields(plan) -> list:
    """The ``--vary`` records of a study that vary a guide's ``mass_per_piece`` over a range
    of numbers: (guide name, Vary)."""
    out = []
    for vary in plan.varies:
        parts = getattr(vary, "field", "").split(".")
        if len(parts) == 3 and parts[0] == "guides" and parts[1] in GUIDES \
                and parts[2] == "mass_per_piece" and len(vary.values) > 1:
            out.append((parts[1], vary))
    return out


def weight_folds(plan, workers=-1) -> list[WeightFold]:
    """:class:`WeightFold` of every mass field the study varies (:func:`mass_fields`), on
    its base config with the field at the smallest value of the range, over the study's
    grid (its overrides, else the config's)."""
    from feedload.io.cache import cached_branches
    out = []
    for name, vary in mass_fields(plan):
        values = [float(v) for v in vary.values]
        start, stop = min(values), max(values)
        config = plan.config.with_values({vary.field: start})
        gravity = guide_gravity(config, name)
        carried = piece_mass(config, name) - start  # the belt's share, when it is carried
        axis = config.guides[name].moves_with
        # the solve a variant's sweep makes of this guide: the study's grid (its override,
        # else the config's), searched over the config's range
        override = plan.train if axis == "train" else plan.elevation
        angles = (override or getattr(config.grid, axis)).values()
        problem = problems(config)[name]
        branches = cached_branches(problem, angles, workers=workers, folds=True,
                                   search_range_deg=search_range(config, name))
        record = WeightFold(vary.field, name, axis, start, stop, 0)

        def weights_at(mass, n=problem.n_pieces, carried=carried, gravity=gravity):
            weights = piece_weights(n, (mass + carried) * gravity)
            return np.zeros((n, 3)) if weights is None else weights

        for angle_deg, solution in zip(angles, branches.solutions):
            if not solution.success:
                continue
            record.angles += 1
            reached, folded = follow_weight(problem, np.radians(angle_deg), solution.wrench,
                                            solution.joints, weights_at, start, stop,
                                            FOLD_RESOLUTION)
            if folded:
                record.folds.append((float(angle_deg), float(reached)))
        record.folds.sort(key=lambda fold: (fold[1], fold[0]))
        out.append(record)
    return out


def weight_fold_text(record: WeightFold) -> str:
    """One line of a :class:`WeightFold` for the study's report."""
    where = f"{len(record.folds)} of the {record.angles} {record.axis} angles"
    if not record.folds:
        return (f"{record.field}: the lowest minimum of the {record.guide} guide at each of "
                f"the {record.angles} {record.axis} angles stays stable from "
                f"{record.start_kg:g} to {record.stop_kg:g} kg (continuation in the mass)")
    angle, mass = record.first
    return (f"{record.field}: the {record.guide} guide's lowest minimum at {record.start_kg:g} "
            f"kg loses stability at a fold as the mass grows, first at {mass:.4g} kg at "
            f"{record.axis} {angle:g} deg ({where} fold by {record.stop_kg:g} kg; "
            "continuation in the mass): past it the guide snaps to another shape there")
