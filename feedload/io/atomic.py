"""Atomic writes: one file (temporary file, then rename) and a set of files that replaces
the earlier set as a whole (staging directory, commit point, roll forward)."""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import tempfile
from pathlib import Path

from feedload.errors import OutputError, os_reason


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


def write_text(text: str, path) -> Path:
    """Write text (UTF-8) atomically."""
    with atomic_path(path) as temporary:
        temporary.write_text(text, encoding="utf-8")
    return Path(path)


def write_json(data, path) -> Path:
    """Write JSON atomically."""
    return write_text(json.dumps(data, indent=2) + "\n", path)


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
