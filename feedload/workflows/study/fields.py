"""Config fields by dotted path: their kind, and setting them in a config's data."""

from __future__ import annotations

import copy

from feedload.config import OPTIONAL_FIELDS, ConfigError
from feedload.config.mapping import make_room

OPTION = "--vary"

#: the fields that take names, by their last word, and the names they take
_CHOICES = {"load_model": ("paper", "capstan"), "moves_with": ("train", "elevation")}


def _pattern(parts) -> tuple:
    """A path's key in OPTIONAL_FIELDS: a guide's name as '*'."""
    parts = tuple(parts)
    return parts[:1] + ("*",) + parts[2:] if len(parts) > 1 and parts[0] == "guides" else parts


def _optional_keys(prefix) -> list[str]:
    pattern = _pattern(prefix)
    return [p[-1] for p in OPTIONAL_FIELDS if len(p) == len(pattern) + 1 and p[:-1] == pattern]


def vary_error(message) -> ConfigError:
    """A :class:`ConfigError` of the ``--vary`` option."""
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
        raise vary_error(f"expected a dotted config path such as chain.speed, got {path!r}")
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
                raise vary_error(f"unknown field {path!r}: {where} {', '.join(map(str, keys))}")
        elif isinstance(node, list):
            if not (key.isdigit() and int(key) < len(node)):
                raise vary_error(f"{prefix} is a list of {len(node)} numbers: give a component "
                             f"0..{len(node) - 1}, e.g. {prefix}.{len(node) - 1}, got {key!r}")
            node = node[int(key)]
        else:
            if node is None:
                raise vary_error(f"{prefix} is not set in the config; set it there to vary "
                             f"a component of it")
            raise vary_error(f"unknown field {path!r}: {prefix} is a value, not a section")
    last = parts[-1]
    if isinstance(node, dict) or (node is None and OPTIONAL_FIELDS.get(_pattern(parts)) == {}):
        keys = list(node or {}) + [k for k in _optional_keys(parts) if k not in (node or {})]
        raise vary_error(f"{path} is a section, not a value: vary one of its fields "
                     f"({', '.join(map(str, keys))})")
    if isinstance(node, list) or (_pattern(parts) == ("guides", "*", "limits", "axial")):
        size = len(node) if isinstance(node, list) else 2
        raise vary_error(f"{path} is a list of {size} numbers: vary one component, "
                     f"e.g. {path}.{size - 1}")
    if _pattern(parts) in (("load_model",), ("guides", "*", "moves_with")):
        return "choice", _CHOICES[last]
    if last == "pieces" and parts[0] == "guides":
        return "int", ()
    if isinstance(node, (str, bool)):
        raise vary_error(f"{path} takes {_plain_repr(node)}, not a number: it cannot be varied")
    return "float", ()


def _plain_repr(value):
    return "true/false" if isinstance(value, bool) else f"text ({value!r})"


def set_field(data: dict, path: str, value) -> None:
    """Set dotted ``path`` of config dict ``data`` in place, creating optional sections.

    Of ``ship`` and ``gravity`` the one set replaces the other while that one holds its
    default (:func:`feedload.config.mapping.make_room`, whose ConfigError names both)."""
    make_room(data, path)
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
