"""A config as plain data and as canonical text: built from a mapping, changed by dotted
field path, and written from its values.

The canonical text is what a run stores as its config and hashes into its run id, so it
is written from the values alone: every field given (defaults too), in the schema's order,
floats as Python's ``repr`` (the shortest text that reads back to the same float), vectors
as given (a direction before it was normalised). Equal values give equal text; reading the
text back gives the same values and the same text. Two kinds of field are left out: the
heavy-guide fields while at their default (:data:`~feedload.config.records.TEXT_LEAVES_OUT`,
so that a massless config keeps the text it had before they existed), and of ``ship`` and
``gravity`` the one the config does not give.
"""

from __future__ import annotations

import copy
import difflib
import json
import re
from collections.abc import Mapping

import numpy as np

from feedload.config.records import EXCLUSIVE, OPTIONAL_FIELDS, TEXT_LEAVES_OUT, Config
from feedload.config.rules import ConfigError, building_at, fields, fmt


def config_from_dict(data, source_path=None, source_text="") -> Config:
    """The :class:`Config` of plain data ``data`` (see :meth:`Config.from_dict`)."""
    if data is None:
        raise ConfigError("", "the configuration is empty")
    if isinstance(data, Mapping) and not isinstance(data, dict):
        data = dict(data)
    if not isinstance(data, dict):
        raise ConfigError(
            "",
            "the top level must be a mapping with keys chain, mount, guides, "
            f"grid, got {type(data).__name__} {fmt(data)}",
        )
    got = fields(data, "", Config.RULES, Config.OPTIONAL)
    with building_at(""):
        return Config(**got, source_text=source_text, source_path=source_path)


# ----------------------------------------------------------------------------- to plain data


def _pose(pose) -> dict:
    return {"position": pose.position.tolist(), "direction": list(pose.given["direction"]),
            "normal": list(pose.given["normal"])}


def _axis(axis) -> dict:
    return {"point": axis.point.tolist(), "direction": list(axis.given["direction"])}


def _guide(guide) -> dict:
    limits = guide.limits
    s = guide.stiffness
    return {
        "moves_with": guide.moves_with,
        "pieces": guide.pieces,
        "piece_length": guide.piece_length,
        "stiffness": {"bend_x": s.bend_x, "bend_y": s.bend_y, "twist": s.twist,
                      "axial": s.axial},
        "start": _pose(guide.start),
        "end": _pose(guide.end),
        "limits": None if limits is None else {
            "bend_x": limits.bend_x, "bend_y": limits.bend_y, "twist": limits.twist,
            "axial": None if limits.axial is None else list(limits.axial)},
        "min_bend_radius": guide.min_bend_radius,
        "mass_per_piece": guide.mass_per_piece,
        "carries_belt_weight": guide.carries_belt_weight,
    }


def config_to_dict(config) -> dict:
    """The values of ``config`` as plain data (see :meth:`Config.to_dict`)."""
    c = config.chain
    return {
        "chain": {"linear_density": c.linear_density, "speed": c.speed,
                  "friction": c.friction, "fixed_guide_force": c.fixed_guide_force},
        "mount": {"train_axis": _axis(config.mount.train_axis),
                  "elevation_axis": _axis(config.mount.elevation_axis)},
        "guides": {name: _guide(config.guides[name]) for name in ("lower", "upper")},
        "grid": {name: {"start": a.start, "stop": a.stop, "step": a.step}
                 for name, a in (("train", config.grid.train),
                                 ("elevation", config.grid.elevation))},
        "load_model": config.load_model,
        # the ship when it gave gravity (the turned vector follows from it), else gravity
        **({"gravity": config.gravity.tolist()} if config.ship is None else
           {"ship": {"heel": config.ship.heel, "trim": config.ship.trim}}),
        "assembly": {"train": config.assembly.train, "elevation": config.assembly.elevation},
    }


# ----------------------------------------------------------------------------- canonical text


def _scalar(value) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value)  # shortest round trip; 'inf'/'nan' never get here (checked)
    if isinstance(value, list):
        return "[" + ", ".join(_scalar(v) for v in value) + "]"
    text = str(value)
    return text if re.fullmatch(r"[a-z_]+", text) else json.dumps(text)


def _lines(node: dict, indent: int):
    for key, value in node.items():
        if isinstance(value, dict):
            yield " " * indent + f"{key}:"
            yield from _lines(value, indent + 2)
        else:
            yield " " * indent + f"{key}: {_scalar(value)}"


def text_data(data: dict) -> dict:
    """``to_dict()`` data ``data`` without the fields that the canonical text leaves out at
    their default (:data:`~feedload.config.records.TEXT_LEAVES_OUT`); ``data`` is not
    changed. A study writes its variants' configs from it, as the canonical text is."""
    data = {**data, "guides": {name: dict(guide) for name, guide in data["guides"].items()}}
    for path, default in TEXT_LEAVES_OUT.items():
        section, _, key = path
        for guide in data[section].values():
            value = guide.get(key)
            # False == 0: a flag's default is a bool, a number's is not
            if value == default and isinstance(value, bool) == isinstance(default, bool):
                del guide[key]
    return data


def canonical_text(config) -> str:
    """The canonical YAML text of ``config``'s values (see the module docstring)."""
    return "\n".join(_lines(text_data(config_to_dict(config)), 0)) + "\n"


# ----------------------------------------------------------------------------- changes by path


def _pattern(parts) -> tuple:
    """A path's key in OPTIONAL_FIELDS: a guide's name as '*'."""
    parts = tuple(parts)
    return parts[:1] + ("*",) + parts[2:] if len(parts) > 1 and parts[0] == "guides" else parts


def _no_such(path, prefix, key, keys) -> ConfigError:
    """The YAML reader's line for the same key in a file (``unknown key; allowed: ...``),
    with the nearest name when one is close."""
    close = difflib.get_close_matches(str(key), [str(k) for k in keys], n=1)
    hint = f" (did you mean {'.'.join(filter(None, (prefix, close[0])))}?)" if close else ""
    return ConfigError(path, f"unknown key; allowed: {', '.join(sorted(map(str, keys)))}{hint}")


def _optional_keys(parts) -> list[str]:
    """The optional fields directly under the section at ``parts``."""
    pattern = _pattern(parts)
    return [p[-1] for p in OPTIONAL_FIELDS if len(p) == len(pattern) + 1 and p[:-1] == pattern]


def make_room(data: dict, path: str) -> None:
    """Before dotted ``path`` of ``to_dict()`` data ``data`` is set: when it lies under
    ``ship`` or ``gravity`` and ``data`` gives the other one, that one is dropped if it holds
    its default (standard gravity, a level ship), which the one set then replaces. Setting
    ``gravity`` (or a component) on a config with a level ship starts from the standard
    vector.

    Raises
    ------
    ConfigError
        Naming both fields when the other one holds another value: the change would give
        both.
    """
    first = path.split(".", 1)[0]
    other = EXCLUSIVE.get(first)
    if other is None or other not in data:
        return
    default = OPTIONAL_FIELDS[(other,)]
    held = data[other]
    try:
        at_default = (held == {key: OPTIONAL_FIELDS[(other, key)] for key in held}
                      if isinstance(default, dict) else
                      np.array_equal(np.asarray(held, dtype=float), default))
    except (TypeError, ValueError, KeyError):  # set to something else earlier in the call
        at_default = False
    if not at_default:
        shown = (", ".join(f"{key} {fmt(v)}" for key, v in held.items())
                 if isinstance(held, dict) else fmt(held))
        raise ConfigError(", ".join(sorted((first, other), reverse=True)),
                          f"give one of them, not both: the config gives {other} ({shown}), "
                          f"so {path} cannot be set too")
    del data[other]
    if first not in data:
        data[first] = ({key: OPTIONAL_FIELDS[(first, key)] for key in _optional_keys([first])}
                       if OPTIONAL_FIELDS[(first,)] == {} else list(OPTIONAL_FIELDS[(first,)]))


def _set(data: dict, path, value) -> None:
    """Set dotted ``path`` of ``to_dict()`` data ``data`` to ``value`` in place."""
    if not isinstance(path, str) or not path or any(not p for p in path.split(".")):
        raise ConfigError("", f"a field path is dotted text such as chain.speed, got "
                              f"{fmt(path)}")
    parts = path.split(".")
    make_room(data, path)
    node = data
    for i, key in enumerate(parts):
        prefix = ".".join(parts[:i])
        last = i == len(parts) - 1
        if isinstance(node, dict):
            if key not in node and key in _optional_keys(parts[:i]):
                # an optional field the data leaves out (ship): its default, then set
                default = OPTIONAL_FIELDS[_pattern(parts[:i + 1])]
                node[key] = ({k: OPTIONAL_FIELDS[(*_pattern(parts[:i + 1]), k)]
                              for k in _optional_keys(parts[:i + 1])}
                             if default == {} else copy.deepcopy(default))
            if key not in node:
                raise _no_such(path, prefix, key, list(node) + [
                    k for k in _optional_keys(parts[:i]) if k not in node])
            if last:
                node[key] = value
            elif node[key] is None and OPTIONAL_FIELDS.get(_pattern(parts[:i + 1])) == {}:
                # an optional section left out (limits): its fields at their defaults
                pattern = _pattern(parts[:i + 1])
                node[key] = {p[-1]: OPTIONAL_FIELDS[p] for p in OPTIONAL_FIELDS
                             if p[:-1] == pattern and len(p) == len(pattern) + 1}
            node = node[key] if not last else None
        elif isinstance(node, list):
            if not (key.isdigit() and int(key) < len(node)):
                raise ConfigError(path, f"no such field: {prefix} is a list of {len(node)} "
                                        f"numbers, components 0..{len(node) - 1}")
            if last:
                node[int(key)] = value
            node = node[int(key)] if not last else None
        else:
            what = "not set" if node is None else "a value, not a section"
            raise ConfigError(path, f"no such field: {prefix} is {what}")


def with_values(config, changes) -> Config:
    """``config`` with ``changes`` {dotted path: value} made (see :meth:`Config.with_values`)."""
    if not isinstance(changes, Mapping):
        raise ConfigError("", f"with_values takes a mapping {{dotted field path: value}}, got "
                              f"{type(changes).__name__}")
    data = config_to_dict(config)
    for path, value in changes.items():
        _set(data, path, value)
    return config_from_dict(data, source_path=config.source_path,
                            source_text=config.source_text)


def config_origin(config) -> str:
    """Where ``config``'s values came from, for a run's summary: the absolute path of the
    file it was read from; that path and ``(changed in code)`` when its values are no longer
    the file's (:meth:`Config.with_values`, ``dataclasses.replace``); ``(not read from a
    file)`` without a path."""
    import os
    if not config.source_path:
        return "(not read from a file)"
    where = os.path.abspath(config.source_path)
    if config.source_text:
        from feedload.config.files import parse_config
        try:
            same = parse_config(config.source_text).canonical_text == canonical_text(config)
        except ConfigError:
            same = False
        if not same:
            return f"{where} (changed in code)"
    return where
