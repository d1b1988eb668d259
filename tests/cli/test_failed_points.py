"""Failed points say why and never print a NaN load: sweep, point, path, plot, report and
study on a sweep whose upper guide fails at 150 and 300 deg.
"""

from __future__ import annotations

import re

import pytest
from conftest import invoke, no_nan_json, no_traceback

from feedload.config import example_config_path

EXAMPLE_PATH = str(example_config_path())


NAN_WORD = re.compile(r"\bnan\b", re.IGNORECASE)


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
