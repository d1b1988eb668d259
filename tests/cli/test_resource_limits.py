"""Resources asked for beyond the machine: ``--jobs`` above the cores is capped with a notice,
and an enormous grid is refused with the numbers before any solve.
"""

from __future__ import annotations

import pytest
from conftest import error_lines, invoke, no_traceback

from feedload.config import example_config_path

EXAMPLE_PATH = str(example_config_path())


def test_jobs_above_the_cores_is_capped_with_a_notice(tmp_path):
    from feedload.solver.options import available_cores
    cores = available_cores()
    result = invoke("sweep", EXAMPLE_PATH, "--train", "0:10:10", "--elev", "0:10:10",
                    "--jobs", 10000, "-o", tmp_path / "o", "--quiet")
    assert result.exit_code == 0, result.output
    notices = [x for x in result.stderr.splitlines() if x.startswith("notice:")]
    assert notices == [(f"notice: --jobs 10000 is more than the {cores} cores this process "
                        f"may use; using {cores}")]
    result = invoke("sweep", EXAMPLE_PATH, "--train", "0:10:10", "--elev", "0:10:10",
                    "--jobs", -1, "-o", tmp_path / "o2", "--quiet")
    assert result.exit_code == 0, result.output
    assert "notice" not in result.stderr


@pytest.mark.parametrize("command", ["sweep", "study"])
def test_enormous_grid_is_refused_with_the_numbers(command, tmp_path):
    # the grid: 97298 train x 95001 elevation values = 9.24e9 cells
    extra = ["--vary", "chain.speed=3.5"] if command == "study" else []
    result = invoke(command, EXAMPLE_PATH, *extra, "--train", "-180:180:0.0037", "--elev",
                    "-10:85:0.001", "-o", tmp_path / "o")
    assert result.exit_code == 2, result.output
    no_traceback(result)
    (line,) = error_lines(result)
    assert "--train/--elev" in line and "9.24e+09 cells" in line and "GiB" in line
    assert "the limit is 20,000,000 cells" in line
    assert not (tmp_path / "o").exists()
