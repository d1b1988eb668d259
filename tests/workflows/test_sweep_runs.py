"""Interrupted and repeated sweeps: a sweep killed with SIGKILL and resumed writes what an
uninterrupted run writes, and ``--jobs 1`` and ``--jobs 2`` write the same bytes.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time

import pandas as pd
import pyarrow.parquet as pq
from conftest import invoke

SWEEP_NAMES = ("loadmap.parquet", "lower.parquet", "upper.parquet", "attitudes.parquet",
               "branches.parquet")


# upper guide on a 0.02 deg grid (4751 angles): several seconds of solving after the
# lower guide's checkpoint appears, so that the kill lands inside the upper solve
KILL_GRID = ("--train", "-20:20:1", "--elev", "-10:85:0.02")


PART = re.compile(r"^\.(loadmap|lower|upper|attitudes|branches)\.parquet\..+\.part$"
                  r"|^\.summary\.json\..+\.part$")


def _same_outputs(a, b):
    for name in SWEEP_NAMES:
        left, right = pq.read_table(a / name), pq.read_table(b / name)
        assert left.schema.metadata == right.schema.metadata, name
        pd.testing.assert_frame_equal(left.to_pandas(), right.to_pandas(), check_exact=True)
    assert (a / "loadmap.parquet").read_bytes() == (b / "loadmap.parquet").read_bytes()
    summaries = [json.loads((d / "summary.json").read_text()) for d in (a, b)]
    for summary in summaries:
        summary.pop("wall_time_s")
        summary.pop("created_utc")   # when each run wrote it
        summary.pop("checksum")      # the seal over both (feedload.io.SEAL)
    assert summaries[0] == summaries[1]


def test_sweep_killed_and_resumed_equals_an_uninterrupted_run(count_solves, tmp_path, monkeypatch,
                                                              small_mount):
    monkeypatch.setenv("FEEDLOAD_NO_CACHE", "1")  # every run solves (a cache hit is vacuous)
    killed = tmp_path / "killed"
    process = subprocess.Popen(
        [sys.executable, "-m", "feedload", "sweep", small_mount, "-o", str(killed),
         *KILL_GRID, "--jobs", "2", "--quiet"],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    chunk = killed / ".feedload-checkpoint" / "lower.npz"
    try:
        deadline = time.monotonic() + 240
        while not chunk.exists() and process.poll() is None and time.monotonic() < deadline:
            time.sleep(0.02)
        assert chunk.exists(), "the lower guide's checkpoint never appeared"
        assert process.poll() is None, "the sweep ended before it could be killed"
        os.kill(process.pid, signal.SIGKILL)
        assert process.wait(timeout=30) == -signal.SIGKILL
    finally:
        if process.poll() is None:
            os.kill(process.pid, signal.SIGKILL)
            process.wait()
        process.stderr.close()
    # nothing half-written under a final name: the killed run was still solving, so
    # there is no output at all yet, only the checkpoint, the dead run's lock (and perhaps
    # temporary files)
    for entry in killed.iterdir():
        assert entry.name in (".feedload-checkpoint", ".feedload-lock") \
            or PART.match(entry.name), entry.name
    finished = {p.stem for p in (killed / ".feedload-checkpoint").glob("*.npz")}
    assert "lower" in finished

    # resume in this process, counting which guides are solved again
    solved = count_solves()
    result = invoke("sweep", small_mount, "-o", killed, *KILL_GRID, "--jobs", 2, "--quiet",
                    "--resume")
    assert result.exit_code == 0, result.output
    assert "taking over the lock of a run that is gone" in result.output
    assert solved == [g for g in ("lower", "upper") if g not in finished]  # only the chunk
    assert not (killed / ".feedload-checkpoint").exists()  # cleared when done
    assert not [p for p in killed.iterdir() if p.name.endswith(".part")]

    reference = tmp_path / "reference"
    result = invoke("sweep", small_mount, "-o", reference, *KILL_GRID, "--jobs", 2,
                    "--quiet")
    assert result.exit_code == 0, result.output
    _same_outputs(killed, reference)


def test_sweeps_with_one_and_two_jobs_write_identical_bytes(tmp_path, monkeypatch,
                                                           small_mount):
    monkeypatch.setenv("FEEDLOAD_NO_CACHE", "1")  # every run solves (a cache hit is vacuous)
    outputs = []
    for jobs in (1, 2):
        out = tmp_path / f"jobs{jobs}"
        result = invoke("sweep", small_mount, "-o", out, "--train", "-40:40:10",
                        "--elev", "0:30:10", "--jobs", jobs, "--quiet")
        assert result.exit_code == 0, result.output
        outputs.append(out)
    for name in SWEEP_NAMES:  # no timestamp in the metadata: the files are the same bytes
        assert (outputs[0] / name).read_bytes() == (outputs[1] / name).read_bytes(), name
