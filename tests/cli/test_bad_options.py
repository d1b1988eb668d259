"""Bad command-line options and outputs: one ``Error:`` line from click, exit 2, nothing
written.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from conftest import (
    invoke,
    one_line_error,
)

from feedload.config import example_config_path

EXAMPLE_PATH = str(example_config_path())


@pytest.mark.parametrize("option, value, hint", [
    ("--train", "10:0:1", "--train"),
    ("--train", "a:b", "--train"),
    ("--elev", "0:10:20", "--elev"),
    ("--train", "0:inf:1", "--train"),
    ("--jobs", "0", "--jobs"),
    ("--jobs", "-2", "--jobs"),
])
def test_bad_options_are_one_line_click_errors(tmp_path, option, value, hint):
    out = tmp_path / "out"
    one_line_error(invoke("sweep", EXAMPLE_PATH, "-o", out, option, value), hint)
    assert not out.exists()


@pytest.mark.parametrize("where", ["a file", "under a file"])
def test_output_that_cannot_be_a_directory_is_a_click_error(tmp_path, where):
    blocker = tmp_path / "somefile"
    blocker.write_text("not a directory\n")
    out = blocker if where == "a file" else blocker / "sub"
    one_line_error(invoke("sweep", EXAMPLE_PATH, "-o", out, "--train", "0:0:1",
                          "--elev", "0:0:1"), "--output")
    assert blocker.read_text() == "not a directory\n"


def _unwritable_directory(tmp_path):
    """An existing directory this process cannot create files in. Root ignores
    permission bits, so as root take /proc (procfs refuses new entries even to root)."""
    if os.geteuid() != 0:
        directory = tmp_path / "read-only"
        directory.mkdir()
        directory.chmod(0o555)
        return directory
    if Path("/proc/self").is_dir():
        return Path("/proc")
    pytest.skip("running as root without /proc: no directory is unwritable")


def test_unwritable_output_directory_is_a_click_error(tmp_path):
    out = _unwritable_directory(tmp_path)
    one_line_error(invoke("sweep", EXAMPLE_PATH, "-o", out, "--train", "0:0:1",
                          "--elev", "0:0:1", "--jobs", 1), "--output")
