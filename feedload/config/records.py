"""The records of a config, each refusing invalid values when it is built.

Each record lists its fields' rules (``RULES``, from :mod:`feedload.config.rules`), which of
them a config may leave out (``OPTIONAL``) and a check of its fields together (``CHECK``).
Its constructor applies them, and the YAML reader applies the very same ones, so
``Chain(linear_density=-1, ...)`` is refused with the line a file with that value gets:
``chain.linear_density: must be > 0, got -1``. A record built on its own names its fields
from its usual place (``chain``, ``guides.upper``; ``stiffness``, ``pose`` for the parts a
guide holds); read from a file or through :meth:`Config.from_dict` or
:meth:`Config.with_values`, from its full dotted path.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from feedload.config import rules as r
from feedload.config.rules import ConfigError, check_fields, fmt, join, place, record
from feedload.loads import STANDARD_GRAVITY


def _unit(v, what: str) -> np.ndarray:
    v = np.asarray(v, dtype=float).reshape(3)
    largest = float(np.max(np.abs(v)))
    if not (np.isfinite(largest) and largest >= r._TINY):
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

    ``given`` holds ``direction`` and ``normal`` as they were given: the config's text
    (:meth:`Config.to_dict`) writes those, so that reading it back gives the same text
    (normalising twice moves the last bits).
    """

    position: np.ndarray
    direction: np.ndarray
    normal: np.ndarray

    RULES: ClassVar = {"position": r.position, "direction": r.direction, "normal": r.direction}
    OPTIONAL: ClassVar = ()
    CHECK: ClassVar = staticmethod(r.check_normal)

    def __post_init__(self):
        check_fields(self, place("pose"))
        given = {"direction": self.direction.tolist(), "normal": self.normal.tolist()}
        z = _unit(self.direction, "direction")
        x = _unit(self.normal, "normal")
        x = x - np.dot(x, z) * z
        object.__setattr__(self, "given", given)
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
    """A rotation axis: ``point`` [m] on it and unit ``direction`` [-] (normalised;
    ``given`` holds it as given, as for :class:`Pose`)."""

    point: np.ndarray
    direction: np.ndarray

    RULES: ClassVar = {"point": r.position, "direction": r.direction}
    OPTIONAL: ClassVar = ()

    def __post_init__(self):
        check_fields(self, place("axis"))
        object.__setattr__(self, "given", {"direction": self.direction.tolist()})
        object.__setattr__(self, "point", _frozen_array(self.point))
        object.__setattr__(self, "direction", _frozen_array(_unit(self.direction, "direction")))


@dataclass(frozen=True)
class Stiffness:
    """Joint stiffnesses: bending ``bend_x``, ``bend_y`` and ``twist`` [N m/rad], ``axial`` [N/m]."""

    bend_x: float
    bend_y: float
    twist: float
    axial: float

    RULES: ClassVar = dict.fromkeys(("bend_x", "bend_y", "twist", "axial"), r.positive)
    OPTIONAL: ClassVar = ()

    def __post_init__(self):
        check_fields(self, place("stiffness"))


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

    RULES: ClassVar = {"bend_x": r.optional(r.angle_limit), "bend_y": r.optional(r.angle_limit),
                       "twist": r.optional(r.angle_limit), "axial": r.optional(r.axial_limits)}
    OPTIONAL: ClassVar = ("bend_x", "bend_y", "twist", "axial")

    def __post_init__(self):
        check_fields(self, place("limits"))


@dataclass(frozen=True)
class Guide:
    """One flexible guide of ``pieces`` rigid pieces ``piece_length`` [m] apart.

    ``start`` is the pose of the first piece; ``end`` the pose of the last one at angle 0,
    which turns with the ``moves_with`` axis (``'train'`` or ``'elevation'``).
    ``min_bend_radius`` [m] is the tightest bend the links and rounds take (None: not
    checked); it does not enter the solve, only the bend check of the results. ``name``
    is ``'lower'`` or ``'upper'``, its key in :attr:`Config.guides`.

    ``mass_per_piece`` [kg] is the mass of one guide piece (default 0: massless), and with
    ``carries_belt_weight`` each interior piece also carries the belt lying in it,
    ``chain.linear_density * piece_length`` [kg] (default False). Only the interior
    pieces B_1 ... B_{n-2} load the guide: the held end pieces' weight goes to their
    fittings (:func:`feedload.mount.piece_weight`).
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
    mass_per_piece: float = 0.0
    carries_belt_weight: bool = False

    RULES: ClassVar = {
        "moves_with": r.choice("train", "elevation"),
        "pieces": r.pieces,
        "piece_length": r.positive,
        "stiffness": record(Stiffness),
        "start": record(Pose),
        "end": record(Pose),
        "limits": r.optional(record(Limits)),
        "min_bend_radius": r.optional(r.bend_radius),
        "mass_per_piece": r.piece_mass,
        "carries_belt_weight": r.flag,
    }
    OPTIONAL: ClassVar = ("limits", "min_bend_radius", "mass_per_piece", "carries_belt_weight")

    def __post_init__(self):
        if self.name not in ("lower", "upper"):
            raise ConfigError("guides", f"a guide's name must be lower or upper, got "
                                        f"{fmt(self.name)}")
        check_fields(self, place(f"guides.{self.name}"))


@dataclass(frozen=True)
class Chain:
    """The belt: ``linear_density`` [kg/m], ``speed`` [m/s], ``friction`` factor [-] and
    ``fixed_guide_force`` [N] (friction in the fixed guide's bends, default 0)."""

    linear_density: float
    speed: float
    friction: float
    fixed_guide_force: float = 0.0

    RULES: ClassVar = {"linear_density": r.positive, "speed": r.positive,
                       "friction": r.non_negative, "fixed_guide_force": r.non_negative}
    OPTIONAL: ClassVar = ("fixed_guide_force",)

    def __post_init__(self):
        check_fields(self, place("chain"))


@dataclass(frozen=True)
class Mount:
    """The gun mount's ``train_axis`` (ship frame) and ``elevation_axis`` (turret frame)."""

    train_axis: Axis
    elevation_axis: Axis

    RULES: ClassVar = {"train_axis": record(Axis), "elevation_axis": record(Axis)}
    OPTIONAL: ClassVar = ()

    def __post_init__(self):
        check_fields(self, place("mount"))


def _check_grid_axis(f, path):
    problem = r.axis_problem(f["start"], f["stop"], f["step"])
    if problem:
        raise ConfigError(join(path, problem[0]), problem[1])


@dataclass(frozen=True)
class GridAxis:
    """An inclusive range of angles ``start``, ``stop``, ``step`` [deg].

    When ``(stop - start) / step`` is not an integer (within 1e-9), the values stop at the
    last one below ``stop``. ``start == stop`` gives a single value. Built on its own, its
    errors name ``GridAxis.<part>``. It is what the config's ``grid.train`` /
    ``grid.elevation`` hold and what ``run_sweep``'s ``train=`` and ``elevation=`` take
    (also as a ``(start, stop, step)`` tuple or ``'START:STOP:STEP'`` text,
    :func:`feedload.arguments.grid_axis`); exported as ``feedload.GridAxis``.
    """

    start: float
    stop: float
    step: float

    RULES: ClassVar = dict.fromkeys(("start", "stop", "step"), r.any_number)
    OPTIONAL: ClassVar = ()
    CHECK: ClassVar = staticmethod(_check_grid_axis)

    def __post_init__(self):
        check_fields(self, place("GridAxis"))

    @property
    def count(self) -> int:
        """Number of values [-]."""
        return r.step_count(self.start, self.stop, self.step)

    def values(self) -> np.ndarray:
        """The angles [deg], ``start + step * arange(count)`` rounded to 10 decimals."""
        return np.round(self.start + self.step * np.arange(self.count), 10)


@dataclass(frozen=True)
class Grid:
    """The attitude grid: ``train`` and ``elevation`` axes [deg]."""

    train: GridAxis
    elevation: GridAxis

    RULES: ClassVar = {"train": record(GridAxis), "elevation": record(GridAxis)}
    OPTIONAL: ClassVar = ()

    def __post_init__(self):
        check_fields(self, place("grid"))


@dataclass(frozen=True)
class Assembly:
    """The direction in which the guides are fitted: ``train`` and ``elevation`` [deg].

    There each guide is on its lowest minimum; the design envelope starts from it.
    """

    train: float = 0.0
    elevation: float = 0.0

    RULES: ClassVar = dict.fromkeys(("train", "elevation"), r.any_number)
    OPTIONAL: ClassVar = ("train", "elevation")

    def __post_init__(self):
        check_fields(self, place("assembly"))


def ship_gravity(heel_deg: float, trim_deg: float) -> np.ndarray:
    """Gravity in the ship frame [m/s^2] of a ship at ``heel_deg`` and ``trim_deg`` [deg].

    The standard gravity (0, 0, -g), g = 9.80665 m/s^2, turned by the heel h about the
    ship's x axis, then by the trim t about its y axis (right-hand rule, docs/model.md
    section 2): Ry(t) Rx(h) (0, 0, -g) = g (-cos h sin t, sin h, -cos h cos t). A positive
    heel gives gravity a +y part (the ship's +y side is the low one), a positive trim a -x
    part (its -x end is the low one).
    """
    g = -float(STANDARD_GRAVITY[2])  # its magnitude, as written
    h, t = np.radians(heel_deg), np.radians(trim_deg)
    # + 0.0: no negative zeros (heel 0, trim 0 is the default vector to the bit)
    return np.array([-g * np.cos(h) * np.sin(t), g * np.sin(h), -g * np.cos(h) * np.cos(t)]) \
        + 0.0


class ShipGravity(np.ndarray):
    """A config's gravity that its ``ship`` gave, not given itself (a plain ndarray
    otherwise). ``dataclasses.replace`` passes a config's gravity on to the new one, which
    then takes its own ship's instead of counting it as given beside the ship."""


@dataclass(frozen=True)
class Ship:
    """The ship's attitude, which turns gravity (:func:`ship_gravity`): ``heel`` about the
    ship's x axis, then ``trim`` about its y axis [deg], each in [-90, 90], default 0."""

    heel: float = 0.0
    trim: float = 0.0

    RULES: ClassVar = dict.fromkeys(("heel", "trim"), r.tilt)
    OPTIONAL: ClassVar = ("heel", "trim")

    def __post_init__(self):
        check_fields(self, place("ship"))

    @property
    def gravity(self) -> np.ndarray:
        """Gravity in the ship frame [m/s^2] (:func:`ship_gravity`)."""
        return ship_gravity(self.heel, self.trim)


def _both_given(path) -> ConfigError:
    return ConfigError(f"{join(path, 'ship')}, {join(path, 'gravity')}",
                       "give one of them, not both (ship: the standard gravity 9.80665 m/s^2 "
                       "turned by its heel and trim; gravity: the vector itself)")


def _guide(name):
    """Rule for ``guides.<name>``: a Guide of that name, or a mapping read as one."""
    read = record(Guide, name=name)

    def rule(value, path):
        if isinstance(value, Guide) and value.name != name:
            raise ConfigError(path, f"must be the guide named {name}, got the one named "
                                    f"{fmt(value.name)}")
        return read(value, path)

    return rule


def _guides(value, path):
    return r.fields(value, path, {"lower": _guide("lower"), "upper": _guide("upper")})


def _check_assembly(f, path) -> None:
    """The assembly direction lies within the grid's range on both axes."""
    assembly = f.get("assembly")
    if assembly is None:
        return
    for axis in ("train", "elevation"):
        value = getattr(assembly, axis)
        grid = getattr(f["grid"], axis)
        if not grid.start <= value <= grid.stop:
            raise ConfigError(join(path, f"assembly.{axis}"),
                              f"must be within the grid's {axis} range {fmt(grid.start)}.."
                              f"{fmt(grid.stop)} [deg], got {fmt(value)}")


#: the axis each guide must move with for the capstan load model: the belt runs from the
#: ship (lower guide, turning with train) into the turret (upper guide, turning with elevation)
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


@dataclass(frozen=True, eq=False)
class Config:
    """A validated configuration (compared by identity; compare :attr:`canonical_text`
    for equal values).

    ``guides`` has exactly the keys ``'lower'`` and ``'upper'``; ``load_model`` is
    ``'paper'`` (default) or ``'capstan'``; ``gravity`` [m/s^2] is in the ship frame, default
    ``[0, 0, -9.80665]``, or, with ``ship`` (a :class:`Ship`; None: not given), the standard
    gravity turned by the ship's heel and trim: every consumer reads ``gravity``, and
    ``ship`` is kept for the config's text and its changes by path. Giving both is refused.
    ``assembly`` is the direction the guides are fitted at, default
    train 0, elevation 0 [deg]. ``source_text`` is the YAML as read and ``source_path`` where
    it came from: provenance only. What a run stores and hashes is :attr:`canonical_text`,
    written from the values, so a config changed in code (:meth:`with_values`,
    ``dataclasses.replace``) never carries a stale text.

    Built in code, with :meth:`from_dict` or the records themselves, it is checked as a
    file is: an invalid value raises :class:`ConfigError` with the same line.
    """

    chain: Chain
    mount: Mount
    guides: dict[str, Guide]
    grid: Grid
    load_model: str = "paper"
    gravity: np.ndarray | None = None
    assembly: Assembly = field(default_factory=Assembly)
    source_text: str = ""
    source_path: str | None = None
    ship: Ship | None = None

    RULES: ClassVar = {
        "chain": record(Chain),
        "mount": record(Mount),
        "guides": _guides,
        "grid": record(Grid),
        "load_model": r.choice("paper", "capstan"),
        "gravity": r.optional(r.position),
        "ship": r.optional(record(Ship)),
        "assembly": record(Assembly),
    }
    OPTIONAL: ClassVar = ("load_model", "gravity", "ship", "assembly")

    def __post_init__(self):
        path = place("")
        from_ship = isinstance(self.gravity, ShipGravity)  # replace() passing it on
        check_fields(self, path)
        _check_assembly({"assembly": self.assembly, "grid": self.grid}, path)
        gravity = None if from_ship else self.gravity
        if self.ship is not None:
            if gravity is not None:
                raise _both_given(path)
            gravity = _frozen_array(self.ship.gravity).view(ShipGravity)
        elif gravity is None:
            gravity = STANDARD_GRAVITY
        object.__setattr__(self, "gravity", gravity if isinstance(gravity, ShipGravity)
                           else _frozen_array(gravity))
        check_load_model(self)

    # the mapping and text views live in feedload.config.mapping (imported on use: it
    # reads YAML, which a record does not need)

    @classmethod
    def from_dict(cls, data, source_path: str | None = None) -> Config:
        """The config of the plain-data mapping ``data`` (the YAML file's schema).

        Raises
        ------
        ConfigError
            For the first problem, with the line a file holding ``data`` would get.
        """
        from feedload.config.mapping import config_from_dict
        return config_from_dict(data, source_path=source_path)

    def to_dict(self) -> dict:
        """The values as plain data (the YAML schema, every field given, vectors as lists);
        ``Config.from_dict(config.to_dict())`` gives the same values."""
        from feedload.config.mapping import config_to_dict
        return config_to_dict(self)

    def with_values(self, changes: dict) -> Config:
        """A new config with the fields at dotted paths changed, checked again.

        ``changes`` maps paths such as ``'chain.speed'``, ``'guides.upper.stiffness.twist'``
        or ``'gravity.2'`` (a vector's component) to values.

        Raises
        ------
        ConfigError
            Naming the path that does not exist (and the fields there are), or as
            :meth:`from_dict` for a value that is not allowed.
        """
        from feedload.config.mapping import with_values
        return with_values(self, changes)

    @property
    def canonical_text(self) -> str:
        """The values as YAML, fields in schema order and floats as Python's ``repr``: what
        a run stores as its config and hashes into its run id (equal values, equal text)."""
        from feedload.config.mapping import canonical_text
        return canonical_text(self)

    @property
    def sha256(self) -> str:
        """SHA-256 [hex] of :attr:`canonical_text` (UTF-8)."""
        import hashlib
        return hashlib.sha256(self.canonical_text.encode("utf-8")).hexdigest()


#: the fields a config may leave out, by path ('*': either guide), each with what stands in
#: for it: its record's default, or {} for a section (whose fields then take theirs)
OPTIONAL_FIELDS = {
    ("chain", "fixed_guide_force"): Chain.fixed_guide_force,
    ("load_model",): Config.load_model, ("gravity",): list(STANDARD_GRAVITY),
    ("ship",): {}, **{("ship", f.name): f.default for f in dataclasses.fields(Ship)},
    ("assembly",): {}, **{("assembly", f.name): f.default for f in dataclasses.fields(Assembly)},
    ("guides", "*", "limits"): {},
    ("guides", "*", "min_bend_radius"): Guide.min_bend_radius,
    **{("guides", "*", "limits", f.name): f.default for f in dataclasses.fields(Limits)},
    ("guides", "*", "mass_per_piece"): Guide.mass_per_piece,
    ("guides", "*", "carries_belt_weight"): Guide.carries_belt_weight,
}

#: the optional fields that a config's canonical text leaves out while they hold their
#: default (``to_dict`` gives them): a config that does not use them keeps the text, and so
#: the run ids, it had before they existed
TEXT_LEAVES_OUT = {path: OPTIONAL_FIELDS[path] for path in (
    ("guides", "*", "mass_per_piece"), ("guides", "*", "carries_belt_weight"))}

#: fields of which a config gives at most one (each turns into the other): a change of one
#: by path drops the other while it holds its default (:func:`feedload.config.mapping.make_room`)
EXCLUSIVE = {"ship": "gravity", "gravity": "ship"}
