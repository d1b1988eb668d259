"""Load on the feed mechanism from a solved guide shape (docs/model.md sections 5 and 6).

Two load models, both plain vectorised functions of the guide's piece centres:

- ``paper`` (model section 5): the source papers' model. The belt's momentum flux ``F0``, the fixed
  guide's friction ``F_f`` and, for each flexible guide, a friction force ``F2`` from the
  curvature of the circle through every three consecutive centres.
- ``capstan`` (model section 6): a march of the belt tension along the guide that includes the belt's
  weight, its tension and its momentum flux.

Every function takes centres of shape ``(..., n, 3)`` [m] (ship frame for the lower guide,
turret frame for the upper guide) and broadcasts over the leading batch dimensions ``...``.
Angles are radians inside this module.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

# circle_curvature is part of this module's interface (the paper model's geometry)
from feedload.geometry import as_centres, circle_curvature, curvature_sum, dot3, norm3, unit3  # noqa: F401

#: Default gravity vector [m/s^2], ship frame, z up (model section 6).
STANDARD_GRAVITY = (0.0, 0.0, -9.80665)

#: Batch cells that :func:`tension_march` marches at a time (a speed/memory knob only).
_BLOCK_CELLS = 1 << 15


def momentum_flux(linear_density, speed):
    """Momentum flux of the belt drawn from rest, ``F0 = rho v^2`` (model section 5).

    Parameters
    ----------
    linear_density : float or array_like
        Belt linear density rho [kg/m].
    speed : float or array_like
        Belt speed v [m/s].

    Returns
    -------
    numpy.ndarray
        F0 [N], the broadcast shape of the inputs.
    """
    linear_density = np.asarray(linear_density, dtype=float)
    speed = np.asarray(speed, dtype=float)
    return linear_density * speed**2  # F0 = rho v^2  (model section 5)


def entry_force(linear_density, speed, fixed_guide_force=0.0):
    """Belt tension entering the lower flexible guide, ``F1 = F0 + F_f`` (model section 5).

    Parameters
    ----------
    linear_density : float or array_like
        Belt linear density rho [kg/m].
    speed : float or array_like
        Belt speed v [m/s].
    fixed_guide_force : float or array_like, default 0
        Friction in the fixed guide's bends F_f [N].

    Returns
    -------
    numpy.ndarray
        F1 [N], the broadcast shape of the inputs.
    """
    # F1 = F0 + F_f  (model section 5)
    return momentum_flux(linear_density, speed) + np.asarray(fixed_guide_force, dtype=float)


def paper_friction(centres, linear_density, speed, friction, piece_length):
    """Friction force of one flexible guide in the paper model, ``F2`` (model section 5).

        F2 = f * sum_{i=1}^{n-2} (rho l) v^2 / r_i

    Parameters
    ----------
    centres : array_like, shape (..., n, 3)
        Piece centres of the solved guide [m].
    linear_density : float or array_like
        Belt linear density rho [kg/m], broadcastable to ``...``.
    speed : float or array_like
        Belt speed v [m/s], broadcastable to ``...``.
    friction : float or array_like
        Belt-on-guide friction factor f [-], broadcastable to ``...``.
    piece_length : float or array_like
        Nominal centre-to-centre piece length l [m] (the config's, not the solved one),
        broadcastable to ``...``.

    Returns
    -------
    numpy.ndarray, shape (...)
        F2 [N]. Three collinear centres contribute 0.
    """
    return curvature_friction(curvature_sum(centres), linear_density, speed, friction,
                              piece_length)


def curvature_friction(curvature_sum, linear_density, speed, friction, piece_length):
    """:func:`paper_friction` from the guide's summed curvature ``sum_i 1/r_i`` [1/m]
    (shape ``...``), which depends on its shape only: the shape's part computed once
    serves every belt (the study of a ``chain.*`` field, the loads of every branch).

    Returns
    -------
    numpy.ndarray, shape (...)
        F2 [N].
    """
    piece_mass = np.asarray(linear_density, dtype=float) * np.asarray(piece_length, dtype=float)
    friction = np.asarray(friction, dtype=float)
    # F2 = f * sum_i (rho l) v^2 / r_i  (model section 5; rho l v^2 is the same for every piece)
    return friction * piece_mass * np.asarray(speed, dtype=float) ** 2 * np.asarray(
        curvature_sum, dtype=float)


def paper_loads(lower_friction, upper_friction, linear_density, speed, fixed_guide_force=0.0):
    """Combine the guides' friction into the paper model's loads (model section 5).

    Plain broadcasting: give ``lower_friction`` of shape (N, 1) (one row per train angle) and
    ``upper_friction`` of shape (1, M) (one column per elevation angle) to get the (N, M)
    load map in ``total_load_N`` from N + M guide solves.

    Parameters
    ----------
    lower_friction : float or array_like
        F2 of the lower guide [N] (see :func:`paper_friction`).
    upper_friction : float or array_like
        F2 of the upper guide [N].
    linear_density : float or array_like
        Belt linear density rho [kg/m].
    speed : float or array_like
        Belt speed v [m/s].
    fixed_guide_force : float or array_like, default 0
        Friction in the fixed guide's bends F_f [N].

    Returns
    -------
    dict of numpy.ndarray
        ``F0_N``: momentum flux rho v^2 [N];
        ``F1_N``: F0 + F_f [N];
        ``lower_load_N``: F1 + F2(lower) [N], shape of ``lower_friction`` (broadcast);
        ``upper_load_N``: F2(upper) [N], shape of ``upper_friction``;
        ``total_load_N``: lower load + upper load [N], the broadcast of both.
    """
    momentum = momentum_flux(linear_density, speed)  # F0 = rho v^2
    entry = entry_force(linear_density, speed, fixed_guide_force)  # F1 = F0 + F_f
    lower_load = entry + np.asarray(lower_friction, dtype=float)  # lower = F1 + F2(lower)
    upper_load = np.array(upper_friction, dtype=float)  # upper = F2(upper)
    return {
        "F0_N": momentum,
        "F1_N": entry,
        "lower_load_N": lower_load,
        "upper_load_N": upper_load,
        "total_load_N": lower_load + upper_load,  # total = lower + upper
    }


class TensionResult(NamedTuple):
    """Result of :func:`tension_march` for one guide (model section 6); every field is an array.

    Attributes
    ----------
    exit_tension : numpy.ndarray, shape (...)
        Belt tension leaving the guide at centre n-1 [N].
    entry_tension : numpy.ndarray, shape (...)
        Belt tension entering the guide at centre 0, T_in [N] (broadcast to ``...``).
    rise : numpy.ndarray, shape (...)
        ``exit_tension - entry_tension`` [N].
    min_tension : numpy.ndarray, shape (...)
        Lowest tension anywhere along the march: T_in and the tension after every lift and
        every friction step [N].
    max_normal_force : numpy.ndarray, shape (...)
        Largest ``|N_k|`` over the interior centres [N]; 0 when there are none (n = 2).
    slack : numpy.ndarray of bool, shape (...)
        True where the tension drops below zero somewhere along the march
        (``min_tension < 0``): the belt goes slack there and the load is not trustworthy.
    normal_force : numpy.ndarray, shape (..., n-2)
        ``|N_k|`` at interior centre k = 1 ... n-2 [N]: the force the guide supplies across
        the belt over the piece around centre k (model section 6's N_k, a force per piece, not per
        unit length).
    """

    exit_tension: np.ndarray
    entry_tension: np.ndarray
    rise: np.ndarray
    min_tension: np.ndarray
    max_normal_force: np.ndarray
    slack: np.ndarray
    normal_force: np.ndarray


def tension_march(centres, entry_tension, linear_density, speed, friction,
                  gravity=STANDARD_GRAVITY):
    """March the belt tension through one guide, the capstan load model (model section 6).

    Segment k = 1 ... n-1 runs from centre k-1 to centre k with length L_k and unit tangent
    t_k. At interior centre k = 1 ... n-2: turning angle d_k between t_k and t_{k+1}, inward
    normal n_k = unit(t_{k+1} - t_k), mean tangent m_k = unit(t_k + t_{k+1}) and
    s_k = (L_k + L_{k+1}) / 2. From T = T_in, for k = 1 ... n-1::

        T = T - rho L_k (g . t_k)                                   lift along segment k
        if k <= n-2:
            N_k = (rho v^2 - T) d_k n_k - rho s_k (g - (g . m_k) m_k)
            T   = T + f |N_k|

    The loop runs over the n pieces; every step is vectorised over the batch, which is
    marched in blocks of rows of its first axis. Geometry is computed at the batch shape of
    ``centres`` and only the tension at the full broadcast batch shape, so ``centres`` of
    shape (1, M, n, 3) with ``gravity`` of shape (N, 1, 3) costs M geometries per block and
    N x M tensions; no (..., n, 3) array is formed besides ``centres`` itself.

    Parameters
    ----------
    centres : array_like, shape (..., n, 3)
        Piece centres of the solved guide [m], n >= 2, in the frame of ``gravity``.
    entry_tension : float or array_like
        Tension entering the guide T_in [N], broadcastable to ``...``. F1 for the lower guide
        (see :func:`entry_force`), the lower guide's exit tension for the upper guide.
    linear_density : float or array_like
        Belt linear density rho [kg/m], broadcastable to ``...``.
    speed : float or array_like
        Belt speed v [m/s], broadcastable to ``...``.
    friction : float or array_like
        Belt-on-guide friction factor f [-], broadcastable to ``...``.
    gravity : array_like, shape (3,) or (..., 3), default (0, 0, -9.80665)
        Gravity vector g [m/s^2] in the frame of ``centres``; a per-cell gravity (e.g. the
        upper guide's turret-frame gravity at each train angle) broadcasts against ``...``.

    Returns
    -------
    TensionResult
        Exit, entry and minimum tension, rise, largest normal force, slack flag and the
        normal force at each interior centre; see :class:`TensionResult`.

    Notes
    -----
    Degenerate geometry is handled without NaN: a zero-length segment (coinciding centres)
    has a zero tangent; where t_{k+1} = t_k the normal n_k is the zero vector (and d_k = 0);
    where the belt reverses (t_{k+1} = -t_k) the mean tangent m_k is the zero vector. The
    tension may go negative; the march carries on with model section 6's formula and ``slack`` says
    so.
    """
    centres = as_centres(centres)
    if centres.shape[-2] < 2:
        raise ValueError(f"a guide needs at least 2 centres, got {centres.shape[-2]}")
    gravity = np.asarray(gravity, dtype=float)
    if gravity.ndim < 1 or gravity.shape[-1] != 3:
        raise ValueError(f"gravity must have shape (3,) or (..., 3), got {gravity.shape}")
    linear_density = np.asarray(linear_density, dtype=float)
    speed = np.asarray(speed, dtype=float)
    friction = np.asarray(friction, dtype=float)
    n = centres.shape[-2]
    batch_shape = np.broadcast_shapes(
        centres.shape[:-2], gravity.shape[:-1], np.shape(entry_tension),
        linear_density.shape, speed.shape, friction.shape,
    )

    entry = np.broadcast_to(np.asarray(entry_tension, dtype=float), batch_shape)
    exit_tension = np.empty(batch_shape)
    min_tension = np.empty(batch_shape)
    normal_force = np.empty((n - 2,) + batch_shape)  # centre axis first: contiguous writes

    # March the batch a block of rows (first batch axis) at a time, so that the temporaries
    # stay small; the result does not depend on the block size.
    inputs = (centres, gravity, entry, linear_density, speed, friction)
    core_ndims = (2, 1, 0, 0, 0, 0)  # trailing non-batch axes of each input
    row_cells = math.prod(batch_shape[1:])
    rows_per_block = max(1, _BLOCK_CELLS // max(1, row_cells))
    blocks = [(slice(start, start + rows_per_block),)
              for start in range(0, batch_shape[0], rows_per_block)] if batch_shape else [(...,)]
    for block in blocks:
        block_inputs = [_block_rows(array, core_ndim, len(batch_shape), block)
                        for array, core_ndim in zip(inputs, core_ndims)]
        _march(*block_inputs, exit_tension[block], min_tension[block],
               normal_force[(slice(None),) + block])

    return TensionResult(
        exit_tension=exit_tension,
        entry_tension=entry,
        rise=exit_tension - entry,
        min_tension=min_tension,
        max_normal_force=normal_force.max(axis=0, initial=0.0),
        slack=min_tension < 0.0,
        normal_force=np.moveaxis(normal_force, 0, -1),  # (..., n-2)
    )


def _march(centres, gravity, entry_tension, linear_density, speed, friction,
           exit_tension, min_tension, normal_force):
    """model section 6's march for one block of the batch, written into the three output arrays."""
    n = centres.shape[-2]
    momentum = linear_density * speed**2  # rho v^2  (model section 5, F0)
    tension = np.broadcast_to(entry_tension, exit_tension.shape).copy()  # T = T_in
    min_tension[...] = tension

    next_tangent, next_length = unit3(centres[..., 1, :] - centres[..., 0, :])  # t_1, L_1
    for k in range(1, n):
        tangent, length = next_tangent, next_length  # t_k, L_k
        tension -= linear_density * length * dot3(gravity, tangent)  # T -= rho L_k (g . t_k)
        np.minimum(min_tension, tension, out=min_tension)
        if k > n - 2:
            break  # centre n-1 is the guide's end, not an interior centre
        next_tangent, next_length = unit3(centres[..., k + 1, :] - centres[..., k, :])
        # d_k = angle(t_k, t_{k+1}) = atan2(|t_k x t_{k+1}|, t_k . t_{k+1})
        turning = np.arctan2(norm3(np.cross(tangent, next_tangent)), dot3(tangent, next_tangent))
        inward, _ = unit3(next_tangent - tangent)  # n_k = unit(t_{k+1} - t_k)
        mean_tangent, _ = unit3(tangent + next_tangent)  # m_k = unit(t_k + t_{k+1})
        half_span = 0.5 * (length + next_length)  # s_k = (L_k + L_{k+1}) / 2
        # N_k = (rho v^2 - T) d_k n_k - rho s_k (g - (g . m_k) m_k), one component at a time
        bend = (momentum - tension) * turning  # (rho v^2 - T) d_k
        piece_mass = linear_density * half_span  # rho s_k
        gravity_along = dot3(gravity, mean_tangent)  # g . m_k
        magnitude = 0.0
        for axis in range(3):
            gravity_across = gravity[..., axis] - gravity_along * mean_tangent[..., axis]
            magnitude = magnitude + (bend * inward[..., axis] - piece_mass * gravity_across) ** 2
        magnitude = np.sqrt(magnitude)  # |N_k|
        normal_force[k - 1] = magnitude
        tension += friction * magnitude  # T += f |N_k|
        np.minimum(min_tension, tension, out=min_tension)

    exit_tension[...] = tension


def _block_rows(array, core_ndim, batch_ndim, block):
    """Rows ``block`` (a tuple) of an input's first batch axis, or the input if it broadcasts."""
    if batch_ndim == 0 or array.ndim - core_ndim < batch_ndim or array.shape[0] == 1:
        return array  # no first batch axis of its own: the same for every row
    return array[block]
