"""Tests for feedload.config: loading the example, defaults, validation errors, CLI ranges."""

import contextlib
import copy
import dataclasses
import os
import pickle
import threading

import numpy as np
import pytest
import yaml

from feedload.config import (
    MAX_CONFIG_BYTES,
    OPTIONAL_FIELDS,
    Config,
    ConfigError,
    GridAxis,
    Limits,
    Pose,
    example_config_path,
    load_config,
    parse_config,
    parse_range,
)

EXAMPLE_TEXT = example_config_path().read_text(encoding="utf-8")
EXAMPLE = yaml.safe_load(EXAMPLE_TEXT)


def mutated(change) -> str:
    """The example as YAML text after ``change(data)`` mutated a deep copy of it."""
    data = copy.deepcopy(EXAMPLE)
    change(data)
    return yaml.safe_dump(data, sort_keys=False)


def setter(dotted: str, value):
    """A mutation setting ``data[a][b]... = value``."""
    *parents, last = dotted.split(".")

    def change(data):
        for key in parents:
            data = data[key]
        data[last] = value

    return change


def deleter(dotted: str):
    *parents, last = dotted.split(".")

    def change(data):
        for key in parents:
            data = data[key]
        del data[last]

    return change


# ----------------------------------------------------------------------------- good configs


def test_example_loads_with_file_values():
    cfg = load_config(example_config_path())
    assert isinstance(cfg, Config)
    assert cfg.source_path == str(example_config_path())
    assert cfg.source_text == EXAMPLE_TEXT
    assert (cfg.chain.linear_density, cfg.chain.speed, cfg.chain.friction) == (18.0, 3.5, 0.18)
    assert cfg.chain.fixed_guide_force == 0.0
    assert set(cfg.guides) == {"lower", "upper"}
    lower, upper = cfg.guides["lower"], cfg.guides["upper"]
    assert (lower.name, lower.moves_with, lower.pieces) == ("lower", "train", 25)
    assert (upper.name, upper.moves_with, upper.pieces) == ("upper", "elevation", 12)
    assert lower.piece_length == upper.piece_length == 0.08
    assert lower.stiffness.bend_x == 80.0 and lower.stiffness.axial == 5.0e5
    np.testing.assert_allclose(upper.end.position, [-0.15, 0.25, 2.45])
    np.testing.assert_allclose(upper.end.direction, [0, -0.6, 0.8])
    np.testing.assert_allclose(cfg.mount.elevation_axis.point, [0, 0, 2.6])
    np.testing.assert_allclose(cfg.mount.elevation_axis.direction, [0, -1, 0])
    assert cfg.load_model == "paper"
    np.testing.assert_array_equal(cfg.gravity, [0, 0, -9.80665])
    assert lower.limits is None and upper.limits is None


def test_poses_are_orthonormal_frames():
    cfg = parse_config(EXAMPLE_TEXT)
    for guide in cfg.guides.values():
        for pose in (guide.start, guide.end):
            assert np.linalg.norm(pose.direction) == pytest.approx(1.0)
            assert np.linalg.norm(pose.normal) == pytest.approx(1.0)
            assert np.dot(pose.normal, pose.direction) == pytest.approx(0.0, abs=1e-15)
            frame = pose.frame
            np.testing.assert_allclose(frame.T @ frame, np.eye(3), atol=1e-15)
            assert np.linalg.det(frame) == pytest.approx(1.0)
            np.testing.assert_array_equal(frame[:, 0], pose.normal)
            np.testing.assert_array_equal(frame[:, 2], pose.direction)


def test_direction_normalised_and_normal_orthogonalised():
    text = mutated(
        setter(
            "guides.lower.start",
            {"position": [0.2, 0, 0], "direction": [0, 0, 2], "normal": [1, 0, 1]},
        )
    )
    pose = parse_config(text).guides["lower"].start
    np.testing.assert_allclose(pose.direction, [0, 0, 1])
    np.testing.assert_allclose(pose.normal, [1, 0, 0], atol=1e-15)
    np.testing.assert_allclose(pose.frame[:, 1], [0, 1, 0], atol=1e-15)


def test_pose_constructed_directly_is_normalised_and_read_only():
    pose = Pose(position=[1, 2, 3], direction=[0, 3, 0], normal=[2, 1, 0])
    np.testing.assert_allclose(pose.direction, [0, 1, 0])
    np.testing.assert_allclose(pose.normal, [1, 0, 0])
    with pytest.raises(ValueError):
        pose.position[0] = 5.0
    with pytest.raises(ValueError, match="parallel"):
        Pose(position=[0, 0, 0], direction=[0, 0, 1], normal=[0, 0, -2])


def test_defaults_when_optional_fields_omitted():
    def change(data):
        del data["chain"]["fixed_guide_force"], data["gravity"], data["load_model"]

    cfg = parse_config(mutated(change), source_path="x.yaml")
    assert cfg.chain.fixed_guide_force == 0.0
    np.testing.assert_array_equal(cfg.gravity, [0, 0, -9.80665])
    assert cfg.load_model == "paper"
    assert cfg.guides["lower"].limits is None
    assert cfg.source_path == "x.yaml"


def test_optional_fields_table_holds_what_parsing_fills_in():
    """OPTIONAL_FIELDS (what a study varies where the config is silent) agrees with the parser:
    each field left out parses to the value the table gives for it."""
    def leave_out(path):
        def change(data):
            for guide in ("lower", "upper"):  # limits with every field: each one's default
                data["guides"][guide]["limits"] = {"bend_x": 30.0, "bend_y": 30.0,
                                                   "twist": 30.0, "axial": [-0.01, 0.01]}
                data["guides"][guide]["min_bend_radius"] = 0.3
                data["guides"][guide]["mass_per_piece"] = 0.3
                data["guides"][guide]["carries_belt_weight"] = True
            data.setdefault("assembly", {"train": 0.0, "elevation": 0.0})
            if path[0] == "ship":  # the ship stands in for gravity: a file gives one of them
                del data["gravity"]
                data["ship"] = {"heel": 10.0, "trim": 5.0}
            node = data
            for key in path[:-1]:
                node = node["lower"] if key == "*" else node[key]
            del node[path[-1]]
        return change

    for path, default in OPTIONAL_FIELDS.items():
        cfg = parse_config(mutated(leave_out(path)))
        value = cfg
        for key in path:
            value = value["lower"] if key == "*" else getattr(value, key)
        if default == {}:
            assert value is None or dataclasses.asdict(value) == dataclasses.asdict(
                type(value)()), path
        elif isinstance(default, list):
            assert value.tolist() == default, path
        else:
            assert value == default, path


def test_optional_fields_when_given():
    def change(data):
        data["chain"]["fixed_guide_force"] = 12.5
        data["gravity"] = [0, 0, 0]
        data["load_model"] = "capstan"
        data["guides"]["lower"]["limits"] = {
            "bend_x": 12,
            "bend_y": 12.5,
            "twist": 15,
            "axial": [-0.002, 0.002],
        }
        data["guides"]["upper"]["limits"] = {"twist": 180, "axial": None}

    cfg = parse_config(mutated(change))
    assert cfg.chain.fixed_guide_force == 12.5
    np.testing.assert_array_equal(cfg.gravity, [0, 0, 0])
    assert cfg.load_model == "capstan"
    assert cfg.guides["lower"].limits == Limits(12.0, 12.5, 15.0, (-0.002, 0.002))
    assert cfg.guides["upper"].limits == Limits(twist=180.0)


def test_exponent_without_dot_is_a_number_and_duplicates_rejected():
    text = EXAMPLE_TEXT.replace("axial: 5.0e5", "axial: 5e5")
    assert parse_config(text).guides["upper"].stiffness.axial == 5e5
    with pytest.raises(ConfigError, match="duplicate key 'speed'"):
        parse_config(EXAMPLE_TEXT.replace("speed: 3.5", "speed: 3.5\n  speed: 4"))


def test_example_grid_values():
    grid = parse_config(EXAMPLE_TEXT).grid
    train, elevation = grid.train.values(), grid.elevation.values()
    assert len(train) == 361 and (train[0], train[-1]) == (-180.0, 180.0)
    assert len(elevation) == 96 and (elevation[0], elevation[-1]) == (-10.0, 85.0)
    np.testing.assert_array_equal(np.diff(train), 1.0)


def test_fine_grid_is_exact():
    values = GridAxis(-180, 180, 0.1).values()
    assert len(values) == 3601
    assert values[0] == -180.0 and values[-1] == 180.0
    assert values[1800] == 0.0 and values[1801] == 0.1


@pytest.mark.parametrize(
    ("axis", "expected"),
    [
        (GridAxis(5, 5, 1), [5.0]),  # single value
        (GridAxis(0, 1, 0.3), [0.0, 0.3, 0.6, 0.9]),  # non-integral: last value <= stop
        (GridAxis(0.1, 0.3, 0.1), [0.1, 0.2, 0.3]),  # float drift at the end
    ],
)
def test_grid_axis_values(axis, expected):
    assert axis.values().tolist() == expected
    assert axis.count == len(expected)


def test_load_missing_file(tmp_path):
    path = tmp_path / "nope.yaml"
    with pytest.raises(ConfigError) as info:
        load_config(path)
    assert info.value.field == ""
    assert str(path) in str(info.value) and "No such file" in str(info.value)


def test_config_file_over_the_size_limit_is_refused_before_it_is_read(tmp_path):
    """A large file (a 200 MB scalar takes PyYAML minutes) is refused by its size, naming the
    file, its size and the limit; a pipe by what it gives."""
    path = tmp_path / "big.yaml"
    with open(path, "wb") as file:
        file.truncate(200 * 2**20)  # sparse: 200 MiB of NUL bytes, not invalid as UTF-8 text
    with pytest.raises(ConfigError) as info:
        load_config(path)
    assert info.value.field == ""
    assert str(info.value) == (f"cannot read config file '{path}': it is 200.0 MiB "
                               "(209715200 bytes), over the 1 MiB limit for a config file")
    with pytest.raises(ConfigError, match="characters long, over the 1 MiB limit"):
        parse_config("x" * (MAX_CONFIG_BYTES + 1))
    fifo = tmp_path / "pipe.yaml"
    os.mkfifo(fifo)
    writer = threading.Thread(target=lambda: fifo.write_bytes(b"#" * (MAX_CONFIG_BYTES + 10)))
    writer.start()
    with pytest.raises(ConfigError, match="it is more than 1 MiB, over the 1 MiB limit"):
        load_config(fifo)
    with contextlib.suppress(OSError):
        os.close(os.open(fifo, os.O_RDONLY | os.O_NONBLOCK))  # let the writer finish
    writer.join(10)
    # at the limit a file is read as ever
    path.write_text(EXAMPLE_TEXT + "#" * (MAX_CONFIG_BYTES - len(EXAMPLE_TEXT.encode())))
    assert load_config(path).chain.speed == EXAMPLE["chain"]["speed"]


def test_error_pickles_and_formats():
    err = pickle.loads(pickle.dumps(ConfigError("chain.speed", "must be > 0, got 0")))
    assert (err.field, err.message) == ("chain.speed", "must be > 0, got 0")
    assert str(err) == "chain.speed: must be > 0, got 0"
    assert str(ConfigError("", "invalid YAML: x")) == "invalid YAML: x"
    assert isinstance(err, ValueError)


# ----------------------------------------------------------------------------- bad configs

LOWER = "guides.lower"


def _rename_stiffness(data):
    data["guides"]["lower"]["stifness"] = data["guides"]["lower"].pop("stiffness")


BAD = [
    pytest.param(
        _rename_stiffness,
        f"{LOWER}.stifness",
        "unknown key; allowed: carries_belt_weight, end, limits, mass_per_piece, "
        "min_bend_radius, moves_with, piece_length, pieces, start,",
        id="unknown-key",
    ),
    pytest.param(
        setter("colour", "grey"), "colour", "unknown key; allowed: assembly, chain,",
        id="unknown-top-key"
    ),
    pytest.param(
        setter("guides.middle", {}),
        "guides.middle",
        "unknown key; allowed: lower, upper",
        id="third-guide",
    ),
    pytest.param(
        deleter("chain.speed"), "chain.speed", "required field is missing", id="missing-field"
    ),
    pytest.param(
        deleter("guides.upper"), "guides.upper", "required field is missing", id="missing-guide"
    ),
    pytest.param(setter("chain", 5), "chain", "must be a mapping, got 5", id="not-mapping"),
    pytest.param(
        setter("chain.friction", "high"),
        "chain.friction",
        "must be a number, got 'high'",
        id="string-number",
    ),
    pytest.param(
        setter("chain.linear_density", True),
        "chain.linear_density",
        "must be a number, got True",
        id="bool-number",
    ),
    pytest.param(
        setter("chain.speed", float("nan")), "chain.speed", "must be finite, got nan", id="nan"
    ),
    pytest.param(
        setter(f"{LOWER}.piece_length", float("inf")),
        f"{LOWER}.piece_length",
        "must be finite, got inf",
        id="inf",
    ),
    pytest.param(
        setter("chain.friction", -0.1),
        "chain.friction",
        "must be >= 0, got -0.1",
        id="negative-friction",
    ),
    pytest.param(setter("chain.speed", 0), "chain.speed", "must be > 0, got 0", id="zero-speed"),
    # the bend limit is a radius: > 0, and the message says so and how to turn it off
    *[pytest.param(
        setter("guides.upper.min_bend_radius", value), "guides.upper.min_bend_radius",
        f"must be a radius > 0 [m] (leave it out for no bend check), got {shown}",
        id=f"min-bend-radius-{shown}") for value, shown in ((0, "0"), (-0.2, "-0.2"))],
    pytest.param(
        setter("guides.lower.min_bend_radius", "tight"), "guides.lower.min_bend_radius",
        "must be a number, got 'tight'", id="min-bend-radius-text"),
    pytest.param(
        setter(f"{LOWER}.pieces", 2),
        f"{LOWER}.pieces",
        "must be an integer >= 3, got 2",
        id="pieces-2",
    ),
    pytest.param(
        setter(f"{LOWER}.pieces", 2.5),
        f"{LOWER}.pieces",
        "must be an integer >= 3, got 2.5",
        id="pieces-2.5",
    ),
    pytest.param(
        setter(f"{LOWER}.pieces", True),
        f"{LOWER}.pieces",
        "must be an integer >= 3, got True",
        id="pieces-bool",
    ),
    pytest.param(
        setter("mount.train_axis.direction", [0, 0, 0]),
        "mount.train_axis.direction",
        "must be a non-zero vector, got [0, 0, 0]",
        id="zero-vector",
    ),
    pytest.param(
        setter("gravity", [0, -9.8]),
        "gravity",
        "must be a list of 3 numbers, got",
        id="short-vector",
    ),
    pytest.param(
        setter(f"{LOWER}.end.position", [0, "x", 0]),
        f"{LOWER}.end.position",
        "must be a list of 3 numbers, got [0, 'x', 0]",
        id="vector-string",
    ),
    pytest.param(setter("gravity", [0, 0, float("nan")]), "gravity", "finite", id="vector-nan"),
    pytest.param(
        setter(f"{LOWER}.start.normal", [0, 0, -5]),
        f"{LOWER}.start.normal",
        "must not be parallel to direction",
        id="parallel-normal",
    ),
    pytest.param(
        setter(f"{LOWER}.moves_with", "trian"),
        f"{LOWER}.moves_with",
        "must be one of train, elevation, got 'trian'",
        id="bad-enum",
    ),
    pytest.param(
        setter("load_model", "capstain"),
        "load_model",
        "must be one of paper, capstan, got 'capstain'",
        id="bad-load-model",
    ),
    pytest.param(
        setter("grid.train.stop", -200),
        "grid.train.stop",
        "must be >= start (-180), got -200",
        id="negative-range",
    ),
    pytest.param(
        setter("grid.train", {"start": -180, "stop": -170, "step": 20}),
        "grid.train.step",
        "larger than the range stop-start (10), got 20",
        id="step-over-range",
    ),
    pytest.param(
        setter("grid.elevation.step", 0),
        "grid.elevation.step",
        "must be > 0, got 0",
        id="step-zero",
    ),
    pytest.param(
        setter("grid.elevation.step", 1e-4),
        "grid.elevation.step",
        "more than the maximum 100000",
        id="too-many-values",
    ),
    pytest.param(
        setter(f"{LOWER}.limits", {"axial": [0.002, -0.002]}),
        f"{LOWER}.limits.axial",
        "must have min < max, got [0.002, -0.002]",
        id="axial-min-over-max",
    ),
    pytest.param(
        setter(f"{LOWER}.limits", {"axial": [0.001, 0.002]}),
        f"{LOWER}.limits.axial",
        "min <= 0 <= max",
        id="axial-excludes-zero",
    ),
    pytest.param(
        setter(f"{LOWER}.limits", {"twist": 0}),
        f"{LOWER}.limits.twist",
        "must be > 0 and <= 180 [deg], got 0",
        id="zero-angle-limit",
    ),
    pytest.param(
        setter(f"{LOWER}.limits", {"bend_x": 12, "bend": 3}),
        f"{LOWER}.limits.bend",
        "unknown key",
        id="limits-unknown",
    ),
]


@pytest.mark.parametrize(("change", "field", "message"), BAD)
def test_bad_config(change, field, message):
    with pytest.raises(ConfigError) as info:
        parse_config(mutated(change))
    assert info.value.field == field
    assert message in info.value.message
    assert str(info.value) == f"{field}: {info.value.message}"
    assert "\n" not in str(info.value)


def test_negative_stiffness_exact_message():
    text = mutated(setter("guides.upper.stiffness.twist", -3))
    with pytest.raises(ConfigError) as info:
        parse_config(text)
    assert str(info.value) == "guides.upper.stiffness.twist: must be > 0, got -3"


def test_first_error_in_document_order_is_reported():
    def change(data):
        data["chain"]["speed"] = -1
        data["grid"]["train"]["step"] = 0

    with pytest.raises(ConfigError) as info:
        parse_config(mutated(change))
    assert info.value.field == "chain.speed"


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("chain: {speed: [1, 2\n", "invalid YAML: "),
        ("- 1\n- 2\n", "top level must be a mapping"),
        ("", "empty"),
        ("just a string\n", "top level must be a mapping"),
    ],
    ids=["malformed", "list", "empty", "scalar"],
)
def test_bad_file(text, message):
    with pytest.raises(ConfigError) as info:
        parse_config(text)
    assert info.value.field == ""
    assert message in str(info.value)


def test_malformed_yaml_names_the_line():
    with pytest.raises(ConfigError) as info:
        parse_config("chain:\n  speed: 1\n  friction: a: b\n")
    assert (
        str(info.value) == "invalid YAML: mapping values are not allowed here (line 3, column 14)"
    )


# ----------------------------------------------------------------------------- parse_range


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("-180:180:1", (-180.0, 180.0, 1.0, 361)),
        ("-180:180:0.1", (-180.0, 180.0, 0.1, 3601)),
        ("30:30:1", (30.0, 30.0, 1.0, 1)),
        (" 0 : 10 : 2.5 ", (0.0, 10.0, 2.5, 5)),
    ],
)
def test_parse_range_good(text, expected):
    axis = parse_range(text, "--train")
    assert (axis.start, axis.stop, axis.step, len(axis.values())) == expected


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("a:b", "expected START:STOP:STEP"),
        ("0:10", "expected START:STOP:STEP"),
        ("0:10:1:2", "expected START:STOP:STEP"),
        ("0:x:1", "expected START:STOP:STEP"),
        ("0:10:0", "step must be > 0, got 0"),
        ("0:10:-1", "step must be > 0, got -1"),
        ("10:0:1", "stop must be >= start (10), got 0"),
        ("0:10:20", "step larger than the range"),
        ("0:nan:1", "must be finite"),
        ("-inf:0:1", "must be finite"),
        ("0:360:0.001", "more than the maximum"),
    ],
)
def test_parse_range_bad(text, message):
    with pytest.raises(ConfigError) as info:
        parse_range(text, "--elevation")
    assert info.value.field == "--elevation"
    assert message in info.value.message
