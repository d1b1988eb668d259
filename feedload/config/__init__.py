"""A feedload mount configuration: its records, their rules, reading it from YAML, building
and changing it in code, and its canonical text.

The schema is documented by the packaged example (:func:`example_config_path`) and
docs/config.md. Every problem is reported as a :class:`ConfigError` naming the dotted path
of the offending field; the first problem in document order is the one reported. A config
built in code (:meth:`Config.from_dict`, :meth:`Config.with_values`, or the records
themselves) is checked by the same rules and refused with the same line.

Modules: :mod:`~feedload.config.rules` (the rules, each once, and :class:`ConfigError`),
:mod:`~feedload.config.records` (the records, which apply them when built),
:mod:`~feedload.config.mapping` (plain data, changes by path, the canonical text) and
:mod:`~feedload.config.files` (YAML text and files, the CLI's ranges).
"""

from __future__ import annotations

from feedload.config.files import (
    MAX_CONFIG_BYTES,
    example_config_path,
    load_config,
    load_yaml,
    parse_config,
    parse_range,
)
from feedload.config.records import (
    CAPSTAN_MOVES_WITH,
    OPTIONAL_FIELDS,
    Assembly,
    Axis,
    Chain,
    Config,
    Grid,
    GridAxis,
    Guide,
    Limits,
    Mount,
    Pose,
    Ship,
    Stiffness,
    check_load_model,
    ship_gravity,
)
from feedload.config.rules import MAX_GRID_VALUES, MAX_PIECES, ConfigError, step_count

__all__ = [
    "CAPSTAN_MOVES_WITH", "MAX_CONFIG_BYTES", "MAX_GRID_VALUES", "MAX_PIECES",
    "OPTIONAL_FIELDS", "Assembly", "Axis", "Chain", "Config", "ConfigError", "Grid",
    "GridAxis", "Guide", "Limits", "Mount", "Pose", "Ship", "Stiffness", "check_load_model",
    "example_config_path", "load_config", "load_yaml", "parse_config", "parse_range",
    "ship_gravity", "step_count",
]
