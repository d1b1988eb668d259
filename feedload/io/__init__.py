"""feedload's files: atomic writes, checksums, tables with metadata, data-only documents.

The modules:

- :mod:`feedload.io.atomic`: atomic writes of one file and of a set of files;
- :mod:`feedload.io.checksums`: the digests and seals every read-back file carries;
- :mod:`feedload.io.tables`: Parquet (or CSV) tables with feedload's metadata;
- :mod:`feedload.io.data`: data-only documents (no pickle) and a run's checkpoint;
- :mod:`feedload.io.pointjson`: the records of ``point --json``;
- :mod:`feedload.io.sweepdir`, :mod:`feedload.io.outdir`, :mod:`feedload.io.cache`,
  :mod:`feedload.io.schema`: the sweep directory, its guard, the solve cache, the tables'
  columns.

The public names of the first five are importable from here.
"""

from __future__ import annotations

from feedload.io.atomic import (
    COMMITTED,
    MANIFEST,
    STAGING_PREFIX,
    StagedSet,
    atomic_path,
    atomic_set,
    check_writable,
    finish_set,
    write_json,
    write_text,
)
from feedload.io.checksums import SEAL, arrays_digest, digest, file_digest, seal, seal_holds
from feedload.io.data import DATA_FORMAT, Checkpoint, DataError, read_data, write_data
from feedload.io.pointjson import BRANCH_KEYS, guide_fields, point_json
from feedload.io.tables import METADATA_KEY, file_metadata, read_metadata, write_table

__all__ = [  # noqa: RUF022 - grouped by module
    "COMMITTED", "MANIFEST", "STAGING_PREFIX", "StagedSet", "atomic_path", "atomic_set",
    "check_writable", "finish_set", "write_json", "write_text",
    "SEAL", "arrays_digest", "digest", "file_digest", "seal", "seal_holds",
    "DATA_FORMAT", "Checkpoint", "DataError", "read_data", "write_data",
    "BRANCH_KEYS", "guide_fields", "point_json",
    "METADATA_KEY", "file_metadata", "read_metadata", "write_table",
]
