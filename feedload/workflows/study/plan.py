"""The plan of a study: every variant of the base config, each validated before anything runs."""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
from dataclasses import dataclass, field

import yaml

from feedload import arguments
from feedload.config import ConfigError, check_load_model, parse_config
from feedload.config.mapping import text_data
from feedload.mount import check_train_independent_upper
from feedload.workflows.study.fields import set_field, vary_error
from feedload.workflows.study.vary import Vary, parse_vary

MAX_VARIANTS = 100_000   # variants one study may have
SAMPLE_DIGITS = 6        # significant digits of a Latin hypercube draw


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

    def shaped_guides(self) -> dict[str, tuple]:
        """{varied field: the guides whose shapes it changes in some valid variant}
        (:func:`feedload.mount.guides_shaped_by` of each variant's config: a field such as
        ``ship.heel`` shapes a guide only where that guide has mass). Variants that differ
        only in fields that shape no guide share its solve."""
        from feedload.mount import GUIDES, guides_shaped_by
        shaped = {}
        for name in self.fields:
            found = set()
            for variant in self.valid:
                found.update(guides_shaped_by(variant.config, name))
            shaped[name] = tuple(g for g in GUIDES if g in found)
        return shaped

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
            "config": self.config.canonical_text, "config_path": self.config.source_path,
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


def _plan_arguments(config, varies, sample, seed, train, elevation, model) -> tuple:
    """:func:`plan_study`'s arguments checked (:mod:`feedload.arguments`): (config, varies
    as a list, train, elevation as GridAxis or None)."""
    config = arguments.config(config)
    if isinstance(varies, (str, Vary)):
        varies = [varies]
    if not isinstance(varies, (list, tuple)) or not all(isinstance(v, (str, Vary))
                                                        for v in varies):
        raise arguments.ArgumentError("varies", "must be a list of 'FIELD=VALUES' texts (as "
                                      "--vary takes them) or Vary records, got "
                                      f"{arguments.shown(varies)}")
    check_sample(sample, "sample", seed, "seed")
    arguments.model(model)
    return (config, list(varies), arguments.grid_axis(train, "train"),
            arguments.grid_axis(elevation, "elevation"))


def check_sample(sample, sample_name, seed, seed_name) -> None:
    """A Latin hypercube's size (1..MAX_VARIANTS, or None) and seed (an integer >= 0, or
    None; only with a size): the rule of ``--sample``/``--seed`` and of plan_study's."""
    if sample is not None:
        arguments.integer(sample, sample_name, 1, MAX_VARIANTS)
    if seed is not None:
        if sample is None:
            raise arguments.ArgumentError(seed_name, f"needs {sample_name}")
        arguments.integer(seed, seed_name, 0)


def plan_study(config, varies, *, sample=None, seed=None, train=None, elevation=None,
               model=None) -> Plan:
    """Every variant of a study, each validated (config schema, then reach).

    Parameters
    ----------
    config : feedload.config.Config  The base config (its values,
        :meth:`~feedload.config.Config.to_dict`, are varied)
    varies : list of Vary or str  The ``--vary`` options, in order
    sample : int or None  Latin hypercube of this many points instead of the product
    seed : int or None  The hypercube's seed (default 0)
    train, elevation : GridAxis or None  Grid overrides for every variant
    model : {'paper', 'capstan', 'both'} or None  Load model override

    Raises
    ------
    ConfigError  (field ``'--vary'``) for a bad or repeated ``--vary``
    feedload.errors.ArgumentError  an argument of another type or out of its range
    """
    config, varies, train, elevation = _plan_arguments(config, varies, sample, seed, train,
                                                       elevation, model)
    data = config.to_dict()
    varies = [v if isinstance(v, Vary) else parse_vary(v, data, sampling=sample is not None)
              for v in varies]
    if not varies:
        raise vary_error("give at least one --vary FIELD=VALUES")
    seen = set()
    for vary in varies:
        if vary.field in seen:
            raise vary_error(f"{vary.field} is varied twice")
        seen.add(vary.field)
    if sample is not None:
        seed = 0 if seed is None else seed
        points = _draw(varies, sample, seed)
        design = f"Latin hypercube of {sample} (seed {seed})"
    else:
        total = math.prod(len(v.values) for v in varies)
        if total > MAX_VARIANTS:
            raise vary_error(f"the product has {total} variants, more than {MAX_VARIANTS}")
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
        # written as the canonical text is: a massless variant's file is what it was
        text = yaml.safe_dump(text_data(variant_data), sort_keys=False)
        reason = variant_config = None
        try:
            variant_config = parse_config(text, config.source_path)
            check_load_model(variant_config, model)
            check_train_independent_upper(variant_config, "a study's variant")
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
