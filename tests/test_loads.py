"""Tests of feedload.loads against answers known without the code (docs/model.md sections 5, 6).

Example numbers are the example mount's chain (configs/naval30.yaml): rho = 18 kg/m,
v = 3.5 m/s, f = 0.18, l = 0.08 m, so rho v^2 = 220.5 N.
"""

import math

import numpy as np
import pytest

from feedload import loads
from feedload.loads import (
    TensionResult,
    circle_curvature,
    curvature_friction,
    entry_force,
    momentum_flux,
    paper_friction,
    paper_loads,
    tension_march,
)

RHO = 18.0  # belt linear density [kg/m]
SPEED = 3.5  # belt speed [m/s]
FRICTION = 0.18  # friction factor [-]
PIECE = 0.08  # piece length [m]
G0 = 9.80665  # standard gravity [m/s^2]
DOWN = np.array([0.0, 0.0, -G0])  # model section 6 default gravity
NO_GRAVITY = np.zeros(3)
FLUX = RHO * SPEED**2  # rho v^2 = 220.5 N, exact in binary floating point


def arc_centres(radius, angles, centre=(0.0, 0.0, 0.0), u=(1.0, 0.0, 0.0), w=(0.0, 1.0, 0.0)):
    """Points centre + R (cos a u + sin a w) on a circle in the plane of orthonormal u, w."""
    angles = np.asarray(angles, dtype=float)[:, None]
    return (np.asarray(centre) + radius * np.cos(angles) * np.asarray(u)
            + radius * np.sin(angles) * np.asarray(w))


def tilted_plane():
    """An orthonormal pair (u, w) spanning a plane tilted out of every coordinate plane."""
    u = np.array([1.0, 2.0, 2.0]) / 3.0
    w = np.cross(u, [0.0, 0.0, 1.0])
    return u, w / np.linalg.norm(w)


def straight_centres(n, direction, spacing=PIECE, start=(0.0, 0.0, 0.0)):
    """n centres a spacing apart along a unit direction."""
    return np.asarray(start) + spacing * np.arange(n)[:, None] * np.asarray(direction, float)


# ---------------------------------------------------------------------------------------
# paper model (model section 5)
# ---------------------------------------------------------------------------------------

def test_momentum_flux_and_entry_force_example_numbers():
    # Reference: model section 5, F0 = rho v^2 = 18 * 3.5^2 = 220.5 N by hand; 3.5^2 = 12.25 and
    # 18 * 12.25 are exact in binary, so equality is exact. F1 = F0 + F_f by hand.
    assert momentum_flux(RHO, SPEED) == 220.5
    assert entry_force(RHO, SPEED) == 220.5  # F_f defaults to 0 (config: optional, 0)
    assert entry_force(RHO, SPEED, 12.5) == 233.0
    # vectorised: elementwise by hand, exact for these representable numbers
    np.testing.assert_array_equal(momentum_flux([18.0, 2.0], [3.5, 3.0]), [220.5, 18.0])


@pytest.mark.parametrize("direction, start", [
    ((0.0, 0.0, 1.0), (0.0, 0.0, 0.0)),  # a vertical guide
    ((0.25, 0.5, -0.75), (1.0, 2.0, 3.0)),  # a slanted line with exactly representable points
])
def test_collinear_centres_have_zero_curvature_and_no_friction(direction, start):
    # Reference: three collinear centres lie on no circle; model section 5 says they contribute 0.
    # The points are exact binary numbers, so a x b is exactly the zero vector: equality.
    centres = start + np.arange(7)[:, None] * np.asarray(direction)
    np.testing.assert_array_equal(circle_curvature(centres), np.zeros(5))
    assert paper_friction(centres, RHO, SPEED, FRICTION, PIECE) == 0.0


@pytest.mark.parametrize("plane", ["flat", "tilted"])
def test_centres_on_a_circle_have_curvature_one_over_radius(plane):
    # Reference: every three points of a circle of radius R span that circle, so 1/r_i = 1/R
    # (elementary geometry). Coordinates carry ~1e-16 relative round-off and the chords are
    # ~0.1 of the coordinates, so 1e-12 relative leaves a wide margin.
    radius = 0.45
    angles = 0.3 + 0.17 * np.arange(9)  # equal angular spacing
    if plane == "flat":
        centres = arc_centres(radius, angles)
    else:
        u, w = tilted_plane()
        centres = arc_centres(radius, angles, centre=(1.0, -2.0, 3.0), u=u, w=w)
    np.testing.assert_allclose(circle_curvature(centres), np.full(7, 1 / radius), rtol=1e-12)


def test_paper_friction_on_a_circular_arc():
    # Reference: model section 5 with r_i = R for each of the n - 2 interior centres gives
    # F2 = f rho l v^2 (n - 2) / R by hand; tolerance as for the curvature (1e-12 relative).
    radius, n = 0.6, 12
    u, w = tilted_plane()
    centres = arc_centres(radius, 0.1 * np.arange(n), centre=(0.2, 0.0, 1.8), u=u, w=w)
    expected = FRICTION * RHO * PIECE * SPEED**2 * (n - 2) / radius
    assert paper_friction(centres, RHO, SPEED, FRICTION, PIECE) == pytest.approx(expected,
                                                                                  rel=1e-12)


def test_friction_from_the_summed_curvature_is_the_centres_friction():
    # Reference: the same arc, its curvature sum (n - 2) / R known by hand. The split form
    # (shape part once, belt part per study variant) must be the same arithmetic: equal
    # to the last bit, not to a tolerance, or a study would differ from its own sweeps.
    radius, n = 0.6, 12
    centres = arc_centres(radius, 0.1 * np.arange(n), centre=(0.2, 0.0, 1.8))
    summed = circle_curvature(centres).sum()
    assert summed == pytest.approx((n - 2) / radius, rel=1e-12)
    for speed in (SPEED, 2.5 * SPEED):
        assert curvature_friction(summed, RHO, speed, FRICTION, PIECE) == paper_friction(
            centres, RHO, speed, FRICTION, PIECE)


def test_curvature_is_vectorised_over_batch_dimensions():
    # Reference: a batch (2, 3) of arcs with known radii 1/R; the same 1e-12 as above. The
    # batch result must also equal one call per guide (same arithmetic, so to round-off).
    radii = np.array([[0.3, 0.5, 1.0], [2.0, 4.0, 8.0]])
    angles = 0.05 * np.arange(6)
    centres = np.stack([np.stack([arc_centres(r, angles) for r in row]) for row in radii])
    assert centres.shape == (2, 3, 6, 3)
    curvature = circle_curvature(centres)
    assert curvature.shape == (2, 3, 4)
    np.testing.assert_allclose(curvature, np.broadcast_to(1 / radii[..., None], (2, 3, 4)),
                               rtol=1e-12)
    np.testing.assert_allclose(curvature[1, 2], circle_curvature(centres[1, 2]), rtol=1e-15)
    friction = paper_friction(centres, RHO, SPEED, FRICTION, PIECE)
    np.testing.assert_allclose(friction, FRICTION * RHO * PIECE * SPEED**2 * 4 / radii,
                               rtol=1e-12)


def test_coinciding_centres_give_zero_curvature():
    # Reference: the documented behaviour of circle_curvature; no circle passes through two
    # coinciding points and a third, and the function returns exactly 0 rather than NaN.
    centres = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.1, 0.2, 0.0], [0.1, 0.2, 0.0]])
    np.testing.assert_array_equal(circle_curvature(centres), [0.0, 0.0])
    assert circle_curvature(np.zeros((2, 3))).shape == (0,)  # no interior centre


def test_paper_loads_scalars():
    # Reference: model section 5 by hand with F_f = 4 N, F2(lower) = 10 N, F2(upper) = 20 N:
    # F0 = 220.5, F1 = 224.5, lower = 234.5, upper = 20, total = 254.5 (all exact binary).
    result = paper_loads(10.0, 20.0, RHO, SPEED, fixed_guide_force=4.0)
    assert result == {
        "F0_N": 220.5,
        "F1_N": 224.5,
        "lower_load_N": 234.5,
        "upper_load_N": 20.0,
        "total_load_N": 254.5,
    }


def test_paper_loads_broadcast_train_against_elevation():
    # Reference: model section 5, total(i, j) = F1 + F2_lower[i] + F2_upper[j], summed by hand in the
    # same order as the code, so the comparison is exact.
    lower_friction = np.array([70.0, 73.25, 74.5])[:, None]  # (N, 1): train angles
    upper_friction = np.array([90.0, 116.5, 100.125, 93.5])[None, :]  # (1, M): elevations
    result = paper_loads(lower_friction, upper_friction, RHO, SPEED, fixed_guide_force=2.0)
    assert result["total_load_N"].shape == (3, 4)
    for i in range(3):
        for j in range(4):
            expected = (220.5 + 2.0) + lower_friction[i, 0] + upper_friction[0, j]
            assert result["total_load_N"][i, j] == expected
    np.testing.assert_array_equal(result["lower_load_N"], 222.5 + lower_friction)
    np.testing.assert_array_equal(result["upper_load_N"], upper_friction)


# ---------------------------------------------------------------------------------------
# capstan model (model section 6)
# ---------------------------------------------------------------------------------------

def random_polyline(rng, n, shape=()):
    """A random 3D polyline of n centres, steps of 0.05 ... 0.11 m in random directions."""
    steps = rng.normal(size=shape + (n - 1, 3))
    steps *= rng.uniform(0.05, 0.11, size=shape + (n - 1, 1)) / np.linalg.norm(
        steps, axis=-1, keepdims=True)
    return np.concatenate([np.zeros(shape + (1, 3)), np.cumsum(steps, axis=-2)], axis=-2)


def test_weightless_belt_at_momentum_flux_needs_no_guide_force():
    # Reference: model section 6's closing remark: with g = 0 and F_f = 0 (T_in = F1 = rho v^2) the
    # belt needs no guide force and T stays rho v^2. Every N_k is (rho v^2 - T) d_k n_k = 0
    # times a bounded vector, so the result is exact; 1e-9 relative is the brief's margin.
    rng = np.random.default_rng(20240611)
    centres = random_polyline(rng, 15, shape=(4,))
    result = tension_march(centres, entry_force(RHO, SPEED, 0.0), RHO, SPEED, FRICTION,
                           NO_GRAVITY)
    assert isinstance(result, TensionResult)
    np.testing.assert_allclose(result.exit_tension, FLUX, rtol=1e-9)
    np.testing.assert_allclose(result.min_tension, FLUX, rtol=1e-9)
    np.testing.assert_allclose(result.normal_force, 0.0, atol=1e-9 * FLUX)
    np.testing.assert_allclose(result.rise, 0.0, atol=1e-9 * FLUX)
    assert not result.slack.any()


def test_weightless_arc_follows_the_discrete_capstan_product():
    # Reference: with g = 0 and T > rho v^2, |N_k| = (T - rho v^2) d_k, so each interior
    # centre multiplies T - rho v^2 by (1 + f d_k): T_out - rho v^2 = (T_in - rho v^2)
    # prod_k (1 + f d_k), derived by hand from model section 6. On a circle the chords turn by the
    # angular step d_k = delta. The turning angles come from 0.1 m chords of O(1) m
    # coordinates (~1e-15 relative) and T_out - rho v^2 loses one digit: 1e-12 relative.
    n, delta = 13, 0.13
    u, w = tilted_plane()
    centres = arc_centres(0.7, delta * np.arange(n), centre=(0.5, 0.5, 2.0), u=u, w=w)
    entry = 400.0
    result = tension_march(centres, entry, RHO, SPEED, FRICTION, NO_GRAVITY)
    expected = (entry - FLUX) * (1 + FRICTION * delta) ** (n - 2)
    assert result.exit_tension - FLUX == pytest.approx(expected, rel=1e-12)
    # each |N_k| = (T_k - rho v^2) delta with T_k - rho v^2 = (T_in - rho v^2)(1 + f delta)^(k-1)
    expected_normal = (entry - FLUX) * delta * (1 + FRICTION * delta) ** np.arange(n - 2)
    np.testing.assert_allclose(result.normal_force, expected_normal, rtol=1e-12)
    assert result.max_normal_force == pytest.approx(expected_normal[-1], rel=1e-12)


def test_refined_weightless_arc_converges_to_the_capstan_exponential():
    # Reference: the continuous capstan equation (Euler-Eytelwein) for a weightless belt,
    # T_out - rho v^2 = (T_in - rho v^2) exp(f Theta). The same total turning Theta spread over
    # m = n - 2 interior centres gives (1 + f Theta / m)^m, whose relative error is
    # (f Theta)^2 / (2 m) + O(1/m^2) (log expansion): halving the step halves the error.
    theta = math.pi / 2
    entry = 350.0
    limit = (entry - FLUX) * math.exp(FRICTION * theta)
    errors = []
    interior_counts = [10, 20, 40, 80, 160]
    for m in interior_counts:
        centres = arc_centres(0.5, theta / m * np.arange(m + 2))  # m turns of theta / m
        result = tension_march(centres, entry, RHO, SPEED, FRICTION, NO_GRAVITY)
        errors.append(abs((result.exit_tension - FLUX) / limit - 1))
    errors = np.array(errors)
    assert np.all(np.diff(errors) < 0)  # the error shrinks as the guide is refined
    # error ~ 1/m: each halving of the step halves the error (to within 5 % at m >= 10)
    np.testing.assert_allclose(errors[:-1] / errors[1:], 2.0, rtol=0.05)
    # and the leading term is (f Theta)^2 / 2 / m (to within 5 % at m = 160)
    assert errors[-1] * interior_counts[-1] == pytest.approx((FRICTION * theta) ** 2 / 2,
                                                             rel=0.05)


def test_vertical_guide_going_up_lifts_the_belt_weight():
    # Reference: statics of a hanging belt: going straight up a height L the tension rises by
    # the belt's weight rho g L, with no bend and no weight across the path (m_k = z exactly),
    # so no guide force and no friction. Only round-off of the summed segment lengths: 1e-12.
    n = 12
    centres = straight_centres(n, (0.0, 0.0, 1.0), start=(0.1, 0.0, 1.8))
    height = centres[-1, 2] - centres[0, 2]
    result = tension_march(centres, 300.0, RHO, SPEED, FRICTION, DOWN)
    assert result.rise == pytest.approx(RHO * G0 * height, rel=1e-12)
    assert result.exit_tension == pytest.approx(300.0 + RHO * G0 * height, rel=1e-12)
    np.testing.assert_array_equal(result.normal_force, np.zeros(n - 2))
    assert result.min_tension == 300.0  # T only grows, so the minimum is T_in
    assert not result.slack


def test_horizontal_guide_carries_the_belt_weight_across_the_path():
    # Reference: on a straight horizontal guide nothing is lifted and nothing bends; the guide
    # holds up the belt's weight rho s_k g on each interior piece and friction adds f times
    # that: T_out = T_in + f rho g sum_k s_k (model section 6 by hand). Round-off only: 1e-12.
    n = 6
    centres = straight_centres(n, (0.6, 0.8, 0.0))
    result = tension_march(centres, 250.0, RHO, SPEED, FRICTION, DOWN)
    np.testing.assert_allclose(result.normal_force, RHO * PIECE * G0, rtol=1e-12)
    assert result.rise == pytest.approx(FRICTION * RHO * G0 * PIECE * (n - 2), rel=1e-12)


def test_downhill_guide_going_slack_is_flagged():
    # Reference: straight down a height L the tension falls by rho g L (as above, with the
    # sign of g . t reversed), so T_in = 100 N goes below zero iff rho g L > 100 N, i.e.
    # L > 0.566 m. L = 0.88 m (n = 12) goes slack, L = 0.24 m (n = 4) does not; the
    # minimum is the exit tension T_in - rho g L (round-off only: 1e-12).
    entry = 100.0
    for n, goes_slack in [(12, True), (4, False)]:
        centres = straight_centres(n, (0.0, 0.0, -1.0), start=(0.0, 0.0, 2.0))
        result = tension_march(centres, entry, RHO, SPEED, FRICTION, DOWN)
        drop = RHO * G0 * PIECE * (n - 1)
        assert result.min_tension == pytest.approx(entry - drop, rel=1e-12)
        assert bool(result.slack) is goes_slack
    # and the flag is per cell in a batch: one curved downhill guide with two entry tensions
    u, w = (1.0, 0.0, 0.0), (0.0, 0.0, -1.0)  # a 1.6 rad bend in the x-z plane, 1.2 m down
    centres = arc_centres(1.0, np.linspace(-0.2, 1.4, 15), centre=(0.0, 0.0, 2.0), u=u, w=w)
    result = tension_march(centres, [30.0, 600.0], RHO, SPEED, FRICTION, DOWN)
    np.testing.assert_array_equal(result.slack, [True, False])
    assert result.min_tension[0] < 0 < result.min_tension[1]


def test_per_cell_gravity_equals_separate_calls():
    # Reference: the march is elementwise over the batch, so a batch with two gravity vectors
    # (the upper guide's turret-frame gravity at two train angles with tilted gravity) must
    # give what two separate calls give. Same arithmetic on the same numbers: 1e-14 relative
    # leaves room only for SIMD/non-SIMD differences in the libm kernels.
    rng = np.random.default_rng(7)
    centres = random_polyline(rng, 12)
    tilt = math.radians(5.0)
    gravities = G0 * np.array([[math.sin(tilt), 0.0, -math.cos(tilt)],
                               [0.0, -math.sin(tilt), -math.cos(tilt)]])
    batch = tension_march(centres, 320.0, RHO, SPEED, FRICTION, gravities)
    assert batch.exit_tension.shape == (2,)
    assert batch.normal_force.shape == (2, 10)
    for cell, gravity in enumerate(gravities):
        single = tension_march(centres, 320.0, RHO, SPEED, FRICTION, gravity)
        for field in TensionResult._fields:
            np.testing.assert_allclose(getattr(batch, field)[cell], getattr(single, field),
                                       rtol=1e-14, err_msg=field)


def test_grid_broadcasting_and_blocking_equal_cell_by_cell_calls(monkeypatch):
    # Reference: as above, cell-by-cell calls. Centres (1, M, n, 3) per elevation, gravity
    # (N, 1, 3) and T_in (N, 1) per train angle give an (N, M) map; marching the batch in
    # blocks of rows is a speed knob and must not change any number (1e-14 as above).
    rng = np.random.default_rng(11)
    n_train, n_elev, n = 5, 4, 9
    centres = random_polyline(rng, n, shape=(n_elev,))[None]
    angles = np.linspace(0.0, 2 * math.pi, n_train, endpoint=False)
    tilt = math.radians(10.0)
    gravity = G0 * np.stack([math.sin(tilt) * np.cos(angles), math.sin(tilt) * np.sin(angles),
                             -math.cos(tilt) * np.ones(n_train)], axis=-1)[:, None, :]
    entry = rng.uniform(200.0, 400.0, size=(n_train, 1))
    whole = tension_march(centres, entry, RHO, SPEED, FRICTION, gravity)
    assert whole.exit_tension.shape == (n_train, n_elev)
    assert whole.normal_force.shape == (n_train, n_elev, n - 2)
    monkeypatch.setattr(loads, "_BLOCK_CELLS", 1)  # one row of the batch at a time
    blocked = tension_march(centres, entry, RHO, SPEED, FRICTION, gravity)
    for field in TensionResult._fields:
        np.testing.assert_array_equal(getattr(blocked, field), getattr(whole, field))
    for i in range(n_train):
        for j in range(n_elev):
            cell = tension_march(centres[0, j], entry[i, 0], RHO, SPEED, FRICTION,
                                 gravity[i, 0])
            for field in TensionResult._fields:
                np.testing.assert_allclose(getattr(whole, field)[i, j], getattr(cell, field),
                                           rtol=1e-14, err_msg=field)


def test_hand_computed_four_centre_guide():
    # Reference: model section 6 worked by hand. Centres c0 = 0, c1 = (0.3, 0, 0), c2 = (0.3, 0, 0.5),
    # c3 = (0.3, 0.2, 0.5): L = 0.3, 0.5, 0.2 and t = x, z, y; both turns are d = pi/2;
    # s_1 = 0.4, s_2 = 0.35; g = (0, 0, -g0).
    #   centre 1: n_1 = (-x + z)/sqrt2, m_1 = (x + z)/sqrt2, g - (g.m_1) m_1 = (g0/2)(x - z)
    #             = -(g0/sqrt2) n_1, so N_1 = [(rho v^2 - T) pi/2 + rho s_1 g0/sqrt2] n_1;
    #   segment 2 goes up: T += rho L_2 g0;
    #   centre 2: n_2 = (y - z)/sqrt2, m_2 = (y + z)/sqrt2, g - (g.m_2) m_2 = (g0/2)(y - z)
    #             = +(g0/sqrt2) n_2, so N_2 = [(rho v^2 - T) pi/2 - rho s_2 g0/sqrt2] n_2;
    #   segments 1 and 3 are level: no lift.
    # Evaluated below with plain floats; the code's arithmetic differs only by round-off
    # (~1e-15), hence 1e-12 relative.
    centres = [[0.0, 0.0, 0.0], [0.3, 0.0, 0.0], [0.3, 0.0, 0.5], [0.3, 0.2, 0.5]]
    entry = 400.0
    flux = RHO * SPEED**2
    tension = entry  # segment 1 is level
    normal_1 = abs((flux - tension) * math.pi / 2 + RHO * 0.4 * G0 / math.sqrt(2))
    tension += FRICTION * normal_1
    tension += RHO * 0.5 * G0  # segment 2 lifts the belt 0.5 m
    normal_2 = abs((flux - tension) * math.pi / 2 - RHO * 0.35 * G0 / math.sqrt(2))
    tension += FRICTION * normal_2  # segment 3 is level

    result = tension_march(centres, entry, RHO, SPEED, FRICTION, DOWN)
    np.testing.assert_allclose(result.normal_force, [normal_1, normal_2], rtol=1e-12)
    assert result.exit_tension == pytest.approx(tension, rel=1e-12)
    assert result.rise == pytest.approx(tension - entry, rel=1e-12)
    assert result.entry_tension == entry
    assert result.min_tension == entry  # every step raises T here
    assert result.max_normal_force == pytest.approx(max(normal_1, normal_2), rel=1e-12)
    assert not result.slack
    # the default gravity is model section 6's [0, 0, -9.80665]
    default = tension_march(centres, entry, RHO, SPEED, FRICTION)
    assert default.exit_tension == result.exit_tension


def test_two_centre_guide_has_no_interior_centre():
    # Reference: model section 6 with n = 2: one segment, only the lift step. Going up 0.3 m at 45
    # degrees raises T by rho g0 (0.3 sin 45deg) by hand; round-off only: 1e-12.
    rise = 0.3 * math.sqrt(0.5)
    centres = [[0.0, 0.0, 0.0], [rise, 0.0, rise]]
    result = tension_march(centres, 250.0, RHO, SPEED, FRICTION, DOWN)
    assert result.normal_force.shape == (0,)
    assert result.max_normal_force == 0.0
    assert result.rise == pytest.approx(RHO * G0 * rise, rel=1e-12)


def test_bad_shapes_are_refused():
    # Reference: the documented input shapes (centres (..., n, 3), gravity (..., 3)).
    with pytest.raises(ValueError):
        tension_march(np.zeros((4, 2)), 1.0, RHO, SPEED, FRICTION)
    with pytest.raises(ValueError):
        tension_march(np.zeros((1, 3)), 1.0, RHO, SPEED, FRICTION)
    with pytest.raises(ValueError):
        tension_march(np.zeros((4, 3)), 1.0, RHO, SPEED, FRICTION, gravity=[0.0, -9.8])
    with pytest.raises(ValueError):
        circle_curvature(np.zeros(3))
