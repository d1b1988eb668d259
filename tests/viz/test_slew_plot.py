"""``feedload plot SLEW.parquet``: the picture of a slew, and the path table's run id.

References: docs/outputs.md (every Parquet file carries a run id, the digest of the run's
inputs, so equal inputs give equal ids and a changed input another id; each picture carries
the run id of what it shows), and the picture sizes of feedload.viz.figure.SIZES.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from conftest import invoke, one_line_error
from PIL import Image

from feedload.io import read_metadata, write_table
from feedload.viz import figure
from feedload.viz.slew import SNAP_COLOUR, slew_figure


def _path(config, out, train="0:20", elevation="10"):
    result = invoke("path", config, "--train", train, "--elev", elevation, "--steps", 3,
                    "-o", out, "--overwrite")
    assert result.exit_code == 0, result.output
    return read_metadata(out)


def test_a_path_table_has_a_run_id_of_its_inputs(small_mount, tmp_path):
    first = _path(small_mount, tmp_path / "a.parquet")
    again = _path(small_mount, tmp_path / "b.parquet")
    other = _path(small_mount, tmp_path / "c.parquet", train="0:10")
    assert first["table"] == "path"
    assert len(first["run_id"]) == 16
    assert again["run_id"] == first["run_id"]          # the same inputs
    assert other["run_id"] != first["run_id"]          # another trajectory


def test_plot_draws_a_slew_beside_its_table(small_mount, tmp_path):
    table_path = tmp_path / "slew.parquet"
    meta = _path(small_mount, table_path)
    result = invoke("plot", table_path)
    assert result.exit_code == 0, result.output
    png = tmp_path / "slew.png"
    assert f"wrote {png}" in result.output and "snaps marked" in result.output
    with Image.open(png) as image:
        assert image.size == figure.pixel_size("slew")
        assert image.text[figure.RUN_ID_KEY] == meta["run_id"]
    assert figure.png_run_id(png) == meta["run_id"]


def test_plot_refuses_a_table_that_is_no_slew(small_mount, tmp_path):
    table_path = tmp_path / "slew.parquet"
    meta = _path(small_mount, table_path)
    frame = pd.read_parquet(table_path)
    other = tmp_path / "loads.parquet"
    write_table(frame, other, {**meta, "table": "loadmap"})
    one_line_error(invoke("plot", other), "not a slew table", "'loadmap'")
    csv = tmp_path / "slew.csv"
    frame.to_csv(csv, index=False)
    one_line_error(invoke("plot", csv), "Parquet")
    one_line_error(invoke("plot", table_path, "--at", "0,10"), "--at", "sweep directory")


def test_the_snaps_are_drawn(small_mount, tmp_path):
    # a synthetic slew with one snap of the lower guide at row 3 (what a path table holds
    # there, docs/outputs.md): the snap line is drawn in its colour, absent without a snap
    rows = 5
    table = pd.DataFrame({
        "time_s": np.arange(rows, dtype=float), "train_deg": np.linspace(0, 8, rows),
        "elevation_deg": np.full(rows, 10.0),
        "lower_branch": pd.array([1, 1, 0, 0, 0], dtype="Int64"),
        "upper_branch": pd.array([0] * rows, dtype="Int64"),
        "lower_snap": [False, False, True, False, False], "upper_snap": [False] * rows,
        "paper_total_load_N": [400.0, 410.0, 380.0, 385.0, 390.0], "ok": [True] * rows})
    table["snap"] = table["lower_snap"]
    table["total_load_N"] = table["paper_total_load_N"]
    red = np.array([int(SNAP_COLOUR[i:i + 2], 16) for i in (1, 3, 5)])

    def snap_pixels(frame, name):
        path = figure.save_png(slew_figure(frame), tmp_path / name)
        with Image.open(path) as image:
            pixels = np.asarray(image.convert("RGB")).reshape(-1, 3).astype(int)
        return int((np.abs(pixels - red).sum(axis=1) < 30).sum())

    assert snap_pixels(table, "snap.png") > 100
    calm = table.assign(lower_snap=False, snap=False)
    assert snap_pixels(calm, "calm.png") == 0
