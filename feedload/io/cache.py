"""A guide's branch set, solved once: a data-only store keyed by what the solve depends on.

A guide's equilibria (:class:`feedload.solver.GuideBranches`) depend on its geometry,
stiffness, limits, axis, its pieces' weights, the requested angles, the search range and
the solver options, and on the solver's code: on ``gravity``, ``ship`` and
``chain.linear_density`` only through the weights (none for a massless guide), and on
nothing else in ``chain`` nor on ``load_model`` (:func:`feedload.mount.guides_shaped_by`
says which config fields shape a guide). The key
is a SHA-256 of exactly those inputs (floats written exactly, the options completed with
the solver's defaults), the feedload version and a digest of the solver's source files,
so that a changed solver never reads an old entry.

Entries are ``.npz`` files of plain arrays (numbers and unicode strings, read with
``allow_pickle=False``), written atomically (temporary file, then rename). Each carries its
key and a checksum of its arrays; an entry that cannot be read, has the wrong key or
format, fails its checksum or does not fit the problem is removed and solved again.

Where: ``$FEEDLOAD_CACHE_DIR`` if set, else the platform's user cache directory
(``platformdirs.user_cache_dir("feedload")``). ``FEEDLOAD_NO_CACHE=1`` (the CLI's
``--no-cache``) turns it off. Work sent to another process (a study's dask workers) takes
the sender's setting along (:func:`setting`, :func:`using`): the workers' own environment
does not decide. :func:`branches_to_arrays` and :func:`branches_from_arrays`
are the serialisation on their own, for any other data-only store of branch sets.
"""

from __future__ import annotations

import contextlib
import contextvars
import functools
import hashlib
import inspect
import json
import os
import tempfile
import zipfile
from pathlib import Path

import numpy as np

from feedload import __version__
from feedload.io.checksums import arrays_digest
from feedload.solver import Fold, GuideBranches, GuideSolution, solve_branches
from feedload.solver.options import resolve as resolve_options

#: layout of the arrays; bump when branches_to_arrays changes
FORMAT = "feedload-branches-2"
#: the modules outside feedload/solver/ (paths under feedload/) that shape the solver's
#: results: the piece-centre curvature breaks ties between equally low minima
SOLVER_DEPENDENCIES = ("geometry.py",)


def solver_sources() -> tuple[str, ...]:
    """The source files (paths under feedload/, in the order they are digested) that go
    into every key: every ``.py`` under ``feedload/solver/``, sorted, then
    :data:`SOLVER_DEPENDENCIES`. A module added to the solver is in the key by being there."""
    package = Path(__file__).resolve().parent.parent
    solver = sorted(path.relative_to(package).as_posix()
                    for path in (package / "solver").rglob("*.py"))
    return (*solver, *SOLVER_DEPENDENCIES)


#: the solver's source files in every key (:func:`solver_sources`)
SOLVER_SOURCES = solver_sources()
#: options of solve_branches that do not change its result
NOT_IN_KEY = ("workers", "progress")
_PROBLEM_FIELDS = ("n_pieces", "piece_length", "stiffness", "lower", "upper", "start_R",
                   "start_r", "end_R", "end_r", "axis_point", "axis_direction", "weights")
_SCALARS = ("angle_deg", "energy_J", "position_error_m", "rotation_error_rad",
            "stationarity_residual")
_FLAGS = ("success", "stable", "converged", "search_weak")


#: the cache setting a task brought with it ({'enabled', 'directory'}), or None: this
#: process's environment decides (see :func:`setting` and :func:`using`)
_TASK_SETTING = contextvars.ContextVar("feedload_cache_setting", default=None)


def cache_directory() -> Path:
    """Where entries live: the running task's setting (:func:`using`), else
    ``$FEEDLOAD_CACHE_DIR``, else the user cache directory."""
    task = _TASK_SETTING.get()
    if task is not None and task["directory"]:
        return Path(task["directory"])
    override = os.environ.get("FEEDLOAD_CACHE_DIR")
    if override:
        return Path(override)
    import platformdirs
    return Path(platformdirs.user_cache_dir("feedload"))


def enabled() -> bool:
    """The running task's setting (:func:`using`); else False when ``FEEDLOAD_NO_CACHE``
    is set to anything but '' or '0'."""
    task = _TASK_SETTING.get()
    if task is not None:
        return bool(task["enabled"])
    return os.environ.get("FEEDLOAD_NO_CACHE", "") in ("", "0")


def setting() -> dict:
    """This process's cache setting as plain data, to send with work to another process or
    machine (a dask worker has its own environment): ``enabled`` and the ``directory``
    (absolute; None when the cache is off)."""
    if not enabled():
        return {"enabled": False, "directory": None}
    return {"enabled": True, "directory": str(cache_directory().resolve())}


@contextlib.contextmanager
def using(task_setting):
    """Within the block (in this thread and context), the cache is ``task_setting``
    (:func:`setting` of the process that sent the work) whatever this process's
    environment says; None leaves the environment in charge."""
    if task_setting is None:
        yield
        return
    token = _TASK_SETTING.set({"enabled": bool(task_setting["enabled"]),
                               "directory": task_setting.get("directory")})
    try:
        yield
    finally:
        _TASK_SETTING.reset(token)


# ------------------------------------------------------------------------------ key


def _exact(value):
    """JSON-ready form of a number, array or option that round-trips exactly."""
    if isinstance(value, (np.ndarray, list, tuple)):
        return [_exact(v) for v in np.asarray(value, dtype=float).ravel()] + \
            [list(np.shape(value))]
    if isinstance(value, (bool, np.bool_, str)) or value is None:
        return value if not isinstance(value, np.bool_) else bool(value)
    return float(value).hex()


@functools.lru_cache(maxsize=1)
def solver_digest() -> str:
    """SHA-256 of the solver's source files (a changed solver makes new keys)."""
    digest = hashlib.sha256()
    here = Path(__file__).resolve().parent.parent
    for name in SOLVER_SOURCES:
        digest.update(name.encode())
        digest.update((here / name).read_bytes())
    return digest.hexdigest()


#: solve_branches' defaults of what is not a SolverOptions field, so that an option
#: given or left out makes the same key
SOLVER_DEFAULTS = {name: p.default
                   for name, p in inspect.signature(solve_branches).parameters.items()
                   if p.default is not inspect.Parameter.empty and name != "options"}


def key_options(**options) -> dict:
    """What of solve_branches' keyword arguments makes its result: ``folds``,
    ``search_range_deg`` and every solver option (``options=`` completed with single
    options given by name, then with the defaults), as a plain dict."""
    full = dict(SOLVER_DEFAULTS)
    # everything else is a solver option by name (an unknown name is refused here)
    solver_fields = {name: options.pop(name) for name in list(options)
                     if name not in SOLVER_DEFAULTS and name not in NOT_IN_KEY
                     and name != "options"}
    record = resolve_options(options.pop("options", None), **solver_fields)
    full.update(options)
    full.update(record.as_dict())
    return {name: value for name, value in full.items() if name not in NOT_IN_KEY}


def requested_angles(angles_deg) -> np.ndarray:
    """The angles [deg] as solve_branches rounds them."""
    return np.round(np.asarray(angles_deg, dtype=float).ravel(), 10)


def branches_key(problem, angles_deg, **options) -> str:
    """Hex key of one solve: the guide (not its name), the angles and the solver options."""
    full = key_options(**options)
    payload = {
        "format": FORMAT, "version": __version__, "solver": solver_digest(),
        "problem": {name: _exact(getattr(problem, name)) for name in _PROBLEM_FIELDS},
        "angles": _exact(requested_angles(angles_deg)),
        "options": {name: _exact(value) for name, value in sorted(full.items())},
    }
    return hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()


# ------------------------------------------------------------------------------ arrays


def _ragged(lists, dtype):
    """Offsets (len + 1,) and the concatenated values of a list of lists."""
    offsets = np.zeros(len(lists) + 1, dtype=np.int64)
    offsets[1:] = np.cumsum([len(x) for x in lists])
    values = [v for x in lists for v in x]
    return offsets, np.array(values, dtype=dtype) if values else np.zeros(0, dtype=dtype)


def branches_to_arrays(branches: GuideBranches, n_joints: int) -> dict[str, np.ndarray]:
    """Plain arrays (numbers and unicode strings only) that hold ``branches`` exactly.

    Every distinct GuideSolution is one row of the ``solution_*`` arrays; ``solutions``
    and the ragged ``minima`` refer to rows, so that a solution that is also a minimum
    comes back as one object. ``n_joints`` sizes the shape arrays of failed rows.
    """
    rows, index = [], {}

    def row(solution):
        if id(solution) not in index:
            index[id(solution)] = len(rows)
            rows.append(solution)
        return index[id(solution)]

    picked = np.array([row(s) for s in branches.solutions], dtype=np.int64)
    minima_offsets, minima_rows = _ragged([[row(m) for m in ms] for ms in branches.minima],
                                          np.int64)
    S = len(rows)
    out = {"format": np.array(FORMAT), "solutions": picked, "minima_offsets": minima_offsets,
           "minima_rows": minima_rows}
    for name in _SCALARS:
        out[f"solution_{name}"] = np.array([getattr(s, name) for s in rows], dtype=float)
    for name in _FLAGS:
        out[f"solution_{name}"] = np.array([bool(getattr(s, name)) for s in rows], dtype=bool)
    for name in ("iterations", "n_minima", "search_support"):
        out[f"solution_{name}"] = np.array([int(getattr(s, name)) for s in rows], dtype=np.int64)
    # search_agree is True, False or None (no coarse twin): -1 for None
    out["solution_search_agree"] = np.array(
        [-1 if s.search_agree is None else int(s.search_agree) for s in rows], dtype=np.int64)
    out["solution_message"] = np.array([s.message for s in rows], dtype=str).reshape(S)
    out["solution_branch_id"] = np.array(
        [-1 if s.branch_id is None else int(s.branch_id) for s in rows], dtype=np.int64)
    out["solution_has_gap"] = np.array([s.energy_gap_J is not None for s in rows], dtype=bool)
    out["solution_energy_gap_J"] = np.array(
        [0.0 if s.energy_gap_J is None else s.energy_gap_J for s in rows], dtype=float)
    out["solution_has_shape"] = np.array([s.joints is not None for s in rows], dtype=bool)
    joints = np.zeros((S, n_joints, 4))
    wrench = np.zeros((S, 6))
    for i, s in enumerate(rows):
        if s.joints is not None:
            joints[i] = s.joints
            wrench[i] = s.wrench
    out["solution_joints"], out["solution_wrench"] = joints, wrench
    # piece centres of every shape and frames of the lowest minima (what the attitude
    # tables draw), so that a warm run needs no compiled kinematics
    out["solution_has_centres"] = np.array([s.centres is not None for s in rows], dtype=bool)
    centres = np.zeros((S, n_joints + 1, 3))
    for i, s in enumerate(rows):
        if s.centres is not None:
            centres[i] = s.centres
    framed = sorted({int(k) for k in picked if rows[k].frames is not None})
    out["framed_rows"] = np.array(framed, dtype=np.int64)
    out["framed_frames"] = np.array([rows[k].frames for k in framed],
                                    dtype=float).reshape(len(framed), n_joints + 1, 3, 3)
    out["solution_centres"] = centres
    out["minima_J_offsets"], out["minima_J"] = _ragged([s.minima_J for s in rows], float)
    limits = [s.active_limits for s in rows]
    out["limits_offsets"], out["limits_joint"] = _ragged([[j for j, _, _ in x] for x in limits],
                                                         np.int64)
    out["limits_coordinate"] = np.array([c for x in limits for _, c, _ in x], dtype=str)
    out["limits_reaction"] = np.array([r for x in limits for _, _, r in x], dtype=float)
    folds = branches.folds
    F = len(folds)
    for name in ("angle_deg", "energy_before_J", "energy_after_J"):
        out[f"fold_{name}"] = np.array([getattr(f, name) for f in folds], dtype=float)
    out["fold_direction"] = np.array([f.direction for f in folds], dtype=np.int64)
    out["fold_branch_id"] = np.array([f.branch_id for f in folds], dtype=np.int64)
    out["fold_lands_on"] = np.array([-1 if f.lands_on_branch_id is None
                                     else f.lands_on_branch_id for f in folds], dtype=np.int64)
    out["fold_message"] = np.array([f.message for f in folds], dtype=str).reshape(F)
    out["fold_joints_before"] = np.array([f.joints_before for f in folds],
                                         dtype=float).reshape(F, n_joints, 4)
    out["fold_has_after"] = np.array([f.joints_after is not None for f in folds], dtype=bool)
    out["fold_stalled"] = np.array([f.stalled for f in folds], dtype=bool)
    out["fold_reach_edge"] = np.array([f.reach_edge for f in folds], dtype=bool)
    out["fold_centres_before"] = np.array(
        [np.zeros((n_joints + 1, 3)) if f.centres_before is None else f.centres_before
         for f in folds], dtype=float).reshape(F, n_joints + 1, 3)
    out["fold_centres_after"] = np.array(
        [np.zeros((n_joints + 1, 3)) if f.centres_after is None else f.centres_after
         for f in folds], dtype=float).reshape(F, n_joints + 1, 3)
    out["fold_has_centres"] = np.array([f.centres_before is not None for f in folds],
                                       dtype=bool)
    out["fold_joints_after"] = np.array(
        [np.zeros((n_joints, 4)) if f.joints_after is None else f.joints_after for f in folds],
        dtype=float).reshape(F, n_joints, 4)
    return out


def branches_from_arrays(arrays) -> GuideBranches:
    """The inverse of :func:`branches_to_arrays`; raises ValueError on a bad layout."""
    if str(arrays["format"]) != FORMAT:
        raise ValueError(f"not a {FORMAT} record")
    a = {name: arrays[name] for name in arrays}
    S = a["solution_angle_deg"].shape[0]
    lim = a["limits_offsets"]
    gap = a["minima_J_offsets"]
    for name, value in a.items():
        if name.startswith("solution_") and value.shape[:1] != (S,):
            raise ValueError(f"{name} has {value.shape[:1]} rows, not {S}")
    if lim.shape != (S + 1,) or gap.shape != (S + 1,):
        raise ValueError("ragged offsets do not fit the solutions")
    # plain Python values once (exact: tolist gives the same floats), then the objects
    col = {name: a[f"solution_{name}"].tolist() for name in (
        *_SCALARS, *_FLAGS, "iterations", "n_minima", "search_support", "search_agree",
        "message", "branch_id", "has_gap", "energy_gap_J", "has_shape", "has_centres")}
    minima_J = a["minima_J"].tolist()
    limits = list(zip(a["limits_joint"].tolist(), a["limits_coordinate"].tolist(),
                      a["limits_reaction"].tolist()))
    lim, gap = lim.tolist(), gap.tolist()
    joints, wrench = a["solution_joints"], a["solution_wrench"]
    centres, framed = a["solution_centres"], a["framed_rows"]
    frames = dict(zip(framed.tolist(), a["framed_frames"]))
    if centres.shape[1:] != (joints.shape[1] + 1, 3) or \
            a["framed_frames"].shape[1:] != (joints.shape[1] + 1, 3, 3) or \
            framed.shape[:1] != a["framed_frames"].shape[:1] or \
            not all(0 <= k < S for k in frames):
        raise ValueError("piece frames or centres do not fit the shapes")
    rows = []
    for i in range(S):
        shape = col["has_shape"][i]
        rows.append(GuideSolution(
            angle_deg=col["angle_deg"][i], success=col["success"][i],
            message=col["message"][i], energy_J=col["energy_J"][i],
            joints=joints[i].copy() if shape else None,
            wrench=wrench[i].copy() if shape else None,
            position_error_m=col["position_error_m"][i],
            rotation_error_rad=col["rotation_error_rad"][i],
            stationarity_residual=col["stationarity_residual"][i],
            stable=col["stable"][i], converged=col["converged"][i],
            iterations=col["iterations"][i], n_minima=col["n_minima"][i],
            energy_gap_J=col["energy_gap_J"][i] if col["has_gap"][i] else None,
            minima_J=minima_J[gap[i]:gap[i + 1]],
            active_limits=limits[lim[i]:lim[i + 1]],
            branch_id=None if col["branch_id"][i] < 0 else col["branch_id"][i],
            search_support=col["search_support"][i],
            search_agree=None if col["search_agree"][i] < 0 else bool(col["search_agree"][i]),
            search_weak=col["search_weak"][i],
            frames=frames[i].copy() if i in frames else None,
            centres=centres[i].copy() if col["has_centres"][i] else None))
    offsets = a["minima_offsets"]
    minima = [[rows[int(k)] for k in a["minima_rows"][offsets[i]:offsets[i + 1]]]
              for i in range(offsets.size - 1)]
    solutions = [rows[int(k)] for k in a["solutions"]]
    folds = [Fold(angle_deg=float(a["fold_angle_deg"][i]), direction=int(a["fold_direction"][i]),
                  branch_id=int(a["fold_branch_id"][i]),
                  lands_on_branch_id=(None if a["fold_lands_on"][i] < 0
                                      else int(a["fold_lands_on"][i])),
                  energy_before_J=float(a["fold_energy_before_J"][i]),
                  energy_after_J=float(a["fold_energy_after_J"][i]),
                  joints_before=a["fold_joints_before"][i].copy(),
                  joints_after=(a["fold_joints_after"][i].copy() if a["fold_has_after"][i]
                                else None),
                  message=str(a["fold_message"][i]), stalled=bool(a["fold_stalled"][i]),
                  reach_edge=bool(a["fold_reach_edge"][i]),
                  centres_before=(a["fold_centres_before"][i].copy()
                                  if a["fold_has_centres"][i] else None),
                  centres_after=(a["fold_centres_after"][i].copy()
                                 if a["fold_has_centres"][i] and a["fold_has_after"][i]
                                 else None))
             for i in range(a["fold_angle_deg"].shape[0])]
    return GuideBranches(solutions=solutions, minima=minima, folds=folds)


# ------------------------------------------------------------------------------ store


#: branch sets read and checked in this process, by path: (file signature, GuideBranches),
#: used only inside :func:`remembered_entries` (a study's variants read the same guides)
_VERIFIED: dict = {}
_VERIFIED_MAX = 8
_REMEMBER = [0]  # how many remembered_entries blocks are open


@contextlib.contextmanager
def remembered_entries():
    """Within the block, keep the branch sets this process reads (checked once, while their
    files are unchanged), and hand out the same GuideBranches for every later read.

    For a study's variants, which read the guides the study solved once, while nothing
    rewrites them; a variant's sweep only reads the branch sets
    (:func:`feedload.workflows.sweep.run_sweep` changes nothing in them but adds each
    shape's curvature sum, the same for every reader, and keeps their belt-free tables,
    :mod:`feedload.workflows.derived`). Outside it every read is checked and built afresh,
    so a library caller's later reads in the same process are not served from memory."""
    _REMEMBER[0] += 1
    try:
        yield
    finally:
        _REMEMBER[0] -= 1


def _signature(path: Path, key: str):
    """What tells a remembered entry's file unchanged (FileNotFoundError: no entry)."""
    stat = path.stat()
    return (stat.st_size, stat.st_mtime_ns, stat.st_ino, key)


def _read_entry(path: Path, key: str) -> dict | None:
    """The arrays of the entry at ``path`` with its key and checksum checked (None: no
    entry). Raises ValueError (or the reader's error) for a bad entry."""
    if not path.is_file():
        return None
    with np.load(path, allow_pickle=False) as stored:
        arrays = {name: stored[name] for name in stored.files}
    if str(arrays.pop("key")) != key or str(arrays.pop("checksum")) != arrays_digest(arrays):
        raise ValueError("key or checksum does not match")
    return arrays


class BranchCache:
    """Branch sets on disk, one ``<key>.npz`` per solve, in ``directory``/branches."""

    def __init__(self, directory=None):
        self.directory = Path(directory or cache_directory()) / "branches"

    def path(self, key: str) -> Path:
        return self.directory / f"{key}.npz"

    def load(self, key: str, problem, angles_deg) -> GuideBranches | None:
        """The entry for ``key`` checked against the problem and angles, or None.

        A bad entry (unreadable, wrong key, checksum, format or shape) is removed."""
        path = self.path(key)
        try:
            signature = _signature(path, key)
        except FileNotFoundError:
            return None
        known = _VERIFIED.get(path) if _REMEMBER[0] else None
        try:
            if known is not None and known[0] == signature:
                branches = known[1]
            else:
                arrays = _read_entry(path, key)
                if arrays is None:
                    return None
                if arrays["solution_joints"].shape[1:] != (problem.n_joints, 4):
                    raise ValueError("entry does not fit the problem")
                branches = branches_from_arrays(arrays)
            angles = requested_angles(angles_deg)
            got = np.array([s.angle_deg for s in branches.solutions])
            if got.shape != angles.shape or np.any(got != angles) or \
                    len(branches.minima) != angles.size:
                raise ValueError("entry does not fit the problem")
            if _REMEMBER[0] and known is None:
                if len(_VERIFIED) >= _VERIFIED_MAX:
                    _VERIFIED.pop(next(iter(_VERIFIED)))
                _VERIFIED[path] = (signature, branches)
            return branches
        except (OSError, ValueError, KeyError, IndexError, TypeError, EOFError,
                zipfile.BadZipFile):
            path.unlink(missing_ok=True)
            return None

    def save(self, key: str, branches: GuideBranches, n_joints: int) -> Path:
        """Write the entry atomically (a killed writer leaves no entry)."""
        arrays = branches_to_arrays(branches, n_joints)
        arrays["checksum"] = np.array(arrays_digest(arrays))
        arrays["key"] = np.array(key)
        self.directory.mkdir(parents=True, exist_ok=True)
        handle, name = tempfile.mkstemp(prefix=f".{key[:16]}.", suffix=".part",
                                        dir=self.directory)
        try:
            with os.fdopen(handle, "wb") as stream:
                np.savez(stream, **arrays)
            os.replace(name, self.path(key))
        finally:
            if os.path.exists(name):
                os.unlink(name)
        return self.path(key)

    def entries(self) -> list[Path]:
        return sorted(self.directory.glob("*.npz")) if self.directory.is_dir() else []

    def info(self) -> dict:
        """Directory, number of entries and their total size [bytes]."""
        entries = self.entries()
        return {"directory": str(self.directory), "entries": len(entries),
                "bytes": int(sum(p.stat().st_size for p in entries))}

    def clear(self) -> int:
        """Remove every entry (and stray temporary files); the number of entries removed."""
        entries = self.entries()
        if self.directory.is_dir():
            for path in list(self.directory.iterdir()):
                if path.suffix in (".npz", ".part") and path.is_file():
                    path.unlink(missing_ok=True)
        return len(entries)


def default_cache() -> BranchCache | None:
    """The user's cache, or None when it is turned off."""
    return BranchCache() if enabled() else None


def cached_branches(problem, angles_deg, cache="default", solver=None,
                    **options) -> GuideBranches:
    """:func:`feedload.solver.equilibrium.solve_branches`, taken from ``cache`` when it has it.

    ``cache``: a BranchCache, None (no cache) or "default" (:func:`default_cache`);
    ``solver``: what solves on a miss (None: solve_branches), same signature.
    """
    cache = default_cache() if cache == "default" else cache
    solver = solver or solve_branches
    if cache is None:
        return solver(problem, angles_deg, **options)
    key = branches_key(problem, angles_deg, **options)
    found = cache.load(key, problem, angles_deg)
    if found is not None:
        report = options.get("progress")
        if report is not None:  # a warm run still says where it is
            report("from the solve cache", 1, 1)
        return found
    branches = solver(problem, angles_deg, **options)
    try:
        cache.save(key, branches, problem.n_joints)
    except OSError:
        pass  # a read-only or full cache directory: the result stands, just not kept
    return branches


def lookup(problem, angles_deg, cache="default", **options) -> GuideBranches | None:
    """The cached branch set of this exact solve, or None (never solves)."""
    cache = default_cache() if cache == "default" else cache
    if cache is None:
        return None
    return cache.load(branches_key(problem, angles_deg, **options), problem, angles_deg)
