"""The capstan model with the guides' axes swapped (lower on elevation, upper on train) is
refused before any solve, by every command and in the config (docs/model.md section 6).
"""

from __future__ import annotations

import pytest
from conftest import config_text, error_lines, invoke, no_traceback


@pytest.fixture()
def swapped(tmp_path):
    """The example with the guides' axes swapped: lower on elevation, upper on train."""
    path = tmp_path / "swapped.yaml"
    path.write_text(config_text({"guides.lower.moves_with": "elevation",
                                 "guides.upper.moves_with": "train"}))
    return path


@pytest.mark.parametrize("command", ["point", "sweep", "path", "study"])
def test_capstan_with_swapped_axes_is_refused_before_solving(swapped, command, tmp_path):
    # Reference: docs/model.md section 6: the belt runs from the ship (lower guide, train) into
    # the turret (upper guide, elevation); the other way round the march has no meaning.
    args = {"point": ["point", "--config", swapped, "--train", 1, "--elev", 2],
            "sweep": ["sweep", swapped, "-o", tmp_path / "o"],
            "path": ["path", "--config", swapped, "--train", "0:10", "--elev", 5, "-o",
                     tmp_path / "o.parquet"],
            "study": ["study", swapped, "--vary", "chain.speed=3.5", "-o", tmp_path / "o"],
            }[command]
    for model in ("capstan", "both"):
        result = invoke(*args, "--model", model)
        assert result.exit_code == 2, result.output
        no_traceback(result)
        (line,) = error_lines(result)
        assert "guides.lower.moves_with" in line and "train" in line, line
        assert not (tmp_path / "o").exists() and not (tmp_path / "o.parquet").exists()


def test_capstan_config_with_swapped_axes_is_invalid(tmp_path):
    path = tmp_path / "swapped-capstan.yaml"
    path.write_text(config_text({"guides.lower.moves_with": "elevation",
                                 "guides.upper.moves_with": "train",
                                 "load_model": "capstan"}))
    result = invoke("validate", path)
    assert result.exit_code == 2, result.output
    (line,) = error_lines(result)
    assert "guides.lower.moves_with" in line


def test_validate_says_capstan_is_not_available_with_swapped_axes(swapped):
    result = invoke("validate", swapped)
    no_traceback(result)
    assert f"config {swapped}: valid" in result.stdout
    assert "capstan load model (--model capstan/both): not available: " \
        "guides.lower.moves_with" in result.stdout
