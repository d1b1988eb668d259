"""The output directory of a run (sweep or study): checks, lock and writability, in one place.

- :func:`check_existing`: what an earlier run left, against ``--overwrite`` / ``--resume``;
- :func:`claim`: create the directory, prove it is writable, and lock it, so that a second
  run into the same directory refuses instead of silently losing one result.

The lock is ``DIR/.feedload-lock``, created with ``O_CREAT | O_EXCL`` (atomic: one creator
wins) and holding the owner's pid, host, process start time and command. A lock whose pid
is gone (or is a newer process with that pid) on this host is stale: it is taken over
with a notice. The checkpoint of a run is :class:`feedload.io.Checkpoint`; the atomic
replacement of the directory's files is :func:`feedload.io.atomic_set`.
"""

from __future__ import annotations

import contextlib
import datetime
import json
import os
import socket
import sys
import time
import uuid
from pathlib import Path

from feedload.errors import OutputError, UsageProblem, os_reason

LOCK_NAME = ".feedload-lock"
#: an empty lock younger than this [s] is being written by its owner, not stale
EMPTY_LOCK_GRACE_S = 2.0


def _process_start(pid) -> str | None:
    """Start time of process ``pid`` (clock ticks since boot, /proc), or None."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return stat.rpartition(")")[2].split()[19]


def _alive(pid, started) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        pass  # another user's process: it exists
    now = _process_start(pid)
    return not (started and now and now != started)  # the pid was reused: not our holder


def describe_lock(info: dict) -> str:
    """``pid 123 on host x since 2026-12-14 20:44:35 UTC (feedload sweep ...)``."""
    command = info.get("command")
    return (f"pid {info.get('pid', '?')} on {info.get('host', '?')} since "
            f"{info.get('started', '?')}" + (f" ({command})" if command else ""))


class Lock:
    """The lock of one output directory (see the module docstring)."""

    def __init__(self, directory):
        self.directory = Path(directory)
        self.path = self.directory / LOCK_NAME
        self.token = None

    def _read(self):
        try:
            return json.loads(self.path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            return None
        except (OSError, ValueError):
            return {}

    def acquire(self, notify=None, command=None) -> Lock:
        """Take the lock; raise :class:`UsageProblem` naming the run that holds it."""
        info = {"pid": os.getpid(), "host": socket.gethostname(),
                "process_start": _process_start(os.getpid()),
                "started": datetime.datetime.now(datetime.timezone.utc)
                .strftime("%Y-%m-%d %H:%M:%S UTC"),
                "command": command or " ".join(["feedload"] + sys.argv[1:]),
                "token": uuid.uuid4().hex}
        for _ in range(50):
            try:
                handle = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except FileExistsError:
                holder = self._read()
                if holder is None:
                    continue  # released meanwhile: try again
                if not holder and self._young():
                    time.sleep(0.05)  # created an instant ago, its owner is writing it
                    continue
                if not self._stale(holder):
                    raise UsageProblem(
                        f"{self.directory} is in use by another feedload run: "
                        f"{describe_lock(holder)}; wait for it, or use another output "
                        f"directory (if that run is gone, delete {self.path})") from None
                if self._take_over(holder) and notify is not None:
                    notify(f"note: {self.directory}: taking over the lock of a run that is "
                           f"gone ({describe_lock(holder)})")
                continue
            except OSError as err:
                raise OutputError(f"cannot write into {self.directory}: "
                                  f"{os_reason(err)}") from None
            try:
                with os.fdopen(handle, "w", encoding="utf-8") as stream:
                    json.dump(info, stream)
            except OSError as err:
                with contextlib.suppress(OSError):
                    self.path.unlink()
                raise OutputError(f"cannot write into {self.directory}: "
                                  f"{os_reason(err)}") from None
            self.token = info["token"]
            return self
        raise UsageProblem(f"{self.directory}: cannot take the lock {self.path} "
                           "(other runs keep taking it)")

    def _young(self) -> bool:
        try:
            return time.time() - self.path.stat().st_mtime < EMPTY_LOCK_GRACE_S
        except OSError:
            return False

    @staticmethod
    def _stale(holder) -> bool:
        if not holder:  # empty or unreadable: a writer killed between create and write
            return True
        if holder.get("host") != socket.gethostname():
            return False  # cannot tell whether a process on another host lives
        try:
            pid = int(holder["pid"])
        except (KeyError, TypeError, ValueError):
            return True
        return not _alive(pid, holder.get("process_start"))

    def _take_over(self, holder) -> bool:
        """Remove the stale lock ``holder``, unless another run has replaced it meanwhile."""
        aside = self.path.with_name(f"{LOCK_NAME}.stale-{os.getpid()}-{uuid.uuid4().hex[:8]}")
        try:
            os.rename(self.path, aside)
        except FileNotFoundError:
            return False
        except OSError as err:
            raise OutputError(f"cannot write into {self.directory}: {os_reason(err)}") \
                from None
        try:
            moved = json.loads(aside.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            moved = {}
        if moved.get("token") != holder.get("token"):  # a live lock taken meanwhile: back
            with contextlib.suppress(OSError):
                os.link(aside, self.path)
        with contextlib.suppress(OSError):
            aside.unlink()
        return moved.get("token") == holder.get("token")

    def release(self) -> None:
        """Delete the lock if it is still ours."""
        if self.token is not None and (self._read() or {}).get("token") == self.token:
            with contextlib.suppress(OSError):
                self.path.unlink()
        self.token = None


def check_not_a_file(directory, option="--output") -> Path:
    """``directory`` as a Path; :class:`UsageProblem` when it exists as something else."""
    directory = Path(directory)
    if directory.exists() and not directory.is_dir():
        raise UsageProblem(f"Invalid value for '{option}': {directory} exists and is not "
                           "a directory")
    return directory


def check_existing(directory, present, *, resume=False, overwrite=False, resumable=False,
                   what="sweep", replace_hint="pass --overwrite to replace them"):
    """Refuse to replace an earlier run's files without ``--overwrite``, and a
    ``--resume`` with nothing to resume (reading only).

    Parameters
    ----------
    present : list of str  Names of the earlier run's files found in ``directory``
    resumable : bool  An unfinished run (a checkpoint, a plan) is there to resume
    """
    if resume and overwrite:
        raise UsageProblem("--resume and --overwrite exclude each other")
    if resume and present and not resumable:
        raise UsageProblem(f"{directory} holds a finished {what} and nothing to resume; "
                           "pass --overwrite to run it again")
    if present and not (overwrite or resume):
        raise UsageProblem(f"{directory} already holds {', '.join(present)}; {replace_hint}")


@contextlib.contextmanager
def claim(directory, *, option="--output", notify=None):
    """Own ``directory`` for one run: create it, prove it writable, lock it; yields the
    :class:`Lock` and releases it at the end (deleting the directory again if this call
    created it and it is still empty).

    Raises :class:`UsageProblem` when it is a file or another run holds it, and
    :class:`~feedload.errors.UsageProblem` naming ``option`` when it cannot be written.
    """
    directory = check_not_a_file(directory, option)
    created = not directory.exists()
    try:
        directory.mkdir(parents=True, exist_ok=True)
        lock = Lock(directory).acquire(notify=notify)
    except OutputError as err:
        if created:
            with contextlib.suppress(OSError):
                directory.rmdir()
        raise UsageProblem(f"Invalid value for '{option}': {err}") from None
    except OSError as err:
        raise UsageProblem(f"Invalid value for '{option}': cannot write into {directory}: "
                           f"{os_reason(err)}") from None
    try:
        yield lock
    finally:
        lock.release()
        if created:
            with contextlib.suppress(OSError):
                directory.rmdir()  # only when empty: a run that wrote nothing leaves nothing
