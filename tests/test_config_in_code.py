"""A config built and changed in code: from_dict/to_dict, with_values, the records refusing
invalid values when built (with the CLI's own line), and a run's id and stored config
describing the values that were solved (issue 28)."""

from __future__ import annotations

import copy
import dataclasses
import json

import numpy as np
import pandas as pd
import pytest
from conftest import ISSUE_27_CHANGES, SMALL_MOUNT_TEXT, config_text, invoke, one_line_error

from feedload.config import (
    Config,
    ConfigError,
    GridAxis,
    example_config_path,
    load_config,
    load_yaml,
    parse_config,
)
from feedload.errors import FeedloadError

EXAMPLE_TEXT = example_config_path().read_text(encoding="utf-8")
EXAMPLE = load_yaml(EXAMPLE_TEXT)  # 5.0e5 is a number (plain PyYAML: a string)


# ----------------------------------------------------------------------------- from a mapping


def test_from_dict_of_the_example_mapping_has_the_files_values():
    from_file = load_config(example_config_path())
    built = Config.from_dict(copy.deepcopy(EXAMPLE))
    assert built.to_dict() == from_file.to_dict()
    # the numbers written in configs/naval30.yaml
    assert (built.chain.linear_density, built.chain.speed, built.chain.friction) == (
        18.0, 3.5, 0.18)
    assert built.guides["lower"].pieces == 25 and built.guides["upper"].pieces == 12
    np.testing.assert_allclose(built.guides["upper"].end.direction, [0, -0.6, 0.8])
    # the other doors take a mapping too (parse_config(dict) used to fail on .read)
    assert parse_config(copy.deepcopy(EXAMPLE)).to_dict() == from_file.to_dict()
    assert load_config(copy.deepcopy(EXAMPLE)).to_dict() == from_file.to_dict()


def test_from_dict_reports_as_a_file_would():
    data = copy.deepcopy(EXAMPLE)
    data["chain"]["sped"] = 4.0
    with pytest.raises(ConfigError) as err:
        Config.from_dict(data)
    assert str(err.value) == ("chain.sped: unknown key; allowed: fixed_guide_force, friction, "
                              "linear_density, speed")
    with pytest.raises(ConfigError, match="^the top level must be a mapping"):
        Config.from_dict([1, 2])


@pytest.mark.parametrize("changes", [{}, ISSUE_27_CHANGES], ids=["example", "issue27"])
def test_to_dict_and_the_canonical_text_round_trip(changes):
    """Read back, the canonical text gives the same values and the same text (a slanted
    direction is written as given, so normalising it again moves nothing)."""
    config = parse_config(config_text(changes))
    again = parse_config(config.canonical_text)
    assert again.to_dict() == config.to_dict()
    assert again.canonical_text == config.canonical_text
    assert Config.from_dict(config.to_dict()).canonical_text == config.canonical_text
    # every field is written, defaults too: leaving one out gives the same text
    assert "fixed_guide_force: 0.0" in config.canonical_text
    data = load_yaml(config_text(changes))
    del data["chain"]["fixed_guide_force"]
    assert Config.from_dict(data).sha256 == config.sha256


# ----------------------------------------------------------------------------- with_values


def test_with_values_changes_the_fields_named_and_nothing_else():
    base = load_config(example_config_path())
    changed = base.with_values({"chain.speed": 4.0, "guides.upper.stiffness.twist": 3.0,
                                "gravity.2": -9.81, "guides.lower.limits.bend_x": 40})
    assert changed is not base and base.chain.speed == 3.5
    assert changed.chain.speed == 4.0
    assert changed.guides["upper"].stiffness.twist == 3.0
    assert changed.gravity.tolist() == [0.0, 0.0, -9.81]
    assert changed.guides["lower"].limits.bend_x == 40.0
    expected = base.to_dict()
    expected["chain"]["speed"] = 4.0
    expected["guides"]["upper"]["stiffness"]["twist"] = 3.0
    expected["gravity"][2] = -9.81
    expected["guides"]["lower"]["limits"] = {"bend_x": 40.0, "bend_y": None, "twist": None,
                                             "axial": None}
    assert changed.to_dict() == expected
    assert changed.sha256 != base.sha256


def test_with_values_names_a_path_that_does_not_exist_and_what_is_there():
    base = load_config(example_config_path())
    with pytest.raises(ConfigError) as err:
        base.with_values({"chain.sped": 4.0})
    # the line `feedload validate` gives for the key in a file, and the nearest name
    assert str(err.value) == ("chain.sped: unknown key; allowed: fixed_guide_force, friction, "
                              "linear_density, speed (did you mean chain.speed?)")
    with pytest.raises(ConfigError, match="^gravity.3: no such field: gravity is a list of 3"):
        base.with_values({"gravity.3": 1.0})
    with pytest.raises(ConfigError, match="^chain.speed.x: no such field: chain.speed is a "
                                          "value"):
        base.with_values({"chain.speed.x": 1.0})
    # a value that is not allowed: the line a file with it gets
    with pytest.raises(ConfigError) as err:
        base.with_values({"guides.upper.limits.bend_x": 400})
    assert str(err.value) == "guides.upper.limits.bend_x: must be > 0 and <= 180 [deg], got 400"


# ----------------------------------------------------------------------------- refused when built


def _cli_line(tmp_path, changes) -> str:
    """What ``feedload validate`` says of the example with ``changes``, after 'config PATH: '."""
    path = tmp_path / "edited.yaml"
    path.write_text(config_text(changes), encoding="utf-8")
    line = one_line_error(invoke("validate", path), "config")
    return line.split(f"config {path}: ", 1)[1]


def test_the_issues_invalid_values_are_refused_when_built_with_the_clis_line(tmp_path):
    config = load_config(example_config_path())
    upper, chain = config.guides["upper"], config.chain
    cases = [
        ({"guides.upper.pieces": 2}, lambda: dataclasses.replace(upper, pieces=2)),
        ({"guides.upper.moves_with": "trian"},
         lambda: dataclasses.replace(upper, moves_with="trian")),
        ({"chain.linear_density": -18.0},
         lambda: dataclasses.replace(chain, linear_density=-18.0)),
        ({"guides.upper.stiffness.twist": -3.0},
         lambda: config.with_values({"guides.upper.stiffness.twist": -3.0})),
    ]
    for changes, build in cases:
        expected = _cli_line(tmp_path, changes)
        with pytest.raises(ConfigError) as err:
            build()
        assert str(err.value) == expected, changes
    assert expected == "guides.upper.stiffness.twist: must be > 0, got -3"
    # a stiffness built on its own does not know whose it is: the same rule, named from
    # its own fields
    with pytest.raises(ConfigError) as err:
        dataclasses.replace(upper.stiffness, twist=-3.0)
    assert expected.endswith(str(err.value)) and str(err.value).startswith("stiffness.twist")


def test_a_config_of_invalid_parts_is_refused_not_solved():
    config = load_config(example_config_path())
    with pytest.raises(ConfigError, match="^chain: must be a mapping"):
        dataclasses.replace(config, chain="fast")
    with pytest.raises(ConfigError, match="^guides.lower: must be the guide named lower"):
        dataclasses.replace(config, guides={"lower": config.guides["upper"],
                                            "upper": config.guides["upper"]})
    with pytest.raises(ConfigError, match="^assembly.train: must be within the grid's train"):
        dataclasses.replace(config, assembly=dataclasses.replace(config.assembly, train=400))
    with pytest.raises(ConfigError, match="^GridAxis.step: must be > 0, got 0"):
        GridAxis(0, 10, 0)


def test_config_error_is_a_feedload_error_with_the_usage_exit_status():
    err = ConfigError("chain.speed", "must be > 0, got -1")
    assert isinstance(err, FeedloadError) and isinstance(err, ValueError)
    assert err.exit_code == 2 and str(err) == "chain.speed: must be > 0, got -1"


# ----------------------------------------------------------------------------- what a run stores


def _sweep(config, out):
    """Solve a 3 x 2 grid of ``config`` and write the set as ``feedload sweep`` does."""
    from feedload.io.sweepdir import write_sweep
    from feedload.workflows.sweep import run_sweep
    axes = {"train": GridAxis(-10, 10, 10), "elevation": GridAxis(0, 10, 10)}
    result = run_sweep(config, workers=1, **axes)
    write_sweep(out, result)
    return result


def test_a_changed_speed_changes_the_run_id_the_stored_config_and_the_loads(tmp_path):
    """Issue 28: speeds 3.5 and 4.0 had the same run id and the set stored 3.5."""
    from feedload.io import read_metadata
    base = parse_config(SMALL_MOUNT_TEXT)
    assert base.chain.speed == 3.5 and base.chain.fixed_guide_force == 0.0
    by_path = base.with_values({"chain.speed": 4.0})
    by_replace = dataclasses.replace(base, chain=dataclasses.replace(base.chain, speed=4.0))
    assert by_replace.canonical_text == by_path.canonical_text  # the same values
    first = _sweep(base, tmp_path / "v35")
    second = _sweep(by_replace, tmp_path / "v40")
    assert first.run_id != second.run_id
    for out, speed, result in ((tmp_path / "v35", 3.5, first), (tmp_path / "v40", 4.0, second)):
        stored = read_metadata(out / "loadmap.parquet")
        assert parse_config(stored["config"]).chain.speed == speed
        assert stored["run_id"] == result.run_id
        summary = json.loads((out / "summary.json").read_text())
        import hashlib
        assert summary["config_sha256"] == hashlib.sha256(
            stored["config"].encode("utf-8")).hexdigest()
        assert summary["config"] == "(not read from a file)"
    # docs/model.md section 5: with F_f = 0 every term of the paper load is proportional
    # to rho v^2, and the shapes do not depend on v, so the loads scale by (4 / 3.5)^2
    # (float rounding only)
    a, b = (pd.read_parquet(out / "loadmap.parquet") for out in (tmp_path / "v35",
                                                                 tmp_path / "v40"))
    assert a["ok"].all() and b["ok"].all()
    for column in ("lower_load_N", "upper_load_N", "total_load_N"):
        np.testing.assert_allclose(b[column], a[column] * (4.0 / 3.5) ** 2, rtol=1e-12)


def test_the_summary_says_a_config_changed_in_code(small_mount):
    from feedload.config.mapping import config_origin
    read = load_config(small_mount)
    assert config_origin(read) == small_mount
    assert config_origin(read.with_values({"chain.speed": 4.0})) == (
        f"{small_mount} (changed in code)")
    # the same values as the file: still the file
    assert config_origin(read.with_values({"chain.speed": 3.5})) == small_mount
