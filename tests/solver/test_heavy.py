"""Heavy guides (issue 29, "Done means" 1-6): feedload's solver against answers known
without it.

The guides are made heavy at the solver level (``GuideProblem.weights``, one weight [N] per
interior piece), not through a config. The references are the closed forms and the
independent optimiser of :mod:`feedload.testing.heavy` and :mod:`feedload.testing.hanging`
(plain numpy, no solver), the numbers of the massless solver before gravity came in, and
the statics of a rigid body. Each tolerance says where it comes from.

Energies: feedload measures gravity's potential from B_0's centre,
E = 1/2 sum k q^2 - sum W_i . (p_i - p_0); the oracles use -sum m_i g . p_i. The two differ
by the constant sum W_i . p_0, which :func:`oracle_shift` adds before any comparison.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from conftest import make_config, pose
from scipy.linalg import null_space
from scipy.spatial.transform import Rotation

from feedload import mount
from feedload.fittings import fitting_reactions
from feedload.solver import GuideProblem, active_set, kernels, solve_branches, stability
from feedload.solver.certify import certificate_at
from feedload.solver.problem import piece_weights
from feedload.testing import hanging, heavy
from feedload.testing.kinematics import forward_kinematics, pose_jacobian, rot_y

G = 9.80665
DOWN = np.array([0.0, 0.0, -G])
FREE = np.full(4, np.inf)
EXAMPLE = mount.problems(make_config())
#: the issue's heavy lower guide: 0.3 kg a piece plus its 18 kg/m belt over 0.08 m [kg]
ISSUE_MASS = 1.74


def with_mass(problem, mass_kg, gravity=DOWN):
    """``problem`` with ``mass_kg`` on each interior piece under ``gravity`` [m/s^2]."""
    return dataclasses.replace(problem, weights=piece_weights(
        problem.n_pieces, mass_kg * np.asarray(gravity, dtype=float)))


def oracle_shift(problem):
    """sum W_i . p_0 [J]: feedload's energy minus the oracles' for the same shape."""
    return float(np.sum(problem.weights @ problem.start_r))


def horizontal_guide(n, length, stiffness, end_R=None, end_r=None, lower=-FREE, upper=FREE):
    """A guide clamped at the origin with B_0's axis along +x (its x axis points down),
    ending straight unless told; the end turns about the y axis through the origin."""
    start_R = rot_y(np.pi / 2)
    return GuideProblem(
        name="test", n_pieces=n, piece_length=length, stiffness=np.array(stiffness, float),
        lower=np.array(lower, float), upper=np.array(upper, float), start_R=start_R,
        start_r=np.zeros(3), end_R=start_R if end_R is None else end_R,
        end_r=start_R[:, 2] * (n - 1) * length if end_r is None else np.asarray(end_r, float),
        axis_point=np.zeros(3), axis_direction=np.array([0.0, 1.0, 0.0]))


def target(problem, angle_deg):
    """The kernels' Target of ``problem`` at ``angle_deg``."""
    targets = problem.targets([np.radians(angle_deg)])
    return kernels.Target(targets.R[0], targets.r[0])


def newton(problem, angle_deg_or_target, wrench, iterations=60):
    """Newton on the end wrench from ``wrench``: (converged, wrench, joints)."""
    aim = angle_deg_or_target if isinstance(angle_deg_or_target, kernels.Target) \
        else target(problem, angle_deg_or_target)
    lam, q = np.empty(6), np.empty((problem.n_joints, 4))
    status, _ = kernels.newton_solve(problem.arrays, np.asarray(wrench, dtype=float), aim,
                                     kernels.NewtonSettings(iterations, 0.0, False), lam, q,
                                     np.empty(6), np.empty((6, 6)))
    return status == kernels.CONVERGED, lam, q


def centres_of(problem, joints):
    return forward_kinematics(problem, joints)[1]


# ----------------------------------------------------------------------------------------
# 1. mass 0


#: the lowest energies [J] and minima counts at these angles, from the solver before
#: gravity came in (commit 35b38be, the same solve_branches call): bit for bit on the
#: machine that wrote them; 1e-12 relative leaves room for another BLAS's last bits
PRE_GRAVITY = {
    "lower": ((-30.0, 0.0, 45.0), (-60.0, 60.0),
              (3.1801117378966586, 3.0277917938294667, 3.371762558141031), (8, 8, 8)),
    "upper": ((0.0, 30.0, 60.0), (-10.0, 80.0),
              (23.138355662091996, 29.199469729442775, 24.299465742481107), (4, 4, 4)),
}


@pytest.mark.parametrize("name", ["lower", "upper"])
def test_zero_weights_solve_as_the_massless_guide(name):
    """Weights all zero are the massless guide: every minimum (energy, joints, wrench,
    branch) bit for bit, and the lowest ones are today's (PRE_GRAVITY)."""
    angles, search, energies, counts = PRE_GRAVITY[name]
    problem = EXAMPLE[name]
    zero = dataclasses.replace(problem, weights=np.zeros((problem.n_pieces, 3)))
    assert not zero.is_heavy
    runs = [solve_branches(p, angles, search_range_deg=search, folds=False)
            for p in (problem, zero)]
    for massless, weightless in zip(*(run.minima for run in runs)):
        assert len(massless) == len(weightless)
        for a, b in zip(massless, weightless):
            assert a.energy_J == b.energy_J and a.branch_id == b.branch_id
            assert a.joints.tobytes() == b.joints.tobytes()
            assert a.wrench.tobytes() == b.wrench.tobytes()
    assert [s.energy_J for s in runs[0].solutions] == pytest.approx(energies, rel=1e-12)
    assert tuple(len(m) for m in runs[0].minima) == counts


@pytest.mark.parametrize("name", ["lower", "upper"])
def test_the_heavy_march_at_zero_weight_is_the_massless_one(name):
    """The heavy kernels (which march from the end) with every weight 0 find the massless
    minima again: Newton from a wrench 1 % off converges to the same shape. Both marches
    hold the pose to 1e-12 m; the joints then agree to ~1e-12 rad (a well-conditioned
    minimum), so 1e-9 fails any real difference, and the certificate is the same."""
    problem = EXAMPLE[name]
    arrays = problem.arrays._replace(heavy=True)  # zero weights, the heavy code path
    forced = dataclasses.replace(problem)
    object.__setattr__(forced, "arrays", arrays)  # the cached_property's slot
    angle = PRE_GRAVITY[name][0][1]
    minima = solve_branches(problem, [angle], search_range_deg=PRE_GRAVITY[name][1],
                            folds=False).minima[0]
    aim = target(problem, angle)
    for minimum in minima:
        ok, lam, q = newton(forced, aim, minimum.wrench * 1.01)
        assert ok
        np.testing.assert_allclose(q, minimum.joints, rtol=0, atol=1e-9)
        np.testing.assert_allclose(lam, minimum.wrench, rtol=0,
                                   atol=1e-9 * np.abs(minimum.wrench).max())
        rows = np.empty((2, kernels.CERT_SIZE))
        kernels.certify_one(arrays, q, lam, aim, rows[0])
        kernels.certify_one(problem.arrays, minimum.joints, minimum.wrench, aim, rows[1])
        heavy_cert, massless_cert = kernels.Certificate.from_rows(rows)
        assert heavy_cert.energy_J == pytest.approx(massless_cert.energy_J, rel=1e-12)
        assert heavy_cert.stable and massless_cert.stable


# ----------------------------------------------------------------------------------------
# 2. small deflections: the clamped cantilever


def cantilever(n=25, length=0.08, stiffness=(30.0, 80.0, 25.0, 5.0e5)):
    """The example's lower guide's pieces and joints laid out straight and horizontal."""
    return horizontal_guide(n, length, stiffness)


def test_cantilever_at_the_linear_tip_pose_carries_almost_no_end_load():
    """Issue 29 item 2: the end held where linear theory puts the free tip of the clamped
    guide under its own weight. The reaction is then what the nonlinearity leaves: the end
    force over the weight is first order in the sag s = deflection / L (an axial thrust:
    the weights' arms shorten as the guide slopes), the moment over W L second order.

    Measured on this 25-piece guide (sag 4.6 %, 2.3 %, 1.2 %): |F| / W = 0.34 s, 0.39 s,
    0.40 s (so F itself is second order in the load: halving the weight divides it by 3.5,
    then 3.8, tending to 4), |M| / (W L) = 0.05 s^2, and the joints within 0.08 s^2 of the
    linear ones (relative). The bounds: |F| / W < 0.5 s, |M| / (W L) < 0.1 s^2, joints within
    0.2 s^2, the halving ratio between 3.5 and 4.2; a first-order error anywhere (a wrong
    weight, arm or sign) gives |F| ~ W.
    """
    problem = cantilever()
    L = problem.length
    forces = []
    for mass in (5e-4, 2.5e-4):
        R, r = hanging.linear_cantilever_tip_pose(problem, mass, DOWN)
        held = with_mass(dataclasses.replace(problem, end_R=R, end_r=r), mass)
        found = solve_branches(held, [0.0], search_range_deg=(-1.0, 1.0), folds=False)
        solution = found.solutions[0]
        assert solution.success, solution.message
        weight = (problem.n_pieces - 2) * mass * G
        sag = -float(r[2]) / L
        force = np.linalg.norm(solution.wrench[:3])
        assert force < 0.5 * sag * weight
        assert np.linalg.norm(solution.wrench[3:]) < 0.1 * sag**2 * weight * L
        linear = hanging.linear_cantilever_joints(problem, mass, DOWN)
        assert np.abs(solution.joints - linear).max() < 0.2 * sag**2 * np.abs(linear).max()
        forces.append(force)
    assert 3.5 < forces[0] / forces[1] < 4.2


def free_tip(problem, R, r):
    """The end pose near (R, r) where feedload's equilibrium needs no end wrench: Newton
    over the pose (position, rotation vector), its 6 x 6 Jacobian by central differences
    of feedload's wrench. Returns (R, r, wrench, joints)."""
    scale = np.array([problem.length] * 3 + [1.0] * 3)

    def solved(x, start):
        aim = kernels.Target(Rotation.from_rotvec(x[3:]).as_matrix() @ R, r + x[:3])
        ok, lam, q = newton(problem, aim, start)
        assert ok
        return aim, lam, q

    x, lam = np.zeros(6), np.zeros(6)
    weight = np.abs(problem.weights).sum()
    for _ in range(5):
        aim, lam, q = solved(x, lam)
        # the floor: Newton's pose tolerance (1e-12 m) times the tip's stiffness, measured
        # 3e-10 to 3.5e-9 of the weight on 12 to 96 pieces
        if np.abs(lam).max() < 1e-8 * weight:
            return aim.R, aim.r, lam, q
        jac = np.empty((6, 6))
        for c in range(6):
            step = np.zeros(6)
            step[c] = 1e-7 * scale[c]  # lam is smooth in the pose: h^2 truncation ~1e-14
            jac[:, c] = (solved(x + step, lam)[1] - solved(x - step, lam)[1]) / (2 * step[c])
        x = x - np.linalg.solve(jac, lam)
    raise AssertionError(f"no free tip: end wrench {lam}")


def test_free_cantilever_tip_converges_to_euler_bernoulli():
    """Issue 29 item 2, the tip itself: the free tip of feedload's heavy cantilever (where
    its end wrench vanishes, to 1e-8 of the weight) against the discrete linear solution
    and, along N = 12 ... 96 at fixed L, EI and w, against w L^4 / (8 EI) and w L^3 / (6 EI).

    The load is small (sag s = 1e-3 of L), so the nonlinearity (measured: deflection
    -0.80 s^2, slope -0.61 s^2 off the discrete linear values, relative) stays 1e4 times
    below the discretisation: the discrete tip is the continuum one times
    (1 - 1/N^2)(1 + 2/(3N)) in deflection and (1 - 1/N^2) in slope (hanging.py's
    derivation). Bounds: 2 s^2 off the discrete linear values, and the two factors to
    1e-5 (ten times the nonlinearity).
    """
    L, EI, sag = 1.92, 2.4, 1e-3                    # the example's lower guide's L and EI
    w = sag * 8 * EI / L**3                         # [N/m] for that sag
    deflection, slope = hanging.cantilever_continuum(w, L, EI)
    errors = []
    for N in (12, 24, 48, 96):
        ell = L / N
        k = EI / ell
        problem = cantilever(N + 1, ell, (k, 8 / 3 * k, 5 / 6 * k, 5e5 * 0.08 / ell))
        mass = w * ell / G
        R, r, lam, q = free_tip(with_mass(problem, mass),
                                *hanging.linear_cantilever_tip_pose(problem, mass, DOWN))
        tip_deflection = -float(r[2])
        tip_slope = float(np.arctan2(-R[2, 2], R[0, 2]))
        linear = hanging.linear_cantilever(N + 1, ell, k, mass, G)
        assert tip_deflection == pytest.approx(linear.tip_deflection_m, rel=2 * sag**2)
        assert tip_slope == pytest.approx(linear.tip_slope_rad, rel=2 * sag**2)
        assert tip_deflection / deflection == pytest.approx(
            (1 - 1 / N**2) * (1 + 2 / (3 * N)), rel=1e-5)
        assert tip_slope / slope == pytest.approx(1 - 1 / N**2, rel=1e-5)
        errors.append((N * (tip_deflection / deflection - 1),
                       N**2 * (tip_slope / slope - 1)))
    errors = np.array(errors)
    # the deflection converges at first order, N x error rising to its leading constant
    # 2/3 (0.578, 0.624, 0.646, 0.656); the slope at second, N^2 x error = -1 (the
    # nonlinearity adds N^2 x 0.6e-6 = 0.006 at N = 96)
    assert (np.diff(errors[:, 0]) > 0).all() and errors[-1, 0] == pytest.approx(2 / 3, abs=0.02)
    assert errors[:, 1] == pytest.approx(-1.0, abs=0.01)


# ----------------------------------------------------------------------------------------
# 3. large deflections: the catenary

#: the hanging guide: 10 pieces of 0.1 m, 0.2 kg each, B_0 at the origin along +x, the end
#: 0.6 m on and 0.05 m up, so that its 8 hanging links sag by about a third of the span
CATENARY_MASS, CATENARY_PIECES, CATENARY_STEP = 0.2, 10, 0.1
CATENARY_END = np.array([0.6, 0.0, 0.05])
#: the slide's stiffness [N/m]: links of ~12 N tension stretch by ~1e-7 m, 200 times below
#: the smallest shape gap of the ladder (2e-5 m); 1e6 N/m would not be (1e-5 m)
CATENARY_AXIAL = 1e8


def hanging_guide(k):
    """The catenary test's guide with every rotation stiffness ``k`` [N m/rad]."""
    return with_mass(horizontal_guide(CATENARY_PIECES, CATENARY_STEP, [k, k, k, CATENARY_AXIAL],
                                      end_r=CATENARY_END), CATENARY_MASS)


def catenary_joints(problem, chain_centres):
    """Joint coordinates (n-1, 4) whose pieces' centres are ``chain_centres`` (n, 3) of a
    chain in the x-z plane: each joint turns about y by the change of the link's angle."""
    links = np.diff(chain_centres, axis=0)
    # link j points along rot_y(pi/2 + a_j) e_z = (cos a_j, 0, -sin a_j): a_j is its drop
    drops = np.arctan2(-links[:, 2], links[:, 0])
    joints = np.zeros((problem.n_joints, 4))
    joints[:, 0] = np.diff(np.concatenate([[0.0], drops]))
    return joints


def test_soft_guide_hangs_as_the_discrete_catenary():
    """Issue 29 item 3: joints ever softer (k = f m g l, f = 1, 0.1, 0.01, 0.001) hanging
    between two held ends approach the pin-jointed chain (hanging.guide_catenary): shapes
    and end forces at first order in k, the links' forces along the links with the same
    horizontal part in every link and a vertical part that changes by m g at each piece.

    feedload's equilibrium comes from its Newton in the joint coordinates (active_set.solve,
    started from the catenary's shape and wrench) and its certificate: the shooting on the
    end wrench cannot reach this regime (its sensitivity grows like (T l / k)^N, 1e16 at
    f = 0.01), see test_search_finds_the_soft_hanging_guide. Measured gaps: shape 1.2e-2,
    1.84e-3, 1.95e-4, 1.96e-5 m, end force 1.1, 0.115, 0.0116, 0.00116 N (of ~12 N), ratios
    6.5, 9.4, 9.9: first order once f <= 0.1. Bounds: below 0.025 f m and 1.5 f N, falling
    8 to 12 times a decade from f = 0.1 on. In the links (measured, for f <= 0.1): the force
    across a link 2.6 f N, H off the chain's by 0.42 f (relative), the vertical parts by
    0.055 f N, the H each node's change of slope gives by 3.1 to 4.0 f; bounds 3 f N,
    0.5 f, 0.1 f N and 5 f.
    """
    chain = hanging.guide_catenary(hanging_guide(1.0), 0.0, CATENARY_MASS, DOWN)
    start = catenary_joints(hanging_guide(1.0), chain.centres)
    np.testing.assert_allclose(centres_of(hanging_guide(1.0), start), chain.centres,
                               atol=1e-13)  # the mapping itself, round-off
    # the fitting's wrench on the guide: minus what the guide puts on it
    wrench = -np.concatenate([chain.reaction_force_N, chain.reaction_moment_Nm])
    unit = CATENARY_MASS * G * CATENARY_STEP
    ladder = (1.0, 0.1, 0.01, 0.001)
    gaps = []
    for f in ladder:
        problem = hanging_guide(f * unit)
        found = active_set.solve(problem, target(problem, 0.0), start, wrench)
        assert found is not None, f"no equilibrium at f = {f}"
        lam, q, _ = found
        cert = certificate_at(problem, 0.0, lam, q)
        assert cert.is_minimum and cert.holds_pose(1e-9) and cert.stationarity < 1e-10
        centres = centres_of(problem, q)
        start_force, _, end_force, _ = fitting_reactions(lam, centres[0], centres[-1],
                                                          centres, problem.weights)
        force_gap = max(np.abs(end_force - chain.reaction_force_N).max(),
                        np.abs(start_force - chain.start_reaction_force_N).max())
        shape_gap = np.abs(centres - chain.centres).max()
        assert shape_gap < 0.025 * f and force_gap < 1.5 * f
        # each hanging link j (p_{j-1} -> p_j, j = 1 ... n-2) carries the end wrench's force
        # and the weights beyond it: its tension, which a pin chain carries along the link
        beyond = np.cumsum(problem.weights[::-1], axis=0)[::-1]  # weights of pieces >= i
        tension = lam[:3][None, :] + beyond[1:-1]
        links = np.diff(centres, axis=0)[:-1] / CATENARY_STEP
        across = np.linalg.norm(tension - (tension * links).sum(axis=1)[:, None] * links,
                                axis=1)
        assert across.max() < 3.0 * f  # [N] of 2.8 to 12 N tensions
        # the horizontal part: the chain's H, and the vertical part the chain's, rising by
        # m g a piece
        np.testing.assert_allclose(tension[:, 0], chain.chain.horizontal_N, rtol=0.5 * f)
        np.testing.assert_allclose(tension[:, 2], chain.chain.vertical_N, rtol=0,
                                   atol=0.1 * f)
        # the same read off the shape alone: at each node of a pin chain the slope of the
        # links rises by m g / H, so every node must give the one H
        from_shape = CATENARY_MASS * G / np.diff(links[:, 2] / links[:, 0])
        np.testing.assert_allclose(from_shape, chain.chain.horizontal_N, rtol=5 * f)
        gaps.append((shape_gap, force_gap))
    gaps = np.array(gaps)
    assert (np.diff(gaps, axis=0) < 0).all()
    ratios = gaps[1:-1] / gaps[2:]
    assert ((ratios > 8) & (ratios < 12)).all(), ratios


def soft_hanging_minima():
    """The soft guide (f = 0.1) as the search finds it, and its hanging minimum from the
    joint-coordinate Newton started on the catenary (energy [J])."""
    problem = hanging_guide(0.1 * CATENARY_MASS * G * CATENARY_STEP)
    found = solve_branches(problem, [0.0], search_range_deg=(-1.0, 1.0), folds=False)
    chain = hanging.guide_catenary(hanging_guide(1.0), 0.0, CATENARY_MASS, DOWN)
    start = catenary_joints(hanging_guide(1.0), chain.centres)
    wrench = -np.concatenate([chain.reaction_force_N, chain.reaction_moment_Nm])
    lam, q, _ = active_set.solve(problem, target(problem, 0.0), start, wrench)
    hanging_energy = certificate_at(problem, 0.0, lam, q).energy_J
    return found.solutions[0], hanging_energy


def test_search_finds_a_minimum_of_the_soft_hanging_guide():
    """solve_branches on the catenary guide at f = 0.1: the shooting cannot reach its
    shapes from any start, so the minimum comes from the continuation in the weight, which
    falls back on the Newton in the joint coordinates (solver/sagging.py): a certified
    minimum holding the end pose."""
    solution, _ = soft_hanging_minima()
    assert solution.success and solution.stable, solution.message
    assert solution.position_error_m < 1e-9 and solution.rotation_error_rad < 1e-9


@pytest.mark.xfail(strict=True, reason="the search's minimum of the soft heavy guide "
                   "(k = 0.1 m g l, weight 165 times the Euler load) is a twisted one, "
                   "-2.088 J, above the planar hanging one, -2.126 J: no massless minimum "
                   "or saddle it starts from sags onto the hanging shape")
def test_search_finds_the_lowest_minimum_of_the_soft_hanging_guide():
    solution, hanging_energy = soft_hanging_minima()
    assert solution.energy_J <= hanging_energy + 1e-9 * abs(hanging_energy)


# ----------------------------------------------------------------------------------------
# 4. an independent optimiser

#: the asymmetric mount: the example's upper guide with 20 deg bend stops, which its weight
#: presses it onto (at 9 of the 10 angles below), and its lower guide cut into 13 pieces of 0.16 m (the same L and EI; the same mass per
#: length, 3.48 kg a piece) with its end moved off the axis and tilted
STOPPED_UPPER = mount.problems(make_config(
    {"guides.upper.limits": {"bend_x": 20.0, "bend_y": 20.0}}))["upper"]
TILTED_LOWER = mount.problems(make_config({
    "guides.lower.pieces": 13, "guides.lower.piece_length": 0.16,
    "guides.lower.stiffness": {"bend_x": 40.0, "bend_y": 15.0, "twist": 12.5, "axial": 2.5e5},
    "guides.lower.end": pose([0.25, 0.08, 1.70], [0.25, 0.0, 1.0], [1.0, 0.3, 0.0])}))["lower"]


def lowest_against_slsqp(problem, mass_kg, angles, search, starts):
    """feedload's lowest minimum and SLSQP's lowest over ``starts`` at each angle: a list
    of (angle, feedload's GuideSolution, the oracle's HeavyResult or None where none of its
    runs succeeded, the tolerance [J]) and the heavy problem.

    The tolerance: SLSQP holds the end pose only to 1e-9 m and 1e-9 rad, and the lowest
    energy moves with the end pose by the end wrench (its multipliers), so SLSQP may sit
    |F| e_r + |M| e_R below the true minimum; plus 1e-12 relative for round-off.
    """
    heavy_problem = with_mass(problem, mass_kg)
    found = solve_branches(heavy_problem, angles, search_range_deg=search)
    rows = []
    for angle, solution in zip(angles, found.solutions):
        assert solution.success, solution.message
        oracle = heavy.slsqp_heavy_minimum(problem, angle, mass_kg, DOWN, starts=starts)
        tolerance = 0.0
        if oracle.success:
            tolerance = (np.linalg.norm(oracle.reaction_force_N) * oracle.position_error_m
                         + np.linalg.norm(oracle.reaction_moment_Nm)
                         * oracle.rotation_error_rad + 1e-12 * abs(solution.energy_J))
        rows.append((angle, solution, oracle if oracle.success else None, tolerance))
    return rows, heavy_problem


@pytest.mark.slow
@pytest.mark.parametrize("name, problem, mass, angles, search", [
    ("upper on stops", STOPPED_UPPER, ISSUE_MASS, tuple(np.arange(-10.0, 81.0, 10.0)),
     (-10.0, 85.0)),
    ("tilted lower", TILTED_LOWER, 3.48, tuple(np.arange(-162.0, 180.0, 36.0)),
     (-180.0, 180.0)),
])
def test_no_lower_minimum_than_feedloads_for_an_independent_optimiser(name, problem, mass,
                                                                       angles, search):
    """Issue 29 item 4: SLSQP with the gravity potential and its analytic gradient, bounded
    by the stops (heavy.slsqp_heavy_minimum, 6 starts), at 10 angles of each guide of an
    asymmetric heavy mount with stops on one guide: feedload's lowest energy is never
    higher than SLSQP's (within what SLSQP's looser end pose allows, see
    lowest_against_slsqp). Where the two found the same shape (joints within 1e-6), their
    reactions at both fittings agree to what SLSQP's stationarity allows (~1e-8 of the
    forces, here 1e-6 of the weight).

    Measured (51 s and 40 s): SLSQP succeeds at 9 of the upper guide's angles (at 80 deg
    none of its runs holds the end pose) and at all 10 of the lower guide's; the lowest
    energies agree to 4e-11 J (round-off of ~300 J) at all 19, so feedload is strictly
    lower at none of them and higher at none.
    """
    rows, heavy_problem = lowest_against_slsqp(problem, mass, angles, search, starts=6)
    compared = [row for row in rows if row[2] is not None]
    assert len(compared) >= 8, [(a, s.energy_J) for a, s, _, _ in rows]
    weight = np.linalg.norm(heavy_problem.weights.sum(axis=0))
    shift = oracle_shift(heavy_problem)
    same = 0
    for angle, solution, oracle, tolerance in compared:
        assert solution.energy_J <= oracle.energy_J + shift + tolerance, (
            name, angle, solution.energy_J, oracle.energy_J + shift)
        if np.abs(solution.joints - oracle.joints).max() < 1e-6:
            same += 1
            start_force, start_moment, end_force, end_moment = fitting_reactions(
                solution.wrench, solution.centres[0], solution.centres[-1],
                solution.centres, heavy_problem.weights)
            for ours, theirs, scale in (
                    (end_force, oracle.reaction_force_N, weight),
                    (end_moment, oracle.reaction_moment_Nm, weight * problem.length),
                    (start_force, oracle.start_reaction_force_N, weight),
                    (start_moment, oracle.start_reaction_moment_Nm, weight * problem.length)):
                np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-6 * scale)
    assert same >= len(compared) // 2  # measured: the same shape at every angle


# ----------------------------------------------------------------------------------------
# 5. force and moment balance

#: the example's guides, heavy (the issue's 1.74 kg a piece), and its upper guide with
#: 20 deg bend stops that the weight presses it onto: (name, problem, angles, search range)
HEAVY_MOUNTS = (
    ("lower", with_mass(EXAMPLE["lower"], ISSUE_MASS), (-30.0, 45.0), (-60.0, 60.0)),
    ("upper", with_mass(EXAMPLE["upper"], ISSUE_MASS), (0.0, 60.0), (-10.0, 85.0)),
    ("upper on stops", with_mass(STOPPED_UPPER, ISSUE_MASS), (20.0, 80.0), (0.0, 85.0)),
)


@pytest.fixture(scope="module")
def heavy_minima():
    """Every minimum feedload finds on HEAVY_MOUNTS at their angles: (problem, angle,
    minimum) for each."""
    out = []
    for _, problem, angles, search in HEAVY_MOUNTS:
        found = solve_branches(problem, angles, search_range_deg=search, folds=False)
        assert found.success, found.message
        out += [(problem, angle, minimum)
                for angle, minima in zip(angles, found.minima) for minimum in minima]
    return out


def held_coordinates(problem, joints):
    """(n-1, 4) bool: coordinates on a stop (the certificate's rule, 1e-12 relative)."""
    lower = np.broadcast_to(problem.lower, joints.shape)
    upper = np.broadcast_to(problem.upper, joints.shape)
    with np.errstate(invalid="ignore"):
        return (np.isfinite(upper) & (joints >= upper - 1e-12 * np.maximum(1, np.abs(upper)))) \
            | (np.isfinite(lower) & (joints <= lower + 1e-12 * np.maximum(1, np.abs(lower))))


def test_reactions_and_weights_balance(heavy_minima):
    """Issue 29 item 5, on every minimum of three heavy guides (one on its stops): what
    the guide puts on its two fittings is its weight, forces and moments, to round-off;
    and the start fitting's share, which feedload gets from the end wrench and the weights,
    is what joint 1's springs carry (a second route, through the shape: k q = a . M_start
    about joint 1's pivot r_0 for its three rotations, k_d dz = F_start . t_1 for its
    slide). The end wrench itself is the one the oracle's own kinematics and potential
    gradient explain the springs with (heavy.end_wrench, a least squares on the free
    coordinates). Tolerances: round-off of sums of ~25 terms of ~400 N (1e-12 of the
    weight is ~10 ulps each); joint 1 and the oracle's wrench to 1e-9 of the largest
    generalised force (the stationarity residual is ~1e-14)."""
    assert len(heavy_minima) >= 15
    on_stops = 0
    for problem, _angle, minimum in heavy_minima:
        frames, centres = forward_kinematics(problem, minimum.joints)
        weights = problem.weights
        weight = np.linalg.norm(weights.sum(axis=0))
        start_force, start_moment, end_force, end_moment = fitting_reactions(
            minimum.wrench, centres[0], centres[-1], centres, weights)
        arms = centres - centres[0]
        np.testing.assert_allclose(start_force + end_force, weights.sum(axis=0), rtol=0,
                                   atol=1e-12 * weight)
        np.testing.assert_allclose(
            start_moment + end_moment + np.cross(arms[-1], end_force),
            np.cross(arms, weights).sum(axis=0), rtol=0, atol=1e-12 * weight * problem.length)
        held = held_coordinates(problem, minimum.joints)
        on_stops += bool(held.any())
        theta, _psi, _phi, dz = minimum.joints[0]
        axes = (frames[0][:, 1], frames[0] @ rot_y(theta)[:, 0], frames[1][:, 2])
        load = max(np.abs(problem.stiffness * minimum.joints).max(), weight * problem.length)
        for c, axis in enumerate(axes):
            if not held[0, c]:
                assert axis @ start_moment == pytest.approx(
                    problem.stiffness[c] * minimum.joints[0, c], rel=0, abs=1e-9 * load)
        if not held[0, 3]:
            assert start_force @ frames[1][:, 2] == pytest.approx(
                problem.stiffness[3] * dz, rel=0, abs=1e-9 * load)
        lam, residual = heavy.end_wrench(problem, minimum.joints, ISSUE_MASS, DOWN,
                                         ~held.ravel())
        assert residual < 1e-10
        np.testing.assert_allclose(minimum.wrench, lam, rtol=0, atol=1e-9 * load)
    assert on_stops >= 2


# ----------------------------------------------------------------------------------------
# 6. the certificate against dense Hessians, saddles included

#: eigenvalues this close to zero (relative to the largest) are not counted: the dense
#: reduced Hessian carries round-off ~1e-16 of its largest, the finite-difference one
#: ~1e-9 (h = 1e-6: truncation h^2, round-off 1e-16 / h)
COUNT_GAP = 1e-10
DIFFERENCE_GAP = 1e-6
FD_STEP = 1e-6


def oracle_reduced_eigenvalues(problem, joints, wrench, mass_kg, held):
    """Eigenvalues of the heavy Lagrangian's Hessian on the motions that keep the end pose,
    without feedload's kernels: central differences of the analytic gradient
    k q + dV/dq - J^T lambda (feedload.testing's kinematics and potential gradient),
    projected on scipy's null space of J's free columns."""
    k = np.tile(problem.stiffness, problem.n_joints)
    x = joints.ravel()

    def gradient(y):
        return (k * y + heavy.potential_gradient(problem, y, mass_kg, DOWN).ravel()
                - pose_jacobian(problem, y.reshape(-1, 4)).T @ wrench)

    hess = np.empty((x.size, x.size))
    for c in range(x.size):
        step = np.zeros(x.size)
        step[c] = FD_STEP
        hess[:, c] = (gradient(x + step) - gradient(x - step)) / (2 * FD_STEP)
    hess = 0.5 * (hess + hess.T)
    free = ~held.ravel()
    basis = null_space(pose_jacobian(problem, joints)[:, free])
    return np.linalg.eigvalsh(basis.T @ hess[np.ix_(free, free)] @ basis)


def certificate_counts(problem, aim, joints, wrench, mass_kg, with_oracle):
    """Negative directions by the O(n) inertia, the dense reduced Hessian and (when
    ``with_oracle`` and the gap allows) the oracle; asserts the three and the certificate's
    verdict agree. Returns the count, or None when an eigenvalue is too near zero."""
    row = np.empty(kernels.CERT_SIZE)
    kernels.certify_one(problem.arrays, joints, wrench, aim, row)
    cert = kernels.Certificate.from_row(row)
    assert cert.position_error_m < 1e-9 and cert.rotation_error_rad < 1e-9
    assert cert.stationarity < 1e-9 and cert.dual_feasible
    screws = kernels.empty_screws(problem.n_joints)
    kernels.shape_screws(problem.arrays, joints, aim, screws)
    k = np.tile(problem.stiffness, problem.n_joints)
    held = held_coordinates(problem, joints)
    flat_held = np.ascontiguousarray(held.ravel())
    loads = np.empty((problem.n_joints, 6))
    kernels.joint_wrenches(wrench, problem.arrays.weights, screws.centres, loads)
    negative, zero, unsure = stability.reduced_inertia_heavy(
        screws.jacobian, loads, problem.arrays.weights, screws.centres, k, flat_held)
    dense = np.linalg.eigvalsh(kernels.dense_reduced_hessian_heavy(
        screws.axes, screws.pivots, screws.is_rotation, screws.centres[-1], wrench, k,
        screws.jacobian, flat_held, screws.centres, problem.arrays.weights))
    assert cert.stable == bool(dense.min() > 0)
    gap = np.abs(dense).min() / np.abs(dense).max()
    if gap < COUNT_GAP:
        return None
    assert not unsure and zero == 0
    assert negative == int((dense < 0).sum())
    if with_oracle and gap >= DIFFERENCE_GAP:
        oracle = oracle_reduced_eigenvalues(problem, joints, wrench, mass_kg, held)
        assert negative == int((oracle < 0).sum())
        np.testing.assert_allclose(oracle, dense, rtol=0, atol=1e-5 * np.abs(dense).max())
    return negative


@pytest.mark.parametrize("name, mass, angles, trials, index", [
    ("lower", ISSUE_MASS, (0.0, 40.0), 10, 10),  # measured indices 4 ... 17
    ("upper", 0.5, (40.0, -68.75), 20, 1),
    ("upper", 5.0, (0.0, 40.0), 15, 2),
])
def test_certificate_counts_as_the_dense_oracles_on_heavy_guides(name, mass, angles, trials,
                                                                 index):
    """Issue 29 item 6: equilibria that Newton on the end wrench reaches from assorted
    wrenches (minima and saddles with up to ~25 negative directions on the lower guide):
    the O(n) inertia count, the dense reduced Hessian with gravity's second variation, and
    the oracle's finite differences count the same negative directions, and the
    certificate says stable exactly when the dense Hessian is positive definite."""
    problem = with_mass(EXAMPLE[name], mass)
    rng = np.random.default_rng(3)
    counts = []
    for angle in angles:
        aim = target(problem, angle)
        for _ in range(trials):
            start = rng.normal(size=6) * np.array([100, 100, 100, 10, 10, 10]) \
                * 10.0 ** rng.uniform(-2, 0.5)
            ok, lam, q = newton(problem, aim, start)
            if ok:
                counts.append(certificate_counts(problem, aim, q, lam, mass, len(counts) < 6))
    counted = [c for c in counts if c is not None]
    assert len(counted) >= 0.8 * len(counts) >= 4
    assert max(counted) >= index  # saddles were tested, of several indices on the lower


def test_certificate_counts_as_the_dense_oracles_on_stops(heavy_minima):
    """The same on the heavy minima of HEAVY_MOUNTS (count 0), stops held, the guide on
    its stops among them."""
    for problem, angle, minimum in heavy_minima:
        count = certificate_counts(problem, target(problem, angle), minimum.joints,
                                   minimum.wrench, ISSUE_MASS, problem.n_pieces <= 12)
        assert count in (0, None)
