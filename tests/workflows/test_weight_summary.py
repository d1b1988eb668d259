"""A sweep's summary.json gives each guide's weight against its Euler load, and whether the
upper guide depends on train, when a guide has mass; a massless sweep's summary is as it
was (issue 29)."""

from __future__ import annotations

import json
import math

import pytest
from conftest import SMALL_MOUNT_CHANGES, make_config

from feedload.io.sweepdir import write_sweep
from feedload.workflows import sweep

G = 9.80665  # standard gravity [m/s^2]
#: a mount too coarse for coarse twins (9 and 7 pieces), on the small mount's grid: its
#: massless guides solve in about a second
TINY = {**SMALL_MOUNT_CHANGES, "guides.lower.pieces": 9, "guides.lower.piece_length": 0.24,
        "guides.upper.pieces": 7, "guides.upper.piece_length": 0.14}


def test_a_massless_summary_has_no_weight(tmp_path):
    result = sweep.run_sweep(make_config(TINY), workers=1, with_attitudes=False)
    assert "weight" not in result.summary and "upper_per_train" not in result.summary


def test_a_heavy_summary_gives_each_guides_weight(tmp_path):
    heavy = make_config(TINY).with_values({"guides.lower.mass_per_piece": 2.0,
                                           "guides.upper.mass_per_piece": 0.5})
    result = sweep.run_sweep(heavy, workers=1, with_attitudes=False)
    write_sweep(tmp_path / "out", result)
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    # by hand: 7 interior pieces of 2 kg, 7 x 2 x 9.80665 = 137.29 N; Euler load with
    # EI = 30 x 0.24 = 7.2 N m^2 over L = 8 x 0.24 = 1.92 m: 4 pi^2 x 7.2 / 3.6864 = 77.106 N
    # (the ratio to 1e-4: 77.106 is rounded)
    lower = summary["weight"]["guides"]["lower"]
    assert lower["weight_N"] == pytest.approx(7 * 2.0 * G, rel=1e-12)
    assert lower["euler_load_N"] == pytest.approx(4 * math.pi**2 * 7.2 / 1.92**2, rel=1e-12)
    assert lower["weight_to_euler"] == pytest.approx(7 * 2.0 * G / 77.106, rel=1e-4)
    # the upper: 5 pieces of 0.5 kg = 24.52 N against 4 pi^2 x 4.2 / 0.84^2 = 234.97 N
    upper = summary["weight"]["guides"]["upper"]
    assert upper["weight_N"] == pytest.approx(5 * 0.5 * G, rel=1e-12)
    assert upper["weight_to_euler"] < 1
    (note,) = summary["weight"]["notes"]  # the lower's weight dominates, the upper's not
    assert note.startswith("lower guide: its weight (137.3 N) is 1.78 times its Euler load")
    assert summary["upper_per_train"] is False  # gravity along the train axis
    # the lowest minima on a stop: none, the mount has no limits
    assert lower["on_stops"] == 0 and upper["on_stops"] == 0


def test_a_heeled_heavy_upper_is_said_to_depend_on_train():
    from feedload.workflows.reach import weight_report
    heeled = make_config(TINY).with_values({"guides.upper.mass_per_piece": 0.5,
                                            "ship.heel": 15})
    assert weight_report(heeled)["upper_per_train"] is True
    assert weight_report(heeled.with_values({"ship.heel": 0}))["upper_per_train"] is False
