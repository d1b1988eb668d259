"""A slack belt is said out loud (docs/model.md section 6, "Slack"; docs/outputs.md).

The references are the capstan march's own algebra, not the code's numbers:

- with the belt friction f = 0 no bend adds tension, so the march is the lift alone and
  the tension at the automat is T = F1 - rho g . (p_automat - p_entry) whatever the
  shapes (the upper guide's gravity is turned into its frame with its centres, so the dot
  product is the ship frame's). Flipping gravity flips the sign of the lift term, hence
  T(g) + T(-g) = 2 F1 at every cell, and T(+z) < 0 wherever T(-z) > 2 F1: the belt is
  slack there (a negative exit tension is a negative tension somewhere along the march);
- a straight guide falling a height D ends at T = T_in - rho g D, which crosses zero at
  D = T_in / (rho g).
"""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from conftest import SMALL_MOUNT_CHANGES, config_text, invoke, make_config, no_traceback

from feedload.config import GridAxis
from feedload.mount import mount_loads
from feedload.workflows.sweep import run_sweep

G = 9.80665
#: the example's belt: rho [kg/m], v [m/s]; F1 = rho v^2 with F_f = 0 [N]
RHO, SPEED = 18.0, 3.5
F1 = RHO * SPEED**2  # 220.5 N
#: the small mount without belt friction, gravity down (the config's) or flipped up
FRICTIONLESS = {**SMALL_MOUNT_CHANGES, "chain.friction": 0.0, "chain.fixed_guide_force": 0.0}
FLIPPED = {**FRICTIONLESS, "gravity": [0.0, 0.0, G]}
GRID = ["--train", "-20:20:20", "--elev", "0:30:30"]


@pytest.fixture(scope="module")
def flipped(tmp_path_factory):
    """The frictionless small mount with gravity up, swept (capstan) by the CLI."""
    root = tmp_path_factory.mktemp("slack")
    config = root / "flipped.yaml"
    config.write_text(config_text(FLIPPED), encoding="utf-8")
    out = root / "sweep"
    result = invoke("sweep", config, "-o", out, *GRID, "--model", "capstan", "--jobs", 1)
    assert result.exit_code == 0, result.output
    return config, out, result


def test_flipped_gravity_leaves_every_cell_slack_and_the_sweep_says_so(flipped):
    config, out, result = flipped
    flipped_map = pd.read_parquet(out / "loadmap.parquet")
    down = run_sweep(make_config(FRICTIONLESS), train=GridAxis(-20, 20, 20),
                     elevation=GridAxis(0, 30, 30), model="capstan", workers=1).loadmap
    merged = flipped_map.merge(down, on=["train_deg", "elevation_deg"], suffixes=("", "_down"))
    assert len(merged) == len(flipped_map) == 6
    # T(g) + T(-g) = 2 F1 (module docstring); sums of ~40 terms of <= 1e3 N: 1e-9 relative
    np.testing.assert_allclose(merged["tension_N"] + merged["tension_N_down"], 2 * F1,
                               rtol=1e-9)
    # the mount lifts the belt more than F1 / (rho g) = 1.249 m everywhere...
    assert (merged["tension_N_down"] > 2 * F1).all()
    # ...so with gravity up the tension at the automat is negative and every cell slack
    assert (merged["tension_N"] < 0).all()
    assert flipped_map["slack"].dtype == "boolean" and flipped_map["slack"].all()
    assert not down["slack"].any()

    summary = json.loads((out / "summary.json").read_text())
    slack = summary["slack"]["capstan"]
    assert slack["count"] == slack["solved"] == 6 and slack["not_listed"] == 0
    assert {(c["train_deg"], c["elevation_deg"]) for c in slack["cells"]} == {
        (t, e) for t in (-20.0, 0.0, 20.0) for e in (0.0, 30.0)}
    assert slack["envelope_count"] == 6
    # no load is taken from a slack cell: no extreme, no design value
    assert summary["load_extremes"]["capstan"] == {} and summary["max_total_load"] is None
    assert summary["design_load"]["load_N"] is None
    assert "slack" in summary["design_load"]["note"]
    lines = result.stdout.splitlines()
    assert lines[0].startswith("design value (capstan): NOT AVAILABLE")
    assert lines[1].startswith("SLACK BELT (capstan): 6 of 6 solved cells")
    assert "not a load" in lines[1]
    assert "total load (capstan" not in result.stdout  # no negative tension as a load


def test_a_report_on_slack_cells_does_not_pass(flipped):
    _, out, _ = flipped
    result = invoke("report", out, "--limit", 1000, "--quiet")
    no_traceback(result)
    assert result.exit_code == 1, result.output  # not PASS
    assert "SLACK BELT (capstan): 6 of 6 solved cells" in result.stdout
    verdict = next(line for line in result.stdout.splitlines() if line.startswith("NOT SHOWN"))
    assert "belt goes slack" in verdict and "not a load" in verdict
    html = (out / "report.html").read_text()
    assert "slack belt (capstan model)" in html and "6 of 6 solved cells" in html

    from feedload.io.sweepdir import read_sweep
    from feedload.viz.loadmap import loadmap_figure
    figure = loadmap_figure(read_sweep(out))
    labels = [text.get_text() for legend in figure.legends + [
        ax.get_legend() for ax in figure.axes if ax.get_legend()] for text in legend.get_texts()]
    assert any(label.startswith("slack belt") and "(6 cells)" in label for label in labels)


def test_path_on_flipped_gravity_has_a_slack_column_and_says_so(flipped, tmp_path):
    config, _, _ = flipped
    table = tmp_path / "slew.parquet"
    result = invoke("path", config, "--train", "-20:20", "--elev", "0:30", "--steps", 3,
                    "--model", "capstan", "-o", table, "--jobs", 1)
    assert result.exit_code == 0, result.output
    path = pd.read_parquet(table)
    assert path["slack"].dtype == "boolean" and path["slack"].all()
    assert (path["tension_N"] < 0).all()
    assert "SLACK BELT (capstan): 3 of 3 solved points" in result.stdout


def test_a_falling_guide_goes_slack_where_its_fall_passes_t_in_over_rho_g():
    # a straight lower guide falling D (no bend, its weight along the path only), then a
    # straight level upper guide of 9 centres 1/8 m apart: there no bend either, but the
    # belt's weight rho s g lies on each of its 7 interior pieces, and friction adds
    # f rho s g at each, whatever T (model section 6's N_k with d_k = 0). So
    #   T(lower exit) = F1 - rho g D,   T(automat) = F1 - rho g D + 7 f rho g / 8.
    # The lower exit crosses zero at D = F1 / (rho g) = 1.2491 m, the automat at
    # D = (F1 + 7 f rho g / 8) / (rho g) = 1.4066 m; between them the automat's tension is
    # positive, but the belt went slack on the way: slack all the same.
    config = make_config({"chain.fixed_guide_force": 0.0})
    f = config.chain.friction
    carried = 7 * f * RHO * G / 8  # 27.80 N
    lower_zero, automat_zero = F1 / (RHO * G), (F1 + carried) / (RHO * G)
    depths = np.array([0.9 * lower_zero, 1.1 * lower_zero, 1.2 * automat_zero, 0.9])
    steps = np.linspace(0.0, 1.0, 9)
    lower = np.zeros((4, steps.size, 3))
    lower[:, :, 2] = -depths[:, None] * steps  # falling straight down
    upper = np.zeros((4, steps.size, 3))
    upper[:, :, 0] = steps  # level
    ok_lower = np.array([True, True, True, False])  # the last cell's lower guide failed
    loads = mount_loads(config, ("capstan",), np.zeros(4),
                        {"lower": ok_lower, "upper": np.ones(4, bool)},
                        centres={"lower": lower, "upper": upper})
    expected = F1 - RHO * G * depths[:3] + carried
    # 1e-9 relative: some twenty terms of <= 30 N summed in double precision
    np.testing.assert_allclose(loads.tension_N[:3], expected, rtol=1e-9)
    np.testing.assert_allclose(loads.guides["lower"]["exit_tension_N"][:3],
                               F1 - RHO * G * depths[:3], rtol=1e-9)
    assert expected[1] > 0 > expected[2]
    assert list(loads.slack[:3]) == [False, True, True]
    from feedload.loadmap import slack_column
    column = slack_column(loads.slack, loads.ok)
    assert list(column.isna()) == [False, False, False, True]  # failed: neither slack nor taut
    assert list(column[:3]) == [False, True, True]


def test_failed_cells_store_slack_as_null(tmp_path, small_mount):
    # the upper guide cannot reach 300 deg elevation (its end pose is out of its reach)
    out = tmp_path / "failing"
    result = invoke("sweep", small_mount, "-o", out, "--train", "0:0:1", "--elev",
                    "0:300:300", "--model", "capstan", "--jobs", 1, "--quiet")
    assert result.exit_code == 1, result.output  # a failed cell
    loadmap = pd.read_parquet(out / "loadmap.parquet")
    failed = ~loadmap["ok"]
    assert failed.any() and (~failed).any()
    assert loadmap["slack"].dtype == "boolean"
    assert loadmap.loc[failed, "slack"].isna().all()
    assert loadmap.loc[~failed, "slack"].notna().all()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["slack"]["capstan"]["solved"] == int((~failed).sum())


def test_every_model_has_its_envelope_figures_and_paper_has_no_slack():
    # docs/outputs.md: cells_above_lowest, max_excess and lowest_branch_total_load_N for
    # every model. The envelope is a maximum over reachable branches, so where the lowest
    # branch is reachable it is at least the lowest-branch map; the keys count that.
    result = run_sweep(make_config(SMALL_MOUNT_CHANGES), train=GridAxis(-20, 20, 20),
                       elevation=GridAxis(0, 30, 30), model="both", workers=1)
    loadmap, summary = result.loadmap, result.summary
    assert summary["slack"] == {"paper": None, "capstan": summary["slack"]["capstan"]}
    assert summary["slack"]["capstan"]["count"] == 0  # gravity down: the belt is lifted
    for model, envelope, lowest in (("paper", "envelope_paper_total_load_N", "total_load_N"),
                                    ("capstan", "envelope_tension_N", "tension_N")):
        figures = summary["envelope"]["models"][model]
        assert {"max", "cells_above_lowest", "cells_below_lowest"} <= set(figures)
        worst = figures["max"]
        cell = loadmap[(loadmap.train_deg == worst["train_deg"])
                       & (loadmap.elevation_deg == worst["elevation_deg"])].iloc[0]
        assert worst["lowest_branch_total_load_N"] == cell[lowest]
        assert worst["load_N"] == cell[envelope]
        # mirror twins (train -20 and +20) tie in round-off; 1e-9 is LOAD_TIE_RTOL
        assert worst["load_N"] == pytest.approx(loadmap[envelope].max(), rel=1e-9)
        excess = loadmap[envelope] - loadmap[lowest]
        # round-off: the same minimum's load marched twice agrees far below 1e-9 N
        above = excess > 1e-9 * np.maximum(1.0, loadmap[lowest].abs())
        assert figures["cells_above_lowest"] == int(above.sum())
        if above.any():
            assert figures["max_excess"]["excess_N"] == pytest.approx(excess.max(), rel=1e-12)
