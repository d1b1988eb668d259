"""Every public name of ``feedload`` given bad arguments: a FeedloadError in one line that
names the argument, before any solve, and never another exception type.

The table :data:`CASES` holds, per name in ``feedload.__all__``, calls with one bad argument
each and the argument's name the message must hold; :data:`RETURNED` holds the names the
library hands out rather than takes input through (its result records and its errors). A
new export in neither fails :func:`test_every_public_name_has_a_case`.

The CLI gives the same message for the same bad value
(:func:`test_the_cli_and_the_library_say_the_same`): both call :mod:`feedload.arguments`.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd
import pytest
from conftest import SMALL_MOUNT_TEXT, error_lines, invoke, no_traceback

import feedload
from feedload.config import parse_config
from feedload.errors import FeedloadError

NAN, INF = float("nan"), float("inf")

#: names the library returns (results) or raises (errors): no argument of a user's to check
RETURNED = {
    "PointResult": "result of solve_point", "Status": "outcome of a solve",
    "MountLoads": "result of mount_loads", "TensionResult": "result of the capstan march",
    "SweepResult": "result of run_sweep", "GuideSolution": "a minimum the solver found",
    "GuideBranches": "result of solve_branches", "Fold": "a fold the solver located",
    "FeedloadError": "the errors' base class", "ConfigError": "a config error",
    "ArgumentError": "an argument error", "SweepData": "result of read_sweep",
}

def case(function_name, argument, *args, marks=(), **kwargs):
    """One call of ``feedload.<function_name>``; its message must name ``argument``. ``args`` may hold
    ``CONFIG``, ``PROBLEM`` or ``PLAN``: the small mount's, made once. For a record
    (GuideProblem, Config) the first argument is a good one and ``kwargs`` its changes."""
    return pytest.param(function_name, argument, args, kwargs, marks=marks,
                        id=f"{function_name}-{argument}")


CONFIG, PROBLEM, PLAN, SWEEP = "<config>", "<problem>", "<plan>", "<sweep>"
TRAJECTORY = pd.DataFrame({"time_s": [0.0, 1.0, 0.5], "train_deg": [0.0, 1.0, 2.0],
                           "elevation_deg": [0.0, 0.0, 0.0]})

CASES = [
    # configuration (helper config's)
    case("load_config", "missing.yaml", "/nonexistent/missing.yaml"),
    case("parse_config", "pieces", SMALL_MOUNT_TEXT.replace("pieces: 25", "pieces: 2", 1)),
    case("Config", "load_model", CONFIG, load_model="bogus"),
    case("GridAxis", "stop", 0.0, -5.0, 1.0),
    case("GridAxis", "step", 0.0, 5.0, 0.0),
    case("GridAxis", "start", NAN, 5.0, 1.0),
    case("GridAxis", "step", 0.0, 5.0, "1"),
    # one direction
    case("solve_direction", "train_deg", CONFIG, NAN, 0.0),
    case("solve_direction", "elevation_deg", CONFIG, 0.0, INF),
    case("solve_direction", "train_deg", CONFIG, "45", 0.0),
    case("solve_direction", "train_deg", CONFIG, 1e300, 0.0),
    case("solve_direction", "config", {"chain": {}}, 0.0, 0.0),
    case("solve_direction", "workers", CONFIG, 0.0, 0.0, workers=0),
    case("solve_direction", "workers", CONFIG, 0.0, 0.0, workers=-5),
    case("solve_direction", "workers", CONFIG, 0.0, 0.0, workers="x"),
    case("solve_direction", "progress", CONFIG, 0.0, 0.0, progress=5),
    case("solve_guide_at", "name", CONFIG, "middle", 0.0),
    case("solve_guide_at", "angle_deg", CONFIG, "lower", NAN),
    case("solve_guide_at", "workers", CONFIG, "upper", 0.0, workers=1.5),
    case("solve_point", "elevation_deg", CONFIG, 0.0, NAN),
    case("solve_point", "model", CONFIG, 0.0, 0.0, model="paperr"),
    case("solve_point", "workers", CONFIG, 0.0, 0.0, workers=True),
    case("solve_point", "solved", CONFIG, 0.0, 0.0, solved="x"),
    case("solve_point", "config", None, 0.0, 0.0),
    case("evaluate_direction", "train_deg", CONFIG, -INF, 0.0),
    case("evaluate_direction", "model", CONFIG, 0.0, 0.0, model=3),
    # the mount's loads
    case("mount_loads", "models", CONFIG, "bogus", 0.0, {"lower": True, "upper": True}),
    case("mount_loads", "models", CONFIG, [], 0.0, {"lower": True, "upper": True}),
    case("mount_loads", "models", CONFIG, ["paper", "paper"], 0.0,
         {"lower": True, "upper": True}),
    case("mount_loads", "load_N", CONFIG, "paper", 0.0, {"lower": True, "upper": True}),
    case("mount_loads", "centres", CONFIG, "both", 0.0, {"lower": True, "upper": True},
         load_N={"lower": 1.0, "upper": 2.0}),
    case("mount_loads", "centres['upper']", CONFIG, "capstan", 0.0,
         {"lower": True, "upper": True},
         centres={"lower": np.zeros((5, 3)), "upper": np.zeros(3)}),
    case("mount_loads", "ok", CONFIG, "paper", 0.0, {"lower": True},
         load_N={"lower": 1.0, "upper": 2.0}),
    case("mount_loads", "train_deg", CONFIG, "paper", NAN, {"lower": True, "upper": True},
         load_N={"lower": 1.0, "upper": 2.0}),
    case("mount_loads", "config", "naval30.yaml", "paper", 0.0,
         {"lower": True, "upper": True}, load_N={"lower": 1.0, "upper": 2.0}),
    case("mount_loads", "shape", CONFIG, "paper", 0.0, {"lower": True, "upper": True},
         load_N={"lower": 1.0, "upper": 2.0}, shape="3x4"),
    # the sweep
    case("run_sweep", "train", CONFIG, train=(-90, 90)),
    case("run_sweep", "train", CONFIG, train="a:b:c"),
    case("run_sweep", "train", CONFIG, train=5),
    case("run_sweep", "train", CONFIG, train=(0, NAN, 1)),
    case("run_sweep", "train", CONFIG, train=(90, -90, 5)),
    case("run_sweep", "elevation", CONFIG, elevation=(0, 10, 0)),
    # 100,000 x 201 cells, each axis within its limit: more than a load map may hold
    case("run_sweep", "train, elevation", CONFIG, train=(0, 99.999, 0.001),
         elevation=(0, 200, 1)),
    case("run_sweep", "model", CONFIG, model="both!"),
    case("run_sweep", "workers", CONFIG, workers=0),
    case("run_sweep", "progress", CONFIG, progress="bar"),
    case("run_sweep", "with_folds", CONFIG, with_folds="yes"),
    case("run_sweep", "seed", CONFIG, train=(0, 0, 1), elevation=(0, 0, 1),
         options={"seed": 1}),
    case("run_sweep", "options", CONFIG, train=(0, 0, 1), elevation=(0, 0, 1), options=5),
    case("run_sweep", "config", "configs/naval30.yaml"),
    # sizes that would fill the memory (the adversarial review of issue 28)
    case("slew", "steps", [0.0, 10.0], 20.0, 10**9),
    case("SolverOptions", "seeds", seeds=10**12),
    case("SolverOptions", "coarse_joints", coarse_joints=(6, 10**9)),
    case("run_path", "points", CONFIG, pd.DataFrame({"train_deg": np.zeros(100_001),
                                                     "elevation_deg": np.zeros(100_001)})),
    # forms the review found unchecked
    case("solve_point", "solved['lower']", CONFIG, 0.0, 0.0,
         solved={"lower": None, "upper": None}),
    case("run_sweep", "checkpoint", CONFIG, checkpoint="/some/dir"),
    case("run_path", "points", CONFIG,
         pd.DataFrame([[0.0, 0.0, 0.0]], columns=["train_deg", "train_deg", "elevation_deg"])),
    case("mount_loads", "load_N['lower']", CONFIG, "paper", np.zeros(3),
         {"lower": np.ones(3, bool), "upper": np.ones(3, bool)},
         load_N={"lower": np.zeros(2), "upper": np.zeros(3)}),
    case("mount_loads", "ok['lower']", CONFIG, "paper", 0.0, {"lower": "yes", "upper": True},
         load_N={"lower": 1.0, "upper": 2.0}),
    case("mount_loads", "load_N['lower']", CONFIG, "paper", 0.0,
         {"lower": True, "upper": True}, load_N={"lower": NAN, "upper": 2.0}),
    case("mount_loads", "centres['lower']", CONFIG, "capstan", 0.0,
         {"lower": True, "upper": True},
         centres={"lower": np.zeros((1, 3)), "upper": np.zeros((5, 3))}),
    case("load_config", "load_config takes a file path", 1),
    # a sweep directory
    case("write_sweep", "extra", "out", SWEEP, extra={"../escaped.txt": print}),
    case("write_sweep", "directory", None, None),
    case("write_sweep", "result", "out", {"loadmap": None}),
    case("read_sweep", "directory", 5),
    case("read_sweep", "not found", "/nonexistent/sweep"),
    # the solver's options through every door
    case("solve_point", "seed", CONFIG, 0.0, 0.0, options={"seed": 1}),
    case("solve_guide_at", "options", CONFIG, "lower", 0.0, options="fast"),
    case("evaluate_direction", "seeds", CONFIG, 0.0, 0.0, options={"seeds": 0}),
    case("run_path", "options", CONFIG, TRAJECTORY.iloc[:2], options=3),
    # a slew
    case("run_path", "points", CONFIG, TRAJECTORY),
    case("run_path", "points", CONFIG, [(0.0, 0.0), (1.0, 0.0)]),
    case("run_path", "points", CONFIG, pd.DataFrame({"train_deg": [0.0, 1.0]})),
    case("run_path", "points", CONFIG, pd.DataFrame({"train_deg": [0.0, NAN],
                                                     "elev_deg": [0.0, 0.0]})),
    case("run_path", "points", CONFIG, pd.DataFrame({"train_deg": [0.0], "elev_deg": [0.0],
                                                     "elevation_deg": [0.0]})),
    case("run_path", "model", CONFIG, TRAJECTORY.iloc[:2], model="capstn"),
    case("run_path", "workers", CONFIG, TRAJECTORY.iloc[:2], workers=0),
    case("run_path", "progress", CONFIG, TRAJECTORY.iloc[:2], progress=[]),
    case("slew", "waypoints_train", [0.0, NAN], 0.0, 5),
    case("slew", "waypoints_train", "0:90", 0.0, 5),
    case("slew", "waypoints_elevation", [0.0, 1.0, 2.0], [0.0, 1.0], 5),
    case("slew", "steps", 0.0, [0.0, 10.0], 1),
    case("slew", "steps", 0.0, [0.0, 10.0], 2.5),
    # studies
    case("plan_study", "varies", CONFIG, 5),
    case("plan_study", "sample", CONFIG, ["chain.speed=3:4:1"], sample=0),
    case("plan_study", "seed", CONFIG, ["chain.speed=3:4:1"], seed=1),
    case("plan_study", "train", CONFIG, ["chain.speed=3:4:1"], train="0:1"),
    case("plan_study", "model", CONFIG, ["chain.speed=3:4:1"], model="x"),
    case("plan_study", "config", "x.yaml", ["chain.speed=3:4:1"]),
    case("plan_study", "--vary", CONFIG, ["chain.sped=3"]),
    case("run_study", "plan", "plan", "out"),
    case("run_study", "out", PLAN, 5),
    case("run_study", "backend", PLAN, "out", backend="spark"),
    case("run_study", "unit", PLAN, "out", unit="cell"),
    case("run_study", "workers", PLAN, "out", workers=0),
    case("run_study", "resume", PLAN, "out", resume=True, overwrite=True),
    case("run_study", "echo", PLAN, "out", echo="print"),
    case("run_study", "progress", PLAN, "out", progress=1),
    # the solver
    case("solve_branches", "problem", "lower", [0.0]),
    case("solve_branches", "angles_deg", PROBLEM, [0.0, NAN]),
    case("solve_branches", "angles_deg", PROBLEM, []),
    case("solve_branches", "workers", PROBLEM, [0.0], workers=0),
    case("solve_branches", "progress", PROBLEM, [0.0], progress=2),
    case("solve_branches", "folds", PROBLEM, [0.0], folds=None),
    case("solve_branches", "search_range_deg", PROBLEM, [0.0], search_range_deg=(10, 0)),
    case("solve_branches", "seed", PROBLEM, [0.0], seed=48),
    case("solve_branches", "options", PROBLEM, [0.0], options="fast"),
    case("GuideProblem", "n_pieces", PROBLEM, n_pieces=1),
    case("GuideProblem", "piece_length", PROBLEM, piece_length=-0.1),
    case("GuideProblem", "stiffness", PROBLEM, stiffness=[1.0, 1.0, 1.0]),
    case("GuideProblem", "stiffness", PROBLEM, stiffness=[1.0, 0.0, 1.0, 1.0]),
    case("GuideProblem", "lower", PROBLEM, lower=[1.0, 0, 0, 0], upper=[0.0, 0, 0, 0]),
    case("GuideProblem", "start_R", PROBLEM, start_R=np.full((3, 3), NAN)),
    case("GuideProblem", "axis_direction", PROBLEM, axis_direction=[0.0, 0.0, 0.0]),
    case("GuideProblem", "name", PROBLEM, name=7),
    case("SolverOptions", "seed", seed=48),
    case("SolverOptions", "seeds", seeds=0),
    case("SolverOptions", "coarse_joints", coarse_joints="6,12"),
    case("SolverOptions", "positional", *range(17)),
]


@pytest.fixture(scope="module")
def made():
    """The small mount's config, its lower guide's problem, a study plan of it and a sweep
    result of it (empty tables: write_sweep refuses a bad ``extra`` before writing any)."""
    from feedload.mount import problems
    config = parse_config(SMALL_MOUNT_TEXT)
    plan = feedload.plan_study(config, ["chain.speed=3"], train=(0, 0, 1), elevation=(0, 0, 1))
    sweep = feedload.SweepResult(models=("paper",), loadmap=pd.DataFrame(), guides={},
                                 attitudes=pd.DataFrame(), summary={}, config=config)
    return {CONFIG: config, PROBLEM: problems(config)["lower"], PLAN: plan, SWEEP: sweep}


@pytest.fixture(autouse=True)
def no_solve(monkeypatch):
    """A solve that starts fails the test: bad arguments are refused before any."""
    from feedload.solver import equilibrium

    def refuse(*args, **kwargs):
        raise AssertionError("a solve started: the bad argument was not refused first")
    monkeypatch.setattr(equilibrium, "multi_start", refuse)


def call(name, args, kwargs, made):
    args = [made.get(a, a) if isinstance(a, str) else a for a in args]
    function = getattr(feedload, name)
    if name in ("GuideProblem", "Config"):  # a good record with one field made bad
        return dataclasses.replace(args[0], **kwargs)
    return function(*args, **kwargs)


@pytest.mark.parametrize("name, argument, args, kwargs", CASES)
def test_a_bad_argument_is_one_line_naming_it(name, argument, args, kwargs, made):
    with pytest.raises(Exception) as caught:
        call(name, args, kwargs, made)
    err = caught.value
    assert isinstance(err, FeedloadError), f"{type(err).__name__}: {err}"
    text = str(err)
    assert "\n" not in text and text.strip() == text and text, repr(text)
    assert argument in text, text


def test_every_public_name_has_a_case():
    callables = {name for name in feedload.__all__ if callable(getattr(feedload, name))}
    covered = {param.values[0] for param in CASES}
    assert not covered & set(RETURNED), "a name both checked and called a result"
    assert callables - set(RETURNED) == covered, (
        f"without a case: {sorted(callables - set(RETURNED) - covered)}; "
        f"not public: {sorted(covered - callables)}")


def test_good_argument_forms_are_taken_alike(made):
    """A grid override as a GridAxis, a tuple or the CLI's text is one grid; a scalar cell
    of mount_loads is the one cell of an array of cells (a slew of one point)."""
    from feedload.arguments import grid_axis
    axis = feedload.GridAxis(-90.0, 90.0, 5.0)
    assert grid_axis((-90, 90, 5), "train") == axis == grid_axis("-90:90:5", "train")
    assert grid_axis([-90.0, 90.0, 5.0], "train").count == 37  # 180 / 5 + 1 inclusive
    config = made[CONFIG]
    # a belt on a straight horizontal lower guide and a straight upper one, as
    # tests/test_mount.py's hand march: here only the two forms are compared
    lower = np.arange(5)[:, None] * 0.3 * np.array([1.0, 0.0, 0.0])
    upper = np.arange(4)[:, None] * 0.25 * np.array([0.0, 0.0, 1.0])
    one = feedload.mount_loads(config, "both", 30.0, {"lower": True, "upper": True},
                               load_N={"lower": 10.0, "upper": 5.0},
                               centres={"lower": lower, "upper": upper})
    many = feedload.mount_loads(config, ("paper", "capstan"), np.array([30.0]),
                                {"lower": np.array([True]), "upper": np.array([True])},
                                load_N={"lower": np.array([10.0]), "upper": np.array([5.0])},
                                centres={"lower": lower[None], "upper": upper[None]})
    assert one.models == many.models == ("paper", "capstan")
    assert np.shape(one.tension_N) == ()
    assert float(one.paper_total_load_N) == 15.0  # 10 + 5 N, the paper sum (model section 5)
    assert float(one.tension_N) == pytest.approx(float(many.tension_N[0]), rel=1e-15)


def test_a_trajectory_takes_elev_deg_for_elevation_deg():
    from feedload.arguments import check_trajectory
    table = pd.DataFrame({"time_s": ["0", "1"], "train_deg": ["0", "5"], "elev_deg": ["10", "20"]})
    checked = check_trajectory(table)
    assert list(checked.columns) == ["time_s", "train_deg", "elevation_deg"]
    assert checked["elevation_deg"].tolist() == [10.0, 20.0]


def _cli_line(result):
    assert result.exit_code == 2, result.output
    no_traceback(result)
    (line,) = error_lines(result)
    return line


def _api_message(function, *args, **kwargs):
    with pytest.raises(FeedloadError) as caught:
        function(*args, **kwargs)
    return caught.value.message


@pytest.mark.parametrize("what", ["jobs", "nan train", "grid", "model", "steps", "sample",
                                  "trajectory"])
def test_the_cli_and_the_library_say_the_same(what, made, small_mount, tmp_path):
    """The same bad value through the CLI's option and the library's argument: the same
    message after the name (``--jobs: ...`` and ``workers: ...``)."""
    config = made[CONFIG]
    out = tmp_path / "out"
    if what == "jobs":
        cli = invoke("sweep", small_mount, "-o", out, "--jobs", "0")
        api = _api_message(feedload.run_sweep, config, workers=0)
        option = "--jobs"
    elif what == "nan train":
        cli = invoke("point", small_mount, "--train", "nan", "--elev", "0")
        api = _api_message(feedload.solve_point, config, NAN, 0.0)
        option = "--train"
    elif what == "grid":
        cli = invoke("sweep", small_mount, "-o", out, "--train", "10:0:1")
        api = _api_message(feedload.run_sweep, config, train=(10, 0, 1))
        assert api == _api_message(feedload.run_sweep, config, train="10:0:1")
        option = "--train"
    elif what == "model":
        cli = invoke("point", small_mount, "--train", "0", "--elev", "0", "--model", "bogus")
        api = _api_message(feedload.solve_point, config, 0.0, 0.0, model="bogus")
        option = "--model"
    elif what == "steps":
        cli = invoke("path", small_mount, "--train", "0", "--elev", "0:10", "--steps", "1")
        api = _api_message(feedload.slew, 0.0, [0.0, 10.0], 1)
        option = "--steps"
    elif what == "sample":
        cli = invoke("study", small_mount, "--vary", "chain.speed=3:4:1", "--sample", "0",
                     "-o", out)
        api = _api_message(feedload.plan_study, config, ["chain.speed=3:4:1"], sample=0)
        option = "--sample"
    else:
        path = tmp_path / "backwards.csv"
        TRAJECTORY.to_csv(path, index=False)
        cli = invoke("path", small_mount, "--trajectory", path, "-o", tmp_path / "p.parquet")
        api = _api_message(feedload.run_path, config, TRAJECTORY)
        option = "--trajectory"
    line = _cli_line(cli)
    assert option in line and line.endswith(api), (line, api)
    assert not out.exists()
