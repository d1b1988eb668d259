"""Independent oracles for heavy guides (issue 29), written without feedload's solver: the
gravity potential, its gradient, and SLSQP on the heavy energy.

A heavy guide adds the weight of its pieces (and of the belt they carry) to the spring
energy of docs/model.md section 4:

    E(X) = 1/2 sum_j k q_j^2  -  sum_{i=1}^{n-2} m_i g . p_i

with p_i the centre of piece B_i (the ``centres`` of :func:`~feedload.testing.kinematics.
forward_kinematics`) and g the gravity vector in the guide's own frame. B_0 and B_{n-1} are
held by their fittings, so their weights go straight to the mounts: ``m_0`` and ``m_{n-1}``
do not exist here. The closed-form hanging guides (the discrete catenary and the linear
cantilever) are in :mod:`feedload.testing.hanging`, which takes its inputs the way this
module does. Both share only the plain numpy kinematics (:mod:`feedload.testing.kinematics`)
and the end-pose constraint of :mod:`feedload.testing.reference` with the rest of the
package.

Conventions (here and in :mod:`feedload.testing.hanging`)
---------------------------------------------------------
- Units SI: m, kg, N, N m, J; gravity in [m/s^2]. Angles in [deg] at the public functions that
  take a guide angle (``angle_deg``), [rad] for joint coordinates.
- Frames: everything is in the frame the :class:`~feedload.solver.GuideProblem` lives in: the
  ship frame for the lower guide, the turret frame for the upper one. ``gravity`` must be given
  in that same frame: for the upper guide at train a use :func:`feedload.mount.turret_gravity`.
  The default config gravity is ``[0, 0, -9.80665]`` (z up, gravity down).
- Masses: ``masses_kg`` is a scalar (every interior piece B_1 ... B_{n-2} the same) or an array
  of the n-2 interior masses in piece order. For issue 29's config that is
  ``mass_per_piece + (linear_density * piece_length if carries_belt_weight else 0)``.
- Reactions are the wrench the GUIDE puts on a FITTING, as feedload reports them (docs/model.md
  section 4, ``reaction_force_N`` ...): the end one about the end piece's centre r_e, the start
  one about B_0's centre r_0. With weights, the two fittings and the weights balance:
  F_start + F_end = sum m_i g, and about r_0
  M_start + M_end + (r_e - r_0) x F_end = sum (p_i - r_0) x m_i g.

SLSQP with gravity: :func:`slsqp_heavy_minimum`
-----------------------------------------------
scipy SLSQP on the 4(n-1) joint coordinates, with the six end-pose equations of
:func:`feedload.testing.reference.pose_constraint` (their exact Jacobian) and the energy above,
bounded by the problem's joint limits. The potential's gradient is analytic and O(n): a point
force f_i at p_i does on the coordinates of joint j <= i what the wrench (f_i, (p_i - r_e) x f_i)
about the end does, so the weights beyond joint j act on it as the suffix-summed wrench
W_j = (sum_{i>=j} f_i, sum_{i>=j} (p_i - r_e) x f_i), and dV/dq = -J^T W_j column by column with J
the kinematics' pose Jacobian (:func:`potential_gradient`). The end wrench (the multipliers) is
recovered afterwards by least squares on the free coordinates, and the start wrench by the
balance. Use: issue 29 test 4 (SLSQP finds no lower energy than feedload at 10 or more angles of
an asymmetric heavy mount with stops), and test 5 (its reactions and feedload's agree).

How issue 29's tests should use it
----------------------------------
- Build the GuideProblem as feedload does (:func:`feedload.mount.problems`); take the masses
  from the config as above and gravity in the guide's frame. None of these oracles reads a
  config or imports the solver.
- Energies are negative once the potential dominates: compare "feedload never higher" as
  ``E_feedload <= E_oracle + rtol * abs(E_oracle)``, not ``E_oracle * (1 + rtol)``.
- Test 4: ``slsqp_heavy_minimum(problem, angle_deg, masses, g, starts=24)`` per angle (the
  bounds default to the problem's stops). About 1 to 3 s per start for 10 pieces and 5 to
  10 s for the example's 25-piece lower guide on this machine (at train 45 with the issue's
  1.74 kg a piece: E = 349.63 J, of it 8.47 J elastic, weight 392.5 N), so keep the mount small
  or mark the test slow. ``minima_J`` lists what it found.
- Test 5: the oracle's end reaction comes from the multipliers and its start reaction from the
  balance, so compare feedload's start reaction (from its own march) with
  ``start_reaction_*`` and its end reaction with ``reaction_*``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import minimize

from feedload.testing.kinematics import (
    energy,
    forward_kinematics,
    pose_jacobian,
    rotation_vector,
    target_pose,
)
from feedload.testing.reference import (
    POSE_TOL,
    SAME_ENERGY_RTOL,
    SAME_JOINTS_TOL,
    START_SPREAD_RAD,
    pose_constraint,
    pose_constraint_jacobian,
)

STANDARD_GRAVITY = 9.80665  # [m/s^2], the config's default |g|
ACTIVE_TOL = 1e-10  # a coordinate this close to a bound [rad] or [m] is on its stop


# --------------------------------------------------------------------------------------
# inputs


def interior_masses(problem, masses_kg):
    """Masses [kg] of all n pieces, zero at the held ends B_0 and B_{n-1}.

    ``masses_kg`` is a scalar (every interior piece) or the n-2 interior masses in order.
    """
    m = np.asarray(masses_kg, dtype=float)
    n = problem.n_pieces
    if m.ndim == 0:
        m = np.full(n - 2, float(m))
    if m.shape != (n - 2,):
        raise ValueError(f"masses_kg must be a scalar or {n - 2} interior masses, "
                         f"got shape {m.shape}")
    if not (np.isfinite(m).all() and (m >= 0).all()):
        raise ValueError(f"masses_kg must be finite and >= 0 [kg], got {m.tolist()}")
    return np.concatenate([[0.0], m, [0.0]])


def gravity_vector(gravity):
    """``gravity`` as a float 3-vector [m/s^2], refused unless finite."""
    g = np.asarray(gravity, dtype=float)
    if g.shape != (3,) or not np.isfinite(g).all():
        raise ValueError(f"gravity must be a finite 3-vector [m/s^2], got {gravity!r}")
    return g


# --------------------------------------------------------------------------------------
# the gravity potential and SLSQP


def potential(problem, joints, masses_kg, gravity):
    """Gravity potential V = -sum_{i=1}^{n-2} m_i g . p_i [J] of a guide shape."""
    _, centres = forward_kinematics(problem, np.reshape(joints, (-1, 4)))
    m = interior_masses(problem, masses_kg)
    return -float(m @ (centres @ gravity_vector(gravity)))


def weight_wrenches(problem, joints, masses_kg, gravity):
    """Per joint j, the weights beyond it as one wrench about the end centre, (n-1, 6).

    Row j-1 = (sum_{i>=j} m_i g [N], sum_{i>=j} (p_i - r_e) x m_i g [N m]): acting on the
    coordinates of joint j through the pose Jacobian's column, it does what the weights do.
    """
    _, centres = forward_kinematics(problem, np.reshape(joints, (-1, 4)))
    forces = interior_masses(problem, masses_kg)[:, None] * gravity_vector(gravity)[None, :]
    moments = np.cross(centres - centres[-1], forces)
    # joint j (row j-1) moves pieces j ... n-1: suffix sums from piece j
    tail_f = np.cumsum(forces[::-1], axis=0)[::-1][1:]
    tail_m = np.cumsum(moments[::-1], axis=0)[::-1][1:]
    return np.hstack([tail_f, tail_m])


def potential_gradient(problem, joints, masses_kg, gravity):
    """Analytic gradient dV/dX (n-1, 4) of :func:`potential`: [J/rad] = [N m] for the
    rotations, [N] for the slides."""
    joints = np.reshape(joints, (-1, 4))
    jac = pose_jacobian(problem, joints).reshape(6, -1, 4)
    wrench = weight_wrenches(problem, joints, masses_kg, gravity)
    return -np.einsum("kjc,jk->jc", jac, wrench)


@dataclass
class HeavyResult:
    """One SLSQP run on a heavy guide (or the lowest of several, :func:`slsqp_heavy_minimum`).

    Attributes
    ----------
    success : bool  SLSQP converged and the end pose holds to 1e-9 m and 1e-9 rad
    energy_J : float  E = elastic + potential [J]
    elastic_J, potential_J : float  The two parts [J]
    joints : ndarray (n-1, 4)  theta, psi, phi [rad], dz [m]
    centres : ndarray (n, 3)  Piece centres [m]
    position_error_m, rotation_error_rad : float  End pose error [m], [rad]
    active : ndarray (n-1, 4) of bool  Coordinates on a bound
    reaction_force_N, reaction_moment_Nm : ndarray (3,)  Guide on the end fitting, about r_e
    start_reaction_force_N, start_reaction_moment_Nm : ndarray (3,)  Guide on the start
        fitting, about r_0, from the balance with the weights (module docstring)
    stationarity : float  max |grad E - J^T lambda| on free coordinates over max |grad E| [-]
    weight_N : ndarray (3,)  sum m_i g [N]
    iterations : int; message : str
    minima_J : list of float  Distinct minima found over the starts, lowest first [J]
    """

    success: bool
    energy_J: float
    elastic_J: float
    potential_J: float
    joints: np.ndarray
    centres: np.ndarray
    position_error_m: float
    rotation_error_rad: float
    active: np.ndarray
    reaction_force_N: np.ndarray
    reaction_moment_Nm: np.ndarray
    start_reaction_force_N: np.ndarray
    start_reaction_moment_Nm: np.ndarray
    stationarity: float
    weight_N: np.ndarray
    iterations: int
    message: str
    minima_J: list = field(default_factory=list)


def _bounds(problem, bounds):
    """Lower and upper bound arrays (4(n-1),) from ``bounds`` (see slsqp_heavy_minimum)."""
    shape = (problem.n_joints, 4)
    if isinstance(bounds, str):
        if bounds != "problem":
            raise ValueError(f"bounds must be 'problem', None or (lower, upper), got {bounds!r}")
        lower, upper = problem.lower, problem.upper
    elif bounds is None:
        lower, upper = -np.inf, np.inf
    else:
        lower, upper = bounds
    lower = np.broadcast_to(np.asarray(lower, dtype=float), shape).ravel()
    upper = np.broadcast_to(np.asarray(upper, dtype=float), shape).ravel()
    if (lower > upper).any():
        raise ValueError("bounds: lower must be <= upper in every coordinate")
    return lower, upper


def end_wrench(problem, joints, masses_kg, gravity, free=None):
    """End fitting's wrench (F, M about r_e) on the guide, from stationarity, and its residual.

    Least squares of J_free^T lambda = grad E_free: at a KKT point the spring and weight
    gradients on the free coordinates are what the end wrench does on them.

    Returns
    -------
    lambda : ndarray (6,)  F [N], M [N m]
    stationarity : float  Residual relative to max |grad E| on the free coordinates [-]
    """
    joints = np.reshape(joints, (-1, 4))
    grad = (problem.stiffness * joints
            + potential_gradient(problem, joints, masses_kg, gravity)).ravel()
    jac = pose_jacobian(problem, joints)
    free = np.ones(grad.size, bool) if free is None else np.ravel(free)
    lam, *_ = np.linalg.lstsq(jac[:, free].T, grad[free], rcond=None)
    scale = max(np.abs(grad[free]).max(initial=0.0), 1e-300)
    residual = np.abs(jac[:, free].T @ lam - grad[free]).max(initial=0.0) / scale
    return lam, float(residual)


def reactions(problem, joints, masses_kg, gravity, lam):
    """Guide-on-fitting wrenches from the end multipliers ``lam`` and the weights.

    Returns (F_end, M_end about r_e, F_start, M_start about r_0), each (3,).
    """
    _, centres = forward_kinematics(problem, np.reshape(joints, (-1, 4)))
    forces = interior_masses(problem, masses_kg)[:, None] * gravity_vector(gravity)[None, :]
    r0, re = centres[0], centres[-1]
    f_end, m_end = -lam[:3], -lam[3:]
    f_start = forces.sum(axis=0) - f_end
    m_start = np.cross(centres - r0, forces).sum(axis=0) - m_end - np.cross(re - r0, f_end)
    return f_end, m_end, f_start, m_start


def slsqp_heavy_run(problem, angle_deg, masses_kg, gravity, x0=None, *, bounds="problem",
                    maxiter=1000, ftol=1e-14) -> HeavyResult:
    """One SLSQP run of the heavy energy from the start joints ``x0`` (zero if None).

    Parameters as in :func:`slsqp_heavy_minimum`; ``x0`` (n-1, 4) or (4(n-1),) is clipped
    into the bounds.
    """
    g = gravity_vector(gravity)
    masses = interior_masses(problem, masses_kg)[1:-1]
    angle = np.radians(float(angle_deg))
    k = np.tile(problem.stiffness, problem.n_joints)
    lower, upper = _bounds(problem, bounds)
    x0 = np.zeros(k.size) if x0 is None else np.ravel(np.asarray(x0, dtype=float))
    x0 = np.clip(x0, lower, upper)

    def fun(x):
        return 0.5 * float(np.dot(k, x * x)) + potential(problem, x, masses, g)

    def jac(x):
        return k * x + potential_gradient(problem, x, masses, g).ravel()

    box = None
    if np.isfinite(lower).any() or np.isfinite(upper).any():
        box = [(lo if np.isfinite(lo) else None, hi if np.isfinite(hi) else None)
               for lo, hi in zip(lower, upper)]
    constraint = {"type": "eq", "fun": lambda x: pose_constraint(problem, x, angle),
                  "jac": lambda x: pose_constraint_jacobian(problem, x, angle)}
    res = minimize(fun, x0, jac=jac, method="SLSQP", bounds=box, constraints=[constraint],
                   options={"maxiter": maxiter, "ftol": ftol})
    x = np.clip(res.x, lower, upper)
    joints = x.reshape(-1, 4)
    frames, centres = forward_kinematics(problem, joints)
    target_R, target_r = target_pose(problem, angle)
    position_error = float(np.linalg.norm(centres[-1] - target_r))
    rotation_error = float(np.linalg.norm(rotation_vector(frames[-1] @ target_R.T)))
    flipped = np.trace(target_R.T @ frames[-1]) <= 1.0  # 180 deg looks like 0 to the vector
    holds = position_error <= POSE_TOL and rotation_error <= POSE_TOL and not flipped
    active = ((x - lower <= ACTIVE_TOL) | (upper - x <= ACTIVE_TOL)).reshape(-1, 4)
    lam, stationarity = end_wrench(problem, joints, masses, g, ~active)
    f_end, m_end, f_start, m_start = reactions(problem, joints, masses, g, lam)
    message = str(res.message)
    if res.success and not holds:
        message = (f"end pose misses by {position_error:.3g} m, {rotation_error:.3g} rad"
                   + (" (rotation error above 90 deg)" if flipped else ""))
    elastic = energy(problem, joints)
    pot = potential(problem, joints, masses, g)
    return HeavyResult(
        success=bool(res.success and holds), energy_J=elastic + pot, elastic_J=elastic,
        potential_J=pot, joints=joints, centres=centres, position_error_m=position_error,
        rotation_error_rad=rotation_error, active=active, reaction_force_N=f_end,
        reaction_moment_Nm=m_end, start_reaction_force_N=f_start,
        start_reaction_moment_Nm=m_start, stationarity=stationarity,
        weight_N=masses.sum() * g, iterations=int(res.nit), message=message)


def slsqp_heavy_minimum(problem, angle_deg, masses_kg, gravity, starts=17, bounds="problem",
                        *, seed=0, maxiter=1000, ftol=1e-14) -> HeavyResult:
    """Lowest energy SLSQP finds for a heavy guide at one angle, over several starts.

    Parameters
    ----------
    problem : feedload.solver.GuideProblem
    angle_deg : float  Guide angle (train or elevation) [deg]
    masses_kg : float or array_like (n-2,)  Interior piece masses [kg] (module docstring)
    gravity : array_like (3,)  Gravity in the problem's frame [m/s^2]
    starts : int or array_like (s, n-1, 4)
        An int: the straight guide (all joints 0) and starts-1 random ones, joint rotations
        from Normal(0, 0.1 rad) with ``numpy.random.default_rng(seed)``, slides 0 (as
        :func:`feedload.testing.reference.multistart_minima`). An array: those start joints.
    bounds : 'problem' (default), None, or (lower, upper)
        'problem': the problem's joint limits (unbounded where they are infinite); None: no
        bounds; or bound arrays broadcast to (n-1, 4) [rad], [m].
    seed, maxiter, ftol : as above; SLSQP's iteration limit and energy goal [J]

    Returns
    -------
    HeavyResult
        The lowest successful run, with ``minima_J`` the distinct minima found (energies
        within 1e-9 relative and joints within 1e-6 are one), or, if no run succeeded, the
        run with the smallest end pose error (``success`` False).
    """
    if isinstance(starts, (int, np.integer)):
        if starts < 1:
            raise ValueError(f"starts must be >= 1, got {starts}")
        rng = np.random.default_rng(seed)
        x0 = np.zeros((int(starts), problem.n_joints, 4))
        x0[1:, :, :3] = rng.normal(0.0, START_SPREAD_RAD, (int(starts) - 1, problem.n_joints, 3))
    else:
        x0 = np.asarray(starts, dtype=float).reshape(-1, problem.n_joints, 4)
    runs = [slsqp_heavy_run(problem, angle_deg, masses_kg, gravity, x, bounds=bounds,
                            maxiter=maxiter, ftol=ftol) for x in x0]
    good = sorted((r for r in runs if r.success), key=lambda r: r.energy_J)
    if not good:
        return min(runs, key=lambda r: r.position_error_m + r.rotation_error_rad)
    kept = []
    for result in good:
        if not any(abs(result.energy_J - other.energy_J)
                   <= SAME_ENERGY_RTOL * max(abs(other.energy_J), 1e-300)
                   and np.abs(result.joints - other.joints).max() <= SAME_JOINTS_TOL
                   for other in kept):
            kept.append(result)
    best = kept[0]
    best.minima_J = [r.energy_J for r in kept]
    return best
