"""Closed-form oracles of hanging heavy guides (issue 29): the discrete catenary of a guide
with pin joints, and the linear clamped cantilever with its continuum limit.

Neither solves an energy problem numerically over the joints: the catenary is a root find
in 2 unknowns, the cantilever a sum of lever moments. Inputs follow the conventions of
:mod:`feedload.testing.heavy` (SI units, the guide's own frame, ``masses_kg`` a scalar or
the n-2 interior masses, reactions as the guide puts them on its fittings), whose potential
and SLSQP oracle these are checked against in tests/testing/test_heavy_oracles.py.

1. The discrete catenary: :func:`discrete_catenary`, :func:`guide_catenary`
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
joints approach :func:`guide_catenary` as k -> 0, O(k), with a very stiff slide).

2. The clamped cantilever, small deflections: :func:`linear_cantilever`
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
- Test 3: ``guide_catenary(problem, angle_deg, masses, g)`` is the k -> 0 limit of a guide
  whose slides do not move; with a finite ``axial`` stiffness the links stretch by about
  T / k_d, so keep T / (k_d l) well below the gap measured (k_d = 1e8 N/m in
  tests/solver/test_heavy.py). SLSQP's bounds can lock the slide; feedload cannot: the
  config refuses limits.axial [0, 0] and a GuideProblem with lower == upper stops the
  solver with a ZeroDivisionError. Measured here (10 pieces of 0.1 m, 0.2 kg, soft bend_y,
  SLSQP): shape gap 9.7e-4 m at k = 1e-2 N m/rad and 1.0e-4 m at k = 1e-3, first order in
  k. SLSQP itself stalls (1000 iterations, no convergence) when bend_x and twist are soft
  too, since those directions then cost almost nothing; the catenary oracle does not care.
  Nor does feedload's Newton in the joint coordinates, but its shooting on the end wrench
  cannot get there: its sensitivity grows like (T l / k)^N.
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

from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from feedload.testing.heavy import STANDARD_GRAVITY, gravity_vector, interior_masses
from feedload.testing.kinematics import forward_kinematics, target_pose

CATENARY_TOL = 1e-13  # root-find goal: the last node lands on B to this times N l [-]


# --------------------------------------------------------------------------------------
# 1. the catenary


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
    g = gravity_vector(gravity)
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
    g = gravity_vector(gravity)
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
# 2. the clamped cantilever, linear theory


@dataclass
class LinearCantilever:
    """Small-deflection solution of a guide clamped at B_0 (module docstring).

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
    g_local = problem.start_R.T @ gravity_vector(gravity)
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
