"""The one-line notice while numba compiles: printed once on a real compile, never on a warm
cache.
"""

from __future__ import annotations

import contextlib
import subprocess
import sys

from feedload.cli.group import COMPILE_NOTICE


def _plus_one(x):
    return x + 1


def _twice(x):
    return x * 2


def _minus_two(x):
    return x - 2


@contextlib.contextmanager
def fresh_listener():
    """A new compile-notice listener, the CLI's own (registered by earlier commands in this
    process) set aside meanwhile."""
    from numba.core import event

    from feedload.cli import group as cli_group
    registered = cli_group._NOTICE
    if registered is not None:
        event.unregister("numba:compile", registered)
    listener = cli_group._compile_notice_listener()
    event.register("numba:compile", listener)
    try:
        yield
    finally:
        event.unregister("numba:compile", listener)
        if registered is not None:
            event.register("numba:compile", registered)


def test_compile_notice_is_printed_once_on_a_real_compile(capsys):
    # Fresh njit functions compile on their first call (no cache): numba fires
    # 'numba:compile'. For one of a module named feedload.* the notice goes to stderr,
    # once; a second such compile adds nothing; a function of another module prints none.
    from numba import njit

    with fresh_listener():
        _plus_one.__module__ = "not_feedload_probe"
        njit(_plus_one)(1)
        assert COMPILE_NOTICE not in capsys.readouterr().err
        for function in (_twice, _minus_two):
            function.__module__ = "feedload._compile_probe"
            njit(function)(3)
        assert capsys.readouterr().err.count(COMPILE_NOTICE) == 1


def test_no_compile_notice_on_a_warm_cache():
    # Two real processes: the first may compile (and write numba's cache), the second
    # loads every kernel from the cache and must stay silent.
    command = [sys.executable, "-m", "feedload", "point", "--train", "0", "--elev", "0",
               "--json"]
    for _ in range(2):
        done = subprocess.run(command, check=False, capture_output=True, text=True,
                              timeout=900)
        assert done.returncode == 0, done.stderr
    assert COMPILE_NOTICE not in done.stderr


def test_with_json_lines_the_compile_notice_is_a_json_line(capsys):
    # --log-json promises JSON lines only on stderr: the notice of a real compile, which
    # comes from numba's event and not from the command, must be one of them
    import io
    import json

    from numba import njit

    from feedload.cli.progress import Progress

    stream = io.StringIO()
    with fresh_listener(), Progress("sweep", log_json=True, stream=stream):
        _plus_one.__module__ = "feedload._compile_probe_json"
        njit(_plus_one)(1)
    lines = [json.loads(line) for line in stream.getvalue().splitlines()]
    assert {"event": "notice", "command": "sweep", "message": COMPILE_NOTICE} in lines
    assert COMPILE_NOTICE not in capsys.readouterr().err
