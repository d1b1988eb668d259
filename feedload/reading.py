"""What a sweep's tables say, read off them without solving: the design value and its
direction, the largest lowest-branch load's direction, each model's extremes, where a
guide's reported branch switches, the witness slew as a reader shows it, one direction's
stored shapes, loads and joints on their stops, and the cells where a guide bends tighter
than its limit.

Light (numpy and pandas) and free of the solver, so that the pictures, the report and the
workflows share it: :mod:`feedload.viz` draws what this module reads, and
:mod:`feedload.workflows.attitude` solves what the tables do not hold.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from feedload.io.sweepdir import GUIDES, SweepData
from feedload.loadmap import (
    cells_above,
    design_load,
    design_values,
    envelope_load_column,
    load_extremes,
    model_load_column,
    slack_mask,
    slack_summary,
)
from feedload.text import distinct_waypoints

#: an energy gap to the next minimum below this [J] is a tie: two minima of equal energy
#: (mirror images, say) whose gap is round-off, possibly below 0
TIE_GAP_J = 1e-9


@dataclass
class Attitude:
    """Both guides at one firing direction, as an attitude picture draws them.

    ``shapes``: guide name -> per-piece table (the columns of ``attitudes.parquet``), or None
    for a guide that failed or is not known there. ``loads``: guide name -> load [N] (None
    where not known), each model's total under its name ('paper', 'capstan'), and under
    'failed' a {guide: reason} of the guides that failed. ``stops``: guide name -> the
    (joint 1..n-1, coordinate) pairs of its shape that rest on a joint stop (the shape's
    ``active_limits``; empty for a guide without limits or off its stops).
    """

    train_deg: float
    elevation_deg: float
    shapes: dict
    loads: dict = field(default_factory=dict)
    stops: dict = field(default_factory=dict)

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


def sweep_slack(data: SweepData) -> dict:
    """Per model the cells where the belt goes slack: ``summary.json``'s ``slack`` (from
    the map for a summary without it; see :func:`feedload.loadmap.slack_summary`); None
    for the paper model, which has no tension."""
    stored = data.summary.get("slack")
    if isinstance(stored, dict):
        return {model: stored.get(model) for model in data.models}
    return {model: slack_summary(data.loadmap, model) for model in data.models}


def sweep_design(data: SweepData) -> dict:
    """The sweep's design value (``summary.json`` ``design_load``; from the map and the
    envelope summary for a summary without it): see :func:`feedload.loadmap.design_load`."""
    stored = data.summary.get("design_load")
    if stored:
        return stored
    return design_load(data.loadmap, data.models, data.summary.get("envelope"))


def design_direction(data: SweepData):
    """(train, elevation, load) [deg, deg, N] of the design value (the envelope's worst
    cell, headline model), or None when the sweep has none."""
    design = sweep_design(data)
    if design.get("load_N") is None:
        return None
    return design["train_deg"], design["elevation_deg"], design["load_N"]


def headline_direction(data: SweepData):
    """(train, elevation, load) of the design value, or, for a sweep without an envelope,
    of the largest lowest-branch load; None when no cell solved."""
    return design_direction(data) or max_direction(data)


def max_direction(data: SweepData):
    """(train, elevation, load) [deg, deg, N] of the largest lowest-branch total load (not
    the design value: :func:`design_direction`), or None."""
    extreme = data.summary.get("max_total_load")
    if extreme:
        return extreme["train_deg"], extreme["elevation_deg"], extreme["load_N"]
    keep = data.loadmap["ok"].astype(bool)
    if data.models[0] == "capstan":
        keep &= ~slack_mask(data.loadmap)  # a slack belt's tension is not a load
    good = data.loadmap[keep]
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


@dataclass
class WitnessGuide:
    """One guide's part of the witness slew (summary.json ``envelope.witness_slew``), as
    a reader shows it.

    ``waypoints_deg``: the guide's axis from the assembly to the worst cell [deg], a
    waypoint equal to the one before left out. ``folds``: per fold the summary's step
    (``angle_deg``, ``moving``, ``from_branch``, ``to_branch``, ``landing``), with the
    branch landed on filled in where a summary written before it was recorded has none (the
    next fold's branch, or the branch the slew ends on) and ``landing`` 'assumed' there.
    """

    guide: str
    axis: str
    waypoints_deg: list
    folds: list
    note: str = ""


def witness_guides(envelope) -> list[WitnessGuide]:
    """The witness slew of an envelope summary, per guide; [] without one."""
    route = (envelope or {}).get("witness_slew") or {}
    out = []
    for name, guide in (route.get("guides") or {}).items():
        points = distinct_waypoints(guide.get("waypoints_deg", []))
        steps = [dict(step) for step in guide.get("folds", [])]
        ends_on = (route.get("branches") or {}).get(name)
        for k, step in enumerate(steps):
            step.setdefault("landing", "descent" if step.get("to_branch") is not None
                            else "assumed")
            if step.get("to_branch") is None:
                step["to_branch"] = (steps[k + 1].get("from_branch") if k + 1 < len(steps)
                                     else ends_on)
        out.append(WitnessGuide(name, guide.get("axis", ""), points, steps,
                                guide.get("note", "")))
    return out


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


def stop_pairs(active_limits) -> list:
    """(joint, coordinate) pairs of an ``active_limits`` value: the guide table's list of
    records with ``joint`` and ``coordinate`` (JSON text in older sweeps), or
    a solution's (joint, coordinate, reaction) tuples."""
    if isinstance(active_limits, str):
        active_limits = json.loads(active_limits or "[]")
    elif not isinstance(active_limits, (list, tuple, np.ndarray)):
        active_limits = ()  # a failed row's null
    pairs = []
    for item in active_limits:
        joint, coordinate = ((item["joint"], item["coordinate"]) if isinstance(item, dict)
                             else item[:2])
        pairs.append((int(joint), str(coordinate)))
    return pairs


def direction_stops(data: SweepData, train_deg, elevation_deg) -> dict:
    """Each guide's joints on a stop at one direction, from its table's ``active_limits``
    (the reported minimum: the shape ``attitudes.parquet`` holds there): guide name ->
    (joint, coordinate) pairs, empty where the guide failed or the table has no column."""
    out = {}
    for name in GUIDES:
        angle = (train_deg if data.moves_with(name) == "train" else elevation_deg)
        frame = data.guides[name]
        out[name] = []
        if "active_limits" not in frame:
            continue
        rows = frame[np.isclose(frame["angle_deg"].to_numpy(dtype=float), angle, atol=1e-9)]
        if len(rows) and bool(rows["ok"].iloc[0]):
            value = rows["active_limits"].iloc[0]
            out[name] = stop_pairs(value)
    return out


def direction_loads(data: SweepData, train_deg, elevation_deg) -> dict:
    """Loads [N] at one direction from the sweep's tables (None where not available; the
    capstan load is None where the belt goes slack, and ``capstan_slack`` True)."""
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
            if model == "capstan" and bool(slack_mask(cell).iloc[0]):
                out["capstan"] = None  # a slack belt's tension is not a load
                out["capstan_slack"] = True
        out.update(_cell_design(data, cell.iloc[0]))
    return out


def _cell_design(data: SweepData, cell) -> dict:
    """A cell's design value for an attitude picture: {'design': {model: load [N]},
    'design_branches': {guide: branch}, 'lowest_branches': {guide: branch}}, or {}."""
    models = data.models
    column = envelope_load_column(models[0], models)
    if column not in cell.index or ("envelope_ok" in cell.index and not cell["envelope_ok"]):
        return {}
    # NaN: no design value there (capstan: the belt goes slack on every reachable pair)
    design = {m: float(cell[envelope_load_column(m, models)]) for m in models
              if envelope_load_column(m, models) in cell.index
              and pd.notna(cell[envelope_load_column(m, models)])}
    branches = {name: (None if pd.isna(cell.get(f"envelope_{name}_branch"))
                       else int(cell[f"envelope_{name}_branch"])) for name in GUIDES}
    lowest = {}
    for name in GUIDES:
        frame = data.guides[name]
        angle = cell["train_deg"] if data.moves_with(name) == "train" else cell["elevation_deg"]
        rows = frame[np.isclose(frame["angle_deg"].to_numpy(dtype=float), angle, atol=1e-9)]
        value = rows["branch_id"].iloc[0] if len(rows) and "branch_id" in rows else None
        lowest[name] = None if value is None or pd.isna(value) else int(value)
    return {"design": design, "design_branches": branches, "lowest_branches": lowest}


def attitude_directions(data: SweepData, at=()) -> list:
    """(train, elevation) [deg] of a sweep's attitude pictures: the design value's
    direction first (:func:`headline_direction`), then each of ``at`` not yet named; none
    without a config."""
    if data.config is None:
        return []
    directions = []
    extreme = headline_direction(data)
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
                    direction_loads(data, train_deg, elevation_deg),
                    direction_stops(data, train_deg, elevation_deg))


#: the columns of :func:`tight_bends`
BEND_COLUMNS = ["train_deg", "elevation_deg", "guide", "radius_m", "limit_m", "branch",
                "piece"]


def tight_bends(data: SweepData) -> pd.DataFrame | None:
    """The cells where a guide can be in a shape that bends tighter than its
    ``min_bend_radius`` (the ``bend_too_tight`` flags of the guide tables: over every
    reachable branch, or the lowest minimum of a sweep without an envelope).

    One row per cell and guide, tightest first (columns :data:`BEND_COLUMNS`: the cell
    [deg], the guide, its smallest radius there and its limit [m], the branch and the
    piece of that bend). None when neither guide has a limit, or the sweep has no bend
    columns (an older feedload), or no config to read the limits from.
    """
    config = data.config
    if config is None or not data.guides:
        return None
    found, checked = [], False
    for name in GUIDES:
        limit = config.guides[name].min_bend_radius
        frame = data.guides[name]
        if limit is None or "bend_too_tight" not in frame:
            continue
        checked = True
        reachable = "reachable_min_bend_radius_m" in frame
        radius, branch, piece = (("reachable_min_bend_radius_m", "reachable_min_bend_branch",
                                  "reachable_min_bend_piece") if reachable else
                                 ("min_bend_radius_m", "branch_id", "min_bend_piece"))
        tight = frame[frame["bend_too_tight"].fillna(False).astype(bool)]
        if not len(tight):
            continue
        axis = data.moves_with(name)
        column = "train_deg" if axis == "train" else "elevation_deg"
        rows = pd.DataFrame({column: tight["angle_deg"].to_numpy(dtype=float),
                             "guide": name,
                             "radius_m": tight[radius].to_numpy(dtype=float),
                             "limit_m": float(limit),
                             "branch": tight[branch].to_numpy(dtype=object),
                             "piece": tight[piece].to_numpy(dtype=object)})
        cells = data.loadmap[["train_deg", "elevation_deg"]].astype(float)
        found.append(cells.merge(rows, on=column))
    if not checked:
        return None
    if not found:
        return pd.DataFrame(columns=BEND_COLUMNS)
    table = pd.concat(found, ignore_index=True)[BEND_COLUMNS]
    return table.sort_values(["radius_m", "guide", "train_deg", "elevation_deg"]) \
        .reset_index(drop=True)


@dataclass
class LimitCheck:
    """A design limit checked against the design value of every cell (``report --limit``),
    and the guides' shapes against their ``min_bend_radius``.

    ``verdict``: 'PASS', 'FAIL' (a cell above the limit, or a cell where a guide can bend
    tighter than its ``min_bend_radius``), 'NOT SHOWN' (no cell fails, but some cells have
    no design value) or 'NOT CHECKED' (the sweep has no envelope). ``above``: the cells
    above the limit, largest first (``train_deg``, ``elevation_deg``, ``design_load_N``).
    ``bends``: :func:`tight_bends` (None: no bend limit given). ``slack``: with the capstan
    model, the cells where the belt goes slack on some pair of reachable branches
    (``envelope_slack``): their tension is not a load, so such a cell never passes
    (feedload.loadmap.SLACK_NOTE); 0 for the paper model.
    """

    limit_N: float
    model: str
    verdict: str
    cells: int
    above: pd.DataFrame
    unknown: int
    largest_N: float | None
    complete: bool
    bends: pd.DataFrame | None = None
    slack: int = 0

    @property
    def passed(self) -> bool:
        return self.verdict == "PASS"

    @property
    def bend_cells(self) -> int:
        """Cells where a guide bends tighter than its ``min_bend_radius``."""
        if self.bends is None or not len(self.bends):
            return 0
        return len(self.bends[["train_deg", "elevation_deg"]].drop_duplicates())

    def bend_text(self) -> str:
        """The bend check in words ('' without a bend limit)."""
        if self.bends is None:
            return ""
        shape = "lowest-minimum" if self.verdict == "NOT CHECKED" else "reachable"
        if not len(self.bends):
            return f"no {shape} guide shape bends tighter than its min_bend_radius"
        top = self.bends.iloc[0]
        return (f"{self.bend_cells} of {self.cells} cells have a {shape} guide shape that "
                f"bends tighter than its min_bend_radius (tightest: {top['guide']} guide "
                f"{top['radius_m']:.4f} m < {top['limit_m']:g} m at train "
                f"{top['train_deg']:g} deg, elevation {top['elevation_deg']:g} deg, branch "
                f"{top['branch']}, piece {top['piece']})")

    def slack_text(self) -> str:
        """The slack cells in words ('' without)."""
        if not self.slack:
            return ""
        return (f"at {self.slack} of {self.cells} cells the belt goes slack on some pair of "
                "reachable branches: a slack belt's tension is not a load, so the limit is "
                "not shown to hold there")

    def text(self) -> str:
        """The verdict in one line (plain text)."""
        limit, model = f"{self.limit_N:g} N", self.model
        bends = self.bend_text()
        if self.verdict == "NOT CHECKED":
            return (f"NOT CHECKED: the sweep has no design envelope (it ran without folds), so "
                    f"the design value is not available; {limit} was not checked"
                    + (f"; {bends}" if bends else ""))
        if self.verdict == "FAIL" and not len(self.above):
            text = (f"FAIL: {bends}; the design value ({model} model) of every cell is at "
                    f"most {limit}"
                    + (f" (largest {self.largest_N:.4f} N)" if self.largest_N is not None
                       else ""))
        elif self.verdict == "FAIL":
            top = self.above.iloc[0]
            text = (f"FAIL: {len(self.above)} of {self.cells} cells have a design value "
                    f"({model} model) above {limit} (largest {top['design_load_N']:.4f} N "
                    f"at train {top['train_deg']:g} deg, elevation {top['elevation_deg']:g} "
                    "deg)" + (f"; {bends}" if bends else ""))
        elif self.verdict == "NOT SHOWN":
            text = (f"NOT SHOWN: no cell's design value ({model} model) exceeds {limit}, but "
                    + "; ".join(part for part in (
                        f"{self.unknown} of {self.cells} cells have no design value"
                        if self.unknown else "", self.slack_text()) if part))
        else:
            text = (f"PASS: the design value ({model} model) of every one of the {self.cells} "
                    f"cells is at most {limit} (largest {self.largest_N:.4f} N)"
                    + (f"; {bends}" if bends else ""))
        if self.slack and self.verdict != "NOT SHOWN":
            text += f"; {self.slack_text()}"
        if not self.complete:
            text += ("; the envelope is incomplete: a fold's landing was not known and was "
                     "assumed (any branch present past it)")
        return text


def _design_cell_first(above, design):
    """``above`` with the design value's own cell first where it ties with the largest
    (mirror twins differ in round-off): the verdict then names the cell the headline does."""
    if not len(above) or design.get("load_N") is None:
        return above
    top = float(above["design_load_N"].iloc[0])
    same = (above["train_deg"] == design.get("train_deg")) & \
        (above["elevation_deg"] == design.get("elevation_deg")) & \
        (above["design_load_N"] >= top - 1e-9 * abs(top))
    if not same.any():
        return above
    return pd.concat([above[same], above[~same]]).reset_index(drop=True)


def check_limit(data: SweepData, limit) -> LimitCheck:
    """Compare ``limit`` [N] with each cell's design value (headline model), and the
    guides' reachable shapes with their ``min_bend_radius`` (:func:`tight_bends`)."""
    models = data.models
    model = models[0]
    found = cells_above(data.loadmap, limit, model, models)
    cells = len(data.loadmap)
    complete = bool((data.summary.get("envelope") or {}).get("complete", True))
    bends = tight_bends(data)
    if found is None:
        empty = pd.DataFrame(columns=["train_deg", "elevation_deg", "design_load_N"])
        return LimitCheck(float(limit), model, "NOT CHECKED", cells, empty, cells, None, False,
                          bends)
    above, unknown = found
    above = _design_cell_first(above, data.summary.get("design_load") or {})
    values = design_values(data.loadmap, model, models)
    largest = None if values.isna().all() else float(values.max())
    tight = bends is not None and len(bends) > 0
    # a slack cell's tension is not a load: it cannot pass (nor fail) the limit
    slack = int(slack_mask(data.loadmap, "envelope_slack").sum()) if model == "capstan" else 0
    verdict = "FAIL" if len(above) or tight else "NOT SHOWN" if unknown or slack else "PASS"
    return LimitCheck(float(limit), model, verdict, cells, above, unknown, largest, complete,
                      bends, slack)
