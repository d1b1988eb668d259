"""The layout of the pictures, checked on the figure objects after a draw (not on pixels):
every legend inside the figure, the two guides' branch switches told apart on the load map,
no two tick or axis labels of an attitude picture on top of each other, and every joint
resting on a stop marked (issue 27).
"""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner
from conftest import SMALL_MOUNT_CHANGES

from feedload.cli.group import main
from feedload.config import parse_config
from feedload.io.sweepdir import GUIDES, read_sweep
from feedload.reading import stored_attitude
from feedload.testing.kinematics import axis_rotation
from feedload.viz.attitude import attitude_figure
from feedload.viz.envelope import envelope_figure
from feedload.viz.guide import guide_figure
from feedload.viz.loadmap import loadmap_figure

#: the label of the stop markers, in the plot and in the legend
STOP_LABEL = "joint on a stop"


def sweep(config, directory, *options):
    result = CliRunner().invoke(main, ["sweep", str(config), "-o", str(directory), "--quiet",
                                       "--jobs", "1", *options])
    assert result.exit_code == 0, result.output
    return read_sweep(directory)


@pytest.fixture(scope="module")
def tiny(tmp_path_factory, small_mount):
    """A 5 x 3 sweep of the small mount (no joint limits)."""
    return sweep(small_mount, tmp_path_factory.mktemp("layout") / "tiny", "--train",
                 "-20:20:10", "--elev", "0:20:10")


@pytest.fixture(scope="module")
def stops(tmp_path_factory, build_config_text):
    """A 2 x 2 sweep of the small mount whose upper guide may twist by 12 deg at most: the
    example's upper guide twists by 14 to 18 deg (its attitudes.parquet), so some of its
    joints rest on that stop."""
    path = tmp_path_factory.mktemp("layout") / "stops.yaml"
    path.write_text(build_config_text({**SMALL_MOUNT_CHANGES,
                                       "guides.upper.limits": {"twist": 12.0}}))
    return sweep(path, path.parent / "out", "--train", "-10:10:20", "--elev", "0:10:10")


def drawn(fig):
    """Draw ``fig`` (as savefig does) and return its renderer."""
    fig.canvas.draw()
    return fig.canvas.get_renderer()


def all_axes(fig):
    """Every axes of ``fig``, with the axes inset into them (a colour bar)."""
    found = []
    for ax in fig.axes:
        found += [ax] + [child for child in ax.child_axes if child not in found]
    return found


def legends(fig):
    found = list(fig.legends)
    for ax in all_axes(fig):
        if ax.get_legend() is not None:
            found.append(ax.get_legend())
    return found


def legend_texts(fig):
    return [t.get_text() for legend in legends(fig) for t in legend.get_texts()]


def check_legends_inside(fig):
    """Every legend lies inside the figure (a pixel of round-off allowed)."""
    renderer = drawn(fig)
    frame = fig.bbox
    found = legends(fig)
    for legend in found:
        box = legend.get_window_extent(renderer)
        assert (box.x0 >= frame.x0 - 1 and box.x1 <= frame.x1 + 1
                and box.y0 >= frame.y0 - 1 and box.y1 <= frame.y1 + 1), (
            [t.get_text() for t in legend.get_texts()][:3], box, frame)
    return found


def with_branches(data, count):
    """``data`` with ``count`` made-up branches per guide (a branch per load offset), so
    that each guide picture's legend holds ``count`` + several entries."""
    rows = []
    for name in GUIDES:
        frame = data.guides[name]
        for branch in range(count):
            rows.append(pd.DataFrame({
                "guide": name, "branch_id": branch, "angle_deg": frame["angle_deg"],
                "energy_J": frame["energy_J"] + branch, "friction_N": frame["friction_N"],
                "load_N": frame["load_N"] + branch, "stable": True}))
    return dataclasses.replace(data, branches=pd.concat(rows, ignore_index=True))


# ----------------------------------------------------------------------------- legends


def test_every_legend_lies_inside_its_figure(tiny):
    # 8 branches, "(unreachable)" after most: 6 legend columns of those are wider than the
    # 10 inch guide picture, as the example's upper_vs_elevation.png was on a 15 deg grid
    data = with_branches(tiny, 8)
    limit = float(np.nanmedian(data.loadmap["total_load_N"]))
    attitude = stored_attitude(data, 0.0, 10.0)
    figures = {"loadmap": loadmap_figure(data, limit=limit),
               "lower": guide_figure(data, "lower"), "upper": guide_figure(data, "upper"),
               "envelope": envelope_figure(data, limit=limit),
               "attitude": attitude_figure(data.config, 0.0, 10.0, attitude.shapes,
                                           loads=attitude.loads)}
    for name, fig in figures.items():
        assert check_legends_inside(fig), name          # each picture has a legend
    texts = legend_texts(figures["upper"])
    assert sum(t.startswith("branch ") for t in texts) == 8   # none dropped to make room


def test_a_one_angle_map_keeps_its_legend_inside(tiny, tmp_path, small_mount):
    data = sweep(small_mount, tmp_path / "line", "--train", "-20:20:10", "--elev", "30:30:1")
    check_legends_inside(loadmap_figure(data, limit=400.0))


# ----------------------------------------------------------------------------- switches


def switch_lines(ax):
    """{guide: LineCollection} of the branch switch lines on a load map panel."""
    found = {}
    for collection in ax.collections:
        label = collection.get_label() or ""
        for name in GUIDES:
            if label.startswith(f"{name} guide's reported branch switches"):
                found[name] = collection
    return found


def test_the_two_guides_switches_are_drawn_apart(tiny):
    # the lower guide's reported branch changes between train -10 and 0 and between 10 and
    # 20, the upper's between elevation 0 and 10: lines at their midpoints, -5, 15 and 5
    guides = dict(tiny.guides)
    lower = guides["lower"].sort_values("angle_deg").copy()
    lower["branch_id"] = np.where(lower["angle_deg"] < 0, 0,
                                  np.where(lower["angle_deg"] < 15, 1, 2))
    upper = guides["upper"].sort_values("angle_deg").copy()
    upper["branch_id"] = np.where(upper["angle_deg"] < 5, 0, 1)
    data = dataclasses.replace(tiny, guides={"lower": lower, "upper": upper})
    fig = loadmap_figure(data)
    drawn(fig)
    ax = fig.axes[0]
    lines = switch_lines(ax)
    assert set(lines) == {"lower", "upper"}
    # where each is: the lower guide moves with train (vertical lines across the map at
    # the train angles), the upper with elevation (horizontal lines at the elevations)
    segments = {name: np.array(lines[name].get_segments()) for name in GUIDES}
    assert sorted(segments["lower"][:, 0, 0]) == [-5.0, 15.0]
    assert (segments["lower"][:, 0, 0] == segments["lower"][:, 1, 0]).all()
    assert segments["upper"][:, 0, 1].tolist() == [5.0]
    assert (segments["upper"][:, 0, 1] == segments["upper"][:, 1, 1]).all()
    # told apart by line style, colour and label
    styles = {name: lines[name].get_linestyle()[0] for name in GUIDES}
    dashes = {name: tuple(style[1]) if style[1] is not None else () for name, style in
              styles.items()}
    assert dashes["lower"] != dashes["upper"]
    colours = {name: tuple(lines[name].get_edgecolor()[0]) for name in GUIDES}
    assert colours["lower"] != colours["upper"]
    assert lines["lower"].get_label() != lines["upper"].get_label()
    texts = legend_texts(fig)
    for name in GUIDES:
        assert lines[name].get_label() in texts
    assert "(2;" in lines["lower"].get_label() and "(1;" in lines["upper"].get_label()
    check_legends_inside(fig)


# ----------------------------------------------------------------------------- tick labels


def straight(pieces, start, end):
    """A straight guide's per-piece table (the columns of attitudes.parquet), joints 0."""
    start, end = np.asarray(start, dtype=float), np.asarray(end, dtype=float)
    centres = np.linspace(start, end, pieces)
    direction = (end - start) / np.linalg.norm(end - start)
    normal = np.cross(direction, [0.0, 1.0, 0.0])
    normal /= np.linalg.norm(normal)
    table = {"piece": np.arange(pieces), "x_m": centres[:, 0], "y_m": centres[:, 1],
             "z_m": centres[:, 2]}
    for k, axis in enumerate("xyz"):
        table[f"direction_{axis}"] = np.full(pieces, direction[k])
        table[f"normal_{axis}"] = np.full(pieces, normal[k])
    for column in ("theta_deg", "psi_deg", "phi_deg", "dz_m"):
        table[column] = np.r_[np.nan, np.zeros(pieces - 1)]
    return pd.DataFrame(table)


def shown_labels(fig):
    """(name, Text) of each tick label and axis label drawn on the attitude picture's
    panels: the 3D box and the colour bar (ticks beyond an axis's view are not drawn)."""
    found = []
    for ax in all_axes(fig):
        if ax.name != "3d" and not ax.axison:
            continue        # the legend's panel shows no axes
        for axis in [ax.xaxis, ax.yaxis] + ([ax.zaxis] if ax.name == "3d" else []):
            low, high = sorted(axis.get_view_interval())
            for tick in axis.get_major_ticks():
                text = tick.label1
                if text.get_visible() and text.get_text() and low <= tick.get_loc() <= high:
                    found.append((f"{axis.axis_name} tick {text.get_text()}", text))
            if axis.label.get_text():
                found.append((f"{axis.axis_name} label", axis.label))
    return found


def overlapping_labels(fig):
    renderer = drawn(fig)
    boxes = [(name, text.get_window_extent(renderer)) for name, text in shown_labels(fig)]
    return [(a, b) for (a, box_a), (b, box_b) in itertools.combinations(boxes, 2)
            if box_a.overlaps(box_b)]


# straight guides of the example that crowded the labels before issue 27: the x axis's
# last tick label on the y axis's first where the two meet (0.6, 0.5, 0.3: "0.75-0.25"),
# and a long x axis whose flat z axis packed its tick labels (2.2, 0.5, 0.3)
@pytest.mark.parametrize("end", [(0.6, 0.5, 0.3), (2.2, 0.5, 0.3), (0.3, 1.0, 0.3)],
                         ids=["corner", "packed", "narrow-x"])
def test_attitude_labels_do_not_overlap_on_made_up_shapes(end, example_text):
    config = parse_config(example_text)
    shapes = {"lower": straight(25, (0.0, 0.0, 0.0), end),
              "upper": straight(12, end, np.add(end, (0.1, 0.0, 0.2)))}
    fig = attitude_figure(config, 0.0, 0.0, shapes)
    assert overlapping_labels(fig) == []
    names = [name for name, _ in shown_labels(fig)]
    for axis in "xyz":        # each axis keeps at least two tick labels
        assert sum(n.startswith(f"{axis} tick") for n in names) >= 2, names


def test_attitude_labels_do_not_overlap_on_solved_shapes(tiny, stops):
    for data, (train, elevation) in ((tiny, (-20.0, 0.0)), (tiny, (20.0, 20.0)),
                                     (stops, (10.0, 0.0))):
        attitude = stored_attitude(data, train, elevation)
        fig = attitude_figure(data.config, train, elevation, attitude.shapes,
                              loads=attitude.loads, stops=attitude.stops)
        assert overlapping_labels(fig) == [], (train, elevation)


# ----------------------------------------------------------------------------- stops


#: a joint closer to its bound than this [deg] or [m] rests on it: the solver puts a joint
#: on a stop exactly (to 1e-12 relative, docs/solver.md "Joint limits"), and the angles
#: are written in degrees, which round-off changes by far less
ON_STOP = 1e-9
#: a joint off its stops is farther than this from each bound, so the two are told apart
OFF_STOP = 1e-6


def joints_on_stops(shape, limits):
    """The joints (1..n-1) of a per-piece table that rest on a bound of ``limits`` (the
    config's :class:`~feedload.config.Limits`), from the joint columns alone."""
    if limits is None:
        return []
    # docs/model.md section 3: theta turns about the piece's y axis (bend_y), psi about x
    bounds = {"theta_deg": limits.bend_y, "psi_deg": limits.bend_x, "phi_deg": limits.twist}
    found = []
    for _, row in shape.sort_values("piece").iterrows():
        if row["piece"] == 0:
            continue                       # the start fitting has no joint before it
        gaps = [abs(abs(row[column]) - bound) for column, bound in bounds.items()
                if bound is not None]
        if limits.axial is not None:
            gaps += [abs(row["dz_m"] - bound) for bound in limits.axial]
        assert all(gap < ON_STOP or gap > OFF_STOP for gap in gaps), (row["piece"], gaps)
        if any(gap < ON_STOP for gap in gaps):
            found.append(int(row["piece"]))    # row j holds joint j, before piece j
    return found


def stop_markers(fig):
    """The (k, 3) positions [m] of the stop markers in the 3D panel."""
    ax = next(ax for ax in fig.axes if ax.name == "3d")
    lines = [line for line in ax.lines if line.get_label() == STOP_LABEL]
    assert len(lines) <= 1
    if not lines:
        return np.zeros((0, 3))
    return np.array(lines[0].get_data_3d()).T


def expected_markers(config, shapes, train_deg):
    """Where the joints on a stop are, in the ship frame: midway between the centres of
    the two pieces each connects (the upper guide's turret frame turned by train)."""
    points = []
    for name in GUIDES:
        shape = shapes[name].sort_values("piece")
        centres = shape[["x_m", "y_m", "z_m"]].to_numpy(dtype=float)
        if name == "upper":
            axis = config.mount.train_axis
            turn = axis_rotation(np.asarray(axis.direction, dtype=float), np.radians(train_deg))
            centres = axis.point + (centres - axis.point) @ turn.T
        for joint in joints_on_stops(shape, config.guides[name].limits):
            points.append(0.5 * (centres[joint - 1] + centres[joint]))
    return np.array(points).reshape(-1, 3)


def check_stops(config, attitude):
    fig = attitude_figure(config, attitude.train_deg, attitude.elevation_deg,
                          attitude.shapes, loads=attitude.loads, stops=attitude.stops)
    expected = expected_markers(config, attitude.shapes, attitude.train_deg)
    found = stop_markers(fig)
    assert len(found) == len(expected)
    order = np.lexsort(expected.T[::-1])
    np.testing.assert_allclose(found[np.lexsort(found.T[::-1])], expected[order], atol=1e-12)
    assert (STOP_LABEL in legend_texts(fig)) == bool(len(expected))
    return len(expected)


def test_joints_on_their_stops_are_marked(stops):
    counts = [check_stops(stops.config, stored_attitude(stops, train, elevation))
              for train in (-10.0, 10.0) for elevation in (0.0, 10.0)]
    assert sum(counts) > 0          # the 12 deg twist limit is reached somewhere


def test_joints_on_their_stops_are_marked_off_the_grid(stops):
    # a direction the sweep did not store: its shapes and their stops are solved afresh
    from feedload.workflows.attitude import sweep_attitudes
    attitude, = sweep_attitudes(stops, [(0.0, 5.0)], workers=1)
    check_stops(stops.config, attitude)


def test_a_mount_without_limits_has_no_stop_marker(tiny):
    attitude = stored_attitude(tiny, 0.0, 10.0)
    assert all(not pairs for pairs in attitude.stops.values())
    assert check_stops(tiny.config, attitude) == 0
