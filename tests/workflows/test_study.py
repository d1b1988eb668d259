"""``feedload study``: design studies over config variants (feedload/workflows/study/).

The reference for every study row is a separate ``feedload sweep`` of the same variant,
written as its own config file (conftest's ``config_text``) and run through the CLI with the
same grid. The base is the example mount with its grid narrowed to 3 train x 3 elevation
angles (``SMALL_GRID``, also passed as ``--train``/``--elev``) to keep the suite fast.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from conftest import config_text, example_data, invoke

from feedload.config import ConfigError, example_config_path, parse_config
from feedload.errors import ArgumentError
from feedload.viz.study import plot_study
from feedload.workflows import study as studies

EXAMPLE_PATH = str(example_config_path())
GRID = ["--train", "-30:30:30", "--elev", "0:60:30"]
SPEEDS = [3.0, 3.5]
FRICTIONS = [0.1, 0.18, 0.25]
VARY = ["--vary", "chain.speed=3,3.5", "--vary", "chain.friction=0.1,0.18,0.25"]
MAP_FILES = ("loadmap", "lower", "upper", "attitudes")
# the example mount with its grid narrowed to the test grid: a sweep searches for minima over
# the config's whole grid range, so this keeps every sweep small
SMALL_GRID = {"grid.train": {"start": -30, "stop": 30, "step": 30},
              "grid.elevation": {"start": 0, "stop": 60, "step": 30}}


def ok(result):
    assert "Traceback" not in result.output, result.output
    assert result.exit_code == 0, result.output + repr(result.exception)
    return result


def variant_dirs(out):
    return sorted(p for p in (Path(out) / "variants").iterdir() if p.is_dir())


def without_wall_time(path):
    return pd.read_parquet(path).drop(columns="wall_time_s")


def ran_ids(output):
    return [line.split()[1] for line in output.splitlines() if line.startswith("  ran ")]


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    """Path of the example mount's config with the small grid (the study's base)."""
    path = tmp_path_factory.mktemp("base") / "naval30-small.yaml"
    path.write_text(config_text(SMALL_GRID))
    return str(path)


@pytest.fixture(scope="module")
def study_2x3(tmp_path_factory, base):
    """The 2 x 3 study of the example mount with two jobs: (directory, output). Its guides
    are shared, so 'auto' runs the 6 variants in process (SMALL_SHARED_STUDY)."""
    out = tmp_path_factory.mktemp("study") / "loky"
    result = ok(invoke("study", base, *VARY, *GRID, "--jobs", 2, "-o", out))
    return out, result.output


@pytest.fixture(scope="module")
def sweeps_2x3(tmp_path_factory):
    """Six separate ``feedload sweep`` runs, one per variant: {(speed, friction): dir}."""
    base = tmp_path_factory.mktemp("sweeps")
    out = {}
    for speed in SPEEDS:
        for friction in FRICTIONS:
            config = base / f"v{speed}-{friction}.yaml"
            config.write_text(config_text({**SMALL_GRID, "chain.speed": speed,
                                           "chain.friction": friction}))
            target = base / f"out-{speed}-{friction}"
            # --no-cache: a fresh solve, so that nothing the study's own process kept
            # (its branch sets and their belt-free tables) serves the reference too
            ok(invoke("sweep", config, *GRID, "--jobs", 1, "--no-cache", "-o", target))
            out[(speed, friction)] = target
    return out


# ----------------------------------------------------------------------------- agreement


def test_study_agrees_variant_by_variant_with_separate_sweeps(study_2x3, sweeps_2x3):
    out, output = study_2x3
    table = pd.read_parquet(out / "study.parquet")
    # product order, the last --vary fastest; ids v<index>-<hash>, sorted
    assert table["variant_id"].tolist() == sorted(table["variant_id"])
    assert table["index"].tolist() == list(range(6))
    assert list(zip(table["chain.speed"], table["chain.friction"])) == [
        (s, f) for s in SPEEDS for f in FRICTIONS]
    assert set(ran_ids(output)) == set(table["variant_id"])
    for row in table.to_dict("records"):
        sweep = sweeps_2x3[(row["chain.speed"], row["chain.friction"])]
        directory = out / "variants" / row["variant_id"]
        names = [p.stem for p in sweep.glob("*.parquet")]
        assert set(MAP_FILES) <= set(names)
        for name in names:  # the full maps are the sweep's, bit for bit
            pd.testing.assert_frame_equal(pd.read_parquet(directory / f"{name}.parquet"),
                                          pd.read_parquet(sweep / f"{name}.parquet"),
                                          check_exact=True)
        summary = json.loads((sweep / "summary.json").read_text())
        for key in ("max", "min"):
            extreme = summary[f"{key}_total_load"]
            assert row[f"{key}_total_load_N"] == extreme["load_N"]
            assert row[f"{key}_load_train_deg"] == extreme["train_deg"]
            assert row[f"{key}_load_elevation_deg"] == extreme["elevation_deg"]
        assert row["failed_cells"] == summary["failed_cells"] == 0
        for guide in ("lower", "upper"):
            frame = pd.read_parquet(sweep / f"{guide}.parquet")
            force = np.sqrt(sum(frame[f"reaction_force_{a}_N"] ** 2 for a in "xyz"))
            assert row[f"{guide}_max_reaction_force_N"] == pytest.approx(force.max(), rel=1e-15)
            assert row[f"{guide}_max_reaction_force_angle_deg"] == frame["angle_deg"][
                force.idxmax()]
            assert row[f"{guide}_max_joint_deg"] == frame["max_joint_deg"].max()
            assert row[f"{guide}_bistable_fraction"] == (frame["n_minima"] > 1).mean()
            assert row[f"{guide}_limit_active"] == (frame["active_limits"].map(len) > 0).any()
            assert row[f"{guide}_failed_angles"] == (~frame["ok"]).sum()
        assert row["wall_time_s"] > 0
        # the variant's config is the base with the two fields replaced
        variant = parse_config((directory / "config.yaml").read_text())
        assert (variant.chain.speed, variant.chain.friction) == (row["chain.speed"],
                                                                row["chain.friction"])
    # paper model: F0 = rho v^2 enters every cell, so the load grows with speed (a check
    # that the varied value reached the solve, independent of the sweeps above)
    slow, fast = table["chain.speed"] == 3.0, table["chain.speed"] == 3.5
    assert (table.loc[fast, "min_total_load_N"].to_numpy()
            > table.loc[slow, "min_total_load_N"].to_numpy() + 18.0 * (3.5**2 - 3**2) - 1e-9).all()


def test_each_variant_reaches_from_its_own_assembly_though_the_guides_are_shared(
        tmp_path):
    # Reference: a separate ``feedload sweep --no-cache`` of each variant (a fresh solve,
    # nothing shared). The four variants share both guides (assembly and chain are not
    # the solve's), so they run in one process on one branch set per guide, and the
    # belt-free parts of their tables are built once per branch set; the assembly decides
    # which branches are reachable, so those parts must not pass from one assembly
    # angle to the other. The maps, with their envelope columns, must equal the sweeps'.
    base = tmp_path / "base.yaml"
    base.write_text(config_text({**SMALL_GRID, "assembly": {"train": 0, "elevation": 0}}))
    out = tmp_path / "study"
    result = ok(invoke("study", base, "--vary", "assembly.train=-30,30", "--vary",
                       "chain.speed=3,3.5", *GRID, "-o", out))
    assert "one sweep per work unit" in result.output  # in process, on shared branch sets
    seen = []
    for directory in variant_dirs(out):
        config = directory / "config.yaml"
        sweep = tmp_path / f"sweep-{directory.name}"
        ok(invoke("sweep", config, *GRID, "--no-cache", "--jobs", 1, "-o", sweep))
        for name in (*MAP_FILES, "branches"):
            pd.testing.assert_frame_equal(pd.read_parquet(directory / f"{name}.parquet"),
                                          pd.read_parquet(sweep / f"{name}.parquet"),
                                          check_exact=True)
        envelope = json.loads((directory / "summary.json").read_text())["envelope"]
        assert envelope == json.loads((sweep / "summary.json").read_text())["envelope"]
        # not vacuous: the reach is worked out from the variant's own assembly angle
        # (a reach passed on from the other angle would name that one)
        assembly = parse_config(config.read_text()).assembly.train
        lower = envelope["guides"]["lower"]
        assert lower["assembly_angle_deg"] == lower["start_angle_deg"] == assembly
        seen.append(assembly)
    assert sorted(seen) == [-30.0, -30.0, 30.0, 30.0]


def test_study_parquet_metadata_names_the_plan(study_2x3, base):
    from feedload.io import read_metadata
    out, _ = study_2x3
    meta = read_metadata(out / "study.parquet")
    assert meta["study"]["fields"] == ["chain.speed", "chain.friction"]
    assert meta["study"]["design"] == "2 x 3"
    # the base config's values, as their canonical text (the file's layout is not kept)
    from feedload.config import load_config, parse_config
    assert parse_config(meta["config"]).to_dict() == load_config(base).to_dict()
    assert meta["units"]["max_total_load_N"] == "N"
    plan = json.loads((out / "study.json").read_text())
    assert [v["id"] for v in plan["variants"]] == sorted(
        p.name for p in variant_dirs(out))


def test_unit_sweep_and_job_count_give_identical_rows(base, study_2x3, tmp_path, monkeypatch):
    """One sweep at a time with its solver work on 2 threads, and one job: same values."""
    monkeypatch.setenv("FEEDLOAD_NO_CACHE", "1")  # every run solves (a cache hit is vacuous)
    out, _ = study_2x3
    reference = without_wall_time(out / "study.parquet")
    for extra in (["--unit", "sweep", "--jobs", 2], ["--jobs", 1]):
        target = tmp_path / "-".join(map(str, extra))
        ok(invoke("study", base, *VARY, *GRID, *extra, "--summary-only", "-o", target))
        pd.testing.assert_frame_equal(without_wall_time(target / "study.parquet"), reference)
        assert not list((target / "variants" / reference["variant_id"][0]).glob("*.parquet"))


def test_a_small_study_of_shared_guides_runs_in_process_as_the_workers_would(
        base, study_2x3, tmp_path):
    """'auto' runs a small chain-only study's variants one at a time in this process (each
    is a cache read and its loads); on two loky workers they give the same rows."""
    out, output = study_2x3
    assert "solving 2 guides shared by several variants once" in output
    assert "one sweep per work unit" in output
    result = ok(invoke("study", base, *VARY, *GRID, "--jobs", 2, "--unit", "variant",
                       "--summary-only", "-o", tmp_path / "workers"))
    assert "loky, 2 local workers, one variant per work unit" in result.output
    pd.testing.assert_frame_equal(without_wall_time(tmp_path / "workers" / "study.parquet"),
                                  without_wall_time(out / "study.parquet"))


def test_dask_local_cluster_gives_identical_study(base, study_2x3, tmp_path, monkeypatch):
    monkeypatch.setenv("FEEDLOAD_NO_CACHE", "1")  # every run solves (a cache hit is vacuous)
    distributed = pytest.importorskip("distributed")
    out, _ = study_2x3
    reference = without_wall_time(out / "study.parquet")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        address = cluster.scheduler_address
        result = ok(invoke("study", base, *VARY, *GRID, "--scheduler", address,
                           "-o", tmp_path / "dask"))
        assert "dask on tcp://" in result.output and "one variant per work unit" in result.output
        pd.testing.assert_frame_equal(without_wall_time(tmp_path / "dask" / "study.parquet"),
                                      reference)
        # one variant, fewer than the workers: its sweep's solver work spreads over the
        # cluster (the 'sweep' work unit); the same maps as the variant run whole
        result = ok(invoke("study", base, "--vary", "chain.speed=3.5", "--vary",
                           "chain.friction=0.18", *GRID, "--backend", "dask", "--scheduler",
                           address, "-o", tmp_path / "one"))
        assert "one sweep per work unit" in result.output
    (single,) = variant_dirs(tmp_path / "one")
    whole = out / "variants" / reference["variant_id"][4]  # speed 3.5, friction 0.18
    for name in MAP_FILES:
        pd.testing.assert_frame_equal(pd.read_parquet(single / f"{name}.parquet"),
                                      pd.read_parquet(whole / f"{name}.parquet"))


def _entries(directory):
    """The solve cache entries under a cache directory (io/cache.py: branches/*.npz)."""
    return sorted((Path(directory) / "branches").glob("*.npz"))


def test_dask_workers_use_the_studys_cache_setting_not_their_own(base, tmp_path,
                                                                  monkeypatch):
    """The rule (issue 28): ``--no-cache`` means no cache on every worker, and the study's
    cache directory is the one every worker uses. The worker processes are started with a
    cache directory of their own in their environment, as a remote cluster's workers have;
    so any entry found there was written by a worker that did not get the setting."""
    distributed = pytest.importorskip("distributed")
    ours, theirs = tmp_path / "ours", tmp_path / "theirs"
    monkeypatch.setenv("FEEDLOAD_CACHE_DIR", str(ours))
    # the lower guide's stiffness differs between the two variants: each variant's worker
    # solves its own lower guide (the upper guide is shared, solved once by the study)
    vary = ["--vary", "guides.lower.stiffness.bend_x=79,81"]
    # two workers: joblib runs a single-job Parallel in the calling process, not on the
    # cluster
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None,
                                  env={"FEEDLOAD_CACHE_DIR": str(theirs),
                                       "FEEDLOAD_NO_CACHE": "0"}) as cluster:
        address = cluster.scheduler_address
        off = ok(invoke("study", base, *vary, *GRID, "--scheduler", address, "--unit",
                        "variant", "--no-cache", "-o", tmp_path / "off"))
        assert len(ran_ids(off.output)) == 2
        assert _entries(ours) == [] and _entries(theirs) == []
        ok(invoke("study", base, *vary, *GRID, "--scheduler", address, "--unit", "variant",
                  "-o", tmp_path / "on"))
    assert _entries(theirs) == []
    # two lower guides (one per stiffness) and the shared upper guide: three solves
    assert len(_entries(ours)) == 3


def test_log_json_keeps_the_variant_lines_and_quiet_drops_them(base, study_2x3, tmp_path):
    """``--log-json`` moves the progress to JSON lines on stderr; the per-variant lines are
    results and stay on stdout. Only ``-q`` silences them."""
    logged = ok(invoke("study", base, *VARY, *GRID, "--log-json", "-o", tmp_path / "json"))
    assert len(ran_ids(logged.stdout)) == len(SPEEDS) * len(FRICTIONS)
    assert all(line.startswith("{") for line in logged.stderr.splitlines() if line.strip())
    quiet = ok(invoke("study", base, *VARY, *GRID, "-q", "-o", tmp_path / "quiet"))
    assert ran_ids(quiet.stdout) == []


# ----------------------------------------------------------------------------- resume


def test_resume_after_kill_runs_only_unfinished_variants(base, study_2x3, tmp_path):
    out, _ = study_2x3
    target = tmp_path / "killed"
    command = [sys.executable, "-m", "feedload", "study", base, *VARY, *GRID,
               "--jobs", "1", "-o", str(target)]
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 120
    try:
        while not list(target.glob("variants/*/row.json")):
            assert process.poll() is None, process.stderr.read().decode()
            assert time.monotonic() < deadline, "no variant finished in 120 s"
            time.sleep(0.02)
    finally:
        process.send_signal(signal.SIGKILL)
        process.wait()
    finished = sorted(p.parent.name for p in target.glob("variants/*/row.json"))
    assert 1 <= len(finished) < 6, finished
    stamps = {name: os.stat(target / "variants" / name / "row.json").st_mtime_ns
              for name in finished}
    assert not (target / "study.parquet").exists()

    # without --resume the directory is refused
    refused = invoke("study", base, *VARY, *GRID, "-o", target)
    assert refused.exit_code == 2 and "--resume" in refused.output

    result = ok(invoke("study", base, *VARY, *GRID, "--jobs", 1, "--resume",
                       "-o", target))
    everything = sorted(p.name for p in variant_dirs(out))
    missing = [name for name in everything if name not in finished]
    assert sorted(ran_ids(result.output)) == missing
    assert f"resume: {len(finished)} of 6 variants finished earlier" in result.output
    for name, stamp in stamps.items():  # finished variants untouched
        assert os.stat(target / "variants" / name / "row.json").st_mtime_ns == stamp
    pd.testing.assert_frame_equal(without_wall_time(target / "study.parquet"),
                                  without_wall_time(out / "study.parquet"))

    # a finished study resumes to nothing; a different plan is refused
    again = ok(invoke("study", base, *VARY, *GRID, "--resume", "-o", target))
    assert ran_ids(again.output) == [] and "running 0" in again.output
    other = invoke("study", base, "--vary", "chain.speed=3,4", *GRID, "--resume",
                   "-o", target)
    assert other.exit_code == 2 and "different study" in other.output


# ----------------------------------------------------------------------------- bad input


@pytest.mark.parametrize("vary, words", [
    ("chain.sped=3,4", ["unknown field 'chain.sped'", "speed", "fixed_guide_force"]),
    ("guides.middle.pieces=10", ["unknown field", "lower, upper"]),
    ("guides.lower.pieces=2.5", ["guides.lower.pieces takes integers", "'2.5'"]),
    ("guides.lower.pieces=10:20:2.5", ["takes integers", "'2.5'"]),
    ("chain.speed=abc", ["chain.speed takes numbers", "'abc'"]),
    ("chain.speed=3,,4", ["empty value"]),
    ("chain.speed=", ["no values"]),
    ("chain.speed=4:3:0.5", ["empty range", "stop 3 < start 4"]),
    ("chain.speed=3:4:0", ["step must be > 0"]),
    ("chain.speed=3:4", ["expected START:STOP:STEP"]),
    ("chain.speed=3,3", ["repeated value"]),
    ("chain.speed=inf", ["finite"]),
    ("chain", ["expected FIELD=VALUES"]),
    ("chain=3", ["chain is a section", "speed"]),
    ("gravity=1", ["gravity is a list of 3 numbers", "gravity.2"]),
    ("gravity.3=1", ["component 0..2"]),
    ("load_model=paper,euler", ["load_model takes one of paper, capstan", "'euler'"]),
    ("load_model=1:2:1", ["comma list, not a range"]),
    ("chain.speed.x=1", ["chain.speed is a value"]),
])
def test_bad_vary_is_a_clear_error(vary, words, tmp_path):
    result = invoke("study", EXAMPLE_PATH, "--vary", vary, *GRID, "-o", tmp_path / "out")
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.output
    error = [line for line in result.output.splitlines() if line.startswith("Error:")]
    assert len(error) == 1 and "--vary" in error[0], result.output
    for word in words:
        assert word in error[0], error[0]
    assert not (tmp_path / "out").exists()  # nothing ran, nothing written


def test_repeated_field_and_option_errors(tmp_path):
    twice = invoke("study", EXAMPLE_PATH, "--vary", "chain.speed=3", "--vary",
                   "chain.speed=4", "-o", tmp_path / "a")
    assert twice.exit_code == 2 and "varied twice" in twice.output
    seed = invoke("study", EXAMPLE_PATH, "--vary", "chain.speed=3", "--seed", 1)
    assert seed.exit_code == 2 and "--seed" in seed.output and "--sample" in seed.output
    sched = invoke("study", EXAMPLE_PATH, "--vary", "chain.speed=3", "--backend", "loky",
                   "--scheduler", "tcp://127.0.0.1:1", "-o", tmp_path / "b")
    assert sched.exit_code == 2 and "--scheduler needs --backend dask" in sched.output
    jobs = invoke("study", EXAMPLE_PATH, "--vary", "chain.speed=3", "--jobs", 0,
                  "-o", tmp_path / "c")
    assert jobs.exit_code == 2 and "--jobs" in jobs.output


def test_invalid_variants_are_listed_with_their_reason_and_skipped(base, tmp_path):
    # speed -1 fails the schema, 5 lower pieces (0.32 m) cannot reach the 1.80 m end
    result = ok(invoke("study", base, "--vary", "chain.speed=-1,3.5", "--vary",
                       "guides.lower.pieces=5,25", *GRID, "--summary-only",
                       "-o", tmp_path / "out"))
    lines = result.output.splitlines()
    assert "skipped 3 invalid variants:" in lines
    assert any("v0000-" in line and "chain.speed: must be > 0, got -1" in line
               for line in lines)
    assert any("v0002-" in line and "lower guide cannot reach its end" in line
               for line in lines)
    table = pd.read_parquet(tmp_path / "out" / "study.parquet")
    assert table["index"].tolist() == [3]
    assert table["guides.lower.pieces"].tolist() == [25]
    assert table["guides.lower.pieces"].dtype == np.int64
    plan = json.loads((tmp_path / "out" / "study.json").read_text())
    assert [v["index"] for v in plan["invalid"]] == [0, 1, 2]


# ----------------------------------------------------------------------------- the plan


def test_fields_resolve_optional_and_vector_paths():
    data = example_data()
    del data["gravity"]
    del data["chain"]["fixed_guide_force"]
    assert studies.field_kind(data, "gravity.1") == ("float", ())
    assert studies.field_kind(data, "chain.fixed_guide_force") == ("float", ())
    assert studies.field_kind(data, "guides.upper.limits.bend_y") == ("float", ())
    assert studies.field_kind(data, "guides.lower.pieces") == ("int", ())
    assert studies.field_kind(data, "guides.upper.stiffness.bend_y") == ("float", ())
    assert studies.field_kind(data, "guides.lower.moves_with")[0] == "choice"
    with pytest.raises(ConfigError, match="not set in the config"):
        studies.field_kind(data, "guides.lower.limits.axial.1")
    studies.set_field(data, "gravity.1", 0.5)
    studies.set_field(data, "guides.upper.limits.bend_y", 40.0)
    config = parse_config(yaml.safe_dump(data))
    assert config.gravity.tolist() == [0.0, 0.5, -9.80665]
    assert config.guides["upper"].limits.bend_y == 40.0
    assert config.guides["lower"].limits is None


def test_range_values_and_ids_are_stable():
    base = parse_config(config_text())
    plan = studies.plan_study(base, ["chain.speed=2.5:4.5:0.5", "guides.upper.pieces=11:13:2"])
    assert [v.values["chain.speed"] for v in plan.variants][::2] == [2.5, 3.0, 3.5, 4.0, 4.5]
    assert {v.values["guides.upper.pieces"] for v in plan.variants} == {11, 13}
    assert plan.design == "5 x 2"
    again = studies.plan_study(base, ["chain.speed=2.5:4.5:0.5", "guides.upper.pieces=11:13:2"])
    assert [v.id for v in again.variants] == [v.id for v in plan.variants]
    assert plan.variants[3].id.startswith("v0003-")
    assert studies.variant_id(3, {"chain.speed": 3.0}) == studies.variant_id(
        3, {"chain.speed": 3.0}) != studies.variant_id(3, {"chain.speed": 3.5})


def test_latin_hypercube_fills_each_stratum_once():
    base = parse_config(config_text())
    fields = ["chain.speed=2:4", "chain.friction=0.1:0.3:0.05", "guides.lower.pieces=24:27:1"]
    plan = studies.plan_study(base, fields, sample=8, seed=3)
    assert plan.design == "Latin hypercube of 8 (seed 3)"
    speeds = np.array([v.values["chain.speed"] for v in plan.variants])
    friction = np.array([v.values["chain.friction"] for v in plan.variants])
    pieces = [v.values["guides.lower.pieces"] for v in plan.variants]
    # one draw in each eighth of each interval (LHS), to the rounding of 6 digits
    assert sorted(np.floor((speeds - 2.0) / 2.0 * 8).astype(int)) == list(range(8))
    assert sorted(np.floor((friction - 0.1) / 0.2 * 8).astype(int)) == list(range(8))
    assert all(isinstance(p, int) for p in pieces)
    assert sorted(pieces) == [24, 24, 25, 25, 26, 26, 27, 27]  # 8 strata over 4 values
    same = studies.plan_study(base, fields, sample=8, seed=3)
    assert [v.values for v in same.variants] == [v.values for v in plan.variants]
    other = studies.plan_study(base, fields, sample=8, seed=4)
    assert [v.values for v in other.variants] != [v.values for v in plan.variants]
    with pytest.raises(ArgumentError, match="sample: must be an integer >= 1"):
        studies.plan_study(base, fields, sample=0)


def test_capstan_study_reports_both_models(base, tmp_path):
    from feedload.config import parse_range
    from feedload.workflows.sweep import run_sweep
    result = ok(invoke("study", base, "--vary", "chain.friction=0.18", *GRID,
                       "--model", "both", "--summary-only", "-o", tmp_path / "out"))
    assert "capstan max [N]" in result.output
    row = pd.read_parquet(tmp_path / "out" / "study.parquet").iloc[0]
    reference = run_sweep(parse_config(config_text(SMALL_GRID)),
                          train=parse_range("-30:30:30", "t"),
                          elevation=parse_range("0:60:30", "e"), model="both", workers=1)
    loadmap = reference.loadmap
    assert row["paper_max_total_load_N"] == row["max_total_load_N"] == loadmap[
        "total_load_N"].max()
    assert row["capstan_max_total_load_N"] == loadmap["tension_N"].max()
    at = loadmap["tension_N"].idxmax()
    assert (row["capstan_max_train_deg"], row["capstan_max_elevation_deg"]) == (
        loadmap["train_deg"][at], loadmap["elevation_deg"][at])
    # the capstan tension carries the belt's weight: about 430 N more than the paper load
    assert row["capstan_max_total_load_N"] > row["paper_max_total_load_N"] + 300
    assert row["slack_cells"] == 0


def test_plot_study_draws_each_field_and_the_2d_map(study_2x3, tmp_path):
    pytest.importorskip("matplotlib")
    out, _ = study_2x3
    (path,) = plot_study(out, output=tmp_path / "direct.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert path.stat().st_size > 10_000
    result = ok(invoke("plot", out))  # `feedload plot` on a study directory
    assert result.output.strip() == f"wrote {out / 'study-design_load_N.png'}"
    assert (out / "study-design_load_N.png").stat().st_size > 10_000


def test_a_variant_that_raises_is_reported_and_left_for_resume(base, tmp_path, monkeypatch):
    """A sweep that raises (here made to for speed 4 m/s; --jobs 1 runs in this process):
    that variant is reported and has no row.json, the other is written, exit code 1; a
    --resume retries only it."""
    import feedload.workflows.sweep
    real = feedload.workflows.sweep.run_sweep

    def failing(config, **kwargs):
        if config.chain.speed == 4.0:
            raise RuntimeError("solver exploded")
        return real(config, **kwargs)

    monkeypatch.setattr(feedload.workflows.sweep, "run_sweep", failing)
    args = ["study", base, "--vary", "chain.speed=3.5,4", "--train", "0:0:1", "--elev",
            "0:0:1", "--summary-only", "--jobs", 1, "-o", tmp_path / "out"]
    result = invoke(*args)
    assert result.exit_code == 1, result.output
    assert "Traceback" not in result.output
    assert "ERROR RuntimeError: solver exploded" in result.output
    table = pd.read_parquet(tmp_path / "out" / "study.parquet")
    assert table["chain.speed"].tolist() == [3.5]
    finished = sorted(p.parent.name for p in (tmp_path / "out").glob("variants/*/row.json"))
    assert finished == table["variant_id"].tolist()
    assert "raised an error and are not in study.parquet" in result.output
    monkeypatch.setattr(feedload.workflows.sweep, "run_sweep", real)
    again = ok(invoke(*args, "--resume"))
    assert len(ran_ids(again.output)) == 1 and "v0001-" in ran_ids(again.output)[0]
    assert pd.read_parquet(tmp_path / "out" / "study.parquet")["chain.speed"].tolist() == [
        3.5, 4.0]


def test_overwrite_replaces_an_earlier_study(base, tmp_path):
    target = tmp_path / "out"
    tiny = ["--train", "0:0:1", "--elev", "0:0:1", "--summary-only", "--jobs", 1, "-o", target]
    first = ok(invoke("study", base, "--vary", "chain.speed=3", *tiny))
    second = ok(invoke("study", base, "--vary", "chain.speed=3.5", "--overwrite", *tiny))
    (old,), (new,) = ran_ids(first.output), ran_ids(second.output)
    assert [p.name for p in variant_dirs(target)] == [new] != [old]
    table = pd.read_parquet(target / "study.parquet")
    assert table["chain.speed"].tolist() == [3.5]
    both = invoke("study", base, "--vary", "chain.speed=3", "--overwrite", "--resume",
                  *tiny)
    assert both.exit_code == 2 and "exclude each other" in both.output
