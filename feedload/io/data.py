"""Data-only documents (no pickle) and the checkpoint of a long run built on them."""

from __future__ import annotations

import dataclasses
import json
import shutil
from pathlib import Path

import numpy as np

from feedload.io.atomic import atomic_path, write_json
from feedload.io.checksums import arrays_digest, digest

#: the tag of a stored data document (a checkpoint piece): its layout's version
DATA_FORMAT = "feedload-data-2"


class DataError(ValueError):
    """A stored data document that does not parse or holds a type it may not."""


def data_checksum(document, kinds, arrays) -> np.ndarray:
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
                 checksum=data_checksum(text, kinds, arrays), **arrays)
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
                    data_checksum(text, kind_text, members)):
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
    piece, a damaged or crafted file, a pickle) is ignored, and the caller recomputes it.
    ``run.json`` marks a run that started here and has not finished.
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
