"""feedload.text: the one rendering of result values in tables and in JSON."""

import json
import math

import numpy as np

from feedload.text import MISSING, format_value, jsonable


def test_format_value_renders_each_kind_of_cell():
    assert format_value(None) == format_value(math.nan) == format_value(np.float64("nan")) \
        == MISSING == "-"
    assert format_value(True) == format_value(np.bool_(True)) == "yes"
    assert format_value(np.bool_(False), ".2f") == "no"
    assert format_value("0 (tie)", ".4g") == "0 (tie)"
    assert format_value([-1.928, 0.98234, 27.1812]) == "[-1.928, 0.9823, 27.18]"
    assert format_value(410.14665905880713, ".2f") == "410.15"
    assert format_value(np.int64(3), "d") == format_value(3.0, "d") == "3"
    assert format_value(np.float64(3.5), "g") == format_value(3.5) == "3.5"
    assert format_value(-0.0123, "+.4g") == "-0.0123"


def test_jsonable_gives_plain_json_types():
    value = {"a": np.float64("nan"), 1: (np.int64(2), np.array([1.5, np.inf])),
             "flag": np.bool_(True), "text": "x", "none": None}
    plain = jsonable(value)
    assert plain == {"a": None, "1": [2, [1.5, None]], "flag": True, "text": "x", "none": None}
    assert type(plain["1"][0]) is int and type(plain["flag"]) is bool
    json.dumps(plain, allow_nan=False)
