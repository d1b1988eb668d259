"""Figure plumbing shared by every picture: the figure on its own canvas, sizes, colours,
the PNG save with metadata, and small label helpers.

No pyplot and no ``matplotlib.use``: drawing never touches the user's backend or pyplot's
figures (a notebook keeps its own), and needs no display.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import FixedLocator, MaxNLocator

from feedload.io import atomic_path

DPI = 100


def new_figure(size) -> Figure:
    """A figure of ``size`` [inch] with constrained layout on its own Agg canvas (no
    pyplot: nothing global is created or kept)."""
    fig = Figure(figsize=size, dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def colormap(name):
    """Matplotlib's registered colour map ``name``."""
    return matplotlib.colormaps[name]


#: figure size [inch] of each picture; at ``DPI`` these give the PNG size in pixels
SIZES = {"loadmap": (11.0, 6.5), "guide": (10.0, 7.0), "attitude": (9.0, 10.0),
         "slew": (10.0, 8.0)}
#: guide angles beyond which curves are drawn without point markers
MARKER_LIMIT = 60
FAILED_COLOUR = "#d62728"
#: each guide's branch switches on the maps: colour and line style, told apart by both
SWITCH_STYLES = {"lower": {"color": "#ff7f0e", "ls": "-"},
                 "upper": {"color": "#e7298a", "ls": (0, (5, 3))}}
#: a joint resting on one of its stops, in the attitude pictures
STOP_COLOUR = "#00d5ff"
LIMIT_COLOUR = "#b2182b"
BAD_COLOUR = "#bdbdbd"


def pixel_size(kind) -> tuple[int, int]:
    """(width, height) [px] of a picture of ``kind`` ('loadmap', 'guide', 'attitude',
    'slew')."""
    width, height = SIZES[kind]
    return round(width * DPI), round(height * DPI)


#: the PNG text chunk that holds the run id of the sweep a picture was drawn from
RUN_ID_KEY = "feedload run id"


def png_run_id(path) -> str | None:
    """The run id a feedload PNG was drawn from (None: unknown, or not readable)."""
    from PIL import Image
    try:
        with Image.open(path) as image:
            return image.text.get(RUN_ID_KEY)
    except (OSError, ValueError, SyntaxError):
        return None


def save_png(fig, path, metadata=None, run_id=None) -> Path:
    """Save ``fig`` as PNG to ``path`` atomically (temporary file, then rename), tagged
    with the ``run_id`` of the sweep it shows.

    ``metadata``: extra PNG text chunks (key -> str).
    """
    path = Path(path)
    metadata = {"Software": "feedload", **(metadata or {})}
    if run_id:
        metadata[RUN_ID_KEY] = run_id
    with atomic_path(path) as temporary:
        fig.savefig(temporary, format="png", dpi=DPI, metadata=metadata)
    return path


def model_label(model) -> str:
    """Axis label of a load model's total load [N]."""
    if model == "capstan":
        return "total load (capstan model: belt tension at the automat) [N]"
    return f"total load ({model or 'paper'} model) [N]"


def runs(flags):
    """(first, last) index of every run of True in a 1-D boolean array."""
    flags = np.asarray(flags, dtype=bool)
    if not flags.any():
        return []
    edges = np.diff(np.concatenate([[0], flags.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1))


def half_steps(values):
    """Half the spacing below and above each grid value (1 deg for a single value)."""
    if values.size == 1:
        return np.array([0.5]), np.array([0.5])
    gaps = np.diff(values) / 2
    return np.concatenate([[gaps[0]], gaps]), np.concatenate([gaps, [gaps[-1]]])


def annotate_point(ax, x, y, text, xlim, ylim, colour="black"):
    """Annotation with an arrow, placed towards the middle of the axes so it stays inside."""
    fx = 0.5 if xlim[1] == xlim[0] else (x - xlim[0]) / (xlim[1] - xlim[0])
    fy = 0.5 if ylim[1] == ylim[0] else (y - ylim[0]) / (ylim[1] - ylim[0])
    dx, dy = (-1 if fx > 0.5 else 1), (-1 if fy > 0.5 else 1)
    ax.annotate(text, xy=(x, y), xytext=(dx * 50, dy * 38), textcoords="offset points",
                ha="right" if dx < 0 else "left", va="top" if dy < 0 else "bottom",
                fontsize=10, color=colour, zorder=6,
                bbox={"boxstyle": "round,pad=0.35", "fc": "white", "ec": colour, "alpha": 0.9},
                arrowprops={"arrowstyle": "->", "color": colour, "lw": 1.2})


def fitted_legend(owner, handles, labels, ncol, **options):
    """``owner.legend`` (a figure's or an axes') in at most ``ncol`` columns, and fewer
    where that many would be wider than the figure (its edges would cut the entries off).

    A legend's size does not depend on where the layout puts it, so it is measured once per
    column count, before the figure is drawn.
    """
    fig = owner if isinstance(owner, Figure) else owner.get_figure(root=True)
    renderer = fig.canvas.get_renderer()
    room = 0.98 * fig.bbox.width
    handles, labels = list(handles), list(labels)
    for columns in range(max(1, min(ncol, len(labels))), 0, -1):
        legend = owner.legend(handles, labels, ncol=columns, **options)
        if columns == 1 or legend.get_window_extent(renderer).width <= room:
            return legend
        legend.remove()
    return legend


def drawn_labels(axes) -> list:
    """The tick labels and axis labels that the last draw showed on ``axes`` (each one
    showing its axes, 2D or 3D): a list of (axis, Text, tick value or None for the axis
    label)."""
    shown = []
    for ax in axes:
        for axis in _axes_axes(ax):
            low, high = sorted(axis.get_view_interval())
            pad = 1e-9 * max(1.0, abs(high - low))
            for tick in axis.get_major_ticks():
                # ticks beyond the view are kept by matplotlib but not drawn
                if (tick.label1.get_visible() and tick.label1.get_text()
                        and low - pad <= tick.get_loc() <= high + pad):
                    shown.append((axis, tick.label1, float(tick.get_loc())))
            if axis.label.get_visible() and axis.label.get_text():
                shown.append((axis, axis.label, None))
    return shown


def _axes_axes(ax) -> list:
    """The x, y (and z, in 3D) axis of ``ax``."""
    return [ax.xaxis, ax.yaxis] + ([ax.zaxis] if hasattr(ax, "zaxis") else [])


#: pixels of air kept between two labels
LABEL_GAP = 6.0


def tick_locator(bins):
    """At most ``bins`` gaps between major ticks, at 1, 2, 2.5, 3 or 5 times a power of ten."""
    return MaxNLocator(nbins=bins, steps=[1, 2, 2.5, 3, 5, 10])


def untangle_labels(fig, axes, rounds=8):
    """Draw ``fig`` and, while any two tick or axis labels of ``axes`` come closer than
    :data:`LABEL_GAP`, set them apart and draw again:

    - a tick label and an axis label: the axis label moves away from its ticks;
    - two tick labels of one axis: that axis gets fewer ticks (a :func:`tick_locator`);
    - tick labels of two axes (where the x and y axes of a 3D box meet): the axis with more
      ticks loses the tick at its end there, or gets fewer ticks when the tick is not at
      an end. An axis keeps at least two ticks.
    """
    for _ in range(rounds):
        fig.canvas.draw()
        renderer = fig.canvas.get_renderer()
        shown = drawn_labels(axes)
        locs = {}
        for axis, _, loc in shown:
            if loc is not None:
                locs.setdefault(axis, []).append(loc)
        boxes = [(axis, loc, text.get_window_extent(renderer).padded(LABEL_GAP / 2))
                 for axis, text, loc in shown]
        thin, pad, drop = set(), set(), {}
        for i, (axis_a, loc_a, box_a) in enumerate(boxes):
            for axis_b, loc_b, box_b in boxes[i + 1:]:
                if not box_a.overlaps(box_b):
                    continue
                if loc_a is None or loc_b is None:
                    pad.add(axis_a if loc_a is None else axis_b)
                elif axis_a is axis_b:
                    thin.add(axis_a)
                else:
                    axis, loc = max(((axis_a, loc_a), (axis_b, loc_b)),
                                    key=lambda pair: len(locs[pair[0]]))
                    if len(locs[axis]) > 2 and loc in (min(locs[axis]), max(locs[axis])):
                        drop.setdefault(axis, set()).add(loc)
                    else:
                        thin.add(axis)
        if not (thin or pad or drop):
            return
        for axis in thin:
            # at most one tick fewer (nbins counts the gaps between ticks)
            axis.set_major_locator(tick_locator(max(1, len(locs[axis]) - 2)))
        for axis, gone in drop.items():
            if axis not in thin:
                axis.set_major_locator(FixedLocator([v for v in locs[axis] if v not in gone]))
        for axis in pad:
            axis.labelpad += LABEL_GAP
