"""Files that never mix and never run code (issue 12, items 8 to 12).

- A sweep's set of files is replaced as a whole: a write that fails (a full disk: a small
  tmpfs when this process may mount one, else a writer made to fail with ENOSPC part-way)
  leaves the complete earlier set, one ``Error:`` line, exit 1, and ``--resume`` then
  reuses the finished solves and writes what an uninterrupted run writes.
- Every file of a run carries its run id; ``plot``, ``report`` and ``study --resume``
  refuse a directory whose files disagree, naming them.
- A second run into a directory that a live run holds is refused, naming that run; a
  lock left by a dead run is taken over with a notice.
- The checkpoint is data only: a crafted pickle at the old path, a crafted or damaged
  ``.npz`` and another run's piece never execute anything and are recomputed.
- ``point --attitude/--plot`` and ``path -o`` check the file before solving, print the
  report first, and end a failed write in one line, exit 1.
- Damaged outputs give ``plot`` and ``report`` one line naming the file.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import pickle
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
from conftest import (
    SMALL_MOUNT_PATH,
    SMALL_MOUNT_TEXT,
    invoke,
    one_error,
)

from feedload import io
from feedload.config import parse_config
from feedload.io import data, outdir, sweepdir
from feedload.solver import equilibrium
from feedload.viz.figure import png_run_id
from feedload.workflows.sweep import run_sweep

MOUNT = SMALL_MOUNT_PATH   # the example with a narrow grid: quick solves
OLD_GRID = ("--train", "-20:20:20", "--elev", "0:20:20")   # 3 x 2 cells
NEW_GRID = ("--train", "-20:20:10", "--elev", "0:20:10")   # 5 x 3 cells
SET = sweepdir.SWEEP_FILES
ENOSPC = OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


def sweep(out, *options):
    return invoke("sweep", MOUNT, "-o", out, "--jobs", 1, "--quiet", *options)


def set_bytes(directory):
    return {name: (Path(directory) / name).read_bytes() for name in SET}


def same_results(a, b):
    """Two sweep directories hold the same results (summary.json but for when and how long)."""
    for name in SET[:-1]:
        pd.testing.assert_frame_equal(pd.read_parquet(Path(a) / name),
                                      pd.read_parquet(Path(b) / name), check_exact=True)
        assert pq.read_schema(Path(a) / name).metadata == pq.read_schema(Path(b) / name).metadata
    summaries = [json.loads((Path(d) / "summary.json").read_text()) for d in (a, b)]
    for summary in summaries:
        summary.pop("wall_time_s")
        summary.pop("created_utc", None)
        summary.pop(io.SEAL)  # the checksum covers the two above
    assert summaries[0] == summaries[1]


def leftovers(directory):
    """Hidden staging, commit or temporary entries that a finished write must not leave."""
    return [p.name for p in Path(directory).iterdir()
            if p.name.startswith((io.STAGING_PREFIX, io.COMMITTED)) or p.name.endswith(".part")]


@pytest.fixture(scope="module")
def references(tmp_path_factory):
    """Uninterrupted sweeps of the old and the new grid."""
    root = tmp_path_factory.mktemp("references")
    for name, grid in (("old", OLD_GRID), ("new", NEW_GRID)):
        result = sweep(root / name, *grid)
        assert result.exit_code == 0, result.output
    return root / "old", root / "new"


@contextlib.contextmanager
def tmpfs(path, size):
    """A tmpfs of ``size`` at ``path`` when this process may mount one (root), else None."""
    path.mkdir()
    mount = shutil.which("mount") or "/bin/mount"
    try:
        done = subprocess.run([mount, "-t", "tmpfs", "-o", f"size={size}", "tmpfs",
                               str(path)], check=False, capture_output=True)
    except OSError:
        done = None
    if done is None or done.returncode != 0:
        yield None
        return
    try:
        yield path
    finally:
        subprocess.run([shutil.which("umount") or "/bin/umount", "-l", str(path)],
                       check=False, capture_output=True)


def fill(disk, leave):
    """Fill the file system of ``disk`` until about ``leave`` bytes are free."""
    stat = os.statvfs(disk)
    size = max(stat.f_bavail * stat.f_frsize - leave, 0)
    with contextlib.suppress(OSError), open(disk / "filler", "wb") as handle:
        while size > 0:
            size -= handle.write(b"\0" * min(size, 1 << 20))


def fail_on_table(monkeypatch, number, error=ENOSPC):
    """Make the ``number``-th table write fail with ``error`` after half a file."""
    real = io.write_table
    calls = []

    def failing(frame, path, metadata, **options):
        calls.append(path)
        if len(calls) == number:
            Path(path).write_bytes(b"PAR1 half a table")
            raise OSError(error.errno, error.strerror, str(path))
        return real(frame, path, metadata, **options)

    monkeypatch.setattr(io, "write_table", failing)
    return calls


# ============================================================== 8. one set, one run id


def test_every_file_of_a_run_carries_one_run_id(references, tmp_path):
    _, new = references
    directory = tmp_path / "drawn"
    shutil.copytree(new, directory)
    ids = sweepdir.member_run_ids(directory)
    assert sorted(ids) == sorted(SET)
    (identity,) = set(ids.values())
    assert identity and len(identity) == 16
    result = invoke("report", directory, "--jobs", 1)
    assert result.exit_code == 0, result.output
    pictures = sorted((directory / "plots").glob("*.png"))
    assert pictures and all(png_run_id(p) == identity for p in pictures)
    assert f'<meta name="feedload-run-id" content="{identity}">' in \
        (directory / "report.html").read_text()
    # the id is the digest of the inputs: the same grid gives the same id, another grid not
    old_id = set(sweepdir.member_run_ids(references[0]).values())
    assert old_id != {identity}


def test_plot_report_and_study_refuse_files_of_two_runs(references, tmp_path):
    """What the full disk of the issue left: maps from the new run, the rest from the old."""
    old, new = references
    mixed = tmp_path / "mixed"
    shutil.copytree(new, mixed)
    for name in ("attitudes.parquet", "branches.parquet", "summary.json"):
        shutil.copy(old / name, mixed / name)
    for command in ("plot", "report"):
        line = one_error(invoke(command, mixed), 2, "files of different runs",
                         "loadmap.parquet, lower.parquet, upper.parquet",
                         "attitudes.parquet, branches.parquet, summary.json")
        assert str(mixed) in line
    assert not (mixed / "plots").exists() and not (mixed / "report.html").exists()


def test_study_resume_refuses_a_variant_of_two_runs(tmp_path):
    out = tmp_path / "study"
    args = ["study", MOUNT, "--vary", "chain.speed=3.5", "--train", "0:0:1", "--elev",
            "0:10:10", "--jobs", 1, "-o", out]
    assert invoke(*args).exit_code == 0
    (variant,) = (out / "variants").iterdir()
    summary = json.loads((variant / "summary.json").read_text())
    summary["run_id"] = "0123456789abcdef"
    # sealed again, as another run's summary would be: what is refused is the mix
    (variant / "summary.json").write_text(json.dumps(io.seal(summary)))
    one_error(invoke(*args, "--resume"), 2, "different runs", "summary.json", "row.json")
    # a row changed by hand (the largest load, in the study's table) is refused too
    (variant / "summary.json").write_text(json.dumps(io.seal({**summary, "run_id": json.loads(
        (variant / "row.json").read_text())["run_id"]})))
    stored = json.loads((variant / "row.json").read_text())
    stored["row"]["max_total_load_N"] = 12.5
    (variant / "row.json").write_text(json.dumps(stored))
    one_error(invoke(*args, "--resume"), 2, str(variant / "row.json"), "changed after")


@pytest.mark.cold_cache  # counts the solves a resume makes
def test_a_write_that_fails_part_way_keeps_the_old_set_and_resume_finishes(
        count_solves, references, tmp_path, monkeypatch):
    """ENOSPC on the third table of the new set (a patched writer: deterministic)."""
    old, new = references
    out = tmp_path / "out"
    shutil.copytree(old, out)
    before = set_bytes(out)
    calls = fail_on_table(monkeypatch, 3)
    result = sweep(out, *NEW_GRID, "--overwrite")
    line = one_error(result, 1, f"cannot write {out / 'upper.parquet'}",
                     "No space left on device", "--resume")
    assert len(calls) == 3
    assert set_bytes(out) == before                  # the complete old set, untouched
    assert leftovers(out) == []
    assert sorted(p.name for p in (out / ".feedload-checkpoint").glob("*.npz")) == \
        ["lower.npz", "upper.npz"], line
    assert not (out / outdir.LOCK_NAME).exists()
    drawn = invoke("plot", out, "--jobs", 1)
    assert drawn.exit_code == 0, drawn.output         # the old set is whole and readable

    monkeypatch.undo()
    solved = count_solves()
    resumed = sweep(out, *NEW_GRID, "--resume")
    assert resumed.exit_code == 0, resumed.output
    assert solved == []                               # every solve came from the checkpoint
    same_results(out, new)
    assert not (out / ".feedload-checkpoint").exists() and leftovers(out) == []


def test_a_full_disk_keeps_the_old_set_and_resume_finishes(references, tmp_path,
                                                          monkeypatch):
    """A real full file system (a 16 MB tmpfs, filled) when this process may mount one;
    else the writer fails with ENOSPC at the first table."""
    old, new = references
    with tmpfs(tmp_path / "disk", "16m") as disk:
        root = disk or tmp_path / "plain"
        root.mkdir(exist_ok=True)
        out = root / "out"
        shutil.copytree(old, out)
        before = set_bytes(out)
        if disk is not None:
            # room for the checkpoint (about 70 kB, written when the guides are solved
            # rather than read from the solve cache) and the lock, not for the new set
            # (about 120 kB in 4 kB blocks)
            fill(disk, leave=100_000)
        else:
            fail_on_table(monkeypatch, 1)
        result = sweep(out, *NEW_GRID, "--overwrite")
        one_error(result, 1, "cannot write", str(out), "No space left on device",
                  "--resume")
        assert set_bytes(out) == before
        assert leftovers(out) == []
        if disk is not None:
            (disk / "filler").unlink()
        monkeypatch.undo()
        resumed = sweep(out, *NEW_GRID, "--resume")
        assert resumed.exit_code == 0, resumed.output
        same_results(out, new)
        assert leftovers(out) == [] and not (out / ".feedload-checkpoint").exists()


def test_a_commit_cut_short_is_finished_by_the_next_read(references, tmp_path, monkeypatch):
    """A kill between the commit point and the last rename: the next read puts the rest
    of the new set in place, so it never sees a mixture."""
    old, new = references
    out = tmp_path / "out"
    shutil.copytree(old, out)
    real = os.replace
    moved = []

    def killed_after_two(source, target):
        if io.COMMITTED in str(source):
            if len(moved) == 2:
                raise KeyboardInterrupt  # what a kill looks like to the rest of the set
            moved.append(target)
        return real(source, target)

    monkeypatch.setattr(os, "replace", killed_after_two)
    result = sweep(out, *NEW_GRID, "--overwrite")
    assert result.exit_code == 130 and "interrupted" in result.output  # Ctrl-C
    monkeypatch.undo()
    assert (out / io.COMMITTED).is_dir()
    drawn = invoke("plot", out, "--jobs", 1)
    assert drawn.exit_code == 0, drawn.output
    assert not (out / io.COMMITTED).exists()
    same_results(out, new)


def test_the_report_of_an_earlier_set_goes_with_it(references, tmp_path):
    old, _ = references
    out = tmp_path / "out"
    shutil.copytree(old, out)
    assert invoke("report", out, "--jobs", 1).exit_code == 0
    assert sweep(out, *NEW_GRID, "--overwrite").exit_code == 0
    assert not (out / "report.html").exists()      # it described the old set
    # the old pictures carry the old id: the report draws the new ones instead
    assert invoke("report", out, "--jobs", 1).exit_code == 0
    identity = set(sweepdir.member_run_ids(out).values())
    assert {png_run_id(p) for p in (out / "plots").glob("*.png")
            if p.name in ("loadmap.png", "lower_vs_train.png")} == identity


# ============================================================== 9. one run per directory


def test_a_second_sweep_into_a_running_ones_directory_is_refused(tmp_path):
    out = tmp_path / "busy"
    first = subprocess.Popen(
        [sys.executable, "-m", "feedload", "sweep", MOUNT, "-o", str(out), "--train",
         "-20:20:1", "--elev", "-10:85:0.05", "--jobs", "1", "--quiet"],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    lock = out / outdir.LOCK_NAME
    try:
        deadline = time.monotonic() + 120
        while not lock.exists():
            assert first.poll() is None, "the first sweep ended before it took the lock"
            assert time.monotonic() < deadline, "no lock after 120 s"
            time.sleep(0.02)
        second = sweep(out, *OLD_GRID, "--overwrite")
        one_error(second, 2, f"{out} is in use by another feedload run",
                  f"pid {first.pid}", "feedload sweep")
        assert first.poll() is None                    # the first run goes on
        assert json.loads(lock.read_text())["pid"] == first.pid
    finally:
        first.send_signal(signal.SIGKILL)
        first.wait()
    assert not any((out / name).exists() for name in SET)


def dead_pid():
    process = subprocess.Popen([sys.executable, "-c", "pass"])
    process.wait()
    return process.pid


def test_a_lock_left_by_a_dead_run_is_taken_over_with_a_notice(tmp_path):
    out = tmp_path / "stale"
    out.mkdir()
    import socket
    pid = dead_pid()
    (out / outdir.LOCK_NAME).write_text(json.dumps({
        "pid": pid, "host": socket.gethostname(), "started": "2026-12-14 20:00:00 UTC",
        "command": "feedload sweep killed", "token": "x"}))
    result = sweep(out, *OLD_GRID)
    assert result.exit_code == 0, result.output
    assert f"taking over the lock of a run that is gone (pid {pid}" in result.output
    assert not (out / outdir.LOCK_NAME).exists()


def test_a_study_into_a_locked_directory_is_refused(tmp_path):
    out = tmp_path / "study"
    with outdir.claim(out) as lock:                    # a live holder: this process
        result = invoke("study", MOUNT, "--vary", "chain.speed=3.5", "--train", "0:0:1",
                        "--elev", "0:0:1", "--jobs", 1, "-o", out)
        one_error(result, 2, "in use by another feedload run", f"pid {os.getpid()}")
        assert lock.path.exists()
    assert not out.exists()                            # claimed empty, released empty


def test_a_lock_of_a_pid_now_reused_is_stale(tmp_path):
    """This process's pid with another start time: the holder was an earlier process."""
    out = tmp_path / "reused"
    out.mkdir()
    import socket
    (out / outdir.LOCK_NAME).write_text(json.dumps({
        "pid": os.getpid(), "host": socket.gethostname(), "process_start": "1",
        "started": "2026-12-14 20:00:00 UTC", "token": "y"}))
    notes = []
    with outdir.claim(out, notify=notes.append):
        pass
    assert len(notes) == 1 and "gone" in notes[0]


# ============================================================== 10. a data-only checkpoint


class Payload:
    """Unpickling this runs a shell command that leaves a marker file."""

    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return os.system, (f"touch {self.marker}",)


def crafted_npz(path, marker):
    """An .npz whose members are pickled objects (what np.load(allow_pickle=True) runs)."""
    payload = np.empty(1, dtype=object)
    payload[0] = Payload(marker)
    with open(path, "wb") as handle:
        np.savez(handle, document=payload, kinds=payload)


@pytest.mark.cold_cache  # counts the solves a resume makes
def test_crafted_and_damaged_checkpoints_never_run_and_are_recomputed(count_solves, references,
                                                                      tmp_path):
    _, new = references
    out = tmp_path / "out"
    marker = tmp_path / "pwned"
    checkpoint = out / ".feedload-checkpoint"
    checkpoint.mkdir(parents=True)
    io.write_json({"key": {}}, checkpoint / "run.json")    # a run that did not finish
    # the old format at the old path, as in the issue; and the new path, crafted
    (checkpoint / "upper.pkl").write_bytes(pickle.dumps(Payload(marker)))
    (checkpoint / "lower.pkl").write_bytes(pickle.dumps(Payload(marker)))
    crafted_npz(checkpoint / "upper.npz", marker)
    (checkpoint / "lower.npz").write_bytes(b"PK\x03\x04 not really a zip")
    solved = count_solves()
    result = sweep(out, *NEW_GRID, "--resume")
    assert result.exit_code == 0, result.output
    assert not marker.exists()
    assert solved == ["lower", "upper"]                     # both recomputed
    same_results(out, new)
    assert not checkpoint.exists()


def test_a_checkpoint_is_reused_only_for_its_own_key_and_guide(count_solves, tmp_path, monkeypatch):
    monkeypatch.setenv("FEEDLOAD_NO_CACHE", "1")  # what is counted is the checkpoint's reuse
    from feedload.config import parse_range
    config = parse_config(SMALL_MOUNT_TEXT)
    grid = {"train": parse_range("-10:10:10", "--train"),
            "elevation": parse_range("0:10:10", "--elev"), "workers": 1}
    store = io.Checkpoint(tmp_path)
    keys = {}
    real_save = store.save

    def recording(name, key, value):
        keys[name] = key
        real_save(name, key, value)

    monkeypatch.setattr(store, "save", recording)
    first = run_sweep(config, checkpoint=store, **grid)
    assert sorted(p.name for p in store.directory.glob("*.npz")) == ["lower.npz", "upper.npz"]
    solved = count_solves()
    again = run_sweep(config, checkpoint=store, **grid)
    assert solved == []                                     # both taken from the store
    for name in ("loadmap", "branches", "attitudes"):
        pd.testing.assert_frame_equal(getattr(again, name), getattr(first, name),
                                      check_exact=True)
    assert again.summary["folds"] == first.summary["folds"]
    # one number of the lower piece changed by hand (0.5 added to its first float: an edit
    # that can still fit the guide): the checksum tells, and it is solved again
    path = store.directory / "lower.npz"
    with np.load(path, allow_pickle=False) as stored:
        members = {name: stored[name].copy() for name in stored.files}
    floats = next(name for name in members if members[name].dtype == np.float64)
    members[floats][0] += 0.5
    np.savez(path, **members)
    run_sweep(config, checkpoint=store, **grid)
    assert solved == ["lower"]
    assert len(store.ignored) == 1 and "lower.npz" in store.ignored[0]
    assert "checksum does not match" in store.ignored[0]
    solved.clear()
    # the upper piece under its right key, but not this guide's shapes: solved again
    piece = store.load("upper", keys["upper"])
    piece["solution_joints"] = piece["solution_joints"][:, :-1]
    real_save("upper", keys["upper"], piece)
    run_sweep(config, checkpoint=store, **grid)
    assert solved == ["upper"]
    # the same values in another layout (one space more): the same key, nothing solved
    spaced = parse_config(config.canonical_text.replace("speed: ", "speed:  ", 1))
    run_sweep(spaced, checkpoint=store, **grid)
    assert solved == ["upper"]
    # another config (another speed): no piece matches its key
    other = config.with_values({"chain.speed": config.chain.speed + 0.5})
    run_sweep(other, checkpoint=store, **grid)
    assert solved == ["upper", "lower", "upper"]


def test_data_documents_build_only_the_types_they_are_given(tmp_path):
    types = (equilibrium.GuideBranches, equilibrium.GuideSolution, equilibrium.Fold)
    value = equilibrium.Fold(1.5, 1, 0, None, 2.0, 1.0, np.arange(8.0).reshape(2, 4), None)
    path = io.write_data([value, (1, "theta", 2.5), {"a": float("nan")}], tmp_path / "d.npz",
                         header={"key": 1})
    header, back = io.read_data(path, types)
    assert header == {"key": 1} and back[0].angle_deg == 1.5 and back[1] == (1, "theta", 2.5)
    np.testing.assert_array_equal(back[0].joints_before, value.joints_before)
    with pytest.raises(io.DataError, match="not allowed"):
        io.read_data(path, ())
    # a document naming a type that is not whitelisted (say, os.system) builds nothing
    document = json.dumps({"format": io.DATA_FORMAT, "header": None,
                           "value": {"object": ["system", {"command": "touch x"}]}})
    text, kinds = np.frombuffer(document.encode(), np.uint8), np.frombuffer(b"{}", np.uint8)
    with open(tmp_path / "evil.npz", "wb") as handle:  # with its checksum, as if written here
        np.savez(handle, document=text, kinds=kinds,
                 checksum=data.data_checksum(text, kinds, {}))
    with pytest.raises(io.DataError, match="not allowed"):
        io.read_data(tmp_path / "evil.npz", types)


# ============================================================== 11. write errors as one line


def test_point_files_that_cannot_be_written_are_refused_before_the_solve(tmp_path,
                                                                         monkeypatch):
    def no_solve(*args, **kwargs):
        raise AssertionError("solved although the file cannot be written")

    monkeypatch.setattr("feedload.workflows.point.solve_guides", no_solve)
    with tmpfs(tmp_path / "ro", "1m") as disk:
        if disk is not None:
            subprocess.run(["mount", "-o", "remount,ro", str(disk)], check=True)
            target = disk
        else:  # without root: a directory that cannot be created
            blocker = tmp_path / "file"
            blocker.write_text("")
            target = blocker / "sub"
        for option, name in (("--attitude", "a.parquet"), ("--plot", "a.png")):
            result = invoke("point", "--train", 0, "--elev", 10, option, target / name)
            one_error(result, 1, option, str(target / name))
        result = invoke("path", "--train", "0:10", "--elev", "10", "--steps", 3,
                        "-o", target / "p.parquet")
        one_error(result, 1, "--output", str(target / "p.parquet"))


def test_point_prints_its_report_before_a_write_that_fails(tmp_path, monkeypatch):
    """A full disk while writing: the report is there, then one line, exit 1."""
    with tmpfs(tmp_path / "disk", "1m") as disk:
        target = disk or tmp_path
        if disk is not None:
            fill(disk, leave=0)
        else:
            monkeypatch.setattr(pq, "write_table",
                                lambda *a, **k: (_ for _ in ()).throw(OSError(
                                    errno.ENOSPC, os.strerror(errno.ENOSPC))))
            monkeypatch.setattr("matplotlib.figure.Figure.savefig",
                                lambda *a, **k: (_ for _ in ()).throw(OSError(
                                    errno.ENOSPC, os.strerror(errno.ENOSPC))))
        for option, name in (("--attitude", "a.parquet"), ("--plot", "a.png")):
            result = invoke("point", "--train", 0, "--elev", 10, "--jobs", 1, option,
                            target / name)
            one_error(result, 1, f"cannot write {target / name}", "No space left on device")
            assert "total load (paper)" in result.output
            assert result.output.index("total load (paper)") < result.output.index("Error:")
            assert not (target / name).exists()
            assert [p.name for p in target.iterdir() if p.name.endswith(".part")] == []
        result = invoke("path", "--train", "0:10", "--elev", "10", "--steps", 3,
                        "--jobs", 1, "-o", target / "p.parquet")
        one_error(result, 1, f"cannot write {target / 'p.parquet'}",
                  "No space left on device")


# ============================================================== 12. damaged outputs


@pytest.mark.parametrize("name, damage", [
    ("loadmap.parquet", b"PAR1 truncated"),
    ("lower.parquet", b"not parquet at all"),
    ("attitudes.parquet", b""),
    ("branches.parquet", b"PAR1\x00\x00PAR1"),
    ("summary.json", b'{"models": ["paper"], "grid":'),
    ("summary.json", b"[1, 2]"),
])
def test_damaged_outputs_are_one_line_naming_the_file(references, tmp_path, name, damage):
    _, new = references
    directory = tmp_path / "damaged"
    shutil.copytree(new, directory)
    (directory / name).write_bytes(damage)
    for command in ("plot", "report"):
        one_error(invoke(command, directory, "--jobs", 1), 2, str(directory / name))


def _edit_summary(path):
    summary = json.loads(path.read_text())
    summary["max_total_load"]["load_N"] = 999.125
    path.write_text(json.dumps(summary, indent=2))


def _edit_table(path):
    frame = pd.read_parquet(path)
    column = "total_load_N" if "total_load_N" in frame else "energy_J"
    frame.loc[0, column] = frame[column].max() + 1.0
    metadata = io.read_metadata(path)  # its own metadata and run id: only a value differs
    io.write_table(frame, path, metadata)


def _edit_csv(path):
    path.write_text(path.read_text().replace("0", "1", 1))


@pytest.mark.parametrize("name, edit", [("summary.json", _edit_summary),
                                        ("loadmap.parquet", _edit_table),
                                        ("lower.parquet", _edit_table),
                                        ("witness_slew.csv", _edit_csv)])
def test_a_member_changed_after_it_was_written_is_refused(references, tmp_path, name, edit):
    # summary.json is sealed (a checksum of its content) and records the SHA-256 of every
    # other member: a value changed by hand, with the run id kept, is one line naming the
    # file (exit 2), never a report of the edited number
    _, new = references
    directory = tmp_path / "edited"
    shutil.copytree(new, directory)
    assert (directory / name).is_file()
    edit(directory / name)
    if name != "summary.json":  # (reading the edited summary's run id is refused already)
        assert sweepdir.member_run_ids(directory) == sweepdir.member_run_ids(new)
    for command in ("plot", "report"):
        one_error(invoke(command, directory, "--jobs", 1), 2, str(directory / name),
                  "changed after feedload wrote it")
    assert not (directory / "report.html").exists()


def test_a_damaged_study_table_is_one_line(tmp_path):
    out = tmp_path / "study"
    out.mkdir()
    (out / "study.parquet").write_bytes(b"PAR1 nothing")
    one_error(invoke("plot", out), 2, str(out / "study.parquet"))
