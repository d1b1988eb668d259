"""The mount: each guide's problem and angle at a firing direction, and the load on the
feed mechanism (:func:`mount_loads`, docs/model.md sections 5 and 6).

Also the weight of each guide (:func:`piece_weight`, :func:`guide_weight_N`,
:func:`euler_load_N`), and which config fields a guide's shape depends on
(:func:`guides_shaped_by`): the one statement of what needs a new solve.

One firing direction solved (the ``point`` command) is :mod:`feedload.workflows.point`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from feedload import arguments, loads
from feedload.config import check_load_model
from feedload.geometry import axis_rotation
from feedload.solver import GuideProblem, GuideSolution, guide_problem, pieces

GUIDES = ("lower", "upper")
LOAD_MODELS = ("paper", "capstan")


def guide_axis(config, name):
    """The axis a guide's end turns about: train axis (ship frame) or elevation axis (turret)."""
    guide = config.guides[name]
    return config.mount.train_axis if guide.moves_with == "train" else config.mount.elevation_axis


def problems(config, train_deg=0.0) -> dict[str, GuideProblem]:
    """Solver problem of each guide, by name, with its pieces' weights
    (:func:`piece_weight`); ``train_deg`` [deg] turns the upper guide's gravity into the
    turret frame (it matters only when :func:`upper_depends_on_train`)."""
    return {name: guide_problem(config.guides[name], guide_axis(config, name),
                                piece_weight(config, name, train_deg)) for name in GUIDES}


# ----------------------------------------------------------------------------- weight


def piece_mass(config, name) -> float:
    """Mass [kg] one interior piece of a guide puts on it: ``mass_per_piece``, plus the belt
    lying in it, ``chain.linear_density * piece_length``, when it ``carries_belt_weight``."""
    guide = config.guides[name]
    carried = config.chain.linear_density * guide.piece_length \
        if guide.carries_belt_weight else 0.0
    return float(guide.mass_per_piece + carried)


def guide_gravity(config, name, train_deg=0.0) -> np.ndarray:
    """Gravity [m/s^2] (3,) in a guide's frame: the ship's (``config.gravity``) for the
    lower guide, the turret's at train ``train_deg`` [deg] for the upper
    (:func:`turret_gravity`)."""
    if name == "lower":
        return np.array(config.gravity, dtype=float)
    return turret_gravity(config, float(train_deg)).reshape(3)


def piece_weight(config, name, train_deg=0.0) -> np.ndarray:
    """Weight [N] (3,) of each interior piece B_1 ... B_{n-2} of a guide, in its frame:
    :func:`piece_mass` times :func:`guide_gravity` (zero for a massless guide). The held
    end pieces' weight goes to their fittings, not into the guide's shape."""
    return piece_mass(config, name) * guide_gravity(config, name, train_deg)


#: |g x train axis| / |g| at or below which gravity counts as parallel to the train axis:
#: round-off of a normalised axis, far below any heel (1e-10 deg gives 1.7e-12)
PARALLEL_GRAVITY = 1e-12


def upper_depends_on_train(config) -> bool:
    """Whether the upper guide's shape depends on train as well as elevation: it has
    weight, and gravity is not parallel to the train axis, so that the turret turns the
    upper guide's gravity (a heeled or trimmed ship). A massless upper guide never does."""
    g = np.asarray(config.gravity, dtype=float)
    if piece_mass(config, "upper") == 0 or not np.any(g):
        return False
    across = np.cross(g, config.mount.train_axis.direction)
    return bool(np.linalg.norm(across) > PARALLEL_GRAVITY * np.linalg.norm(g))


def check_train_independent_upper(config, what) -> None:
    """Refuse ``what`` (a sweep, a path, a study) of a mount whose upper guide changes shape
    with train (:func:`upper_depends_on_train`), with a ConfigError naming the fields.

    Such a guide must be solved once per train angle (N x M shapes); feedload does that for
    single directions (``feedload point``, which solves the upper guide at the direction's
    own train) and not yet over a grid or along a path, where giving the N + M answer
    would be silently wrong.
    """
    if not upper_depends_on_train(config):
        return
    from feedload.config import ConfigError
    tilt = "ship" if config.ship is not None else "gravity"
    raise ConfigError(f"{tilt}, guides.upper.mass_per_piece",
                      f"the upper guide has weight and gravity is not along the train axis, "
                      f"so its shape depends on train as well as elevation; {what} would "
                      "need it solved once per train angle (N x M shapes), which feedload "
                      "does only for single directions so far (feedload point): level the "
                      f"ship or make the upper guide massless for {what}")


def guide_weight_N(config, name) -> float:
    """Total weight [N] of a guide's interior pieces: (n - 2) :func:`piece_mass` |g|."""
    pieces_ = config.guides[name].pieces
    return float((pieces_ - 2) * piece_mass(config, name)
                 * np.linalg.norm(np.asarray(config.gravity, dtype=float)))


def euler_load_N(config, name) -> float:
    """The guide's Euler load [N], 4 pi^2 EI / L^2: the buckling load of a column clamped
    at both ends, with EI = min(bend_x, bend_y) * piece_length [N m^2] (a joint of
    stiffness k every l is a rod of EI = k l, as the solver's coarse twins keep it) and
    L = (n - 1) * piece_length, the straight length between the centres of the held end
    pieces B_0 and B_{n-1}, where the guide is clamped."""
    guide = config.guides[name]
    bending = min(guide.stiffness.bend_x, guide.stiffness.bend_y) * guide.piece_length
    span = (guide.pieces - 1) * guide.piece_length
    return float(4 * np.pi**2 * bending / span**2)


def guide_weights(config) -> dict:
    """Per guide name: ``weight_N`` (:func:`guide_weight_N`), ``euler_load_N``
    (:func:`euler_load_N`) and ``weight_to_euler``, their ratio [-]. Above 1 the weight,
    not the end poses, sets the guide's shape."""
    out = {}
    for name in GUIDES:
        weight, euler = guide_weight_N(config, name), euler_load_N(config, name)
        out[name] = {"weight_N": weight, "euler_load_N": euler,
                     "weight_to_euler": weight / euler}
    return out


def weight_note(name, record) -> str | None:
    """The line saying that a guide's weight dominates (``record`` of
    :func:`guide_weights`, ratio over 1), or None."""
    ratio = record["weight_to_euler"]
    if not ratio > 1:
        return None
    return (f"{name} guide: its weight ({record['weight_N']:.4g} N) is {ratio:.3g} times its "
            f"Euler load ({record['euler_load_N']:.4g} N): the weight, not the end poses, "
            "sets its shape")


# ----------------------------------------------------------------------------- what shapes a guide


def guides_shaped_by(config, path: str) -> tuple[str, ...]:
    """The guides whose shapes depend on the config field at dotted ``path`` (a section
    stands for every field under it): those that need a new solve when it changes (the
    per-train solves of an upper guide, for one, change with the train grid's angles, not
    with a stop that adds none).

    A guide's solve reads its own section (but ``min_bend_radius``, checked and not
    solved), the axis it moves about and its grid axis (its angles and search range). A
    guide with mass (:func:`piece_mass` over 0) also reads ``gravity`` and ``ship``, and
    one that ``carries_belt_weight`` ``chain.linear_density``; a heavy upper guide reads
    the train axis's direction too (the turret turns its gravity), and the train grid
    when it is solved per train angle (:func:`upper_depends_on_train`). Nothing else
    shapes a guide: ``chain.speed``, ``chain.friction``, ``chain.fixed_guide_force``,
    ``load_model`` and ``assembly`` never need a solve. The solve cache's key, made of the
    guide's problem (:func:`problems`), agrees (``tests/test_mount_weight.py``).

    Returns
    -------
    tuple of str  Guide names, lower first; () when no guide's shape depends on the field
    """
    on = {axis: {n for n in GUIDES if config.guides[n].moves_with == axis}
          for axis in ("train", "elevation")}
    massive = {n for n in GUIDES if piece_mass(config, n) > 0}
    heavy_upper = {"upper"} & massive
    rules = [("chain.linear_density", {n for n in GUIDES
                                       if config.guides[n].carries_belt_weight}),
             ("mount.train_axis.point", on["train"]),
             ("mount.train_axis.direction", on["train"] | heavy_upper),
             ("mount.elevation_axis", on["elevation"]),
             ("grid.train", on["train"] | ({"upper"} if upper_depends_on_train(config)
                                           else set())),
             ("grid.elevation", on["elevation"]),
             ("gravity", massive), ("ship", massive)]
    rules += [(f"guides.{n}", {n}) for n in GUIDES]
    unsolved = {f"guides.{n}.min_bend_radius" for n in GUIDES}

    def under(inner, outer):
        return inner == outer or inner.startswith(outer + ".")

    shaped = set()
    for prefix, names in rules:
        if under(path, prefix) or under(prefix, path) or not path:
            if any(under(path, field) for field in unsolved):
                continue
            shaped |= names
    return tuple(n for n in GUIDES if n in shaped)


def guide_angle(config, name, train_deg, elevation_deg):
    """The angle [deg] that moves a guide: train or elevation, by its ``moves_with``."""
    return train_deg if config.guides[name].moves_with == "train" else elevation_deg



def search_range(config, name):
    """Angle range [deg] over which minima are searched for one direction of a guide:
    the config's grid for the guide's axis, so that a point finds what a sweep finds."""
    axis = config.grid.train if config.guides[name].moves_with == "train" \
        else config.grid.elevation
    return (axis.start, axis.stop)


def models_for(config, model=None):
    """Load models to report: ``model`` of 'paper' | 'capstan' | 'both', or the config's."""
    model = model or config.load_model
    check_load_model(config, model)
    return LOAD_MODELS if model == "both" else (model,)


def turret_gravity(config, train_deg):
    """Gravity in the turret frame [m/s^2], shape ``train_deg.shape + (3,)`` (a scalar
    angle gives (1, 3)): ship gravity turned back by train."""
    train = np.radians(np.asarray(train_deg, dtype=float))
    shape = train.shape or (1,)
    axis = config.mount.train_axis.direction
    g = np.asarray(config.gravity, dtype=float)
    out = np.empty((train.size, 3))
    for i, angle in enumerate(train.ravel()):
        out[i] = axis_rotation(axis, angle).T @ g
    return out.reshape(shape + (3,))


def guide_entry_load(config, name) -> float:
    """What a guide's load adds to its friction F2 [N] (docs/model.md section 5): F1 = F0 + F_f
    for the lower guide (lower load = F1 + F2), nothing for the upper (upper load = F2)."""
    if name != "lower":
        return 0.0
    chain = config.chain
    return float(loads.entry_force(chain.linear_density, chain.speed, chain.fixed_guide_force))


def guide_paper_loads(config, problem: GuideProblem, solution: GuideSolution):
    """(friction F2, load) [N] of a solved guide in the paper model (docs/model.md section
    5), (None, None) when it failed."""
    if not solution.success:
        return None, None
    chain = config.chain
    centres = pieces.solution_centres(problem, [solution])[0]
    friction = float(loads.paper_friction(centres, chain.linear_density, chain.speed,
                                          chain.friction, problem.piece_length))
    return friction, friction + guide_entry_load(config, problem.name)


def capstan_march(config, lower_centres, upper_centres, train_deg):
    """Tension marches of docs/model.md section 6 for both guides, at cells.

    Parameters
    ----------
    lower_centres : (..., n, 3)  Lower guide centres [m], ship frame
    upper_centres : (..., m, 3)  Upper guide centres [m], turret frame
    train_deg : float or array  Train angles [deg] of the cells, to turn gravity into the
        turret frame; it and both centres' leading axes broadcast to the cells

    Returns
    -------
    (lower, upper) : loads.TensionResult, the lower over its own leading shape (it does
    not depend on the elevation), the upper over the cells
    """
    chain = config.chain
    entry = loads.entry_force(chain.linear_density, chain.speed, chain.fixed_guide_force)
    lower = loads.tension_march(lower_centres, entry, chain.linear_density, chain.speed,
                                chain.friction, np.asarray(config.gravity, dtype=float))
    gravity = turret_gravity(config, train_deg)
    upper = loads.tension_march(upper_centres, lower.exit_tension, chain.linear_density,
                                chain.speed, chain.friction, gravity)
    return lower, upper


def capstan_tensions(config, lower_centres, upper_centres, train_deg):
    """:func:`capstan_march` over every pair: lower centres (N, n, 3) at train angles
    ``train_deg`` (N,) [deg] with upper centres (M, m, 3): (lower, upper) over (N, 1) and
    (N, M)."""
    return capstan_march(config, np.asarray(lower_centres)[:, None],
                         np.asarray(upper_centres)[None],
                         np.asarray(train_deg, dtype=float)[:, None])


def guide_loads(config, problem, centres):
    """Paper-model load [N] of guide shapes given their piece centres (..., n, 3) [m]:
    F1 + F2 for the lower guide, F2 for the upper (docs/model.md section 5)."""
    chain = config.chain
    centres = np.asarray(centres, dtype=float)
    load = loads.paper_friction(centres, chain.linear_density, chain.speed, chain.friction,
                                problem.piece_length)
    return np.asarray(load + guide_entry_load(config, problem.name)).reshape(centres.shape[:-2])


def solution_loads(config, problem, solutions) -> np.ndarray:
    """Paper-model load [N] (A,) of solved GuideSolutions, as :func:`guide_loads` of their
    centres, from each shape's summed curvature (:func:`feedload.solver.pieces.curvature_sums`,
    kept on the solution)."""
    chain = config.chain
    friction = loads.curvature_friction(pieces.curvature_sums(problem, solutions),
                                        chain.linear_density, chain.speed, chain.friction,
                                        problem.piece_length)
    return friction + guide_entry_load(config, problem.name)


def guide_load(config, problem, centres) -> float:
    """Paper-model load of one guide shape [N] (see :func:`guide_loads`)."""
    return float(guide_loads(config, problem, centres))


#: per-guide fields of the capstan march in :class:`MountLoads` ``guides`` [N], or bool
TENSION_FIELDS = ("entry_tension_N", "exit_tension_N", "tension_rise_N", "max_normal_force_N",
                  "slack")


@dataclass(frozen=True)
class MountLoads:
    """The loads on the feed mechanism at a set of cells (firing directions).

    Every array has the cells' shape (the broadcast of the inputs of :func:`mount_loads`).
    Where a cell is not ``ok`` (a guide failed there) every load is NaN and every flag
    False: a failed cell never carries a number that looks like a load. A table's ``slack``
    column is null there instead (:func:`feedload.loadmap.slack_column`): a failed cell is
    neither slack nor taut.

    Attributes
    ----------
    models : tuple of {'paper', 'capstan'}  The models computed; the first is the headline
    ok : bool array  Both guides solved at the cell
    total_load_N : float array  Headline load [N]: ``paper_total_load_N`` when the first
        model is paper, else ``tension_N``
    paper_total_load_N : float array or None  Paper model, lower + upper guide load [N];
        there whenever the guides' paper loads were given, whatever the models
    tension_N : float array or None  Capstan model, belt tension at the automat [N]
    slack : bool array or None  Capstan model: the belt goes slack in either guide; where
        it does, the tension is not a load (docs/model.md section 6, "Slack")
    guides : dict  Guide name -> {field of :data:`TENSION_FIELDS`: array}, capstan only:
        entry and exit tension, rise, largest normal force [N] and slack of each guide
    message : object array or None  Per cell '' or which guide failed and why; None when
        every cell is ok
    """

    models: tuple
    ok: np.ndarray
    total_load_N: np.ndarray
    paper_total_load_N: np.ndarray | None = None
    tension_N: np.ndarray | None = None
    slack: np.ndarray | None = None
    guides: dict = field(default_factory=dict)
    message: np.ndarray | None = None


def mount_loads(config, models, train_deg, ok, load_N=None, centres=None,
                messages=None, shape=None) -> MountLoads:
    """Combine the two guides into the loads of the mount (docs/model.md sections 5 and 6).

    The one place where guides become mount loads: ``point``, ``sweep``, ``path`` and
    ``study`` all call it. Inputs are per guide and broadcast to the cells, so a sweep's
    lower guide of shape (N, 1) and upper of (1, M) give an (N, M) map, and a slew's
    guides of shape (K,) give K cells.

    Parameters
    ----------
    config : feedload.config.Config  Its chain and gravity; the capstan model needs the
        lower guide on train and the upper on elevation (:func:`check_load_model`)
    models : {'paper', 'capstan', 'both'} or sequence of {'paper', 'capstan'}  As the
        CLI's ``--model`` ('both': paper then capstan), or the tuple of :func:`models_for`;
        the first is the headline
    train_deg : float or array  Train angle [deg] of the cells (turns gravity for the upper
        guide's march), broadcastable to the cells; finite
    ok : dict  Guide name ('lower', 'upper') -> bool or bool array: the guide solved
    load_N : dict or None  Guide name -> paper-model load of the guide [N], a number or an
        array (NaN where it failed); needed with the paper model, and given, the paper
        total is always made
    centres : dict or None  Guide name -> piece centres (..., n, 3) [m] (anything where
        the guide failed); needed with the capstan model
    messages : dict or None  Guide name -> why the guide failed (str array, '' where ok)
    shape : tuple or None  The cells' shape; None: the broadcast of ``ok`` (and
        ``train_deg`` with the capstan model). Each guide's ``ok`` must broadcast to the
        leading shape of its ``centres``

    Returns
    -------
    MountLoads  Scalar inputs give arrays of shape ().

    Raises
    ------
    feedload.errors.ArgumentError  an argument not of these forms, or the one a model
        needs missing (one line naming it)
    """
    models = _mount_arguments(config, models, train_deg, ok, load_N, centres, messages, shape)
    if shape in (None, ()) and np.ndim(train_deg) == 0 and all(np.ndim(ok[g]) == 0
                                                              for g in GUIDES):
        return _one_cell(config, models, train_deg, ok, load_N, centres, messages)
    lower_ok = np.asarray(ok["lower"], dtype=bool)
    upper_ok = np.asarray(ok["upper"], dtype=bool)
    cell_ok = lower_ok & upper_ok
    if shape is None:
        shape = np.broadcast_shapes(cell_ok.shape, np.shape(train_deg)) \
            if "capstan" in models else cell_ok.shape
    cell_ok = np.broadcast_to(cell_ok, shape)
    out = {"ok": cell_ok}
    if "paper" in models or load_N is not None:
        total = np.asarray(load_N["lower"], dtype=float) + np.asarray(load_N["upper"],
                                                                     dtype=float)
        out["paper_total_load_N"] = np.where(cell_ok, total, np.nan)
    if "capstan" in models:
        out.update(_capstan_loads(config, train_deg, lower_ok, upper_ok, centres, cell_ok))
    headline = out["paper_total_load_N"] if models[0] == "paper" else out["tension_N"]
    message = None
    if messages is not None and not cell_ok.all():
        message = _failure_messages(ok, messages, shape)
    return MountLoads(models=tuple(models), total_load_N=headline, message=message, **out)


def _one_cell(config, models, train_deg, ok, load_N, centres, messages) -> MountLoads:
    """:func:`mount_loads` of one cell given by scalars: as a cell of a slew, each array of
    shape () in the result."""
    def one(values):
        return None if values is None else {g: np.asarray(values[g])[None] for g in GUIDES}
    loads_ = mount_loads(config, models, np.array([float(train_deg)]), one(ok), one(load_N),
                         one(centres), one(messages), shape=(1,))

    def scalar(value):
        return None if value is None else np.asarray(value).reshape(())
    return MountLoads(
        models=loads_.models, ok=scalar(loads_.ok), total_load_N=scalar(loads_.total_load_N),
        paper_total_load_N=scalar(loads_.paper_total_load_N),
        tension_N=scalar(loads_.tension_N), slack=scalar(loads_.slack),
        guides={g: {k: scalar(v) for k, v in f.items()} for g, f in loads_.guides.items()},
        message=scalar(loads_.message))


def _mount_arguments(config, models, train_deg, ok, load_N, centres, messages, shape):
    """:func:`mount_loads`'s arguments checked (:mod:`feedload.arguments`); the models as
    a tuple."""
    if not all(hasattr(config, part) for part in ("chain", "gravity", "mount")):
        arguments.config(config)  # only those are read: a stand-in with them will do
    models = arguments.models(models)
    if "capstan" in models and hasattr(config, "guides"):
        check_load_model(config, "capstan")  # the CLI's rule: lower on train, upper elevation
    arguments.angle_array(train_deg, "train_deg")
    arguments.per_guide(ok, "ok", "bools (the guide solved)")
    flags = {}
    for g in GUIDES:
        flags[g] = np.asarray(ok[g])
        if flags[g].dtype != bool:
            raise arguments.ArgumentError(f"ok['{g}']", "must be a bool or an array of bools "
                                          f"(the guide solved), got {arguments.shown(ok[g])}")
    shapes = [np.shape(train_deg), *(f.shape for f in flags.values())]
    if load_N is not None or "paper" in models:
        arguments.per_guide(load_N, "load_N", "paper-model loads [N] (needed with the paper "
                            "model)")
        for g in GUIDES:
            loads_ = np.asarray(load_N[g])
            if loads_.dtype.kind not in "fiu":
                raise arguments.ArgumentError(f"load_N['{g}']", "must be a number or an array "
                                              f"of numbers [N], got {arguments.shown(load_N[g])}")
            try:
                both = np.broadcast_shapes(flags[g].shape, loads_.shape)
            except ValueError:
                raise arguments.ArgumentError(f"load_N['{g}']", f"has shape {loads_.shape}, "
                                              f"which does not broadcast with ok['{g}']'s "
                                              f"{flags[g].shape}") from None
            if np.isnan(np.where(np.broadcast_to(flags[g], both), loads_, 0.0)).any():
                raise arguments.ArgumentError(f"load_N['{g}']", "is NaN where ok is true: a "
                                              "solved guide has a load")
            shapes.append(loads_.shape)
    if "capstan" in models:
        if centres is None:
            raise arguments.ArgumentError("centres", "the capstan model needs each guide's "
                                          "piece centres: a dict {'lower': ..., 'upper': ...} "
                                          "of arrays (..., n, 3) [m], got None")
        arguments.centres(centres)
        for g in GUIDES:
            c = np.asarray(centres[g], dtype=float)
            if c.shape[-2] < 2:
                raise arguments.ArgumentError(f"centres['{g}']", "must hold at least 2 piece "
                                              f"centres per cell, got {c.shape[-2]}")
            shapes.append(c.shape[:-2])
            try:
                good = np.broadcast_to(flags[g], c.shape[:-2])
            except ValueError:
                good = None  # told below, with every shape
            if good is not None and not np.isfinite(c[good]).all():
                raise arguments.ArgumentError(f"centres['{g}']", "holds a non-finite value "
                                              "where ok is true")
    if messages is not None:
        arguments.per_guide(messages, "messages", "str arrays ('' where the guide solved)")
    arguments.shape(shape, "shape")
    try:
        np.broadcast_shapes(*shapes, *(() if shape is None else (shape,)))
    except ValueError:
        raise arguments.ArgumentError("train_deg, ok, load_N, centres", "shapes do not "
                                      "broadcast to the cells: "
                                      f"{', '.join(map(str, shapes))}") from None
    return models


def _capstan_loads(config, train_deg, lower_ok, upper_ok, centres, cell_ok) -> dict:
    """The capstan march of both guides at every cell, masked where a guide failed."""
    marched = {}
    for name, good in (("lower", lower_ok), ("upper", upper_ok)):
        c = np.asarray(centres[name], dtype=float)
        good = np.broadcast_to(good, c.shape[:-2])
        if not good.any():
            marched = None  # a guide failed everywhere: nothing to march
            break
        # failed shapes get a solved one as a stand-in; their cells are masked below
        stand_in = c[np.unravel_index(np.argmax(good), good.shape)]
        marched[name] = np.where(good[..., None, None], c, stand_in)
    nan = np.full(cell_ok.shape, np.nan)
    fields = {name: {key: (np.zeros(cell_ok.shape, bool) if key == "slack" else nan)
                     for key in TENSION_FIELDS} for name in GUIDES}
    if marched is None:
        return {"tension_N": nan, "slack": np.zeros(cell_ok.shape, bool), "guides": fields}
    lower, upper = capstan_march(config, marched["lower"], marched["upper"], train_deg)
    for name, march in (("lower", lower), ("upper", upper)):
        for key, value in (("entry_tension_N", march.entry_tension),
                           ("exit_tension_N", march.exit_tension),
                           ("tension_rise_N", march.rise),
                           ("max_normal_force_N", march.max_normal_force)):
            fields[name][key] = np.where(cell_ok, value, np.nan)
        fields[name]["slack"] = np.broadcast_to(march.slack, cell_ok.shape) & cell_ok
    return {"tension_N": fields["upper"]["exit_tension_N"],
            "slack": fields["lower"]["slack"] | fields["upper"]["slack"], "guides": fields}


def _failure_messages(ok, messages, shape):
    """Per cell: '' when both guides solved, else 'lower: why; upper: why' (object array)."""
    out = np.full(shape, "", dtype=object)
    for name in GUIDES:
        guide_ok = np.asarray(ok[name], dtype=bool)
        text = np.asarray(messages[name], dtype=object)
        part = np.broadcast_to(np.where(guide_ok, "", f"{name}: " + text.astype(str)).astype(
            object), shape)
        out = np.where(out == "", part, np.where(part == "", out, out + "; " + part))
    return out
