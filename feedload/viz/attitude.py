"""``attitude_T{train}_E{elev}.png``: both guides in 3D in the ship frame, equal axis
scales, pieces coloured by local curvature, end-fitting frames, train and elevation axes.

The shapes come from the caller (:class:`feedload.reading.Attitude`): read from a sweep's
tables, or solved by :mod:`feedload.workflows.attitude`; nothing here solves.
"""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np
from matplotlib import colors as mcolors
from matplotlib.cm import ScalarMappable
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from feedload.geometry import axis_rotation, circle_curvature
from feedload.io.sweepdir import GUIDES
from feedload.viz.figure import (
    SIZES,
    STOP_COLOUR,
    colormap,
    new_figure,
    save_png,
    tick_locator,
    untangle_labels,
)

#: PNG text key of an attitude picture's curvature scale top [1/m]
CURVATURE_KEY = "feedload curvature scale max [1/m]"
#: the marker of a joint resting on a stop: bigger than the pieces' and drawn over them
STOP_MARKER = {"marker": "D", "ms": 7, "mfc": STOP_COLOUR, "mec": "black", "mew": 1.0,
               "zorder": 7}
#: its label, in the 3D panel and in the legend
STOP_LABEL = "joint on a stop"


def _rotation(axis, angle_deg):
    """Rotation matrix (3, 3) by ``angle_deg`` [deg] about ``axis``."""
    return axis_rotation(axis.direction, np.radians(angle_deg))


def ship_frame_shape(config, name, shape, train_deg):
    """Centres (n, 3), directions (n, 3), normals (n, 3) of a guide in the ship frame.

    The lower guide's table is in the ship frame already; the upper guide's is in the
    turret frame, turned by train about the train axis: ship = p + R (turret - p).
    """
    centres = shape[["x_m", "y_m", "z_m"]].to_numpy(dtype=float)
    directions = shape[["direction_x", "direction_y", "direction_z"]].to_numpy(dtype=float)
    normals = shape[["normal_x", "normal_y", "normal_z"]].to_numpy(dtype=float)
    if name == "upper":
        axis = config.mount.train_axis
        rotation = _rotation(axis, train_deg)
        centres = axis.point + (centres - axis.point) @ rotation.T
        directions = directions @ rotation.T
        normals = normals @ rotation.T
    return centres, directions, normals


def stop_points(centres, stops) -> list:
    """Where each joint of ``stops`` ((joint 1..n-1, coordinate) pairs; a joint with two
    coordinates on stops counts once) is marked: midway between the centres of the two
    pieces it connects, B_{j-1} and B_j (docs/model.md section 3). A list of (3,) [m]."""
    joints = sorted({int(joint) for joint, _ in stops or ()})
    return [0.5 * (centres[j - 1] + centres[j]) for j in joints if 1 <= j < len(centres)]


def piece_curvature(centres) -> np.ndarray:
    """Curvature 1/r [1/m] per piece: the circle through its neighbours; 0 at both ends."""
    inner = circle_curvature(centres) if len(centres) >= 3 else np.zeros(0)
    return np.concatenate([[0.0], inner, [0.0]])[: len(centres)]


def plot_attitude(config, train_deg, elevation_deg, shapes, path, loads=None,
                  run_id=None, curvature_max=None, stops=None, unweighted=None) -> Path:
    """3D picture of both guides at one firing direction, in the ship frame, written to
    ``path`` (PNG): :func:`attitude_figure` saved, with its run id and curvature scale."""
    fig = attitude_figure(config, train_deg, elevation_deg, shapes, loads=loads,
                          curvature_max=curvature_max, stops=stops, unweighted=unweighted)
    top = curvature_scale(config, shapes, train_deg, curvature_max)
    return save_png(fig, path, {CURVATURE_KEY: f"{top:.12g}"}, run_id=run_id)


def attitude_figure(config, train_deg, elevation_deg, shapes, loads=None,
                    curvature_max=None, stops=None, unweighted=None) -> Figure:
    """The figure of both guides at one firing direction, in the ship frame (drawn: its
    tick and axis labels set apart).

    Parameters
    ----------
    config : feedload.config.Config
    train_deg, elevation_deg : float  Firing direction [deg]
    shapes : dict  guide name -> per-piece table (columns of ``attitudes.parquet``) or None
    loads : dict or None  guide name -> load [N], each model's total, and the cell's
        design value (``design``, ``design_branches``, ``lowest_branches``:
        :func:`feedload.reading.direction_loads`), shown in the title
    curvature_max : float or None  Top of the curvature colour scale [1/m], shared by the
        pictures shown together; None: this picture's largest curvature
    stops : dict or None  guide name -> the (joint 1..n-1, coordinate) pairs of its shape
        that rest on a joint stop (:attr:`feedload.reading.Attitude.stops`); each such
        joint is marked in the gap between the two pieces it connects
    unweighted : dict or None  guide name -> per-piece table of the same guide's lowest
        minimum without its weight (heavy guides), drawn dashed for comparison, with the
        largest distance between the two shapes' centres (the sag) in the title
    """
    from mpl_toolkits.mplot3d.art3d import Line3DCollection
    fig = new_figure(SIZES["attitude"])
    grid = fig.add_gridspec(1, 2, width_ratios=(2.6, 1.0))
    ax = fig.add_subplot(grid[0, 0], projection="3d", computed_zorder=False)
    key = fig.add_subplot(grid[0, 1])
    key.set_axis_off()
    drawn = {}
    for name in GUIDES:
        if shapes.get(name) is not None and len(shapes[name]):
            drawn[name] = ship_frame_shape(config, name, shapes[name], train_deg)
    curvature = {name: piece_curvature(c) for name, (c, _, _) in drawn.items()}
    light = {name: ship_frame_shape(config, name, table, train_deg)[0]
             for name, table in (unweighted or {}).items()
             if table is not None and len(table) and name in drawn}
    top = curvature_scale(config, shapes, train_deg, curvature_max)
    norm = mcolors.Normalize(0.0, top)
    cmap = colormap("plasma")
    points = [c for c, _, _ in drawn.values()] + list(light.values())
    span_points = np.vstack(points) if points else np.zeros((1, 3))
    size = float(np.ptp(span_points, axis=0).max()) or 1.0
    triad = 0.07 * size
    # pieces are drawn as short thick bars: square markers in the legend, as on screen
    guide_style = {"lower": ("#1f77b4", "s"), "upper": ("#2ca02c", "s")}

    train_axis = config.mount.train_axis
    handles, labels = [], []
    ends = {}
    for name, (centres, directions, normals) in drawn.items():
        colour, marker = guide_style[name]
        length = config.guides[name].piece_length
        ax.plot(*centres.T, color=colour, lw=1.0, alpha=0.8, zorder=1)
        bodies = np.stack([centres - 0.42 * length * directions,
                           centres + 0.42 * length * directions], axis=1)
        ax.add_collection3d(Line3DCollection(bodies, colors=cmap(norm(curvature[name])),
                                             linewidths=6, capstyle="butt", zorder=2))
        ax.scatter(*centres.T, s=9, c="white", edgecolors=colour, linewidths=0.8,
                   marker=marker, depthshade=False, zorder=5)
        handles.append(Line2D([], [], color=colour, marker=marker, ms=9, mew=1.5, mec=colour,
                              mfc=cmap(0.45), label=f"{name} guide: {len(centres)} pieces "
                              "(fill: curvature)"))
        labels.append((centres[len(centres) // 2], f"{name} guide",
                       {"color": colour, "fontsize": 10, "fontweight": "bold"}))
        ends[name] = (centres[0], centres[-1])
        for end in (0, len(centres) - 1):
            origin = centres[end]
            z_axis = directions[end] / np.linalg.norm(directions[end])
            x_axis = normals[end] / np.linalg.norm(normals[end])
            y_axis = np.cross(z_axis, x_axis)
            for vector, c in ((x_axis, "#e41a1c"), (y_axis, "#4daf4a"), (z_axis, "#377eb8")):
                ax.quiver(*origin, *(triad * vector), color=c, lw=1.8,
                          arrow_length_ratio=0.25, zorder=6)
    for name, centres in light.items():
        colour = guide_style[name][0]
        ax.plot(*centres.T, color=colour, lw=1.4, ls="--", alpha=0.7, zorder=1)
        handles.append(Line2D([], [], color=colour, lw=1.4, ls="--", alpha=0.7,
                              label=f"{name} guide without its weight"))
    on_stop = [at for name, (centres, _, _) in drawn.items()
               for at in stop_points(centres, (stops or {}).get(name))]
    if on_stop:
        ax.plot(*np.array(on_stop).T, ls="none", label=STOP_LABEL, **STOP_MARKER)
        handles.append(Line2D([], [], ls="none", label=STOP_LABEL, **STOP_MARKER))
    fittings = []
    if "lower" in ends:
        fittings.append((ends["lower"][0], "caisson exit"))
    if "lower" in ends and "upper" in ends \
            and np.linalg.norm(ends["lower"][1] - ends["upper"][0]) < 1e-3 * size:
        fittings.append((ends["lower"][1], "transition piece"))
    else:
        fittings += [(ends[name][k], f"{name} guide {word}") for name in ends
                     for k, word in ((1, "end"), (0, "start")) if (name, k) != ("lower", 0)
                     and (name, k) != ("upper", 1)]
    if "upper" in ends:
        fittings.append((ends["upper"][1], "feed port"))
    labels += [(point, label, {"color": "#333333", "fontsize": 8.5})
               for point, label in fittings]

    # train axis (ship frame) and elevation axis (turret frame turned by train)
    # the train axis over the guides' extent along it, plus a margin
    along = (span_points - train_axis.point) @ train_axis.direction
    margin = 0.15 * size
    train_line = np.array([train_axis.point + (along.min() - margin) * train_axis.direction,
                           train_axis.point + (along.max() + margin) * train_axis.direction])
    ax.plot(*train_line.T, color="black", lw=1.4, ls="-.", zorder=0)
    elevation_axis = config.mount.elevation_axis
    rotation = _rotation(train_axis, train_deg)
    e_point = train_axis.point + rotation @ (elevation_axis.point - train_axis.point)
    e_direction = rotation @ elevation_axis.direction
    half = 0.15 * size
    elevation_line = np.array([e_point - half * e_direction, e_point + half * e_direction])
    ax.plot(*elevation_line.T, color="#d95f02", lw=1.6, ls="--", zorder=0)
    handles += [Line2D([], [], color="black", lw=1.4, ls="-.", label="train axis"),
                Line2D([], [], color="#d95f02", lw=1.6, ls="--",
                       label=f"elevation axis\n(turned by train {train_deg:g}°)"),
                Line2D([], [], color="#e41a1c", lw=2, label="fitting frame x (normal)"),
                Line2D([], [], color="#4daf4a", lw=2, label="fitting frame y"),
                Line2D([], [], color="#377eb8", lw=2, label="fitting frame z (belt travel)")]

    everything = np.vstack([span_points, train_line, elevation_line])
    _equal_axes(ax, everything)
    ax.set_xlabel("ship x [m]")
    ax.set_ylabel("ship y [m]")
    ax.set_zlabel("ship z [m]")
    ax.view_init(elev=18, azim=-58)
    for axis, bins in ((ax.xaxis, 4), (ax.yaxis, 4), (ax.zaxis, 7)):
        axis.set_major_locator(tick_locator(bins))
    _screen_labels(ax, labels, train_axis)
    key.legend(handles=handles, loc="upper left", fontsize=9, frameon=False,
               borderaxespad=0.0)
    mappable = ScalarMappable(norm=norm, cmap=cmap)
    # the bar right beside the 3D frame, under the legend (not in a far grid cell)
    bar = key.inset_axes([0.04, 0.22, 0.06, 0.42])
    colorbar = fig.colorbar(mappable, cax=bar)
    colorbar.locator = tick_locator(6)
    colorbar.set_label("piece curvature 1/r [1/m]"
                       + ("\n(one scale for all pictures of this run)" if curvature_max
                          else ""), fontsize=10)
    title = f"Guide attitudes at train {train_deg:g}°, elevation {elevation_deg:g}° (ship frame)"
    if loads:
        parts = [f"{name} {loads[name]:.1f} N" for name in GUIDES
                 if loads.get(name) is not None]
        if loads.get("paper") is not None:
            parts.append(f"total {loads['paper']:.1f} N")
        if parts:
            title += "\npaper-model load of the shapes drawn: " + ", ".join(parts)
        if loads.get("capstan") is not None:
            title += f"\ncapstan load (belt tension at the automat): {loads['capstan']:.1f} N"
        elif loads.get("capstan_slack"):
            title += "\ncapstan model: the belt goes slack here (its tension is not a load)"
        title += _design_title(loads)
    sags = [f"{name} {1000 * np.linalg.norm(drawn[name][0] - centres, axis=1).max():.0f} mm"
            for name, centres in light.items() if len(centres) == len(drawn[name][0])]
    if sags:
        title += "\nsag under weight (largest shift of a piece centre): " + ", ".join(sags)
    reasons = (loads or {}).get("failed") or {}
    for name in GUIDES:
        if name not in drawn:
            # the reason can be long: wrapped, so that the title stays inside the picture
            title += "\n" + textwrap.fill(f"{name} guide failed, not drawn: "
                                          f"{reasons.get(name) or 'no solution at this angle'}",
                                          80)
    fig.suptitle(title, fontsize=12)
    untangle_labels(fig, [ax, bar])
    return fig


def _design_title(loads) -> str:
    """Title lines for the design value at the cell, and which shapes are drawn: the
    pictures draw the lowest minima, which the design value's branches may not be."""
    design = loads.get("design")
    if not design:
        return ""
    branches = loads.get("design_branches") or {}
    lowest = loads.get("lowest_branches") or {}
    values = ", ".join(f"{model} {value:.1f} N" for model, value in design.items())
    text = (f"design value (worst over the reachable branches): {values} with the lower "
            f"guide on branch {branches.get('lower')}, the upper on {branches.get('upper')}")
    if any(branches.get(n) != lowest.get(n) for n in GUIDES):
        drawn = (f"shapes drawn: the lowest minima (lower branch {lowest.get('lower')}, upper "
                 f"branch {lowest.get('upper')}), not the design value's branches")
    else:
        drawn = "shapes drawn: the lowest minima, which are the design value's branches"
    return "\n" + textwrap.fill(text, 90) + "\n" + textwrap.fill(drawn, 90)


def _screen_labels(ax, labels, train_axis):
    """Text beside 3D points, offset on screen to the side away from the train axis."""
    from mpl_toolkits.mplot3d import proj3d
    projection = ax.get_proj()
    for point, text, style in labels:
        x, y, _ = proj3d.proj_transform(*point, projection)
        foot = train_axis.point + np.dot(point - train_axis.point,
                                         train_axis.direction) * train_axis.direction
        x_axis, _, _ = proj3d.proj_transform(*foot, projection)
        side = 1 if x >= x_axis else -1
        ax.annotate(text, xy=(x, y), xytext=(side * 14, 0), textcoords="offset points",
                    ha="left" if side > 0 else "right", va="center", zorder=8,
                    bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none",
                          "alpha": 0.7}, **style)


def _equal_axes(ax, points):
    """Limits around ``points`` with equal scale on x, y, z (no axis thinner than 35 %)."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    spans = hi - lo
    biggest = float(spans.max()) or 1.0
    spans = np.maximum(spans, 0.35 * biggest) * 1.06
    centre = (lo + hi) / 2
    ax.set_xlim(centre[0] - spans[0] / 2, centre[0] + spans[0] / 2)
    ax.set_ylim(centre[1] - spans[1] / 2, centre[1] + spans[1] / 2)
    ax.set_zlim(centre[2] - spans[2] / 2, centre[2] + spans[2] / 2)
    ax.set_box_aspect(tuple(spans), zoom=1.0)   # > 1 cuts the box at extreme attitudes


def _fmt_angle(value) -> str:
    """An angle [deg] as a file name writes it."""
    return f"{value:g}"


def attitude_name(train_deg, elevation_deg) -> str:
    """File name of an attitude picture: ``attitude_T{train}_E{elev}.png``."""
    return f"attitude_T{_fmt_angle(train_deg)}_E{_fmt_angle(elevation_deg)}.png"


def curvature_scale(config, shapes, train_deg, curvature_max=None) -> float:
    """Top of a picture's curvature colour scale [1/m]: its shapes' largest curvature, or
    ``curvature_max`` (shared by the pictures shown together) when larger; above 0."""
    return max(shapes_curvature_max(config, shapes, train_deg), curvature_max or 0.0, 1e-9)


def shapes_curvature_max(config, shapes, train_deg) -> float:
    """Largest piece curvature [1/m] of both guides' shapes (0 when none is drawn)."""
    tops = [0.0]
    for name in GUIDES:
        if shapes.get(name) is not None and len(shapes[name]):
            centres, _, _ = ship_frame_shape(config, name, shapes[name], train_deg)
            tops.append(float(piece_curvature(centres).max()))
    return max(tops)
