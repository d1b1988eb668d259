"""What a sweep's tables say, read off them without solving: the largest load's direction,
each model's extremes, where a guide's reported branch switches, and one direction's
stored shapes and loads.

Light (numpy and pandas) and free of the solver, so that the pictures, the report and the
workflows share it: :mod:`feedload.viz` draws what this module reads, and
:mod:`feedload.workflows.attitude` solves what the tables do not hold.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from feedload.io.sweepdir import GUIDES, SweepData
from feedload.loadmap import load_extremes, model_load_column

#: an energy gap to the next minimum below this [J] is a tie: two minima of equal energy
#: (mirror images, say) whose gap is round-off, possibly below 0
TIE_GAP_J = 1e-9


@dataclass
class Attitude:
    """Both guides at one firing direction, as an attitude picture draws them.

    ``shapes``: guide name -> per-piece table (the columns of ``attitudes.parquet``), or None
    for a guide that failed or is not known there. ``loads``: guide name -> load [N] (None
    where not known), each model's total under its name ('paper', 'capstan'), and under
    'failed' a {guide: reason} of the guides that failed.
    """

    train_deg: float
    elevation_deg: float
    shapes: dict
    loads: dict = field(default_factory=dict)

    def failures(self) -> list:
        """(train, elevation [deg], guide, reason) per guide not drawn."""
        reasons = self.loads.get("failed") or {}
        return [(float(self.train_deg), float(self.elevation_deg), name,
                 reasons.get(name) or "no solution at this angle")
                for name in GUIDES if self.shapes.get(name) is None]


def model_extremes(data: SweepData, model) -> dict:
    """{'max': ..., 'min': ...} of a model's total load (see feedload.loadmap.load_extremes)."""
    stored = (data.summary.get("load_extremes") or {}).get(model)
    if stored:
        return stored
    if model == data.models[0] and data.summary.get("max_total_load"):
        return {key: data.summary[f"{key}_total_load"] for key in ("max", "min")
                if data.summary.get(f"{key}_total_load")}
    return load_extremes(data.loadmap, model)


def max_direction(data: SweepData):
    """(train, elevation, load) [deg, deg, N] of the largest total load, or None."""
    extreme = data.summary.get("max_total_load")
    if extreme:
        return extreme["train_deg"], extreme["elevation_deg"], extreme["load_N"]
    good = data.loadmap[data.loadmap["ok"]]
    if not len(good) or good["total_load_N"].isna().all():
        return None
    row = good.loc[good["total_load_N"].idxmax()]
    return float(row["train_deg"]), float(row["elevation_deg"]), float(row["total_load_N"])


@dataclass
class BranchSwitch:
    """Where the reported (lowest) minimum of a guide changes branch between two angles."""

    guide: str
    axis: str            # 'train' or 'elevation'
    before_deg: float    # last angle on the old branch [deg]
    after_deg: float     # first angle on the new branch [deg]
    from_branch: int
    to_branch: int
    load_jump_N: float   # load after minus load before [N]

    @property
    def at_deg(self) -> float:
        """Midway between the two angles [deg]: where the switch is drawn."""
        return 0.5 * (self.before_deg + self.after_deg)


def branch_switches(data: SweepData) -> list[BranchSwitch]:
    """Every switch of the reported branch between neighbouring solved angles of a guide."""
    found = []
    for name in GUIDES:
        frame = data.guides[name]
        if "branch_id" not in frame:
            continue
        frame = frame[frame["ok"].astype(bool)].sort_values("angle_deg")
        ids = pd.to_numeric(frame["branch_id"], errors="coerce").to_numpy(dtype=float)
        angle = frame["angle_deg"].to_numpy(dtype=float)
        load = pd.to_numeric(frame["load_N"], errors="coerce").to_numpy(dtype=float)
        for i in np.flatnonzero((ids[1:] != ids[:-1]) & np.isfinite(ids[1:])
                                & np.isfinite(ids[:-1])):
            found.append(BranchSwitch(name, data.moves_with(name), angle[i], angle[i + 1],
                                      int(ids[i]), int(ids[i + 1]), load[i + 1] - load[i]))
    return found


def shapes_from_table(attitudes, config, train_deg, elevation_deg):
    """Both guides' shapes at one direction from ``attitudes.parquet``, or None per guide."""
    shapes = {}
    for name in GUIDES:
        shapes[name] = None
        if attitudes is None or not len(attitudes):
            continue
        at = train_deg if config.guides[name].moves_with == "train" else elevation_deg
        rows = attitudes[(attitudes["guide"] == name)
                         & np.isclose(attitudes["angle_deg"].to_numpy(dtype=float), at,
                                      atol=1e-9)]
        if len(rows):
            shapes[name] = rows.sort_values("piece").reset_index(drop=True)
    return shapes


def direction_loads(data: SweepData, train_deg, elevation_deg) -> dict:
    """Loads [N] at one direction from the sweep's tables (None where not available)."""
    out = {}
    for name in GUIDES:
        angle = (train_deg if data.moves_with(name) == "train" else elevation_deg)
        frame = data.guides[name]
        rows = frame[np.isclose(frame["angle_deg"].to_numpy(dtype=float), angle, atol=1e-9)]
        out[name] = (float(rows["load_N"].iloc[0])
                     if len(rows) and bool(rows["ok"].iloc[0]) else None)
        if len(rows) and not bool(rows["ok"].iloc[0]):
            out.setdefault("failed", {})[name] = str(rows["message"].iloc[0])
    cell = data.loadmap[np.isclose(data.loadmap["train_deg"], train_deg, atol=1e-9)
                        & np.isclose(data.loadmap["elevation_deg"], elevation_deg, atol=1e-9)]
    if len(cell) and bool(cell["ok"].iloc[0]):
        for model in data.models:
            column = model_load_column(model)
            if column in cell:
                out[model] = float(cell[column].iloc[0])
    return out


def attitude_directions(data: SweepData, at=()) -> list:
    """(train, elevation) [deg] of a sweep's attitude pictures: the largest load's
    direction first, then each of ``at`` not yet named; none without a config."""
    if data.config is None:
        return []
    directions = []
    extreme = max_direction(data)
    if extreme is not None:
        directions.append((extreme[0], extreme[1]))
    for train_deg, elevation_deg in at:
        if (train_deg, elevation_deg) not in directions:
            directions.append((float(train_deg), float(elevation_deg)))
    return directions


def stored_attitude(data: SweepData, train_deg, elevation_deg) -> Attitude:
    """One direction's attitude as the sweep's tables hold it (a shape is None where the
    table holds none: :func:`feedload.workflows.attitude.sweep_attitude` solves those)."""
    if data.config is None:
        raise ValueError(f"{data.directory}: the Parquet metadata holds no readable config")
    return Attitude(train_deg, elevation_deg,
                    shapes_from_table(data.attitudes, data.config, train_deg, elevation_deg),
                    direction_loads(data, train_deg, elevation_deg))
