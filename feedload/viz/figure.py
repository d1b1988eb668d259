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

from feedload.io import atomic_path

DPI = 100


def new_figure(size) -> Figure:
    """A figure of ``size`` [inch] with constrained layout on its own Agg canvas (no
    pyplot: nothing global is created or kept)."""
    fig = Figure(figsize=size, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def colormap(name):
    """Matplotlib's registered colour map ``name``."""
    return matplotlib.colormaps[name]


#: figure size [inch] of each picture; at ``DPI`` these give the PNG size in pixels
SIZES = {"loadmap": (11.0, 6.5), "guide": (10.0, 7.0), "attitude": (9.0, 10.0)}
#: guide angles beyond which curves are drawn without point markers
MARKER_LIMIT = 60
FAILED_COLOUR = "#d62728"
SWITCH_COLOUR = "#ff7f0e"
LIMIT_COLOUR = "#b2182b"
BAD_COLOUR = "#bdbdbd"


def pixel_size(kind) -> tuple[int, int]:
    """(width, height) [px] of a picture of ``kind`` ('loadmap', 'guide', 'attitude')."""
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
