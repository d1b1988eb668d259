"""Shared fixtures for the physics and CLI tests: configs built as YAML text from the example.

Every test config starts from the packaged example (``naval30.yaml``, read with
``yaml.safe_load``), changes a few fields and goes back through :func:`parse_config`, so that
the tests exercise the same validation and frame construction as a user's file.

Also here: the session's solve cache, shared by the xdist workers; the small mount (the
example with a narrow grid) for the tests of the CLI and the files; the example's full 1 deg
sweep (``example_sweep``); the buckled strip (``strip_changes``, ``strip_guide``); and
``count_solves``, which counts the real solves of a test.
"""

from __future__ import annotations

import contextlib
import copy
import fcntl
import functools
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pytest
import yaml

from feedload.config import example_config_path, parse_config

EXAMPLE_TEXT = example_config_path().read_text(encoding="utf-8")
_EXAMPLE = yaml.safe_load(EXAMPLE_TEXT)


def _plain(value):
    """numpy scalars and arrays as plain Python floats and lists (yaml.safe_dump needs them)."""
    if isinstance(value, np.ndarray):
        return [_plain(v) for v in value.tolist()]
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, np.floating):
        return float(value)
    if isinstance(value, np.integer):
        return int(value)
    return value


def example_data() -> dict:
    """A fresh deep copy of the example configuration as a plain dict."""
    return copy.deepcopy(_EXAMPLE)


def config_text(changes: dict | None = None) -> str:
    """YAML text of the example with ``changes`` = {dotted path: value} applied.

    ``{"guides.lower.pieces": 12}`` sets one field; a dict value replaces the whole node
    (e.g. a pose). Floats are written with ``repr`` precision, so they read back exactly.
    """
    data = example_data()
    for dotted, value in (changes or {}).items():
        *parents, last = dotted.split(".")
        node = data
        for key in parents:
            node = node[key]
        node[last] = _plain(value)
    return yaml.safe_dump(data, sort_keys=False)


def make_config(changes: dict | None = None):
    """Parsed and validated :class:`feedload.config.Config` of :func:`config_text`."""
    return parse_config(config_text(changes))


def pose(position, direction, normal) -> dict:
    """A config pose node."""
    return {"position": _plain(np.asarray(position, dtype=float)),
            "direction": _plain(np.asarray(direction, dtype=float)),
            "normal": _plain(np.asarray(normal, dtype=float))}


@pytest.fixture(scope="session")
def example_text() -> str:
    """The example config's text, as the CLI reads it."""
    return EXAMPLE_TEXT


@pytest.fixture(scope="session")
def build_config():
    """``build_config(changes)`` -> Config (see :func:`config_text`)."""
    return make_config


@pytest.fixture(scope="session")
def build_config_text():
    """``build_config_text(changes)`` -> YAML text (see :func:`config_text`)."""
    return config_text


@pytest.fixture(scope="session")
def make_pose():
    """``make_pose(position, direction, normal)`` -> a config pose node."""
    return pose


def no_traceback(result):
    """A CliRunner result that ended without an exception other than the exit."""
    assert "Traceback" not in result.output
    assert result.exception is None or isinstance(result.exception, SystemExit), (
        repr(result.exception))


def error_lines(result):
    """The click error lines of a CliRunner result."""
    return [line for line in result.output.splitlines() if line.startswith("Error:")]


def invoke(*args):
    """``feedload ARGS`` in process (click's CliRunner), every argument as text."""
    from click.testing import CliRunner

    from feedload.cli.group import main
    return CliRunner().invoke(main, [str(a) for a in args])


def one_error(result, code, *fragments):
    """Exit ``code``, no traceback, exactly one ``Error:`` line holding every fragment."""
    assert result.exit_code == code, result.output
    no_traceback(result)
    (line,) = error_lines(result)
    for fragment in fragments:
        assert fragment in line, line
    return line


def one_line_error(result, *fragments):
    """Exit code 2 (a bad option or config), no traceback, exactly one ``Error:`` line
    holding every fragment."""
    return one_error(result, 2, *fragments)


def no_nan_json(text):
    """json.loads that fails on NaN / Infinity (which json.dumps writes for float NaN)."""
    import json

    def refuse(constant):
        raise AssertionError(f"{constant} in JSON output")
    return json.loads(text, parse_constant=refuse)


#: the session's solve cache, shared by the xdist workers (the controller makes it)
SHARED_CACHE = "feedload_shared_cache"
SHARED_CACHE_KEY = pytest.StashKey[str]()


@pytest.hookimpl(optionalhook=True)
def pytest_configure_node(node):
    """xdist: every worker gets the controller's solve cache directory."""
    node.workerinput[SHARED_CACHE] = os.environ["FEEDLOAD_CACHE_DIR"]


def pytest_configure(config):
    """One solve cache for the whole session, shared by the xdist workers, never the user's:
    fixtures of module or session scope run before the per-test fixture below, so it is set
    here. A worker solves a guide under a lock on its key while the others wait for the
    entry, instead of solving it again (:func:`locked_cached_branches`)."""
    worker = getattr(config, "workerinput", None)
    if worker is not None and SHARED_CACHE in worker:
        directory = worker[SHARED_CACHE]
    else:
        directory = tempfile.mkdtemp(prefix="feedload-test-cache-")
        config.stash[SHARED_CACHE_KEY] = directory
    os.environ["FEEDLOAD_CACHE_DIR"] = directory
    os.environ["FEEDLOAD_NO_CACHE"] = "0"
    if worker is not None or getattr(config.option, "dist", "no") == "no":
        _lock_shared_solves(Path(directory))  # the xdist controller runs no tests
        _write_small_mount(Path(directory))
    config.addinivalue_line(
        "markers", "cold_cache: the test starts from an empty solve cache of its own")
    config.addinivalue_line(
        "markers", "slow: a long comparison (SLSQP oracle, refinement ladder); "
                   "`make test` leaves these out, `make test-all` runs them")


def pytest_unconfigure(config):
    """The controller (or a run without xdist) removes the session's solve cache."""
    directory = config.stash.get(SHARED_CACHE_KEY, None)
    if directory is not None:
        shutil.rmtree(directory, ignore_errors=True)


@contextlib.contextmanager
def file_lock(path: Path):
    """An exclusive lock on ``path`` (fcntl.flock) for the block; released when the block
    ends, by an exception too, or when the process dies."""
    with open(path, "a+b") as handle:
        fcntl.flock(handle.fileno(), fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(handle.fileno(), fcntl.LOCK_UN)


def _lock_shared_solves(shared: Path):
    """Make :func:`feedload.io.cache.cached_branches` take a lock on its key in the shared
    cache, so that one worker solves a guide and the others then read its entry. A test's
    own cache (``cold_cache``) is left as it is; subprocesses solve without the lock."""
    from feedload.io import cache
    from feedload.workflows import slew, sweep

    real = cache.cached_branches
    locks = shared / "locks"
    locks.mkdir(parents=True, exist_ok=True)

    @functools.wraps(real)
    def locked_cached_branches(problem, angles_deg, cache="default", solver=None, **options):
        store = _default_cache() if cache == "default" else cache
        if store is None or store.directory != shared / "branches":
            return real(problem, angles_deg, cache=store, solver=solver, **options)
        key = _branches_key(problem, angles_deg, **options)
        with file_lock(locks / f"{key}.lock"):
            return real(problem, angles_deg, cache=store, solver=solver, **options)

    _default_cache, _branches_key = cache.default_cache, cache.branches_key
    for module in (cache, slew, sweep):
        module.cached_branches = locked_cached_branches


@pytest.fixture(autouse=True)
def solve_cache(request, tmp_path_factory, monkeypatch):
    """Tests share the session's solve cache, so the example's guides are solved once, not in
    every test (the cache is keyed on every input, and its own tests prove it exact). A test
    that counts solves, or must see a cold run, is marked ``cold_cache`` and gets an empty
    cache of its own; subprocesses inherit either through the environment."""
    monkeypatch.setenv("FEEDLOAD_NO_CACHE", "0")  # "0": on; restored after the test
    if request.node.get_closest_marker("cold_cache") is not None:
        monkeypatch.setenv("FEEDLOAD_CACHE_DIR", str(tmp_path_factory.mktemp("solve-cache")))


# ----------------------------------------------------------------------------- the strip
# A buckled strip (tests/solver/test_branches.py and test_folds.py, tests/workflows/
# test_envelope.py, tests/io/test_cache.py): a straight guide of 13 pieces whose end is pushed
# in by 10 %, so that it has two mirror-image minima that fold as the end turns about the
# y axis.
N_PIECES, PIECE = 13, 0.08
LENGTH = (N_PIECES - 1) * PIECE                 # straight length L = 0.96 m
END = [0.0, 0.0, 0.9 * LENGTH]                  # 10 % end shortening: buckled


def strip_changes(end, train=(-40, 40, 1)) -> dict:
    """Config changes of a strip whose end sits at ``end`` [m] and turns about the y axis
    through it as the train angle (grid ``train``: start, stop, step [deg]) moves."""
    return {
        "guides.lower.moves_with": "train",
        "guides.lower.pieces": N_PIECES,
        "guides.lower.piece_length": PIECE,
        "guides.lower.stiffness": {"bend_x": 300.0, "bend_y": 30.0, "twist": 300.0,
                                   "axial": 5.0e5},
        "guides.lower.start": pose([0, 0, 0], [0, 0, 1], [1, 0, 0]),
        "guides.lower.end": pose(end, [0, 0, 1], [1, 0, 0]),
        "mount.train_axis": {"point": end, "direction": [0.0, 1.0, 0.0]},
        # the config's train grid is the search range of `feedload path` (mount.search_range)
        "grid.train": dict(zip(("start", "stop", "step"), train)),
    }


def asymmetric_strip(offset_x=0.03, train=(-40, 40, 2), assembly_train=36.0) -> dict:
    """Config changes of the buckled strip with its end moved off the axis by ``offset_x``
    [m] (tests/workflows/test_envelope.py describes its two bows and their folds)."""
    return {**strip_changes([offset_x, 0.0, 0.9 * LENGTH], train),
            "grid.elevation": {"start": 20, "stop": 40, "step": 10},
            "assembly": {"train": assembly_train, "elevation": 30.0}}


STRIP_CHANGES = strip_changes(END)
STRIP_TEXT = config_text(STRIP_CHANGES)        # upper guide, chain, elevation axis: example's


def strip_guide(changes: dict | None = None):
    """The strip's GuideProblem (the config's lower guide), with ``changes`` to its config."""
    from feedload.mount import problems

    return problems(make_config({**STRIP_CHANGES, **(changes or {})}))["lower"]
SWEEP_DEG = np.arange(-40.0, 41.0, 1.0)


@pytest.fixture
def count_solves(monkeypatch):
    """``count_solves()`` -> a list that fills with the guide of every real solve from then on
    (a solve cache's or a checkpoint's miss), as the workflows call the solver."""
    from feedload.solver import equilibrium

    def start() -> list:
        solved = []
        real = equilibrium.solve_branches

        def counting(problem, *args, **kwargs):
            solved.append(problem.name)
            return real(problem, *args, **kwargs)

        monkeypatch.setattr("feedload.io.cache.solve_branches", counting)
        monkeypatch.setattr("feedload.workflows.sweep.solve_branches", counting)
        return solved

    return start


# ----------------------------------------------------------------------------- the mounts
#: the example with a narrow grid: its search ranges (mount.search_range) are the grid's, so
#: a solve of it takes a second where the example's +-180 deg multi-start takes a minute;
#: for the tests of the CLI and the files, not of the example's physics
SMALL_MOUNT_CHANGES = {"grid.train": {"start": -20.0, "stop": 20.0, "step": 10.0},
                       "grid.elevation": {"start": 0.0, "stop": 30.0, "step": 10.0}}
SMALL_MOUNT_TEXT = config_text(SMALL_MOUNT_CHANGES)
#: the mount of issue 27 (a user's): a 32-piece lower guide, and a 14-piece upper guide with
#: joint stops, pulled taut against its slide stops towards the edge of its reach at
#: 66.06 deg elevation (where the shooting used to stall, near -9.3 and 65.3 deg); its
#: train grid narrowed to -30..30 deg so that the lower guide solves in seconds
ISSUE_27_CHANGES = {
    "guides.lower.pieces": 32,
    "guides.lower.piece_length": 0.06,
    "guides.lower.end": pose([0.10, 0, 1.62], [0, 0, 1], [1, 0, 0]),
    "guides.upper.pieces": 14,
    "guides.upper.piece_length": 0.07,
    "guides.upper.limits": {"bend_x": 25, "bend_y": 25, "twist": 15,
                            "axial": [-0.001, 0.001]},
    "guides.upper.start": pose([0.10, 0, 1.62], [0, 0, 1], [1, 0, 0]),
    "guides.upper.end": pose([-0.15, 0.30, 2.35], [0, -0.6, 0.8], [1, 0, 0]),
    "grid.train": {"start": -30.0, "stop": 30.0, "step": 15.0},
    "grid.elevation": {"start": -10.0, "stop": 80.0, "step": 15.0},
    "assembly": {"train": 30.0, "elevation": 20.0},
}
#: issue 27's mount over elevation 50..60 deg, where its upper guide comes onto its stops
#: (none at 50, more from 57 deg on) and solves in a second
ISSUE_27_STOPS_CHANGES = {**ISSUE_27_CHANGES,
                          "grid.elevation": {"start": 50.0, "stop": 60.0, "step": 2.0},
                          "assembly": {"train": 30.0, "elevation": 52.0}}
#: path of the small mount's config file, in the session's solve cache directory (set by
#: pytest_configure, before the test modules import it)
SMALL_MOUNT_PATH = ""


def _write_small_mount(directory: Path):
    """Write the small mount's config file (atomically: every worker writes the same)."""
    global SMALL_MOUNT_PATH
    path = directory / "small-mount.yaml"
    handle, name = tempfile.mkstemp(dir=directory, suffix=".part")
    with os.fdopen(handle, "w", encoding="utf-8") as stream:
        stream.write(SMALL_MOUNT_TEXT)
    os.replace(name, path)
    SMALL_MOUNT_PATH = str(path)


@pytest.fixture(scope="session")
def small_mount() -> str:
    """Path of the small mount's config file (:data:`SMALL_MOUNT_TEXT`)."""
    return SMALL_MOUNT_PATH


@pytest.fixture(scope="session")
def example_sweep(tmp_path_factory):
    """The example's full 1 deg sweep (``feedload sweep`` of configs' example, 361 x 96
    cells), made once per session (per xdist worker; the shared solve cache solves it once)
    for every test that reads it: (directory, the CLI's result)."""
    from click.testing import CliRunner

    from feedload.cli.group import main

    directory = tmp_path_factory.mktemp("example-sweep") / "out"
    result = CliRunner().invoke(main, ["sweep", str(example_config_path()), "-o",
                                       str(directory), "--quiet"])
    assert result.exit_code == 0, result.output
    return directory, result
