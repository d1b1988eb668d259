"""Geometry that cannot work, through the CLI: a target out of reach, or unreachable within
the joint limits, fails per point with the numbers (the sweep's tables, its load map and
``feedload validate`` before any solve); the other guide is still solved.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from conftest import (
    SMALL_MOUNT_CHANGES,
    config_text,
    invoke,
    no_traceback,
    pose,
)

UPPER_START = np.array([0.10, 0.0, 1.80])


def upper_target(end_position, elevation_deg):
    """The example's elevation axis (point (0, 0, 2.6), direction -y) turning a point by
    the right-hand rule (Rodrigues, written out here)."""
    k = np.array([0.0, -1.0, 0.0])
    p = np.array([0.0, 0.0, 2.6])
    v = np.asarray(end_position, dtype=float) - p
    a = math.radians(elevation_deg)
    return p + v * math.cos(a) + np.cross(k, v) * math.sin(a) + k * (k @ v) * (1 - math.cos(a))


@pytest.mark.parametrize("case", ["unlimited slide", "axial limit"])
def test_target_out_of_reach_is_refused_per_point_with_the_numbers(tmp_path, case):
    if case == "unlimited slide":
        # the upper end 1 m higher; straight length 11 x 0.08 = 0.88 m, plus 5 %
        end, limits, available = [-0.15, 0.25, 3.45], None, 0.88 * 1.05
    else:
        # 0.27 m higher, slide limited to +-1 mm per joint: 0.88 + 11 x 0.001 m
        end, limits, available = [-0.15, 0.25, 2.72], {"axial": [-0.001, 0.001]}, 0.891
    changes = {"guides.upper.end": pose(end, [0, -0.6, 0.8], [1, 0, 0])}
    if limits:
        changes["guides.upper.limits"] = limits
    path = tmp_path / "far.yaml"
    path.write_text(config_text(changes))
    out = tmp_path / "out"
    result = invoke("sweep", path, "-o", out, "--train", "0:10:10", "--elev", "0:20:10",
                    "--jobs", 2, "--quiet")
    assert result.exit_code == 1, result.output  # failed cells
    no_traceback(result)
    loadmap = pd.read_parquet(out / "loadmap.parquet")
    assert len(loadmap) == 2 * 3 and not loadmap["ok"].any()
    assert loadmap["total_load_N"].isna().all()  # no load, never a NaN passed as one
    upper = pd.read_parquet(out / "upper.parquet")
    for row in upper.itertuples():
        distance = np.linalg.norm(upper_target(end, row.angle_deg) - UPPER_START)
        assert distance > available
        assert not row.ok and row.load_N != row.load_N  # null load
        assert "unreachable" in row.message
        assert f"{distance:.4f} m" in row.message and f"{available:.4f} m" in row.message
        assert ("axial limit" in row.message) == (case == "axial limit")
        cells = loadmap[loadmap["elevation_deg"] == row.angle_deg]
        assert all(row.message in message for message in cells["message"])
    # feedload validate says the same before any solve
    result = invoke("validate", path)
    assert result.exit_code == 1, result.output
    no_traceback(result)
    (line,) = [x for x in result.output.splitlines() if x.startswith("upper guide")]
    assert "UNREACHABLE" in line and f"available {available:.4f} m" in line
    grid = np.arange(-10.0, 86.0, 1.0)  # the config grid of the example
    worst = max(np.linalg.norm(upper_target(end, a) - UPPER_START) for a in grid)
    assert f"needs {worst:.4f} m" in line


TIGHT = {"bend_x": 0.5, "bend_y": 0.5, "twist": 0.5}


def test_limits_that_nothing_can_reach_within_fail_per_point(tmp_path):
    # the upper guide must turn its end by 36.9 deg (direction (0, -0.6, 0.8)) and
    # more with elevation; 11 joints of at most 0.5 deg in every rotation cannot
    path = tmp_path / "tight.yaml"
    # on the small mount: the verdict is geometric, the narrow search range only quicker
    path.write_text(config_text({**SMALL_MOUNT_CHANGES, "guides.upper.limits": TIGHT}))
    out = tmp_path / "out"
    result = invoke("sweep", path, "-o", out, "--train", "0:0:1", "--elev", "0:20:10",
                    "--jobs", 2, "--quiet")
    assert result.exit_code == 1, result.output
    no_traceback(result)
    upper = pd.read_parquet(out / "upper.parquet")
    assert len(upper) == 3 and not upper["ok"].any() and upper["load_N"].isna().all()
    assert all(m.startswith("unreachable within joint limits") for m in upper["message"])
    assert (upper["status"] == "not_reachable_within_limits").all()
    lower = pd.read_parquet(out / "lower.parquet")
    assert lower["ok"].all() and (lower["status"] == "ok").all()  # the other guide is fine
    loadmap = pd.read_parquet(out / "loadmap.parquet")
    assert not loadmap["ok"].any() and loadmap["total_load_N"].isna().all()
    assert all("upper: unreachable within joint limits" in m for m in loadmap["message"])
    assert (loadmap["status"] == "not_reachable_within_limits").all()
