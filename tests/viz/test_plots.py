"""Pictures and the HTML report: every PNG for the example, tiny, single-angle, failing,
bistable and huge grids; the report is self-contained; Chromium renders it (when installed).
"""

from __future__ import annotations

import base64
import json
import shutil
import subprocess
import time
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner
from PIL import Image

from feedload.cli.group import main
from feedload.io import SEAL, read_metadata, write_json, write_table
from feedload.io.sweepdir import read_sweep
from feedload.loads import circle_curvature
from feedload.reading import shapes_from_table
from feedload.testing.kinematics import axis_rotation
from feedload.viz import attitude, figure, loadmap, plots
from feedload.viz import guide as guide_pictures

STANDARD = {"loadmap.png": "loadmap", "lower_vs_train.png": "guide",
            "upper_vs_elevation.png": "guide"}


def sweep(config, directory, *options):
    """``feedload sweep config -o directory --quiet --plots`` plus ``options``."""
    result = CliRunner().invoke(main, ["sweep", config, "-o", str(directory), "--quiet",
                                       "--plots", *options])
    assert result.exit_code == 0, result.output
    return Path(directory)


def check_png(path, kind):
    """The PNG opens, has the size of its kind and is not blank (> 16 distinct colours)."""
    with Image.open(path) as image:
        assert image.format == "PNG"
        assert image.size == figure.pixel_size(kind), (path, image.size)
        pixels = np.asarray(image.convert("RGB")).reshape(-1, 3)
    colours = np.unique(pixels[::7], axis=0)
    assert len(colours) > 16, (path, len(colours))
    return colours


def check_standard_plots(directory, extra_attitudes=0):
    folder = Path(directory) / "plots"
    for name, kind in STANDARD.items():
        check_png(folder / name, kind)
    attitudes = sorted(folder.glob("attitude_T*_E*.png"))
    assert len(attitudes) == 1 + extra_attitudes
    for path in attitudes:
        check_png(path, "attitude")
    return attitudes


class _Tags(HTMLParser):
    def __init__(self):
        super().__init__()
        self.tags = []

    def handle_starttag(self, tag, attrs):
        self.tags.append((tag, dict(attrs)))


def check_report(directory):
    """report.html parses; every image is an embedded PNG; nothing refers outside the file."""
    text = (Path(directory) / "report.html").read_text(encoding="utf-8")
    parser = _Tags()
    parser.feed(text)
    parser.close()
    tags = parser.tags
    images = [attrs for tag, attrs in tags if tag == "img"]
    assert len(images) == len(list((Path(directory) / "plots").glob("*.png")))
    for attrs in images:
        src = attrs["src"]
        assert src.startswith("data:image/png;base64,")
        assert base64.b64decode(src.split(",", 1)[1])[:8] == b"\x89PNG\r\n\x1a\n"
    assert not [tag for tag, _ in tags if tag in ("script", "link", "iframe", "object")]
    for tag, attrs in tags:
        for key, value in attrs.items():
            if key in ("src", "href", "action", "srcset", "style") and value:
                assert "http:" not in value and "https:" not in value and "//" not in \
                    value.split(",", 1)[0], (tag, key, value[:80])
    assert "url(" not in text and "@import" not in text
    return text


# ----------------------------------------------------------------------------- fixtures


@pytest.fixture(scope="module")
def tiny(tmp_path_factory, small_mount):
    """A 5 x 3 sweep of the small mount, with its pictures."""
    return sweep(small_mount, tmp_path_factory.mktemp("tiny") / "out", "--train", "-20:20:10",
                 "--elev", "0:20:10", "--jobs", "1")


@pytest.fixture(scope="module")
def example(tmp_path_factory, example_sweep):
    """A copy of the example's full 1 deg sweep, with its pictures and the time they take."""
    directory = tmp_path_factory.mktemp("example") / "out"
    shutil.copytree(example_sweep[0], directory)
    started = time.process_time()
    written = plots.make_plots(directory)
    return directory, written, time.process_time() - started


def unsealed(summary):
    """A summary edited here, as a set made by hand: without the checksum and the members'
    digests that feedload's own sets carry (an unsealed set is read unchecked)."""
    return {k: v for k, v in summary.items() if k not in (SEAL, "file_digests")}


def _copy(directory, target):
    shutil.copytree(directory, target)
    shutil.rmtree(target / "plots", ignore_errors=True)
    (target / "report.html").unlink(missing_ok=True)
    return target


# ----------------------------------------------------------------------------- sweeps


def test_tiny_sweep_plots_and_report(tiny):
    attitude, = check_standard_plots(tiny)
    summary = json.loads((tiny / "summary.json").read_text())
    best = summary["design_load"]   # the attitude picture is of the design value's cell
    assert attitude.name == f"attitude_T{best['train_deg']:g}_E{best['elevation_deg']:g}.png"
    text = check_report(tiny)
    assert f"{best['load_N']:.4f} N" in text
    assert "naval30" in text or "linear_density" in text    # the config is in it


def test_example_sweep_plots_quickly(example):
    directory, written, cpu_s = example
    assert [p.name for p in written[:3]] == list(STANDARD)
    check_standard_plots(directory)
    # no per-cell Python loops: the 361 x 96 map and all pictures in a few CPU seconds
    assert cpu_s < 10.0, cpu_s


def test_example_report(example):
    directory, _, _ = example
    result = CliRunner().invoke(main, ["report", str(directory)])
    assert result.exit_code == 0, result.output
    text = check_report(directory)
    assert "Lower guide, against train" in text and "Upper guide, against elevation" in text


@pytest.mark.parametrize("options", [("--train", "-20:20:10", "--elev", "30:30:1"),
                                     ("--train", "45:45:1", "--elev", "0:20:10"),
                                     ("--train", "45:45:1", "--elev", "30:30:1")],
                         ids=["single-elevation", "single-train", "single-cell"])
def test_single_angle_axis(tmp_path, small_mount, options):
    directory = sweep(small_mount, tmp_path / "out", *options, "--jobs", "1")
    check_standard_plots(directory)
    check_report(directory)


def test_plot_command_with_directions(tiny, tmp_path):
    directory = _copy(tiny, tmp_path / "copy")
    # 10,20 is on the grid (taken from attitudes.parquet); 5,7 is not (solved afresh)
    result = CliRunner().invoke(main, ["plot", str(directory), "--at", "10,20",
                                       "--at=-5,7", "--jobs", "1"])
    assert result.exit_code == 0, result.output
    names = {p.name for p in check_standard_plots(directory, extra_attitudes=2)}
    assert {"attitude_T10_E20.png", "attitude_T-5_E7.png"} <= names
    assert not (directory / "report.html").exists()


def test_a_new_set_of_pictures_leaves_none_of_the_old_one(tiny, small_mount, tmp_path):
    # an --at picture, and a guide picture of a guide renamed since, belong to the earlier
    # set: the next `plot`, or a new `sweep --plots`, leaves only its own pictures
    directory = _copy(tiny, tmp_path / "copy")
    plots_dir = directory / "plots"
    result = CliRunner().invoke(main, ["plot", str(directory), "--at", "10,20", "-j", "1"])
    assert result.exit_code == 0, result.output
    assert (plots_dir / "attitude_T10_E20.png").is_file()
    shutil.copy(plots_dir / "lower_vs_train.png", plots_dir / "feeder_vs_train.png")
    (plots_dir / "notes.png").write_bytes(b"not feedload's")   # left alone
    result = CliRunner().invoke(main, ["plot", str(directory), "-j", "1"])
    assert result.exit_code == 0, result.output
    drawn = {p.name for p in plots_dir.iterdir()}
    summary = json.loads((directory / "summary.json").read_text())
    best = summary["design_load"]
    assert drawn == set(STANDARD) | {
        "envelope.png", f"attitude_T{best['train_deg']:g}_E{best['elevation_deg']:g}.png",
        "notes.png"}
    result = CliRunner().invoke(main, ["plot", str(directory), "--at", "10,20", "-j", "1"])
    assert result.exit_code == 0, result.output
    sweep(small_mount, directory, "--train", "-20:20:10", "--elev", "0:20:10", "--jobs", "1",
          "--overwrite")
    assert not (plots_dir / "attitude_T10_E20.png").exists()
    check_standard_plots(directory)
    assert (plots_dir / "notes.png").is_file()


@pytest.mark.parametrize("command", ["plot", "report"])
def test_plot_and_report_refuse_a_directory_another_run_holds(tiny, tmp_path, command):
    import os

    from feedload.io import outdir
    directory = _copy(tiny, tmp_path / "copy")
    with outdir.claim(directory) as lock:          # a live holder: this process
        result = CliRunner().invoke(main, [command, str(directory), "-j", "1"])
        assert result.exit_code == 2, result.output
        assert "in use by another feedload run" in result.output
        assert f"pid {os.getpid()}" in result.output
        assert lock.path.exists()
    assert not (directory / "plots").exists() and not (directory / "report.html").exists()
    result = CliRunner().invoke(main, [command, str(directory), "-j", "1"])
    assert result.exit_code == 0, result.output
    assert not (directory / outdir.LOCK_NAME).exists()


def test_plot_command_errors(tmp_path):
    result = CliRunner().invoke(main, ["plot", str(tmp_path)])
    assert result.exit_code == 2 and "loadmap.parquet not found" in result.output
    result = CliRunner().invoke(main, ["plot", str(tmp_path), "--at", "45"])
    assert result.exit_code == 2 and "TRAIN,ELEV" in result.output


def test_point_plot(tmp_path):
    path = tmp_path / "shape.png"
    result = CliRunner().invoke(main, ["point", "--train", "45", "--elev", "30", "--json",
                                       "--plot", str(path), "--jobs", "1"])
    assert result.exit_code == 0, result.output
    json.loads(result.stdout)           # --plot keeps stdout pure JSON
    check_png(path, "attitude")
    result = CliRunner().invoke(main, ["point", "--train", "45", "--elev", "30",
                                       "--plot", str(tmp_path / "shape.jpg")])
    assert result.exit_code == 2 and "--plot" in result.output


# ----------------------------------------------------------------------------- synthetic


def test_failed_cells_are_drawn(tiny, tmp_path):
    """A failed train angle, a failed elevation and one failed cell: plots and report."""
    directory = _copy(tiny, tmp_path / "failed")
    meta = read_metadata(directory / "loadmap.parquet")
    loadmap = pd.read_parquet(directory / "loadmap.parquet")
    bad = (loadmap["train_deg"] == 10) | (loadmap["elevation_deg"] == 10) \
        | ((loadmap["train_deg"] == -20) & (loadmap["elevation_deg"] == 0))
    loadmap.loc[bad, "ok"] = False
    loadmap.loc[bad, "total_load_N"] = np.nan
    write_table(loadmap, directory / "loadmap.parquet", meta)
    lower = pd.read_parquet(directory / "lower.parquet")
    lower.loc[lower["angle_deg"] == 10, ["ok", "message"]] = [False, "no minimum found"]
    lower.loc[lower["angle_deg"] == 10, "load_N"] = np.nan
    write_table(lower, directory / "lower.parquet", meta)
    summary = json.loads((directory / "summary.json").read_text())
    summary["failed_cells"] = int(bad.sum())
    summary["failed_points"] = [{"guide": "lower", "angle_deg": 10.0,
                                 "message": "no minimum found"}]
    write_json(unsealed(summary), directory / "summary.json")
    result = CliRunner().invoke(main, ["report", str(directory)])
    assert result.exit_code == 0, result.output
    check_standard_plots(directory)
    text = check_report(directory)
    assert "no minimum found" in text and "class='failed'" in text
    # the hatching is drawn in the failure colour
    colours = check_png(directory / "plots" / "loadmap.png", "loadmap")
    red = np.array([int(figure.FAILED_COLOUR[i:i + 2], 16) for i in (1, 3, 5)])
    assert (np.abs(colours.astype(int) - red).sum(axis=1) < 30).any()


def test_branches_and_folds(tiny, tmp_path):
    """With branches.parquet and folds in summary.json, every branch and fold is drawn."""
    directory = _copy(tiny, tmp_path / "branches")
    rows = []
    for guide in ("lower", "upper"):
        frame = pd.read_parquet(directory / f"{guide}.parquet")
        angle = frame["angle_deg"].to_numpy()
        for branch, shift in ((0, 0.0), (1, 0.7)):
            keep = angle <= np.median(angle) if branch else np.ones(angle.size, bool)
            rows.append(pd.DataFrame({
                "guide": guide, "branch_id": branch, "angle_deg": angle[keep],
                "energy_J": frame["energy_J"].to_numpy()[keep] + shift,
                "friction_N": frame["friction_N"].to_numpy()[keep] + shift,
                "load_N": frame["load_N"].to_numpy()[keep] + shift,
                "stable": ~(branch & (angle[keep] == np.median(angle)))}))
    # with the sweep's metadata (its run id): a table of another run is refused
    write_table(pd.concat(rows, ignore_index=True), directory / "branches.parquet",
                read_metadata(directory / "loadmap.parquet"))
    summary = json.loads((directory / "summary.json").read_text())
    summary["folds"] = [{"guide": "lower", "angle_deg": 1.5, "branch_id": 1,
                         "lands_on_branch_id": 0, "energy_released_J": 0.71,
                         "load_jump_N": -0.7}]
    summary["bistable_ranges"] = {"lower": [[-20.0, 0.0]], "upper": [[0.0, 10.0]]}
    write_json(unsealed(summary), directory / "summary.json")
    result = CliRunner().invoke(main, ["report", str(directory)])
    assert result.exit_code == 0, result.output
    check_standard_plots(directory)
    text = check_report(directory)
    assert "Folds" in text and "0.71" in text and "-20 .. 0" in text


def test_huge_grid(tiny, tmp_path):
    """3601 x 951 cells (synthetic loads, real metadata): the map stays quick and readable."""
    directory = tmp_path / "huge"
    directory.mkdir()
    meta = read_metadata(tiny / "loadmap.parquet")
    train = np.round(np.linspace(-180, 180, 3601), 10)
    elevation = np.round(np.linspace(-10, 85, 951), 10)
    t, e = np.meshgrid(train, elevation, indexing="ij")
    ok = np.ones(t.shape, bool)
    ok[1000:1030] = False
    ok[:, 400:402] = False
    ok[2000:2002, 100:104] = False
    total = 400 + 5 * np.cos(np.radians(t)) ** 2 + 10 * np.sin(np.radians(e + 20))
    write_table(pd.DataFrame({"train_deg": t.ravel(), "elevation_deg": e.ravel(),
                              "lower_load_N": total.ravel() - 100, "upper_load_N": 100.0,
                              "total_load_N": np.where(ok, total, np.nan).ravel(),
                              "ok": ok.ravel(), "message": ""}),
                directory / "loadmap.parquet", meta)
    for name, angle in (("lower", train), ("upper", elevation)):
        frame = pd.read_parquet(tiny / f"{name}.parquet")
        frame = frame.iloc[np.arange(angle.size) % len(frame)].reset_index(drop=True)
        frame["angle_deg"] = angle
        write_table(frame, directory / f"{name}.parquet", meta)
    data = read_sweep(directory)
    started = time.process_time()
    loadmap.plot_loadmap(data, directory / "plots" / "loadmap.png")
    guide_pictures.plot_guide(data, "lower", directory / "plots" / "lower_vs_train.png")
    assert time.process_time() - started < 15.0
    check_png(directory / "plots" / "loadmap.png", "loadmap")
    check_png(directory / "plots" / "lower_vs_train.png", "guide")


# ----------------------------------------------------------------------------- geometry


def test_attitude_in_ship_frame(example):
    """Turned into the ship frame, the upper guide starts where the lower guide ends."""
    directory, _, _ = example
    data = read_sweep(directory)
    config = data.config
    for train_deg, elevation_deg in ((154.0, 15.0), (-90.0, 60.0), (0.0, -10.0)):
        shapes = shapes_from_table(data.attitudes, config, train_deg, elevation_deg)
        lower = attitude.ship_frame_shape(config, "lower", shapes["lower"], train_deg)
        upper = attitude.ship_frame_shape(config, "upper", shapes["upper"], train_deg)
        np.testing.assert_allclose(lower[0][-1], upper[0][0], atol=1e-9)
        np.testing.assert_allclose(lower[1][-1], upper[1][0], atol=1e-9)   # belt direction
        np.testing.assert_allclose(lower[2][-1], upper[2][0], atol=1e-9)   # normal
        # the feed port is the upper guide's end pose turned by elevation, then by train
        axis = config.mount.elevation_axis
        end = np.asarray(config.guides["upper"].end.position, dtype=float)
        turret = axis.point + axis_rotation(axis.direction, np.radians(elevation_deg)) @ (
            end - axis.point)
        train_axis = config.mount.train_axis
        ship = train_axis.point + axis_rotation(train_axis.direction, np.radians(train_deg)) @ (
            turret - train_axis.point)
        np.testing.assert_allclose(upper[0][-1], ship, atol=1e-9)


def test_piece_curvature():
    angle = np.linspace(0, np.pi / 2, 9)
    arc = np.stack([0.5 * np.cos(angle), 0.5 * np.sin(angle), np.zeros(9)], axis=1)
    kappa = attitude.piece_curvature(arc)
    assert kappa[0] == kappa[-1] == 0.0
    np.testing.assert_allclose(kappa[1:-1], 2.0, rtol=1e-12)
    np.testing.assert_allclose(kappa[1:-1], circle_curvature(arc))


def test_block_mean_and_grid():
    values = np.arange(12.0).reshape(4, 3)
    values[0, 0] = np.nan
    reduced = loadmap.block_mean(values, 2, 2)
    np.testing.assert_allclose(reduced, [[(1 + 3 + 4) / 3, (2 + 5) / 2],
                                         [(6 + 7 + 9 + 10) / 4, (8 + 11) / 2]])
    frame = pd.DataFrame({"train_deg": [0.0, 0.0, 10.0], "elevation_deg": [0.0, 5.0, 0.0],
                          "total_load_N": [1.0, 2.0, 3.0], "ok": [True, False, True]})
    train, elevation, grid, ok = loadmap.load_grid(frame)
    assert train.tolist() == [0.0, 10.0] and elevation.tolist() == [0.0, 5.0]
    assert grid[0, 0] == 1.0 and np.isnan(grid[0, 1]) and np.isnan(grid[1, 1])
    assert ok.tolist() == [[True, False], [True, False]]


def test_a_config_in_the_metadata_that_does_not_parse_is_a_damaged_file(tiny, tmp_path):
    # the attitude pictures need the config the files carry; a tag that would run code,
    # or a value out of range, makes the directory damaged (one line, exit 2), never a
    # run without the pictures
    import pyarrow.parquet as pq

    for name, edit in (("tag", lambda text: text.replace(
            "load_model: paper", "load_model: !!python/object/apply:os.system ['touch x']")),
                       ("range", lambda text: text.replace("piece_length: 0.08",
                                                           "piece_length: -0.08"))):
        directory = _copy(tiny, tmp_path / name)
        for path in directory.glob("*.parquet"):
            table = pq.read_table(path)
            stored = json.loads(table.schema.metadata[b"feedload"])
            assert edit(stored["config"]) != stored["config"]
            stored["config"] = edit(stored["config"])
            schema_metadata = {**table.schema.metadata, b"feedload": json.dumps(stored).encode()}
            pq.write_table(table.replace_schema_metadata(schema_metadata), path)
        # feedload's own set records every member's SHA-256: the edit is told by that
        result = CliRunner().invoke(main, ["plot", str(directory), "--at", "5,5", "-j", "1"])
        assert result.exit_code == 2, result.output
        assert "loadmap.parquet was changed after feedload wrote it" in result.output
        # a set without the digests (made by hand): told by the config itself
        summary = json.loads((directory / "summary.json").read_text())
        write_json(unsealed(summary), directory / "summary.json")
        result = CliRunner().invoke(main, ["plot", str(directory), "--at", "5,5", "-j", "1"])
        assert result.exit_code == 2, result.output
        assert "damaged feedload metadata" in result.output and "Traceback" not in result.output
        assert not (Path.cwd() / "x").exists()


def test_config_from_metadata(tiny):
    data = read_sweep(tiny)
    assert data.config is not None
    assert data.config.canonical_text == data.metadata["config"]
    assert data.moves_with("lower") == "train" and data.moves_with("upper") == "elevation"


# ----------------------------------------------------------------------------- browser


@pytest.mark.skipif(shutil.which("chromium") is None, reason="chromium is not installed")
def test_report_renders_in_chromium(tiny, tmp_path):
    screenshot = tmp_path / "report.png"
    command = ["chromium", "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
               "--no-first-run", "--disable-background-networking",
               "--disable-component-update", "--disable-sync",
               f"--user-data-dir={tmp_path / 'profile'}", f"--screenshot={screenshot}",
               "--window-size=1200,2000", (tiny / "report.html").resolve().as_uri()]
    subprocess.run(command, check=True, timeout=120, capture_output=True)
    with Image.open(screenshot) as image:
        assert image.size == (1200, 2000)
        pixels = np.asarray(image.convert("RGB"))
    assert len(np.unique(pixels.reshape(-1, 3)[::5], axis=0)) > 16
    # the page is not blank white: text and the first picture are on screen
    assert (pixels.min(axis=2) < 128).mean() > 0.01
