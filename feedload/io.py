"""Writing and reading feedload's files: Parquet (or CSV) with metadata, atomically."""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import pickle
import shutil
import tempfile
from pathlib import Path

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from . import __version__

METADATA_KEY = b"feedload"


def file_metadata(model, config_text, units, extra=None) -> dict:
    """The metadata every output carries: version, load model, config text, units."""
    meta = {"feedload_version": __version__, "load_model": model, "config": config_text,
            "units": units}
    if extra:
        meta.update(extra)
    return meta


def _atomic_target(path: Path):
    """A temporary file beside ``path``; the caller renames it over ``path`` when complete."""
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".part", dir=path.parent)
    os.close(handle)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(name, 0o666 & ~umask)  # mkstemp makes 0600; finished files get the usual mode
    return Path(name)


@contextlib.contextmanager
def atomic_path(path):
    """Write to the yielded temporary path; it replaces ``path`` only if the block ends
    normally, and is removed in any case. A killed writer leaves no file under ``path``."""
    path = Path(path)
    temporary = _atomic_target(path)
    try:
        yield temporary
        os.replace(temporary, path)
    finally:
        if temporary.exists():
            temporary.unlink()


def write_table(frame: pd.DataFrame, path, metadata: dict) -> Path:
    """Write ``frame`` to ``path`` (.parquet or .csv) atomically: temp file, then rename.

    Parquet files carry ``metadata`` (JSON) in the Arrow schema under the key
    ``feedload``; units per column are in ``metadata['units']``. A CSV gets no metadata.
    """
    path = Path(path)
    with atomic_path(path) as temporary:
        if path.suffix.lower() == ".csv":
            frame.to_csv(temporary, index=False)
        else:
            units = metadata.get("units", {})
            meta = dict(metadata, units={c: units[c] for c in frame.columns if c in units})
            table = pa.Table.from_pandas(frame, preserve_index=False)
            schema_meta = dict(table.schema.metadata or {})
            schema_meta[METADATA_KEY] = json.dumps(meta).encode()
            pq.write_table(table.replace_schema_metadata(schema_meta), temporary)
    return path


def write_text(text: str, path) -> Path:
    """Write text (UTF-8) atomically."""
    with atomic_path(path) as temporary:
        temporary.write_text(text, encoding="utf-8")
    return Path(path)


def write_json(data, path) -> Path:
    """Write JSON atomically."""
    return write_text(json.dumps(data, indent=2) + "\n", path)


def read_metadata(path) -> dict:
    """The feedload metadata of a Parquet file written by :func:`write_table`."""
    schema = pq.read_schema(path)
    return json.loads((schema.metadata or {})[METADATA_KEY])


class Checkpoint:
    """Finished pieces of a long run, kept in ``DIR/.feedload-checkpoint/`` until it ends.

    Each piece (one guide's whole solve in a sweep) is pickled atomically together with
    the key that made it (config text, angles, options); :meth:`load` returns it only when
    the key matches, so a resumed run reuses exactly what an uninterrupted run computes.
    """

    def __init__(self, directory):
        self.directory = Path(directory) / ".feedload-checkpoint"

    def _path(self, name):
        return self.directory / f"{name}.pkl"

    @staticmethod
    def _digest(key):
        return hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()

    def save(self, name, key, value):
        with atomic_path(self._path(name)) as temporary, open(temporary, "wb") as handle:
            pickle.dump({"key": self._digest(key), "value": value}, handle)

    def load(self, name, key):
        path = self._path(name)
        if not path.exists():
            return None
        try:
            with open(path, "rb") as handle:
                stored = pickle.load(handle)
        except (OSError, pickle.UnpicklingError, EOFError):
            return None
        return stored["value"] if stored.get("key") == self._digest(key) else None

    def exists(self):
        return self.directory.is_dir() and any(self.directory.glob("*.pkl"))

    def clear(self):
        shutil.rmtree(self.directory, ignore_errors=True)
