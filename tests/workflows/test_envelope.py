"""Design envelope: reachable branches from the assembly state, the envelope map, the witness.

The constructed mount is the clamped compressed strip of test_branches.py (13 pieces of
0.08 m, soft in-plane bending, end turned about the y axis through the end point) made
asymmetric by moving its end 0.03 m along +x. Its two bows then no longer mirror each other:

- bow A exists from -40 deg up to a fold at about +31.5 deg (moving up it snaps onto B);
- bow B exists from a fold at about -27.6 deg (moving down it snaps onto A) up to +40 deg;
- between the folds both exist, and near +28 deg bow A loads the mechanism about 40 N more
  than bow B, the lowest minimum there.

Assembled at train +36 deg (only B exists there) the guide reaches A only through the fold at
-27.6 deg: the known answer is that the envelope holds A's loads beyond that fold, and the
worst cell (A near its own fold, about +28 deg) needs exactly that one snap. The upper guide is
the example's, over elevations 20..40 deg, where it has four branches and no fold: only the
one it is assembled on is reachable.

Reference values come from the branch structure (which branch exists where, from the sweep's
own branch table and fold list), from the rule of the envelope applied by hand to that table,
and from ``feedload path``, which follows the guides by continuation and descent without using
the envelope code. Tolerances: 1e-9 relative where the same certified minimum's load is
computed by two code paths (both hold the end pose to 1e-12 and differ in round-off only).
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner
from conftest import asymmetric_strip, config_text, error_lines, no_traceback
from PIL import Image

from feedload.cli.group import main
from feedload.config import ConfigError, GridAxis, parse_config
from feedload.mount import guide_load, problems, search_range
from feedload.solver import solve_branches
from feedload.solver.pieces import piece_frames
from feedload.viz.figure import pixel_size
from feedload.workflows.envelope import reachable_branches
from feedload.workflows.slew import follow, run_path, slew
from feedload.workflows.sweep import run_sweep
from feedload.workflows.witness import guide_route

STRIP_TEXT = config_text(asymmetric_strip())
STRIP = parse_config(STRIP_TEXT)


@pytest.fixture(scope="module")
def strip_result():
    return run_sweep(STRIP, workers=1)


@pytest.fixture(scope="module")
def bows(strip_result):
    """(A, B, fold up, fold down): bow A ends moving up, bow B ends moving down."""
    folds = [f for f in strip_result.summary["folds"] if f["guide"] == "lower"]
    up = [f for f in folds if f["moving"] == "up"]
    down = [f for f in folds if f["moving"] == "down"]
    assert len(up) == 1 and len(down) == 1, folds
    up, down = up[0], down[0]
    assert 30.0 < up["angle_deg"] < 33.0 and -29.0 < down["angle_deg"] < -26.0
    # the bows swap at the folds (as the symmetric strip's do)
    assert up["lands_on_branch_id"] == down["branch_id"]
    assert down["lands_on_branch_id"] == up["branch_id"]
    return up["branch_id"], down["branch_id"], up, down


def branch_loads(result, guide):
    """Branch table of one guide: angle -> {branch id: paper load [N]}."""
    table = result.branches[result.branches["guide"] == guide]
    out = {}
    for row in table.itertuples():
        out.setdefault(float(row.angle_deg), {})[int(row.branch_id)] = float(row.load_N)
    return out


# ----------------------------------------------------------------------------- config


def test_assembly_defaults_to_zero_and_is_validated(tmp_path):
    # Reference: the schema, assembly: {train: 0, elevation: 0} by default, angles in
    # degrees within the grid's range, errors naming the field and the range.
    default = parse_config(config_text())
    assert (default.assembly.train, default.assembly.elevation) == (0.0, 0.0)
    assert (STRIP.assembly.train, STRIP.assembly.elevation) == (36.0, 30.0)
    cases = [
        ({"train": 200}, ("assembly.train: must be within the grid's train range -180..180 "
                          "[deg], got 200")),
        ({"elevation": -20.5}, ("assembly.elevation: must be within the grid's elevation "
                                "range -10..85 [deg], got -20.5")),
        ({"elevation": "up"}, "assembly.elevation: must be a number, got 'up'"),
        ({"roll": 1}, "assembly.roll: unknown key; allowed: elevation, train"),
    ]
    for value, message in cases:
        with pytest.raises(ConfigError) as err:
            parse_config(config_text({"assembly": value}))
        assert str(err.value) == message
    bad = tmp_path / "bad.yaml"
    bad.write_text(config_text({"assembly": {"train": 200}}), encoding="utf-8")
    result = CliRunner().invoke(main, ["validate", str(bad)])
    assert result.exit_code == 2
    no_traceback(result)
    assert len(error_lines(result)) == 1 and "assembly.train" in error_lines(result)[0]


# ----------------------------------------------------------------------------- a fold that leads to a higher load


def test_constructed_fold_lands_on_higher_load_branch(strip_result, bows):
    a, b, up, _ = bows
    envelope = strip_result.summary["envelope"]
    lower = envelope["guides"]["lower"]
    # at +36 deg only bow B exists: the guide is fitted on it
    assert lower["start_branches"] == [b]
    # closure: B ends moving down at -27.6 deg and lands on A, so both are reachable, and
    # A's witness is exactly that one fold
    assert lower["reachable_branches"] == sorted([a, b])
    assert lower["unreachable_stable_branches"] == []
    assert lower["witness"][str(b)]["folds"] == []
    assert [(s["from_branch"], s["to_branch"], s["moving"])
            for s in lower["witness"][str(a)]["folds"]] == [(b, a, "down")]
    assert envelope["complete"] and envelope["train_wraps"] is False

    # per train angle: the envelope is the larger load of the bows present there
    loads = branch_loads(strip_result, "lower")
    frame = strip_result.guides["lower"]
    for row in frame.itertuples():
        present = loads[row.angle_deg]
        assert set(present) <= {a, b}
        assert row.reachable_max_load_N == pytest.approx(max(present.values()), rel=1e-9)
        assert row.reachable_max_branch == max(present, key=present.get)
    # beyond the fold (between the folds, B lowest): A's load is in the envelope, about
    # 40 N over the lowest minimum at +28 deg (observed 40.3 N; > 30 N is the check)
    at28 = frame.set_index("angle_deg").loc[28.0]
    assert at28.branch_id == b and at28.reachable_max_branch == a
    assert at28.reachable_max_load_N - at28.load_N > 30.0
    # past +31.5 deg only B exists: the envelope is the lowest-branch load there
    beyond = frame[frame["angle_deg"] > up["angle_deg"]]
    np.testing.assert_allclose(beyond["reachable_max_load_N"], beyond["load_N"], rtol=1e-12)

    # the map: the sum of the two guides' reachable maxima (paper model); the upper guide
    # is assembled on its lowest branch and has no fold in 20..40 deg, so its maximum is
    # its lowest-branch load
    upper = strip_result.guides["upper"].set_index("angle_deg")
    upper_reach = envelope["guides"]["upper"]
    assert upper_reach["reachable_branches"] == upper_reach["start_branches"]
    assert len(upper_reach["unreachable_stable_branches"]) >= 1
    np.testing.assert_allclose(upper["reachable_max_load_N"], upper["load_N"], rtol=1e-12)
    lower_max = frame.set_index("angle_deg")["reachable_max_load_N"]
    loadmap = strip_result.loadmap
    expected = (lower_max.loc[loadmap["train_deg"]].to_numpy()
                + upper["reachable_max_load_N"].loc[loadmap["elevation_deg"]].to_numpy())
    np.testing.assert_allclose(loadmap["envelope_total_load_N"], expected, rtol=1e-12)
    assert loadmap["envelope_ok"].all()
    np.testing.assert_allclose(loadmap["envelope_excess_N"],
                               loadmap["envelope_total_load_N"] - loadmap["total_load_N"],
                               rtol=0, atol=1e-9)
    worst = envelope["models"]["paper"]["max"]
    assert worst["lower_branch"] == a           # the worst needs the fold
    assert worst["load_N"] == pytest.approx(loadmap["envelope_total_load_N"].max(), rel=1e-12)
    assert envelope["models"]["paper"]["cells_above_lowest"] > 0


def test_witness_slew_reaches_the_envelope(strip_result, bows, tmp_path):
    # Reference: feedload path (continuation and descent along the slew, no envelope code)
    # run on the witness: it starts at the assembly direction, snaps once (the lower guide,
    # at the first point past the -27.6 deg fold moving down), and ends at the worst cell
    # with the envelope's load, to 1e-9 (the same certified minimum, two code paths).
    down = bows[3]
    worst = strip_result.summary["envelope"]["models"]["paper"]["max"]
    witness = strip_result.witness
    assert list(witness.columns) == ["time_s", "train_deg", "elevation_deg"]
    assert tuple(witness.iloc[0][["train_deg", "elevation_deg"]]) == (36.0, 30.0)
    assert tuple(witness.iloc[-1][["train_deg", "elevation_deg"]]) == (
        worst["train_deg"], worst["elevation_deg"])
    csv = tmp_path / "witness.csv"
    witness.to_csv(csv, index=False)
    table = run_path(STRIP, pd.read_csv(csv))
    assert table["ok"].all(), table["message"][~table["ok"]].tolist()
    snaps = table[table["lower_snap"]]
    assert len(snaps) == 1 and not table["upper_snap"].any()
    assert down["angle_deg"] - 2.0 <= snaps["train_deg"].iloc[0] < down["angle_deg"]
    last = table.iloc[-1]
    assert last["total_load_N"] == pytest.approx(worst["load_N"], rel=1e-9)
    cell = strip_result.loadmap.set_index(["train_deg", "elevation_deg"]).loc[
        (worst["train_deg"], worst["elevation_deg"])]
    assert last["total_load_N"] == pytest.approx(cell["envelope_total_load_N"], rel=1e-9)
    assert last["total_load_N"] > cell["total_load_N"] + 30.0   # not the lowest branch


def test_fold_outside_the_range_is_not_reachable():
    # Reference: the same strip swept over train -20..40 only, so the fold of bow B at
    # -27.6 deg lies outside the mount's arc: fitted at +36 deg on B the guide can never
    # reach A. The envelope is then B's load at every train angle, even where A is the
    # lowest minimum (below about 0 deg).
    config = parse_config(config_text(asymmetric_strip(train=(-20, 40, 4))))
    result = run_sweep(config, workers=1)
    lower = result.summary["envelope"]["guides"]["lower"]
    assert len(lower["reachable_branches"]) == 1
    (b,) = lower["reachable_branches"]
    assert len(lower["unreachable_stable_branches"]) == 1
    loads = branch_loads(result, "lower")
    frame = result.guides["lower"]
    for row in frame.itertuples():
        assert row.reachable_max_branch == b
        assert row.reachable_max_load_N == pytest.approx(loads[row.angle_deg][b], rel=1e-12)
    assert (frame["branch_id"] != b).any()   # somewhere the lowest minimum is the other bow


def test_a_tie_at_the_assembly_starts_on_both_twins():
    # Reference: the symmetric strip (end on the axis, offset 0) is mirror-symmetric at 0
    # deg: its two bows tie there to round-off (test_branches.py), so either could be the
    # one fitted; both are start branches. Fitted at -36 deg only one bow exists.
    problem = problems(parse_config(config_text(asymmetric_strip(offset_x=0.0))))["lower"]
    angles = np.arange(-40.0, 41.0, 8.0)
    found = solve_branches(problem, angles, folds=True)
    tied = reachable_branches(found, angles, 0.0)
    assert len(tied.start_branches) == 2 and tied.reachable == sorted(tied.start_branches)
    assert any("tie" in note for note in tied.notes)
    single = reachable_branches(found, angles, -36.0)
    assert len(single.start_branches) == 1
    assert single.reachable == tied.reachable   # the folds lead from each bow to the other
    # feedload path starts on the first of the tied pair; a witness for the other twin
    # starts where that twin is the lowest (8 deg off, either side) and comes back on it:
    # followed by feedload.workflows.slew.follow it ends at 0 deg on the twin's minimum, not the first
    twin = tied.start_branches[1]
    route = guide_route(tied, twin, 0.0)
    assert abs(route[0]) == 8.0 and route[-1] == 0.0
    track = follow(problem, np.array(route), search_range_deg=(-40.0, 40.0))
    at_zero = {m.branch_id: m for m in found.minima[int(np.flatnonzero(angles == 0.0)[0])]}
    assert np.abs(track.joints[-1] - at_zero[twin].joints).max() < 1e-6
    assert np.abs(track.joints[-1] - at_zero[tied.start_branches[0]].joints).max() > 0.1


# ----------------------------------------------------------------------------- the example


@pytest.fixture(scope="module")
def example_result():
    # assembled at train 30 deg, where the lowest minimum is unique (at 0 two branches tie)
    config = parse_config(config_text({"assembly": {"train": 30.0, "elevation": 0.0}}))
    return run_sweep(config, train=GridAxis(-180, 180, 10), elevation=GridAxis(-10, 80, 30),
                     workers=2)


def test_example_lowest_branch_never_folds_so_envelope_is_that_branch(example_result):
    # Reference: the sweep's own fold list. No fold ends the branch the guides are fitted
    # on, so each guide stays on it over the whole range: the reachable set is that one
    # branch per guide, and the envelope is its load -- equal to the lowest-branch map at
    # every cell where the lowest minimum is on that branch.
    envelope = example_result.summary["envelope"]
    ending = {(f["guide"], f["branch_id"]) for f in example_result.summary["folds"]}
    assert example_result.summary["folds"]             # the example has folds, elsewhere
    frames = example_result.guides
    for name in ("lower", "upper"):
        reach = envelope["guides"][name]
        (start,) = reach["start_branches"]
        assert (name, start) not in ending
        assert reach["reachable_branches"] == [start]
        assert reach["unreachable_stable_branches"]   # bistable: other branches exist
        loads = branch_loads(example_result, name)
        for row in frames[name].itertuples():
            assert row.reachable_max_branch == start
            assert row.reachable_max_load_N == pytest.approx(loads[row.angle_deg][start],
                                                             rel=1e-12)
    lower_on = frames["lower"].set_index("angle_deg")["branch_id"] == \
        envelope["guides"]["lower"]["start_branches"][0]
    upper_on = frames["upper"].set_index("angle_deg")["branch_id"] == \
        envelope["guides"]["upper"]["start_branches"][0]
    assert upper_on.all()           # the upper guide's lowest branch is lowest everywhere
    loadmap = example_result.loadmap
    same = (lower_on.loc[loadmap["train_deg"]].to_numpy()
            & upper_on.loc[loadmap["elevation_deg"]].to_numpy())
    assert same.sum() >= 0.5 * len(loadmap)
    np.testing.assert_allclose(loadmap["envelope_total_load_N"][same],
                               loadmap["total_load_N"][same], rtol=1e-12)
    # elsewhere the lowest minimum is another branch the guide cannot get to
    assert np.all(np.abs(loadmap["envelope_excess_N"][~same]) > 0)


# ----------------------------------------------------------------------------- random slews


def _random_slew(rng):
    """Waypoints from the assembly (36, 30): 2 to 4 legs to random grid angles."""
    legs = int(rng.integers(2, 5))
    train = [36.0] + list(rng.choice(np.arange(-40.0, 41.0, 2.0), legs))
    elevation = [30.0] + list(rng.choice([20.0, 30.0, 40.0], legs))
    parts = []
    for k in range(legs):
        # 2 deg steps in train so that every point is a grid cell
        steps = max(2, int(abs(train[k + 1] - train[k]) / 2) + 1)
        part = slew([train[k], train[k + 1]], [elevation[k], elevation[k + 1]], steps)
        parts.append(part if k == 0 else part.iloc[1:])
    points = pd.concat(parts, ignore_index=True)
    # snap the elevation to the grid cell it passes (the upper guide moves between them)
    points["elevation_deg"] = np.round(points["elevation_deg"] / 10.0) * 10.0
    points["train_deg"] = np.round(points["train_deg"], 9)
    return points


def test_random_slews_never_exceed_the_envelope(strip_result):
    # Reference: feedload.workflows.slew.follow (continuation and descent from the assembly state,
    # independent of the envelope code) along 50 random slews. At every point, a map cell,
    # the tracked total must not exceed the envelope there; 1e-9 relative is round-off of
    # the same minimum's load. Also: some slews must reach bow A (pass the -27.6 fold).
    rng = np.random.default_rng(20261214)
    envelope = strip_result.loadmap.set_index(["train_deg", "elevation_deg"])[
        "envelope_total_load_N"]
    probs = problems(STRIP)
    above_lowest = 0
    lowest = strip_result.loadmap.set_index(["train_deg", "elevation_deg"])["total_load_N"]
    for _ in range(50):
        points = _random_slew(rng)
        total = np.zeros(len(points))
        for name, column in (("lower", "train_deg"), ("upper", "elevation_deg")):
            track = follow(probs[name], points[column].to_numpy(),
                           search_range_deg=search_range(STRIP, name))
            assert track.ok.all(), track.message
            total += [guide_load(STRIP, probs[name], piece_frames(probs[name], q)[1])
                      for q in track.joints]
        cells = list(zip(points["train_deg"], points["elevation_deg"]))
        bound = envelope.loc[cells].to_numpy()
        assert np.all(total <= bound * (1 + 1e-9)), np.max(total - bound)
        above_lowest += int(np.sum(total > lowest.loc[cells].to_numpy() + 1.0))
    assert above_lowest > 0   # the slews do visit loads the lowest-branch map does not show


def test_random_slews_through_the_cli_stay_inside(strip_result, tmp_path):
    # Reference: `feedload path` as a user runs it (a subprocess), on a random slew (the
    # 50 of the test above go through the library: each subprocess costs a start-up).
    rng = np.random.default_rng(7)
    config = tmp_path / "strip.yaml"
    config.write_text(STRIP_TEXT, encoding="utf-8")
    envelope = strip_result.loadmap.set_index(["train_deg", "elevation_deg"])[
        "envelope_total_load_N"]
    for k in range(1):
        points = _random_slew(rng)
        points.insert(0, "time_s", np.arange(len(points), dtype=float))
        trajectory = tmp_path / f"slew{k}.csv"
        points.to_csv(trajectory, index=False)
        out = tmp_path / f"path{k}.csv"
        done = subprocess.run([sys.executable, "-m", "feedload", "path", "--config",
                               str(config), "--trajectory", str(trajectory), "-o", str(out),
                               "-j", "1"], capture_output=True, text=True, timeout=300,
                              check=False)
        assert done.returncode == 0, done.stderr
        table = pd.read_csv(out)
        cells = list(zip(np.round(table["train_deg"], 9), table["elevation_deg"]))
        bound = envelope.loc[cells].to_numpy()
        assert np.all(table["total_load_N"].to_numpy() <= bound * (1 + 1e-9))


# ----------------------------------------------------------------------------- the CLI


def _sweep(out, *extra):
    return CliRunner().invoke(main, ["sweep", str(out.parent / "strip.yaml"), "-o", str(out),
                                     "-q", *extra])


def test_envelope_is_jobs_invariant_and_survives_resume(tmp_path, monkeypatch):
    # Reference: the solver's contract (results do not depend on --jobs) and the
    # checkpoint's (a resumed sweep equals an uninterrupted one), applied to the envelope's
    # columns, its summary entries and the witness file. The interruption is simulated in
    # process: the upper guide's solve dies after the lower guide's checkpoint is written.
    # The solve cache is off: every run here must solve for itself.
    monkeypatch.setenv("FEEDLOAD_NO_CACHE", "1")
    (tmp_path / "strip.yaml").write_text(STRIP_TEXT, encoding="utf-8")
    outputs = {}
    for jobs in ("1", "2"):
        outputs[jobs] = tmp_path / f"jobs{jobs}"
        result = _sweep(outputs[jobs], "-j", jobs)
        assert result.exit_code == 0, result.output
        assert "envelope max (paper)" in result.output
    for name in ("loadmap.parquet", "lower.parquet", "upper.parquet", "witness_slew.csv"):
        assert (outputs["1"] / name).read_bytes() == (outputs["2"] / name).read_bytes(), name
    envelope = [json.loads((outputs[j] / "summary.json").read_text())["envelope"]
                for j in ("1", "2")]
    assert envelope[0] == envelope[1]
    loadmap = pd.read_parquet(outputs["1"] / "loadmap.parquet")
    assert {"envelope_total_load_N", "envelope_excess_N", "envelope_lower_branch",
            "envelope_upper_branch", "envelope_ok"} <= set(loadmap.columns)

    import feedload.workflows.sweep as sweep_module
    real = sweep_module.solve_branches

    def dies_on_upper(problem, *args, **kwargs):
        if problem.name == "upper":
            raise RuntimeError("killed")   # a kill during the upper guide's solve
        return real(problem, *args, **kwargs)

    killed = tmp_path / "killed"
    monkeypatch.setattr(sweep_module, "solve_branches", dies_on_upper)
    _sweep(killed, "-j", "2")
    assert (killed / ".feedload-checkpoint" / "lower.npz").exists()
    assert not (killed / "loadmap.parquet").exists()
    monkeypatch.setattr(sweep_module, "solve_branches", real)
    result = _sweep(killed, "-j", "2", "--resume")
    assert result.exit_code == 0, result.output
    for name in ("loadmap.parquet", "lower.parquet", "upper.parquet", "witness_slew.csv"):
        assert (killed / name).read_bytes() == (outputs["2"] / name).read_bytes(), name
    assert json.loads((killed / "summary.json").read_text())["envelope"] == envelope[0]


def test_point_says_which_branches_are_reachable(tmp_path, bows):
    # Reference: the constructed mount's branch structure. At train 28 deg both bows exist;
    # both are reachable from the assembly at +36 deg (B directly, A through the fold), and
    # the upper guide at 30 deg has one reachable minimum of several.
    config = tmp_path / "strip.yaml"
    config.write_text(STRIP_TEXT, encoding="utf-8")
    result = CliRunner().invoke(main, ["point", "--config", str(config), "--train", "28",
                                       "--elev", "30", "--json", "-j", "1"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.output)
    lower = report["lower"]["branches"]
    assert len(lower) == 2 and all(b["reachable"] for b in lower)
    upper = report["upper"]["branches"]
    assert len(upper) >= 2 and [b["reachable"] for b in upper].count(True) == 1
    assert upper[0]["reachable"]      # the lowest, the one fitted (no fold in 20..40)
    envelope = report["envelope"]
    expected = max(b["load_N"] for b in lower) + upper[0]["load_N"]
    assert envelope["total_load_N"] == pytest.approx(expected, rel=1e-9)
    assert envelope["total_load_N"] > report["total_load_N"] + 30.0
    text = CliRunner().invoke(main, ["point", "--config", str(config), "--train", "28",
                                     "--elev", "30", "-j", "1"]).output
    assert "2 of 2 minima here reachable" in text and "(unreachable)" in text


def test_capstan_envelope_marches_every_pair_and_its_witness_reaches_it(strip_result):
    # Reference: docs/model.md section 6 marched by feedload path (its own march per path point)
    # on the capstan witness, and the rule that the envelope is the largest tension over
    # every pair of reachable branches: at least the tension of any pair the path visits,
    # and equal to it at the witness's end (1e-9: the same minima, two code paths). With
    # --model both the map carries both envelopes, each equal to its single-model run.
    capstan = run_sweep(STRIP, model="capstan", workers=1)
    worst = capstan.summary["envelope"]["models"]["capstan"]["max"]
    table = run_path(STRIP, capstan.witness, model="capstan")
    assert table["ok"].all()
    assert table["tension_N"].iloc[-1] == pytest.approx(worst["load_N"], rel=1e-9)
    envelope = capstan.loadmap.set_index(["train_deg", "elevation_deg"])["envelope_total_load_N"]
    on_grid = table[np.isclose(table["train_deg"] % 2.0, 0.0)
                    & np.isin(table["elevation_deg"], [20.0, 30.0, 40.0])]
    cells = list(zip(np.round(on_grid["train_deg"], 9), on_grid["elevation_deg"]))
    assert np.all(on_grid["tension_N"].to_numpy() <= envelope.loc[cells].to_numpy() * (1 + 1e-9))
    both = run_sweep(STRIP, model="both", workers=1)
    np.testing.assert_allclose(both.loadmap["envelope_paper_total_load_N"],
                               strip_result.loadmap["envelope_total_load_N"], rtol=1e-12)
    np.testing.assert_allclose(both.loadmap["envelope_tension_N"],
                               capstan.loadmap["envelope_total_load_N"], rtol=1e-12)
    assert set(both.summary["envelope"]["models"]) == {"paper", "capstan"}


def test_pictures_and_report_show_the_envelope(tmp_path):
    # Reference: the sweep's own summary (the report must state its numbers) and the
    # picture sizes of feedload.viz.figure.SIZES.
    (tmp_path / "strip.yaml").write_text(STRIP_TEXT, encoding="utf-8")
    out = tmp_path / "out"
    result = _sweep(out, "-j", "1", "--plots")
    assert result.exit_code == 0, result.output
    with Image.open(out / "plots" / "envelope.png") as image:   # the design value above its excess
        width, height = pixel_size("loadmap")
        assert image.size == (width, 2 * height)
    summary = json.loads((out / "summary.json").read_text())["envelope"]
    worst = summary["models"]["paper"]["max"]
    html = (out / "report.html").read_text(encoding="utf-8")
    assert "Design envelope" in html and "witness_slew.csv" in html
    assert f"{worst['load_N']:.4f} N" in html
    assert "alt='envelope.png'" in html
    route = summary["witness_slew"]["guides"]["lower"]
    assert " → ".join(f"{w:g}" for w in route["waypoints_deg"]) in html


def test_unknown_landing_is_assumed_and_flagged():
    # Reference: the rule on a hand-made branch graph (no solve). Angles 0..4; branch 0 on
    # 0..2 ends moving up at 2.5 with an unknown landing; branches 1 and 2 exist on 3..4,
    # branch 3 on 0..1 only (reachable from nothing). Assumed: the guide may land on 1 or 2.
    from types import SimpleNamespace

    from feedload.solver import Fold, GuideBranches

    def minimum(branch, energy):
        return SimpleNamespace(branch_id=branch, energy_J=energy)

    minima = [[minimum(0, 1.0), minimum(3, 2.0)], [minimum(0, 1.0), minimum(3, 2.0)],
              [minimum(0, 1.0)], [minimum(1, 0.5), minimum(2, 0.7)],
              [minimum(1, 0.5), minimum(2, 0.7)]]
    fold = Fold(2.5, 1, 0, None, 1.2, float("nan"), np.zeros((2, 4)), None,
                "descent from the fold failed")
    graph = GuideBranches(solutions=[m[0] for m in minima], minima=minima, folds=[fold])
    reach = reachable_branches(graph, [0.0, 1.0, 2.0, 3.0, 4.0], 0.0)
    assert reach.start_branches == [0]
    assert reach.reachable == [0, 1, 2] and reach.unreachable == [3]
    assert not reach.complete and "landing not known" in reach.assumed[0]
    assert reach.witness[2] == [fold] and reach.reachable_at(3) == [1, 2]


def test_known_landings_bound_what_an_assumed_landing_can_add():
    # Reference: the reach rule by hand on a graph of three branches. From angle 2 the
    # guide is on branch 0; branch 0's fold at 0.7 (moving down) has no known landing, so
    # the envelope assumes branch 1, present at 0, and branch 1 folds at 2.5 onto branch 2
    # (known). Without the assumption only branch 0 is reachable: the envelope's
    # known-only set, from which summary.json's known_landings_max_N is computed.
    from types import SimpleNamespace

    from feedload.solver import Fold, GuideBranches

    def minimum(branch, energy):
        return SimpleNamespace(branch_id=branch, energy_J=energy)

    minima = [[minimum(1, 1.0)], [minimum(0, 0.5), minimum(1, 1.0)],
              [minimum(0, 0.5), minimum(1, 1.0)], [minimum(0, 0.5), minimum(2, 0.8)],
              [minimum(2, 0.8)]]
    down = Fold(0.7, -1, 0, None, 1.2, float("nan"), np.zeros((2, 4)), None, "failed")
    up = Fold(2.5, 1, 1, 2, 1.1, 0.2, np.zeros((2, 4)), None, "")
    graph = GuideBranches(solutions=[m[0] for m in minima], minima=minima, folds=[down, up])
    reach = reachable_branches(graph, [0.0, 1.0, 2.0, 3.0, 4.0], 2.0)
    assert reach.reachable == [0, 1, 2] and not reach.complete
    assert reach.known == [0]
    # with the landing known (onto branch 1) nothing is assumed, and known is not needed
    down.lands_on_branch_id = 1
    reach = reachable_branches(graph, [0.0, 1.0, 2.0, 3.0, 4.0], 2.0)
    assert reach.complete and reach.known is None and reach.reachable == [0, 1, 2]


def test_a_reach_edge_needs_no_assumed_landing():
    # a branch that ends where the end pose leaves the guide's reach has nothing past it:
    # the envelope notes it and stays complete
    from types import SimpleNamespace

    from feedload.solver import Fold, GuideBranches

    minima = [[SimpleNamespace(branch_id=0, energy_J=1.0)] for _ in range(3)] + [[]]
    edge = Fold(2.06, 1, 0, None, 1.0, float("nan"), np.zeros((2, 4)), None,
                "the guide's reach ends", reach_edge=True)
    graph = GuideBranches(solutions=[m[0] if m else None for m in minima], minima=minima,
                          folds=[edge])
    reach = reachable_branches(graph, [0.0, 1.0, 2.0, 3.0], 0.0)
    assert reach.complete and reach.reachable == [0]
    assert any("edge of the guide's reach" in note for note in reach.notes)
