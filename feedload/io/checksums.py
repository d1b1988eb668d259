"""The checksums of what feedload reads back: the digest of a JSON value, the seal of a
JSON document, the digest of a file of arrays and of a file's bytes."""

from __future__ import annotations

import hashlib
import json

import numpy as np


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
