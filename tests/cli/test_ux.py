"""What the engineer sees: one CLI grammar, exit codes, progress, metadata, pictures.

Checks the surface of issue 17 that can be checked by a program: the options of every
command (introspected from the click commands), the exit codes of an interrupted run and
of a usage error, the JSON lines of ``--log-json``, the run metadata of ``summary.json``,
the colours of the branches and the shared curvature scale of the report's attitude
pictures. One small sweep of the small mount (3 x 2 cells) serves the tests that need
files.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import click
import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner
from conftest import invoke, no_traceback
from matplotlib import colors as mcolors

import feedload
from feedload.cli.group import INTERRUPTED, main
from feedload.cli.progress import Progress
from feedload.config import example_config_path
from feedload.io import read_metadata
from feedload.io.sweepdir import SweepData, read_sweep
from feedload.reading import branch_switches
from feedload.solver.options import SolverOptions
from feedload.viz import guide as guide_pictures
from feedload.viz.attitude import shapes_curvature_max
from feedload.viz.report import attitude_scale
from feedload.workflows.attitude import sweep_attitude

EXAMPLE = str(example_config_path())
CONFIG_COMMANDS = ("point", "sweep", "path", "validate", "study")


def options(command):
    return {name: param for param in main.commands[command].params
            for name in param.opts if isinstance(param, click.Option)}


# ----------------------------------------------------------------------------- grammar


@pytest.mark.parametrize("command", CONFIG_COMMANDS)
def test_every_config_command_takes_config_first_and_as_option(command):
    params = main.commands[command].params
    arguments = [p for p in params if isinstance(p, click.Argument)]
    assert arguments[0].name == "config_arg" and arguments[0].metavar.strip("[]") == "CONFIG"
    assert "--config" in options(command)


def test_angle_options_say_which_form_they_take():
    assert options("point")["--train"].metavar == "DEG"
    assert options("point")["--train"].type == click.FLOAT
    for command in ("sweep", "study"):
        for name in ("--train", "--elev"):
            assert options(command)[name].metavar == "START:STOP:STEP"
            assert "START:STOP:STEP" in options(command)[name].help
    # path: waypoints, under their own name, the old one kept as an alias
    train = options("path")["--train-waypoints"]
    assert "--train" in train.opts and train.metavar == "A:B[:C...]"
    assert "waypoints" in train.help


def test_shared_options_read_the_same_everywhere():
    for name in main.commands:
        if name == "cache":   # a group of instant housekeeping commands, not a run
            continue
        opts = options(name)
        if "--jobs" in opts:
            assert opts["--jobs"].help.startswith("Workers"), name
            assert "-1" in opts["--jobs"].help, name
        if name not in ("validate",):
            assert "--log-json" in opts and "--quiet" in opts, name
    for name in ("point", "path", "sweep"):
        assert "--overwrite" in options(name), name
    assert "--plots" in options("sweep")["--plot"].opts  # the old spelling still works
    assert "--limit" in options("plot") and "--limit" in options("report")


@pytest.mark.parametrize("args", [
    ["sweep", "--trian", "3", EXAMPLE],                              # click's own error
    ["sweep"],                                                        # CONFIG missing
    ["sweep", EXAMPLE, "--resume", "--overwrite"],                    # refused as in study
    ["point", EXAMPLE, "--config", "other.yaml", "--train", 1, "--elev", 2],
    ["point", "--train", "x", "--elev", 2],
])
def test_usage_errors_are_one_line_with_exit_2(args, tmp_path):
    result = invoke(*args, *(["-o", tmp_path / "o"] if args[0] == "sweep" else []))
    assert result.exit_code == 2, result.output
    no_traceback(result)
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("Error: "), result.output
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("command, option", [("point", "--attitude"), ("point", "--plot"),
                                             ("path", "-o")])
def test_existing_outputs_are_not_replaced_without_overwrite(tmp_path, command, option):
    target = tmp_path / ("out.png" if option == "--plot" else "out.csv")
    target.write_text("keep me")
    extra = ["--train", 1, "--elev", 2] if command == "point" else ["--train", "0:1",
                                                                     "--elev", "0"]
    result = invoke(command, EXAMPLE, *extra, option, target)
    assert result.exit_code == 2, result.output
    assert "--overwrite" in result.output and str(target) in result.output
    assert target.read_text() == "keep me"


def test_ctrl_c_exits_130_and_says_resume_continues(monkeypatch, tmp_path):
    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr("feedload.workflows.sweep.run_sweep", interrupted)
    result = invoke("sweep", EXAMPLE, "-o", tmp_path / "o", "--train", "0:1:1",
                    "--elev", "0:0:1")
    assert result.exit_code == INTERRUPTED == 130
    assert "interrupted" in result.output and "--resume" in result.output
    assert "Traceback" not in result.output and "Aborted" not in result.output
    monkeypatch.setattr("feedload.workflows.reach.reach_report", interrupted)
    result = invoke("validate", EXAMPLE)
    assert result.exit_code == 130
    assert "interrupted" in result.output and "--resume" not in result.output


def test_an_interrupted_sweep_logs_interrupted_and_never_done(monkeypatch, tmp_path):
    # Ctrl-C in the middle of the solve: a monitor that reads --log-json must see the run
    # stopped where it was, not finished (issue 27: it read {"stage": "done"} first)
    def solve_then_ctrl_c(config, progress=None, **kwargs):
        for done in (1, 2, 3):
            progress("lower", "multi-start", done, 3)
        raise KeyboardInterrupt

    monkeypatch.setattr("feedload.workflows.sweep.run_sweep", solve_then_ctrl_c)
    result = invoke("sweep", EXAMPLE, "-o", tmp_path / "o", "--train", "0:1:1",
                    "--elev", "0:0:1", "--log-json")
    assert result.exit_code == INTERRUPTED
    events = [json.loads(line) for line in result.stderr.splitlines()]  # JSON lines only
    assert [e["event"] for e in events] == ["progress", "interrupted"]
    assert not any(e.get("stage") == "done" for e in events)
    last = events[-1]
    assert (last["command"], last["stage"], last["done"]) == ("sweep",
                                                              "lower guide: multi-start", 3)
    assert "--resume" in last["message"]


def test_sigint_to_a_running_point_ends_its_json_lines_with_interrupted():
    # the real thing: SIGINT to `feedload point --log-json` once its first progress line
    # is out (--no-cache: it must solve, about 3 s)
    import os
    import signal
    import subprocess
    import sys
    root = Path(__file__).resolve().parents[2]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        filter(None, [str(root), os.environ.get("PYTHONPATH")]))}
    # SIGINT at its default in the child: a test run started in the background of a
    # non-interactive shell inherits it ignored, and Python then never raises
    # KeyboardInterrupt (a user's Ctrl-C meets the default)
    proc = subprocess.Popen([sys.executable, "-m", "feedload", "point", "--train", "45",
                             "--elev", "30", "--log-json", "--no-cache"], cwd=root, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        lines = []
        while not lines or json.loads(lines[-1])["event"] != "progress":
            lines.append(proc.stderr.readline())
            assert lines[-1], "point ended before its first progress line"
        proc.send_signal(signal.SIGINT)
        rest = proc.communicate(timeout=120)[1]
    finally:
        proc.kill()
    assert proc.returncode == INTERRUPTED
    events = [json.loads(line) for line in lines + rest.splitlines()]
    assert events[-1]["event"] == "interrupted", events[-1]
    assert events[-1]["message"] == "feedload point: interrupted"
    assert not any(e.get("stage") == "done" or e["event"] == "result" for e in events)


# ----------------------------------------------------------------------------- progress


def test_overall_total_adds_batches_and_estimates_parts_not_started(tmp_path):
    # two parts; the first announces batches of 3 and 5 items: 8 seen, the second part
    # estimated at the first's 8, so 16 in all until the second part says otherwise
    with (tmp_path / "log").open("w") as stream:
        progress = Progress("sweep", parts=2, log_json=True, stream=stream)
        report = progress.sweep()
        for total in (3, 5):
            for done in range(1, total + 1):
                report("lower", "multi-start", done, total)
        assert progress.total() == 16
        # the second part's first batch of 4: estimated at 4 x 8/3, the first part's ratio
        # of work to first batch, so 8 + 10.67 in all
        for done in range(1, 5):
            report("upper", "continuation", done, 4)
        assert progress.total() == round(8 + 4 * 8 / 3) == 19
        progress.result({"cells": 1})
        progress.close()
    events = [json.loads(line) for line in (tmp_path / "log").read_text().splitlines()]
    assert events[-2] == {"event": "result", "command": "sweep", "cells": 1}
    assert events[-1]["stage"] == "done" and events[-1]["done"] == events[-1]["total"] == 12
    stages = [e["stage"] for e in events if e["event"] == "progress"]
    assert stages[0] == "lower guide: multi-start" and stages[-2].startswith("upper guide")


@pytest.fixture(scope="module")
def small_sweep(tmp_path_factory, small_mount):
    """A 3 x 2 sweep of the small mount, given with --config, logged as JSON lines."""
    out = tmp_path_factory.mktemp("ux") / "sweep"
    result = CliRunner().invoke(main, ["sweep", "--config", small_mount, "-o", str(out),
                                       "--train", "-20:20:20", "--elev", "0:30:30",
                                       "--log-json"])
    assert result.exit_code == 0, result.output
    return out, result


def test_log_json_lines_parse_and_end_with_the_result(small_sweep):
    out, result = small_sweep
    events = [json.loads(line) for line in result.stderr.splitlines()]
    kinds = [e["event"] for e in events]
    assert "result" in kinds and "progress" in kinds
    progress = [e for e in events if e["event"] == "progress"]
    done = [e["done"] for e in progress]
    assert done == sorted(done) and all(e["total"] >= e["done"] for e in progress)
    wrote = {Path(e["path"]).name for e in events if e["event"] == "wrote"}
    assert {"loadmap.parquet", "summary.json"} <= wrote
    assert events[-1]["grid"]["cells"] == 6
    # one stdout line per file written
    written = [line for line in result.stdout.splitlines() if line.startswith("wrote ")]
    # the six files of the set, and the witness slew when the envelope has one
    expected = 6 + (out / "witness_slew.csv").exists()
    assert len(written) == len(wrote) == expected


def test_summary_json_names_version_time_config_and_grid(small_sweep, small_mount):
    out, _ = small_sweep
    summary = json.loads((out / "summary.json").read_text())
    assert summary["feedload_version"] == feedload.__version__
    assert pd.Timestamp(summary["created_utc"]).tzinfo is not None
    # the file's absolute path, and the SHA-256 of the config text the set stores
    assert summary["config"] == os.path.abspath(small_mount)
    stored = read_metadata(out / "loadmap.parquet")["config"]
    assert summary["config_sha256"] == hashlib.sha256(stored.encode("utf-8")).hexdigest()
    assert summary["grid_deg"] == {
        "train": {"start": -20.0, "stop": 20.0, "step": 20.0, "count": 3},
        "elevation": {"start": 0.0, "stop": 30.0, "step": 30.0, "count": 2}}
    # the solver's knobs are recorded with the results (the defaults here)
    assert summary["solver_options"] == SolverOptions().as_dict()


# ----------------------------------------------------------------------------- pictures


def test_report_attitudes_share_one_curvature_scale_and_limit(small_sweep, small_mount):
    out, _ = small_sweep
    result = invoke("report", out, "--at", "20,30", "--at=-20,0", "--limit", 400, "-q")
    # the limit is checked against the design value (the envelope); exit 1 unless PASS
    loadmap = pd.read_parquet(out / "loadmap.parquet")
    above = int((loadmap["envelope_total_load_N"].where(loadmap["envelope_ok"]) > 400).sum())
    assert result.exit_code == (1 if above else 0), result.output
    pictures = sorted((out / "plots").glob("attitude_T*_E*.png"))
    assert len(pictures) >= 2
    scales = {attitude_scale(p) for p in pictures}
    assert len(scales) == 1
    # the shared top is the largest piece curvature over the pictures' shapes, computed
    # here from the attitude table
    data = read_sweep(out)
    tops = []
    for path in pictures:
        train, elevation = (float(v) for v in path.stem[len("attitude_T"):].split("_E"))
        shapes = sweep_attitude(data, train, elevation).shapes
        tops.append(shapes_curvature_max(data.config, shapes, train))
    assert scales.pop() == pytest.approx(max(tops), rel=1e-9)
    html = (out / "report.html").read_text()
    assert (f"FAIL</span>: {above} of 6 cells" in html) if above else ("PASS" in html)
    assert small_mount in html   # the config is named
    # train 0 of the example: the lowest minimum and its mirror image tie (gap round-off)
    lower = pd.read_parquet(out / "lower.parquet").set_index("angle_deg")
    assert abs(lower.loc[0.0, "energy_gap_J"]) < 1e-9
    assert "0 (tie)" in html


def test_every_branch_has_its_own_colour_and_legend_entry(tmp_path, monkeypatch):
    colours = guide_pictures.branch_colours(40)
    assert len({tuple(np.round(c, 6)) for c in colours}) == 40
    assert len(set(guide_pictures.branch_colours(12))) == 12
    # 12 straight-line branches on a fake sweep: every one drawn in its own colour and named
    angle = np.arange(-10.0, 11.0)
    branches = pd.DataFrame([{"guide": "lower", "branch_id": b, "angle_deg": a,
                              "load_N": 300.0 + b + 0.1 * a, "energy_J": 1.0 + b,
                              "stable": True} for b in range(12) for a in angle])
    guide = pd.DataFrame({"angle_deg": angle, "ok": True, "load_N": 300.0 + 0.1 * angle,
                          "energy_J": 1.0, "n_minima": 12, "energy_gap_J": 1.0})
    data = SweepData(directory=tmp_path, loadmap=pd.DataFrame(),
                           guides={"lower": guide, "upper": guide}, summary={},
                           metadata={}, branches=branches)
    drawn = {}
    original = guide_pictures.save_png

    def keep(fig, path, metadata=None, run_id=None):
        for ax in fig.axes[:1]:
            for line in ax.get_lines():
                if line.get_label().startswith("branch "):
                    drawn[line.get_label()] = line.get_color()
        drawn["legend"] = [t.get_text() for legend in fig.legends for t in legend.get_texts()]
        return original(fig, path, metadata, run_id=run_id)

    monkeypatch.setattr(guide_pictures, "save_png", keep)
    guide_pictures.plot_guide(data, "lower", tmp_path / "lower.png")
    legend = drawn.pop("legend")
    assert sorted(drawn) == sorted(f"branch {b}" for b in range(12))
    assert len({tuple(np.round(mcolors.to_rgba(c), 6)) for c in drawn.values()}) == 12
    assert all(f"branch {b}" in legend for b in range(12))


def test_progress_is_silent_off_a_terminal_and_when_quiet():
    import io

    class Terminal(io.StringIO):
        def isatty(self):
            return True

    for stream, quiet in ((io.StringIO(), False), (Terminal(), True)):
        progress = Progress("point", stream=stream, quiet=quiet)
        progress.solver("lower guide")("multi-start", 1, 1)
        progress.wrote("x.png")
        progress.result({"ok": True})
        progress.close()
        assert stream.getvalue() == ""
    drawn = Terminal()
    with Progress("point", stream=drawn) as progress:
        progress.solver("lower guide")("multi-start", 1, 2)
    assert "point lower guide: multi-start" in drawn.getvalue()


def test_branch_switches_are_found_where_the_reported_branch_changes(tmp_path):
    # lower guide on branch 3 up to 10 deg, on branch 5 from 20 deg: one switch, between
    # them, with the load jump read off the two rows
    guide = pd.DataFrame({"angle_deg": [0.0, 10.0, 20.0, 30.0], "ok": True,
                          "branch_id": [3, 3, 5, 5], "load_N": [1.0, 2.0, 7.5, 8.0]})
    steady = guide.assign(branch_id=0)
    data = SweepData(directory=tmp_path, loadmap=pd.DataFrame(),
                           guides={"lower": guide, "upper": steady}, summary={}, metadata={})
    (switch,) = branch_switches(data)
    assert (switch.guide, switch.axis, switch.at_deg) == ("lower", "train", 15.0)
    assert (switch.from_branch, switch.to_branch, switch.load_jump_N) == (3, 5, 5.5)


def test_study_variant_summary_carries_the_run_metadata_and_logs_json(tmp_path,
                                                                       small_mount):
    out = tmp_path / "study"
    result = invoke("study", "--config", small_mount, "--vary", "chain.speed=3", "--train",
                    "0:0:1", "--elev", "0:0:1", "--jobs", 1, "-o", out, "--log-json")
    assert result.exit_code == 0, result.output
    events = [json.loads(line) for line in result.stderr.splitlines()]
    assert events[-1]["event"] == "result" and events[-1]["variants"] == 1
    assert any(e["event"] == "progress" and e["stage"] == "variants" for e in events)
    (summary_path,) = out.glob("variants/*/summary.json")
    summary = json.loads(summary_path.read_text())
    assert summary["feedload_version"] == feedload.__version__
    assert summary["config"].startswith(f"variants/{summary_path.parent.name}/config.yaml")
    assert summary["grid_deg"]["train"]["count"] == summary["grid_deg"]["elevation"]["count"] == 1


@pytest.mark.cold_cache  # the first run must solve
def test_a_warm_sweep_still_reports_its_progress(tmp_path, small_mount):
    # the second run finds both guides in the (per-test) solve cache: it must still say so,
    # not go silent, and end with the same result line
    def run(name):
        result = CliRunner().invoke(main, ["sweep", small_mount, "-o", str(tmp_path / name),
                                           "--train", "0:10:10", "--elev", "0:10:10",
                                           "--log-json"])
        assert result.exit_code == 0, result.output
        return [json.loads(line) for line in result.stderr.splitlines()]
    cold, warm = run("cold"), run("warm")
    stages = [e["stage"] for e in warm if e["event"] == "progress"]
    assert "lower guide: from the solve cache" in stages
    assert "upper guide: from the solve cache" in stages
    assert not any("multi-start" in s for s in stages)
    assert warm[-1]["event"] == cold[-1]["event"] == "result"
    assert warm[-1]["grid"] == cold[-1]["grid"]
