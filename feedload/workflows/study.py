"""Design studies: many full sweeps of one mount, with some config fields varied.

A study takes a base config and one or more ``--vary FIELD=VALUES`` options:

- ``FIELD`` is a dotted config path (``chain.speed``, ``guides.lower.pieces``,
  ``guides.upper.stiffness.bend_y``; a component of a vector field by its index,
  ``gravity.1``). It must exist in the base config, or be one of the optional fields
  (:data:`feedload.config.OPTIONAL_FIELDS`: ``chain.fixed_guide_force``, ``load_model``,
  ``gravity``, ``assembly.*``, ``guides.*.limits.*``).
  ``guides.*.pieces`` takes integers, ``load_model`` and ``guides.*.moves_with`` take their
  names, every other field takes numbers.
- ``VALUES`` is ``START:STOP:STEP`` (inclusive, like the grid ranges) or a comma list.

Several options form their Cartesian product, in the order given, the last varying fastest
(:func:`plan_study`). With ``sample=N`` a Latin hypercube of N points is drawn instead
(``scipy.stats.qmc.LatinHypercube(d, rng=seed)``): a range field takes continuous values in
``[START, STOP]`` (the step is ignored, ``START:STOP`` suffices; drawn values are rounded to
6 significant digits), integer fields and comma lists take one of their values, the
hypercube's coordinate picking the value's stratum.

Every variant is the base YAML with the varied fields replaced, validated by
:func:`feedload.config.parse_config` and by the reach check of ``feedload validate`` before
anything runs; an invalid one is reported with its reason and skipped.

Variant ids are ``v<index>-<hash>``: the index in the product (or sample) order, zero-padded
to at least 4 digits, and the first 6 hex digits of the SHA-1 of the varied values as JSON
(``[[field, value], ...]``). The same command gives the same ids, and ids sort in plan order.

Each variant runs a full sweep (:func:`feedload.workflows.sweep.run_sweep`). The work goes through
joblib on one of two backends, ``loky`` (local processes) or ``dask`` (a
``dask.distributed`` cluster), in one of two units: a whole *variant* per task (each sweep
single-threaded in its worker), or a *sweep* at a time with the solver's own work items
(the multi-starts at the anchor angles and the continuation walks, see
:mod:`feedload.solver.equilibrium`) spread over the workers, so that one large sweep also uses the
whole cluster. The solver's result does not depend on how its items are shared out, so the
results are identical for every backend, unit and worker count.

Files under the output directory ``DIR`` (all written atomically):

- ``study.json``: the plan (base config, varied fields, grid, model, every variant with
  its values, the invalid ones with their reasons);
- ``variants/<id>/``: ``config.yaml`` (the variant's config), the sweep's files
  ``loadmap.parquet lower.parquet upper.parquet attitudes.parquet branches.parquet
  summary.json`` (not with
  ``summary_only``), and ``row.json``, the variant's study row, written last: a variant is
  finished when its ``row.json`` exists, and a resumed study runs only the others. A
  variant's files are written as one set (:func:`feedload.io.atomic_set`) and carry one
  run id; a resume refuses a variant whose files disagree;
- ``study.parquet``: one row per valid variant, sorted by ``index`` (see
  :data:`METRIC_DOC` for the columns), written when every variant has finished;
- ``.feedload-lock`` while the study runs (:mod:`feedload.io.outdir`): a second study into
  ``DIR`` is refused.
"""

from __future__ import annotations

import contextlib
import copy
import hashlib
import itertools
import json
import logging
import math
import os
import shutil
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
import yaml

from feedload.config import (
    OPTIONAL_FIELDS,
    ConfigError,
    check_load_model,
    load_yaml,
    parse_config,
    step_count,
)
from feedload.io import write_text
from feedload.mount import GUIDES

OPTION = "--vary"
MAX_VALUES = 10_000      # values one --vary may give
MAX_VARIANTS = 100_000   # variants one study may have
SAMPLE_DIGITS = 6        # significant digits of a Latin hypercube draw

#: the study.parquet columns after ``variant_id``, ``index`` and the varied fields
METRIC_DOC = {
    "max_total_load_N": "largest total load over the map (the run's load model; capstan: "
                        "the tension at the automat)",
    "max_load_train_deg": "train angle of that cell",
    "max_load_elevation_deg": "elevation angle of that cell",
    "min_total_load_N": "smallest total load", "min_load_train_deg": "where",
    "min_load_elevation_deg": "where",
    "paper_max_total_load_N": "with the capstan model (or both): largest paper-model load",
    "capstan_max_total_load_N": "with the capstan model (or both): largest capstan tension",
    "capstan_max_train_deg": "where", "capstan_max_elevation_deg": "where",
    "slack_cells": "with the capstan model: cells where the belt goes slack",
    "lower_max_reaction_force_N": "largest |reaction force| on the lower guide's end fitting",
    "lower_max_reaction_force_angle_deg": "guide angle where it occurs",
    "lower_max_reaction_moment_Nm": "largest |reaction moment| on that fitting",
    "upper_max_reaction_force_N": "same, upper guide",
    "upper_max_reaction_force_angle_deg": "", "upper_max_reaction_moment_Nm": "",
    "lower_max_joint_deg": "largest joint angle of the lower guide over its angles",
    "upper_max_joint_deg": "same, upper guide",
    "max_joint_deg": "the larger of the two",
    "lower_limit_active": "a joint limit was active at some lower-guide angle",
    "upper_limit_active": "same, upper guide", "limit_active": "either",
    "lower_bistable_fraction": "share of the lower guide's angles with more than one minimum",
    "upper_bistable_fraction": "same, upper guide",
    "bistable_cell_fraction": "share of map cells where either guide has more than one minimum",
    "lower_failed_angles": "lower-guide angles without a certified minimum",
    "upper_failed_angles": "same, upper guide",
    "failed_cells": "map cells without a load",
    "wall_time_s": "wall time of the variant's sweep and metrics in its worker [s] (the only "
                   "column that differs between runs)",
}


class StudyError(Exception):
    """A user-facing problem with a study's output directory or backend (one line)."""


# ----------------------------------------------------------------------------- fields

_CHOICES = {"load_model": ("paper", "capstan"), "moves_with": ("train", "elevation")}
def _pattern(parts) -> tuple:
    parts = tuple(parts)
    return parts[:1] + ("*",) + parts[2:] if len(parts) > 1 and parts[0] == "guides" else parts


def _optional_keys(prefix) -> list[str]:
    pattern = _pattern(prefix)
    return [p[-1] for p in OPTIONAL_FIELDS if len(p) == len(pattern) + 1 and p[:-1] == pattern]


def _error(message) -> ConfigError:
    return ConfigError(OPTION, message)


def field_kind(data: dict, path: str) -> tuple[str, tuple]:
    """Kind of the config field at dotted ``path``: ``('int', ())``, ``('float', ())`` or
    ``('choice', options)``.

    ``data`` is the base config as a dict. Raises :class:`ConfigError` (field ``'--vary'``)
    for a path that is not in the config's schema, a section, a vector without a component,
    or a field that takes no numbers.
    """
    parts = path.split(".")
    if not path or any(not p for p in parts):
        raise _error(f"expected a dotted config path such as chain.speed, got {path!r}")
    node = data
    for i, key in enumerate(parts):
        prefix = ".".join(parts[:i])
        if node is None and OPTIONAL_FIELDS.get(_pattern(parts[:i])) == {}:
            node = {}  # e.g. 'limits: null'
        if isinstance(node, dict):
            if key in node:
                node = node[key]
            elif _pattern(parts[: i + 1]) in OPTIONAL_FIELDS:
                node = copy.deepcopy(OPTIONAL_FIELDS[_pattern(parts[: i + 1])])
            else:
                keys = list(node) + [k for k in _optional_keys(parts[:i]) if k not in node]
                where = f"{prefix} has" if prefix else "the config's top level has"
                raise _error(f"unknown field {path!r}: {where} {', '.join(map(str, keys))}")
        elif isinstance(node, list):
            if not (key.isdigit() and int(key) < len(node)):
                raise _error(f"{prefix} is a list of {len(node)} numbers: give a component "
                             f"0..{len(node) - 1}, e.g. {prefix}.{len(node) - 1}, got {key!r}")
            node = node[int(key)]
        else:
            if node is None:
                raise _error(f"{prefix} is not set in the config; set it there to vary "
                             f"a component of it")
            raise _error(f"unknown field {path!r}: {prefix} is a value, not a section")
    last = parts[-1]
    if isinstance(node, dict) or (node is None and OPTIONAL_FIELDS.get(_pattern(parts)) == {}):
        keys = list(node or {}) + [k for k in _optional_keys(parts) if k not in (node or {})]
        raise _error(f"{path} is a section, not a value: vary one of its fields "
                     f"({', '.join(map(str, keys))})")
    if isinstance(node, list) or (_pattern(parts) == ("guides", "*", "limits", "axial")):
        size = len(node) if isinstance(node, list) else 2
        raise _error(f"{path} is a list of {size} numbers: vary one component, "
                     f"e.g. {path}.{size - 1}")
    if _pattern(parts) in (("load_model",), ("guides", "*", "moves_with")):
        return "choice", _CHOICES[last]
    if last == "pieces" and parts[0] == "guides":
        return "int", ()
    if isinstance(node, (str, bool)):
        raise _error(f"{path} takes {_plain_repr(node)}, not a number: it cannot be varied")
    return "float", ()


def _plain_repr(value):
    return "true/false" if isinstance(value, bool) else f"text ({value!r})"


def set_field(data: dict, path: str, value) -> None:
    """Set dotted ``path`` of config dict ``data`` in place, creating optional sections."""
    parts = path.split(".")
    node = data
    for i, key in enumerate(parts[:-1]):
        if isinstance(node, list):
            node = node[int(key)]
            continue
        if node.get(key) is None:
            node[key] = copy.deepcopy(OPTIONAL_FIELDS.get(_pattern(parts[: i + 1]), {})) or {}
        node = node[key]
    last = parts[-1]
    if isinstance(node, list):
        node[int(last)] = value
    else:
        node[last] = value


# ----------------------------------------------------------------------------- --vary


@dataclass(frozen=True)
class Vary:
    """One ``--vary``: ``field``, its ``kind``, the ``values`` of the product and, for a
    range, its ``span`` ``(start, stop)`` (the Latin hypercube's interval)."""

    field: str
    kind: str
    values: tuple
    span: tuple | None
    text: str


def _value(text: str, kind: str, options: tuple, path: str):
    text = text.strip()
    if kind == "choice":
        if text not in options:
            raise _error(f"{path} takes one of {', '.join(options)}, got {text!r}")
        return text
    try:
        number = float(text)
    except ValueError:
        what = "integers" if kind == "int" else "numbers"
        raise _error(f"{path} takes {what}, got {text!r}") from None
    if not math.isfinite(number):
        raise _error(f"{path} takes finite numbers, got {text!r}")
    if kind == "int":
        if not number.is_integer():
            raise _error(f"{path} takes integers, got {text!r}")
        return int(number)
    return number


def parse_vary(text: str, data: dict, sampling: bool = False) -> Vary:
    """Parse one ``FIELD=VALUES`` against the base config dict ``data``.

    Raises :class:`ConfigError` with field ``'--vary'`` and a message naming the field:
    unknown field, type mismatch, malformed or empty range, empty or repeated list value.
    """
    path, equals, spec = text.partition("=")
    path, spec = path.strip(), spec.strip()
    if not equals:
        raise _error(f"expected FIELD=VALUES (e.g. chain.speed=3:4:0.5), got {text!r}")
    kind, options = field_kind(data, path)
    if not spec:
        raise _error(f"{path}: no values given (START:STOP:STEP or a comma list)")
    if ":" not in spec:
        items = spec.split(",")
        if any(not item.strip() for item in items):
            raise _error(f"{path}={spec}: empty value in the comma list")
        values = tuple(_value(item, kind, options, path) for item in items)
        repeated = sorted({str(v) for v in values if values.count(v) > 1})
        if repeated:
            raise _error(f"{path}={spec}: repeated value {', '.join(repeated)}")
        return Vary(path, kind, values, None, text)
    if kind == "choice":
        raise _error(f"{path} takes one of {', '.join(options)}: give a comma list, "
                     f"not a range")
    parts = spec.split(":")
    if not (len(parts) == 3 or (sampling and len(parts) == 2)):
        form = "START:STOP[:STEP]" if sampling else "START:STOP:STEP"
        raise _error(f"{path}: expected {form} or a comma list, got {spec!r}")
    numbers = [_value(p, kind, options, path) for p in parts]
    start, stop = numbers[0], numbers[1]
    if stop < start:
        raise _error(f"{path}={spec} is an empty range: stop {stop:g} < start {start:g}")
    if len(numbers) == 2:  # sampling only: the interval, nothing to enumerate
        values = (start, stop) if kind == "float" else tuple(range(start, stop + 1))
        return Vary(path, kind, tuple(dict.fromkeys(values)), (start, stop), text)
    step = numbers[2]
    if not step > 0:
        raise _error(f"{path}={spec}: step must be > 0, got {step:g}")
    count = step_count(start, stop, step)
    if count > MAX_VALUES:
        raise _error(f"{path}={spec} gives {count} values, more than {MAX_VALUES}")
    if kind == "int":
        values = tuple(range(start, stop + 1, step))
    else:
        values = tuple(float(v) for v in np.round(start + step * np.arange(count), 10))
    return Vary(path, kind, values, (start, stop), text)


# ----------------------------------------------------------------------------- the plan


@dataclass
class Variant:
    """One point of the study: ``values`` {field: value}, its config ``text`` (YAML),
    ``reason`` (why it is skipped; None for a valid variant) and ``config``, the text
    parsed (a Config; None when it does not parse)."""

    index: int
    id: str
    values: dict
    text: str
    reason: str | None = None
    config: object = field(default=None, repr=False, compare=False)


@dataclass
class Plan:
    """What a study will run (see :func:`plan_study`)."""

    config: object                    # the base Config
    varies: list
    variants: list
    train: object = None              # GridAxis overrides, or None
    elevation: object = None
    model: str | None = None
    sample: int | None = None
    seed: int | None = None
    design: str = ""                  # '2 x 3' or 'Latin hypercube of 8 (seed 0)'

    @property
    def valid(self) -> list:
        return [v for v in self.variants if v.reason is None]

    @property
    def invalid(self) -> list:
        return [v for v in self.variants if v.reason is not None]

    @property
    def fields(self) -> list[str]:
        return [v.field for v in self.varies]

    def model_name(self) -> str:
        """The load model for file metadata: the override, the base config's, or 'varies'."""
        if self.model:
            return self.model
        if "load_model" in self.fields:
            return "varies"
        return self.config.load_model

    def describe(self, summary_only=False) -> dict:
        """The plan as JSON-ready data (``study.json``); equal plans give equal results."""
        def axis(a):
            return None if a is None else [a.start, a.stop, a.step]
        return {
            "config": self.config.source_text, "config_path": self.config.source_path,
            "vary": [v.text for v in self.varies], "fields": self.fields,
            "design": self.design, "sample": self.sample, "seed": self.seed,
            "train": axis(self.train), "elevation": axis(self.elevation),
            "model": self.model, "summary_only": bool(summary_only),
            "variants": [{"id": v.id, "index": v.index, "values": v.values}
                         for v in self.valid],
            "invalid": [{"id": v.id, "index": v.index, "values": v.values, "reason": v.reason}
                        for v in self.invalid],
        }


def variant_id(index: int, values: dict, width: int = 4) -> str:
    """``v<index>-<6 hex digits of SHA-1 of the values>``, e.g. ``v0003-1f2e3d``."""
    digest = hashlib.sha1(json.dumps([[k, v] for k, v in values.items()]).encode()).hexdigest()
    return f"v{index:0{width}d}-{digest[:6]}"


def _draw(varies, sample, seed) -> list[tuple]:
    from scipy.stats import qmc
    try:
        sampler = qmc.LatinHypercube(d=len(varies), rng=seed)
    except TypeError:  # scipy < 1.15
        sampler = qmc.LatinHypercube(d=len(varies), seed=seed)
    unit = sampler.random(sample)
    points = []
    for row in unit:
        point = []
        for u, vary in zip(row, varies):
            if vary.kind == "float" and vary.span is not None:
                start, stop = vary.span
                point.append(float(f"{start + u * (stop - start):.{SAMPLE_DIGITS}g}"))
            else:
                point.append(vary.values[min(int(u * len(vary.values)), len(vary.values) - 1)])
        points.append(tuple(point))
    return points


def _reach_key(data, train, elevation) -> str:
    """What a variant's reach check depends on: guides, mount axes and the angles."""
    axes = [None if a is None else [a.start, a.stop, a.step] for a in (train, elevation)]
    return json.dumps([{k: data.get(k) for k in ("guides", "mount", "grid")}, axes],
                      sort_keys=True, default=str)


def _reach_problem(config, train, elevation) -> str | None:
    from feedload.workflows.reach import reach_report
    angles = {"train": (train or config.grid.train).values(),
              "elevation": (elevation or config.grid.elevation).values()}
    for row in reach_report(config, angles):
        if not row["reachable"]:
            return (f"{row['guide']} guide cannot reach its end at {row['moves_with']} "
                    f"{row['worst_angle_deg']:g} deg: end-to-end {row['distance_max_m']:.4f} m, "
                    f"available {row['available_m']:.4f} m")
    return None


def plan_study(config, varies, *, sample=None, seed=None, train=None, elevation=None,
               model=None) -> Plan:
    """Every variant of a study, each validated (config schema, then reach).

    Parameters
    ----------
    config : feedload.config.Config  The base config (its ``source_text`` is varied)
    varies : list of Vary or str  The ``--vary`` options, in order
    sample : int or None  Latin hypercube of this many points instead of the product
    seed : int or None  The hypercube's seed (default 0)
    train, elevation : GridAxis or None  Grid overrides for every variant
    model : {'paper', 'capstan', 'both'} or None  Load model override

    Raises
    ------
    ConfigError  (field ``'--vary'``) for a bad or repeated ``--vary``
    """
    data = load_yaml(config.source_text)
    varies = [v if isinstance(v, Vary) else parse_vary(v, data, sampling=sample is not None)
              for v in varies]
    if not varies:
        raise _error("give at least one --vary FIELD=VALUES")
    seen = set()
    for vary in varies:
        if vary.field in seen:
            raise _error(f"{vary.field} is varied twice")
        seen.add(vary.field)
    if sample is not None:
        if sample < 1:
            raise ConfigError("--sample", f"must be >= 1, got {sample}")
        if sample > MAX_VARIANTS:
            raise ConfigError("--sample", f"must be <= {MAX_VARIANTS}, got {sample}")
        seed = 0 if seed is None else seed
        points = _draw(varies, sample, seed)
        design = f"Latin hypercube of {sample} (seed {seed})"
    else:
        total = math.prod(len(v.values) for v in varies)
        if total > MAX_VARIANTS:
            raise _error(f"the product has {total} variants, more than {MAX_VARIANTS}")
        points = list(itertools.product(*(v.values for v in varies)))
        design = " x ".join(str(len(v.values)) for v in varies)
    width = max(4, len(str(len(points) - 1)))
    variants = []
    reach = {}  # reach check by its inputs: a study of chain.* checks the guides once
    for index, point in enumerate(points):
        values = {v.field: value for v, value in zip(varies, point)}
        variant_data = copy.deepcopy(data)
        for path, value in values.items():
            set_field(variant_data, path, value)
        text = yaml.safe_dump(variant_data, sort_keys=False)
        reason = variant_config = None
        try:
            variant_config = parse_config(text, config.source_path)
            check_load_model(variant_config, model)
        except ConfigError as err:
            reason = str(err)
        else:
            key = _reach_key(variant_data, train, elevation)
            if key not in reach:
                reach[key] = _reach_problem(variant_config, train, elevation)
            reason = reach[key]
        variants.append(Variant(index, variant_id(index, values, width), values, text, reason,
                                variant_config))
    return Plan(config=config, varies=varies, variants=variants, train=train,
                elevation=elevation, model=model, sample=sample, seed=seed, design=design)


# ----------------------------------------------------------------------------- metrics


def _plain(value):
    """numpy scalars as Python ones; NaN as None (JSON null)."""
    if isinstance(value, (np.bool_, bool)):
        return bool(value)
    if isinstance(value, (np.integer, int)):
        return int(value)
    if isinstance(value, (np.floating, float)):
        return None if math.isnan(value) else float(value)
    return value


def _argmax(values: np.ndarray) -> int | None:
    finite = np.where(np.isfinite(values), values, -np.inf)
    return int(np.argmax(finite)) if np.isfinite(finite).any() else None


def envelope(result) -> dict:
    """The study metrics of one :class:`feedload.workflows.sweep.SweepResult` (see :data:`METRIC_DOC`)."""
    summary, loadmap = result.summary, result.loadmap
    row = {}
    for key in ("max", "min"):
        extreme = summary.get(f"{key}_total_load") or {}
        row[f"{key}_total_load_N"] = extreme.get("load_N", math.nan)
        row[f"{key}_load_train_deg"] = extreme.get("train_deg", math.nan)
        row[f"{key}_load_elevation_deg"] = extreme.get("elevation_deg", math.nan)
    if "capstan" in result.models:
        ok = loadmap["ok"].to_numpy(dtype=bool)
        paper = result.mount.paper_total_load_N  # NaN where a guide failed
        row["paper_max_total_load_N"] = float(np.nanmax(paper)) if ok.any() else math.nan
        tension = np.where(ok, loadmap["tension_N"].to_numpy(dtype=float), np.nan)
        at = _argmax(tension)
        row["capstan_max_total_load_N"] = math.nan if at is None else float(tension[at])
        row["capstan_max_train_deg"] = (math.nan if at is None
                                        else float(loadmap["train_deg"].iloc[at]))
        row["capstan_max_elevation_deg"] = (math.nan if at is None
                                            else float(loadmap["elevation_deg"].iloc[at]))
        row["slack_cells"] = int(loadmap["slack"].sum())
    bistable = {}
    for name in GUIDES:
        frame = result.guides[name]
        ok = frame["ok"].to_numpy(dtype=bool)
        force = np.where(ok, np.sqrt(sum(frame[f"reaction_force_{a}_N"].to_numpy(dtype=float) ** 2
                                         for a in "xyz")), np.nan)
        moment = np.where(ok, np.sqrt(sum(frame[f"reaction_moment_{a}_Nm"].to_numpy(dtype=float)
                                          ** 2 for a in "xyz")), np.nan)
        at = _argmax(force)
        row[f"{name}_max_reaction_force_N"] = math.nan if at is None else float(force[at])
        row[f"{name}_max_reaction_force_angle_deg"] = (
            math.nan if at is None else float(frame["angle_deg"].iloc[at]))
        at = _argmax(moment)
        row[f"{name}_max_reaction_moment_Nm"] = math.nan if at is None else float(moment[at])
        joints = np.where(ok, frame["max_joint_deg"].to_numpy(dtype=float), np.nan)
        row[f"{name}_max_joint_deg"] = float(np.nanmax(joints)) if ok.any() else math.nan
        row[f"{name}_limit_active"] = bool(
            (frame.loc[ok, "active_limits"].astype(str) != "[]").any())
        bistable[name] = frame["n_minima"].to_numpy() > 1
        row[f"{name}_bistable_fraction"] = float(bistable[name].mean()) if len(frame) else 0.0
        row[f"{name}_failed_angles"] = int((~ok).sum())
    row["max_joint_deg"] = float(np.nanmax([row["lower_max_joint_deg"], row["upper_max_joint_deg"],
                                            -np.inf]))
    if not math.isfinite(row["max_joint_deg"]):
        row["max_joint_deg"] = math.nan
    row["limit_active"] = row["lower_limit_active"] or row["upper_limit_active"]
    lower_frac, upper_frac = row["lower_bistable_fraction"], row["upper_bistable_fraction"]
    # the map is the product of the guides' angles: a cell is bistable when either guide is
    row["bistable_cell_fraction"] = 1.0 - (1.0 - lower_frac) * (1.0 - upper_frac)
    row["failed_cells"] = int(summary["failed_cells"])
    return {key: _plain(value) for key, value in row.items()}


# ----------------------------------------------------------------------------- one variant


def _import_variant_modules() -> None:
    """What a worker needs to run a variant, imported (the study's workers start with it)."""
    import feedload.io.sweepdir  # noqa: F401
    import feedload.workflows.sweep  # noqa: F401


def solve_variant(variant_id, text, source_path=None, train=None, elevation=None, model=None,
                  keep_maps=True, workers=1, config=None) -> dict:
    """Run one variant's sweep (in a worker) and return its metrics, and its tables if
    ``keep_maps``. ``config``: ``text`` parsed, when the caller has it (else it is parsed
    here). An exception comes back as ``{'variant_id', 'error'}``, not raised."""
    start = time.perf_counter()
    try:
        from feedload.io.cache import remembered_entries
        from feedload.workflows.sweep import run_metadata, run_sweep
        if config is None:
            config = parse_config(text, source_path)
        with remembered_entries():  # the variants share guides: check each entry once
            result = run_sweep(config, train=train, elevation=elevation, model=model,
                               workers=workers, with_attitudes=keep_maps)
        metrics = envelope(result)
        result.summary.update(run_metadata(
            config, train, elevation,
            config_name=f"variants/{variant_id}/config.yaml (a variant of {source_path})"))
    except Exception as exc:  # noqa: BLE001 - reported per variant; the study goes on
        return {"variant_id": variant_id, "error": f"{type(exc).__name__}: {exc}",
                "traceback": traceback.format_exc()}
    out = {"variant_id": variant_id, "error": None, "metrics": metrics,
           "wall_time_s": round(time.perf_counter() - start, 3),
           "models": list(result.models), "summary": result.summary,
           "run_id": result.run_id}
    if keep_maps:
        from feedload.io.sweepdir import sweep_tables
        out["tables"] = sweep_tables(result)
    return out


# ----------------------------------------------------------------------------- files


def _write_text(path: Path, text: str) -> None:
    """Atomic text write (:func:`feedload.io.write_text`)."""
    write_text(text, path)


def _row(variant: Variant, outcome: dict) -> dict:
    row = {"variant_id": variant.id, "index": variant.index}
    row.update(variant.values)
    row.update(outcome["metrics"])
    row["wall_time_s"] = outcome["wall_time_s"]
    return row


#: a variant directory's own members besides a sweep's (``row.json`` last: it marks the
#: variant finished)
VARIANT_FILES = ("config.yaml", "row.json")


def write_variant(out: Path, variant: Variant, outcome: dict) -> dict:
    """Write a finished variant's files under ``out/variants/<id>/`` as one set
    (:func:`feedload.io.atomic_set`), ``row.json`` last, each with the run id."""
    from feedload.io import atomic_set, seal, write_json
    from feedload.io.sweepdir import DERIVED, SWEEP_FILES, stage_sweep
    directory = out / "variants" / variant.id
    row = _row(variant, outcome)
    with atomic_set(directory, replaces=SWEEP_FILES + DERIVED + VARIANT_FILES) as staged:
        _write_text(staged.path("config.yaml"), variant.text)
        tables = outcome.get("tables")
        if tables is not None:
            models = outcome["models"]
            stage_sweep(staged, tables, outcome["summary"],
                        "both" if len(models) > 1 else models[0], variant.text,
                        outcome["run_id"])
        write_json(seal({"variant_id": variant.id, "index": variant.index,
                         "values": variant.values, "run_id": outcome["run_id"], "row": row}),
                   staged.path("row.json"))
    return row


def finished_rows(out: Path, plan: Plan) -> dict:
    """{variant id: study row} of the plan's variants whose ``row.json`` exists and matches."""
    from feedload.io import seal_holds
    from feedload.io.sweepdir import (
        SUMMARY,
        SweepDirError,
        changed_since_written,
        check_digests,
        check_run_ids,
        member_run_ids,
        read_json,
    )
    rows = {}
    for variant in plan.valid:
        directory = out / "variants" / variant.id
        path = directory / "row.json"
        try:
            stored = json.loads(path.read_text())
        except (OSError, ValueError):
            continue
        if not (isinstance(stored, dict) and isinstance(stored.get("row"), dict)):
            continue
        if stored.get("values") == variant.values and stored.get("index") == variant.index:
            try:  # the variant's files must be of the run its row describes, as written
                if not seal_holds(stored):
                    raise changed_since_written(path)
                check_run_ids(directory, {**member_run_ids(directory),
                                          "row.json": stored.get("run_id")})
                if (directory / SUMMARY).is_file():
                    check_digests(directory, read_json(directory / SUMMARY))
            except SweepDirError as err:
                raise StudyError(f"--resume: {err}") from None
            rows[variant.id] = stored["row"]
    return rows


def check_output(out, plan: Plan, *, resume=False, overwrite=False,
                 summary_only=False) -> dict:
    """Check the output directory (reading only); the finished rows to keep.

    Raises :class:`StudyError` when ``out`` holds another study and neither flag is given,
    or when ``resume`` meets a study with a different plan.
    """
    from feedload.io.outdir import check_existing, check_not_a_file
    out = check_not_a_file(out)
    plan_file = out / "study.json"
    present = [n for n in ("study.json", "study.parquet", "variants") if (out / n).exists()]
    check_existing(out, present, resume=resume, overwrite=overwrite, resumable=True,
                   what="study", replace_hint="pass --resume to finish it or --overwrite to "
                   "start again")
    if not (resume and plan_file.exists()) or overwrite:
        return {}
    try:
        earlier = json.loads(plan_file.read_text())
    except ValueError:
        raise StudyError(f"{plan_file} is not readable JSON; pass --overwrite to start "
                         "again") from None
    now = json.loads(json.dumps(plan.describe(summary_only)))
    differ = [key for key in now if key not in ("config_path", "vary")
              and earlier.get(key) != now[key]]
    if differ:
        raise StudyError(f"--resume: {out} holds a different study (it differs in "
                         f"{', '.join(differ)}); use another -o or --overwrite")
    return finished_rows(out, plan)


def start_output(out, plan: Plan, *, overwrite=False, summary_only=False) -> None:
    """Create the output directory (with ``overwrite``, delete an earlier study's
    ``study.json``, ``study.parquet`` and ``variants/`` first) and write ``study.json``."""
    from feedload.io import write_json
    out = Path(out)
    if overwrite:
        for name in ("study.json", "study.parquet", "variants"):
            target = out / name
            if target.is_dir():
                shutil.rmtree(target)
            elif target.exists():
                target.unlink()
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise StudyError(f"cannot create {out}: {err.strerror}") from None
    write_json(plan.describe(summary_only), out / "study.json")


def _units(columns) -> dict:
    units = {}
    for column in columns:
        if column.endswith("_N"):
            units[column] = "N"
        elif column.endswith("_Nm"):
            units[column] = "N m"
        elif column.endswith("_deg"):
            units[column] = "deg"
        elif column.endswith("_s"):
            units[column] = "s"
        elif column.endswith(("_fraction", "_cells", "_angles")):
            units[column] = "1"
    return units


def study_table(plan: Plan, rows: dict) -> pd.DataFrame:
    """The study rows in plan order, one per finished variant."""
    ordered = [rows[v.id] for v in plan.valid if v.id in rows]
    table = pd.DataFrame(ordered)
    if len(table):
        table = table.sort_values("index", kind="stable").reset_index(drop=True)
    return table


def write_study_table(out: Path, plan: Plan, table: pd.DataFrame) -> Path:
    """``out/study.parquet`` with the plan in its metadata."""
    from feedload.io import file_metadata, write_table
    extra = {"study": {k: v for k, v in plan.describe().items() if k != "config"}}
    meta = file_metadata(plan.model_name(), plan.config.source_text, _units(table.columns),
                         extra)
    return write_table(table, out / "study.parquet", meta)


# ----------------------------------------------------------------------------- backends


class Workers:
    """The joblib backend a study runs on: ``loky`` or ``dask`` (see :func:`run_study`)."""

    def __init__(self, backend="loky", scheduler=None, n_jobs=None):
        if backend not in ("loky", "dask"):
            raise StudyError(f"--backend: must be loky or dask, got {backend!r}")
        if scheduler and backend != "dask":
            raise StudyError("--scheduler needs --backend dask")
        if n_jobs is not None and n_jobs != -1 and n_jobs < 1:
            raise StudyError(f"--jobs: must be >= 1 (or -1 for every core), got {n_jobs}")
        self.backend, self.scheduler = backend, scheduler
        self.requested = None if n_jobs in (None, -1) else int(n_jobs)
        self.n_jobs = self.requested or (os.cpu_count() or 1)
        self._stack = contextlib.ExitStack()
        self.client = None
        if backend == "dask":
            import importlib.util
            if importlib.util.find_spec("distributed") is None:
                raise StudyError("--backend dask needs dask.distributed: "
                                 "pip install 'feedload[dask]'")

    def __enter__(self):
        if self.backend == "dask":
            try:
                from dask.distributed import Client, LocalCluster
            except ImportError:
                raise StudyError("--backend dask needs dask.distributed: "
                                 "pip install 'feedload[dask]'") from None
            try:
                if self.scheduler:
                    self.client = self._stack.enter_context(Client(self.scheduler,
                                                                   timeout="10s"))
                else:
                    cluster = self._stack.enter_context(LocalCluster(
                        n_workers=self.n_jobs, threads_per_worker=1, processes=True,
                        dashboard_address=None, silence_logs=logging.ERROR))
                    self.client = self._stack.enter_context(Client(cluster))
            except OSError as err:
                self._stack.close()
                raise StudyError(f"--scheduler {self.scheduler}: cannot connect: {err}") \
                    from None
            threads = sum(self.client.nthreads().values())
            self.n_jobs = min(self.requested, threads) if self.requested else max(threads, 1)
        return self

    def __exit__(self, *exc):
        self._stack.close()
        return False

    def describe(self) -> str:
        if self.backend == "loky":
            return f"loky, {self.n_jobs} local worker{'s' * (self.n_jobs != 1)}"
        where = self.scheduler or "a LocalCluster"
        return f"dask on {where}, {self.n_jobs} worker thread{'s' * (self.n_jobs != 1)}"

    def solver_workers(self):
        """What a sweep's own work items run on, as its ``workers``: for loky the job
        count (local threads), for dask a map over the cluster's tasks."""
        if self.backend != "dask":
            return self.n_jobs
        n_jobs = self.n_jobs

        def on_cluster(function, items):
            import joblib
            from joblib import Parallel, delayed
            with joblib.parallel_config(backend="dask"):
                return Parallel(n_jobs=n_jobs)(delayed(function)(item) for item in items)

        return on_cluster

    def start_workers(self):
        """Start the local worker processes now, in the background: they import what a
        variant needs while the parent solves the shared guides. Returns a thread to join
        before the first :meth:`imap` (None for dask, whose workers are up already)."""
        if self.backend != "loky" or self.n_jobs < 2:
            return None
        import threading

        from joblib import Parallel, delayed

        def boot():
            Parallel(n_jobs=self.n_jobs, backend="loky")(
                delayed(_import_variant_modules)() for _ in range(self.n_jobs))

        thread = threading.Thread(target=boot, name="feedload-study-workers", daemon=True)
        thread.start()
        return thread

    def imap(self, function, calls):
        """``function(*args, **kwargs)`` for each ``(args, kwargs)``, results as they finish."""
        import joblib
        from joblib import Parallel, delayed
        major, minor = (int(p) for p in joblib.__version__.split(".")[:2])
        order = "generator_unordered" if (major, minor) >= (1, 4) else "generator"
        tasks = (delayed(function)(*args, **kwargs) for args, kwargs in calls)
        if self.backend == "dask":
            with joblib.parallel_config(backend="dask"):
                yield from Parallel(n_jobs=self.n_jobs, return_as=order)(tasks)
        else:
            yield from Parallel(n_jobs=self.n_jobs, backend="loky", return_as=order)(tasks)


# ----------------------------------------------------------------------------- the study


@dataclass
class StudyOutcome:
    """What :func:`run_study` did: the ``table`` (study.parquet's rows), the ids ``ran`` now
    and ``reused`` from an earlier run, and ``errors`` {id: message}."""

    table: pd.DataFrame
    ran: list = field(default_factory=list)
    reused: list = field(default_factory=list)
    errors: dict = field(default_factory=dict)
    unit: str = ""
    workers: str = ""
    path: Path | None = None


def values_text(values: dict) -> str:
    return " ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}"
                    for k, v in values.items())


#: a study of at most this many pending variants whose guides are all shared runs them in
#: its own process (unit 'auto', local workers): each is then a cache read, its loads and
#: its files, about 0.08 s (feedload.workflows.derived), and starting worker processes
#: costs more. Measured on 2 cores with the example's chain.speed: 33 variants 6.6 to 7.4 s
#: in process against 8.4 to 9.4 s on 2 workers; at 65 they were even (10.8 against 11.0 s).
SMALL_SHARED_STUDY = 64


def _shared_guides(plan, pending) -> tuple[list, bool]:
    """The guide solves ((problem, angles, options)) that two or more pending variants share
    (a study of chain.*, gravity or load_model shares them all), and whether every guide of
    every pending variant is among them. ([], False) without the solve cache."""
    from feedload.io.cache import branches_key, enabled
    from feedload.workflows.sweep import guide_solves
    if not enabled() or len(pending) < 2:
        return [], False
    calls, users = {}, {}
    for variant in pending:
        config = variant.config if variant.config is not None else parse_config(
            variant.text, plan.config.source_path)
        for problem, angles, options in guide_solves(config, plan.train,
                                                     plan.elevation).values():
            key = branches_key(problem, angles, **options)
            calls[key] = (problem, angles, options)
            users[key] = users.get(key, 0) + 1
    shared = [calls[key] for key in calls if users[key] > 1]
    return shared, len(shared) == len(calls)


def _solve_shared_guides(shared, pool, echo):
    """Solve once, into the solve cache, the ``shared`` guides (:func:`_shared_guides`); the
    variants then read them."""
    from feedload.io.cache import cached_branches
    if shared:
        echo(f"solving {len(shared)} guide{'s' * (len(shared) != 1)} shared by several "
             "variants once")
    for problem, angles, options in shared:
        cached_branches(problem, angles, workers=pool.solver_workers(), **options)


def _auto_unit(pending, pool, all_shared) -> str:
    """The work unit 'auto' takes: 'sweep' (one variant at a time, in this process, its
    solver work on the workers) for a small study of shared guides on local workers
    (SMALL_SHARED_STUDY) or when fewer variants are pending than there are workers, else
    'variant'."""
    if pool.backend == "loky" and all_shared and len(pending) <= SMALL_SHARED_STUDY:
        return "sweep"
    return "variant" if len(pending) >= pool.n_jobs else "sweep"


def run_study(plan: Plan, out, *, backend="loky", scheduler=None, workers=None, unit="auto",
              summary_only=False, resume=False, overwrite=False, echo=None,
              progress=None) -> StudyOutcome:
    """Run every valid variant of ``plan`` not yet finished in ``out`` and write the study.

    Parameters
    ----------
    plan : Plan  From :func:`plan_study`
    out : path  Output directory
    backend : {'loky', 'dask'}
    scheduler : str or None  dask scheduler address; None starts a LocalCluster of
        ``workers`` single-threaded worker processes
    workers : int or None  Workers (None or -1: every local core; with a scheduler, every
        worker thread of the cluster)
    unit : {'auto', 'variant', 'sweep'}  Work unit: one variant per task, or one sweep at a
        time with its solver work spread over the workers; 'auto' takes 'variant' when at
        least as many variants are pending as there are workers
    summary_only : bool  Keep only each variant's row, not its maps
    resume : bool  Keep the finished variants of an earlier run of the same plan
    overwrite : bool  Delete an earlier study in ``out`` first
    echo : callable(str) or None  Progress lines
    progress : callable(done, total) or None  Called as each pending variant finishes

    Raises
    ------
    StudyError
    """
    echo = echo or (lambda line: None)
    if unit not in ("auto", "variant", "sweep"):
        raise StudyError(f"--unit: must be auto, variant or sweep, got {unit!r}")
    if not plan.valid:
        raise StudyError("no valid variant to run")
    from feedload.io.outdir import check_not_a_file, claim
    out = check_not_a_file(out)
    pool = Workers(backend, scheduler, workers)   # checks options before touching files
    check_output(out, plan, resume=resume, overwrite=overwrite, summary_only=summary_only)
    with claim(out, notify=echo):  # one study at a time in ``out``
        return _run_study(plan, out, pool, unit=unit, summary_only=summary_only,
                          resume=resume, overwrite=overwrite, echo=echo, progress=progress)


def _run_study(plan, out, pool, *, unit, summary_only, resume, overwrite, echo,
               progress=None):
    done = check_output(out, plan, resume=resume, overwrite=overwrite,
                        summary_only=summary_only)
    pending = [v for v in plan.valid if v.id not in done]
    outcome = StudyOutcome(table=pd.DataFrame(), reused=[v.id for v in plan.valid
                                                         if v.id in done])
    if resume:
        echo(f"resume: {len(outcome.reused)} of {len(plan.valid)} variants finished earlier"
             + (f" ({', '.join(outcome.reused)})" if outcome.reused else "")
             + f"; running {len(pending)}")
    rows = dict(done)
    by_id = {v.id: v for v in plan.valid}

    def finish(result):
        variant = by_id[result["variant_id"]]
        if progress is not None:
            progress(len(outcome.ran) + len(outcome.errors) + 1, len(pending))
        if result["error"]:
            outcome.errors[variant.id] = result["error"]
            echo(f"  {variant.id}  {values_text(variant.values)}  ERROR {result['error']}")
            return
        rows[variant.id] = write_variant(out, variant, result)
        outcome.ran.append(variant.id)
        row = rows[variant.id]
        echo(f"  ran {variant.id}  {values_text(variant.values)}  "
             f"{_max_load_text(row, result['models'])}  failed cells {row['failed_cells']}  ({row['wall_time_s']:.1f} s)")

    if not pending:
        start_output(out, plan, overwrite=overwrite, summary_only=summary_only)
    else:
        with pool:  # connect first: a cluster that is not there leaves no files
            start_output(out, plan, overwrite=overwrite, summary_only=summary_only)
            outcome.workers = pool.describe()
            shared, all_shared = _shared_guides(plan, pending)
            chosen = unit if unit != "auto" else _auto_unit(pending, pool, all_shared)
            outcome.unit = chosen
            echo(f"running {len(pending)} variant{'s' * (len(pending) != 1)} on "
                 f"{outcome.workers}, one {chosen} per work unit")
            common = {"source_path": plan.config.source_path, "train": plan.train,
                      "elevation": plan.elevation, "model": plan.model,
                      "keep_maps": not summary_only}
            booting = pool.start_workers() if chosen == "variant" else None
            _solve_shared_guides(shared, pool, echo)
            if booting is not None:
                booting.join()
            if chosen == "variant":
                calls = [((v.id, v.text), {**common, "workers": 1, "config": v.config})
                         for v in pending]
                for result in pool.imap(solve_variant, calls):
                    finish(result)
            else:
                for v in pending:
                    finish(solve_variant(v.id, v.text, workers=pool.solver_workers(),
                                         config=v.config, **common))
    outcome.table = study_table(plan, rows)
    if len(outcome.table):
        outcome.path = write_study_table(out, plan, outcome.table)
    return outcome


# ----------------------------------------------------------------------------- reports


def _num(value, spec=".4g") -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "-"
    return format(value, spec)


def _max_load_text(row, models) -> str:
    """'max total load 410.76 N', or with several models each labelled: 'max total load
    (paper) 410.76 N, (capstan) 1019.90 N'."""
    if len(models) == 1:
        return f"max total load ({models[0]}) {_num(row.get('max_total_load_N'), '.2f')} N"
    return "max total load " + ", ".join(
        f"({model}) {_num(row.get(f'{model}_max_total_load_N'), '.2f')} N" for model in models)


def format_table(plan: Plan, table: pd.DataFrame) -> str:
    """The study as a text table: varied values, load extremes and where, failures."""
    columns = [("variant", "variant_id", "s")]
    columns += [(f, f, "g") for f in plan.fields]
    columns += [("max load [N]", "max_total_load_N", ".2f"),
                ("at train/elev [deg]", None, ""),
                ("min load [N]", "min_total_load_N", ".2f")]
    if "capstan_max_total_load_N" in table:
        columns += [("paper max [N]", "paper_max_total_load_N", ".2f"),
                    ("capstan max [N]", "capstan_max_total_load_N", ".2f")]
    columns += [("max joint [deg]", "max_joint_deg", ".2f"),
                ("limit", "limit_active", ""),
                ("bistable", "bistable_cell_fraction", ".2f"),
                ("failed", "failed_cells", "d")]
    cells = []
    for record in table.to_dict("records"):
        line = []
        for _, key, spec in columns:
            if key is None:
                line.append(f"{_num(record.get('max_load_train_deg'), 'g')}/"
                            f"{_num(record.get('max_load_elevation_deg'), 'g')}")
            elif isinstance(record.get(key), (bool, np.bool_)):
                line.append("yes" if record[key] else "no")
            elif spec == "s" or isinstance(record.get(key), str):
                line.append(str(record[key]))
            else:
                line.append(_num(record.get(key), spec))
        cells.append(line)
    widths = [max([len(title)] + [len(c[i]) for c in cells]) for i, (title, _, _) in
              enumerate(columns)]
    text = ["  ".join(t.rjust(w) if i else t.ljust(w)
                      for i, ((t, _, _), w) in enumerate(zip(columns, widths)))]
    for line in cells:
        text.append("  ".join(c.rjust(w) if i else c.ljust(w)
                              for i, (c, w) in enumerate(zip(line, widths))))
    return "\n".join(text)


#: axis names with units of the study columns and of the fields most often varied
AXIS_NAMES = {
    "max_total_load_N": "largest total load [N]", "min_total_load_N": "smallest total load [N]",
    "paper_max_total_load_N": "largest total load, paper model [N]",
    "capstan_max_total_load_N": "largest belt tension, capstan model [N]",
    "chain.speed": "chain speed v [m/s]", "chain.linear_density": "chain density rho [kg/m]",
    "chain.friction": "friction coefficient f [-]",
    "chain.fixed_guide_force": "fixed guide force F_f [N]",
    "max_joint_deg": "largest joint angle [deg]",
}
#: units of the last word of a dotted config field, for the fields not in AXIS_NAMES
FIELD_UNITS = {"pieces": "-", "piece_length": "m", "bend_x": "N m/rad", "bend_y": "N m/rad",
               "twist": "N m/rad", "axial": "N/m", "start": "deg", "stop": "deg",
               "step": "deg"}


def axis_name(column: str) -> str:
    """A study column or varied field as an axis label with its unit."""
    if column in AXIS_NAMES:
        return AXIS_NAMES[column]
    unit = FIELD_UNITS.get(column.rsplit(".", 1)[-1])
    return f"{column} [{unit}]" if unit else column


def plot_study(directory, metric="max_total_load_N", output=None, limit=None) -> list[Path]:
    """Draw ``metric`` of a study against each varied field, and a 2D map when two vary.

    Reads ``directory/study.parquet`` and writes ``study-<metric>.png`` there (or to
    ``output``); returns the written paths. Needs matplotlib. ``limit``: a design limit of
    the metric [N], drawn as a line. With both load models, each model's maximum is drawn.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure  # not pyplot: the user's backend is left alone

    from feedload.io import atomic_path
    from feedload.io.sweepdir import read_table, table_metadata
    directory = Path(directory)
    path = directory / "study.parquet"
    table = read_table(path)
    fields = (table_metadata(path).get("study") or {}).get("fields")
    if not isinstance(fields, list) or not all(f in table for f in fields):
        raise StudyError(f"{path} does not name its varied fields in its metadata; run the "
                         "study again to write it")
    if metric not in table:
        raise StudyError(f"{path} has no column {metric!r}")
    numeric = [f for f in fields if pd.api.types.is_numeric_dtype(table[f])]
    two_d = len(numeric) == 2
    panels = len(fields) + (1 if two_d else 0)
    figure = Figure(figsize=(4.2 * panels, 3.6))
    FigureCanvasAgg(figure)
    axes = figure.subplots(1, panels, squeeze=False)
    # with both models, the maximum of each (the metric column holds the first model's)
    models = [(f"{m}_max_total_load_N", f"{m} model") for m in ("paper", "capstan")
              if metric == "max_total_load_N" and f"{m}_max_total_load_N" in table
              and table[f"{m}_max_total_load_N"].notna().any()]
    curves = models if len(models) == 2 else [(metric, None)]
    for ax, name in zip(axes[0], fields):
        others = [f for f in fields if f != name]
        for column, model in curves:
            style = "o-" if model != "capstan model" else "s--"
            if len(others) == 1 and table[others[0]].nunique() <= 8:
                for level, group in table.groupby(others[0], sort=True):
                    group = group.sort_values(name)
                    text = (f"{others[0]}={level:g}" if isinstance(level, float)
                            else f"{others[0]}={level}")
                    ax.plot(group[name], group[column], style,
                            label=text + (f", {model}" if model else ""))
            else:
                ordered = table.sort_values(name)
                ax.plot(ordered[name], ordered[column], style if not others else style[0],
                        label=model)
        if limit is not None:
            ax.axhline(limit, color="#b2182b", lw=1.4, ls="--",
                       label=f"design limit {limit:g} N")
        if ax.get_legend_handles_labels()[1]:
            ax.legend(fontsize=7)
        ax.set_xlabel(axis_name(name))
        ax.set_ylabel(axis_name(metric))
        ax.grid(True, alpha=0.3)
    if two_d:
        ax = axes[0][-1]
        x, y = numeric
        grid = table.pivot_table(index=y, columns=x, values=metric)
        if grid.notna().all().all() and grid.size == len(table):
            mesh = ax.pcolormesh(grid.columns, grid.index, grid.to_numpy(), shading="nearest")
        else:
            mesh = ax.scatter(table[x], table[y], c=table[metric])
        bar = figure.colorbar(mesh, ax=ax, label=axis_name(metric))
        if limit is not None and grid.notna().all().all() and grid.size == len(table):
            ax.contour(grid.columns, grid.index, grid.to_numpy(), levels=[limit],
                       colors="#b2182b", linestyles="--")
            bar.ax.axhline(limit, color="#b2182b", lw=2)
        ax.set_xlabel(axis_name(x))
        ax.set_ylabel(axis_name(y))
    figure.suptitle(f"{axis_name(metric)}: {directory}"
                    + (f" (design limit {limit:g} N dashed)" if limit is not None else ""),
                    fontsize=9)
    figure.tight_layout()
    target = Path(output) if output else directory / f"study-{metric}.png"
    with atomic_path(target) as temporary:
        figure.savefig(temporary, format="png", dpi=120)
    return [target]
