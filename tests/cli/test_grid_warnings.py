"""Angles outside the config's grid: a sweep, plot or point reaching past ``grid.train`` or
``grid.elevation`` warns in one line, one inside it does not; a fold never prints a
negative release.
"""

from __future__ import annotations

import re

from conftest import invoke, no_traceback

from feedload.config import example_config_path

EXAMPLE_PATH = str(example_config_path())
SMALL_GRID = ("--train", "-20:20:10", "--elev", "0:20:10")   # the grid


def test_sweep_never_prints_a_negative_release(tmp_path):
    # the command: before the fix it printed "releases -0.01864 J" four times
    result = invoke("sweep", EXAMPLE_PATH, "--train", "0:0:1", "--elev", "80:120:10", "-o",
                    tmp_path / "f", "--quiet")
    no_traceback(result)
    assert "releases -" not in result.stdout
    for line in result.stdout.splitlines():
        match = re.search(r"releases (\S+) J", line)
        if match:
            assert float(match.group(1)) >= 0.0, line
    # the override reaches past the config's grid.elevation (-10..85): one warning line;
    # and it leaves out the assembly elevation 0, so the guides are taken as fitted at 80
    warnings = [x for x in result.stderr.splitlines() if x.startswith("warning:")]
    assert len(warnings) == 2 and "grid.elevation" in warnings[0] and "-10..85" in warnings[0]
    assert warnings[1].startswith("warning: assembly.elevation: 0 deg is not on --elev "
                                  "(80..120 step 10 deg): the sweep takes the guides as "
                                  "fitted at 80 deg"), warnings[1]


def test_grid_override_inside_the_grid_gives_no_warning(tmp_path):
    result = invoke("sweep", EXAMPLE_PATH, *SMALL_GRID, "-o", tmp_path / "out", "--quiet")
    assert result.exit_code == 0, result.output
    assert "warning" not in result.stderr


def test_point_outside_the_grid_warns():
    result = invoke("point", "--train", 190, "--elev", 20)
    no_traceback(result)
    (warning,) = [x for x in result.stderr.splitlines() if x.startswith("warning:")]
    assert "train 190 deg" in warning and "grid.train (-180..180 deg)" in warning
