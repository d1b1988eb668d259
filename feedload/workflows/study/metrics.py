"""A variant's study metrics: the columns of its row in study.parquet, from its sweep."""

from __future__ import annotations

import math

import numpy as np

from feedload.loadmap import slack_mask
from feedload.mount import GUIDES
from feedload.text import jsonable

#: the study.parquet columns after ``variant_id``, ``index`` and the varied fields
METRIC_DOC = {
    "design_load_N": "the design value: the worst load over the branches the guides can "
                     "reach from the assembly (the envelope's largest cell, headline model); "
                     "null when the sweep has no envelope",
    "design_train_deg": "train angle of that cell",
    "design_elevation_deg": "elevation angle of that cell",
    "design_complete": "every fold's landing on the way was known (false: the envelope "
                       "assumed one)",
    "paper_design_load_N": "with both load models: the design value in the paper model",
    "capstan_design_load_N": "with both load models: the design value in the capstan model",
    "max_total_load_N": "largest lowest-branch total load over the map, not the design value "
                        "(the run's load model; capstan: the tension at the automat)",
    "max_load_train_deg": "train angle of that cell",
    "max_load_elevation_deg": "elevation angle of that cell",
    "min_total_load_N": "smallest total load", "min_load_train_deg": "where",
    "min_load_elevation_deg": "where",
    "paper_max_total_load_N": "with the capstan model (or both): largest paper-model load",
    "capstan_max_total_load_N": "with the capstan model (or both): largest capstan tension "
                                "over the cells where the belt stays taut",
    "capstan_max_train_deg": "where", "capstan_max_elevation_deg": "where",
    "slack_cells": "with the capstan model: cells where the belt goes slack",
    "lower_max_reaction_force_N": "largest |reaction force| on the lower guide's end fitting",
    "lower_max_reaction_force_angle_deg": "guide angle where it occurs",
    "lower_max_reaction_moment_Nm": "largest |reaction moment| on that fitting",
    "upper_max_reaction_force_N": "same, upper guide",
    "upper_max_reaction_force_angle_deg": "", "upper_max_reaction_moment_Nm": "",
    "lower_max_joint_deg": "largest joint angle of the lower guide over its angles",
    "upper_max_joint_deg": "same, upper guide",
    "max_joint_deg": "the larger of the two",
    "lower_limit_active": "a joint limit was active at some lower-guide angle",
    "upper_limit_active": "same, upper guide", "limit_active": "either",
    "lower_bistable_fraction": "share of the lower guide's angles with more than one minimum",
    "upper_bistable_fraction": "same, upper guide",
    "bistable_cell_fraction": "share of map cells where either guide has more than one minimum",
    "lower_failed_angles": "lower-guide angles without a certified minimum",
    "upper_failed_angles": "same, upper guide",
    "failed_cells": "map cells without a load",
    "wall_time_s": "wall time of the variant's sweep and metrics in its worker [s] (the only "
                   "column that differs between runs)",
}


def _number(value) -> float:
    return math.nan if value is None else float(value)


def _argmax(values: np.ndarray) -> int | None:
    finite = np.where(np.isfinite(values), values, -np.inf)
    return int(np.argmax(finite)) if np.isfinite(finite).any() else None


def variant_metrics(result) -> dict:
    """The study metrics of one :class:`feedload.workflows.sweep.SweepResult` (the columns
    of :data:`METRIC_DOC`), as JSON-ready values: the design value first (the summary's
    ``design_load``), then the extremes of the variant's lowest-branch maps."""
    summary, loadmap = result.summary, result.loadmap
    design = summary.get("design_load") or {}
    row = {"design_load_N": _number(design.get("load_N")),
           "design_train_deg": _number(design.get("train_deg")),
           "design_elevation_deg": _number(design.get("elevation_deg")),
           "design_complete": bool(design.get("complete", False))}
    if len(result.models) > 1:
        for model in result.models:
            figures = (design.get("models") or {}).get(model) or {}
            row[f"{model}_design_load_N"] = _number(figures.get("load_N"))
    for key in ("max", "min"):
        extreme = summary.get(f"{key}_total_load") or {}
        row[f"{key}_total_load_N"] = extreme.get("load_N", math.nan)
        row[f"{key}_load_train_deg"] = extreme.get("train_deg", math.nan)
        row[f"{key}_load_elevation_deg"] = extreme.get("elevation_deg", math.nan)
    if "capstan" in result.models:
        ok = loadmap["ok"].to_numpy(dtype=bool)
        paper = result.mount.paper_total_load_N  # NaN where a guide failed
        row["paper_max_total_load_N"] = float(np.nanmax(paper)) if ok.any() else math.nan
        slack = slack_mask(loadmap).to_numpy(dtype=bool)
        # a slack cell's tension is not a load (feedload.loadmap.SLACK_NOTE)
        tension = np.where(ok & ~slack, loadmap["tension_N"].to_numpy(dtype=float), np.nan)
        at = _argmax(tension)
        row["capstan_max_total_load_N"] = math.nan if at is None else float(tension[at])
        row["capstan_max_train_deg"] = (math.nan if at is None
                                        else float(loadmap["train_deg"].iloc[at]))
        row["capstan_max_elevation_deg"] = (math.nan if at is None
                                            else float(loadmap["elevation_deg"].iloc[at]))
        row["slack_cells"] = int(slack.sum())
    bistable = {}
    for name in GUIDES:
        frame = result.guides[name]
        ok = frame["ok"].to_numpy(dtype=bool)
        force = np.where(ok, np.sqrt(sum(frame[f"reaction_force_{a}_N"].to_numpy(dtype=float) ** 2
                                         for a in "xyz")), np.nan)
        moment = np.where(ok, np.sqrt(sum(frame[f"reaction_moment_{a}_Nm"].to_numpy(dtype=float)
                                          ** 2 for a in "xyz")), np.nan)
        at = _argmax(force)
        row[f"{name}_max_reaction_force_N"] = math.nan if at is None else float(force[at])
        row[f"{name}_max_reaction_force_angle_deg"] = (
            math.nan if at is None else float(frame["angle_deg"].iloc[at]))
        at = _argmax(moment)
        row[f"{name}_max_reaction_moment_Nm"] = math.nan if at is None else float(moment[at])
        joints = np.where(ok, frame["max_joint_deg"].to_numpy(dtype=float), np.nan)
        row[f"{name}_max_joint_deg"] = float(np.nanmax(joints)) if ok.any() else math.nan
        row[f"{name}_limit_active"] = bool(
            (frame.loc[ok, "active_limits"].map(len) > 0).any())
        bistable[name] = frame["n_minima"].to_numpy() > 1
        row[f"{name}_bistable_fraction"] = float(bistable[name].mean()) if len(frame) else 0.0
        row[f"{name}_failed_angles"] = int((~ok).sum())
    row["max_joint_deg"] = float(np.nanmax([row["lower_max_joint_deg"], row["upper_max_joint_deg"],
                                            -np.inf]))
    if not math.isfinite(row["max_joint_deg"]):
        row["max_joint_deg"] = math.nan
    row["limit_active"] = row["lower_limit_active"] or row["upper_limit_active"]
    lower_frac, upper_frac = row["lower_bistable_fraction"], row["upper_bistable_fraction"]
    # the map is the product of the guides' angles: a cell is bistable when either guide is
    row["bistable_cell_fraction"] = 1.0 - (1.0 - lower_frac) * (1.0 - upper_frac)
    row["failed_cells"] = int(summary["failed_cells"])
    return {key: jsonable(value) for key, value in row.items()}
