"""The rules a config's values obey, each written once.

A rule is a function ``rule(value, path) -> value``: it returns the value in its stored form
(a float, an int, an array) or raises :class:`ConfigError` naming ``path``, the dotted
field. The YAML reader applies them field by field in document order, and the records'
constructors (:mod:`feedload.config.records`) apply the same ones again, so a config built
in code is refused with the message a file would get. Every rule accepts its own output
(the constructors see values the reader already converted).
"""

from __future__ import annotations

import contextlib
import contextvars
import math
import numbers

import numpy as np

from feedload.errors import FeedloadError

MAX_GRID_VALUES = 100_000  # largest number of values on one grid axis
MAX_PIECES = 10_000  # far past any guide; keeps a typo from asking for 1e9-piece arrays
MAX_PIECE_MASS = 1000.0  # [kg]: a tonne per guide piece is far past any guide
MAX_TILT = 90.0  # [deg]: largest heel or trim; past it the ship is upside down
_TINY = 1e-12  # norm below which a direction vector counts as zero
_PARALLEL = 1e-6  # |sin(angle)| below which normal and direction count as parallel


class ConfigError(FeedloadError, ValueError):
    """A one-line, user-facing configuration error.

    ``field`` is the dotted path of the offending field (the option name for
    :func:`feedload.config.parse_range`, ``''`` for whole-file problems); ``message`` says
    what is allowed and what was given. ``str(err)`` is ``f"{field}: {message}"``, e.g.
    ``'guides.upper.stiffness.twist: must be > 0, got -3'``, or just ``message`` if
    ``field`` is ``''``. A :class:`~feedload.errors.FeedloadError` of exit status 2, the
    status of a bad config on the command line; still a ``ValueError`` as before.
    """

    exit_code = 2

    def __init__(self, field: str, message: str):
        # args kept so the error pickles (joblib workers)
        ValueError.__init__(self, field, message)
        self.field = field
        self.message = message

    def __str__(self) -> str:
        return f"{self.field}: {self.message}" if self.field else self.message


# ----------------------------------------------------------------------------- where a record is


#: the dotted path of the record being built by the reader (None: built in code, where each
#: record names its fields from its own default place, e.g. ``chain`` or ``guides.upper``)
_BUILDING = contextvars.ContextVar("feedload_config_path", default=None)


@contextlib.contextmanager
def building_at(path: str):
    """Records constructed inside this block name their fields under ``path``."""
    token = _BUILDING.set(path)
    try:
        yield
    finally:
        _BUILDING.reset(token)


def place(default: str) -> str:
    """The dotted path of the record under construction: the reader's, else ``default``."""
    path = _BUILDING.get()
    return default if path is None else path


# ----------------------------------------------------------------------------- formatting


def fmt(value) -> str:
    """Short one-line rendering of a value for messages."""
    if isinstance(value, float):
        text = f"{value:.12g}"
    elif value is None:
        text = "null"
    elif isinstance(value, (list, tuple, np.ndarray)):
        text = "[" + ", ".join(fmt(v) for v in list(value)) + "]"
    elif isinstance(value, np.generic):
        text = fmt(value.item())
    else:
        text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def join(path: str, key) -> str:
    return f"{path}.{key}" if path else str(key)


# ----------------------------------------------------------------------------- structure


def is_number(value) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def _finite(value) -> float | None:
    try:
        x = float(value)
    except OverflowError:
        return None
    return x if math.isfinite(x) else None


def fields(node, path: str, spec: dict, optional=()) -> dict:
    """Parse mapping ``node`` with ``spec`` = {key: rule}, in the mapping's order; absent
    optional keys are left out."""
    if not isinstance(node, dict):
        raise ConfigError(path, f"must be a mapping, got {fmt(node)}")
    out = {}
    for key, value in node.items():
        if key not in spec:
            raise ConfigError(join(path, key), f"unknown key; allowed: {', '.join(sorted(spec))}")
        out[key] = spec[key](value, join(path, key))
    for key in spec:
        if key not in out and key not in optional:
            raise ConfigError(join(path, key), "required field is missing")
    return out


def record(cls, **fixed):
    """Rule for a field holding a ``cls`` record: one given as such is kept (it checked
    itself when built), a mapping is read with the record's rules and built."""

    def rule(value, path):
        if isinstance(value, cls):
            return value
        got = fields(value, path, cls.RULES, cls.OPTIONAL)
        with building_at(path):
            return cls(**fixed, **got)

    return rule


def check_fields(obj, path: str) -> None:
    """Apply ``obj``'s class RULES to its fields (storing what they return), then its
    CHECK of the fields together; the record's constructor calls this."""
    values = {}
    for name, rule in type(obj).RULES.items():
        values[name] = rule(getattr(obj, name), join(path, name))
        object.__setattr__(obj, name, values[name])
    check = getattr(type(obj), "CHECK", None)
    if check is not None:
        check(values, path)


# ----------------------------------------------------------------------------- values


def number(check=None, rule: str = ""):
    def parse(value, path):
        if not is_number(value):
            raise ConfigError(path, f"must be a number, got {fmt(value)}")
        if _finite(value) is None:
            raise ConfigError(path, f"must be finite, got {fmt(value)}")
        if check is not None and not check(float(value)):
            raise ConfigError(path, f"{rule}, got {fmt(value)}")
        return float(value)

    return parse


any_number = number()
positive = number(lambda x: x > 0, "must be > 0")
non_negative = number(lambda x: x >= 0, "must be >= 0")
angle_limit = number(lambda x: 0 < x <= 180, "must be > 0 and <= 180 [deg]")
bend_radius = number(lambda x: x > 0, "must be a radius > 0 [m] (leave it out for no bend "
                                      "check)")
tilt = number(lambda x: -MAX_TILT <= x <= MAX_TILT,
              f"must be >= {-MAX_TILT:g} and <= {MAX_TILT:g} [deg]")


def piece_mass(value, path):
    """A guide piece's mass [kg]: a number in [0, MAX_PIECE_MASS]."""
    if not (is_number(value) and value >= 0):  # NaN compares false
        raise ConfigError(path, f"must be a number >= 0, got {fmt(value)}")
    if not value <= MAX_PIECE_MASS:  # inf and an int too large for a float too
        raise ConfigError(path, f"must be <= {MAX_PIECE_MASS:g} [kg] (a tonne per piece), got "
                                f"{fmt(value)}")
    return float(value)


def flag(value, path):
    """true or false (a YAML boolean, not 1/0 or text)."""
    if not isinstance(value, (bool, np.bool_)):
        raise ConfigError(path, f"must be true or false, got {fmt(value)}")
    return bool(value)


def pieces(value, path):
    integral = isinstance(value, numbers.Integral) and not isinstance(value, (bool, np.bool_))
    if not integral or value < 3:
        shown = repr(value) if isinstance(value, float) else fmt(value)  # 25.0, not 25
        raise ConfigError(path, f"must be an integer >= 3, got {shown}")
    if value > MAX_PIECES:
        shown = str(value) if value < 10**15 else f"an integer of {len(str(value))} digits"
        raise ConfigError(path, f"must be <= {MAX_PIECES}, got {shown}")
    return int(value)


def choice(*options: str):
    def parse(value, path):
        if not isinstance(value, str) or value not in options:
            raise ConfigError(path, f"must be one of {', '.join(options)}, got {fmt(value)}")
        return value

    return parse


def _numbers(count: int, what: str, value, path) -> list[float]:
    if isinstance(value, (tuple, np.ndarray)) and np.ndim(value) == 1:
        value = list(value)  # built in code; the YAML reader only ever gives lists
    if not (isinstance(value, list) and len(value) == count and all(map(is_number, value))):
        raise ConfigError(path, f"must be a list of {what}, got {fmt(value)}")
    xs = [_finite(v) for v in value]
    if None in xs:
        raise ConfigError(path, f"must be a list of finite numbers, got {fmt(value)}")
    return xs


def vector(nonzero: bool):
    def parse(value, path):
        v = np.array(_numbers(3, "3 numbers", value, path))
        if nonzero and np.max(np.abs(v)) < _TINY:
            raise ConfigError(path, f"must be a non-zero vector, got {fmt(value)}")
        return v

    return parse


direction = vector(nonzero=True)
position = vector(nonzero=False)


def optional(parse):
    """``null`` is accepted and means 'not given' (used for limits)."""
    return lambda value, path: None if value is None else parse(value, path)


def axial_limits(value, path):
    lo, hi = _numbers(2, "2 numbers [min, max] [m]", value, path)
    if not lo < hi:
        raise ConfigError(path, f"must have min < max, got {fmt(value)}")
    if not lo <= 0 <= hi:
        raise ConfigError(path, f"must have min <= 0 <= max (straight guide), got {fmt(value)}")
    return (lo, hi)


def check_normal(f, path):
    d, n = f["direction"], f["normal"]
    if np.linalg.norm(np.cross(d, n)) < _PARALLEL * np.linalg.norm(d) * np.linalg.norm(n):
        raise ConfigError(join(path, "normal"), "must not be parallel to direction")


# ----------------------------------------------------------------------------- grid axes


def step_count(start: float, stop: float, step: float) -> int:
    """Number of values of the inclusive range ``start:stop:step`` (a last step short of
    ``stop`` by more than 1e-9 of a step is left out)."""
    n = (stop - start) / step
    k = round(n)
    return (k if abs(n - k) <= 1e-9 else math.floor(n)) + 1


def axis_problem(start: float, stop: float, step: float) -> tuple[str, str] | None:
    """``(part, message)`` for the first thing wrong with a grid axis, or None."""
    if stop < start:
        return "stop", f"must be >= start ({fmt(start)}), got {fmt(stop)}"
    if not step > 0:
        return "step", f"must be > 0, got {fmt(step)}"
    span = stop - start
    if not math.isfinite(span / step) or span / step > 1000 * MAX_GRID_VALUES:
        # far too many to count exactly (1e300 values is not worth printing in full)
        return "step", (f"gives about {span / step:.3g} values, more than the maximum "
                        f"{MAX_GRID_VALUES}" if math.isfinite(span / step) else
                        f"gives more than the maximum {MAX_GRID_VALUES} values")
    if span > 0 and span / step < 1 - 1e-9:
        return "step", f"larger than the range stop-start ({fmt(span)}), got {fmt(step)}"
    count = step_count(start, stop, step)
    if count > MAX_GRID_VALUES:
        return "step", f"gives {count} values, more than the maximum {MAX_GRID_VALUES}"
    return None
