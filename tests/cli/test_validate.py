"""``feedload validate`` before a long run (issue 27 item 5): it warns of numbers that are
valid but most likely slips (a joint limit in radians, a length in millimetres, an
assembly angle off the grid), and refuses, as ``point`` would, a guide that cannot hold
its end pose inside its joint limits.

The mount is a new user's, written from the docs alone (issue 27): a 32-piece lower guide
without limits and a 14-piece upper guide on joint limits. The checks of the limits run
``python -m feedload validate`` in a subprocess, as a user does: the CLI runs BLAS on one
thread, and the bounded least squares on its 6 x 52 Jacobians is some 20 times slower
with the many BLAS threads a bare interpreter starts (4 s against 93 s for this mount
on the 2-core test machine).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import SMALL_MOUNT_CHANGES, config_text, invoke, no_traceback
from scipy.spatial.transform import Rotation

from feedload.config import parse_config
from feedload.workflows.reach import sanity_warnings

ROOT = Path(__file__).resolve().parents[2]

#: the new user's mount (issue 27), as they wrote it
USER_MOUNT = """\
chain: {linear_density: 18.0, speed: 3.5, friction: 0.18}
mount:
  train_axis:     {point: [0, 0, 0],   direction: [0, 0, 1]}
  elevation_axis: {point: [0, 0, 2.6], direction: [0, -1, 0]}
guides:
  lower:
    moves_with: train
    pieces: 32
    piece_length: PIECE_LENGTH
    stiffness: {bend_x: 80.0, bend_y: 30.0, twist: 25.0, axial: 5.0e5}
    start: {position: [0.20, 0, 0],    direction: [0, 0, 1], normal: [1, 0, 0]}
    end:   {position: [0.10, 0, 1.62], direction: [0, 0, 1], normal: [1, 0, 0]}
  upper:
    moves_with: elevation
    pieces: 14
    piece_length: 0.07
    stiffness: {bend_x: 80.0, bend_y: 30.0, twist: 25.0, axial: 5.0e5}
    limits: {bend_x: BEND, bend_y: BEND, twist: 15, axial: [-0.001, 0.001]}
    start: {position: [0.10, 0, 1.62],     direction: [0, 0, 1],      normal: [1, 0, 0]}
    end:   {position: [-0.15, 0.30, 2.35], direction: [0, -0.6, 0.8], normal: [1, 0, 0]}
grid:
  train:     {start: -180, stop: 180, step: 15}
  elevation: {start: ELEV_START,  stop: 80,  step: ELEV_STEP}
assembly: {train: TRAIN, elevation: ELEVATION}
load_model: paper
"""


def user_mount(piece_length=0.06, bend=25, train=30, elevation=20, elev_start=-10,
               elev_step=15, limits=True) -> str:
    """The user's mount text with a few of its numbers changed."""
    text = USER_MOUNT
    for key, value in (("PIECE_LENGTH", piece_length), ("BEND", bend), ("TRAIN", train),
                       ("ELEVATION", elevation), ("ELEV_START", elev_start),
                       ("ELEV_STEP", elev_step)):
        text = text.replace(key, repr(value))
    if not limits:
        text = "\n".join(line for line in text.splitlines() if "limits:" not in line) + "\n"
    return text


def validate(tmp_path, text):
    """``python -m feedload validate`` of ``text``: (exit code, stdout lines, stderr lines)."""
    path = tmp_path / "mount.yaml"
    path.write_text(text)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))}
    for variable in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        env.pop(variable, None)  # the CLI sets them itself
    proc = subprocess.run([sys.executable, "-m", "feedload", "validate", str(path)],
                          capture_output=True, text=True, env=env, cwd=ROOT, timeout=600,
                          check=False)
    assert "Traceback" not in proc.stderr, proc.stderr
    return proc.returncode, proc.stdout.splitlines(), proc.stderr.splitlines()


def warnings_of(lines):
    return [line for line in lines if line.startswith("warning: ")]


def errors_of(lines):
    return [line for line in lines if line.startswith("Error: ")]


# ----------------------------------------------------------------------------- refusals


def test_bend_limits_in_radians_are_refused_as_point_refuses_them(tmp_path):
    # bend limits 0.44: 25 deg typed in radians. Each of the 13 joints tilts the piece axis
    # by at most bend_x + bend_y = 0.88 deg, 11.44 deg in all; the end fitting's axis
    # (0, -0.6, 0.8) turned by the elevation (20 deg at the assembly, about (0, -1, 0))
    # stands 41.26 deg off the start's (0, 0, 1): no shape inside the limits reaches it.
    # (grid elevation 20, 50, 80 keeps the check short: 3 angles, each refused)
    code, out, err = validate(tmp_path, user_mount(bend=0.44, elev_start=20, elev_step=30))
    assert code == 1
    (line,) = errors_of(err)
    end_axis = Rotation.from_rotvec(np.radians(20) * np.array([0, -1, 0])).apply(
        np.array([0, -0.6, 0.8]) / np.linalg.norm([0, -0.6, 0.8]))
    needed = np.degrees(np.arccos(end_axis[2]))
    assert round(needed, 1) == 41.3 and round(13 * 0.88, 1) == 11.4
    # the words point gives at that direction (feedload point --train 30 --elev 20 on
    # this mount: "upper guide FAILED: unreachable within joint limits: the bend limits
    # (bend_x, bend_y) tilt the guide's axis by at most 11.4 deg, the end needs 41.3 deg")
    assert line.startswith("Error: upper guide at elevation 20 deg (the assembly angle): "
                           "unreachable within joint limits: the bend limits (bend_x, bend_y) "
                           f"tilt the guide's axis by at most 11.4 deg, the end needs "
                           f"{needed:.1f} deg"), line
    assert "at every one of the 3 elevation angles checked (guides.upper.limits)" in line
    # and the slip is named, with its likely cause, once per limit under 1 deg
    slips = [w for w in warnings_of(out) if "radians typed for degrees?" in w]
    assert [w.split(":")[1].strip() for w in slips] == ["guides.upper.limits.bend_x",
                                                         "guides.upper.limits.bend_y"]
    assert all("0.44 deg is under 1 deg" in w and "25.21 deg" in w for w in slips)


def test_a_guide_unreachable_at_some_angles_only_is_warned_not_refused(tmp_path):
    # the user's own limits (25/25/15 deg, slide +-1 mm): the upper guide holds its end
    # inside them up to elevation 65 but not at 80, where feedload point refuses it:
    # "unreachable within joint limits: the closest end pose inside the limits misses by
    # 0.0837 m, 0.0196 rad (bounded least squares)" (feedload point --train 30 --elev 80,
    # 59 s; test_validate_warns_where_point_refuses checks it). The sweep writes those
    # cells as failed, the rest is worth running: a warning, exit 0.
    code, out, err = validate(tmp_path, user_mount())
    assert code == 0 and errors_of(err) == []
    (line,) = [w for w in warnings_of(out) if "guides.upper.limits" in w]
    assert ("cannot hold its end pose inside its joint limits at elevation 80 deg (1 of 7 "
            "angles checked; reachable at the assembly, 20 deg)") in line
    assert line.endswith("at 80 deg: unreachable within joint limits: the closest end pose "
                         "inside the limits misses by 0.0837 m, 0.0196 rad (bounded least "
                         "squares)")
    (upper,) = [x for x in out if x.startswith("upper guide:")]
    assert upper.endswith("not within joint limits at 1 of 7 elevation angles checked "
                          "(-10..80 deg, assembly 20): 80 deg")
    # the user's mount has no slip to warn of
    assert sanity_warnings(parse_config(user_mount())) == []


def test_a_guide_unreachable_at_the_assembly_is_refused(tmp_path):
    # the same limits, fitted at elevation 80 where they cannot hold the end pose: the
    # guide cannot be assembled, whatever it reaches elsewhere
    code, out, err = validate(tmp_path, user_mount(elevation=80))
    assert code == 1
    (line,) = errors_of(err)
    assert line.startswith("Error: upper guide at elevation 80 deg (the assembly angle): "
                           "unreachable within joint limits: the closest end pose inside the "
                           "limits misses by 0.0837 m, 0.0196 rad (bounded least squares); "
                           "at 1 of the 7 elevation angles checked"), line


def test_the_example_on_tight_stops_is_warned_beyond_its_reach(tmp_path):
    # the example's upper guide on the stops of tests/solver/test_search.py (STOPS): solved
    # there, and checked against SLSQP, up to elevation 58 deg, "beyond 58 deg the end is
    # out of reach" inside the limits (the fittings stay 0.77 m apart at most, within the
    # 0.88 m + 11 x 1 mm the slide allows)
    code, out, err = validate(tmp_path, config_text({
        "guides.upper.limits": {"bend_x": 14.4, "bend_y": 13.2, "twist": 20.0,
                                "axial": [-0.001, 0.001]},
        "grid.elevation": {"start": 50.0, "stop": 65.0, "step": 15.0},
        "assembly": {"train": 0.0, "elevation": 50.0}}))
    assert code == 0 and errors_of(err) == []
    (line,) = [w for w in warnings_of(out) if "guides.upper.limits" in w]
    assert ("cannot hold its end pose inside its joint limits at elevation 65 deg (1 of 2 "
            "angles checked; reachable at the assembly, 50 deg)") in line


@pytest.mark.slow  # point's solve of the user's two guides: about a minute
def test_validate_warns_where_point_refuses(tmp_path):
    path = tmp_path / "mount.yaml"
    path.write_text(user_mount())
    result = invoke("point", path, "--train", 30, "--elev", 80, "--json", "--quiet")
    assert result.exit_code == 1
    upper = json.loads(result.stdout)["upper"]
    assert upper["status"] == "not_reachable_within_limits"
    assert upper["message"] == ("unreachable within joint limits: the closest end pose inside "
                                "the limits misses by 0.0837 m, 0.0196 rad (bounded least "
                                "squares)")


# ----------------------------------------------------------------------------- slips


def test_a_length_in_millimetres_and_an_assembly_off_the_grid_are_warned(tmp_path):
    # piece_length 60 (60 mm typed as metres): 31 x 60 = 1860 m of guide between fittings
    # 1.62..1.65 m apart; assembly train 37 on a 15 deg grid: 30 is nearer (7 deg) than 45
    text = user_mount(piece_length=60, train=37, limits=False)
    path = tmp_path / "slips.yaml"
    path.write_text(text)
    result = invoke("validate", path)
    assert result.exit_code == 0, result.output
    no_traceback(result)
    warnings = warnings_of(result.output.splitlines())
    # the largest end-to-end distance over train -180..180 step 15: the end (0.10, 0, 1.62)
    # turns about the z axis, the start sits at (0.20, 0, 0)
    train = np.radians(np.arange(-180, 181, 15))
    ends = np.stack([0.10 * np.cos(train), 0.10 * np.sin(train), np.full_like(train, 1.62)], 1)
    largest = np.linalg.norm(ends - [0.20, 0, 0], axis=1).max()
    assert largest == pytest.approx(np.hypot(0.30, 1.62), abs=1e-12)  # end at train 180
    (length,) = [w for w in warnings if w.startswith("warning: guides.lower.piece_length")]
    assert (f"60 m gives a straight length of 1860 m (32 pieces), {1860 / largest:.3g} times "
            f"the largest end-to-end distance {largest:.4f} m") in length
    assert "millimetres or centimetres typed as metres" in length
    (assembly,) = [w for w in warnings if w.startswith("warning: assembly.")]
    assert assembly.startswith("warning: assembly.train: 37 deg is not on grid.train "
                               "(-180..180 step 15 deg): the sweep takes the guides as fitted "
                               "at 30 deg")
    assert len(warnings) == 2  # the elevation 20 is on its grid


def test_a_sound_config_gets_no_warning(small_mount):
    result = invoke("validate", small_mount)
    assert result.exit_code == 0, result.output
    assert warnings_of(result.output.splitlines()) == []


def test_the_sweep_takes_the_grid_angle_the_warning_names(tmp_path):
    # the assembly at train 5 on a sweep of train 0 and 10: a tie, which the sweep settles
    # on the lower angle; the warning must name the angle the sweep's summary says it took
    path = tmp_path / "mount.yaml"
    path.write_text(config_text({**SMALL_MOUNT_CHANGES, "assembly": {"train": 5.0,
                                                                      "elevation": 0.0}}))
    out = tmp_path / "out"
    result = invoke("sweep", path, "-o", out, "--train", "0:10:10", "--elev", "0:0:1",
                    "--quiet")
    assert result.exit_code == 0, result.output
    (line,) = warnings_of(result.stderr.splitlines())
    assert line.startswith("warning: assembly.train: 5 deg is not on --train (0..10 step 10 "
                           "deg): the sweep takes the guides as fitted at 0 deg"), line
    summary = json.loads((out / "summary.json").read_text())
    assert summary["envelope"]["guides"]["lower"]["start_angle_deg"] == 0.0


def test_point_warns_of_slips_before_it_solves(tmp_path, monkeypatch):
    # point solves at the assembly angle itself, so an assembly off the grid is no slip
    # there; a limit in radians is, and it is said before the (long) solve
    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr("feedload.workflows.point.solve_guides", interrupted)
    path = tmp_path / "mount.yaml"
    path.write_text(user_mount(bend=0.44, train=37))
    result = invoke("point", path, "--train", 30, "--elev", 20)
    assert result.exit_code == 130
    warnings = warnings_of(result.stderr.splitlines())
    assert [w.split(":")[1].strip() for w in warnings] == ["guides.upper.limits.bend_x",
                                                            "guides.upper.limits.bend_y"]
    # with --log-json they are JSON lines, as everything else on stderr then
    result = invoke("point", path, "--train", 30, "--elev", 20, "--log-json")
    assert result.exit_code == 130
    events = [json.loads(line) for line in result.stderr.splitlines()]
    assert [e["event"] for e in events] == ["warning", "warning", "interrupted"]
    assert events[0]["command"] == "point"
    assert events[0]["message"].startswith("guides.upper.limits.bend_x: 0.44 deg is under 1 deg")
