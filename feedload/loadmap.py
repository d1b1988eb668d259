"""The load map's totals per load model: which column holds each, its label, its extremes,
and the design value (the design envelope's worst cell, and the cells above a limit).

A sweep with ``--model both`` holds two totals per cell; every summary, report line, plot
and study line shows each, labelled. Light: pandas only, so that plots and reports can use
it without the solver.
"""

from __future__ import annotations

import pandas as pd

#: what each load model's total is called in words (summaries, plots, report)
MODEL_LABELS = {"paper": "paper model: lower load + upper load",
                "capstan": "capstan model: belt tension at the automat"}


def model_load_column(model) -> str:
    """Load map column of a load model's total load [N] (NaN on failed cells): with the
    paper model, or both, ``total_load_N`` is the paper total; the capstan's is
    ``tension_N``."""
    return "tension_N" if model == "capstan" else "total_load_N"


def load_extremes(loadmap, model) -> dict:
    """{'max': {...}, 'min': {...}} of a model's total load over the solved cells: load [N]
    and where (train, elevation [deg]); {} when no cell solved. With the capstan model a
    slack cell is left out (:func:`slack_mask`): its tension is not a load; {} when every
    solved cell is slack."""
    column = model_load_column(model)
    if column not in loadmap:
        return {}
    good = loadmap["ok"].astype(bool)
    if model == "capstan":
        good &= ~slack_mask(loadmap)
    values = pd.to_numeric(loadmap[column], errors="coerce").where(good)
    if values.isna().all():
        return {}
    out = {}
    for key, index in (("max", values.idxmax()), ("min", values.idxmin())):
        out[key] = {"load_N": float(values[index]),
                    "train_deg": float(loadmap.at[index, "train_deg"]),
                    "elevation_deg": float(loadmap.at[index, "elevation_deg"]),
                    "model": model}
    return out


# ----------------------------------------------------------------------------- slack belt
# The capstan march assumes a taut belt. Where its tension drops below zero the belt is
# slack (docs/model.md section 6): the number it gives is not a load on the mechanism, so
# no extreme, design value or limit check is taken from such a cell, and every summary
# says how many there are. The paper model has no tension and no slack: null there.

#: what a slack cell means, in words (summary.json, sweep, path, report)
SLACK_NOTE = ("the belt goes slack (the capstan tension drops below zero along the march): "
              "its tension is not a load on the mechanism")
#: what a sweep does with its slack cells, in words
SLACK_LEFT_OUT = "left out of the extremes, the design value and the limit check"

#: slack cells listed by name in summaries (every one is counted)
SLACK_LISTED = 20


def slack_column(slack, ok) -> pd.arrays.BooleanArray:
    """A table's ``slack`` column: the capstan flag (bool array) where the cell solved,
    null where it failed (a failed cell has no tension to be slack or taut)."""
    import numpy as np
    ok = np.asarray(ok, dtype=bool).ravel()
    return pd.arrays.BooleanArray(np.asarray(slack, dtype=bool).ravel() & ok, ~ok)


def slack_mask(table, column="slack") -> pd.Series:
    """True where a table's ``column`` says slack (False where null, or without it)."""
    if column not in table:
        return pd.Series(False, index=table.index)
    return table[column].astype("boolean").fillna(False).astype(bool)


def slack_summary(table, model, column="slack", note=SLACK_NOTE) -> dict | None:
    """The slack cells of a table with ``train_deg``, ``elevation_deg``, ``ok`` and
    ``slack``, as ``summary.json`` gives them per model: None for the paper model (it has
    no tension, so no slack) or a table without the column; else ``count``, ``solved``
    (the cells that have a tension), ``cells`` (the first :data:`SLACK_LISTED`, in table
    order, each ``train_deg``, ``elevation_deg`` [deg]), ``not_listed`` and ``note``
    (``note``, or null without slack)."""
    if model != "capstan" or column not in table:
        return None
    slack = slack_mask(table, column)
    where = table.loc[slack, ["train_deg", "elevation_deg"]].head(SLACK_LISTED)
    count = int(slack.sum())
    return {"count": count, "solved": int(table["ok"].astype(bool).sum()),
            "cells": [{"train_deg": float(t), "elevation_deg": float(e)}
                      for t, e in where.itertuples(index=False)],
            "not_listed": count - len(where), "note": note if count else None}


def slack_text(record, what="cells") -> str:
    """One line on a :func:`slack_summary` record ('' without slack): the count and the
    cells listed."""
    if not record or not record.get("count"):
        return ""
    places = ", ".join(f"({c['train_deg']:g}, {c['elevation_deg']:g})" for c in record["cells"])
    more = f" and {record['not_listed']} more" if record.get("not_listed") else ""
    return (f"SLACK BELT (capstan): {record['count']} of {record['solved']} solved {what}: "
            f"{record.get('note') or SLACK_NOTE}; (train, elevation) [deg]: {places}{more}")


# ----------------------------------------------------------------------------- design value
# The design value is the worst load over the branches the guides can reach from the
# assembly (the design envelope, feedload.workflows.envelope), not the lowest-branch map:
# a guide keeps its branch until the branch folds, so it may sit on a higher-loaded one.

#: what the design value is, in words (summaries, report, pictures)
DESIGN_LABEL = "design value: the worst load over the branches the guides can reach"
#: what the lowest-branch map is, in words, where it stands beside the design value
LOWEST_LABEL = "lowest-branch map (each guide on its lowest minimum; not the design value)"


def envelope_load_column(model, models) -> str:
    """Load map column of a load model's design envelope [N]: ``envelope_total_load_N``
    for a single model; with both, ``envelope_paper_total_load_N`` and
    ``envelope_tension_N``."""
    if len(models) > 1:
        return "envelope_paper_total_load_N" if model == "paper" else "envelope_tension_N"
    return "envelope_total_load_N"


def design_values(loadmap, model, models) -> pd.Series | None:
    """Each cell's design value [N] for ``model`` (NaN where the cell or its envelope
    failed), or None when the map has no envelope (a sweep without folds)."""
    column = envelope_load_column(model, models)
    if column not in loadmap:
        return None
    good = loadmap["ok"].astype(bool)
    if "envelope_ok" in loadmap:
        good &= loadmap["envelope_ok"].astype(bool)
    return pd.to_numeric(loadmap[column], errors="coerce").where(good)


def _optional_int(value):
    return None if value is None or pd.isna(value) else int(value)


def _model_design(loadmap, model, models, worst) -> dict:
    """One model's design value: load [N], cell [deg], branches, the lowest-branch load
    there [N]; ``worst``: the envelope summary's ``max`` of the model (None: from the map)."""
    values = design_values(loadmap, model, models)
    if values is None or values.isna().all():
        return {}
    if worst:
        train, elevation = worst["train_deg"], worst["elevation_deg"]
        branches = {"lower": worst.get("lower_branch"), "upper": worst.get("upper_branch")}
        at = loadmap.index[(loadmap["train_deg"] == train)
                           & (loadmap["elevation_deg"] == elevation)]
        index = at[0] if len(at) else values.idxmax()
    else:
        index = values.idxmax()
        train = float(loadmap.at[index, "train_deg"])
        elevation = float(loadmap.at[index, "elevation_deg"])
        branches = {name: (_optional_int(loadmap.at[index, f"envelope_{name}_branch"])
                           if model == models[0] and f"envelope_{name}_branch" in loadmap
                           else None) for name in ("lower", "upper")}
    lowest = pd.to_numeric(loadmap[model_load_column(model)], errors="coerce") \
        if model_load_column(model) in loadmap else None
    return {"load_N": float(values[index]), "train_deg": float(train),
            "elevation_deg": float(elevation), "branches": branches,
            "lowest_branch_load_N": (None if lowest is None or pd.isna(lowest[index])
                                     else float(lowest[index]))}


def design_load(loadmap, models, envelope=None) -> dict:
    """The design value of a sweep, as ``summary.json`` holds it under ``design_load``.

    Parameters
    ----------
    loadmap : DataFrame  The sweep's map, with the envelope columns when it has them
    models : sequence of 'paper' / 'capstan'  The first is the headline model
    envelope : dict or None  The summary's ``envelope`` (its worst cells and ``complete``);
        None: read from the map alone (an older summary), or no envelope

    Returns
    -------
    dict with ``available`` (the sweep has an envelope), ``model`` (the headline's),
    ``load_N`` [N], ``train_deg``, ``elevation_deg`` [deg], ``branches`` (``lower``,
    ``upper``), ``lowest_branch_load_N`` [N] (the lowest-branch map at that cell),
    ``complete`` (every fold's landing was known), ``models`` (the same per model) and
    ``note``. Without an envelope ``load_N`` is null and ``lowest_branch_max`` holds the
    lowest-branch maximum, which is not the design value.
    """
    models = list(models)
    headline = models[0]
    available = design_values(loadmap, headline, models) is not None
    if not available:
        lowest = load_extremes(loadmap, headline).get("max")
        return {"available": False, "model": headline, "load_N": None, "train_deg": None,
                "elevation_deg": None, "branches": None, "lowest_branch_load_N": None,
                "complete": False, "models": {},
                "lowest_branch_max": lowest,
                "note": "no design envelope (the sweep ran without folds): the design value "
                        "is not available; the lowest-branch maximum is not it"}
    figures = (envelope or {}).get("models") or {}
    per_model = {model: _model_design(loadmap, model, models,
                                      (figures.get(model) or {}).get("max"))
                 for model in models}
    complete = bool((envelope or {}).get("complete", True))
    top = per_model[headline]
    note = None
    if not top:
        note = "no cell has a design value: every cell or its envelope failed"
        if headline == "capstan" and slack_mask(loadmap, "envelope_slack").any():
            note = ("no cell has a design value: at every solved cell the belt goes slack "
                    "on every pair of reachable branches, and a slack belt's tension is not "
                    "a load")
    known = (figures.get("paper") or {}).get("known_landings_max_N")
    if top and not complete:
        note = ("the envelope is incomplete: a fold's landing was not known and assumed "
                "(summary.json envelope.guides.*.assumed)")
        if known is not None:
            note += (f"; counting only the folds whose landing is known, the worst paper "
                     f"load is {known:.4f} N")
    return {"available": True, "model": headline,
            "load_N": top.get("load_N"), "train_deg": top.get("train_deg"),
            "elevation_deg": top.get("elevation_deg"), "branches": top.get("branches"),
            "lowest_branch_load_N": top.get("lowest_branch_load_N"),
            "complete": complete, "known_landings_load_N": None if complete else known,
            "models": per_model, "note": note}


def design_headline(design: dict) -> str:
    """The design value in one line (the first line of ``sweep``'s summary)."""
    model = design.get("model", "?")
    if not design.get("available"):
        lowest = design.get("lowest_branch_max")
        return (f"design value ({model}): NOT AVAILABLE (no design envelope: the sweep ran "
                "without folds)" + (
                    f"; lowest-branch max, not the design value: {lowest['load_N']:.4f} N "
                    f"at train {lowest['train_deg']:g} deg, elevation "
                    f"{lowest['elevation_deg']:g} deg" if lowest else ""))
    if design.get("load_N") is None:
        return f"design value ({model}): NOT AVAILABLE ({design.get('note')})"
    branches = design.get("branches") or {}
    return (f"design value ({model}, worst over the reachable branches): "
            f"{design['load_N']:.4f} N at train {design['train_deg']:g} deg, elevation "
            f"{design['elevation_deg']:g} deg (lower branch {branches.get('lower')}, upper "
            f"branch {branches.get('upper')})"
            + ("" if design.get("complete") else
               "; INCOMPLETE envelope: a fold's landing was not known and was assumed"
               + ("" if design.get("known_landings_load_N") is None else
                  f" (without the assumed landings the worst paper load is "
                  f"{design['known_landings_load_N']:.4f} N)")))


def cells_above(loadmap, limit, model, models):
    """The cells whose design value exceeds ``limit`` [N], largest first, and the count of
    cells without a design value: (DataFrame with ``train_deg``, ``elevation_deg``,
    ``design_load_N``; int), or None when the map has no envelope."""
    values = design_values(loadmap, model, models)
    if values is None:
        return None
    table = pd.DataFrame({"train_deg": loadmap["train_deg"].to_numpy(dtype=float),
                          "elevation_deg": loadmap["elevation_deg"].to_numpy(dtype=float),
                          "design_load_N": values.to_numpy(dtype=float)})
    unknown = int(table["design_load_N"].isna().sum())
    above = table[table["design_load_N"] > limit].sort_values(
        ["design_load_N", "train_deg", "elevation_deg"], ascending=[False, True, True])
    return above.reset_index(drop=True), unknown
