"""Independent oracles for heavy guides (issue 29), written without feedload's solver.

A heavy guide adds the weight of its pieces (and of the belt they carry) to the spring
energy of docs/model.md section 4:

    E(X) = 1/2 sum_j k q_j^2  -  sum_{i=1}^{n-2} m_i g . p_i

with p_i the centre of piece B_i (the ``centres`` of :func:`~feedload.testing.kinematics.
forward_kinematics`) and g the gravity vector in the guide's own frame. B_0 and B_{n-1} are
held by their fittings, so their weights go straight to the mounts: ``m_0`` and ``m_{n-1}``
do not exist here. This module holds three oracles that issue 29's tests can compare
feedload's heavy solver with. They share only the plain numpy kinematics
(:mod:`feedload.testing.kinematics`) and the end-pose constraint of
:mod:`feedload.testing.reference` with the rest of the package.

Conventions (all three)
-----------------------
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

1. SLSQP with gravity: :func:`slsqp_heavy_minimum`
--------------------------------------------------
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

2. The discrete catenary: :func:`discrete_catenary`, :func:`guide_catenary`
---------------------------------------------------------------------------
In feedload's kinematics joint j pivots at the centre of B_{j-1}, and the centre of B_j sits
l + dz_j further along B_j's axis (docs/model.md section 3). So the points the pins turn about
are the piece centres, and the rigid part between two pins is the centre-to-centre segment
p_{j-1} -> p_j, pointing along B_j's axis. With zero bending and twist stiffness and no slide
(dz = 0), a guide is therefore a pin-jointed chain of links of length l whose nodes are the
piece centres, each interior node carrying its piece's mass m_i as a point mass (the energy
sees a piece's weight only at its centre, which is the node). The end fitting holds
B_{n-1}'s pose, hence also the node p_{n-2} = r_e - l R_e e_z, since the last link lies along
B_{n-1}'s axis. The hanging chain is thus the n-2 links p_0 ... p_{n-2} between the two fixed
points p_0 = r_0 and p_{n-2}, with masses at p_1 ... p_{n-3}; the mass m_{n-2} sits on a held
node and goes straight into the end reaction.

:func:`discrete_catenary` solves any such chain: N links of length l between two fixed points A
and B, masses at the N-1 interior nodes. A link carries only a tension T_i along itself (node
i-1 -> i). Each node's balance, T_{i+1} = T_i - m_i g, keeps the horizontal component H the
same in every link and raises the vertical one by m_i |g| at each node. The chain is fixed by
(H, V_1): a Newton root find of the two equations "the last node lands on B" (analytic 2 x 2
Jacobian). It returns the nodes, the link tensions and the forces on the two supports.
:func:`guide_catenary` maps a GuideProblem onto it as above and returns the guide's reactions:
on the end fitting -T_N + m_{n-2} g with the moment of that force about r_e (the pin at p_{n-2}
carries no moment); on the start fitting T_1 with no moment (joint 1 pivots at r_0).
:func:`continuous_catenary` is the closed form y = a cosh((x - x0)/a) + c of the continuous
chain, used to start the root find and as the n -> infinity limit. Lumping a continuous chain
(weight w per length) as the issue's model does, each interior node carrying w l and each
support the half link w l / 2 next to it, the discrete link directions are the continuous
tangent at the link midpoints: the nodes are the midpoint rule of the tangent's integral, so
nodes and forces approach the continuous chain as O(1/N^2). Use: issue 29 test 3 (very soft
joints approach :func:`guide_catenary` as k -> 0, O(k), with a locked or very stiff slide).

3. The clamped cantilever, small deflections: :func:`linear_cantilever`
------------------------------------------------------------------------
B_0 clamped, gravity across the guide, masses m_i at p_1 ... p_{n-2}, no end load. In linear
theory the moment arms are measured along the straight guide, so joint j (pivot p_{j-1} at
x = (j-1) l) carries M_j = sum_{i=j}^{n-2} m_i g (i - j + 1) l and turns by theta_j = M_j / k;
link j's slope is phi_j = theta_1 + ... + theta_j, the tip slope phi_{n-1} and the tip
deflection l sum_j phi_j. :func:`linear_cantilever_joints` gives the same in 3-D for a
GuideProblem (theta from gravity's x part with k_y, psi from its y part with k_x, dz from its
axial part with k_d, phi = 0), and :func:`linear_cantilever_tip_pose` the pose forward
kinematics then gives B_{n-1}. Use: issue 29 test 2 (prescribe the end at that tip pose; the
end reaction vanishes to the order of the load squared), and the continuum formulas with
:func:`cantilever_continuum`.

*Its continuum limit* (derivation of the orders the tests check). N = n-1 links, L = N l (the
straight length r_0 to r_e, the issue's L), P = m g per piece, w = P / l, EI = k l. With equal
masses, M_j = P l (N-j)(N-j+1)/2, so theta_j = w l^3 (N-j)(N-j+1) / (2 EI) and

    tip slope       = sum_j theta_j = w l^3/(2EI) sum_{m=0}^{N-1} m(m+1)
                    = w l^3 (N-1)N(N+1)/(6 EI)           = w L^3/(6 EI) (1 - 1/N^2)
    tip deflection  = l sum_j (N-j+1) theta_j = w l^4/(2EI) sum_{m=0}^{N-1} m(m+1)^2
                    = w l^4 (N-1)N(N+1)(3N+2)/(24 EI)    = w L^4/(8 EI) (1 - 1/N^2)(1 + 2/(3N))

using sum m(m+1)^2 = (N-1)N(N+1)(3N+2)/12. The slope converges at second order; the deflection
at first order with leading error +2/(3N). Two first-order effects meet there: the springs
lump each link's compliance at its root pivot (where the moment is largest), and the tip
piece's weight is missing (the end fitting holds B_{n-1}); they cancel in the slope, not in
the deflection.

How issue 29's tests should use them
------------------------------------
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
- Test 3: ``guide_catenary(problem, angle_deg, masses, g)`` is the k -> 0 limit of a guide
  whose slides do not move; with a finite ``axial`` stiffness the links stretch by about
  T / k_d, so lock the slide (limits.axial [0, 0]) or keep T / (k_d l) well below the gap
  measured. Measured here (10 pieces of 0.1 m, 0.2 kg, soft bend_y): shape gap 9.7e-4 m at
  k = 1e-2 N m/rad and 1.0e-4 m at k = 1e-3, first order in k. SLSQP itself stalls (1000
  iterations, no convergence) when bend_x and twist are soft too, since those directions
  then cost almost nothing; the catenary oracle does not care.
- Test 2: ``R, r = linear_cantilever_tip_pose(problem, masses, g)``, then
  ``dataclasses.replace(problem, end_R=R, end_r=r)`` solved at angle 0. The end reaction
  is then first order in the load relative to the weight (measured 0.42 x weight x tip
  deflection / L on a 9-piece guide: an axial thrust, which makes up for the weights' arms
  shortening as the guide slopes), the joints within
  (deflection / L)^2 of :func:`linear_cantilever_joints`. For the continuum comparison
  ``cantilever_continuum(m g / l, (n-1) l, k l)`` with the factors above: for the example's
  lower guide (N = 24) the discrete tip sags 2.6 % more and turns 0.17 % less than the beam.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import brentq, minimize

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
CATENARY_TOL = 1e-13  # root-find goal: the last node lands on B to this times N l [-]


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


def _gravity(gravity):
    g = np.asarray(gravity, dtype=float)
    if g.shape != (3,) or not np.isfinite(g).all():
        raise ValueError(f"gravity must be a finite 3-vector [m/s^2], got {gravity!r}")
    return g


# --------------------------------------------------------------------------------------
# 1. the gravity potential and SLSQP


def potential(problem, joints, masses_kg, gravity):
    """Gravity potential V = -sum_{i=1}^{n-2} m_i g . p_i [J] of a guide shape."""
    _, centres = forward_kinematics(problem, np.reshape(joints, (-1, 4)))
    m = interior_masses(problem, masses_kg)
    return -float(m @ (centres @ _gravity(gravity)))


def weight_wrenches(problem, joints, masses_kg, gravity):
    """Per joint j, the weights beyond it as one wrench about the end centre, (n-1, 6).

    Row j-1 = (sum_{i>=j} m_i g [N], sum_{i>=j} (p_i - r_e) x m_i g [N m]): acting on the
    coordinates of joint j through the pose Jacobian's column, it does what the weights do.
    """
    _, centres = forward_kinematics(problem, np.reshape(joints, (-1, 4)))
    forces = interior_masses(problem, masses_kg)[:, None] * _gravity(gravity)[None, :]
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
    forces = interior_masses(problem, masses_kg)[:, None] * _gravity(gravity)[None, :]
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
    g = _gravity(gravity)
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


# --------------------------------------------------------------------------------------
# 2. the catenary


@dataclass
class ContinuousCatenary:
    """y = a cosh((x - x0)/a) + c through (0, 0) and (span, rise), in the vertical plane.

    x horizontal from A towards B [m], y up [m]; H = w a the horizontal tension [N].
    """

    a: float
    x0: float
    c: float
    span: float
    rise: float
    length: float
    weight_per_length: float

    @property
    def horizontal_N(self):
        return self.weight_per_length * self.a

    def y(self, x):
        return self.a * np.cosh((np.asarray(x) - self.x0) / self.a) + self.c

    def slope(self, x):
        return np.sinh((np.asarray(x) - self.x0) / self.a)

    def support_forces(self):
        """Forces the chain puts on A and on B, each (horizontal, up) [N]."""
        h = self.horizontal_N
        return (np.array([h, h * float(self.slope(0.0))]),
                np.array([-h, -h * float(self.slope(self.span))]))


def continuous_catenary(span, rise, length, weight_per_length) -> ContinuousCatenary:
    """The continuous chain of ``length`` [m] and weight per length [N/m] hung from A = (0, 0)
    to B = (span, rise) [m]: sqrt(L^2 - h^2) = 2 a sinh(D / 2a) fixes a (a 1-D bracketed root),
    then x0 = D/2 - a artanh(h / L) and c = -a cosh(x0 / a)."""
    chord = np.hypot(span, rise)
    if not (span > 0 and length > chord and weight_per_length > 0):
        raise ValueError(f"continuous_catenary needs span > 0, length > chord and w > 0, got "
                         f"span {span}, rise {rise}, length {length}, w {weight_per_length}")
    ratio = np.sqrt(length**2 - rise**2) / span  # sinh(t)/t with t = span / (2a)
    hi = 1.0
    while np.sinh(hi) / hi < ratio:
        hi *= 2.0
    t = brentq(lambda t: np.sinh(t) / t - ratio, 1e-12, hi, xtol=1e-15, rtol=1e-15)
    a = span / (2.0 * t)
    x0 = 0.5 * span - a * np.arctanh(rise / length)
    return ContinuousCatenary(a=a, x0=x0, c=-a * np.cosh(x0 / a), span=span, rise=rise,
                              length=length, weight_per_length=weight_per_length)


@dataclass
class DiscreteCatenary:
    """A pin-jointed chain of N links hanging between two fixed points.

    Attributes
    ----------
    nodes : ndarray (N+1, 3)  Node positions, A first, B last [m]
    tensions_N : ndarray (N, 3)  Link i's tension vector T_i, pointing from node i-1 to i [N]
    horizontal_N : float  H, the horizontal part of every T_i [N]
    vertical_N : ndarray (N,)  V_i, T_i's component up (against gravity) [N]
    start_force_N, end_force_N : ndarray (3,)  What the chain puts on A (T_1) and on B (-T_N)
    residual_m : float  |last node - B| after the root find [m]
    iterations : int  Newton iterations
    """

    nodes: np.ndarray
    tensions_N: np.ndarray
    horizontal_N: float
    vertical_N: np.ndarray
    start_force_N: np.ndarray
    end_force_N: np.ndarray
    residual_m: float
    iterations: int


def _march(h, v1, weights, length):
    """Horizontal and vertical reach of the chain and their Jacobian over (H, V_1)."""
    v = v1 + np.concatenate([[0.0], np.cumsum(weights)])
    t = np.hypot(h, v)
    reach = length * np.array([np.sum(h / t), np.sum(v / t)])
    t3 = t**3
    jac = length * np.array([[np.sum(v * v / t3), -np.sum(h * v / t3)],
                             [-np.sum(h * v / t3), np.sum(h * h / t3)]])
    return reach, jac, v


def discrete_catenary(start, end, n_links, link_length, masses_kg, gravity,
                      maxiter=100) -> DiscreteCatenary:
    """Static equilibrium of N rigid links of length l pinned to A = ``start`` and B = ``end``.

    Parameters
    ----------
    start, end : array_like (3,)  The fixed points [m]; B - A must not be along gravity
    n_links : int  N >= 2
    link_length : float  l [m]; N l must exceed |B - A|
    masses_kg : float or array_like (N-1,)  Point masses at the interior nodes [kg], not all 0
    gravity : array_like (3,)  [m/s^2]

    The chain lies in the vertical plane through A and B. Unknowns H > 0 (solved as ln H) and
    V_1; Newton with step halving from the continuous catenary of the same length and
    weight; the last node must land on B to 1e-13 N l.
    """
    a_pt, b_pt = np.asarray(start, dtype=float), np.asarray(end, dtype=float)
    g = _gravity(gravity)
    n_links = int(n_links)
    if n_links < 2:
        raise ValueError(f"n_links must be >= 2, got {n_links}")
    m = np.asarray(masses_kg, dtype=float)
    m = np.full(n_links - 1, float(m)) if m.ndim == 0 else m
    if m.shape != (n_links - 1,) or not (m >= 0).all() or not m.sum() > 0:
        raise ValueError(f"masses_kg must be >= 0, not all 0, scalar or {n_links - 1} values")
    up = -g / np.linalg.norm(g)
    chord = b_pt - a_pt
    rise = float(chord @ up)
    horiz = chord - rise * up
    span = float(np.linalg.norm(horiz))
    total = n_links * link_length
    if span <= 1e-12 * total:
        raise ValueError("discrete_catenary: B is straight above or below A (no plane)")
    if np.linalg.norm(chord) >= total:
        raise ValueError(f"discrete_catenary: the chain ({total} m) must be longer than "
                         f"the chord ({np.linalg.norm(chord)} m)")
    across = horiz / span
    weights = m * np.linalg.norm(g)
    scale = weights.sum()
    guess = continuous_catenary(span, rise, total, scale / total)
    h = guess.horizontal_N
    v1 = h * float(guess.slope(0.0)) + 0.5 * weights[0]  # link 1 is tangent at its middle
    y = np.array([np.log(h / scale), v1 / scale])
    target = np.array([span, rise])

    def residual(y):
        reach, jac, v = _march(scale * np.exp(y[0]), scale * y[1], weights, link_length)
        # columns over (ln H, V_1 / scale)
        jac = jac * np.array([scale * np.exp(y[0]), scale])
        return reach - target, jac, v

    r, jac, v = residual(y)
    iterations = 0
    while np.linalg.norm(r) > CATENARY_TOL * total and iterations < maxiter:
        step = np.linalg.solve(jac, -r)
        for _ in range(60):  # halve until the miss shrinks
            trial = residual(y + step)
            if np.linalg.norm(trial[0]) < np.linalg.norm(r):
                break
            step = 0.5 * step
        y = y + step
        r, jac, v = trial
        iterations += 1
    if np.linalg.norm(r) > CATENARY_TOL * total:
        raise RuntimeError(f"discrete_catenary: no convergence, miss {np.linalg.norm(r):.3g} m")
    h = scale * np.exp(y[0])
    tensions = h * across[None, :] + v[:, None] * up[None, :]
    steps = link_length * tensions / np.linalg.norm(tensions, axis=1)[:, None]
    nodes = a_pt + np.vstack([np.zeros(3), np.cumsum(steps, axis=0)])
    return DiscreteCatenary(nodes=nodes, tensions_N=tensions, horizontal_N=float(h),
                            vertical_N=v, start_force_N=tensions[0].copy(),
                            end_force_N=-tensions[-1], residual_m=float(np.linalg.norm(
                                nodes[-1] - b_pt)), iterations=iterations)


@dataclass
class GuideCatenary:
    """A guide with pin joints (zero stiffness) and no slide, hanging under its weight.

    Attributes
    ----------
    chain : DiscreteCatenary  Links p_0 ... p_{n-2} (module docstring)
    centres : ndarray (n, 3)  All piece centres, p_{n-1} = r_e [m]
    reaction_force_N, reaction_moment_Nm : ndarray (3,)  Guide on the end fitting, about r_e
    start_reaction_force_N, start_reaction_moment_Nm : ndarray (3,)  Guide on the start
        fitting, about r_0 (the moment is 0: joint 1 pivots at r_0)
    """

    chain: DiscreteCatenary
    centres: np.ndarray
    reaction_force_N: np.ndarray
    reaction_moment_Nm: np.ndarray
    start_reaction_force_N: np.ndarray
    start_reaction_moment_Nm: np.ndarray


def guide_catenary(problem, angle_deg, masses_kg, gravity) -> GuideCatenary:
    """The zero-stiffness, no-slide limit of a heavy guide at ``angle_deg`` [deg].

    Needs n >= 4 pieces (two or more hanging links) and p_{n-2} = r_e - l R_e e_z closer to
    r_0 than (n-2) l.
    """
    if problem.n_pieces < 4:
        raise ValueError(f"guide_catenary needs n_pieces >= 4, got {problem.n_pieces}")
    m = interior_masses(problem, masses_kg)
    g = _gravity(gravity)
    end_R, end_r = target_pose(problem, np.radians(float(angle_deg)))
    held = end_r - problem.piece_length * end_R[:, 2]
    chain = discrete_catenary(problem.start_r, held, problem.n_pieces - 2,
                              problem.piece_length, m[1:-2], g)
    f_end = chain.end_force_N + m[-2] * g
    return GuideCatenary(chain=chain, centres=np.vstack([chain.nodes, end_r]),
                         reaction_force_N=f_end, reaction_moment_Nm=np.cross(held - end_r, f_end),
                         start_reaction_force_N=chain.start_force_N,
                         start_reaction_moment_Nm=np.zeros(3))


# --------------------------------------------------------------------------------------
# 3. the clamped cantilever, linear theory


@dataclass
class LinearCantilever:
    """Small-deflection solution of a guide clamped at B_0 (module docstring, oracle 3).

    Deflections and slopes are positive along the gravity component that bends the guide.

    Attributes
    ----------
    rotations_rad : ndarray (N,)  theta_j = M_j / k, joints 1 ... N = n-1
    moments_Nm : ndarray (N,)  M_j, the weights' moment about joint j's pivot
    slopes_rad : ndarray (N,)  Link j's slope, theta_1 + ... + theta_j
    deflections_m : ndarray (N+1,)  Centres p_0 ... p_{n-1} across the guide [m]
    tip_deflection_m, tip_slope_rad : float  Of B_{n-1}
    length_m : float  L = N l;  weight_per_length_N_m : float  w = m g / l (mean);
    EI_Nm2 : float  k l
    """

    rotations_rad: np.ndarray
    moments_Nm: np.ndarray
    slopes_rad: np.ndarray
    deflections_m: np.ndarray
    tip_deflection_m: float
    tip_slope_rad: float
    length_m: float
    weight_per_length_N_m: float
    EI_Nm2: float


def linear_cantilever(n_pieces, piece_length, bend_stiffness, masses_kg,
                      gravity=STANDARD_GRAVITY) -> LinearCantilever:
    """Joint rotations and deflections of the clamped guide in linear theory.

    Parameters
    ----------
    n_pieces : int  n >= 2
    piece_length : float  l [m]
    bend_stiffness : float  k of the joints' rotation in the bending plane [N m/rad]
    masses_kg : float or array_like (n-2,)  Masses of B_1 ... B_{n-2} [kg]
    gravity : float  Gravity's component across the guide [m/s^2] (signed)
    """
    n = int(n_pieces)
    m = np.asarray(masses_kg, dtype=float)
    m = np.full(n - 2, float(m)) if m.ndim == 0 else m
    if n < 2 or m.shape != (n - 2,):
        raise ValueError(f"linear_cantilever: n_pieces >= 2 and {n - 2} masses, got {n}, "
                         f"shape {m.shape}")
    pieces = np.arange(1, n - 1)            # i, the loaded centres
    pivots = np.arange(0, n - 1)            # j - 1, pivot of joint j
    arm = (pieces[None, :] - pivots[:, None]) * piece_length
    moments = (np.where(arm > 0, arm, 0.0) * (m * gravity)[None, :]).sum(axis=1)
    rotations = moments / bend_stiffness
    slopes = np.cumsum(rotations)
    deflections = np.concatenate([[0.0], np.cumsum(piece_length * slopes)])
    length = (n - 1) * piece_length
    return LinearCantilever(rotations_rad=rotations, moments_Nm=moments, slopes_rad=slopes,
                            deflections_m=deflections, tip_deflection_m=float(deflections[-1]),
                            tip_slope_rad=float(slopes[-1]), length_m=length,
                            weight_per_length_N_m=float(m.mean() * gravity / piece_length)
                            if m.size else 0.0,
                            EI_Nm2=bend_stiffness * piece_length)


def cantilever_continuum(weight_per_length, length, EI):
    """Euler-Bernoulli cantilever under a uniform load: tip deflection w L^4/(8 EI) [m] and
    tip slope w L^3/(6 EI) [rad]."""
    return (weight_per_length * length**4 / (8.0 * EI),
            weight_per_length * length**3 / (6.0 * EI))


def linear_cantilever_joints(problem, masses_kg, gravity):
    """Linear-theory joints (n-1, 4) of a GuideProblem clamped at B_0 with a free tip.

    In B_0's frame (x, y, z = start_R columns), gravity's x part bends about y (theta, k_y),
    its y part about x (psi = -(that rotation), k_x: Rx turns z towards -y), its z part
    stretches the slides (dz_j = sum_{i>=j} m_i g_z / k_d); no twist.
    """
    m = interior_masses(problem, masses_kg)[1:-1]
    g_local = problem.start_R.T @ _gravity(gravity)
    k_y, k_x, _k_z, k_d = problem.stiffness
    n, step = problem.n_pieces, problem.piece_length
    theta = linear_cantilever(n, step, k_y, m, g_local[0]).rotations_rad
    psi = -linear_cantilever(n, step, k_x, m, g_local[1]).rotations_rad
    tail = np.concatenate([np.cumsum(m[::-1])[::-1], [0.0]])  # masses of pieces >= j
    dz = tail * g_local[2] / k_d
    return np.column_stack([theta, psi, np.zeros(n - 1), dz])


def linear_cantilever_tip_pose(problem, masses_kg, gravity):
    """Frame (3, 3) and centre (3,) [m] of B_{n-1} for :func:`linear_cantilever_joints`: the
    end pose to prescribe (at angle 0) so that the guide hangs as a free cantilever."""
    frames, centres = forward_kinematics(problem, linear_cantilever_joints(problem, masses_kg,
                                                                           gravity))
    return frames[-1], centres[-1]
