"""Bad configuration from every door: a hypothesis property test over mutated configs and
corrupted YAML (``parse_config`` and ``feedload validate`` agree, in one line, never a
crash), malformed YAML, bad fields named, numeric edge cases and degenerate geometry.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest
import yaml
from conftest import (
    config_text,
    example_data,
    invoke,
    no_traceback,
    one_line_error,
)
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from feedload.config import ConfigError, parse_config

DEGENERATE = [
    ({"guides.upper.start.normal": [0, 0, 2]}, "guides.upper.start.normal",
     "must not be parallel to direction"),
    ({"guides.lower.end.normal": [0, 0, -1]}, "guides.lower.end.normal",
     "must not be parallel to direction"),
    ({"mount.train_axis.direction": [0, 0, 0]}, "mount.train_axis.direction",
     "must be a non-zero vector"),
    ({"mount.elevation_axis.direction": [0.0, 0.0, 0.0]}, "mount.elevation_axis.direction",
     "must be a non-zero vector"),
    ({"guides.lower.start.direction": [0, 0, 0]}, "guides.lower.start.direction",
     "must be a non-zero vector"),
    ({"guides.upper.pieces": 2}, "guides.upper.pieces", "must be an integer >= 3"),
]


@pytest.mark.parametrize("changes, field, message", DEGENERATE,
                         ids=[case[1] for case in DEGENERATE])
def test_degenerate_geometry_is_a_clear_error_from_every_door(tmp_path, changes, field,
                                                              message):
    text = config_text(changes)
    with pytest.raises(ConfigError) as caught:
        parse_config(text)
    assert caught.value.field == field and message in caught.value.message
    path = tmp_path / "degenerate.yaml"
    path.write_text(text)
    for args in (["validate", path],
                 ["sweep", path, "-o", tmp_path / "out"],
                 ["point", "--config", path, "--train", 0, "--elev", 0]):
        one_line_error(invoke(*args), f"{field}: {message}")
    assert not (tmp_path / "out").exists()


EXAMPLE = example_data()


def _paths(node, prefix=""):
    """Every dotted path of the example (mappings and list elements)."""
    out = []
    items = node.items() if isinstance(node, dict) else (
        enumerate(node) if isinstance(node, list) else ())
    for key, value in items:
        path = f"{prefix}.{key}" if prefix else str(key)
        out.append(path)
        out += _paths(value, path)
    return out


PATHS = _paths(EXAMPLE)


_nan, _inf = float("nan"), float("inf")


numbers = st.one_of(
    st.floats(min_value=-1e12, max_value=1e12),
    st.integers(min_value=-10**12, max_value=10**12),
    st.sampled_from([0, 0.0, -0.0, -1, 1, 2, 3, 180, 181, 1e-300, -1e-12, _nan, _inf, -_inf]),
)


values = st.one_of(
    numbers,
    st.sampled_from([None, True, False, "", "abc", "1.0", "nan", "train", "elevation",
                     "paper", "capstan", [], {}, [0, 0, 0], [1, 0, 0], [0, 0, 1],
                     [1, 2], [1, 2, 3, 4], [_nan, 0, 1], [0, "x", 1]]),
    st.text(max_size=8),
    st.lists(numbers, max_size=4),
    st.dictionaries(st.sampled_from(["start", "stop", "step", "point", "direction",
                                     "position", "normal", "bend_x", "bend_y", "twist",
                                     "axial", "x"]), numbers, max_size=4),
)


KEYS = st.text(alphabet="abcdefghijklmnopqrstuvwxyz_", min_size=1, max_size=8)


mutation = st.one_of(
    st.tuples(st.just("set"), st.sampled_from(PATHS), values),
    st.tuples(st.just("delete"), st.sampled_from(PATHS), st.none()),
    st.tuples(st.just("add"), st.sampled_from([""] + PATHS), st.tuples(KEYS, values)),
)


def _node(data, parts):
    node = data
    for part in parts:
        if isinstance(node, dict) and part in node:
            node = node[part]
        elif isinstance(node, list) and part.isdigit() and int(part) < len(node):
            node = node[int(part)]
        else:
            return None
    return node


def _apply(data, kind, path, payload):
    """Apply one mutation; the dotted path it touched, or None if it no longer applies."""
    parts = path.split(".") if path else []
    if kind == "add":
        node = _node(data, parts)
        key, value = payload
        if not isinstance(node, dict) or key in node:
            return None
        node[key] = value
        return f"{path}.{key}" if path else key
    parent = _node(data, parts[:-1])
    last = parts[-1]
    if isinstance(parent, dict) and last in parent:
        if kind == "set":
            parent[last] = payload
        else:
            del parent[last]
        return path
    if isinstance(parent, list) and last.isdigit() and int(last) < len(parent):
        if kind == "set":
            parent[int(last)] = payload
        else:
            del parent[int(last)]
        return path
    return None


def _related(field, touched):
    """The error names a touched field, one inside or around it, or a sibling (a cross
    check such as 'normal parallel to direction' or 'stop < start')."""
    def parent(path):
        return path.rsplit(".", 1)[0] if "." in path else ""
    for path in touched:
        if (field == path or field.startswith(path + ".") or path.startswith(field + ".")
                or parent(field) == parent(path)):
            return True
    return False


WHOLE_FILE = ("invalid YAML", "the configuration is empty", "the top level must be a mapping")


@pytest.fixture(scope="module")
def scratch(tmp_path_factory):
    return tmp_path_factory.mktemp("configs") / "config.yaml"


def _check_loader_and_validate(text, path, touched):
    """parse_config and `feedload validate` agree; both answer in one line, never crash."""
    try:
        config = parse_config(text)
        error = None
    except ConfigError as err:
        config, error = None, err
    if error is not None:
        text_of = str(error)
        assert "\n" not in text_of
        if error.field:
            assert text_of.startswith(f"{error.field}: ")
            if touched is not None:
                assert _related(error.field, touched), (error.field, touched)
        else:
            assert error.message.startswith(WHOLE_FILE), text_of
    path.write_text(text, encoding="utf-8")
    result = invoke("validate", path)
    no_traceback(result)
    if error is not None:
        line = one_line_error(result)
        assert line == f"Error: config {path}: {error}"
    else:
        assert result.exit_code in (0, 1), result.output
        assert result.output.startswith(f"config {path}: valid")
        assert (result.exit_code == 1) == ("UNREACHABLE" in result.output)
        assert config is not None


@settings(max_examples=150, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(mutations=st.lists(mutation, min_size=1, max_size=3),
       top=st.tuples(st.integers(0, 9), values))
def test_mutated_configs_succeed_or_fail_in_one_line(scratch, mutations, top):
    # numbers stay within +-1e12 here: larger magnitudes hit the overflow bugs pinned by
    # the xfail tests below, and would make this property fail for a known reason
    data = copy.deepcopy(EXAMPLE)
    touched = [p for kind, path, payload in mutations
               if (p := _apply(data, kind, path, payload)) is not None]
    if top[0] == 9:
        data, touched = top[1], None  # one time in ten: the whole document replaced
    text = yaml.safe_dump(data, sort_keys=False, allow_unicode=True)
    _check_loader_and_validate(text, scratch, touched)


YAML_NOISE = st.text(alphabet=":{}[]-#&*!|>'\"%@`, \t\n?\\abc019.", min_size=1, max_size=6)


@settings(max_examples=60, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(where=st.floats(min_value=0.0, max_value=1.0), noise=YAML_NOISE,
       cut=st.booleans())
def test_corrupted_yaml_succeeds_or_fails_in_one_line(scratch, where, noise, cut):
    text = config_text()
    at = int(where * len(text))
    text = text[:at] + noise + ("" if cut else text[at:])  # inserted noise, or truncated
    _check_loader_and_validate(text, scratch, None)


@pytest.mark.parametrize("text, message", [
    ("chain: [1, 2\n", "invalid YAML"),
    ("chain:\n  speed: 1\n  speed: 2\n", "invalid YAML: duplicate key 'speed'"),
    ("", "the configuration is empty"),
    ("- 1\n- 2\n", "the top level must be a mapping"),
    ("\tchain: 1\n", "invalid YAML"),
])
def test_malformed_yaml_is_one_line(tmp_path, text, message):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    one_line_error(invoke("validate", path), message)


@pytest.mark.parametrize("changes, field", [
    ({"chain.speed": "fast"}, "chain.speed"),
    ({"chain.speed": float("nan")}, "chain.speed"),
    ({"chain.linear_density": float("inf")}, "chain.linear_density"),
    ({"chain.linear_density": 0}, "chain.linear_density"),
    ({"guides.lower.piece_length": -0.08}, "guides.lower.piece_length"),
    ({"guides.lower.pieces": 25.0}, "guides.lower.pieces"),
    ({"guides.upper.stiffness.axial": None}, "guides.upper.stiffness.axial"),
    ({"guides.upper.start.position": [0, 0]}, "guides.upper.start.position"),
    ({"guides.upper.limits": {"bend_x": 0}}, "guides.upper.limits.bend_x"),
    ({"guides.upper.limits": {"axial": [0.01, 0.02]}}, "guides.upper.limits.axial"),
    ({"guides.upper.colour": "red"}, "guides.upper.colour"),
    ({"grid.train": {"start": 0, "stop": 0, "step": 0}}, "grid.train.step"),
    ({"grid.train": {"start": 0, "stop": 10, "step": 20}}, "grid.train.step"),
    ({"grid.elevation": {"start": 10, "stop": 0, "step": 1}}, "grid.elevation.stop"),
    ({"grid.elevation": {"start": 0, "stop": 10}}, "grid.elevation.step"),
    ({"load_model": "exact"}, "load_model"),
])
def test_bad_fields_name_the_field(tmp_path, changes, field):
    path = tmp_path / "bad.yaml"
    path.write_text(config_text(changes))
    one_line_error(invoke("validate", path), f"{field}: ")


def test_grid_whose_span_overflows_is_a_config_error():
    text = config_text({"grid.train": {"start": -1e308, "stop": 1e308, "step": 1.0}})
    with pytest.raises(ConfigError) as caught:
        parse_config(text)
    assert caught.value.field.startswith("grid.train")


def test_absurd_piece_count_is_a_config_error(tmp_path):
    path = tmp_path / "pieces.yaml"
    path.write_text(config_text({"guides.upper.pieces": 10**400}))
    one_line_error(invoke("validate", path), "guides.upper.pieces")


@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")
@pytest.mark.parametrize("field", ["mount.train_axis.direction",
                                   "guides.upper.start.direction",
                                   "guides.upper.start.normal"])
def test_huge_direction_is_a_unit_vector_or_an_error(field):
    text = config_text({field: [1e200, 1e200, 0.0] if field.endswith("normal")
                        else [0.0, 1e200, 1e200]})
    try:
        config = parse_config(text)
    except ConfigError as err:
        assert err.field == field
        return
    parts = field.split(".")
    if parts[0] == "mount":
        vector = getattr(config.mount, parts[1]).direction
    else:
        vector = getattr(config.guides[parts[1]].start, parts[3])
    assert np.linalg.norm(vector) == pytest.approx(1.0)
