"""One ``--vary FIELD=VALUES`` option, parsed against the base config."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from feedload.config import step_count
from feedload.workflows.study.fields import field_kind, vary_error

MAX_VALUES = 10_000      # values one --vary may give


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
            raise vary_error(f"{path} takes one of {', '.join(options)}, got {text!r}")
        return text
    try:
        number = float(text)
    except ValueError:
        what = "integers" if kind == "int" else "numbers"
        raise vary_error(f"{path} takes {what}, got {text!r}") from None
    if not math.isfinite(number):
        raise vary_error(f"{path} takes finite numbers, got {text!r}")
    if kind == "int":
        if not number.is_integer():
            raise vary_error(f"{path} takes integers, got {text!r}")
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
        raise vary_error(f"expected FIELD=VALUES (e.g. chain.speed=3:4:0.5), got {text!r}")
    kind, options = field_kind(data, path)
    if not spec:
        raise vary_error(f"{path}: no values given (START:STOP:STEP or a comma list)")
    if ":" not in spec:
        items = spec.split(",")
        if any(not item.strip() for item in items):
            raise vary_error(f"{path}={spec}: empty value in the comma list")
        values = tuple(_value(item, kind, options, path) for item in items)
        repeated = sorted({str(v) for v in values if values.count(v) > 1})
        if repeated:
            raise vary_error(f"{path}={spec}: repeated value {', '.join(repeated)}")
        return Vary(path, kind, values, None, text)
    if kind == "choice":
        raise vary_error(f"{path} takes one of {', '.join(options)}: give a comma list, "
                     f"not a range")
    parts = spec.split(":")
    if not (len(parts) == 3 or (sampling and len(parts) == 2)):
        form = "START:STOP[:STEP]" if sampling else "START:STOP:STEP"
        raise vary_error(f"{path}: expected {form} or a comma list, got {spec!r}")
    numbers = [_value(p, kind, options, path) for p in parts]
    start, stop = numbers[0], numbers[1]
    if stop < start:
        raise vary_error(f"{path}={spec} is an empty range: stop {stop:g} < start {start:g}")
    if len(numbers) == 2:  # sampling only: the interval, nothing to enumerate
        values = (start, stop) if kind == "float" else tuple(range(start, stop + 1))
        return Vary(path, kind, tuple(dict.fromkeys(values)), (start, stop), text)
    step = numbers[2]
    if not step > 0:
        raise vary_error(f"{path}={spec}: step must be > 0, got {step:g}")
    count = step_count(start, stop, step)
    if count > MAX_VALUES:
        raise vary_error(f"{path}={spec} gives {count} values, more than {MAX_VALUES}")
    if kind == "int":
        values = tuple(range(start, stop + 1, step))
    else:
        values = tuple(float(v) for v in np.round(start + step * np.arange(count), 10))
    return Vary(path, kind, values, (start, stop), text)
