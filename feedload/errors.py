"""The errors that the user can act on: each is told in one line and ends the command.

The CLI entry point maps every :class:`FeedloadError` to ``Error: <message>`` and its
``exit_code``, and every other ``OSError`` to one line naming its file, exit 1.
"""

from __future__ import annotations

import os
import re


class FeedloadError(Exception):
    """A problem told in one line; the command exits with ``exit_code``."""

    exit_code = 1


class OutputError(FeedloadError):
    """A file or directory could not be written (disk full, read-only, permissions)."""

    exit_code = 1


class UsageProblem(FeedloadError):
    """The command cannot run as given (an output directory in the way, a locked one, a
    directory that holds no readable sweep); exit 2, like a bad option."""

    exit_code = 2


class StudyError(FeedloadError):
    """A study's output directory, backend or plan that cannot be used as given (one line);
    exit 2, like a bad option."""

    exit_code = 2


class ArgumentError(FeedloadError, ValueError):
    """An argument of a public function, or the CLI option that feeds it, outside what it
    accepts (:mod:`feedload.arguments`); exit 2, like a bad option.

    ``field`` names the argument (``'workers'``) or the option (``'--jobs'``); ``message``
    says what is allowed and what was given, the same words whichever door it came
    through. ``str(err)`` is ``f"{field}: {message}"``.
    """

    exit_code = 2

    def __init__(self, field: str, message: str):
        super().__init__(field, message)  # args kept so the error pickles (joblib workers)
        self.field = field
        self.message = message

    def __str__(self) -> str:
        return f"{self.field}: {self.message}" if self.field else self.message


class SolverOptionError(FeedloadError):
    """A solver option (:class:`feedload.solver.options.SolverOptions`) that does not exist, or a
    value outside its range; exit 2, like a bad option."""

    exit_code = 2


def os_reason(err: OSError) -> str:
    """``No space left on device`` rather than ``[Errno 28] No space left on device: '...'``
    (or pyarrow's ``Error writing bytes to file. Detail: [errno 28] ...``)."""
    found = re.search(r"\[errno (\d+)\]", str(err.strerror or err), flags=re.IGNORECASE)
    if found:
        return os.strerror(int(found.group(1)))
    return err.strerror or str(err) or type(err).__name__
