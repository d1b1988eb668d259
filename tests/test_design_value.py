"""The design value leads: sweep stdout, summary.json ``design_load``, the report and its
``--limit`` verdict, the study's columns.

The mount is the asymmetric buckled strip of tests/workflows/test_envelope.py (its end moved
0.03 m off the axis, assembled at train +36 deg) on a coarse grid: there the guide can reach
a bow that loads the mechanism more than the lowest minimum, so the design value (the
envelope's worst cell) lies well above the lowest-branch maximum. References: the envelope
columns of the sweep's own ``loadmap.parquet`` (the design value of a cell is its
``envelope_total_load_N``); the tolerance 1e-9 N is round-off of the same float written
twice.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner
from conftest import LENGTH, config_text, strip_changes

from feedload.cli.group import main
from feedload.config import parse_config
from feedload.io.sweepdir import SweepData
from feedload.loadmap import cells_above, design_headline, design_load
from feedload.reading import check_limit
from feedload.workflows.study import format_table, max_load_text, variant_metrics
from feedload.workflows.sweep import run_sweep

CHANGES = {**strip_changes([0.03, 0.0, 0.9 * LENGTH], (-40, 40, 4)),
           "grid.elevation": {"start": 20, "stop": 40, "step": 10},
           "assembly": {"train": 36.0, "elevation": 30.0}}
TEXT = config_text(CHANGES)


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    """The strip swept by ``feedload sweep``: (directory, stdout, summary, loadmap)."""
    root = tmp_path_factory.mktemp("design")
    (root / "strip.yaml").write_text(TEXT, encoding="utf-8")
    out = root / "out"
    result = CliRunner().invoke(main, ["sweep", str(root / "strip.yaml"), "-o", str(out),
                                       "-j", "1", "-q"])
    assert result.exit_code == 0, result.output
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    return out, result.stdout, summary, pd.read_parquet(out / "loadmap.parquet")


def test_sweep_leads_with_the_design_value(swept):
    _, stdout, summary, loadmap = swept
    design = summary["design_load"]
    envelope = loadmap["envelope_total_load_N"].where(loadmap["envelope_ok"])
    assert design["available"] and design["complete"] and design["model"] == "paper"
    assert abs(design["load_N"] - envelope.max()) <= 1e-9
    at = envelope.idxmax()
    assert (design["train_deg"], design["elevation_deg"]) == (
        loadmap["train_deg"][at], loadmap["elevation_deg"][at])
    assert design["branches"] == {"lower": int(loadmap["envelope_lower_branch"][at]),
                                  "upper": int(loadmap["envelope_upper_branch"][at])}
    # the strip's envelope is well above its lowest-branch map: the two must not be confused
    assert design["load_N"] > summary["max_total_load"]["load_N"] + 1.0
    assert design == {**design, **{k: v for k, v in
                                   summary["envelope"]["models"]["paper"]["max"].items()
                                   if k in ("load_N", "train_deg", "elevation_deg")}}
    first = stdout.splitlines()[0]
    assert first.startswith("design value (paper") and f"{design['load_N']:.4f} N" in first
    assert "lowest-branch max total load (paper; not the design value)" in stdout


def limit_run(out, limit):
    result = CliRunner().invoke(main, ["report", str(out), "--limit", repr(limit), "-j", "1",
                                       "-q"])
    html = (out / "report.html").read_text(encoding="utf-8")
    return result, html


def listed_cells(stdout) -> set:
    """(train, elevation) [deg] of the cells ``report --limit`` lists above the limit."""
    cells = set()
    for line in stdout.splitlines():
        if line.startswith("  train "):
            words = line.split()
            cells.add((float(words[1]), float(words[4])))
    return cells


@pytest.mark.parametrize("offset", [1e-6, -1e-6, -5.0])
def test_report_limit_checks_the_design_value(swept, offset):
    # Reference: the cells whose envelope_total_load_N exceeds the limit, from the map.
    out, _, summary, loadmap = swept
    design = summary["design_load"]["load_N"]
    limit = design + offset
    result, html = limit_run(out, limit)
    envelope = loadmap["envelope_total_load_N"].where(loadmap["envelope_ok"])
    expected = {(t, e) for t, e, v in zip(loadmap["train_deg"], loadmap["elevation_deg"],
                                          envelope) if v > limit}
    for text in (result.output, html.split("<h2>Config")[0]):
        assert not re.search(r"\bnan\b", text, flags=re.IGNORECASE), text
    if offset > 0:
        assert result.exit_code == 0, result.output
        assert "PASS: the design value (paper model)" in result.output
        assert f"largest {design:.4f} N" in result.output and not expected
        assert "class='good'>PASS" in html
    else:
        assert result.exit_code == 1, result.output
        assert f"FAIL: {len(expected)} of {len(loadmap)} cells" in result.output
        # it names the headline's own cell (of mirror twins, the one the sweep names)
        cell = summary["design_load"]
        assert (f"(largest {design:.4f} N at train {cell['train_deg']:g} deg, elevation "
                f"{cell['elevation_deg']:g} deg)") in result.output
        assert listed_cells(result.stdout) == expected and 0 < len(expected) <= 50
        assert "class='bad'>FAIL" in html
        for train, elevation in expected:
            assert f"<tr><td>{train:g}</td><td>{elevation:g}</td>" in html
    # the pictures drawn in the same run count the same cells
    found, _ = cells_above(loadmap, limit, "paper", ("paper",))
    assert set(zip(found["train_deg"], found["elevation_deg"])) == expected


def test_report_leads_with_the_design_value(swept):
    out, _, summary, _ = swept
    _, html = limit_run(out, summary["design_load"]["load_N"] + 1.0)
    design = summary["design_load"]
    table = html.split("<table class=\"summary\">")[1]
    first_row = table.split("</tr>")[0]
    assert "design value" in first_row and f"<b>{design['load_N']:.4f} N</b>" in first_row
    pictures = html.split("<h2>Pictures</h2>")[1]
    assert pictures.index("alt='envelope.png'") < pictures.index("alt='loadmap.png'")
    attitude = (f"attitude_T{design['train_deg']:g}_E{design['elevation_deg']:g}.png")
    assert f"alt='{attitude}'" in pictures
    assert (out / "plots" / attitude).is_file()


def test_study_columns_lead_with_the_design_value():
    result = run_sweep(parse_config(TEXT), workers=1, with_attitudes=False)
    row = variant_metrics(result)
    design = result.summary["design_load"]
    assert row["design_load_N"] == design["load_N"]
    assert (row["design_train_deg"], row["design_elevation_deg"]) == (
        design["train_deg"], design["elevation_deg"])
    assert row["design_complete"] is True
    assert row["max_total_load_N"] == result.summary["max_total_load"]["load_N"]
    assert max_load_text(row, ("paper",)).startswith(
        f"design value (paper) {design['load_N']:.2f} N")

    class Plan:
        fields = ["chain.speed"]

    table = pd.DataFrame([{"variant_id": "v0", "chain.speed": 4.0, **row}])
    header = format_table(Plan(), table).splitlines()[0]
    assert header.split()[2:4] == ["design", "value"]
    assert header.index("design value") < header.index("lowest-branch max")


def test_both_models_and_no_envelope():
    config = parse_config(TEXT)
    both = run_sweep(config, model="both", workers=1, with_attitudes=False)
    design = both.summary["design_load"]
    assert design["model"] == "paper" and set(design["models"]) == {"paper", "capstan"}
    for model, column in (("paper", "envelope_paper_total_load_N"),
                          ("capstan", "envelope_tension_N")):
        values = both.loadmap[column].where(both.loadmap["envelope_ok"])
        assert abs(design["models"][model]["load_N"] - values.max()) <= 1e-9
    assert design["load_N"] == design["models"]["paper"]["load_N"]

    bare = run_sweep(config, workers=1, with_attitudes=False, with_folds=False)
    design = bare.summary["design_load"]
    assert not design["available"] and design["load_N"] is None
    assert design["lowest_branch_max"] == bare.summary["max_total_load"]
    line = design_headline(design)
    assert "NOT AVAILABLE" in line and "lowest-branch max, not the design value" in line
    assert cells_above(bare.loadmap, 1.0, "paper", ("paper",)) is None
    check = check_limit(SweepData(Path("."), bare.loadmap, bare.guides, bare.summary, {}), 1.0)
    assert check.verdict == "NOT CHECKED" and not check.passed
    assert "design value is not available" in check.text()


def test_an_incomplete_envelope_says_so():
    loadmap = pd.DataFrame({"train_deg": [0.0, 1.0], "elevation_deg": [0.0, 0.0],
                            "total_load_N": [10.0, 11.0], "ok": [True, True],
                            "envelope_total_load_N": [12.0, np.nan],
                            "envelope_ok": [True, False]})
    design = design_load(loadmap, ("paper",), {"complete": False, "models": {}})
    assert design["load_N"] == 12.0 and design["lowest_branch_load_N"] == 10.0
    assert not design["complete"] and "INCOMPLETE" in design_headline(design)
    above, unknown = cells_above(loadmap, 11.5, "paper", ("paper",))
    assert list(above["design_load_N"]) == [12.0] and unknown == 1
    # no cell above, one without a design value: not shown to pass
    data = SweepData(Path("."), loadmap, {}, {"models": ["paper"],
                                               "envelope": {"complete": False}}, {})
    check = check_limit(data, 12.5)
    assert check.verdict == "NOT SHOWN" and not check.passed
    assert "1 of 2 cells have no design value" in check.text()
    assert "envelope is incomplete" in check.text()
