"""The ``feedload`` command line: a module per command over shared options.

Each command body resolves its inputs and outputs and calls the library (:mod:`feedload.workflows`); the group in :mod:`feedload.cli.group` turns errors into one line and an exit code.
"""

from feedload.cli import (
    cache,  # noqa: F401 - registers the command
    path,  # noqa: F401 - registers the command
    plot,  # noqa: F401 - registers the command
    point,  # noqa: F401 - registers the command
    report,  # noqa: F401 - registers the command
    study,  # noqa: F401 - registers the command
    sweep,  # noqa: F401 - registers the command
    validate,  # noqa: F401 - registers the command
)
from feedload.cli.group import main

__all__ = ["main"]
