"""A study's output directory: checking and starting it, each variant's files and rows,
and study.parquet."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pandas as pd

from feedload.errors import StudyError
from feedload.io import write_text
from feedload.workflows.study.plan import Plan, Variant


def _row(variant: Variant, outcome: dict) -> dict:
    row = {"variant_id": variant.id, "index": variant.index}
    row.update(variant.values)
    row.update(outcome["metrics"])
    row["wall_time_s"] = outcome["wall_time_s"]
    return row


#: a variant directory's own members besides a sweep's (``row.json`` last: it marks the
#: variant finished)
VARIANT_FILES = ("config.yaml", "row.json")


def write_variant(out: Path, variant: Variant, outcome: dict) -> dict:
    """Write a finished variant's files under ``out/variants/<id>/`` as one set
    (:func:`feedload.io.atomic_set`), ``row.json`` last, each with the run id."""
    from feedload.io import atomic_set, seal, write_json
    from feedload.io.sweepdir import DERIVED, SWEEP_FILES, stage_sweep
    directory = out / "variants" / variant.id
    row = _row(variant, outcome)
    with atomic_set(directory, replaces=SWEEP_FILES + DERIVED + VARIANT_FILES) as staged:
        write_text(variant.text, staged.path("config.yaml"))
        tables = outcome.get("tables")
        if tables is not None:
            models = outcome["models"]
            stage_sweep(staged, tables, outcome["summary"],
                        "both" if len(models) > 1 else models[0], variant.text,
                        outcome["run_id"])
        write_json(seal({"variant_id": variant.id, "index": variant.index,
                         "values": variant.values, "run_id": outcome["run_id"], "row": row}),
                   staged.path("row.json"))
    return row


def finished_rows(out: Path, plan: Plan) -> dict:
    """{variant id: study row} of the plan's variants whose ``row.json`` exists and matches."""
    from feedload.io import seal_holds
    from feedload.io.sweepdir import (
        SUMMARY,
        SweepDirError,
        changed_since_written,
        check_digests,
        check_run_ids,
        member_run_ids,
        read_json,
    )
    rows = {}
    for variant in plan.valid:
        directory = out / "variants" / variant.id
        path = directory / "row.json"
        try:
            stored = json.loads(path.read_text())
        except (OSError, ValueError):
            continue
        if not (isinstance(stored, dict) and isinstance(stored.get("row"), dict)):
            continue
        if stored.get("values") == variant.values and stored.get("index") == variant.index:
            try:  # the variant's files must be of the run its row describes, as written
                if not seal_holds(stored):
                    raise changed_since_written(path)
                check_run_ids(directory, {**member_run_ids(directory),
                                          "row.json": stored.get("run_id")})
                if (directory / SUMMARY).is_file():
                    check_digests(directory, read_json(directory / SUMMARY))
            except SweepDirError as err:
                raise StudyError(f"--resume: {err}") from None
            rows[variant.id] = stored["row"]
    return rows


def check_output(out, plan: Plan, *, resume=False, overwrite=False,
                 summary_only=False) -> dict:
    """Check the output directory (reading only); the finished rows to keep.

    Raises :class:`StudyError` when ``out`` holds another study and neither flag is given,
    or when ``resume`` meets a study with a different plan.
    """
    from feedload.io.outdir import check_existing, check_not_a_file
    out = check_not_a_file(out)
    plan_file = out / "study.json"
    present = [n for n in ("study.json", "study.parquet", "variants") if (out / n).exists()]
    check_existing(out, present, resume=resume, overwrite=overwrite, resumable=True,
                   what="study", replace_hint="pass --resume to finish it or --overwrite to "
                   "start again")
    if not (resume and plan_file.exists()) or overwrite:
        return {}
    try:
        earlier = json.loads(plan_file.read_text())
    except ValueError:
        raise StudyError(f"{plan_file} is not readable JSON; pass --overwrite to start "
                         "again") from None
    now = json.loads(json.dumps(plan.describe(summary_only)))
    differ = [key for key in now if key not in ("config_path", "vary")
              and earlier.get(key) != now[key]]
    if differ:
        raise StudyError(f"--resume: {out} holds a different study (it differs in "
                         f"{', '.join(differ)}); use another -o or --overwrite")
    return finished_rows(out, plan)


def start_output(out, plan: Plan, *, overwrite=False, summary_only=False) -> None:
    """Create the output directory (with ``overwrite``, delete an earlier study's
    ``study.json``, ``study.parquet`` and ``variants/`` first) and write ``study.json``."""
    from feedload.io import write_json
    out = Path(out)
    if overwrite:
        for name in ("study.json", "study.parquet", "variants"):
            target = out / name
            if target.is_dir():
                shutil.rmtree(target)
            elif target.exists():
                target.unlink()
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise StudyError(f"cannot create {out}: {err.strerror}") from None
    write_json(plan.describe(summary_only), out / "study.json")


def _units(columns) -> dict:
    units = {}
    for column in columns:
        if column.endswith("_N"):
            units[column] = "N"
        elif column.endswith("_Nm"):
            units[column] = "N m"
        elif column.endswith("_deg"):
            units[column] = "deg"
        elif column.endswith("_s"):
            units[column] = "s"
        elif column.endswith(("_fraction", "_cells", "_angles")):
            units[column] = "1"
    return units


def study_table(plan: Plan, rows: dict) -> pd.DataFrame:
    """The study rows in plan order, one per finished variant."""
    ordered = [rows[v.id] for v in plan.valid if v.id in rows]
    table = pd.DataFrame(ordered)
    if len(table):
        table = table.sort_values("index", kind="stable").reset_index(drop=True)
    return table


def write_study_table(out: Path, plan: Plan, table: pd.DataFrame) -> Path:
    """``out/study.parquet`` with the plan in its metadata."""
    from feedload.io import file_metadata, write_table
    extra = {"study": {k: v for k, v in plan.describe().items() if k != "config"}}
    meta = file_metadata(plan.model_name(), plan.config.canonical_text, _units(table.columns),
                         extra)
    return write_table(table, out / "study.parquet", meta)
