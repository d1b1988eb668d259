"""``--model both`` shows each load model: each model's extremes in the sweep's output and
summary, a panel per model in the load map and the report, both in the study's lines. The
reference is the separate ``--model paper`` and ``--model capstan`` runs of the same grid.
"""

from __future__ import annotations

import pytest
from conftest import invoke, no_nan_json, no_traceback

from feedload.config import example_config_path

EXAMPLE_PATH = str(example_config_path())


SMALL_GRID = ("--train", "-20:20:10", "--elev", "0:20:10")   # the grid


@pytest.fixture(scope="module")
def model_sweeps(tmp_path_factory):
    """The issue's grid swept three times: --model paper, capstan and both."""
    out = {}
    for model in ("paper", "capstan", "both"):
        directory = tmp_path_factory.mktemp(model) / "out"
        result = invoke("sweep", EXAMPLE_PATH, *SMALL_GRID, "--model", model, "-o", directory,
                        "--quiet", "--plots")
        assert result.exit_code == 0, result.output
        no_traceback(result)
        out[model] = (directory, result.stdout)
    return out


def test_both_models_show_each_models_extremes(model_sweeps):
    # Reference: the separate --model paper and --model capstan runs of the same grid (the
    # same solve: the results do not depend on the model, so the extremes agree exactly,
    # up to the 4 decimals printed).
    both_dir, both_out = model_sweeps["both"]
    summary = no_nan_json((both_dir / "summary.json").read_text())
    for model in ("paper", "capstan"):
        alone = no_nan_json((model_sweeps[model][0] / "summary.json").read_text())
        for key in ("max", "min"):
            expected = alone[f"{key}_total_load"]
            got = summary["load_extremes"][model][key]
            assert got["load_N"] == pytest.approx(expected["load_N"], rel=1e-12)
            assert (got["train_deg"], got["elevation_deg"]) == (
                expected["train_deg"], expected["elevation_deg"])
            line = (f"lowest-branch {key} total load ({model}; not the design value): "
                    f"{expected['load_N']:.4f} N at train "
                    f"{expected['train_deg']:g} deg, elevation {expected['elevation_deg']:g} deg")
            assert line in both_out
    # the capstan tension is more than twice the paper load here (1019.90 vs 410.76 N)
    assert summary["load_extremes"]["capstan"]["max"]["load_N"] > \
        2 * summary["load_extremes"]["paper"]["max"]["load_N"]


def test_both_models_in_the_report_and_the_load_map(model_sweeps):
    from PIL import Image

    both_dir, _ = model_sweeps["both"]
    html = (both_dir / "report.html").read_text()
    for model in ("paper", "capstan"):
        extreme = no_nan_json((model_sweeps[model][0] / "summary.json").read_text())
        # the design value in bold, the lowest-branch maximum beside it
        assert f"<b>{extreme['design_load']['load_N']:.4f} N</b>" in html
        assert f"{extreme['max_total_load']['load_N']:.4f} N at train" in html
    assert "paper model: lower load + upper load" in html
    assert "capstan model: belt tension at the automat" in html
    # one panel per model: the picture is twice as tall as a one-model map
    single = Image.open(model_sweeps["paper"][0] / "plots" / "loadmap.png").size
    double = Image.open(both_dir / "plots" / "loadmap.png").size
    assert double[0] == single[0] and double[1] == 2 * single[1]


def test_both_models_in_the_study_lines(tmp_path, model_sweeps):
    # Reference: the sweep of the same grid and config (chain.speed is the example's 3.5).
    result = invoke("study", EXAMPLE_PATH, "--vary", "chain.speed=3.5", *SMALL_GRID,
                    "--model", "both", "-o", tmp_path / "s", "--jobs", 1)
    assert result.exit_code == 0, result.output
    no_traceback(result)
    line = next(x for x in result.stdout.splitlines() if x.strip().startswith("ran "))
    for model in ("paper", "capstan"):
        extreme = no_nan_json((model_sweeps[model][0] / "summary.json").read_text())
        assert f"({model}) {extreme['max_total_load']['load_N']:.2f} N" in line
