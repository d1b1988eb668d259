"""Reading a config from YAML text or a file, and the CLI's grid ranges.

Two YAML details differ from plain PyYAML: duplicate keys are rejected (PyYAML would
silently keep the last one), and exponent floats without a dot such as ``5e5`` are read as
numbers (YAML 1.2 behaviour) instead of strings (:mod:`feedload.strict_yaml`). A file over
:data:`MAX_CONFIG_BYTES` is refused before it is read.
"""

from __future__ import annotations

import math
import os
import pathlib
from collections.abc import Mapping

import yaml

from feedload.config.mapping import config_from_dict
from feedload.config.records import Config, GridAxis
from feedload.config.rules import ConfigError, axis_problem
from feedload.strict_yaml import MAX_DEPTH, StrictLoader, depth_problem

#: largest config [bytes, or characters of text]: a config is a few kB, and PyYAML takes
#: minutes over 100 MB
MAX_CONFIG_BYTES = 1 << 20


def _too_large(what: str, size: str) -> ConfigError:
    return ConfigError("", f"{what}: it is {size}, over the 1 MiB limit for a config file")


def load_yaml(text: str):
    """The YAML document ``text`` as Python data, read with the config's rules.

    Raises
    ------
    ConfigError
        With field ``''``: longer than :data:`MAX_CONFIG_BYTES`, invalid YAML, or nested
        deeper than :data:`MAX_DEPTH`.
    """
    if len(text) > MAX_CONFIG_BYTES:
        raise _too_large("cannot read the config", f"{len(text)} characters long")
    try:
        data = yaml.load(text, Loader=StrictLoader)  # a SafeLoader subclass
    except RecursionError:
        # PyYAML composes recursively: far past MAX_DEPTH it runs out of stack
        raise ConfigError("", f"invalid YAML: nested more than {MAX_DEPTH} levels deep (a "
                              "config needs 5)") from None
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = f" (line {mark.line + 1}, column {mark.column + 1})" if mark else ""
        raise ConfigError("", f"invalid YAML: {exc.problem or exc.context}{where}") from None
    except yaml.YAMLError as exc:
        raise ConfigError("", f"invalid YAML: {str(exc).splitlines()[0]}") from None
    problem = depth_problem(data)
    if problem:
        raise ConfigError("", problem)
    return data


def parse_config(text, source_path: str | None = None) -> Config:
    """Parse and validate a configuration from YAML text (or from a mapping of the same
    schema, as :meth:`Config.from_dict`).

    Parameters
    ----------
    text : str or Mapping
        The YAML document, or its data.
    source_path : str, optional
        Where the text came from, kept in :attr:`Config.source_path`.

    Raises
    ------
    ConfigError
        For the first problem found, in document order.
    """
    if isinstance(text, Mapping):
        return config_from_dict(text, source_path=source_path)
    if not isinstance(text, str):
        raise ConfigError("", f"a config is YAML text or a mapping, got {type(text).__name__}")
    return config_from_dict(load_yaml(text), source_path=source_path, source_text=text)


def load_config(path) -> Config:
    """Read and validate the configuration file at ``path`` (str or path-like), or build
    one from a mapping of the file's schema (as :meth:`Config.from_dict`).

    Raises
    ------
    ConfigError
        With field ``''`` if the file cannot be read or is larger than
        :data:`MAX_CONFIG_BYTES` (refused before it is read), else as :func:`parse_config`.
    """
    if isinstance(path, Mapping):
        return config_from_dict(path)
    if not isinstance(path, (str, os.PathLike)):
        # an int would be taken by open() as a file descriptor, and closed after
        kind = type(path).__name__
        raise ConfigError("", f"load_config takes a file path (str or path-like) or a "
                              f"mapping, got {kind}")
    try:
        with open(path, encoding="utf-8") as file:
            size = os.fstat(file.fileno()).st_size
            # read no more than the limit: a pipe has no size to check first
            text = "" if size > MAX_CONFIG_BYTES else file.read(MAX_CONFIG_BYTES + 1)
    except UnicodeDecodeError:
        raise ConfigError("", f"cannot read config file '{path}': not UTF-8 text") from None
    except (OSError, TypeError, ValueError) as exc:
        reason = getattr(exc, "strerror", None) or str(exc)
        raise ConfigError("", f"cannot read config file '{path}': {reason}") from None
    if max(size, len(text)) > MAX_CONFIG_BYTES:
        raise _too_large(f"cannot read config file '{path}'",
                         f"{size / 2**20:.1f} MiB ({size} bytes)" if size > MAX_CONFIG_BYTES
                         else "more than 1 MiB")
    return parse_config(text, source_path=str(path))


def example_config_path() -> pathlib.Path:
    """Path of the packaged example configuration ``naval30.yaml``."""
    return pathlib.Path(__file__).parent.parent / "data" / "naval30.yaml"


def parse_range(text: str, option: str) -> GridAxis:
    """Parse a CLI grid override ``'START:STOP:STEP'`` [deg], e.g. ``'-180:180:0.5'``.

    Parameters
    ----------
    text : str
        The option's value.
    option : str
        The option's name (e.g. ``'--train'``), used as the error's field.

    Raises
    ------
    ConfigError
        ``ConfigError(option, ...)`` if malformed, non-finite, ``stop < start``,
        ``step <= 0``, ``step`` larger than the range, or too many values.
    """
    parts = text.split(":")
    try:
        start, stop, step = (float(p) for p in parts)
    except ValueError:
        raise ConfigError(option, f"expected START:STOP:STEP in degrees, got {text!r}") from None
    if not all(map(math.isfinite, (start, stop, step))):
        raise ConfigError(option, f"values must be finite, got {text!r}")
    problem = axis_problem(start, stop, step)
    if problem:
        raise ConfigError(option, f"{problem[0]} {problem[1]}")
    return GridAxis(start, stop, step)
