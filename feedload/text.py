"""Values as text: a table cell for people (:func:`format_value`), JSON-ready data
(:func:`jsonable`), a route's waypoints each shown once (:func:`distinct_waypoints`).

The command-line tables (``feedload point``, ``feedload study``), the HTML report and the
JSON lines and files all show results of the same kinds (numpy scalars and arrays, NaN for
a missing value, flags); these functions are the one rendering of them. The module
imports nothing of feedload, so every layer may use it.
"""

from __future__ import annotations

import math

import numpy as np

#: a missing value (None or NaN) in a table
MISSING = "-"


def is_missing(value) -> bool:
    """True for None and a float NaN (numpy's too)."""
    return value is None or (isinstance(value, float) and math.isnan(value))


def is_flag(value) -> bool:
    """True for a ``bool`` and a ``numpy.bool_``."""
    return isinstance(value, (bool, np.bool_))


def format_value(value, spec: str = "") -> str:
    """``value`` as one table cell.

    None and NaN are :data:`MISSING`, a flag (``bool`` or ``numpy.bool_``) is ``yes`` or
    ``no``, text is itself, a list or tuple of numbers is ``[a, b, c]`` (``.4g`` each), and
    a number is formatted with the format ``spec`` (``'.4g'``, ``'d'``: an integer spec
    takes a float of integer value too, as a column read back with NaN holds).
    """
    if is_missing(value):
        return MISSING
    if is_flag(value):
        return "yes" if value else "no"
    if isinstance(value, str):
        return value
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(format(v, ".4g") for v in value) + "]"
    if spec.endswith("d"):
        value = int(value)
    return format(value, spec)


def jsonable(value):
    """``value`` with numpy scalars and arrays as plain JSON types, dict keys as text, tuples
    as lists, and NaN and infinities as None (JSON has neither)."""
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if hasattr(value, "tolist"):
        return jsonable(value.tolist())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


#: two angles closer than this [deg] are one waypoint: far below any grid step or fold
#: resolution, far above the round-off of an angle in degrees
SAME_ANGLE_DEG = 1e-9


def distinct_waypoints(angles_deg) -> list:
    """``angles_deg`` [deg] as floats, each equal to the one before it (to
    :data:`SAME_ANGLE_DEG`) left out: a route that shows, and a slew that takes, every
    waypoint once."""
    out = []
    for angle in angles_deg:
        if not out or abs(float(angle) - out[-1]) > SAME_ANGLE_DEG:
            out.append(float(angle))
    return out
