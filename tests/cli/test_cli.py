"""The ``feedload`` command line: point, sweep, validate and its handling of bad input.

Commands run in-process through click's CliRunner (fast: the numba kernels stay loaded),
plus one real subprocess, ``python -m feedload``, as a user's shell would run it. Reference values
say where they come from; "the library" means the package's Python API called directly.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
from conftest import (
    EXAMPLE_TEXT,
    SMALL_MOUNT_TEXT,
    config_text,
    error_lines,
    invoke,
    make_config,
    no_traceback,
    pose,
)

import feedload
from feedload import loads, mount
from feedload.config import example_config_path, parse_config
from feedload.solver import equilibrium
from feedload.testing import kinematics
from feedload.workflows.point import evaluate_direction

EXAMPLE_PATH = str(example_config_path())
EXAMPLE = make_config()
SMALL_MOUNT = parse_config(SMALL_MOUNT_TEXT)  # the sweeps' config: the example, narrow grid
RHO_V2 = 18.0 * 3.5**2  # example chain: rho v^2 = 18 kg/m * (3.5 m/s)^2 = 220.5 N (exact)

GUIDE_KEYS = {"angle_deg", "energy_J", "friction_N", "load_N", "n_minima", "energy_gap_J",
              "constraint_residual", "stationarity_residual", "stable", "converged",
              "iterations", "reaction_force_N", "reaction_moment_Nm", "max_joint_deg",
              "active_limits"}
TOP_KEYS = {"model", "train_deg", "elevation_deg", "F0_N", "F1_N", "total_load_N",
            "lower", "upper"}
ATTITUDE_COLUMNS = ["guide", "piece", "x_m", "y_m", "z_m", "direction_x", "direction_y",
                    "direction_z", "normal_x", "normal_y", "normal_z", "theta_deg", "psi_deg",
                    "phi_deg", "dz_m"]
SWEEP_FILES = ("loadmap.parquet", "lower.parquet", "upper.parquet", "attitudes.parquet",
               "summary.json")
SWEEP_TRAIN = [-10.0, -5.0, 0.0, 5.0, 10.0]  # --train -10:10:5, inclusive
SWEEP_ELEV = [0.0, 10.0, 20.0]  # --elev 0:20:10


def turn(point, axis_point, axis_direction, angle_deg):
    """Rodrigues rotation of a point about an axis (right-hand rule), written out here so
    that the reference does not use the library's kinematics."""
    k = np.asarray(axis_direction, float) / np.linalg.norm(axis_direction)
    v = np.asarray(point, float) - axis_point
    a = math.radians(angle_deg)
    v = v * math.cos(a) + np.cross(k, v) * math.sin(a) + k * np.dot(k, v) * (1 - math.cos(a))
    return axis_point + v


# model section 2 / example config: the lower end (0.10, 0, 1.80) turned by train about z through
# the origin; the upper end (-0.15, 0.25, 2.45) turned by elevation about -y through
# (0, 0, 2.6), turret frame
def lower_target(train_deg):
    return turn([0.10, 0.0, 1.80], np.zeros(3), [0, 0, 1], train_deg)


def upper_target(elev_deg):
    return turn([-0.15, 0.25, 2.45], np.array([0.0, 0.0, 2.6]), [0, -1, 0], elev_deg)


# ----------------------------------------------------------------------------- point


@pytest.fixture(scope="module")
def point_45_30():
    """``feedload point --train 45 --elev 30 --json`` run as a real subprocess."""
    done = subprocess.run([sys.executable, "-m", "feedload", "point", "--train", "45",
                           "--elev", "30", "--json"],
                          check=False, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


def test_point_json_has_every_field_and_consistent_loads(point_45_30):
    result = point_45_30
    assert TOP_KEYS <= set(result)
    assert result["model"] == "paper"  # the example's load_model
    assert result["train_deg"] == 45.0 and result["elevation_deg"] == 30.0
    for name, angle in (("lower", 45.0), ("upper", 30.0)):
        record = result[name]
        assert GUIDE_KEYS <= set(record), GUIDE_KEYS - set(record)
        assert record["angle_deg"] == angle
        assert len(record["reaction_force_N"]) == 3 and len(record["reaction_moment_Nm"]) == 3
        assert record["stable"] is True and record["converged"] is True
        assert record["n_minima"] >= 1 and record["iterations"] >= 1
        # model section 4: the end pose holds to round-off, 1e-9 m / rad at most
        assert record["constraint_residual"] <= 1e-9
        assert record["energy_J"] > 0 and record["friction_N"] > 0
        assert isinstance(record["active_limits"], list)  # the example has no limits
    # model section 5: F0 = rho v^2 = 220.5 N, F1 = F0 + F_f with F_f = 0 in the example
    assert result["F0_N"] == pytest.approx(RHO_V2, rel=1e-15)
    assert result["F1_N"] == pytest.approx(RHO_V2, rel=1e-15)
    lower, upper = result["lower"], result["upper"]
    # model section 5: lower load = F1 + F2(lower), upper load = F2(upper), total = lower + upper;
    # these are sums of the printed numbers, so only JSON round-trip (1e-15) separates them
    assert lower["load_N"] == pytest.approx(result["F1_N"] + lower["friction_N"], rel=1e-14)
    assert upper["load_N"] == pytest.approx(upper["friction_N"], rel=1e-14)
    assert result["total_load_N"] == pytest.approx(lower["load_N"] + upper["load_N"], rel=1e-14)


def test_point_subprocess_agrees_with_the_library(point_45_30):
    # the same solve in this process: the solver is deterministic, thread count aside
    library = evaluate_direction(EXAMPLE, 45.0, 30.0)
    assert point_45_30["total_load_N"] == pytest.approx(library["total_load_N"], rel=1e-12)
    for name in ("lower", "upper"):
        assert point_45_30[name]["energy_J"] == pytest.approx(library[name]["energy_J"],
                                                              rel=1e-12)


def test_point_text_report_names_units_and_the_total(point_45_30):
    result = invoke("point", "--train", 45, "--elev", 30)
    assert result.exit_code == 0, result.output
    no_traceback(result)
    text = result.output
    for unit in ("[N]", "[J]", "[deg]"):
        assert unit in text
    assert "total load" in text
    # the total that the JSON reports, printed with 4 decimals
    assert f"{point_45_30['total_load_N']:.4f}" in text


@pytest.mark.parametrize("suffix", ["csv", "parquet"])
def test_point_attitude_file_is_the_reported_shape(tmp_path, suffix):
    path = tmp_path / f"out.{suffix}"
    result = invoke("point", "--train", 45, "--elev", 30, "--json", "--attitude", path)
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout)  # "wrote FILE" goes to stderr with --json
    table = pd.read_csv(path) if suffix == "csv" else pd.read_parquet(path)
    assert set(ATTITUDE_COLUMNS) <= set(table.columns)
    # one row per piece: 25 lower + 12 upper (example config)
    assert len(table) == 25 + 12
    assert (table["guide"] == "lower").sum() == 25 and (table["guide"] == "upper").sum() == 12
    stiffness = {name: p.stiffness for name, p in mount.problems(EXAMPLE).items()}
    for name, target in (("lower", lower_target(45.0)), ("upper", upper_target(30.0))):
        rows = table[table["guide"] == name].sort_values("piece")
        np.testing.assert_array_equal(rows["piece"], np.arange(len(rows)))
        # the last centre is the target (model section 4: end pose to 1e-9 m)
        last = rows.iloc[-1]
        np.testing.assert_allclose([last.x_m, last.y_m, last.z_m], target, rtol=0, atol=1e-9)
        # piece 0 has no joint; the joints of the others give the reported energy
        assert rows.iloc[0][["theta_deg", "psi_deg", "phi_deg", "dz_m"]].isna().all()
        joints = np.column_stack([np.radians(rows[c].to_numpy()[1:])
                                  for c in ("theta_deg", "psi_deg", "phi_deg")]
                                 + [rows["dz_m"].to_numpy()[1:]])
        energy = 0.5 * float(np.sum(stiffness[name] * joints**2))  # model section 4
        assert energy == pytest.approx(report[name]["energy_J"], rel=1e-9)
        # unit direction and normal, orthogonal
        d = rows[["direction_x", "direction_y", "direction_z"]].to_numpy()
        x = rows[["normal_x", "normal_y", "normal_z"]].to_numpy()
        np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, atol=1e-12)
        np.testing.assert_allclose(np.einsum("ij,ij->i", d, x), 0.0, atol=1e-12)
    # the lower end piece points up (the end direction z turned about z stays z)
    lower_last = table[table["guide"] == "lower"].sort_values("piece").iloc[-1]
    np.testing.assert_allclose(
        [lower_last.direction_x, lower_last.direction_y, lower_last.direction_z], [0, 0, 1],
        atol=1e-9)
    if suffix == "parquet":
        meta = json.loads(pq.read_schema(path).metadata[b"feedload"])
        # the example's values, as their canonical text
        assert meta["config"] == parse_config(EXAMPLE_TEXT).canonical_text
        assert meta["load_model"] == "paper"


# ----------------------------------------------------------------------------- sweep


def run_sweep_cli(config, out, *extra):
    return invoke("sweep", config, "-o", out, "--train", "-10:10:5", "--elev", "0:20:10",
                  "--quiet", *extra)


@pytest.fixture(scope="module")
def sweep_dir(tmp_path_factory, small_mount):
    out = tmp_path_factory.mktemp("sweep") / "out"
    result = run_sweep_cli(small_mount, out, "--jobs", "2")
    assert result.exit_code == 0, result.output
    no_traceback(result)
    return out


def test_sweep_writes_every_table(sweep_dir):
    for name in SWEEP_FILES:
        assert (sweep_dir / name).is_file(), name
    loadmap = pd.read_parquet(sweep_dir / "loadmap.parquet")
    assert len(loadmap) == 5 * 3
    for column in ("train_deg", "elevation_deg", "lower_load_N", "upper_load_N",
                   "total_load_N", "ok"):
        assert column in loadmap.columns
    assert loadmap["ok"].all()
    assert sorted(set(loadmap["train_deg"])) == SWEEP_TRAIN
    assert sorted(set(loadmap["elevation_deg"])) == SWEEP_ELEV
    # every (train, elevation) pair exactly once
    assert not loadmap.duplicated(["train_deg", "elevation_deg"]).any()
    for name, angles in (("lower", SWEEP_TRAIN), ("upper", SWEEP_ELEV)):
        frame = pd.read_parquet(sweep_dir / f"{name}.parquet")
        assert list(frame["angle_deg"]) == angles
        for axis in "xyz":
            assert f"reaction_force_{axis}_N" in frame.columns
            assert f"reaction_moment_{axis}_Nm" in frame.columns
        assert (frame["constraint_residual"] <= 1e-9).all()
    attitudes = pd.read_parquet(sweep_dir / "attitudes.parquet")
    assert len(attitudes) == 5 * 25 + 3 * 12  # one row per piece per angle
    assert set(ATTITUDE_COLUMNS) <= set(attitudes.columns)
    summary = json.loads((sweep_dir / "summary.json").read_text())
    assert summary["grid"] == {"train": 5, "elevation": 3, "cells": 15}
    assert summary["failed_cells"] == 0


def test_sweep_parquet_metadata(sweep_dir):
    for name in SWEEP_FILES[:-1]:
        meta = json.loads(pq.read_schema(sweep_dir / name).metadata[b"feedload"])
        assert meta["feedload_version"] == feedload.__version__
        assert meta["load_model"] == "paper"
        # the values solved, as their canonical text (not the file's layout)
        assert meta["config"] == parse_config(SMALL_MOUNT_TEXT).canonical_text
        assert isinstance(meta["units"], dict) and meta["units"]
    units = json.loads(pq.read_schema(sweep_dir / "loadmap.parquet").metadata[b"feedload"])
    assert units["units"]["total_load_N"] == "N" and units["units"]["train_deg"] == "deg"
    units = json.loads(pq.read_schema(sweep_dir / "lower.parquet").metadata[b"feedload"])
    assert units["units"]["energy_J"] == "J" and units["units"]["reaction_force_x_N"] == "N"


def test_sweep_values_agree_with_the_library(sweep_dir):
    loadmap = pd.read_parquet(sweep_dir / "loadmap.parquet")
    problems = mount.problems(SMALL_MOUNT)
    friction = {}
    for name, angles in (("lower", SWEEP_TRAIN), ("upper", SWEEP_ELEV)):
        frame = pd.read_parquet(sweep_dir / f"{name}.parquet")
        solutions = equilibrium.solve_guide(problems[name], angles)
        for row, solution in zip(frame.itertuples(), solutions):
            assert solution.success
            assert row.energy_J == pytest.approx(solution.energy_J, rel=1e-9)
            np.testing.assert_allclose(
                [row.reaction_force_x_N, row.reaction_force_y_N, row.reaction_force_z_N],
                -solution.wrench[:3], rtol=1e-9, atol=1e-9)
            # F2 from the solved centres (model section 5), recomputed here
            _, centres = kinematics.forward_kinematics(problems[name], solution.joints)
            f2 = float(loads.paper_friction(centres, 18.0, 3.5, 0.18, 0.08))
            friction[name, solution.angle_deg] = f2
            assert row.friction_N == pytest.approx(f2, rel=1e-9)
    for row in loadmap.itertuples():
        lower = RHO_V2 + friction["lower", row.train_deg]  # model section 5: F1 + F2(lower)
        upper = friction["upper", row.elevation_deg]  # F2(upper)
        assert row.lower_load_N == pytest.approx(lower, rel=1e-9)
        assert row.upper_load_N == pytest.approx(upper, rel=1e-9)
        assert row.total_load_N == pytest.approx(lower + upper, rel=1e-9)


def test_sweep_cells_agree_with_evaluate_direction_off_the_lattice(sweep_dir):
    # cells on and off the anchor lattice
    loadmap = pd.read_parquet(sweep_dir / "loadmap.parquet").set_index(
        ["train_deg", "elevation_deg"])
    for train, elev in ((-10.0, 0.0), (-5.0, 10.0), (5.0, 20.0), (10.0, 10.0)):
        library = evaluate_direction(SMALL_MOUNT, train, elev)
        cell = loadmap.loc[(train, elev)]
        assert cell.total_load_N == pytest.approx(library["total_load_N"], rel=1e-9)
        assert cell.lower_load_N == pytest.approx(library["lower"]["load_N"], rel=1e-9)
        assert cell.upper_load_N == pytest.approx(library["upper"]["load_N"], rel=1e-9)


def test_sweep_cell_at_train_zero_agrees_with_evaluate_direction(sweep_dir):
    loadmap = pd.read_parquet(sweep_dir / "loadmap.parquet").set_index(
        ["train_deg", "elevation_deg"])
    library = evaluate_direction(SMALL_MOUNT, 0.0, 0.0)
    assert loadmap.loc[(0.0, 0.0)].lower_load_N == pytest.approx(library["lower"]["load_N"],
                                                                 rel=1e-9)


def test_sweep_refuses_to_overwrite_without_the_flag(sweep_dir, small_mount):
    before = (sweep_dir / "loadmap.parquet").stat().st_mtime_ns
    result = run_sweep_cli(small_mount, sweep_dir, "--jobs", "1")
    assert result.exit_code != 0
    assert "--overwrite" in result.output
    no_traceback(result)
    assert (sweep_dir / "loadmap.parquet").stat().st_mtime_ns == before  # untouched
    result = run_sweep_cli(small_mount, sweep_dir, "--jobs", "1", "--overwrite")
    assert result.exit_code == 0, result.output


def test_sweep_results_do_not_depend_on_jobs(tmp_path, monkeypatch, small_mount):
    monkeypatch.setenv("FEEDLOAD_NO_CACHE", "1")  # every run solves (a cache hit is vacuous)
    maps = []
    for jobs in (1, 2):
        out = tmp_path / f"jobs{jobs}"
        result = run_sweep_cli(small_mount, out, "--jobs", jobs)
        assert result.exit_code == 0, result.output
        maps.append(pd.read_parquet(out / "loadmap.parquet"))
    # the solver's contract: the result does not depend on the thread count -- exactly
    pd.testing.assert_frame_equal(maps[0], maps[1], check_exact=True)


# ----------------------------------------------------------------------------- validate


def test_validate_example_reports_lengths_and_distances():
    result = invoke("validate", EXAMPLE_PATH)
    assert result.exit_code == 0, result.output
    lines = {name: next(line for line in result.output.splitlines()
                        if line.startswith(f"{name} guide")) for name in ("lower", "upper")}
    # straight length (n-1) l: 24 x 0.08 = 1.92 m and 11 x 0.08 = 0.88 m
    assert "1.9200 m" in lines["lower"] and "0.8800 m" in lines["upper"]
    # end-to-end distances over the config grid (train -180..180, elevation -10..85 by 1)
    for name, target, angles, start in (
            ("lower", lower_target, np.arange(-180, 181), [0.20, 0.0, 0.0]),
            ("upper", upper_target, np.arange(-10, 86), [0.10, 0.0, 1.80])):
        distance = [np.linalg.norm(target(a) - start) for a in angles]
        assert f"{min(distance):.4f}..{max(distance):.4f} m" in lines[name], lines[name]
        assert "UNREACHABLE" not in lines[name]
    # lower: |(0.1 cos a - 0.2, 0.1 sin a, 1.8)| = sqrt(3.25 - 0.04 cos a): 1.8028..1.8248
    assert "1.8028..1.8248 m" in lines["lower"]


def test_validate_flags_an_end_out_of_reach(tmp_path):
    data_end = pose([-0.15, 0.25, 3.45], [0, -0.6, 0.8], [1, 0, 0])  # upper end 1 m higher
    path = tmp_path / "far.yaml"
    path.write_text(config_text({"guides.upper.end": data_end}))
    result = invoke("validate", path)
    assert result.exit_code != 0
    assert "UNREACHABLE" in result.output
    no_traceback(result)


# ----------------------------------------------------------------------------- bad input


@pytest.fixture()
def negative_twist(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text(config_text({"guides.upper.stiffness.twist": -3.0}))
    return path


@pytest.mark.parametrize("command", ["validate", "point", "sweep"])
def test_negative_stiffness_is_a_one_line_usage_error(negative_twist, command, tmp_path):
    args = {"validate": ["validate", negative_twist],
            "point": ["point", "--config", negative_twist, "--train", 1, "--elev", 2],
            "sweep": ["sweep", negative_twist, "-o", tmp_path / "o"]}[command]
    result = invoke(*args)
    assert result.exit_code == 2, result.output
    no_traceback(result)
    (line,) = error_lines(result)  # exactly one error line ...
    assert "guides.upper.stiffness.twist" in line  # ... naming the field ...
    assert "must be > 0" in line and "-3" in line  # ... and saying what is wrong
    assert not (tmp_path / "o").exists()  # nothing written


@pytest.mark.parametrize("command", ["validate", "point", "sweep"])
def test_missing_config_file_is_a_usage_error(tmp_path, command):
    missing = tmp_path / "nope.yaml"
    args = {"validate": ["validate", missing],
            "point": ["point", "--config", missing, "--train", 1, "--elev", 2],
            "sweep": ["sweep", missing, "-o", tmp_path / "o"]}[command]
    result = invoke(*args)
    assert result.exit_code == 2, result.output
    no_traceback(result)
    (line,) = error_lines(result)
    assert "nope.yaml" in line


@pytest.mark.parametrize("value", ["10:0:1", "a:b"])
def test_bad_train_range_names_the_option(tmp_path, value):
    result = invoke("sweep", EXAMPLE_PATH, "-o", tmp_path / "o", "--train", value)
    assert result.exit_code == 2, result.output
    no_traceback(result)
    (line,) = error_lines(result)
    assert "--train" in line
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("command", ["point", "sweep"])
def test_zero_jobs_is_rejected(tmp_path, command):
    args = {"point": ["point", "--train", 1, "--elev", 2, "--jobs", 0],
            "sweep": ["sweep", EXAMPLE_PATH, "-o", tmp_path / "o", "--jobs", 0]}[command]
    result = invoke(*args)
    assert result.exit_code == 2, result.output
    no_traceback(result)
    (line,) = error_lines(result)
    assert "--jobs" in line
