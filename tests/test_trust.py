"""Outputs that tell the truth (issue 12): both load models shown, folds that only release
energy, failed points that say why, bad input refused in one line before any solve.

Commands run in-process through click's CliRunner, whose result keeps stdout and stderr
apart. Where a test compares numbers, the reference is an independent run (another
command, or the library called directly) and the tolerance is given with its reason.
"""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner
from conftest import STRIP_TEXT, SWEEP_DEG, config_text, error_lines, no_traceback

from feedload.cli.group import COMPILE_NOTICE, main
from feedload.config import example_config_path, parse_config
from feedload.mount import problems, search_range
from feedload.solver import kernels
from feedload.solver.equilibrium import FOLD_RESOLUTION_DEG, solve_branches
from feedload.workflows.slew import TrajectoryError, check_trajectory

EXAMPLE_PATH = str(example_config_path())
EXAMPLE = parse_config(example_config_path().read_text())
SMALL_GRID = ("--train", "-20:20:10", "--elev", "0:20:10")   # the grid
NAN_WORD = re.compile(r"\bnan\b", re.IGNORECASE)


def invoke(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def no_nan_json(text):
    """json.loads that fails on NaN / Infinity (which json.dumps writes for float NaN)."""
    def refuse(constant):
        raise AssertionError(f"{constant} in JSON output")
    return json.loads(text, parse_constant=refuse)


# ----------------------------------------------------------------------------- item 4


@pytest.fixture(scope="module")
def model_sweeps(tmp_path_factory):
    """The issue's grid swept three times: --model paper, capstan and both."""
    out = {}
    for model in ("paper", "capstan", "both"):
        directory = tmp_path_factory.mktemp(model) / "out"
        result = invoke("sweep", EXAMPLE_PATH, *SMALL_GRID, "--model", model, "-o", directory,
                        "--quiet", "--plots")
        assert result.exit_code == 0, result.output
        no_traceback(result)
        out[model] = (directory, result.stdout)
    return out


def test_both_models_show_each_models_extremes(model_sweeps):
    # Reference: the separate --model paper and --model capstan runs of the same grid (the
    # same solve: the results do not depend on the model, so the extremes agree exactly,
    # up to the 4 decimals printed).
    both_dir, both_out = model_sweeps["both"]
    summary = no_nan_json((both_dir / "summary.json").read_text())
    for model in ("paper", "capstan"):
        alone = no_nan_json((model_sweeps[model][0] / "summary.json").read_text())
        for key in ("max", "min"):
            expected = alone[f"{key}_total_load"]
            got = summary["load_extremes"][model][key]
            assert got["load_N"] == pytest.approx(expected["load_N"], rel=1e-12)
            assert (got["train_deg"], got["elevation_deg"]) == (
                expected["train_deg"], expected["elevation_deg"])
            line = (f"lowest-branch {key} total load ({model}; not the design value): "
                    f"{expected['load_N']:.4f} N at train "
                    f"{expected['train_deg']:g} deg, elevation {expected['elevation_deg']:g} deg")
            assert line in both_out
    # the capstan tension is more than twice the paper load here (1019.90 vs 410.76 N)
    assert summary["load_extremes"]["capstan"]["max"]["load_N"] > \
        2 * summary["load_extremes"]["paper"]["max"]["load_N"]


def test_both_models_in_the_report_and_the_load_map(model_sweeps):
    from PIL import Image

    both_dir, _ = model_sweeps["both"]
    html = (both_dir / "report.html").read_text()
    for model in ("paper", "capstan"):
        extreme = no_nan_json((model_sweeps[model][0] / "summary.json").read_text())
        # the design value in bold, the lowest-branch maximum beside it
        assert f"<b>{extreme['design_load']['load_N']:.4f} N</b>" in html
        assert f"{extreme['max_total_load']['load_N']:.4f} N at train" in html
    assert "paper model: lower load + upper load" in html
    assert "capstan model: belt tension at the automat" in html
    # one panel per model: the picture is twice as tall as a one-model map
    single = Image.open(model_sweeps["paper"][0] / "plots" / "loadmap.png").size
    double = Image.open(both_dir / "plots" / "loadmap.png").size
    assert double[0] == single[0] and double[1] == 2 * single[1]


def test_both_models_in_the_study_lines(tmp_path, model_sweeps):
    # Reference: the sweep of the same grid and config (chain.speed is the example's 3.5).
    result = invoke("study", EXAMPLE_PATH, "--vary", "chain.speed=3.5", *SMALL_GRID,
                    "--model", "both", "-o", tmp_path / "s", "--jobs", 1)
    assert result.exit_code == 0, result.output
    no_traceback(result)
    line = next(x for x in result.stdout.splitlines() if x.strip().startswith("ran "))
    for model in ("paper", "capstan"):
        extreme = no_nan_json((model_sweeps[model][0] / "summary.json").read_text())
        assert f"({model}) {extreme['max_total_load']['load_N']:.2f} N" in line


# ----------------------------------------------------------------------------- item 5


def _fold_mounts():
    strip = problems(parse_config(STRIP_TEXT))["lower"]
    example = problems(EXAMPLE)
    return {
        "strip": (strip, SWEEP_DEG, None),
        # the case: the upper guide from 80 to 120 deg, searched from -10 deg
        "example-upper": (example["upper"], np.arange(80.0, 121.0, 10.0),
                          search_range(EXAMPLE, "upper")),
        "example-lower": (example["lower"], np.arange(-180.0, 181.0, 10.0), None),
    }


@pytest.mark.parametrize("mount", ["strip", "example-upper", "example-lower"])
def test_every_fold_releases_energy_at_one_angle(mount):
    # Reference: a snap is a descent in energy with the end held still, so the minimum
    # landed on holds no more energy than the fold shape had at that same angle. The
    # landing must hold the end pose at the landing angle (fold + FOLD_RESOLUTION_DEG in
    # the direction of motion) to 1e-9 m / rad (the model's (docs/model.md section 4) definition of a solution) and be
    # a minimum; its energy is recomputed here from its joints, 1/2 sum k q^2, to 1e-12
    # relative (round-off of a sum of ~100 terms). A walk that stalls without a snap is no
    # fold: it must say so and claim no landing and no release.
    problem, angles, searched = _fold_mounts()[mount]
    found = solve_branches(problem, angles, search_range_deg=searched, workers=2)
    real = [fold for fold in found.folds if not fold.stalled]
    if mount != "example-upper":
        assert real, "these mounts have folds (test_branches)"
    for fold in found.folds:
        if fold.stalled:
            assert fold.joints_after is None and fold.lands_on_branch_id is None
            assert "not a fold" in fold.message
            continue
        assert fold.joints_after is not None, fold.message
        landing = np.radians(fold.angle_deg + fold.direction * FOLD_RESOLUTION_DEG)
        target_R, target_r = problem.targets([landing])
        row = np.empty(kernels.CERT_SIZE)
        # the end-pose errors depend on the joints only (the wrench enters stationarity)
        kernels.certify_one(problem.chain, fold.joints_after, np.zeros(6), target_R[0],
                             target_r[0], row)
        cert = kernels.Certificate.from_row(row)
        assert cert.holds_pose(1e-9), (fold, cert)
        energy = 0.5 * float(np.sum(problem.stiffness * fold.joints_after**2))
        assert fold.energy_after_J == pytest.approx(energy, rel=1e-12)
        assert fold.energy_after_J <= fold.energy_before_J, fold
        assert fold.energy_released_J >= 0.0


def test_sweep_never_prints_a_negative_release(tmp_path):
    # the command: before the fix it printed "releases -0.01864 J" four times
    result = invoke("sweep", EXAMPLE_PATH, "--train", "0:0:1", "--elev", "80:120:10", "-o",
                    tmp_path / "f", "--quiet")
    no_traceback(result)
    assert "releases -" not in result.stdout
    for line in result.stdout.splitlines():
        match = re.search(r"releases (\S+) J", line)
        if match:
            assert float(match.group(1)) >= 0.0, line
    # the override reaches past the config's grid.elevation (-10..85): one warning line
    warnings = [x for x in result.stderr.splitlines() if x.startswith("warning:")]
    assert len(warnings) == 1 and "grid.elevation" in warnings[0] and "-10..85" in warnings[0]


def test_grid_override_inside_the_grid_gives_no_warning(model_sweeps):
    directory, _ = model_sweeps["paper"]
    result = invoke("sweep", EXAMPLE_PATH, *SMALL_GRID, "-o", directory, "--overwrite",
                    "--quiet")
    assert result.exit_code == 0, result.output
    assert "warning" not in result.stderr


# ----------------------------------------------------------------------------- item 6


@pytest.fixture(scope="module")
def failing_sweep(tmp_path_factory):
    """A sweep where the upper guide fails at 150 and 300 deg and solves at 0 deg."""
    directory = tmp_path_factory.mktemp("failing") / "out"
    result = invoke("sweep", EXAMPLE_PATH, "--train", "0:0:1", "--elev", "0:300:150",
                    "--model", "both", "-o", directory, "--quiet")
    assert result.exit_code == 1, result.output   # failed cells
    no_traceback(result)
    return directory, result


def _assert_no_nan_load(result):
    no_traceback(result)
    for stream in (result.stdout, result.stderr):
        assert not NAN_WORD.search(stream), stream


def test_no_command_prints_a_nan_load(failing_sweep, tmp_path):
    directory, sweep_result = failing_sweep
    _assert_no_nan_load(sweep_result)
    assert "failed cells: 2" in sweep_result.stdout
    assert "unreachable" in sweep_result.stdout          # the failed point says why
    no_nan_json((directory / "summary.json").read_text())
    runs = {
        "point": invoke("point", "--train", 0, "--elev", 300, "--model", "both"),
        "point --json": invoke("point", "--train", 0, "--elev", 300, "--model", "both",
                               "--json"),
        "path": invoke("path", "--train", 0, "--elev", "0:300", "--steps", 3, "--model",
                       "both", "-o", tmp_path / "p.parquet"),
        "plot": invoke("plot", directory, "--at", "0,300"),
        "report": invoke("report", directory),
        # 300 deg is out of reach, which the study refuses up front: 0 and 150 deg only
        "study": invoke("study", EXAMPLE_PATH, "--vary", "chain.speed=3.5", "--train",
                        "0:0:1", "--elev", "0:150:150", "--model", "both", "-o",
                        tmp_path / "s", "--jobs", 1),
    }
    for name, result in runs.items():
        _assert_no_nan_load(result)
        # something failed, and the exit code says so; the report itself was written whole
        assert result.exit_code == (0 if name == "report" else 1), (name, result.output)
    point = no_nan_json(runs["point --json"].stdout)
    assert point["ok"] is False and point["total_load_N"] is None
    assert "unreachable" in point["upper"]["message"]
    assert "upper guide FAILED: unreachable" in runs["point"].stdout
    assert "not available: a guide failed" in runs["point"].stdout
    # the path fails from 150 deg on (no minimum is followed there), each row with why: at
    # 300 deg the reason a point gives on its own (out of reach), not the stall before it
    assert "failed points: 2" in runs["path"].stdout
    assert runs["path"].stdout.count("elevation 300 deg: upper: ") == 1
    assert "elevation 300 deg: upper: unreachable: the end is" in runs["path"].stdout
    assert "upper guide failed: unreachable" in runs["plot"].stdout
    assert "failed cells 1" in runs["study"].stdout
    html = (directory / "report.html").read_text()
    assert not NAN_WORD.search(html)
    assert "unreachable" in html


def test_plot_at_outside_the_grid_warns_and_gives_the_reason(failing_sweep):
    directory, _ = failing_sweep
    result = invoke("plot", directory, "--at", "500,300")
    assert result.exit_code == 1, result.output
    no_traceback(result)
    warnings = [x for x in result.stderr.splitlines() if x.startswith("warning:")]
    assert len(warnings) == 2     # train 500 outside -180..180, elevation 300 outside -10..85
    assert "grid.train" in warnings[0] and "grid.elevation" in warnings[1]
    (reason,) = [x for x in result.stdout.splitlines() if "guide failed" in x]
    assert reason.startswith("attitude at train 500 deg, elevation 300 deg: upper guide "
                             "failed: unreachable")


def test_point_outside_the_grid_warns():
    result = invoke("point", "--train", 190, "--elev", 20)
    no_traceback(result)
    (warning,) = [x for x in result.stderr.splitlines() if x.startswith("warning:")]
    assert "train 190 deg" in warning and "grid.train (-180..180 deg)" in warning


# ----------------------------------------------------------------------------- item 7


@pytest.fixture()
def swapped(tmp_path):
    """The example with the guides' axes swapped: lower on elevation, upper on train."""
    path = tmp_path / "swapped.yaml"
    path.write_text(config_text({"guides.lower.moves_with": "elevation",
                                 "guides.upper.moves_with": "train"}))
    return path


@pytest.mark.parametrize("command", ["point", "sweep", "path", "study"])
def test_capstan_with_swapped_axes_is_refused_before_solving(swapped, command, tmp_path):
    # Reference: docs/model.md section 6: the belt runs from the ship (lower guide, train) into
    # the turret (upper guide, elevation); the other way round the march has no meaning.
    args = {"point": ["point", "--config", swapped, "--train", 1, "--elev", 2],
            "sweep": ["sweep", swapped, "-o", tmp_path / "o"],
            "path": ["path", "--config", swapped, "--train", "0:10", "--elev", 5, "-o",
                     tmp_path / "o.parquet"],
            "study": ["study", swapped, "--vary", "chain.speed=3.5", "-o", tmp_path / "o"],
            }[command]
    for model in ("capstan", "both"):
        result = invoke(*args, "--model", model)
        assert result.exit_code == 2, result.output
        no_traceback(result)
        (line,) = error_lines(result)
        assert "guides.lower.moves_with" in line and "train" in line, line
        assert not (tmp_path / "o").exists() and not (tmp_path / "o.parquet").exists()


def test_capstan_config_with_swapped_axes_is_invalid(tmp_path):
    path = tmp_path / "swapped-capstan.yaml"
    path.write_text(config_text({"guides.lower.moves_with": "elevation",
                                 "guides.upper.moves_with": "train",
                                 "load_model": "capstan"}))
    result = invoke("validate", path)
    assert result.exit_code == 2, result.output
    (line,) = error_lines(result)
    assert "guides.lower.moves_with" in line


def test_validate_says_capstan_is_not_available_with_swapped_axes(swapped):
    result = invoke("validate", swapped)
    no_traceback(result)
    assert f"config {swapped}: valid" in result.stdout
    assert "capstan load model (--model capstan/both): not available: " \
        "guides.lower.moves_with" in result.stdout


# ----------------------------------------------------------------------------- item 3


def _plus_one(x):
    return x + 1


def _twice(x):
    return x * 2


def _minus_two(x):
    return x - 2


def test_compile_notice_is_printed_once_on_a_real_compile(capsys):
    # Fresh njit functions compile on their first call (no cache): numba fires
    # 'numba:compile'. For one of a module named feedload.* the notice goes to stderr,
    # once; a second such compile adds nothing; a function of another module prints none.
    from numba import njit
    from numba.core import event

    from feedload.cli import group as cli_group

    # the CLI's own listener (registered by earlier commands in this process) is set aside
    registered = cli_group._NOTICE
    if registered is not None:
        event.unregister("numba:compile", registered)
    listener = cli_group._compile_notice_listener()
    event.register("numba:compile", listener)
    try:
        _plus_one.__module__ = "not_feedload_probe"
        njit(_plus_one)(1)
        assert COMPILE_NOTICE not in capsys.readouterr().err
        for function in (_twice, _minus_two):
            function.__module__ = "feedload._compile_probe"
            njit(function)(3)
        assert capsys.readouterr().err.count(COMPILE_NOTICE) == 1
    finally:
        event.unregister("numba:compile", listener)
        if registered is not None:
            event.register("numba:compile", registered)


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


# ----------------------------------------------------------------------------- item 13


def test_jobs_above_the_cores_is_capped_with_a_notice(tmp_path):
    from feedload.solver.options import available_cores
    cores = available_cores()
    result = invoke("sweep", EXAMPLE_PATH, "--train", "0:10:10", "--elev", "0:10:10",
                    "--jobs", 10000, "-o", tmp_path / "o", "--quiet")
    assert result.exit_code == 0, result.output
    notices = [x for x in result.stderr.splitlines() if x.startswith("notice:")]
    assert notices == [(f"notice: --jobs 10000 is more than the {cores} cores this process "
                        f"may use; using {cores}")]
    result = invoke("sweep", EXAMPLE_PATH, "--train", "0:10:10", "--elev", "0:10:10",
                    "--jobs", -1, "-o", tmp_path / "o2", "--quiet")
    assert result.exit_code == 0, result.output
    assert "notice" not in result.stderr


# ----------------------------------------------------------------------------- item 14


@pytest.mark.parametrize("command", ["sweep", "study"])
def test_enormous_grid_is_refused_with_the_numbers(command, tmp_path):
    # the grid: 97298 train x 95001 elevation values = 9.24e9 cells
    extra = ["--vary", "chain.speed=3.5"] if command == "study" else []
    result = invoke(command, EXAMPLE_PATH, *extra, "--train", "-180:180:0.0037", "--elev",
                    "-10:85:0.001", "-o", tmp_path / "o")
    assert result.exit_code == 2, result.output
    no_traceback(result)
    (line,) = error_lines(result)
    assert "--train/--elev" in line and "9.24e+09 cells" in line and "GiB" in line
    assert "the limit is 20,000,000 cells" in line
    assert not (tmp_path / "o").exists()


# ----------------------------------------------------------------------------- item 15


@pytest.mark.parametrize("depth", [200, 1000, 100_000])
@pytest.mark.parametrize("kind", ["list", "mapping"])
def test_deeply_nested_yaml_is_one_line(tmp_path, depth, kind):
    text = ("[" * depth + "]" * depth) if kind == "list" else ("{a: " * depth + "1"
                                                                 + "}" * depth)
    path = tmp_path / "deep.yaml"
    path.write_text(text)
    result = invoke("validate", path)
    assert result.exit_code == 2, result.output
    no_traceback(result)
    (line,) = error_lines(result)
    assert "nested more than 32 levels deep" in line


def test_yaml_alias_inside_its_own_anchor_is_one_line(tmp_path):
    path = tmp_path / "loop.yaml"
    path.write_text("chain: &a [*a]\n")
    result = invoke("validate", path)
    assert result.exit_code == 2, result.output
    no_traceback(result)
    (line,) = error_lines(result)
    assert "contains itself" in line


# ----------------------------------------------------------------------------- item 16


@pytest.mark.parametrize("rows, row, words", [
    ([(0, 0, 10), (2, 5, 10), (1, 10, 10)], 3, "comes before the previous row's 2"),
    ([(0, 0, 10), (1, 5, 10), (1, 10, 10)], 3, "repeats the previous row's 1"),
    ([(-1, 0, 10), (1, 5, 10)], 1, "negative"),
    ([(0, 0, 10), (1, "nan", 10)], 2, "train_deg is 'nan'"),
    ([(0, 0, 10), (1, 5, "")], 2, "elevation_deg is empty"),
    ([(0, 0, 10), ("soon", 5, 10)], 2, "time_s is 'soon'"),
])
def test_bad_trajectory_is_refused_naming_the_row(tmp_path, rows, row, words):
    path = tmp_path / "t.csv"
    path.write_text("time_s,train_deg,elevation_deg\n"
                    + "".join(",".join(str(v) for v in r) + "\n" for r in rows))
    result = invoke("path", "--trajectory", path, "-o", tmp_path / "o.parquet")
    assert result.exit_code == 2, result.output
    no_traceback(result)
    (line,) = error_lines(result)
    assert "--trajectory" in line and f"row {row} (line {row + 1})" in line, line
    assert words in line, line
    assert not (tmp_path / "o.parquet").exists()


def test_good_trajectory_is_taken_as_floats():
    table = pd.DataFrame({"time_s": [0, 0.5, 2], "train_deg": [0, 1, 2],
                          "elevation_deg": ["10", 11, 12.5]})
    checked = check_trajectory(table)
    assert checked.dtypes.tolist() == [np.float64] * 3
    assert checked["elevation_deg"].tolist() == [10.0, 11.0, 12.5]
    with pytest.raises(TrajectoryError, match="missing columns: time_s"):
        check_trajectory(table.drop(columns="time_s"))
    assert math.isfinite(checked.to_numpy().sum())
