"""The capstan load model wired through the sweep and `point` (docs/model.md section 6).

The march itself is tested against closed forms in test_loads.py; here the reference is a
plain-Python transcription of docs/model.md section 6, applied to the attitudes the sweep wrote,
so what is checked is the wiring: which centres, which entry tension, which gravity.
"""

import json
import math

import numpy as np
import pandas as pd
import pytest
import yaml
from click.testing import CliRunner

from feedload.cli.group import main
from feedload.config import GridAxis, example_config_path, parse_config
from feedload.workflows.sweep import run_sweep


def _config(**changes):
    data = yaml.safe_load(example_config_path().read_text())
    for dotted, value in changes.items():
        node = data
        *parents, leaf = dotted.split(".")
        for key in parents:
            node = node[key]
        node[leaf] = value
    return parse_config(yaml.safe_dump(data))


def _march_by_hand(points, tension, rho, v, f, g):
    """docs/model.md section 6, literally, in plain floats."""
    def sub(a, b):
        return [x - y for x, y in zip(a, b)]

    def dot(a, b):
        return sum(x * y for x, y in zip(a, b))

    def unit(a):
        n = math.sqrt(dot(a, a))
        return [x / n for x in a] if n > 0 else [0.0, 0.0, 0.0]

    seg = [sub(points[k], points[k - 1]) for k in range(1, len(points))]
    length = [math.sqrt(dot(s, s)) for s in seg]
    tangent = [unit(s) for s in seg]
    T = tension
    for k in range(1, len(points)):
        T -= rho * length[k - 1] * dot(g, tangent[k - 1])
        if k <= len(points) - 2:
            t1, t2 = tangent[k - 1], tangent[k]
            cross = [t1[1] * t2[2] - t1[2] * t2[1], t1[2] * t2[0] - t1[0] * t2[2],
                     t1[0] * t2[1] - t1[1] * t2[0]]
            d = math.atan2(math.sqrt(dot(cross, cross)), dot(t1, t2))
            normal = unit(sub(t2, t1))
            mean = unit([a + b for a, b in zip(t1, t2)])
            s = 0.5 * (length[k - 1] + length[k])
            g_across = [gi - dot(g, mean) * mi for gi, mi in zip(g, mean)]
            N = [(rho * v * v - T) * d * ni - rho * s * ga for ni, ga in zip(normal, g_across)]
            T += f * math.sqrt(dot(N, N))
    return T


def test_sweep_capstan_tension_matches_model_by_hand():
    # reference: the hand march above on the sweep's own attitudes; both are double
    # precision sums of ~40 terms of size <= 1e3 N, so 1e-9 relative is round-off with room
    config = _config()
    result = run_sweep(config, train=GridAxis(-60, 60, 60), elevation=GridAxis(0, 80, 40),
                       model="capstan", workers=1)
    chain = config.chain
    att = result.attitudes
    g = [0.0, 0.0, -9.80665]
    for row in result.loadmap.itertuples():
        lower = att[(att.guide == "lower") & (att.angle_deg == row.train_deg)]
        upper = att[(att.guide == "upper") & (att.angle_deg == row.elevation_deg)]
        F1 = chain.linear_density * chain.speed**2 + chain.fixed_guide_force
        t_lower = _march_by_hand(lower[["x_m", "y_m", "z_m"]].to_numpy().tolist(), F1,
                                 chain.linear_density, chain.speed, chain.friction, g)
        t_upper = _march_by_hand(upper[["x_m", "y_m", "z_m"]].to_numpy().tolist(), t_lower,
                                 chain.linear_density, chain.speed, chain.friction, g)
        assert row.lower_exit_tension_N == pytest.approx(t_lower, rel=1e-9)
        assert row.tension_N == pytest.approx(t_upper, rel=1e-9)
        assert row.total_load_N == row.tension_N  # capstan model: the headline is the tension
    # the capstan total is not a train term plus an elevation term: the upper rise
    # depends on the entry tension, which depends on train
    rise = result.loadmap.pivot(index="train_deg", columns="elevation_deg",
                                values="upper_tension_rise_N").to_numpy()
    assert np.ptp(rise[:, 0]) > 1e-6


def test_no_gravity_no_fixed_friction_needs_no_guide_force():
    # docs/model.md section 6: with g = 0 and F_f = 0 the tension stays rho v^2 (220.5 N here)
    config = _config(gravity=[0.0, 0.0, 0.0])
    result = run_sweep(config, train=GridAxis(0, 90, 45), elevation=GridAxis(0, 60, 30),
                       model="capstan", workers=1)
    np.testing.assert_allclose(result.loadmap["tension_N"], 220.5, rtol=1e-12)
    assert not result.loadmap["slack"].any()
    # a taut belt everywhere: counted as no slack cell, and the extremes are its tension
    slack = result.summary["slack"]["capstan"]
    assert slack["count"] == 0 and slack["solved"] == len(result.loadmap) == 9
    assert slack["cells"] == [] and slack["note"] is None
    assert result.summary["load_extremes"]["capstan"]["max"]["load_N"] == pytest.approx(
        220.5, rel=1e-12)


def test_tilted_gravity_turns_into_the_turret_frame():
    # gravity with a horizontal part: at train 180 the turret sees it reversed; a straight
    # hand march in the turret frame with R(train)^T g must agree
    config = _config(gravity=[2.0, 0.0, -9.80665])
    result = run_sweep(config, train=GridAxis(180, 180, 1), elevation=GridAxis(30, 30, 1),
                       model="capstan", workers=1)
    att = result.attitudes
    chain = config.chain
    lower = att[att.guide == "lower"][["x_m", "y_m", "z_m"]].to_numpy().tolist()
    upper = att[att.guide == "upper"][["x_m", "y_m", "z_m"]].to_numpy().tolist()
    t_lower = _march_by_hand(lower, 220.5, chain.linear_density, chain.speed, chain.friction,
                             [2.0, 0.0, -9.80665])
    # turned back by 180 deg about z: (2, 0, -g) -> (-2, 0, -g)
    t_upper = _march_by_hand(upper, t_lower, chain.linear_density, chain.speed, chain.friction,
                             [-2.0, 0.0, -9.80665])
    assert result.loadmap["tension_N"].iloc[0] == pytest.approx(t_upper, rel=1e-9)


def test_point_model_both_reports_both_models(tmp_path):
    runner = CliRunner()
    out = runner.invoke(main, ["point", "--train", "45", "--elev", "30", "--model", "both",
                               "--json"])
    assert out.exit_code == 0, out.output
    data = json.loads(out.output)
    assert data["model"] == "both"
    # paper total = lower load + upper load (model section 5)
    assert data["paper_total_load_N"] == pytest.approx(
        data["lower"]["load_N"] + data["upper"]["load_N"], rel=1e-12)
    # capstan: the upper guide starts from the lower guide's exit tension
    assert data["upper"]["entry_tension_N"] == data["lower"]["exit_tension_N"]
    assert data["lower"]["entry_tension_N"] == pytest.approx(data["F1_N"], rel=1e-12)
    assert data["tension_N"] == data["upper"]["exit_tension_N"]
    # lifting 18 kg/m by 2.45 m alone costs ~433 N: the capstan load exceeds F1 + weight
    assert data["tension_N"] > data["F1_N"] + 18.0 * 9.80665 * 2.45
    text = runner.invoke(main, ["point", "--train", "45", "--elev", "30", "--model", "both"])
    assert "total load (paper)" in text.output and "total load (capstan)" in text.output


def test_sweep_cli_model_capstan_writes_tension_map(tmp_path, small_mount):
    runner = CliRunner()
    out = runner.invoke(main, ["sweep", small_mount, "-o", str(tmp_path),
                               "--train", "0:30:30", "--elev", "0:30:30", "--model", "capstan",
                               "--jobs", "1", "--quiet"])
    assert out.exit_code == 0, out.output
    loadmap = pd.read_parquet(tmp_path / "loadmap.parquet")
    assert {"tension_N", "slack", "lower_exit_tension_N"} <= set(loadmap.columns)
    from feedload.io import read_metadata
    assert read_metadata(tmp_path / "loadmap.parquet")["load_model"] == "capstan"
