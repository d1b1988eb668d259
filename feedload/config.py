"""Reading and validating a feedload mount configuration (YAML).

The schema is documented by the packaged example (:func:`example_config_path`). Every
problem is reported as a :class:`ConfigError` naming the dotted path of the offending
field; the first problem in document order is the one reported.

Two YAML details differ from plain PyYAML: duplicate keys are rejected (PyYAML would
silently keep the last one), and exponent floats without a dot such as ``5e5`` are read as
numbers (YAML 1.2 behaviour) instead of strings (:mod:`feedload.strict_yaml`). A file over
:data:`MAX_CONFIG_BYTES` is refused before it is read.
"""

from __future__ import annotations

import dataclasses
import math
import os
import pathlib
from dataclasses import dataclass, field

import numpy as np
import yaml

from feedload.loads import STANDARD_GRAVITY
from feedload.strict_yaml import MAX_DEPTH, StrictLoader, depth_problem

MAX_GRID_VALUES = 100_000  # largest number of values on one grid axis

_TINY = 1e-12  # norm below which a direction vector counts as zero
MAX_PIECES = 10_000  # far past any guide; keeps a typo from asking for 1e9-piece arrays
_PARALLEL = 1e-6  # |sin(angle)| below which normal and direction count as parallel


class ConfigError(ValueError):
    """A one-line, user-facing configuration error.

    ``field`` is the dotted path of the offending field (the option name for
    :func:`parse_range`, ``''`` for whole-file problems); ``message`` says what is allowed
    and what was given. ``str(err)`` is ``f"{field}: {message}"``, e.g.
    ``'guides.upper.stiffness.twist: must be > 0, got -3'``, or just ``message`` if
    ``field`` is ``''``.
    """

    def __init__(self, field: str, message: str):
        super().__init__(field, message)  # args kept so the error pickles (joblib workers)
        self.field = field
        self.message = message

    def __str__(self) -> str:
        return f"{self.field}: {self.message}" if self.field else self.message


# ----------------------------------------------------------------------------- data model


def _unit(v, what: str) -> np.ndarray:
    v = np.asarray(v, dtype=float).reshape(3)
    largest = float(np.max(np.abs(v)))
    if not (np.isfinite(largest) and largest >= _TINY):
        raise ValueError(f"{what} must be a non-zero finite vector, got {v.tolist()}")
    v = v / largest  # scale first: the norm of components ~1e200 would overflow
    return v / float(np.linalg.norm(v))


def _frozen_array(v) -> np.ndarray:
    a = np.array(v, dtype=float).reshape(3)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class Pose:
    """Pose of a guide piece (compared by identity).

    Attributes
    ----------
    position : numpy.ndarray, shape (3,)
        Piece centre [m].
    direction : numpy.ndarray, shape (3,)
        Belt travel direction, the piece z axis [-]; normalised on construction.
    normal : numpy.ndarray, shape (3,)
        Piece x axis [-]; made unit and orthogonal to ``direction`` (Gram-Schmidt).
    """

    position: np.ndarray
    direction: np.ndarray
    normal: np.ndarray

    def __post_init__(self):
        z = _unit(self.direction, "direction")
        x = _unit(self.normal, "normal")
        x = x - np.dot(x, z) * z
        if np.linalg.norm(x) < _PARALLEL:
            raise ValueError("normal must not be parallel to direction")
        object.__setattr__(self, "position", _frozen_array(self.position))
        object.__setattr__(self, "direction", _frozen_array(z))
        object.__setattr__(self, "normal", _frozen_array(_unit(x, "normal")))

    @property
    def frame(self) -> np.ndarray:
        """Rotation matrix [-] whose columns are the piece axes x = normal, y = z x x, z."""
        z, x = self.direction, self.normal
        return np.column_stack([x, np.cross(z, x), z])


@dataclass(frozen=True, eq=False)
class Axis:
    """A rotation axis: ``point`` [m] on it and unit ``direction`` [-] (normalised)."""

    point: np.ndarray
    direction: np.ndarray

    def __post_init__(self):
        object.__setattr__(self, "point", _frozen_array(self.point))
        object.__setattr__(self, "direction", _frozen_array(_unit(self.direction, "direction")))


@dataclass(frozen=True)
class Stiffness:
    """Joint stiffnesses: bending ``bend_x``, ``bend_y`` and ``twist`` [N m/rad], ``axial`` [N/m]."""

    bend_x: float
    bend_y: float
    twist: float
    axial: float


@dataclass(frozen=True)
class Limits:
    """Joint limits; ``None`` means unlimited.

    Attributes
    ----------
    bend_x, bend_y, twist : float or None
        Symmetric bound on the joint angle, ``|angle| <= limit`` [deg], in (0, 180].
    axial : tuple of float or None
        ``(min, max)`` axial slide [m], with ``min <= 0 <= max`` and ``min < max``.
    """

    bend_x: float | None = None
    bend_y: float | None = None
    twist: float | None = None
    axial: tuple[float, float] | None = None


@dataclass(frozen=True)
class Guide:
    """One flexible guide of ``pieces`` rigid pieces ``piece_length`` [m] apart.

    ``start`` is the pose of the first piece; ``end`` the pose of the last one at angle 0,
    which turns with the ``moves_with`` axis (``'train'`` or ``'elevation'``).
    ``min_bend_radius`` [m] is the tightest bend the links and rounds take (None: not
    checked); it does not enter the solve, only the bend check of the results.
    """

    name: str
    moves_with: str
    pieces: int
    piece_length: float
    stiffness: Stiffness
    start: Pose
    end: Pose
    limits: Limits | None = None
    min_bend_radius: float | None = None


@dataclass(frozen=True)
class Chain:
    """The belt: ``linear_density`` [kg/m], ``speed`` [m/s], ``friction`` factor [-] and
    ``fixed_guide_force`` [N] (friction in the fixed guide's bends, default 0)."""

    linear_density: float
    speed: float
    friction: float
    fixed_guide_force: float = 0.0


@dataclass(frozen=True)
class Mount:
    """The gun mount's ``train_axis`` (ship frame) and ``elevation_axis`` (turret frame)."""

    train_axis: Axis
    elevation_axis: Axis


def step_count(start: float, stop: float, step: float) -> int:
    """Number of values of the inclusive range ``start:stop:step`` (a last step short of
    ``stop`` by more than 1e-9 of a step is left out)."""
    n = (stop - start) / step
    k = round(n)
    return (k if abs(n - k) <= 1e-9 else math.floor(n)) + 1


def _axis_problem(start: float, stop: float, step: float) -> tuple[str, str] | None:
    """``(part, message)`` for the first thing wrong with a grid axis, or None."""
    if stop < start:
        return "stop", f"must be >= start ({_fmt(start)}), got {_fmt(stop)}"
    if not step > 0:
        return "step", f"must be > 0, got {_fmt(step)}"
    span = stop - start
    if not math.isfinite(span / step) or span / step > 1000 * MAX_GRID_VALUES:
        # far too many to count exactly (1e300 values is not worth printing in full)
        return "step", (f"gives about {span / step:.3g} values, more than the maximum "
                        f"{MAX_GRID_VALUES}" if math.isfinite(span / step) else
                        f"gives more than the maximum {MAX_GRID_VALUES} values")
    if span > 0 and span / step < 1 - 1e-9:
        return "step", f"larger than the range stop-start ({_fmt(span)}), got {_fmt(step)}"
    count = step_count(start, stop, step)
    if count > MAX_GRID_VALUES:
        return "step", f"gives {count} values, more than the maximum {MAX_GRID_VALUES}"
    return None


@dataclass(frozen=True)
class GridAxis:
    """An inclusive range of angles ``start``, ``stop``, ``step`` [deg] (``feedload.GridAxis``).

    When ``(stop - start) / step`` is not an integer (within 1e-9), the values stop at the
    last one below ``stop``. ``start == stop`` gives a single value. It is what the
    config's ``grid.train`` / ``grid.elevation`` hold and what ``run_sweep``'s ``train=``
    and ``elevation=`` take (also as a ``(start, stop, step)`` tuple or ``'START:STOP:STEP'``
    text, :func:`feedload.arguments.grid_axis`).

    Raises
    ------
    feedload.errors.ArgumentError  (a ValueError) a part that is no finite number,
        ``stop < start``, ``step <= 0`` or larger than the range, more than
        :data:`MAX_GRID_VALUES` values
    """

    start: float
    stop: float
    step: float

    def __post_init__(self):
        # an ArgumentError (a FeedloadError and a ValueError) naming the part: a GridAxis
        # is what run_sweep's train= and elevation= take (feedload.arguments.grid_axis)
        import numbers

        from feedload.errors import ArgumentError
        for name in ("start", "stop", "step"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, numbers.Real) \
                    or not math.isfinite(value):
                raise ArgumentError(f"GridAxis {name}", f"must be a finite number [deg], got "
                                    f"{value!r}")
            object.__setattr__(self, name, float(value))
        problem = _axis_problem(self.start, self.stop, self.step)
        if problem:
            raise ArgumentError(f"GridAxis {problem[0]}", problem[1])

    @property
    def count(self) -> int:
        """Number of values [-]."""
        return step_count(self.start, self.stop, self.step)

    def values(self) -> np.ndarray:
        """The angles [deg], ``start + step * arange(count)`` rounded to 10 decimals."""
        return np.round(self.start + self.step * np.arange(self.count), 10)


@dataclass(frozen=True)
class Grid:
    """The attitude grid: ``train`` and ``elevation`` axes [deg]."""

    train: GridAxis
    elevation: GridAxis


@dataclass(frozen=True)
class Assembly:
    """The direction in which the guides are fitted: ``train`` and ``elevation`` [deg].

    There each guide is on its lowest minimum; the design envelope starts from it.
    """

    train: float = 0.0
    elevation: float = 0.0


def _default_gravity() -> np.ndarray:
    return _frozen_array(STANDARD_GRAVITY)


@dataclass(frozen=True, eq=False)
class Config:
    """A validated configuration (compared by identity).

    ``guides`` has exactly the keys ``'lower'`` and ``'upper'``; ``load_model`` is
    ``'paper'`` (default) or ``'capstan'``; ``gravity`` [m/s^2] is in the ship frame, default
    ``[0, 0, -9.80665]``; ``assembly`` is the direction the guides are fitted at, default
    train 0, elevation 0 [deg]; ``source_text`` is the YAML as read and ``source_path`` where it
    came from (for result metadata).
    """

    chain: Chain
    mount: Mount
    guides: dict[str, Guide]
    grid: Grid
    load_model: str = "paper"
    gravity: np.ndarray = field(default_factory=_default_gravity)
    assembly: Assembly = field(default_factory=Assembly)
    source_text: str = ""
    source_path: str | None = None

    def __post_init__(self):
        object.__setattr__(self, "gravity", _frozen_array(self.gravity))


#: the fields a config may leave out, by path ('*': either guide), each with what stands in
#: for it: its record's default, or {} for a section (whose fields then take theirs)
OPTIONAL_FIELDS = {
    ("chain", "fixed_guide_force"): Chain.fixed_guide_force,
    ("load_model",): Config.load_model, ("gravity",): list(STANDARD_GRAVITY),
    ("assembly",): {}, **{("assembly", f.name): f.default for f in dataclasses.fields(Assembly)},
    ("guides", "*", "limits"): {},
    ("guides", "*", "min_bend_radius"): Guide.min_bend_radius,
    **{("guides", "*", "limits", f.name): f.default for f in dataclasses.fields(Limits)},
}


# ----------------------------------------------------------------------------- YAML loading


#: largest config [bytes, or characters of text]: a config is a few kB, and PyYAML takes
#: minutes over 100 MB
MAX_CONFIG_BYTES = 1 << 20


def _too_large(what: str, size: str) -> ConfigError:
    return ConfigError("", f"{what}: it is {size}, over the 1 MiB limit for a config file")


def load_yaml(text: str):
    """The YAML document ``text`` as Python data, read with the config's rules.

    Raises
    ------
    ConfigError
        With field ``''``: longer than :data:`MAX_CONFIG_BYTES`, invalid YAML, or nested
        deeper than :data:`MAX_DEPTH`.
    """
    if len(text) > MAX_CONFIG_BYTES:
        raise _too_large("cannot read the config", f"{len(text)} characters long")
    try:
        data = yaml.load(text, Loader=StrictLoader)  # a SafeLoader subclass
    except RecursionError:
        # PyYAML composes recursively: far past MAX_DEPTH it runs out of stack
        raise ConfigError("", f"invalid YAML: nested more than {MAX_DEPTH} levels deep (a "
                              "config needs 5)") from None
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = f" (line {mark.line + 1}, column {mark.column + 1})" if mark else ""
        raise ConfigError("", f"invalid YAML: {exc.problem or exc.context}{where}") from None
    except yaml.YAMLError as exc:
        raise ConfigError("", f"invalid YAML: {str(exc).splitlines()[0]}") from None
    problem = depth_problem(data)
    if problem:
        raise ConfigError("", problem)
    return data


# ----------------------------------------------------------------------------- validation


def _fmt(value) -> str:
    """Short one-line rendering of a value for messages."""
    if isinstance(value, float):
        text = f"{value:.12g}"
    elif value is None:
        text = "null"
    elif isinstance(value, list):
        text = "[" + ", ".join(_fmt(v) for v in value) + "]"
    else:
        text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _join(path: str, key) -> str:
    return f"{path}.{key}" if path else str(key)


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _finite(value) -> float | None:
    try:
        x = float(value)
    except OverflowError:
        return None
    return x if math.isfinite(x) else None


def _fields(node, path: str, spec: dict, optional=()) -> dict:
    """Parse mapping ``node`` with ``spec`` = {key: parser}; absent optional keys are left out."""
    if not isinstance(node, dict):
        raise ConfigError(path, f"must be a mapping, got {_fmt(node)}")
    out = {}
    for key, value in node.items():
        if key not in spec:
            raise ConfigError(_join(path, key), f"unknown key; allowed: {', '.join(sorted(spec))}")
        out[key] = spec[key](value, _join(path, key))
    for key in spec:
        if key not in out and key not in optional:
            raise ConfigError(_join(path, key), "required field is missing")
    return out


def _section(cls, spec: dict, optional=(), check=None, **fixed):
    """Parser building ``cls(**fixed, **fields)``; ``check(fields, path)`` may raise."""

    def parse(node, path):
        f = _fields(node, path, spec, optional)
        if check is not None:
            check(f, path)
        return cls(**fixed, **f)

    return parse


def _number(check=None, rule: str = ""):
    def parse(value, path):
        if not _is_number(value):
            raise ConfigError(path, f"must be a number, got {_fmt(value)}")
        if _finite(value) is None:
            raise ConfigError(path, f"must be finite, got {_fmt(value)}")
        if check is not None and not check(float(value)):
            raise ConfigError(path, f"{rule}, got {_fmt(value)}")
        return float(value)

    return parse


_any_number = _number()
_positive = _number(lambda x: x > 0, "must be > 0")
_non_negative = _number(lambda x: x >= 0, "must be >= 0")
_angle_limit = _number(lambda x: 0 < x <= 180, "must be > 0 and <= 180 [deg]")
_bend_radius = _number(lambda x: x > 0, "must be a radius > 0 [m] (leave it out for no bend "
                                         "check)")


def _pieces(value, path):
    if not isinstance(value, int) or isinstance(value, bool) or value < 3:
        shown = repr(value) if isinstance(value, float) else _fmt(value)  # 25.0, not 25
        raise ConfigError(path, f"must be an integer >= 3, got {shown}")
    if value > MAX_PIECES:
        shown = str(value) if value < 10**15 else f"an integer of {len(str(value))} digits"
        raise ConfigError(path, f"must be <= {MAX_PIECES}, got {shown}")
    return value


def _choice(*options: str):
    def parse(value, path):
        if not isinstance(value, str) or value not in options:
            raise ConfigError(path, f"must be one of {', '.join(options)}, got {_fmt(value)}")
        return value

    return parse


def _numbers(count: int, what: str, value, path) -> list[float]:
    if not (isinstance(value, list) and len(value) == count and all(map(_is_number, value))):
        raise ConfigError(path, f"must be a list of {what}, got {_fmt(value)}")
    xs = [_finite(v) for v in value]
    if None in xs:
        raise ConfigError(path, f"must be a list of finite numbers, got {_fmt(value)}")
    return xs


def _vector(nonzero: bool):
    def parse(value, path):
        v = np.array(_numbers(3, "3 numbers", value, path))
        if nonzero and np.max(np.abs(v)) < _TINY:
            raise ConfigError(path, f"must be a non-zero vector, got {_fmt(value)}")
        return v

    return parse


def _optional(parse):
    """``null`` is accepted and means 'not given' (used for limits)."""
    return lambda value, path: None if value is None else parse(value, path)


def _axial_limits(value, path):
    lo, hi = _numbers(2, "2 numbers [min, max] [m]", value, path)
    if not lo < hi:
        raise ConfigError(path, f"must have min < max, got {_fmt(value)}")
    if not lo <= 0 <= hi:
        raise ConfigError(path, f"must have min <= 0 <= max (straight guide), got {_fmt(value)}")
    return (lo, hi)


def _check_normal(f, path):
    d, n = f["direction"], f["normal"]
    if np.linalg.norm(np.cross(d, n)) < _PARALLEL * np.linalg.norm(d) * np.linalg.norm(n):
        raise ConfigError(_join(path, "normal"), "must not be parallel to direction")


def _check_grid_axis(f, path):
    problem = _axis_problem(f["start"], f["stop"], f["step"])
    if problem:
        raise ConfigError(_join(path, problem[0]), problem[1])


_direction = _vector(nonzero=True)
_position = _vector(nonzero=False)
_pose = _section(
    Pose,
    {"position": _position, "direction": _direction, "normal": _direction},
    check=_check_normal,
)
_axis = _section(Axis, {"point": _position, "direction": _direction})
_limits = _section(
    Limits,
    {
        "bend_x": _optional(_angle_limit),
        "bend_y": _optional(_angle_limit),
        "twist": _optional(_angle_limit),
        "axial": _optional(_axial_limits),
    },
    optional=("bend_x", "bend_y", "twist", "axial"),
)
_grid_axis = _section(
    GridAxis, dict.fromkeys(("start", "stop", "step"), _any_number), check=_check_grid_axis
)


def _guide(name: str):
    spec = {
        "moves_with": _choice("train", "elevation"),
        "pieces": _pieces,
        "piece_length": _positive,
        "stiffness": _section(
            Stiffness, dict.fromkeys(("bend_x", "bend_y", "twist", "axial"), _positive)
        ),
        "start": _pose,
        "end": _pose,
        "limits": _optional(_limits),
        "min_bend_radius": _optional(_bend_radius),
    }
    return _section(Guide, spec, optional=("limits", "min_bend_radius"), name=name)


_TOP = {
    "chain": _section(
        Chain,
        {
            "linear_density": _positive,
            "speed": _positive,
            "friction": _non_negative,
            "fixed_guide_force": _non_negative,
        },
        optional=("fixed_guide_force",),
    ),
    "mount": _section(Mount, {"train_axis": _axis, "elevation_axis": _axis}),
    "guides": _section(dict, {"lower": _guide("lower"), "upper": _guide("upper")}),
    "grid": _section(Grid, {"train": _grid_axis, "elevation": _grid_axis}),
    "load_model": _choice("paper", "capstan"),
    "gravity": _position,
    "assembly": _section(Assembly, dict.fromkeys(("train", "elevation"), _any_number),
                         optional=("train", "elevation")),
}
_TOP_OPTIONAL = ("load_model", "gravity", "assembly")


def _check_assembly(fields) -> None:
    """The assembly direction lies within the grid's range on both axes."""
    assembly = fields.get("assembly")
    if assembly is None:
        return
    for axis in ("train", "elevation"):
        value = getattr(assembly, axis)
        grid = getattr(fields["grid"], axis)
        if not grid.start <= value <= grid.stop:
            raise ConfigError(f"assembly.{axis}",
                              f"must be within the grid's {axis} range {_fmt(grid.start)}.."
                              f"{_fmt(grid.stop)} [deg], got {_fmt(value)}")


#: the axis each guide must move with for the capstan model: the belt runs from the ship
#: (lower guide, turning with train) into the turret (upper guide, turning with elevation)
CAPSTAN_MOVES_WITH = {"lower": "train", "upper": "elevation"}


def check_load_model(config, model=None) -> None:
    """Check that ``model`` ('paper', 'capstan', 'both'; None: the config's) fits ``config``.

    Raises
    ------
    ConfigError
        Naming ``guides.<name>.moves_with`` when the capstan model is asked for and a guide
        does not move with the axis it needs.
    """
    if (model or config.load_model) not in ("capstan", "both"):
        return
    for name, axis in CAPSTAN_MOVES_WITH.items():
        got = config.guides[name].moves_with
        if got != axis:
            raise ConfigError(f"guides.{name}.moves_with",
                              f"must be {axis} for the capstan load model (the belt runs from "
                              f"the lower guide on train into the upper on elevation), got {got}")


# ----------------------------------------------------------------------------- public API


def parse_config(text: str, source_path: str | None = None) -> Config:
    """Parse and validate a configuration from YAML text.

    Parameters
    ----------
    text : str
        The YAML document.
    source_path : str, optional
        Where the text came from, kept in :attr:`Config.source_path`.

    Raises
    ------
    ConfigError
        For the first problem found, in document order.
    """
    data = load_yaml(text)
    if data is None:
        raise ConfigError("", "the configuration is empty")
    if not isinstance(data, dict):
        raise ConfigError(
            "",
            "the top level must be a mapping with keys chain, mount, guides, "
            f"grid, got {type(data).__name__} {_fmt(data)}",
        )
    fields = _fields(data, "", _TOP, _TOP_OPTIONAL)
    _check_assembly(fields)
    config = Config(**fields, source_text=text, source_path=source_path)
    check_load_model(config)
    return config


def load_config(path) -> Config:
    """Read and validate the configuration file at ``path`` (str or path-like).

    Raises
    ------
    ConfigError
        With field ``''`` if the file cannot be read or is larger than
        :data:`MAX_CONFIG_BYTES` (refused before it is read), else as :func:`parse_config`.
    """
    try:
        with open(path, encoding="utf-8") as file:
            size = os.fstat(file.fileno()).st_size
            # read no more than the limit: a pipe has no size to check first
            text = "" if size > MAX_CONFIG_BYTES else file.read(MAX_CONFIG_BYTES + 1)
    except UnicodeDecodeError:
        raise ConfigError("", f"cannot read config file '{path}': not UTF-8 text") from None
    except OSError as exc:
        reason = exc.strerror or str(exc)
        raise ConfigError("", f"cannot read config file '{path}': {reason}") from None
    if max(size, len(text)) > MAX_CONFIG_BYTES:
        raise _too_large(f"cannot read config file '{path}'",
                         f"{size / 2**20:.1f} MiB ({size} bytes)" if size > MAX_CONFIG_BYTES
                         else "more than 1 MiB")
    return parse_config(text, source_path=str(path))


def example_config_path() -> pathlib.Path:
    """Path of the packaged example configuration ``naval30.yaml``."""
    return pathlib.Path(__file__).parent / "data" / "naval30.yaml"


def parse_range(text: str, option: str) -> GridAxis:
    """Parse a CLI grid override ``'START:STOP:STEP'`` [deg], e.g. ``'-180:180:0.5'``.

    Parameters
    ----------
    text : str
        The option's value.
    option : str
        The option's name (e.g. ``'--train'``), used as the error's field.

    Raises
    ------
    ConfigError
        ``ConfigError(option, ...)`` if malformed, non-finite, ``stop < start``,
        ``step <= 0``, ``step`` larger than the range, or too many values.
    """
    parts = text.split(":")
    try:
        start, stop, step = (float(p) for p in parts)
    except ValueError:
        raise ConfigError(option, f"expected START:STOP:STEP in degrees, got {text!r}") from None
    if not all(map(math.isfinite, (start, stop, step))):
        raise ConfigError(option, f"values must be finite, got {text!r}")
    problem = _axis_problem(start, stop, step)
    if problem:
        raise ConfigError(option, f"{problem[0]} {problem[1]}")
    return GridAxis(start, stop, step)
