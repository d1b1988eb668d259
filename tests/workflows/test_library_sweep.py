"""A sweep made and written from a script is the sweep the CLI makes: the same summary
record, the same files, the same units, read back whole (issue 28).

These compare the library's result with what ``feedload sweep`` writes for the same mount
and with the schema (feedload/io/schema.py, the one list of columns and units); equal
solves give equal numbers, so loads are compared exactly.
"""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

import feedload
from feedload.io import schema
from feedload.io.checksums import SEAL
from feedload.io.sweepdir import SCHEMA_TABLE
from tests.conftest import invoke

#: what only a written summary.json has: the seal and the members' checksums
WRITTEN_ONLY = {"file_digests", SEAL}


@pytest.fixture(scope="module")
def library_sweep(small_mount):
    config = feedload.load_config(small_mount)
    calls = []
    result = feedload.run_sweep(config, progress=lambda *args: calls.append(args))
    return config, result, calls


def test_the_result_carries_the_run_record_that_summary_json_has(library_sweep, small_mount,
                                                                 tmp_path):
    _, result, _ = library_sweep
    out = tmp_path / "cli"
    done = invoke("sweep", small_mount, "-o", out, "--quiet")
    assert done.exit_code == 0, done.output
    written = json.loads((out / "summary.json").read_text())
    assert result.summary["run_id"] == result.run_id == written["run_id"]
    assert set(written) - set(result.summary) <= WRITTEN_ONLY
    assert set(result.summary) <= set(written)
    for key in ("grid_deg", "design_load", "load_extremes", "folds"):
        assert result.summary[key] == written[key], key
    assert pd.Timestamp(result.summary["created_utc"]).tzinfo is not None


def test_write_sweep_and_read_sweep_round_trip(library_sweep, tmp_path):
    config, result, _ = library_sweep
    directory = feedload.write_sweep(tmp_path / "lib", result)
    data = feedload.read_sweep(directory)
    assert data.run_id == result.run_id
    pd.testing.assert_frame_equal(data.loadmap, result.loadmap, check_categorical=False)
    for name in ("lower", "upper"):
        pd.testing.assert_frame_equal(data.guides[name], result.guides[name],
                                      check_categorical=False)
    # the stored config is the config that was solved
    assert data.config.chain.speed == config.chain.speed
    # the CLI reads a library-written directory like its own
    done = invoke("report", directory, "--limit", 1e6)
    assert done.exit_code == 0, done.output


def test_every_table_says_its_units(library_sweep, tmp_path):
    _, result, _ = library_sweep
    tables = {"loadmap": result.loadmap, **result.guides, "attitudes": result.attitudes,
              "branches": result.branches}
    for name, frame in tables.items():
        expected = schema.units(SCHEMA_TABLE[name], frame.columns)
        assert frame.attrs["units"] == expected, name
    assert result.loadmap.attrs["units"]["total_load_N"] == "N"
    data = feedload.read_sweep(feedload.write_sweep(tmp_path / "units", result))
    assert data.loadmap.attrs["units"] == result.loadmap.attrs["units"]


def test_active_limits_is_a_list_of_stop_records(library_sweep):
    _, result, _ = library_sweep
    for frame in result.guides.values():
        assert all(isinstance(value, list) for value in frame["active_limits"])


def test_one_progress_signature_for_every_workflow(library_sweep, small_mount):
    """run_sweep, solve_point and run_path all call progress(guide, stage, done, total)."""
    config, _, sweep_calls = library_sweep
    point_calls, path_calls = [], []
    feedload.solve_point(config, 10.0, 20.0, progress=lambda *a: point_calls.append(a))
    feedload.run_path(config, pd.DataFrame({"train_deg": [0.0, 10.0],
                                            "elevation_deg": [20.0, 20.0]}),
                      progress=lambda *a: path_calls.append(a))
    for calls in (sweep_calls, point_calls, path_calls):
        assert calls
        for guide, stage, done, total in calls:
            assert guide in ("lower", "upper") and isinstance(stage, str)
            assert 1 <= done <= total or (stage == "following the path" and done <= total)
        assert {c[0] for c in calls} == {"lower", "upper"}
    assert np.isfinite(pd.DataFrame(path_calls)[2].astype(float)).all()
