"""Pictures of a sweep, drawn with matplotlib's Figure API and its Agg canvas.

Everything here reads the files that ``feedload sweep`` writes into a directory
(``loadmap.parquet``, ``lower.parquet``, ``upper.parquet``, ``attitudes.parquet``,
``summary.json`` and, when present, ``branches.parquet``), and draws what it is given:
nothing here solves. An attitude picture of a direction the sweep did not store needs its
shapes solved first, by :func:`feedload.workflows.attitude.sweep_attitudes`; the caller
passes them in.

Pictures (PNG, fixed pixel sizes, see :data:`feedload.viz.figure.SIZES`), one module each:

- ``loadmap.png`` (:mod:`feedload.viz.loadmap`): the lowest-branch total load over train and
  elevation (not the design value);
- ``<guide>_vs_<angle>.png`` (:mod:`feedload.viz.guide`): each guide's load and energy
  against its angle;
- ``envelope.png`` (:mod:`feedload.viz.envelope`, when the sweep has the design envelope):
  the design value over the map, and its excess over the lowest-branch map;
- ``attitude_T{train}_E{elev}.png`` (:mod:`feedload.viz.attitude`): both guides in 3D.

They are written into ``DIR/plots/`` as one set (:func:`feedload.io.atomic_set`): a new
set replaces every picture of the one before, so no picture of another direction or of an
earlier sweep is left beside it.
"""

from __future__ import annotations

from pathlib import Path

from feedload.io import atomic_set
from feedload.io.sweepdir import GUIDES, PLOTS, SweepData, drawn_pictures, read_sweep
from feedload.reading import attitude_directions, stored_attitude
from feedload.viz.attitude import attitude_name, plot_attitude, shapes_curvature_max
from feedload.viz.envelope import plot_envelope
from feedload.viz.figure import new_figure
from feedload.viz.guide import guide_plot_name, plot_guide
from feedload.viz.loadmap import plot_loadmap

__all__ = ["make_plots", "new_figure", "picture_names"]


def picture_names(data: SweepData, directions) -> list[str]:
    """The file names of a sweep's pictures, in the order drawn, with an attitude picture
    for each of ``directions`` ((train, elevation) [deg])."""
    names = ["loadmap.png"] + [guide_plot_name(data, name) for name in GUIDES]
    if "envelope_excess_N" in data.loadmap:
        names.append("envelope.png")
    return names + [attitude_name(train, elevation) for train, elevation in directions]


def make_plots(directory, attitudes=None, data: SweepData | None = None, notes=None,
               progress=None, limit=None) -> list[Path]:
    """Draw every picture of the sweep in ``directory`` into ``directory/plots/``, as one
    set that replaces the pictures drawn there before.

    The attitude pictures share one curvature colour scale: the largest curvature over all
    of them.

    Parameters
    ----------
    directory : path  Written by ``feedload sweep``
    attitudes : list of feedload.reading.Attitude or None  The attitude pictures to draw
        (:func:`feedload.workflows.attitude.sweep_attitudes`); None: the design value's
        direction, read from the sweep's tables
    data : SweepData or None  The sweep, when read already
    notes : list or None  Receives (train, elevation [deg], guide, reason) per guide that
        failed in an attitude picture
    progress : callable(stage, done, total) or None  Called as each picture is drawn
    limit : float or None  Design limit of the total load [N], drawn on the maps; the
        cells above it are counted on the design value

    Returns
    -------
    list of Path, the PNGs written
    """
    data = data or read_sweep(directory)
    if attitudes is None:
        attitudes = [stored_attitude(data, train, elevation)
                     for train, elevation in attitude_directions(data)]
    names = picture_names(data, [(a.train_deg, a.elevation_deg) for a in attitudes])
    done = [0]

    def drew(stage):
        done[0] += 1
        if progress is not None:
            progress(stage, done[0], len(names))

    out = Path(directory) / PLOTS
    with atomic_set(out, replaces=drawn_pictures(directory)) as staged:
        plot_loadmap(data, staged.path("loadmap.png"), limit=limit)
        drew("load map")
        for name in GUIDES:
            plot_guide(data, name, staged.path(guide_plot_name(data, name)))
            drew(f"{name} guide picture")
        if "envelope_excess_N" in data.loadmap:
            plot_envelope(data, staged.path("envelope.png"), limit=limit)
            drew("envelope")
        top = max([shapes_curvature_max(data.config, a.shapes, a.train_deg)
                   for a in attitudes] + [0.0])
        for attitude in attitudes:
            if notes is not None:
                notes.extend(attitude.failures())
            plot_attitude(data.config, attitude.train_deg, attitude.elevation_deg,
                          attitude.shapes,
                          staged.path(attitude_name(attitude.train_deg, attitude.elevation_deg)),
                          loads=attitude.loads, curvature_max=top, run_id=data.run_id,
                          stops=attitude.stops)
            drew("attitude pictures")
    return [out / name for name in names]
