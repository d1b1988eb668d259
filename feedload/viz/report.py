"""``report.html``: one self-contained file for a design review of a sweep.

It holds the config, the summary (the design value first: the worst load over the branches
the guides can reach; then the lowest-branch extremes, failed points, bistable ranges,
folds), every picture of ``DIR/plots/`` embedded as base64 PNG, and tables
of the per-guide results. It uses no network, no script and no external file: any browser
opens it from disk.
"""

from __future__ import annotations

import base64
import datetime
import html
import math
from pathlib import Path

import numpy as np
import pandas as pd

from feedload import __version__
from feedload.io import write_text
from feedload.io.sweepdir import GUIDES, read_sweep
from feedload.loadmap import LOWEST_LABEL, MODEL_LABELS, SLACK_NOTE
from feedload.reading import (
    TIE_GAP_J,
    attitude_directions,
    check_limit,
    headline_direction,
    model_extremes,
    sweep_design,
    sweep_slack,
    witness_guides,
)
from feedload.text import format_value, is_flag
from feedload.viz.attitude import CURVATURE_KEY, attitude_name
from feedload.viz.figure import png_run_id
from feedload.viz.guide import guide_plot_name

#: most rows of a per-guide table shown in full; longer tables show every k-th row plus
#: every failed angle and the extremes (the Parquet files hold them all)
TABLE_ROWS = 400

TABLE_COLUMNS = [
    ("angle_deg", "angle [deg]", "g"), ("ok", "ok", None),
    ("load_N", "load [N]", ".4f"), ("friction_N", "friction F2 [N]", ".4f"),
    ("energy_J", "energy [J]", ".5g"), ("n_minima", "minima", "d"),
    ("energy_gap_J", "gap to next [J]", ".4g"), ("max_joint_deg", "max joint [deg]", ".3g"),
    ("reaction_force_x_N", "F<sub>x</sub> [N]", ".2f"),
    ("reaction_force_y_N", "F<sub>y</sub> [N]", ".2f"),
    ("reaction_force_z_N", "F<sub>z</sub> [N]", ".2f"),
    ("reaction_moment_x_Nm", "M<sub>x</sub> [N m]", ".2f"),
    ("reaction_moment_y_Nm", "M<sub>y</sub> [N m]", ".2f"),
    ("reaction_moment_z_Nm", "M<sub>z</sub> [N m]", ".2f"),
    ("iterations", "Newton it.", "d"), ("message", "message", None),
]

CSS = """
body { font-family: system-ui, -apple-system, "Segoe UI", Helvetica, Arial, sans-serif;
       margin: 0 auto; max-width: 1180px; padding: 1.2em 2em 3em; color: #1d1d1f; }
h1 { font-size: 1.7em; margin-bottom: 0.2em; }
h2 { border-bottom: 2px solid #21918c; padding-bottom: 0.15em; margin-top: 1.8em; }
h3 { margin-top: 1.3em; }
.meta { color: #555; margin-top: 0; }
table { border-collapse: collapse; margin: 0.6em 0 1em; font-size: 0.88em; }
th, td { border: 1px solid #d0d0d0; padding: 0.22em 0.55em; text-align: right; }
th { background: #eef5f4; position: sticky; top: 0; }
td.text, th.text { text-align: left; }
tr.failed td { background: #fde0dc; }
tr.extreme td { background: #fff4cc; }
table.summary th { text-align: left; background: #f5f5f5; position: static; }
table.summary td { text-align: left; }
.scroll { max-height: 34em; overflow: auto; border: 1px solid #d0d0d0; display: inline-block; }
.scroll table { margin: 0; }
figure { margin: 1em 0 2em; }
figure img { max-width: 100%; height: auto; border: 1px solid #e3e3e3; }
figcaption { color: #444; font-size: 0.92em; margin-top: 0.3em; }
pre { background: #f6f8fa; border: 1px solid #ddd; padding: 0.8em; overflow: auto;
      font-size: 0.85em; }
.bad { color: #b2182b; font-weight: bold; }
.good { color: #1a7f37; font-weight: bold; }
.note { color: #555; font-size: 0.9em; }
"""


def _e(value) -> str:
    return html.escape(str(value), quote=True)


def _png_data_uri(path) -> str:
    return "data:image/png;base64," + base64.b64encode(Path(path).read_bytes()).decode("ascii")


def _cell(value, spec) -> str:
    """One table cell (:func:`feedload.text.format_value`, escaped); a flag that is off in red."""
    if is_flag(value) and not value:
        return "<span class='bad'>no</span>"
    try:
        return _e(format_value(value, spec or ""))
    except (TypeError, ValueError):  # a value its spec does not fit (pandas' NA)
        return _e(value)


def _drawn_from(path, data) -> bool:
    """True when the picture ``path`` exists and shows this sweep: it carries the sweep's
    run id (files of a feedload without run ids: it is not older than the map)."""
    path = Path(path)
    if not path.is_file():
        return False
    if data.run_id is not None:
        return png_run_id(path) == data.run_id
    return path.stat().st_mtime >= (Path(data.directory) / "loadmap.parquet").stat().st_mtime


def _fresh_plots(directory, data) -> bool:
    """True when the standard pictures exist and were drawn from this sweep."""
    plots = Path(directory) / "plots"
    names = ["loadmap.png"] + [guide_plot_name(data, name) for name in GUIDES]
    if "envelope_excess_N" in data.loadmap:
        names.append("envelope.png")
    extreme = headline_direction(data)
    if extreme is not None and data.config is not None:
        names.append(attitude_name(extreme[0], extreme[1]))
    return all(_drawn_from(plots / n, data) for n in names)


def _design_rows(data) -> list[tuple[str, str]]:
    """The design value per model (the headline first), its cell, branches, completeness."""
    design = sweep_design(data)
    if not design.get("available"):
        lowest = design.get("lowest_branch_max")
        return [("design value", "<span class='bad'>not available</span>: the sweep has no "
                 "design envelope (it ran without folds)"
                 + (f"; the lowest-branch maximum, which is not the design value, is "
                    f"{lowest['load_N']:.4f} N" if lowest else ""))]
    rows = []
    for model in data.models:
        figures = (design.get("models") or {}).get(model) or {}
        if not figures:
            rows.append((f"design value ({MODEL_LABELS[model]})",
                         "<span class='bad'>none</span>: no cell has one"
                         + (f" ({_e(design['note'])})" if model == design.get("model")
                            and design.get("note") else "")))
            continue
        branches = figures.get("branches") or {}
        text = (f"<b>{figures['load_N']:.4f} N</b> at train {figures['train_deg']:g} deg, "
                f"elevation {figures['elevation_deg']:g} deg, lower guide on branch "
                f"{branches.get('lower')}, upper guide on branch {branches.get('upper')}")
        if figures.get("lowest_branch_load_N") is not None:
            text += (f" (the lowest-branch map shows {figures['lowest_branch_load_N']:.4f} N "
                     "there)")
        rows.append((f"design value: worst load over the reachable branches "
                     f"({MODEL_LABELS[model]})", text))
    rows.append(("design envelope complete",
                 "yes" if design.get("complete") else
                 "<span class='bad'>no</span>: a fold's landing was not known and was assumed "
                 "(any branch present past it)"))
    return rows


def _slack_rows(data) -> list[tuple[str, str]]:
    """Where the belt goes slack, per model that has a tension (capstan): a slack cell's
    tension is not a load (feedload.loadmap.SLACK_NOTE)."""
    rows = []
    for model, record in sweep_slack(data).items():
        if record is None:
            continue  # the paper model has no tension, hence no slack
        count = record.get("count", 0)
        if not count:
            rows.append((f"slack belt ({model} model)",
                         f"<span class='good'>none</span>: the belt is taut at every one of "
                         f"the {record.get('solved')} solved cells"))
            continue
        places = ", ".join(f"({c['train_deg']:g}, {c['elevation_deg']:g})"
                           for c in record.get("cells", []))
        more = f" and {record['not_listed']} more" if record.get("not_listed") else ""
        envelope = record.get("envelope_count")
        rows.append((f"slack belt ({model} model)",
                     f"<span class='bad'>{count} of {record.get('solved')} solved cells</span>: "
                     f"{_e(record.get('note') or SLACK_NOTE)}. Cells (train, elevation) [deg]: {places}{more}"
                     + ("" if not envelope else
                        f"; on some pair of reachable branches at {envelope} cells")))
    return rows


def _summary_rows(data) -> list[tuple[str, str]]:
    summary, loadmap = data.summary, data.loadmap
    train = np.unique(loadmap["train_deg"].to_numpy(dtype=float))
    elevation = np.unique(loadmap["elevation_deg"].to_numpy(dtype=float))

    def axis_text(values):
        if values.size == 1:
            return f"{values[0]:g} deg (single angle)"
        return (f"{values[0]:g} .. {values[-1]:g} deg, step {np.min(np.diff(values)):g} deg "
                f"({values.size} angles)")

    config = summary.get("config", "(not recorded: a sweep of an older feedload)")
    rows = _design_rows(data) + _slack_rows(data) + [
            ("config", _e(config)),
            ("load model", _e(data.model or "?")),
            ("grid", f"{train.size} train x {elevation.size} elevation = {len(loadmap)} cells"),
            ("train", axis_text(train)), ("elevation", axis_text(elevation))]
    solves = summary.get("attitude_solves")
    if solves:
        rows.append(("attitude solves",
                     f"{solves.get('lower')} lower + {solves.get('upper')} upper"))
    if "wall_time_s" in summary:
        rows.append(("wall time", f"{summary['wall_time_s']:.2f} s (solve and combine)"))
    for model in data.models:
        for key, word in (("max", "largest"), ("min", "smallest")):
            extreme = model_extremes(data, model).get(key)
            if extreme:
                where = (f"at train {extreme['train_deg']:g} deg, "
                         f"elevation {extreme['elevation_deg']:g} deg")
                rows.append((f"{word} total load, {LOWEST_LABEL} ({MODEL_LABELS[model]})",
                             f"{extreme['load_N']:.4f} N {where}"))
    for name in GUIDES:
        frame = data.guides[name]
        good = frame[frame["ok"].astype(bool)]
        if len(good):
            hi = good.loc[good["load_N"].idxmax()]
            lo = good.loc[good["load_N"].idxmin()]
            axis = data.moves_with(name)
            span = (f"{lo['load_N']:.4f} N ({axis} {lo['angle_deg']:g} deg) .. "
                    f"{hi['load_N']:.4f} N ({axis} {hi['angle_deg']:g} deg)")
            rows.append((f"{name} guide load", span))
        for column, label, unit in (("reaction_force", "end-fitting force", "N"),
                                    ("reaction_moment", "end-fitting moment", "N m")):
            suffix = "_Nm" if column == "reaction_moment" else "_N"
            columns = [f"{column}_{a}{suffix}" for a in "xyz"]
            if len(good) and all(c in good for c in columns):
                size = np.linalg.norm(good[columns].to_numpy(dtype=float), axis=1)
                at = good["angle_deg"].to_numpy(dtype=float)[int(np.argmax(size))]
                rows.append((f"{name} guide largest {label}",
                             f"{size.max():.2f} {unit} at {data.moves_with(name)} {at:g} deg"))
    failed = int(summary.get("failed_cells", int((~loadmap["ok"].astype(bool)).sum())))
    rows.append(("failed cells", f"<span class='{'bad' if failed else 'good'}'>{failed}</span>"))
    bistable = summary.get("bistable_angles")
    if bistable:
        rows.append(("angles with more than one minimum",
                     ", ".join(f"{name} {bistable.get(name, 0)} of "
                               f"{len(data.guides[name])}" for name in GUIDES)))
    ranges = summary.get("bistable_ranges")
    if ranges is not None:
        for name in GUIDES:
            spans = ranges.get(name) or []
            text = ", ".join(f"{a:g} .. {b:g}" for a, b in spans) or "none"
            rows.append((f"{name} guide bistable ranges [deg]", _e(text)))
    folds = summary.get("folds")
    if folds is not None:
        stalled = sum(bool(fold.get("stalled")) for fold in folds)
        edges = sum(bool(fold.get("reach_edge")) for fold in folds)
        snaps = len(folds) - stalled - edges
        text = f"{snaps} (table below)" if snaps else "none"
        if edges:
            text += (f"; {edges} branch{'es' * (edges != 1)} end{'s' * (edges == 1)} at the "
                     "edge of the guide's reach (nothing to land on)")
        if stalled:
            text += f"; {stalled} continuation{'s' * (stalled != 1)} stalled (not folds)"
        rows.append(("folds", text))
    return rows


#: cells above the design limit listed in full in the report (all are counted)
LIMIT_ROWS = 50


def _limit_section(data, limit) -> str:
    """Pass or fail of each cell's design value against the design limit [N], with the
    cells above it (:func:`feedload.reading.check_limit`)."""
    if limit is None:
        return ""
    check = check_limit(data, limit)
    word, rest = check.text().split(":", 1)
    verdict = f"<span class='{'good' if check.passed else 'bad'}'>{_e(word)}</span>:{_e(rest)}"
    above = check.above
    rows = "".join(f"<tr><td>{r.train_deg:g}</td><td>{r.elevation_deg:g}</td>"
                   f"<td>{r.design_load_N:.4f}</td><td>{r.design_load_N - limit:+.4f}</td></tr>"
                   for r in above.head(LIMIT_ROWS).itertuples())
    table = ("" if not len(above) else
             "<div class='scroll'><table><tr><th>train [deg]</th><th>elevation [deg]</th>"
             f"<th>design value ({_e(check.model)}) [N]</th><th>over the limit [N]</th></tr>"
             f"{rows}</table></div>"
             + (f"<p class='note'>The {LIMIT_ROWS} largest of {len(above)} shown; "
                "loadmap.parquet holds them all.</p>" if len(above) > LIMIT_ROWS else ""))
    return (f"<h2>Design limit {limit:g} N</h2><p>{verdict}.</p>"
            "<p class='note'>Checked against each cell's design value: the worst load over the "
            "branches the guides can reach from the assembly (envelope.png), not the "
            f"lowest-branch map.</p>{table}{_bend_table(check)}")


def _bend_table(check) -> str:
    """The cells where a guide bends tighter than its min_bend_radius, tightest first."""
    bends = check.bends
    if bends is None or not len(bends):
        return ""
    rows = "".join(f"<tr><td>{r.train_deg:g}</td><td>{r.elevation_deg:g}</td>"
                   f"<td class='text'>{_e(r.guide)}</td><td>{r.radius_m:.4f}</td>"
                   f"<td>{r.limit_m:g}</td><td>{_cell(r.branch, 'd')}</td>"
                   f"<td>{_cell(r.piece, 'd')}</td></tr>"
                   for r in bends.head(LIMIT_ROWS).itertuples())
    return ("<h3>Bends tighter than min_bend_radius</h3><div class='scroll'><table><tr>"
            "<th>train [deg]</th><th>elevation [deg]</th><th class='text'>guide</th>"
            "<th>bend radius [m]</th><th>min_bend_radius [m]</th><th>branch</th>"
            f"<th>piece</th></tr>{rows}</table></div>"
            + (f"<p class='note'>The {LIMIT_ROWS} tightest of {len(bends)} shown; the guide "
               "tables' bend_too_tight holds them all.</p>" if len(bends) > LIMIT_ROWS
               else ""))


def _fittings_section(summary) -> str:
    """The largest reactions at both fittings of each guide, and its tightest bend
    (summary.json ``fitting_reactions``, ``bend_radius``)."""
    reactions, bends = summary.get("fitting_reactions"), summary.get("bend_radius") or {}
    if not reactions:
        return ""
    rows, over = [], ""
    for name, guide in reactions.items():
        over = guide.get("over", over)
        for fitting in ("start", "end"):
            record = guide.get(fitting) or {}
            cells = []
            for what, unit in (("force", "N"), ("moment", "Nm")):
                value = record.get(f"max_{what}_{unit}")
                cells += [f"<td>{_cell(value, '.2f')}</td>",
                          f"<td>{_cell(record.get(f'max_{what}_at_angle_deg'), 'g')}</td>",
                          f"<td>{_cell(record.get(f'max_{what}_branch'), 'd')}</td>"]
            rows.append(f"<tr><td class='text'>{_e(name)} ({_e(guide.get('axis'))}, "
                        f"{_e(guide.get('frame'))} frame)</td><td class='text'>{fitting}</td>"
                        + "".join(cells) + "</tr>")
    table = ("<table><tr><th class='text'>guide</th><th class='text'>fitting</th>"
             "<th>largest |F| [N]</th><th>at [deg]</th><th>branch</th>"
             "<th>largest |M| [N m]</th><th>at [deg]</th><th>branch</th></tr>"
             f"{''.join(rows)}</table>")
    lines = []
    for name in GUIDES:
        bend = bends.get(name)
        if not bend:
            continue
        text = (f"{_e(name)} guide: tightest bend "
                + (f"{bend['min_radius_m']:.4f} m at {_e(bend['axis'])} "
                   f"{bend['at_angle_deg']:g} deg (branch {bend['branch']}, piece "
                   f"{bend['piece']})" if bend.get("min_radius_m") is not None
                   else "none (straight)"))
        limit = bend.get("min_bend_radius_limit_m")
        if limit is not None:
            count = bend.get("angles_below_limit") or 0
            text += (f"; min_bend_radius {limit:g} m: "
                     + (f"<span class='bad'>{count} angles bend tighter</span>" if count
                        else "<span class='good'>no angle bends tighter</span>"))
        lines.append(f"<li>{text}</li>")
    cells = bends.get("cells_below_limit")
    if cells is not None:
        lines.append(f"<li>cells where a guide bends tighter than its min_bend_radius: "
                     f"<span class='{'bad' if cells else 'good'}'>{cells}</span></li>")
    return ("<h3>Fittings and bends</h3><p class='note'>What each guide puts on its start "
            "and end fittings (moment about that fitting's piece centre), largest over "
            f"{_e(over)}; and its tightest three-point bend radius over the same.</p>"
            f"{table}<ul>{''.join(lines)}</ul>")


def _folds_table(folds) -> str:
    if not folds:
        return ""
    head = ("<tr><th>#</th><th class='text'>guide</th><th>angle [deg]</th><th>branch</th>"
            "<th>lands on branch</th><th>energy released [J]</th><th>load jump [N]</th>"
            "<th class='text'>note</th></tr>")
    body = []
    for number, fold in enumerate(folds, start=1):
        body.append("<tr>" + "".join([
            f"<td>{number}</td>", f"<td class='text'>{_e(fold.get('guide', ''))}</td>",
            f"<td>{_cell(fold.get('angle_deg'), '.3f')}</td>",
            f"<td>{_cell(fold.get('branch_id'), 'd')}</td>",
            f"<td>{_cell(fold.get('lands_on_branch_id'), 'd')}</td>",
            f"<td>{_cell(fold.get('energy_released_J'), '.4g')}</td>",
            f"<td>{_cell(fold.get('load_jump_N'), '+.4g')}</td>",
            f"<td class='text'>{_e(fold.get('message') or '')}</td>"]) + "</tr>")
    return ("<h3>Folds</h3><p class='note'>Where a branch of minima ends as the angle moves on "
            "and the guide jumps to another branch; the numbers mark them in the guide "
            "pictures.</p>"
            f"<div class='scroll'><table>{head}{''.join(body)}</table></div>")


def _witness_fold(step) -> str:
    """One fold of a witness in words (plain text)."""
    landed = ("a branch not recorded" if step.get("to_branch") is None
              else f"branch {step['to_branch']}")
    return (f"fold at {step['angle_deg']:g} deg moving {step['moving']} from branch "
            f"{step['from_branch']} to {landed}"
            + (" (landing assumed: not found by the descent)"
               if step.get("landing") == "assumed" else ""))


def _envelope_section(envelope) -> str:
    """The design envelope: reachable branches per guide, the worst load, its witness."""
    if not envelope:
        return ""
    assembly = envelope.get("assembly", {})
    rows = []
    for name, guide in (envelope.get("guides") or {}).items():
        rows.append(
            f"<tr><td class='text'>{_e(name)}</td>"
            f"<td class='text'>{_e(', '.join(map(str, guide['start_branches'])) or '-')}</td>"
            f"<td class='text'>{_e(', '.join(map(str, guide['reachable_branches'])) or '-')}</td>"
            f"<td class='text'>"
            f"{_e(', '.join(map(str, guide['unreachable_stable_branches'])) or 'none')}</td>"
            "</tr>")
    notes = [note for guide in (envelope.get("guides") or {}).values()
             for note in guide.get("notes", []) + guide.get("assumed", [])]
    parts = [
        "<h3>Design envelope</h3>",
        (f"<p>Assembled at train {assembly.get('train_deg', 0):g} deg, elevation "
        f"{assembly.get('elevation_deg', 0):g} deg, each guide starts on its lowest minimum, "
        "stays on its branch as the mount slews and snaps only at a fold, onto the branch "
        "the energy descent finds. The branches this can reach are the only ones the guide "
        f"can be on. Assumed: {_e(envelope.get('assumption', ''))}</p>"),
        ("<table><tr><th class='text'>guide</th><th class='text'>assembled on branch</th>"
        "<th class='text'>reachable branches</th><th class='text'>unreachable stable "
        f"branches</th></tr>{''.join(rows)}</table>")]
    for model, figures in (envelope.get("models") or {}).items():
        worst = figures.get("max")
        if not worst:
            continue
        text = (f"Worst load the feed mechanism can see ({_e(model)} model): "
                f"<b>{worst['load_N']:.4f} N</b> at train {worst['train_deg']:g} deg, "
                f"elevation {worst['elevation_deg']:g} deg, lower guide on branch "
                f"{worst['lower_branch']}, upper guide on branch {worst['upper_branch']}")
        if "lowest_branch_total_load_N" in worst:
            text += (f"; the lowest-branch map shows {worst['lowest_branch_total_load_N']:.4f} N "
                     "there")
        text += "."
        if "cells_above_lowest" in figures:
            excess = figures.get("max_excess")
            text += (f" The envelope lies above the lowest-branch map at "
                     f"{figures['cells_above_lowest']} cells"
                     + (f", by up to {excess['excess_N']:.4f} N (train {excess['train_deg']:g} "
                        f"deg, elevation {excess['elevation_deg']:g} deg)" if excess else "")
                     + f", and below it at {figures['cells_below_lowest']} cells, where the "
                     "lowest minimum is a branch the guide cannot reach.")
        parts.append(f"<p>{text}</p>")
    route = envelope.get("witness_slew")
    if route and route.get("guides"):
        steps = []
        for guide in witness_guides(envelope):
            folds = "; ".join(_witness_fold(f) for f in guide.folds) or "no fold"
            steps.append(f"{_e(guide.guide)} guide ({_e(guide.axis)}): waypoints "
                         f"{_e(' → '.join(f'{w:g}' for w in guide.waypoints_deg))} deg "
                         f"({_e(folds)})" + (f". {_e(guide.note)}" if guide.note else ""))
        parts.append(
            "<p><b>Witness slew</b> (<code>witness_slew.csv</code>, "
            f"{route['points']} points; run it with <code>feedload path --trajectory "
            "witness_slew.csv</code>): from the assembly, "
            + "; then ".join(steps)
            + f". It ends at train {route['train_deg']:g} deg, elevation "
            f"{route['elevation_deg']:g} deg with {route['expected_total_load_N']:.4f} N.</p>")
    elif route and route.get("note"):
        parts.append(f"<p class='note'>{_e(route['note'])}</p>")
    if notes:
        parts.append("<ul>" + "".join(f"<li>{_e(n)}</li>" for n in notes) + "</ul>")
    return "".join(parts)


def _failed_list(summary) -> str:
    points = summary.get("failed_points") or []
    if not points:
        return ""
    items = "".join(f"<li>{_e(p.get('guide'))} guide at {p.get('angle_deg'):g} deg: "
                    f"{_e(p.get('message'))}</li>" for p in points[:200])
    more = (f"<li>... {len(points) - 200} more in summary.json</li>"
            if len(points) > 200 else "")
    return f"<h3>Failed points</h3><ul>{items}{more}</ul>"


def _guide_table(data, name) -> str:
    frame = data.guides[name].sort_values("angle_deg").reset_index(drop=True)
    ok = frame["ok"].astype(bool).to_numpy()
    extremes = set()
    if ok.any():
        loads = pd.to_numeric(frame["load_N"], errors="coerce")
        extremes = {int(loads.idxmax()), int(loads.idxmin())}
    shown = np.arange(len(frame))
    note = f"all {len(frame)} angles"
    if len(frame) > TABLE_ROWS:
        stride = math.ceil(len(frame) / TABLE_ROWS)
        keep = np.zeros(len(frame), dtype=bool)
        keep[::stride] = True
        keep[-1] = True
        keep[~ok] = True
        keep[list(extremes)] = True
        shown = np.flatnonzero(keep)
        note = (f"{shown.size} of {len(frame)} angles: every {stride}th, every failed angle "
                f"and the extremes; {name}.parquet holds them all")
    columns = [(c, label, spec) for c, label, spec in TABLE_COLUMNS if c in frame]
    head = "".join(f"<th class='{'text' if c == 'message' else ''}'>{label}</th>"
                   for c, label, _ in columns)
    records = frame.to_dict("records")
    body = []
    for i in shown:
        record = dict(records[i])
        gap = record.get("energy_gap_J")
        if gap is not None and np.isfinite(gap) and gap < TIE_GAP_J:
            record["energy_gap_J"] = "0 (tie)"   # two minima of equal energy, round-off
        css = "failed" if not ok[i] else ("extreme" if i in extremes else "")
        cells = "".join(
            f"<td class='{'text' if c == 'message' else ''}'>{_cell(record.get(c), spec)}</td>"
            for c, _, spec in columns)
        body.append(f"<tr class='{css}'>{cells}</tr>")
    axis = data.moves_with(name)
    return (f"<h3>{name.capitalize()} guide, against {axis}</h3>"
            f"<p class='note'>{_e(note)}. Reaction: force and moment (about the end piece's "
            "centre) that the guide puts on its end fitting, "
            f"{'ship' if name == 'lower' else 'turret'} frame. Highlighted: largest and "
            "smallest load; red: failed.</p>"
            f"<div class='scroll'><table><tr>{head}</tr>{''.join(body)}</table></div>")


def _figures(data, directory) -> str:
    plots = Path(directory) / "plots"
    captions = {
        "envelope.png": (
            "Top: the design value over the train x elevation grid, the worst load over the "
            "branches the guides can reach from the assembly, its largest cell starred. "
            "Bottom: the design value minus the lowest-branch total: red where a reachable "
            "branch loads the mechanism more than the lowest minimum, blue where the lowest "
            "minimum is a branch the guides cannot reach."),
        "loadmap.png": "Lowest-branch map (each guide on its lowest minimum; not the design "
                       "value): total load over the train x elevation grid, colour and "
                       "labelled contour lines in N, its largest load starred, failed cells "
                       "hatched" + ("; one panel per load model." if len(data.models) > 1
                                    else "."),
    }
    for name in GUIDES:
        captions[guide_plot_name(data, name)] = (
            f"{name.capitalize()} guide: load and elastic energy of the reported (lowest) "
            f"minimum against {data.moves_with(name)}, with every other minimum or branch the "
            "sweep found, bistable ranges and folds where known.")
    order = list(captions)
    attitudes = sorted(p.name for p in plots.glob("attitude_T*_E*.png")
                       if _drawn_from(p, data))
    extreme = headline_direction(data)
    design = sweep_design(data).get("load_N") is not None
    first = attitude_name(extreme[0], extreme[1]) if extreme else None
    if first in attitudes:
        attitudes.remove(first)
        attitudes.insert(0, first)
    parts = []
    for file_name in order + attitudes:
        path = plots / file_name
        if not _drawn_from(path, data):
            continue
        caption = captions.get(file_name)
        if caption is None:
            label = file_name[len("attitude_"):-len(".png")].replace("T", "train ", 1) \
                .replace("_E", " deg, elevation ", 1) + " deg"
            caption = (f"Attitude of both guides at {label} (ship frame, equal axis scales)"
                       + ((": the design value's cell (the shapes drawn are the lowest "
                           "minima there; the title names the design value's branches)."
                           if design else ": the direction of the largest lowest-branch "
                           "load (the sweep has no design value).")
                          if file_name == first else "."))
        parts.append(f"<figure><img alt='{_e(file_name)}' src='{_png_data_uri(path)}'>"
                     f"<figcaption>{_e(caption)}</figcaption></figure>")
    return "".join(parts) or "<p>No pictures.</p>"


def render_report(directory, data=None, limit=None) -> str:
    """The report of the sweep in ``directory`` as HTML text (pictures must exist)."""
    data = data or read_sweep(directory)
    directory = Path(directory)
    now = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    version = data.metadata.get("feedload_version", "?")
    summary_rows = "".join(f"<tr><th>{_e(k)}</th><td>{v}</td></tr>"
                           for k, v in _summary_rows(data))
    config_text = data.metadata.get("config") or "(not recorded)"
    return f"""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<meta name="feedload-run-id" content="{_e(data.run_id or '')}">
<title>feedload report: {_e(directory.resolve().name)}</title>
<style>{CSS}</style>
</head>
<body>
<h1>Feed load design review</h1>
<p class="meta">Sweep in <code>{_e(directory.resolve())}</code>; results by feedload
{_e(version)}, load model <b>{_e(data.model or '?')}</b>; report written {_e(now)} by feedload
{_e(__version__)}.</p>
<h2>Summary</h2>
<table class="summary">{summary_rows}</table>
{_limit_section(data, limit)}
{_failed_list(data.summary)}
{_folds_table(data.summary.get("folds"))}
{_envelope_section(data.summary.get("envelope"))}
{_fittings_section(data.summary)}
<h2>Pictures</h2>
{_figures(data, directory)}
<h2>Per-guide results</h2>
{''.join(_guide_table(data, name) for name in GUIDES)}
<h2>Config</h2>
<p class="note">The mount config the sweep ran with, as recorded in its Parquet metadata.</p>
<pre>{_e(config_text)}</pre>
</body>
</html>
"""


def attitude_scale(path):
    """The curvature scale top [1/m] an attitude PNG was drawn with (None: not recorded)."""
    from PIL import Image
    with Image.open(path) as image:
        value = image.info.get(CURVATURE_KEY)
    return None if value is None else float(value)


def _attitude_scales(directory, data):
    """Scales and (train, elevation) [deg] of the attitude pictures the report would show."""
    plots = Path(directory) / "plots"
    scales, directions = [], []
    for path in sorted(plots.glob("attitude_T*_E*.png")):
        if not _drawn_from(path, data):
            continue
        try:
            train, elevation = path.stem[len("attitude_T"):].split("_E")
            directions.append((float(train), float(elevation)))
        except ValueError:
            continue
        scales.append(attitude_scale(path))
    return scales, directions


def report_directions(directory, at=(), limit=None, data=None):
    """The attitude directions ((train, elevation) [deg]) whose pictures the report needs
    drawn, or None when the pictures in ``directory/plots/`` are fresh and enough.

    Drawn anew (with the standard pictures): for ``at`` or a ``limit``, when a standard
    picture is missing or of another sweep, or when the attitude pictures have different
    curvature scales (several plot runs). The attitude pictures of this sweep already
    there are drawn again with them, on one scale, so that the report keeps showing them.
    """
    directory = Path(directory)
    data = data or read_sweep(directory)
    at = list(at)
    scales, shown = _attitude_scales(directory, data)
    if not (at or limit is not None or len(set(scales)) > 1 or None in scales
            or not _fresh_plots(directory, data)):
        return None
    return attitude_directions(data, at + [d for d in shown if d not in at])


def write_report(directory, data=None, limit=None) -> Path:
    """Write ``directory/report.html`` from the sweep and the pictures in
    ``directory/plots/`` (drawn first: :func:`report_directions` tells which).

    Parameters
    ----------
    directory : path  Written by ``feedload sweep``
    data : SweepData or None  The sweep, when read already
    limit : float or None  Design limit of the total load [N]: pass or fail, and the cells
        above it

    Returns
    -------
    Path of report.html
    """
    directory = Path(directory)
    data = data or read_sweep(directory)
    return write_text(render_report(directory, data=data, limit=limit),
                      directory / "report.html")
