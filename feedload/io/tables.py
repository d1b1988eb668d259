"""Tables: Parquet (or CSV) written atomically, with the metadata every output carries."""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING

from feedload import __version__
from feedload.io.atomic import atomic_path

if TYPE_CHECKING:  # pandas and pyarrow load where a table is written or read, not here
    import pandas as pd

METADATA_KEY = b"feedload"


def file_metadata(model, config_text, units=None, extra=None) -> dict:
    """The metadata every output carries: version, load model, config text, units.

    ``units`` ({column: unit}) is for tables outside :mod:`feedload.io.schema`; a table
    written with ``table=`` gets its units from the schema (:func:`write_table`)."""
    meta = {"feedload_version": __version__, "load_model": model, "config": config_text,
            "units": units or {}}
    if extra:
        meta.update(extra)
    return meta


def write_table(frame: pd.DataFrame, path, metadata: dict, table: str | None = None) -> Path:
    """Write ``frame`` to ``path`` (.parquet or .csv) atomically: temp file, then rename.

    Parquet files carry ``metadata`` (JSON) in the Arrow schema under the key
    ``feedload``; units per column are in ``metadata['units']``. A CSV gets no metadata.
    ``table``: the :mod:`feedload.io.schema` table ``frame`` is; its units then come from the
    schema, and a column the schema lacks raises :class:`feedload.io.schema.SchemaError`
    before anything is written.
    """
    path = Path(path)
    units = metadata.get("units", {})
    if table is not None:
        from feedload.io import schema
        units = schema.units(table, frame.columns)
    with atomic_path(path) as temporary:
        if path.suffix.lower() == ".csv":
            frame.to_csv(temporary, index=False)
        else:
            import pyarrow as pa
            import pyarrow.parquet as pq
            meta = dict(metadata, units={c: units[c] for c in frame.columns if c in units})
            if table is not None:
                meta["table"] = table  # its kind: what `feedload plot FILE` tells it by
            # one thread below a million values: there a conversion pool costs more than it
            # saves
            arrow = pa.Table.from_pandas(frame, preserve_index=False, nthreads=(
                1 if frame.size < 1_000_000 else None))
            schema_meta = dict(arrow.schema.metadata or {})
            schema_meta[METADATA_KEY] = json.dumps(meta).encode()
            # dictionary encoding only where values repeat (text): on float columns it
            # costs more than half the write time and makes the file larger
            text = [f.name for f in arrow.schema
                    if not (pa.types.is_floating(f.type) or pa.types.is_integer(f.type))]
            pq.write_table(arrow.replace_schema_metadata(schema_meta), temporary,
                           use_dictionary=text)
    return path


def read_metadata(path) -> dict:
    """The feedload metadata of a Parquet file written by :func:`write_table`."""
    import pyarrow.parquet as pq
    schema = pq.read_schema(path)
    return json.loads((schema.metadata or {})[METADATA_KEY])
