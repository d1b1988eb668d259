"""One schema: every column written has an entry (name, unit, dtype, meaning), the files'
units metadata is the schema's, and docs/outputs.md is generated from it."""

from __future__ import annotations

import re

import pandas as pd
import pytest
from conftest import invoke, no_traceback

from feedload import io
from feedload.io import schema
from feedload.io.sweepdir import SCHEMA_TABLE

#: a column whose name ends in a unit suffix carries that unit
SUFFIX_UNITS = {"_N": "N", "_Nm": "N m", "_J": "J", "_deg": "deg", "_m": "m", "_rad": "rad",
                "_s": "s"}


@pytest.fixture(scope="module")
def written(tmp_path_factory, small_mount):
    """A sweep (both models, folds and envelope) and a slew of the small mount, as the CLI
    writes them."""
    root = tmp_path_factory.mktemp("schema")
    result = invoke("sweep", small_mount, "-o", root / "sweep", "--train", "-10:10:5",
                    "--elev", "0:20:10", "--model", "both", "--quiet", "--jobs", "2")
    assert result.exit_code == 0, result.output
    no_traceback(result)
    result = invoke("path", small_mount, "--train-waypoints", "0", "--elev-waypoints",
                    "0:20", "--steps", "3", "--model", "both", "-o", root / "slew.parquet")
    assert result.exit_code == 0, result.output
    return root


def _files(root):
    for member, table in SCHEMA_TABLE.items():
        yield root / "sweep" / f"{member}.parquet", table
    yield root / "slew.parquet", "path"


def test_every_written_column_has_its_schema_entry_dtype_and_unit(written):
    for path, table in _files(written):
        frame = pd.read_parquet(path)
        known = schema.columns(table)
        assert set(frame.columns) <= set(known), (path.name, set(frame.columns) - set(known))
        for name in frame.columns:
            expected = known[name].dtype
            actual = str(frame[name].dtype)
            if expected == "str":  # text: pandas' own string dtype, whichever it infers
                assert pd.api.types.is_string_dtype(frame[name]), (path.name, name, actual)
            else:
                assert actual == expected, (path.name, name, actual, expected)
        units = io.read_metadata(path)["units"]
        assert units == {c: known[c].unit for c in frame.columns if known[c].unit}, path.name


def test_witness_csv_columns_are_in_the_schema(written):
    frame = pd.read_csv(written / "sweep" / "witness_slew.csv")
    schema.check("witness", frame.columns)


def test_a_column_without_a_schema_entry_is_refused_before_writing(tmp_path):
    frame = pd.DataFrame({"train_deg": [0.0], "mystery_N": [1.0]})
    target = tmp_path / "x.parquet"
    with pytest.raises(schema.SchemaError, match="mystery_N"):
        io.write_table(frame, target, io.file_metadata("paper", ""), table="loadmap")
    assert not target.exists()


def test_units_agree_with_the_name_suffix_and_across_tables():
    seen = {}
    for table, columns in schema.TABLES.items():
        for column in columns:
            assert column.meaning and column.dtype in (
                "float64", "int64", "Int64", "bool", "boolean", "str", "object", "category"), column
            suffix = re.search(r"_(N|Nm|J|deg|m|rad|s)$", column.name)
            if suffix:
                assert column.unit == SUFFIX_UNITS[f"_{suffix.group(1)}"], column
            if column.name in seen:
                assert seen[column.name] == column.unit, (table, column.name)
            seen[column.name] = column.unit


def test_docs_outputs_tables_are_generated_from_the_schema():
    text = schema.DOCS.read_text(encoding="utf-8")
    assert schema.render_docs(text) == text, \
        "docs/outputs.md is out of date: run python -m feedload.io.schema --write-docs"
    for table in schema.TABLES:
        assert schema.markdown(table) in text
