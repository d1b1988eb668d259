"""Slew trajectories from a file: a bad row is refused naming the row, good rows are taken as
floats.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from conftest import error_lines, invoke, no_traceback

from feedload.workflows.slew import TrajectoryError, check_trajectory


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
