"""Atomic writes: a write that dies midway leaves no file under the final name and the earlier
file untouched.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pyarrow.parquet as pq
import pytest

from feedload import io


def test_a_write_that_dies_midway_leaves_no_file_under_the_final_name(tmp_path, monkeypatch):
    frame = pd.DataFrame({"x": [1.0, 2.0]})
    target = tmp_path / "table.parquet"
    earlier = tmp_path / "earlier.parquet"
    io.write_table(frame, earlier, {"units": {}})
    before = earlier.read_bytes()

    def dies_midway(table, where, **kwargs):
        Path(where).write_bytes(b"PAR1 half a file")
        raise KeyboardInterrupt  # what a Ctrl-C in the middle of the write looks like

    monkeypatch.setattr(pq, "write_table", dies_midway)
    for path in (target, earlier):
        with pytest.raises(KeyboardInterrupt):
            io.write_table(frame * 2, path, {"units": {}})
    assert not target.exists()
    assert earlier.read_bytes() == before  # the earlier complete file is untouched
    assert sorted(p.name for p in tmp_path.iterdir()) == ["earlier.parquet"]  # no temp left
