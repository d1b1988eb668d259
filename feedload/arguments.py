"""The checks of a public function's arguments, which the CLI's options call too.

Every function in ``feedload.__all__`` refuses a bad argument before any solve with an
:class:`feedload.errors.ArgumentError` (a :class:`feedload.errors.FeedloadError`) naming the
argument and what it accepts. The CLI's option parsing (:mod:`feedload.cli.options`) calls
the same check with the option's name, so ``workers=0`` and ``--jobs 0`` say the same
thing: one rule, one place, one message.

This module imports only numpy and the errors (pandas and the config parser on use), so
that the solver may call it and stay free of click and YAML.
"""

from __future__ import annotations

import math
import numbers

import numpy as np

from feedload.errors import ArgumentError

#: largest |angle| [deg] of a direction or a path point: ten turns, far past any mount's
#: travel; it keeps a typo (1e300) from asking the solver for 1e298 anchors
MAX_ANGLE_DEG = 3600.0

#: most points of one slew or trajectory: each point is a continuation step per guide, so
#: this is hours of solving already; it keeps a typo (--steps 100000000) from filling memory
MAX_PATH_POINTS = 100_000

GUIDE_NAMES = ("lower", "upper")
LOAD_MODELS = ("paper", "capstan")
MODEL_CHOICES = ("paper", "capstan", "both")


def shown(value) -> str:
    """A value as an error quotes it: numbers as %g, text and the rest by repr (short)."""
    if isinstance(value, numbers.Real) and not isinstance(value, bool):
        return f"{float(value):g}"
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _is_number(value) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def _scalar(value):
    """A 0-d numpy array as its number (np.array(10.0) is an angle too); the rest as is."""
    if isinstance(value, np.ndarray) and value.ndim == 0 and value.dtype.kind in "fiu":
        return value.item()
    return value


def angle(value, name) -> float:
    """A direction's angle [deg]: a finite number within +-:data:`MAX_ANGLE_DEG`."""
    value = _scalar(value)
    if not _is_number(value) or not math.isfinite(value) or abs(value) > MAX_ANGLE_DEG:
        raise ArgumentError(name, f"must be a finite number of degrees in "
                                  f"[{-MAX_ANGLE_DEG:g}, {MAX_ANGLE_DEG:g}], got {shown(value)}")
    return float(value)


def angles(values, name) -> np.ndarray:
    """Angles [deg] as a non-empty 1-D float array, each as :func:`angle` wants it."""
    if isinstance(values, (str, bytes)) or values is None:
        raise ArgumentError(name, f"must be a number or a sequence of numbers [deg], got "
                                  f"{shown(values)}")
    try:
        out = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise ArgumentError(name, f"must be a number or a sequence of numbers [deg], got "
                                  f"{shown(values)}") from None
    out = np.atleast_1d(out)
    if out.ndim != 1 or not out.size:
        raise ArgumentError(name, f"must be a non-empty 1-D sequence of angles [deg], got "
                                  f"shape {out.shape}")
    bad = ~(np.isfinite(out) & (np.abs(out) <= MAX_ANGLE_DEG))
    if bad.any():
        angle(float(out[np.argmax(bad)]), name)
    return out


def angle_array(values, name) -> np.ndarray:
    """Angles [deg] of any shape (a scalar too) as a float array, each as :func:`angle`
    wants it."""
    try:
        out = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        out = None
    if out is None or isinstance(values, (str, bytes)) or not out.size:
        raise ArgumentError(name, f"must be a number or an array of numbers [deg], got "
                                  f"{shown(values)}")
    bad = ~(np.isfinite(out) & (np.abs(out) <= MAX_ANGLE_DEG))
    if bad.any():
        angle(float(out.ravel()[np.argmax(bad.ravel())]), name)
    return out


def angle_range(value, name):
    """``(low, high)`` [deg] with low <= high, or None."""
    if value is None:
        return None
    try:
        low, high = value
    except (TypeError, ValueError):
        raise ArgumentError(name, f"must be (low, high) in degrees or None, got "
                                  f"{shown(value)}") from None
    low, high = angle(low, name), angle(high, name)
    if high < low:
        raise ArgumentError(name, f"must be (low, high) with low <= high [deg], got "
                                  f"({low:g}, {high:g})")
    return (low, high)


def workers(value, name="workers", map_ok=False, none_ok=False):
    """Worker threads: an integer >= 1, or -1 for every core (``map_ok``: also a map-like
    callable; ``none_ok``: None for the default)."""
    if value is None and none_ok:
        return None
    if map_ok and callable(value):
        return value
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) \
            or not (value >= 1 or value == -1):
        raise ArgumentError(name, f"must be an integer >= 1, or -1 for every core, got "
                                  f"{shown(value)}")
    return int(value)


def progress(value, name="progress"):
    """A progress callback: callable or None."""
    if value is not None and not callable(value):
        raise ArgumentError(name, f"must be a callable or None, got {shown(value)}")
    return value


def callback(value, name):
    """Any optional callback (``echo``, ``progress``): callable or None."""
    return progress(value, name)


def flag(value, name) -> bool:
    """A switch: True or False (numpy's bools too)."""
    if not isinstance(value, (bool, np.bool_)):
        raise ArgumentError(name, f"must be True or False, got {shown(value)}")
    return bool(value)


def integer(value, name, smallest, largest=None) -> int:
    """An integer in [smallest, largest] (largest None: no top)."""
    top = "" if largest is None else f" and <= {largest}"
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) \
            or value < smallest or (largest is not None and value > largest):
        raise ArgumentError(name, f"must be an integer >= {smallest}{top}, got {shown(value)}")
    return int(value)


def choice(value, name, options):
    """One of ``options`` (text)."""
    if not isinstance(value, str) or value not in options:
        raise ArgumentError(name, f"must be one of {', '.join(options)}, got {shown(value)}")
    return value


def model(value, name="model"):
    """The load model asked for: 'paper', 'capstan' or 'both', or None (the config's)."""
    return None if value is None else choice(value, name, MODEL_CHOICES)


def models(value, name="models") -> tuple:
    """Load models to compute, as ``mount_loads`` takes them: 'paper', 'capstan', 'both'
    or a non-empty sequence of 'paper' / 'capstan' (the first is the headline)."""
    if isinstance(value, str):
        return LOAD_MODELS if choice(value, name, MODEL_CHOICES) == "both" else (value,)
    try:
        out = tuple(value)
    except TypeError:
        out = None
    if not out or any(not isinstance(m, str) or m not in LOAD_MODELS for m in out) \
            or len(set(out)) != len(out):
        raise ArgumentError(name, "must be paper, capstan, both, or a sequence of distinct "
                                  f"paper / capstan, got {shown(value)}")
    return out


def guide(value, name="name") -> str:
    """A guide's name: 'lower' or 'upper'."""
    return choice(value, name, GUIDE_NAMES)


def config(value, name="config"):
    """A mount config: a :class:`feedload.config.Config`."""
    from feedload.config import Config
    if not isinstance(value, Config):
        raise ArgumentError(name, "must be a feedload.Config (feedload.load_config or "
                                  f"feedload.Config.from_dict), got {type(value).__name__}")
    return value


def path(value, name) -> str:
    """A file or directory path: a str or path-like, not empty."""
    import os
    if isinstance(value, (str, os.PathLike)) and os.fspath(value):
        return value
    raise ArgumentError(name, f"must be a path (a str or path-like), got {shown(value)}")


def grid_axis(value, name):
    """A grid override [deg] as a :class:`feedload.config.GridAxis`, or None.

    Takes a GridAxis, a ``(start, stop, step)`` tuple or list of numbers, or the CLI's
    ``'START:STOP:STEP'`` text (:func:`feedload.config.parse_range`, whose rules apply to
    all three).
    """
    from feedload.config import ConfigError, GridAxis, parse_range
    if value is None or isinstance(value, GridAxis):
        return value
    if isinstance(value, (tuple, list)) and len(value) == 3 and all(map(_is_number, value)):
        if not all(math.isfinite(v) for v in value):
            raise ArgumentError(name, f"values must be finite, got {shown(tuple(value))}")
        text = ":".join(repr(float(v)) for v in value)  # exact: repr round-trips a float
    elif isinstance(value, str):
        text = value
    else:
        raise ArgumentError(name, "must be a GridAxis, a (start, stop, step) tuple of numbers "
                                  f"or 'START:STOP:STEP' text [deg], got {shown(value)}")
    try:
        return parse_range(text, name)
    except ConfigError as err:
        raise ArgumentError(name, err.message) from None


def per_guide(value, name, what):
    """A dict with an entry per guide ('lower', 'upper'), e.g. ``ok`` of ``mount_loads``."""
    if not hasattr(value, "keys") or any(g not in value for g in GUIDE_NAMES):
        raise ArgumentError(name, f"must be a dict {{'lower': ..., 'upper': ...}} of {what}, "
                                  f"got {shown(value)}")
    return value


def array(value, name, shape, what, finite=True) -> np.ndarray:
    """A float array of ``shape`` (e.g. a frame (3, 3) or a position (3,)); ``finite``:
    every entry finite, else only no NaN (an infinite limit is no limit)."""
    try:
        out = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        out = None
    if out is None or out.shape != shape:
        raise ArgumentError(name, f"must be {what}, an array of shape {shape}, got "
                                  f"{shown(value) if out is None else out.shape}")
    if (not np.isfinite(out).all()) if finite else np.isnan(out).any():
        raise ArgumentError(name, f"must be {what} of {'finite numbers' if finite else 'numbers'}"
                                  f", got {out.tolist()}")
    return out


def positive(value, name, unit) -> float:
    """A finite number > 0 in ``unit`` (e.g. '[m]')."""
    if not _is_number(value) or not math.isfinite(value) or not value > 0:
        raise ArgumentError(name, f"must be a finite number > 0 {unit}, got {shown(value)}")
    return float(value)


def shape(value, name):
    """An array shape: None or a tuple of integers >= 0."""
    if value is None:
        return None
    if not isinstance(value, tuple) or any(isinstance(n, bool) or not isinstance(
            n, numbers.Integral) or n < 0 for n in value):
        raise ArgumentError(name, f"must be None or a tuple of integers >= 0, got "
                                  f"{shown(value)}")
    return value


def centres(value, name="centres"):
    """Piece centres of each guide [m]: a dict 'lower', 'upper' -> array (..., n, 3)."""
    per_guide(value, name, "piece centres (..., n, 3) [m]")
    for guide_name in GUIDE_NAMES:
        try:
            array = np.asarray(value[guide_name], dtype=float)
        except (TypeError, ValueError):
            array = None
        if array is None or array.ndim < 2 or array.shape[-1] != 3:
            raise ArgumentError(f"{name}['{guide_name}']", "must be an array of piece "
                                "centres (..., n, 3) [m], got "
                                f"{shown(value[guide_name]) if array is None else array.shape}")
    return value


def branches_request(problem, angles_deg, workers_, progress_, folds, search_range_deg):
    """:func:`feedload.solver.solve_branches`'s arguments checked; the angles [deg]."""
    from feedload.solver.problem import GuideProblem
    if not isinstance(problem, GuideProblem):
        raise ArgumentError("problem", "must be a GuideProblem (feedload.solver.guide_problem "
                                       f"of a config guide), got {type(problem).__name__}")
    requested = angle_array(angles_deg, "angles_deg").ravel()
    workers(workers_, map_ok=True)
    progress(progress_)
    flag(folds, "folds")
    angle_range(search_range_deg, "search_range_deg")
    return requested


# ----------------------------------------------------------------------------- trajectories

#: columns of a trajectory table (``feedload path --trajectory``)
TRAJECTORY_COLUMNS = ("time_s", "train_deg", "elevation_deg")

#: other names taken for a trajectory column (the CLI's option is --elev)
COLUMN_ALIASES = {"elevation_deg": ("elev_deg",)}


class TrajectoryError(ArgumentError):
    """A one-line problem with a trajectory table, naming the offending row.

    ``field`` is the argument (``points``) or the option (``--trajectory``).
    """

    def __init__(self, message: str, field: str = "points"):
        super().__init__(field, message)


def _column_names(column) -> str:
    names = (column, *COLUMN_ALIASES.get(column, ()))
    return " or ".join(names)


def check_trajectory(table, name="points", require_time=True):
    """The trajectory as floats, checked: every value a finite number, both angles within
    +-:data:`MAX_ANGLE_DEG`, ``time_s`` >= 0 and strictly increasing (no row is taken out
    of order or twice).

    ``elev_deg`` is taken for ``elevation_deg``. Rows are counted from 1 after the header,
    so row ``k`` is line ``k + 1`` of a CSV.

    Parameters
    ----------
    table : DataFrame  ``time_s`` [s] (optional unless ``require_time``), ``train_deg``
        and ``elevation_deg`` [deg]
    name : str  The argument or option named in the error
    require_time : bool  ``time_s`` must be there (a trajectory file), else optional (a
        slew of points)

    Returns
    -------
    DataFrame with ``time_s`` (when given), ``train_deg`` and ``elevation_deg``, as floats

    Raises
    ------
    TrajectoryError  naming the first offending row and column
    """
    import pandas as pd
    if not isinstance(table, pd.DataFrame):
        raise TrajectoryError("must be a pandas DataFrame with columns train_deg and "
                              "elevation_deg [deg] (time_s [s] optional), got "
                              f"{type(table).__name__}", name)
    found = {}
    for column in TRAJECTORY_COLUMNS:
        present = [c for c in (column, *COLUMN_ALIASES.get(column, ())) if c in table.columns]
        if len(present) > 1:
            raise TrajectoryError(f"has both {' and '.join(present)}: give one", name)
        if present:
            found[column] = present[0]
    wanted = TRAJECTORY_COLUMNS if require_time else TRAJECTORY_COLUMNS[1:]
    missing = [_column_names(c) for c in wanted if c not in found]
    if missing:
        raise TrajectoryError(f"missing columns: {', '.join(missing)} (it must have the "
                              f"columns {', '.join(wanted)}; elev_deg is taken for "
                              f"elevation_deg; it has {shown(list(table.columns))})",
                              name)
    if not table.columns.is_unique or table.columns.nlevels != 1:
        raise TrajectoryError("must have one level of distinct column names, got "
                              f"{shown(list(table.columns))}", name)
    if not len(table):
        raise TrajectoryError("has no rows", name)
    if len(table) > MAX_PATH_POINTS:
        raise TrajectoryError(f"has {len(table):,} rows; a path may have at most "
                              f"{MAX_PATH_POINTS:,}", name)
    out = pd.DataFrame(index=table.index)
    for column in TRAJECTORY_COLUMNS:
        if column not in found:
            continue
        raw = table[found[column]]
        values = pd.to_numeric(raw, errors="coerce").astype(float)
        bad = ~np.isfinite(values.to_numpy())
        if bad.any():
            row = int(np.argmax(bad))
            cell = raw.iloc[row]
            if isinstance(cell, str):  # a CSV's cell, as written
                cell = repr(cell) if cell.strip() else "empty"
            elif cell is None or not isinstance(cell, numbers.Real):
                cell = "empty" if cell is None else repr(cell)
            else:  # a number of a table built in code: nan, inf
                cell = f"{float(cell):g}"
            raise TrajectoryError(f"row {row + 1} (line {row + 2}): {found[column]} is "
                                  f"{cell}; every value must be a finite number", name)
        if column != "time_s":
            outside = np.abs(values.to_numpy()) > MAX_ANGLE_DEG
            if outside.any():
                row = int(np.argmax(outside))
                raise TrajectoryError(f"row {row + 1} (line {row + 2}): {found[column]} "
                                      f"{values.iloc[row]:g} is outside [{-MAX_ANGLE_DEG:g}, "
                                      f"{MAX_ANGLE_DEG:g}] deg", name)
        out[column] = values.to_numpy()
    if "time_s" in out:
        time = out["time_s"].to_numpy()
        if (time < 0).any():
            row = int(np.argmax(time < 0))
            raise TrajectoryError(f"row {row + 1} (line {row + 2}): time_s {time[row]:g} is "
                                  "negative; times must be >= 0", name)
        steps = np.diff(time)
        if (steps <= 0).any():
            row = int(np.argmax(steps <= 0)) + 1
            what = "repeats" if steps[row - 1] == 0 else "comes before"
            raise TrajectoryError(f"row {row + 1} (line {row + 2}): time_s {time[row]:g} "
                                  f"{what} the previous row's {time[row - 1]:g}; time_s must "
                                  "increase from row to row", name)
    return out.reset_index(drop=True)


def waypoints(value, name) -> list:
    """Waypoints of a straight slew [deg]: one angle or a non-empty sequence of them."""
    return [float(a) for a in angles(value, name)]
