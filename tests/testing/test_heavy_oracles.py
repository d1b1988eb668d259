"""The heavy-guide oracles (feedload.testing.heavy and .hanging) against closed forms and
each other.

No feedload solver is involved: these tests make the oracles trustworthy before issue 29's
tests compare feedload's heavy solver with them. Each reference value says where it comes
from; the closed forms are derived by hand (in the two modules' docstrings or below).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.optimize import minimize

from feedload.solver import GuideProblem
from feedload.testing import hanging, heavy
from feedload.testing.kinematics import forward_kinematics, pose_jacobian, rot_x, rot_y
from feedload.testing.reference import slsqp_minimum

G = 9.80665
DOWN = np.array([0.0, 0.0, -G])
FREE = np.full(4, np.inf)


def guide(n, length, stiffness, lower=-FREE, upper=FREE, end_r=None, end_R=None,
          start_R=None):
    """A guide starting at the origin along +x (B_0's z axis), ending by default straight."""
    start_R = rot_y(np.pi / 2) if start_R is None else start_R
    return GuideProblem(
        name="test", n_pieces=n, piece_length=length, stiffness=np.array(stiffness, float),
        lower=np.array(lower, float), upper=np.array(upper, float), start_R=start_R,
        start_r=np.zeros(3), end_R=start_R if end_R is None else end_R,
        end_r=start_R[:, 2] * (n - 1) * length if end_r is None else np.asarray(end_r, float),
        axis_point=np.zeros(3), axis_direction=np.array([0.0, 0.0, 1.0]))


def central_differences(f, x, h=1e-6):
    return np.array([(f(x + h * e) - f(x - h * e)) / (2 * h) for e in np.eye(x.size)])


# ----------------------------------------------------------------------------------------
# 1. the potential and its analytic gradient


def test_potential_gradient_matches_central_differences():
    """Random shape, unequal masses, tilted gravity: the O(n) gradient is dV/dX."""
    problem = guide(9, 0.1, [30, 40, 20, 1e5])
    rng = np.random.default_rng(1)
    x = np.column_stack([rng.normal(0.0, 0.3, (8, 3)), rng.normal(0.0, 3e-3, 8)]).ravel()
    masses = rng.uniform(0.1, 1.0, 7)
    gravity = np.array([1.5, -2.0, -9.5])
    grad = heavy.potential_gradient(problem, x, masses, gravity).ravel()
    fd = central_differences(lambda y: heavy.potential(problem, y, masses, gravity), x)
    # h = 1e-6: truncation ~h^2 |V'''| and round-off ~eps |V| / h, both ~1e-10 J against
    # entries up to ~10 N m, so 1e-8 of the largest entry leaves a wide margin
    np.testing.assert_allclose(grad, fd, rtol=0, atol=1e-8 * np.abs(grad).max())


def test_potential_gradient_of_the_straight_guide_is_the_lever_rule():
    """At X = 0 the generalised weight force on joint j is the lever rule about its pivot:
    theta_j: sum_{i>=j} m_i g_x (i-j+1) l (B_0's frame), psi_j: -sum m_i g_y (i-j+1) l, dz_j:
    sum m_i g_z. The cantilever oracle writes that rule out by hand; the gradient goes through
    the pose Jacobian and the suffix-summed wrench, so the two paths are independent."""
    tilt = rot_x(0.3) @ rot_y(np.pi / 2 - 0.2)
    problem = guide(7, 0.12, [25, 35, 15, 4e4], start_R=tilt)
    masses = np.array([0.3, 0.1, 0.7, 0.2, 0.4])
    gravity = np.array([0.8, -1.1, -9.7])
    linear = hanging.linear_cantilever_joints(problem, masses, gravity)
    grad = heavy.potential_gradient(problem, np.zeros((6, 4)), masses, gravity)
    # q = -dV/dX / k at X = 0 is the linear solution without end load; same sums, round-off
    np.testing.assert_allclose(linear, -grad / problem.stiffness, rtol=1e-12, atol=1e-15)


def test_slsqp_balance_and_first_joint_on_a_mount_with_stops():
    """An asymmetric heavy guide with a bend_x stop that the weight drives into.

    Checked without the oracle's own numbers: the end pose holds (docs/model.md section 4,
    1e-9), stationarity on the free coordinates (the multipliers explain the gradient), the
    start wrench carries joint 1's springs (k q_1 = a . M_start about its axes, model.md
    section 4's check that does not use the balance), every stop pushes the right way.
    """
    problem = guide(8, 0.1, [20.0, 6.0, 15.0, 2e4], lower=[-np.inf, -0.05, -np.inf, -np.inf],
                    upper=[np.inf, 0.05, np.inf, np.inf],
                    end_r=[0.62, 0.08, 0.1], end_R=rot_y(np.pi / 2) @ rot_x(-0.2))
    gravity = np.array([0.0, -4.0, -8.9])  # partly along -y, which psi (about x) resists
    masses = np.linspace(0.2, 0.5, 6)
    result = heavy.slsqp_heavy_minimum(problem, 0.0, masses, gravity, starts=2)
    assert result.success, result.message
    assert result.active.any(), "the bend_x stop should be in contact"
    # SLSQP stops at ftol 1e-14 J: the KKT residual is then ~1e-8 of the largest force
    assert result.stationarity < 1e-6
    frames, centres = forward_kinematics(problem, result.joints)
    theta, psi, phi, dz = result.joints[0]
    axes = (frames[0][:, 1], frames[0] @ rot_y(theta)[:, 0], frames[1][:, 2])
    springs = problem.stiffness[:3] * result.joints[0, :3]
    for c, axis in enumerate(axes):
        if not result.active[0, c]:
            # both ~ 1 N m; the KKT residual bounds the difference, 1e-6 relative
            assert axis @ result.start_reaction_moment_Nm == pytest.approx(springs[c],
                                                                           rel=1e-6, abs=1e-8)
    assert result.start_reaction_force_N @ frames[1][:, 2] == pytest.approx(
        problem.stiffness[3] * dz, rel=1e-6, abs=1e-8)
    # a stop's reaction: the generalised force of the end wrench and the weights minus the
    # spring; >= 0 at an upper stop, <= 0 at a lower one (docs/model.md section 4)
    lam = -np.concatenate([result.reaction_force_N, result.reaction_moment_Nm])
    load = (pose_jacobian(problem, result.joints).T @ lam).reshape(-1, 4) \
        - heavy.potential_gradient(problem, result.joints, masses, gravity)
    stop = load - problem.stiffness * result.joints
    at_upper = result.active & (result.joints > 0)
    at_lower = result.active & (result.joints < 0)
    assert (stop[at_upper] >= -1e-8).all() and (stop[at_lower] <= 1e-8).all()
    assert centres[-1] == pytest.approx(problem.end_r, abs=1e-9)


def test_massless_heavy_slsqp_is_the_reference_solver():
    """With every mass 0 the heavy energy is docs/model.md section 4's: the same SLSQP from
    the same start must land where feedload.testing.reference lands (the potential adds 0.0
    and a zero gradient, so the iterates agree to round-off), with a zero weight and
    balancing reactions."""
    problem = guide(8, 0.1, [20.0, 6.0, 15.0, 2e5], lower=[-np.inf, -0.05, -np.inf, -np.inf],
                    upper=[np.inf, 0.05, np.inf, np.inf],
                    end_r=[0.6, 0.08, 0.1], end_R=rot_y(np.pi / 2) @ rot_x(-0.2))
    reference = slsqp_minimum(problem, 0.0)
    result = heavy.slsqp_heavy_run(problem, 0.0, 0.0, DOWN)
    assert reference.success and result.success
    assert result.energy_J == pytest.approx(reference.energy_J, rel=1e-12)
    assert result.potential_J == 0.0
    np.testing.assert_allclose(result.joints, reference.joints, atol=1e-9)
    np.testing.assert_allclose(result.start_reaction_force_N, -result.reaction_force_N,
                               atol=1e-12)


def test_bad_masses_are_refused():
    problem = guide(6, 0.1, [10, 10, 10, 1e4])
    with pytest.raises(ValueError, match="masses_kg"):
        heavy.potential(problem, np.zeros((5, 4)), [0.1, 0.2], DOWN)
    with pytest.raises(ValueError, match="masses_kg"):
        heavy.potential(problem, np.zeros((5, 4)), -0.1, DOWN)
    with pytest.raises(ValueError, match="longer than the chord"):
        hanging.discrete_catenary([0, 0, 0], [1, 0, 0], 4, 0.2, 0.1, DOWN)


# ----------------------------------------------------------------------------------------
# 2. the catenary


def test_two_links_one_mass_is_the_symmetric_triangle():
    """Supports at equal height D apart, two links l, mass m in the middle. By hand: the
    mass hangs s = sqrt(l^2 - D^2/4) below, each support carries V = m g / 2 and
    H = V (D/2) / s (the link direction (D/2, -s))."""
    D, ell, m = 0.3, 0.25, 2.0
    chain = hanging.discrete_catenary([0, 0, 0], [D, 0, 0], 2, ell, m, DOWN)
    s = np.sqrt(ell**2 - D**2 / 4)
    np.testing.assert_allclose(chain.nodes[1], [D / 2, 0, -s], atol=1e-13)
    assert chain.horizontal_N == pytest.approx(m * G / 2 * (D / 2) / s, rel=1e-12)
    np.testing.assert_allclose(chain.start_force_N, [m * G / 2 * (D / 2) / s, 0, -m * G / 2],
                               rtol=1e-12)


def test_three_links_two_masses_has_a_level_middle_link():
    """Symmetric, masses m, m: the middle link is level, each outer link drops at angle b
    with D = l + 2 l cos b (geometry), V = m g on each outer link, H = m g / tan b."""
    D, ell, m = 0.5, 0.2, 1.5
    chain = hanging.discrete_catenary([0, 0, 0], [D, 0, 0], 3, ell, m, DOWN)
    b = np.arccos((D - ell) / (2 * ell))
    assert chain.horizontal_N == pytest.approx(m * G / np.tan(b), rel=1e-12)
    np.testing.assert_allclose(chain.nodes[1], [ell * np.cos(b), 0, -ell * np.sin(b)],
                               atol=1e-13)
    np.testing.assert_allclose(chain.vertical_N, [-m * G, 0, m * G], atol=1e-12)


def test_a_tilted_chain_with_unequal_masses_is_the_least_potential():
    """An independent route: minimise sum m_i g . (-p_i) over the free nodes with the link
    lengths held (scipy SLSQP on 3(N-1) coordinates, a plain constrained minimum, no forces)
    and compare with the root find, in 3-D with tilted gravity and supports off-plane."""
    a, b = np.array([0.0, 0.0, 0.0]), np.array([0.35, 0.2, 0.05])
    n_links, ell = 6, 0.1
    masses = np.array([0.3, 0.8, 0.2, 0.5, 0.4])
    gravity = np.array([0.7, 0.4, -9.7])
    chain = hanging.discrete_catenary(a, b, n_links, ell, masses, gravity)

    def nodes(x):
        return np.vstack([a, x.reshape(-1, 3), b])

    constraints = {"type": "eq", "fun": lambda x: np.linalg.norm(np.diff(nodes(x), axis=0),
                                                                 axis=1) - ell}
    start = np.linspace(a, b, n_links + 1)[1:-1] + 0.05 * gravity / np.linalg.norm(gravity)
    res = minimize(lambda x: -float(masses @ (x.reshape(-1, 3) @ gravity)), start.ravel(),
                   method="SLSQP", constraints=[constraints],
                   options={"ftol": 1e-15, "maxiter": 500})
    assert res.success, res.message
    # SLSQP's finite-difference gradient and ftol 1e-15 J put nodes to ~1e-7 m
    np.testing.assert_allclose(chain.nodes, nodes(res.x), atol=1e-6)
    # the chain's own definition, recomputed from its nodes: every link l long, every link's
    # tension along it with the same horizontal part, the vertical part rising by m_i |g|
    links = np.diff(chain.nodes, axis=0)
    np.testing.assert_allclose(np.linalg.norm(links, axis=1), ell, rtol=1e-13)
    up = -gravity / np.linalg.norm(gravity)
    horizontal = links - np.outer(links @ up, up)
    tension = chain.horizontal_N * links / np.linalg.norm(horizontal, axis=1)[:, None]
    np.testing.assert_allclose(np.diff(tension @ up), masses * np.linalg.norm(gravity),
                               rtol=1e-11)
    # supports plus weights balance
    np.testing.assert_allclose(chain.start_force_N + chain.end_force_N,
                               masses.sum() * gravity, atol=1e-12)


def test_continuous_catenary_has_its_defining_properties():
    """The closed form checked by its definition, with quadrature: through both supports,
    of the given length, y'' = sqrt(1 + y'^2) / a, and H = w a."""
    span, rise, length, w = 0.6, 0.1, 1.0, 9.0
    cat = hanging.continuous_catenary(span, rise, length, w)
    assert float(cat.y(0.0)) == pytest.approx(0.0, abs=1e-14)
    assert float(cat.y(span)) == pytest.approx(rise, abs=1e-14)
    arc, _ = quad(lambda x: np.sqrt(1 + float(cat.slope(x))**2), 0.0, span, epsabs=1e-14)
    assert arc == pytest.approx(length, rel=1e-12)
    for x in (0.0, 0.2, 0.5):
        h = 1e-4
        ypp = (cat.y(x + h) - 2 * cat.y(x) + cat.y(x - h)) / h**2  # error ~h^2 y'''' ~1e-8
        assert ypp == pytest.approx(np.sqrt(1 + float(cat.slope(x))**2) / cat.a, rel=1e-6)
    start, end = cat.support_forces()
    assert start[1] + end[1] == pytest.approx(-w * length, rel=1e-12)  # supports carry wL


def test_discrete_catenary_approaches_the_continuous_one_at_second_order():
    """A chain of length L and weight W lumped as issue 29's model lumps a guide: N links,
    each interior node carries W/N, each support the half link W/(2N) beside it. The links
    then follow the continuous tangent at their midpoints (hanging.py's docstring), so nodes, H
    and the support forces converge as 1/N^2. Measured on N = 16 ... 128 (errors x N^2 =
    0.265 m, 0.274 N, 0.032 N, steady to 1 %): observed orders 2.00 +- 0.01."""
    span, rise, length, weight = 0.6, 0.1, 1.0, 10.0
    cat = hanging.continuous_catenary(span, rise, length, weight / length)
    cat_start, cat_end = cat.support_forces()
    ladder = (16, 32, 64, 128)
    errors = []
    for n in ladder:
        chain = hanging.discrete_catenary([0, 0, 0], [span, 0, rise], n, length / n,
                                        weight / n / G, DOWN)
        half = weight / (2 * n)
        shape = np.abs(chain.nodes[:, 2] - cat.y(chain.nodes[:, 0])).max()
        force = max(abs(chain.horizontal_N - cat.horizontal_N),
                    abs(chain.start_force_N[2] - half - cat_start[1]),
                    abs(chain.end_force_N[2] - half - cat_end[1]))
        errors.append((shape, force))
    errors = np.array(errors)
    orders = np.log2(errors[:-1] / errors[1:])
    # a clean second-order method shows orders within a few percent of 2 from N = 16 on
    assert orders == pytest.approx(2.0, abs=0.05), orders
    assert errors[-1, 0] < 2e-5  # 0.265 / 128^2 = 1.6e-5 m on a 1 m chain


def test_soft_guide_approaches_the_guide_catenary_as_stiffness_falls():
    """SLSQP oracle against the catenary oracle: a 10-piece guide, slides locked by bounds,
    bend_y soft (the plane of the sag), bend_x and twist stiff (they stay 0 by symmetry and
    keep SLSQP away from flat directions). The joints' moments k theta shift the shape and the
    end forces by O(k): measured 9.7e-4 m and 9.97e-5 m at k = 1e-2 and 1e-3 N m/rad."""
    masses = 0.2
    errors = []
    for k in (1e-2, 1e-3):
        problem = guide(10, 0.1, [k, 30.0, 30.0, 1e6], lower=[-np.inf, -np.inf, -np.inf, 0.0],
                        upper=[np.inf, np.inf, np.inf, 0.0], end_r=[0.6, 0.0, 0.05])
        result = heavy.slsqp_heavy_minimum(problem, 0.0, masses, DOWN, starts=1)
        assert result.success, result.message
        ref = hanging.guide_catenary(problem, 0.0, masses, DOWN)
        errors.append((np.abs(result.centres - ref.centres).max(),
                       np.abs(result.reaction_force_N - ref.reaction_force_N).max(),
                       np.abs(result.start_reaction_force_N - ref.start_reaction_force_N).max()))
        weight = 8 * masses * G
        # both reaction sets balance the same weights
        np.testing.assert_allclose(ref.reaction_force_N + ref.start_reaction_force_N,
                                   [0, 0, -weight], atol=1e-12)
    errors = np.array(errors)
    ratio = errors[0] / errors[1]
    # first order in k: a tenfold softer joint gives a tenfold smaller gap (measured 9.7-9.95)
    assert ((ratio > 8) & (ratio < 12)).all(), ratio
    assert errors[1, 0] < 2e-4 and errors[1, 1:].max() < 1e-2  # 1e-2 N of ~9 N reactions


# ----------------------------------------------------------------------------------------
# 3. the cantilever


@pytest.mark.parametrize("n_links", [1, 2, 3, 7, 24])
def test_discrete_cantilever_matches_the_hand_sums(n_links):
    """hanging.py's derivation: tip slope = w L^3/(6EI) (1 - 1/N^2) and tip deflection =
    w L^4/(8EI) (1 - 1/N^2)(1 + 2/(3N)), and the root joint's M_1 = P l (N-1) N / 2. The
    oracle sums moments joint by joint, so the closed forms check the loops; round-off."""
    ell, k, m = 0.08, 30.0, 0.4
    c = hanging.linear_cantilever(n_links + 1, ell, k, m, G)
    w, L, EI = m * G / ell, n_links * ell, k * ell
    deflection, slope = hanging.cantilever_continuum(w, L, EI)
    N = n_links
    assert c.tip_slope_rad == pytest.approx(slope * (1 - 1 / N**2), rel=1e-12, abs=1e-15)
    assert c.tip_deflection_m == pytest.approx(deflection * (1 - 1 / N**2) * (1 + 2 / (3 * N)),
                                               rel=1e-12, abs=1e-15)
    assert c.moments_Nm[0] == pytest.approx(m * G * ell * (N - 1) * N / 2, rel=1e-12,
                                            abs=1e-15)


def test_discrete_cantilever_converges_to_euler_bernoulli():
    """Refinement at fixed L = 1.92 m, EI = 2.4 N m^2, w = 0.3 kg x g / 0.08 m (issue 29's
    lower guide): N = 24, 48, 96, 192 with k = EI / l and m = w l / g. Deflection error falls
    at first order with the derived constant 2/3 (N x error -> 2/3 + O(1/N)), the slope
    error at second order (N^2 x error = -1 exactly)."""
    L, EI, w = 1.92, 2.4, 0.3 * G / 0.08
    deflection, slope = hanging.cantilever_continuum(w, L, EI)
    assert deflection == pytest.approx(w * L**4 / (8 * EI)) and slope == pytest.approx(
        w * L**3 / (6 * EI))
    rel = []
    for n in (24, 48, 96, 192):
        ell = L / n
        c = hanging.linear_cantilever(n + 1, ell, EI / ell, w * ell / G, G)
        rel.append((c.tip_deflection_m / deflection - 1, c.tip_slope_rad / slope - 1))
    rel = np.array(rel)
    orders = np.log2(rel[:-1] / rel[1:])
    # the leading term plus the 1/N^2 term: orders 0.94 ... 0.99 for deflection, 2 for slope
    assert orders[:, 0] == pytest.approx(1.0, abs=0.07), orders
    assert orders[:, 1] == pytest.approx(2.0, abs=1e-9), orders
    assert 192 * rel[-1, 0] == pytest.approx(2 / 3, abs=0.01)


def test_guide_at_the_linear_tip_pose_carries_almost_no_end_load():
    """SLSQP oracle against the cantilever oracle: prescribe the end where linear theory
    puts the free tip; the heavy minimum then has the linear joints and an end reaction that
    vanishes with the load. Measured: reaction / weight = 0.42 x (tip deflection / L), along
    the guide (a thrust making up for the weights' arms shortening as the guide slopes);
    joints within 0.06 to 0.14 (deflection / L)^2 of linear."""
    problem = guide(9, 0.1, [30, 40, 20, 1e5])
    for mass in (1e-3, 1e-2):
        R, r = hanging.linear_cantilever_tip_pose(problem, mass, DOWN)
        held = dataclasses.replace(problem, end_R=R, end_r=r)
        result = heavy.slsqp_heavy_minimum(held, 0.0, mass, DOWN, starts=1)
        assert result.success, result.message
        linear = hanging.linear_cantilever_joints(problem, mass, DOWN)
        weight = 7 * mass * G
        sag = -float(r[2]) / 0.8  # tip deflection / L
        # bounds about twice the measured constants (seven times for the joints)
        assert np.abs(result.reaction_force_N).max() < weight * sag
        assert np.abs(result.reaction_moment_Nm).max() < weight * 0.8 * sag**2
        assert np.abs(result.joints - linear).max() < np.abs(linear).max() * sag**2
