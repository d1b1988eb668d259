"""What a designer reads off one solved guide shape besides its load: the wrench the guide
puts on each of its two fittings, and its tightest bend (docs/model.md section 4, "The
reactions at both fittings" and "The tightest bend").

Plain numpy, vectorised over leading axes, and free of the solver: the tables, the
``point --json`` records and the design envelope all call these, so each quantity is
computed one way.
"""

from __future__ import annotations

import numpy as np

from feedload.geometry import circle_curvature


def fitting_reactions(wrench, start_centre, end_centre, centres=None, weights=None):
    """The force and moment the guide puts on each fitting, from the end wrench.

    The solver's multipliers (``wrench``) are the force F [N] and moment M [N m] that the
    end fitting applies to the guide, M about the end piece's centre r_e. A massless guide
    feels no other load, so the two fittings' wrenches on it balance; the start fitting
    applies -F and, about B_0's centre r_0, -(M + (r_e - r_0) x F). The guide puts the
    opposite of each on its fitting:

        end:    F_end   = -F,      M_end   = -M                          (about r_e)
        start:  F_start = -F_end,  M_start = -(M_end + (r_e - r_0) x F_end)   (about r_0)

    A heavy guide's weights W_i at its piece centres p_i go to the fittings too: the start
    fitting then gets F_start = -F_end + sum W_i and M_start = -(M_end + (r_e - r_0) x
    F_end) + sum (p_i - r_0) x W_i, so that both fittings together carry the weight
    (docs/model.md section 4, "Heavy guides").

    Parameters
    ----------
    wrench : array_like (..., 6)  F [N] then M [N m], end fitting on the guide
    start_centre, end_centre : array_like (..., 3)  r_0 and r_e [m], the centres of B_0
        and B_{n-1}, in the frame of the wrench
    centres : array_like (..., n, 3), optional  All piece centres [m] (with ``weights``)
    weights : array_like (n, 3), optional  Each piece's weight [N]; None: massless

    Returns
    -------
    start_force, start_moment, end_force, end_moment : ndarray (..., 3)
        [N], [N m], [N], [N m]: what the guide puts on each fitting, each moment about that
        fitting's piece centre
    """
    wrench = np.asarray(wrench, dtype=float)
    end_force, end_moment = -wrench[..., :3], -wrench[..., 3:]
    arm = np.asarray(end_centre, dtype=float) - np.asarray(start_centre, dtype=float)
    start_force, start_moment = -end_force, -(end_moment + np.cross(arm, end_force))
    if weights is not None and np.any(weights):
        weights = np.asarray(weights, dtype=float)
        centres = np.asarray(centres, dtype=float)
        arms = centres - np.asarray(start_centre, dtype=float)[..., None, :]
        start_force = start_force + weights.sum(axis=0)
        start_moment = start_moment + np.cross(arms, weights).sum(axis=-2)
    return start_force, start_moment, end_force, end_moment


def tightest_bend(centres):
    """The smallest radius of the circles through three consecutive piece centres, and
    where it is.

    Parameters
    ----------
    centres : array_like (..., n, 3)  Piece centres r_0 ... r_{n-1} [m], n >= 3

    Returns
    -------
    radius : ndarray (...)  min over i of r_i = 1 / kappa_i [m]
        (:func:`feedload.geometry.circle_curvature`); inf when every three are collinear
    piece : ndarray of int (...)  The interior piece i (1 ... n-2) at the middle of that
        circle (the first one among equal radii)
    """
    kappa = circle_curvature(centres)
    index = np.argmax(kappa, axis=-1)
    largest = np.take_along_axis(kappa, index[..., None], axis=-1)[..., 0]
    radius = np.divide(1.0, largest, out=np.full(largest.shape, np.inf), where=largest > 0)
    return radius, index + 1


def finite_or_none(value):
    """``value`` as a float, or None when it is infinite or NaN (a JSON null): a straight
    guide's bend radius."""
    value = float(value)
    return value if np.isfinite(value) else None
