"""The load map's totals per load model: which column holds each, its label, its extremes.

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
    and where (train, elevation [deg]); {} when no cell solved."""
    column = model_load_column(model)
    if column not in loadmap:
        return {}
    values = pd.to_numeric(loadmap[column], errors="coerce").where(loadmap["ok"].astype(bool))
    if values.isna().all():
        return {}
    out = {}
    for key, index in (("max", values.idxmax()), ("min", values.idxmin())):
        out[key] = {"load_N": float(values[index]),
                    "train_deg": float(loadmap.at[index, "train_deg"]),
                    "elevation_deg": float(loadmap.at[index, "elevation_deg"]),
                    "model": model}
    return out
