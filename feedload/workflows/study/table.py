"""The study as text: a variant's values, its design value, and the table of all rows."""

from __future__ import annotations

import pandas as pd

from feedload.text import format_value
from feedload.workflows.study.plan import Plan


def values_text(values: dict) -> str:
    """A variant's values as ``field=value`` words (floats in ``g`` format)."""
    return " ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}"
                    for k, v in values.items())


def shaping_text(plan: Plan) -> str:
    """Which guides' shapes the varied fields change (:meth:`Plan.shaped_guides`): 'guide
    shapes: lower changes with chain.linear_density; upper is shared by every variant'."""
    shaped = plan.shaped_guides()
    if not any(shaped.values()):
        return "guide shapes: no varied field changes them, every variant shares both guides"
    parts = []
    for name in ("lower", "upper"):
        fields = [f for f, guides in shaped.items() if name in guides]
        parts.append(f"{name} changes with {', '.join(fields)}" if fields
                     else f"{name} is shared by every variant")
    return "guide shapes: " + "; ".join(parts)


def max_load_text(row, models) -> str:
    """The design value first, then the lowest-branch maximum: 'design value (paper)
    412.60 N; lowest-branch max (paper) 411.51 N', with several models each labelled."""
    def load(key):
        return format_value(row.get(key), ".2f")

    if len(models) == 1:
        return (f"design value ({models[0]}) {load('design_load_N')} N; lowest-branch max "
                f"({models[0]}) {load('max_total_load_N')} N")
    return ("design value " + ", ".join(f"({model}) {load(f'{model}_design_load_N')} N"
                                        for model in models)
            + "; lowest-branch max " + ", ".join(
                f"({model}) {load(f'{model}_max_total_load_N')} N" for model in models))


def format_table(plan: Plan, table: pd.DataFrame) -> str:
    """The study as a text table: varied values, the design value and where, the
    lowest-branch extremes, failures."""
    columns = [("variant", "variant_id", "")]
    columns += [(f, f, "g") for f in plan.fields]
    columns += [("design value [N]", "design_load_N", ".2f"),
                ("at train/elev [deg]", ("design_train_deg", "design_elevation_deg"), "")]
    if "capstan_design_load_N" in table:   # with both models: the headline's is paper's
        columns += [("capstan design [N]", "capstan_design_load_N", ".2f")]
    columns += [("lowest-branch max [N]", "max_total_load_N", ".2f"),
                ("at train/elev [deg]", ("max_load_train_deg", "max_load_elevation_deg"), ""),
                ("lowest-branch min [N]", "min_total_load_N", ".2f")]
    if "capstan_max_total_load_N" in table:
        columns += [("paper max [N]", "paper_max_total_load_N", ".2f"),
                    ("capstan max [N]", "capstan_max_total_load_N", ".2f")]
    columns += [("max joint [deg]", "max_joint_deg", ".2f"),
                ("limit", "limit_active", ""),
                ("bistable", "bistable_cell_fraction", ".2f"),
                ("failed", "failed_cells", "d")]
    cells = []
    for record in table.to_dict("records"):
        line = []
        for _, key, spec in columns:
            if isinstance(key, tuple):
                line.append(f"{format_value(record.get(key[0]), 'g')}/"
                            f"{format_value(record.get(key[1]), 'g')}")
            else:
                line.append(format_value(record.get(key), spec))
        cells.append(line)
    widths = [max([len(title)] + [len(c[i]) for c in cells]) for i, (title, _, _) in
              enumerate(columns)]
    text = ["  ".join(t.rjust(w) if i else t.ljust(w)
                      for i, ((t, _, _), w) in enumerate(zip(columns, widths)))]
    for line in cells:
        text.append("  ".join(c.rjust(w) if i else c.ljust(w)
                              for i, (c, w) in enumerate(zip(line, widths))))
    return "\n".join(text)
