"""Writing and reading feedload's files: Parquet (or CSV) with metadata, atomically."""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from feedload import __version__
from feedload.errors import OutputError, os_reason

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
    normally, and is removed in any case. A killed writer leaves no file under ``path``.

    Raises :class:`~feedload.errors.OutputError` (one line naming ``path``) when the
    write fails."""
    path = Path(path)
    temporary = None
    try:
        temporary = _atomic_target(path)
        yield temporary
        os.replace(temporary, path)
    except OutputError:
        raise
    except OSError as err:  # disk full, read-only, permissions: one line naming the file
        raise OutputError(f"cannot write {path}: {os_reason(err)}") from None
    finally:
        if temporary is not None and temporary.exists():
            temporary.unlink()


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
            # one thread below a million values: there a conversion pool costs more than it
            # saves (a variant's five tables: about 3 ms)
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
    import pyarrow.parquet as pq
    schema = pq.read_schema(path)
    return json.loads((schema.metadata or {})[METADATA_KEY])


def digest(data) -> str:
    """SHA-256 (hex) of ``data`` as canonical JSON: the identity of a run's inputs."""
    return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()


#: the field of a sealed JSON document that holds its checksum
SEAL = "checksum"


def seal(document: dict) -> dict:
    """``document`` with its checksum (:data:`SEAL`): the :func:`digest` of the rest, so
    that a JSON file feedload reads back tells when it was changed after it was written."""
    body = {key: value for key, value in document.items() if key != SEAL}
    return {**body, SEAL: digest(body)}


def seal_holds(document) -> bool:
    """False when ``document`` carries a checksum that its content no longer matches (by
    hand or by damage); a document without one was not sealed, and holds."""
    if not isinstance(document, dict) or SEAL not in document:
        return True
    return document[SEAL] == digest({k: v for k, v in document.items() if k != SEAL})


def arrays_digest(arrays: dict, head: bytes = b"") -> str:
    """SHA-256 (hex) of ``head`` and then the named arrays, each with its name, dtype and
    shape: the checksum of a file of arrays (a solve cache entry, a data document)."""
    sha = hashlib.sha256(head)
    for name in sorted(arrays):
        value = np.ascontiguousarray(arrays[name])
        sha.update(f"{name}:{value.dtype.str}:{value.shape}".encode())
        sha.update(value.tobytes())
    return sha.hexdigest()


def file_digest(path) -> str:
    """SHA-256 (hex) of a file's bytes."""
    sha = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            sha.update(block)
    return sha.hexdigest()


def check_writable(path, option=None) -> Path:
    """Prove, before a long solve, that a file can be created beside ``path``.

    Raises :class:`~feedload.errors.OutputError` naming ``path`` (and ``option``).
    """
    path = Path(path)
    try:
        _atomic_target(path).unlink()
    except OSError as err:
        where = f"{option}: " if option else ""
        raise OutputError(f"{where}cannot write {path}: {os_reason(err)}") from None
    return path


# ----------------------------------------------------------------------------- sets of files

STAGING_PREFIX = ".feedload-staging-"
COMMITTED = ".feedload-commit"
MANIFEST = ".feedload-manifest.json"


class StagedSet:
    """Files being written as one set (see :func:`atomic_set`)."""

    def __init__(self, staging: Path):
        self.staging = staging
        self.names: list[str] = []

    def path(self, name) -> Path:
        """Where to write the set's member ``name`` (a path relative to the directory)."""
        name = str(name)
        if name not in self.names:
            self.names.append(name)
        target = self.staging / name
        target.parent.mkdir(parents=True, exist_ok=True)
        return target


@contextlib.contextmanager
def atomic_set(directory, replaces=()):
    """Write a set of files into ``directory`` that replaces the earlier set as a whole.

    Yields a :class:`StagedSet`; write each member to ``staged.path(name)``. Everything
    is staged in a hidden directory inside ``directory`` (same file system) while the
    earlier files stay untouched. When the block ends normally the staging directory is
    renamed to ``.feedload-commit`` (the commit point), then each member is renamed over its
    final name, in the order first asked for, and the names of ``replaces`` that the new
    set lacks are deleted. A failure before the commit (disk full, read-only) removes the
    staging and leaves the earlier set complete; a kill after it is finished by
    :func:`finish_set` at the next write or read. Only one writer per directory (the
    caller holds its lock, :mod:`feedload.io.outdir`).

    Raises :class:`~feedload.errors.OutputError` for a write that fails.
    """
    directory = Path(directory)
    try:
        directory.mkdir(parents=True, exist_ok=True)
        finish_set(directory, stale_staging=True)
        staging = Path(tempfile.mkdtemp(prefix=STAGING_PREFIX, dir=directory))
    except OSError as err:
        raise OutputError(f"cannot write into {directory}: {os_reason(err)}") from None
    staged = StagedSet(staging)
    try:
        yield staged
        manifest = {"names": staged.names,
                    "remove": [str(n) for n in replaces if str(n) not in staged.names]}
        (staging / MANIFEST).write_text(json.dumps(manifest), encoding="utf-8")
        os.rename(staging, directory / COMMITTED)
    except OSError as err:
        shutil.rmtree(staging, ignore_errors=True)
        where = getattr(err, "filename", None)
        name = _final_name(directory, staging, where)
        raise OutputError(f"cannot write {name}: {os_reason(err)}; "
                          f"{directory} keeps its earlier files") from None
    except OutputError as err:  # a member's atomic write: name its final path
        shutil.rmtree(staging, ignore_errors=True)
        text = str(err).replace(f"{staging}{os.sep}", f"{directory}{os.sep}")
        raise OutputError(f"{text}; {directory} keeps its earlier files") from None
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    try:
        _roll_forward(directory)
    except OSError as err:
        raise OutputError(f"cannot finish writing {directory}: {os_reason(err)}; the new "
                          f"files wait in {directory / COMMITTED} and the next run or read "
                          "of the directory puts them in place") from None


def _final_name(directory, staging, where):
    """The final name of the staged file an error names (not its temporary name)."""
    if not where:
        return str(directory)
    where = Path(str(where))
    try:
        relative = where.relative_to(staging)
    except ValueError:
        return str(where)
    name = relative.name
    if name.startswith(".") and name.endswith(".part"):  # atomic_path's temporary
        name = name[1:].rsplit(".", 2)[0]
    return str(directory / relative.parent / name)


def _roll_forward(directory: Path) -> None:
    committed = directory / COMMITTED
    try:
        manifest = json.loads((committed / MANIFEST).read_text(encoding="utf-8"))
        names, remove = list(manifest["names"]), list(manifest["remove"])
    except (OSError, ValueError, KeyError, TypeError):
        shutil.rmtree(committed, ignore_errors=True)  # never complete: nothing to put in place
        return
    for name in names:
        source = committed / name
        if source.exists():  # a concurrent finisher may have moved it already
            (directory / name).parent.mkdir(parents=True, exist_ok=True)
            os.replace(source, directory / name)
    for name in remove:
        target = directory / name
        if target.is_dir():
            shutil.rmtree(target, ignore_errors=True)
        elif target.exists():
            target.unlink()
    shutil.rmtree(committed, ignore_errors=True)


def finish_set(directory, stale_staging=False) -> None:
    """Put in place a set whose commit a kill cut short; with ``stale_staging`` (only the
    directory's lock holder) also delete staging left by a killed writer."""
    directory = Path(directory)
    if (directory / COMMITTED).is_dir():
        _roll_forward(directory)
    if stale_staging:
        for stale in directory.glob(STAGING_PREFIX + "*"):
            shutil.rmtree(stale, ignore_errors=True)


# ----------------------------------------------------------------------------- data only

#: the tag of a stored data document (a checkpoint piece); 2 added the checksum
DATA_FORMAT = "feedload-data-2"


class DataError(ValueError):
    """A stored data document that does not parse or holds a type it may not."""


def _data_checksum(document, kinds, arrays) -> np.ndarray:
    """The SHA-256 (hex, as uint8) of a data document's members: a file changed after it
    was written, by hand or by damage, no longer matches."""
    return np.frombuffer(arrays_digest(arrays, bytes(document) + bytes(kinds)).encode(),
                         dtype=np.uint8)


class _Buffers:
    """The arrays of a data document: one flat buffer per dtype."""

    def __init__(self):
        self.chunks, self.sizes = {}, {}

    def add(self, array) -> list:
        """Append ``array``; its node ``[dtype, offset, shape]``."""
        kind = array.dtype.str
        offset = self.sizes.get(kind, 0)
        self.chunks.setdefault(kind, []).append(np.ascontiguousarray(array).ravel())
        self.sizes[kind] = offset + array.size
        return [kind, offset, list(array.shape)]


def _encode(value, buffers, objects):
    """``value`` as JSON-ready nodes; arrays go to ``buffers`` (a :class:`_Buffers`)."""
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, (int, float)):
        return value
    if isinstance(value, np.ndarray):
        if value.dtype.kind not in "biufU":  # numbers and fixed-width text: data only
            raise DataError(f"cannot store an array of dtype {value.dtype}")
        return {"array": buffers.add(value)}
    if isinstance(value, (list, tuple)):
        items = [_encode(v, buffers, objects) for v in value]
        return items if isinstance(value, list) else {"tuple": items}
    if isinstance(value, dict):
        if not all(isinstance(k, str) for k in value):
            raise DataError("cannot store a dict with keys that are not text")
        return {"map": {k: _encode(v, buffers, objects) for k, v in value.items()}}
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        if id(value) in objects:
            return {"ref": objects[id(value)]}
        objects[id(value)] = len(objects)
        fields = {f.name: _encode(getattr(value, f.name), buffers, objects)
                  for f in dataclasses.fields(value) if f.init}
        return {"object": [type(value).__name__, fields]}
    raise DataError(f"cannot store a {type(value).__name__}")


def _decode(node, arrays, types, objects):
    if node is None or isinstance(node, (bool, int, float, str)):
        return node
    if isinstance(node, list):
        return [_decode(v, arrays, types, objects) for v in node]
    if not (isinstance(node, dict) and len(node) == 1):
        raise DataError("malformed node")
    (tag, body), = node.items()
    if tag == "tuple":
        return tuple(_decode(v, arrays, types, objects) for v in body)
    if tag == "map":
        return {str(k): _decode(v, arrays, types, objects) for k, v in body.items()}
    if tag == "array":
        kind, offset, shape = body
        flat = arrays[str(kind)]
        size = int(np.prod(shape, dtype=np.int64))
        if not (0 <= int(offset) and int(offset) + size <= flat.size):
            raise DataError("array out of its buffer")
        return flat[int(offset):int(offset) + size].reshape([int(s) for s in shape]).copy()
    if tag == "ref":
        if not (isinstance(body, int) and 0 <= body < len(objects)) or objects[body] is None:
            raise DataError("reference to an unknown object")
        return objects[body]
    if tag == "object":
        name, fields = body
        cls = types.get(name)
        if cls is None:
            raise DataError(f"type {name!r} is not allowed here")
        expected = {f.name for f in dataclasses.fields(cls) if f.init}
        if not isinstance(fields, dict) or set(fields) != expected:
            raise DataError(f"{name} fields differ")
        number = len(objects)
        objects.append(None)  # a reference to an object not yet built is refused
        objects[number] = cls(**{k: _decode(v, arrays, types, objects)
                                 for k, v in fields.items()})
        return objects[number]
    raise DataError(f"unknown tag {tag!r}")


def write_data(value, path, header=None) -> Path:
    """Store ``value`` (numbers, text, lists, tuples, dicts, numeric and text arrays and
    dataclasses of them) at ``path`` as data only, atomically: an ``.npz`` holding one JSON document
    and one flat buffer per array dtype. No pickle; :func:`read_data` builds only the
    dataclass types it is given."""
    buffers = _Buffers()
    document = {"format": DATA_FORMAT, "header": header,
                "value": _encode(value, buffers, {})}
    text = json.dumps(document, allow_nan=True, separators=(",", ":"))
    arrays = {f"buffer{k}": np.concatenate(chunks)
              for k, chunks in enumerate(buffers.chunks.values())}
    kinds = np.frombuffer(json.dumps({f"buffer{k}": kind for k, kind in
                                      enumerate(buffers.chunks)}).encode(), dtype=np.uint8)
    text = np.frombuffer(text.encode(), dtype=np.uint8)
    with atomic_path(path) as temporary, open(temporary, "wb") as handle:
        np.savez(handle, document=text, kinds=kinds,
                 checksum=_data_checksum(text, kinds, arrays), **arrays)
    return Path(path)


def read_data(path, types=()):
    """``(header, value)`` of a file written by :func:`write_data`, building only the
    dataclasses in ``types``. Raises :class:`DataError` for anything that does not parse
    (``OSError`` when it cannot be read)."""
    try:
        with np.load(path, allow_pickle=False) as stored:
            text, kind_text = stored["document"], stored["kinds"]
            kinds = json.loads(bytes(kind_text).decode("utf-8"))
            members = {member: stored[member] for member in kinds}
            if "checksum" not in stored.files or bytes(stored["checksum"]) != bytes(
                    _data_checksum(text, kind_text, members)):
                raise DataError(f"{path}: the checksum does not match (the file changed "
                                "after it was written)")
            document = json.loads(bytes(text).decode("utf-8"))
            arrays = {}
            for member, kind in kinds.items():
                flat = members[member]
                if flat.dtype.str != kind or flat.ndim != 1:
                    raise DataError(f"{member} is not a flat {kind} array")
                arrays[kind] = flat
    except OSError:
        raise
    except DataError:
        raise
    except Exception as err:  # noqa: BLE001 - a bad zip, member, dtype or JSON: not ours
        raise DataError(f"{path}: {type(err).__name__}: {err}") from None
    if not isinstance(document, dict) or document.get("format") != DATA_FORMAT:
        raise DataError(f"{path}: not a {DATA_FORMAT} document")
    try:
        value = _decode(document.get("value"), arrays,
                        {cls.__name__: cls for cls in types}, [])
    except DataError:
        raise
    except (KeyError, TypeError, ValueError, RecursionError) as err:
        raise DataError(f"{path}: {type(err).__name__}: {err}") from None
    return document.get("header"), value


class Checkpoint:
    """Finished pieces of a long run, kept in ``DIR/.feedload-checkpoint/`` until it ends.

    Each piece (one guide's whole solve in a sweep) is stored as data only
    (:func:`write_data`, no pickle) with the key that made it (config text, angles,
    options, feedload version). :meth:`load` returns it only when the stored key equals
    the run's and the file parses into the allowed types; anything else (another run's
    piece, a damaged or crafted file, the pickles of feedload before 0.2) is ignored, and
    the caller recomputes it. ``run.json`` marks a run that started here and has not
    finished.
    """

    SUFFIX = ".npz"
    RUN = "run.json"

    def __init__(self, directory):
        self.directory = Path(directory) / ".feedload-checkpoint"
        #: why pieces that were there could not be read (damaged or changed files)
        self.ignored: list[str] = []

    def _path(self, name):
        return self.directory / f"{name}{self.SUFFIX}"

    def start(self, key) -> None:
        """Mark a run as started with ``key`` (so that ``--resume`` is possible)."""
        write_json({"key": key, "digest": digest(key)}, self.directory / self.RUN)

    def save(self, name, key, value) -> None:
        write_data(value, self._path(name), header={"key": key, "digest": digest(key)})

    def load(self, name, key, types=()):
        """The stored piece ``name`` if it was made with ``key``, else None."""
        path = self._path(name)
        if not path.is_file():
            return None
        try:
            header, value = read_data(path, types)
        except (OSError, DataError) as err:
            self.ignored.append(f"checkpoint piece {path.name} not used, solved again: "
                                f"{str(err).removeprefix(f'{path}: ')}")
            return None
        if not isinstance(header, dict) or header.get("key") != json.loads(json.dumps(key)) \
                or header.get("digest") != digest(key):
            return None
        return value

    def exists(self):
        return self.directory.is_dir() and (
            (self.directory / self.RUN).is_file() or any(self.directory.glob(f"*{self.SUFFIX}")))

    def clear(self):
        shutil.rmtree(self.directory, ignore_errors=True)


# ----------------------------------------------------------------------------- JSON

def guide_fields(solution, friction_N=None, load_N=None) -> dict:
    """The per-guide record of ``point --json`` (and a row of ``lower``/``upper.parquet``)
    of a :class:`feedload.solver.equilibrium.GuideSolution` with its paper friction and load [N].

    A failed solution gets ``ok = False``, its ``status`` and ``message``, and None for
    every number."""
    record = {
        "angle_deg": solution.angle_deg,
        "ok": bool(solution.success),
        "message": solution.message,
        "status": solution.status.value,
        "energy_J": None, "friction_N": None, "load_N": None,
        "n_minima": int(solution.n_minima),
        "energy_gap_J": solution.energy_gap_J,
        "minima_J": list(solution.minima_J),
        "constraint_residual": None, "position_error_m": None, "rotation_error_rad": None,
        "stationarity_residual": None,
        "stable": bool(solution.stable), "converged": bool(solution.converged),
        "iterations": int(solution.iterations),
        "reaction_force_N": None, "reaction_moment_Nm": None,
        "max_joint_deg": None,
        "active_limits": [
            {"joint": j, "coordinate": c, "reaction": r} for j, c, r in solution.active_limits],
        "branch_id": solution.branch_id,
        "search_support": int(solution.search_support) if solution.success else None,
        "search_agree": solution.search_agree if solution.success else None,
        "search_weak": bool(solution.search_weak) if solution.success else None,
    }
    if not solution.success:
        return record
    record.update({
        "energy_J": solution.energy_J,
        "friction_N": friction_N,
        "load_N": load_N,
        "constraint_residual": solution.constraint_residual,
        "position_error_m": solution.position_error_m,
        "rotation_error_rad": solution.rotation_error_rad,
        "stationarity_residual": solution.stationarity_residual,
        # the guide pushes on its fitting with minus the wrench the fitting applies to it
        "reaction_force_N": [float(x) for x in -solution.wrench[:3]],
        "reaction_moment_Nm": [float(x) for x in -solution.wrench[3:]],
        "max_joint_deg": solution.max_joint_deg,
    })
    return record


#: keys of a branch in a ``point --json`` guide record's ``branches``
BRANCH_KEYS = ("branch_id", "energy_J", "friction_N", "load_N", "max_joint_deg")


def point_json(result) -> dict:
    """The ``point --json`` document of a :class:`feedload.mount.PointResult`."""
    records = {}
    for name, guide in result.guides.items():
        record = guide_fields(guide.solution, guide.friction_N, guide.load_N)
        record["branches"] = [
            {key: fields[key] for key in BRANCH_KEYS}
            for fields in (guide_fields(m.solution, m.friction_N, m.load_N)
                           for m in guide.branches)]
        record.update(guide.tensions)
        records[name] = record
    document = {
        "model": result.model,
        "train_deg": result.train_deg, "elevation_deg": result.elevation_deg,
        "F0_N": result.F0_N, "F1_N": result.F1_N,
        "ok": bool(result.success),
        "status": result.status.value,
        "message": result.message,
        "total_load_N": result.total_load_N,
        **records,
    }
    if result.success:
        if "paper" in result.models:
            document["paper_total_load_N"] = result.paper_total_load_N
        if "capstan" in result.models:
            document["tension_N"] = result.tension_N
            document["slack"] = result.slack
    return document
