"""Every column feedload writes: name, unit, dtype and meaning, in one place.

The schema drives the ``units`` metadata of every table written by
:func:`feedload.io.write_table` (a column missing here is refused there), the dtypes of
the per-guide tables, and the column tables of ``docs/outputs.md``, which are generated
from it::

    python -m feedload.io.schema --markdown        # print the tables
    python -m feedload.io.schema --write-docs      # rewrite them in docs/outputs.md

``unit`` is None for a column without a physical unit (a flag, a count, an id, text, a
unit vector): such columns get no entry in the ``units`` metadata.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class Column:
    """One output column.

    Attributes
    ----------
    name : str  Column name (its unit suffix, if any, matches ``unit``)
    unit : str or None  Unit as written into the metadata (None: no unit)
    dtype : str  pandas dtype of the column as written: 'float64', 'int64', 'bool',
        'Int64' and 'boolean' (nullable integer and flag), 'str' (text), 'object' (a list
        per row), 'category' (text stored as a dictionary)
    meaning : str  One line for the docs
    """

    name: str
    unit: str | None
    dtype: str
    meaning: str


def _c(name, unit, dtype, meaning):
    return Column(name, unit, dtype, meaning)


def _xyz(template, unit, dtype, meaning):
    return [_c(template.format(axis), unit, dtype, meaning.format(axis)) for axis in "xyz"]


_GUIDE_LOAD = "paper model: F1 + F2 for the lower guide, F2 for the upper"

#: what the guide puts on each fitting (docs/model.md, "The reactions at both fittings"):
#: the end fitting's columns keep their first names, the start fitting's add ``start_``
_REACTIONS = (
    *_xyz("reaction_force_{}_N", "N", "float64",
          "{} of the force the guide puts on its end fitting"),
    *_xyz("reaction_moment_{}_Nm", "N m", "float64",
          "{} of the moment the guide puts on its end fitting, about the end piece's "
          "centre"),
    *_xyz("start_reaction_force_{}_N", "N", "float64",
          "{} of the force the guide puts on its start fitting"),
    *_xyz("start_reaction_moment_{}_Nm", "N m", "float64",
          "{} of the moment the guide puts on its start fitting, about the start piece's "
          "centre"),
)

#: the tightest bend of a shape (docs/model.md, "The tightest bend")
_BEND = (
    _c("min_bend_radius_m", "m", "float64",
       "smallest radius of the circles through three consecutive piece centres (empty: "
       "straight)"),
    _c("min_bend_piece", None, "Int64", "the middle piece of that circle, 1 ... n-2"),
)

#: table name -> its columns, in the order they are written
TABLES: dict[str, tuple[Column, ...]] = {
    "loadmap": (
        _c("train_deg", "deg", "float64", "train angle of the cell"),
        _c("elevation_deg", "deg", "float64", "elevation angle of the cell"),
        _c("lower_load_N", "N", "float64",
           "paper model (when in use): F1 + F2 of the lower guide"),
        _c("upper_load_N", "N", "float64", "paper model (when in use): F2 of the upper guide"),
        _c("lower_exit_tension_N", "N", "float64",
           "capstan model: tension leaving the lower guide"),
        _c("lower_max_normal_force_N", "N", "float64",
           "capstan model: largest guide force on one piece of the lower guide"),
        _c("upper_tension_rise_N", "N", "float64",
           "capstan model: tension rise across the upper guide"),
        _c("upper_max_normal_force_N", "N", "float64",
           "capstan model: largest guide force on one piece of the upper guide"),
        _c("tension_N", "N", "float64", "capstan model: belt tension at the automat"),
        _c("slack", None, "boolean",
           "capstan model: the tension drops below zero somewhere, so `tension_N` is not a "
           "load (left out of the extremes, the design value and the limit check); empty "
           "where a guide failed"),
        _c("total_load_N", "N", "float64",
           "the headline load: the config's model, or paper with `--model both`"),
        _c("ok", None, "bool", "both guides solved"),
        _c("message", None, "category",
           "empty, or which guide failed and why (`upper: ...`)"),
        _c("status", None, "category",
           "`ok`, or the first failing guide's status (feedload.status.Status)"),
        _c("envelope_total_load_N", "N", "float64",
           "design envelope: the worst load over the branches each guide can reach from "
           "the assembly (paper: the sum of the two reachable maxima; capstan: the largest "
           "tension over every pair of reachable branches on which the belt stays taut)"),
        _c("envelope_paper_total_load_N", "N", "float64",
           "with `--model both`: the envelope in the paper model"),
        _c("envelope_tension_N", "N", "float64",
           "with `--model both`: the envelope in the capstan model"),
        _c("envelope_excess_N", "N", "float64",
           "envelope minus `total_load_N`; negative where the lowest minimum is a branch "
           "the guide cannot reach"),
        _c("envelope_lower_branch", None, "Int64", "the lower guide's branch of the envelope"),
        _c("envelope_upper_branch", None, "Int64", "the upper guide's branch of the envelope"),
        _c("envelope_ok", None, "bool", "the envelope could be computed at the cell"),
        _c("envelope_slack", None, "boolean",
           "capstan model: the belt goes slack on some pair of reachable branches at the "
           "cell; the capstan envelope is the largest tension over the taut pairs only "
           "(empty: no taut pair); empty where the envelope failed"),
        _c("bend_too_tight", None, "boolean",
           "a guide bends tighter than its `min_bend_radius` at the cell (either guide's "
           "`bend_too_tight`); empty when neither guide has a limit"),
    ),
    "guide": (
        _c("angle_deg", "deg", "float64", "the guide's angle (train or elevation)"),
        _c("ok", None, "bool", "a certified minimum was found"),
        _c("message", None, "str", "empty, or why not"),
        _c("status", None, "str", "`ok`, or why not as a status (feedload.status.Status)"),
        _c("energy_J", "J", "float64", "elastic energy of the lowest minimum"),
        _c("friction_N", "N", "float64", "paper model: friction F2 of the guide"),
        _c("load_N", "N", "float64", _GUIDE_LOAD),
        _c("n_minima", None, "int64", "distinct stable minima found at the angle"),
        _c("energy_gap_J", "J", "float64", "next minimum's energy minus the lowest's"),
        _c("minima_J", "J", "object", "energies of all minima found, lowest first (a list)"),
        _c("constraint_residual", "m or rad", "float64",
           "the larger of the two end-pose errors"),
        _c("position_error_m", "m", "float64", "end-pose position error"),
        _c("rotation_error_rad", "rad", "float64", "end-pose rotation error"),
        _c("stationarity_residual", "1 (relative)", "float64",
           "relative balance of springs and end wrench"),
        _c("stable", None, "bool", "reduced Hessian positive definite (certificate)"),
        _c("converged", None, "bool", "Newton converged to the pose tolerance (certificate)"),
        _c("iterations", None, "int64", "Newton iterations that produced the minimum"),
        _c("max_joint_deg", "deg", "float64", "largest joint rotation"),
        _c("active_limits", None, "object",
           "joint limits in contact, a list of records: `joint`, `coordinate`, "
           "`reaction` [N m or N]"),
        _c("branch_id", None, "Int64", "branch of minima the minimum belongs to"),
        _c("search_support", None, "Int64", "starts that reached the reported branch"),
        _c("search_agree", None, "boolean",
           "both the direct and the coarse-twin searches reached it (empty without a twin)"),
        _c("search_weak", None, "boolean", "weakly supported: support below 3"),
        *_REACTIONS,
        *_BEND,
        _c("reachable_max_load_N", "N", "float64",
           "envelope: the largest load of a branch reachable from the assembly"),
        _c("reachable_max_branch", None, "Int64", "envelope: that branch"),
        _c("reachable_branch_ids", None, "object",
           "envelope: the reachable branches at the angle (a list)"),
        _c("reachable_min_bend_radius_m", "m", "float64",
           "envelope: the smallest bend radius over the reachable branches at the angle "
           "(empty: straight)"),
        _c("reachable_min_bend_branch", None, "Int64", "envelope: that branch"),
        _c("reachable_min_bend_piece", None, "Int64", "envelope: that radius's piece"),
        _c("bend_too_tight", None, "boolean",
           "the guide bends tighter than `min_bend_radius` here: over the reachable branches "
           "(over the lowest minimum without an envelope); empty without a limit"),
    ),
    "attitudes": (
        _c("guide", None, "str", "`lower` or `upper`"),
        _c("angle_deg", "deg", "float64", "the guide's angle"),
        _c("piece", None, "int64", "piece number, 0 (the start fitting) ... n-1"),
        *_xyz("{}_m", "m", "float64", "{} of the piece's centre"),
        *_xyz("direction_{}", None, "float64", "{} of the piece's axis (unit vector)"),
        *_xyz("normal_{}", None, "float64", "{} of the piece's normal (unit vector)"),
        _c("theta_deg", "deg", "float64",
           "bend of the joint before the piece about x (null for piece 0)"),
        _c("psi_deg", "deg", "float64", "bend of the joint before the piece about y"),
        _c("phi_deg", "deg", "float64", "twist of the joint before the piece"),
        _c("dz_m", "m", "float64", "axial slide of the joint before the piece"),
    ),
    "branches": (
        _c("guide", None, "str", "`lower` or `upper`"),
        _c("branch_id", None, "int64", "branch of minima joined by continuation"),
        _c("angle_deg", "deg", "float64", "the guide's angle"),
        _c("energy_J", "J", "float64", "elastic energy of the minimum"),
        _c("friction_N", "N", "float64", "paper model: friction F2"),
        _c("load_N", "N", "float64", _GUIDE_LOAD),
        _c("lowest", None, "bool", "the lowest minimum at the angle"),
        _c("stable", None, "bool", "reduced Hessian positive definite"),
        _c("converged", None, "bool", "Newton converged to the pose tolerance"),
        _c("iterations", None, "int64", "Newton iterations"),
        _c("constraint_residual", "m or rad", "float64", "the larger end-pose error"),
        _c("position_error_m", "m", "float64", "end-pose position error"),
        _c("rotation_error_rad", "rad", "float64", "end-pose rotation error"),
        _c("stationarity_residual", "1 (relative)", "float64",
           "relative balance of springs and end wrench"),
        _c("max_joint_deg", "deg", "float64", "largest joint rotation"),
        *_REACTIONS,
        *_BEND,
    ),
    "path": (
        _c("time_s", "s", "float64", "time of the point (when the trajectory gives it)"),
        _c("train_deg", "deg", "float64", "train angle of the point"),
        _c("elevation_deg", "deg", "float64", "elevation angle of the point"),
        *[col for name in ("lower", "upper") for col in (
            _c(f"{name}_branch", None, "Int64", f"branch the {name} guide is on"),
            _c(f"{name}_energy_J", "J", "float64", f"elastic energy of the {name} guide"),
            _c(f"{name}_load_N", "N", "float64", f"paper-model load of the {name} guide"),
            _c(f"{name}_snap", None, "bool", f"the {name} guide snapped to another branch"))],
        _c("snap", None, "bool", "either guide snapped"),
        _c("paper_total_load_N", "N", "float64", "paper model: lower + upper guide load"),
        _c("tension_N", "N", "float64", "capstan model: belt tension at the automat"),
        _c("slack", None, "boolean",
           "capstan model: the tension drops below zero somewhere, so `tension_N` is not a "
           "load; empty where a guide failed"),
        _c("total_load_N", "N", "float64", "the headline load"),
        _c("ok", None, "bool", "both guides solved"),
        _c("message", None, "str", "empty, or which guide failed and why"),
    ),
    "witness": (
        _c("time_s", "s", "float64", "time of the slew point at a nominal 1 deg/s"),
        _c("train_deg", "deg", "float64", "train angle"),
        _c("elevation_deg", "deg", "float64", "elevation angle"),
    ),
}

#: where each table is written (for the docs)
FILES = {
    "loadmap": "`loadmap.parquet`",
    "guide": "`lower.parquet`, `upper.parquet`",
    "attitudes": "`attitudes.parquet`, `point --attitude`",
    "branches": "`branches.parquet`",
    "path": "`feedload path -o FILE`",
    "witness": "`witness_slew.csv`",
}


class SchemaError(ValueError):
    """A table holds a column the schema does not list (a programming error)."""


def columns(table: str) -> dict[str, Column]:
    """{name: Column} of ``table`` (a key of :data:`TABLES`)."""
    return {column.name: column for column in TABLES[table]}


def check(table: str, names) -> None:
    """Raise :class:`SchemaError` for every name in ``names`` that ``table`` lacks."""
    known = columns(table)
    missing = [str(name) for name in names if name not in known]
    if missing:
        raise SchemaError(f"columns of {table!r} without a schema entry: "
                          f"{', '.join(missing)} (add them to feedload/io/schema.py)")


def units(table: str, names) -> dict[str, str]:
    """{column: unit} of the columns ``names`` of ``table`` that have a unit, in the order
    of ``names`` (what the ``units`` metadata holds). Raises :class:`SchemaError` for a
    column the schema lacks."""
    check(table, names)
    known = columns(table)
    return {name: known[name].unit for name in names if known[name].unit is not None}


def apply_dtypes(frame, table: str):
    """``frame`` with each column cast to its schema dtype (in place; returned)."""
    known = columns(table)
    check(table, frame.columns)
    for name in frame.columns:
        dtype = known[name].dtype
        if dtype not in ("object", "str") and str(frame[name].dtype) != dtype:
            frame[name] = frame[name].astype(float if dtype == "float64" else dtype)
    return frame


# ----------------------------------------------------------------------------- the docs

DOCS = Path(__file__).resolve().parents[2] / "docs" / "outputs.md"
_BEGIN = "<!-- schema:{} begin (generated by python -m feedload.io.schema --write-docs) -->"
_END = "<!-- schema:{} end -->"

_DTYPE_WORDS = {"float64": "float", "int64": "int", "Int64": "int or null", "bool": "bool",
                "boolean": "bool or null", "str": "text", "object": "list",
                "category": "text (category)"}


def markdown(table: str) -> str:
    """The docs table of ``table``: column, unit, dtype, meaning."""
    lines = ["| column | unit | dtype | meaning |", "| --- | --- | --- | --- |"]
    for column in TABLES[table]:
        dtype = _DTYPE_WORDS[column.dtype]
        lines.append(f"| `{column.name}` | {column.unit or '-'} | {dtype} | "
                     f"{column.meaning} |")
    return "\n".join(lines)


def render_docs(text: str) -> str:
    """``text`` (docs/outputs.md) with every generated block replaced from the schema."""
    for table in TABLES:
        begin, end = _BEGIN.format(table), _END.format(table)
        start = text.find(begin)
        stop = text.find(end)
        if start < 0 or stop < start:
            raise SchemaError(f"{DOCS.name} lacks the block {begin!r} ... {end!r}")
        text = text[:start] + begin + "\n\n" + markdown(table) + "\n\n" + text[stop:]
    return text


def main(argv=None) -> int:
    """``--markdown``: print every table; ``--write-docs``: rewrite docs/outputs.md."""
    args = sys.argv[1:] if argv is None else list(argv)
    if args == ["--markdown"]:
        for table in TABLES:
            print(f"### {FILES[table]}\n\n{markdown(table)}\n")
        return 0
    if args == ["--write-docs"]:
        DOCS.write_text(render_docs(DOCS.read_text(encoding="utf-8")), encoding="utf-8")
        return 0
    print("usage: python -m feedload.io.schema --markdown | --write-docs", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main())
