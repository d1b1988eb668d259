"""The solve cache: exact round trip, bad entries recomputed, each guide solved once.

Every test runs on its own empty cache directory (the module is marked ``cold_cache``;
conftest's ``solve_cache`` sets FEEDLOAD_CACHE_DIR), so nothing here depends on, or touches, the user's cache. Solves are
counted by wrapping the solver that the cache calls on a miss.
"""

from __future__ import annotations

import ast
import copy
import dataclasses
import json
import os
from pathlib import Path

import numpy as np
import pytest
from conftest import (
    SMALL_MOUNT_CHANGES,
    SMALL_MOUNT_PATH,
    config_text,
    invoke,
    make_config,
    strip_guide,
)

from feedload.config import GridAxis
from feedload.io import cache
from feedload.mount import problems, search_range
from feedload.solver import equilibrium
from feedload.workflows import study as studies
from feedload.workflows import sweep as sweeps

GRID = ("--train", "-40:40:20", "--elev", "0:30:15")
# every test here counts solves or compares a cold run with a warm one
pytestmark = pytest.mark.cold_cache

TABLES = ("loadmap.parquet", "lower.parquet", "upper.parquet", "attitudes.parquet",
          "branches.parquet")


def same(a, b):
    """Exact equality of solver results, arrays included, recursively."""
    if dataclasses.is_dataclass(a):
        assert type(a) is type(b)
        for f in dataclasses.fields(a):
            if f.name != "all_minima":
                same(getattr(a, f.name), getattr(b, f.name))
    elif isinstance(a, (list, tuple)):
        assert type(a) is type(b) and len(a) == len(b)
        for x, y in zip(a, b):
            same(x, y)
    elif isinstance(a, np.ndarray):
        assert a.dtype == b.dtype and a.shape == b.shape
        assert np.array_equal(a, b, equal_nan=True)
    elif isinstance(a, float) and np.isnan(a):
        assert isinstance(b, float) and np.isnan(b)
    else:
        assert type(a) is type(b) and a == b, (a, b)


def _as_cached(branches):
    """What the cache keeps of ``branches``: everything, except that piece frames are kept
    for the lowest minimum at each angle only (the attitude tables draw no others)."""
    kept = copy.deepcopy(branches)
    lowest = {id(s) for s in kept.solutions}
    for minima in kept.minima:
        for m in minima:
            if id(m) not in lowest:
                m.frames = None
    return kept


def _lower(changes=None):
    config = make_config(changes)
    return config, problems(config)["lower"]


def test_round_trip_is_exact_with_folds_failures_and_limits():
    """A branch set with folds, several minima per angle, stops in contact and unreachable
    angles comes back from the data-only arrays field for field, bit for bit."""
    # the buckled strip on 8 deg bending stops: folds, up to 9 minima, stops in contact
    problem = strip_guide({"guides.lower.limits": {"bend_y": 8.0}})
    angles = np.arange(-40.0, 41.0, 10.0)
    branches = equilibrium.solve_branches(problem, angles, search_range_deg=(-40, 40))
    assert branches.folds and any(len(m) > 1 for m in branches.minima)
    assert any(s.active_limits for s in branches.solutions if s.success)
    arrays = cache.branches_to_arrays(branches, problem.n_joints)
    assert all(a.dtype.kind in "biufU" for a in arrays.values())  # numbers and text only
    same(cache.branches_from_arrays(arrays), _as_cached(branches))
    # failed solutions (no shape) too: an angle the guide cannot reach
    far = make_config({"guides.lower.end.position": [3.0, 0.0, 1.8]})
    unreachable = problems(far)["lower"]
    refused = equilibrium.solve_branches(unreachable, [0.0, 10.0])
    assert not refused.solutions[0].success
    same(cache.branches_from_arrays(cache.branches_to_arrays(refused, unreachable.n_joints)),
         refused)


def test_bad_entries_are_recomputed_never_trusted(count_solves):
    solved = count_solves()
    config, problem = _lower(SMALL_MOUNT_CHANGES)
    options = {"folds": False, "search_range_deg": search_range(config, "lower")}
    store = cache.BranchCache()
    first = cache.cached_branches(problem, [30.0], **options)
    key = cache.branches_key(problem, [30.0], **options)
    entry = store.path(key)
    assert entry.is_file() and solved == ["lower"]
    same(cache.cached_branches(problem, [30.0], **options), _as_cached(first))
    assert solved == ["lower"]  # a hit
    good = entry.read_bytes()
    # flipped bytes, a truncated file, another solve's entry under this key, a changed number
    other = cache.cached_branches(problem, [40.0], **options)
    variants = [good[:100] + bytes([good[100] ^ 0xFF]) + good[101:], good[: len(good) // 2],
                store.path(cache.branches_key(problem, [40.0], **options)).read_bytes()]
    arrays = dict(np.load(entry, allow_pickle=False))
    arrays["solution_energy_J"] = arrays["solution_energy_J"] * (1 + 1e-12)
    np.savez(entry, **arrays)
    variants.append(entry.read_bytes())
    for bad in variants:
        entry.write_bytes(bad)
        before = len(solved)
        same(cache.cached_branches(problem, [30.0], **options), first)
        assert len(solved) == before + 1  # solved again, not read
    assert other.solutions[0].angle_deg == 40.0
    # the key: a change of geometry or options is another entry; the name is not part of it
    moved = dataclasses.replace(problem, end_r=problem.end_r + [0.0, 0.0, 1e-12])
    renamed = dataclasses.replace(problem, name="other")
    assert cache.branches_key(moved, [30.0], **options) != key
    assert cache.branches_key(problem, [30.0], seeds=95, **options) != key
    assert cache.branches_key(renamed, [30.0], **options) == key
    assert cache.branches_key(problem, [30.0], seeds=96, workers=7, **options) == key


def test_remembered_entries_are_read_once_and_checked_again_when_rewritten(count_solves,
                                                                           monkeypatch):
    # a study's variant (remembered_entries) gets one branch set per unchanged entry; an
    # entry rewritten under it (another size, time or inode) is read and checked again,
    # and a bad one is still solved again, never trusted
    monkeypatch.setattr(cache, "_VERIFIED", {})
    solved = count_solves()
    config, problem = _lower(SMALL_MOUNT_CHANGES)
    options = {"folds": False, "search_range_deg": search_range(config, "lower")}
    first = cache.cached_branches(problem, [30.0], **options)
    with cache.remembered_entries():
        read = cache.cached_branches(problem, [30.0], **options)
        same(read, _as_cached(first))
        assert cache.cached_branches(problem, [30.0], **options) is read
    # outside the block every read is checked and built afresh
    assert cache.cached_branches(problem, [30.0], **options) is not read
    assert cache._REMEMBER == [0]
    with cache.remembered_entries():
        assert cache.cached_branches(problem, [30.0], **options) is read
        entry = cache.BranchCache().path(cache.branches_key(problem, [30.0], **options))
        good, written = entry.read_bytes(), entry.stat().st_mtime_ns
        entry.unlink()
        entry.write_bytes(good)  # the same bytes, a new file (a later time, if the inode repeats)
        os.utime(entry, ns=(written + 10**9, written + 10**9))
        again = cache.cached_branches(problem, [30.0], **options)
        assert again is not read and solved == ["lower"]
        same(again, read)
        entry.unlink()
        entry.write_bytes(good[: len(good) // 2])
        same(cache.cached_branches(problem, [30.0], **options), first)
        assert solved == ["lower", "lower"]


def test_chain_only_study_solves_each_guide_once(count_solves, tmp_path):
    solved = count_solves()
    base = make_config(SMALL_MOUNT_CHANGES)
    plan = studies.plan_study(base, ["chain.speed=3.0:4.0:0.5", "load_model=paper,capstan"],
                              train=GridAxis(-40.0, 40.0, 20.0),
                              elevation=GridAxis(0.0, 30.0, 15.0))
    assert len(plan.valid) == 6
    outcome = studies.run_study(plan, tmp_path / "study", unit="sweep", workers=1)
    assert not outcome.errors and len(outcome.ran) == 6
    assert sorted(solved) == ["lower", "upper"]


def test_changed_guide_is_solved_again_the_other_reused(count_solves):
    solved = count_solves()
    train, elevation = GridAxis(-40.0, 40.0, 20.0), GridAxis(0.0, 30.0, 15.0)
    first = sweeps.run_sweep(make_config(SMALL_MOUNT_CHANGES), train=train,
                             elevation=elevation, workers=1)
    assert sorted(solved) == ["lower", "upper"]
    again = sweeps.run_sweep(make_config({**SMALL_MOUNT_CHANGES, "chain.speed": 4.0,
                                          "load_model": "capstan"}),
                             train=train, elevation=elevation, workers=1)
    assert sorted(solved) == ["lower", "upper"]
    assert again.guides["lower"]["energy_J"].equals(first.guides["lower"]["energy_J"])
    stiffer = make_config({**SMALL_MOUNT_CHANGES, "guides.upper.stiffness.twist": 30.0})
    sweeps.run_sweep(stiffer, train=train, elevation=elevation, workers=1)
    assert sorted(solved) == ["lower", "upper", "upper"]


def test_cli_results_identical_with_and_without_cache(tmp_path, monkeypatch):
    runs = {}
    for label, extra in (("cold", ()), ("warm", ()), ("off", ("--no-cache",))):
        out = tmp_path / label
        result = invoke("sweep", SMALL_MOUNT_PATH, "-o", out, *GRID, "--quiet", *extra)
        assert result.exit_code == 0, result.output
        runs[label] = out
    for name in TABLES:
        assert (runs["cold"] / name).read_bytes() == (runs["warm"] / name).read_bytes(), name
        assert (runs["cold"] / name).read_bytes() == (runs["off"] / name).read_bytes(), name
    summaries = [json.loads((runs[k] / "summary.json").read_text()) for k in runs]
    for s in summaries:
        s.pop("wall_time_s")
        s.pop("created_utc")   # when the run was made, the one field that must differ
        s.pop("checksum")      # and the checksum over them (feedload.io.SEAL)
    assert summaries[0] == summaries[1] == summaries[2]
    # point: cold, warm and without the cache print the same bytes
    points = [invoke("point", "--config", SMALL_MOUNT_PATH, "--train", 20, "--elev", 25,
                     "--json", *extra)
              for extra in ((), (), ("--no-cache",))]
    assert all(p.exit_code == 0 for p in points)
    assert points[0].output == points[1].output == points[2].output
    assert cache.enabled()  # --no-cache held for its own command only
    info = invoke("cache", "info")
    assert info.exit_code == 0 and "entries" in info.output
    cleared = invoke("cache", "clear")
    assert cleared.exit_code == 0
    assert cache.BranchCache().entries() == []


def test_point_after_a_sweep_takes_the_sweeps_answer(count_solves, tmp_path):
    """A point on the sweep's grid reads the sweep's branch set (the same minimum and branch
    id as the sweep's table at that angle), which also gives its reach from the assembly
    (on the grid too): it solves nothing. Off the grid it solves (and keeps) its own."""
    text = config_text({"grid.train": {"start": -40, "stop": 40, "step": 20},
                        "grid.elevation": {"start": 0, "stop": 30, "step": 15}})
    path = tmp_path / "mount.yaml"
    path.write_text(text)
    result = invoke("sweep", path, "-o", tmp_path / "out", "--quiet")
    assert result.exit_code == 0, result.output
    solved = count_solves()
    args = ["point", "--config", path, "--train", 20, "--elev", 15, "--json"]
    point = invoke(*args)
    assert point.exit_code == 0, point.output
    first = list(solved)
    assert first == []
    again = invoke(*args)
    assert again.output == point.output and solved == first  # the second point solves nothing
    record = json.loads(point.output)
    import pandas as pd
    lower = pd.read_parquet(tmp_path / "out" / "lower.parquet").set_index("angle_deg")
    assert record["lower"]["energy_J"] == lower.loc[20.0, "energy_J"]
    assert record["lower"]["branch_id"] == lower.loc[20.0, "branch_id"]
    # off the grid, a point solves (and keeps) its own: the lower guide only
    invoke("point", "--config", path, "--train", 25, "--elev", 15, "--json")
    assert set(solved[len(first):]) == {"lower"}


def test_the_key_digests_every_solver_module_and_what_the_solver_imports():
    # a module added to the solver is in the key without a list to keep
    package = Path(cache.__file__).resolve().parent.parent
    solver = {p.relative_to(package).as_posix() for p in (package / "solver").rglob("*.py")}
    assert solver <= set(cache.SOLVER_SOURCES)
    assert all((package / name).is_file() for name in cache.SOLVER_SOURCES)
    # every other feedload module the solver imports shapes its results (and is in the
    # key), or only names what was stored: the status, derived on reading, and the errors;
    # or only loads names on first use (the lazy namespaces)
    read_only = {"status.py", "errors.py", "lazy.py"}
    imported = set()
    for name in solver:
        for node in ast.walk(ast.parse((package / name).read_text(encoding="utf-8"))):
            modules = [node.module or ""] if isinstance(node, ast.ImportFrom) else \
                [alias.name for alias in node.names] if isinstance(node, ast.Import) else []
            imported.update(m.split(".")[1] for m in modules
                            if m.startswith("feedload.") and not m.startswith("feedload.solver"))
    assert {f"{m}.py" for m in imported} <= set(cache.SOLVER_DEPENDENCIES) | read_only
