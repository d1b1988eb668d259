"""feedload.mount.mount_loads: the one place where two guides become the loads of a mount.

Known answers on straight guides (docs/model.md sections 5 and 6), where the capstan march
can be done by hand, and the failed-guide rules (a failed cell is failed, never a number).
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from feedload.mount import GUIDES, TENSION_FIELDS, mount_loads

RHO, SPEED, FRICTION, FIXED, G = 2.5, 3.0, 0.2, 7.0, 9.80665
F1 = RHO * SPEED**2 + FIXED  # entry force F1 = F0 + F_f (model section 5)


def config(train_axis=(1.0, 0.0, 0.0)):
    """The fields mount_loads reads: the chain, ship gravity and the train axis."""
    chain = SimpleNamespace(linear_density=RHO, speed=SPEED, friction=FRICTION,
                            fixed_guide_force=FIXED)
    return SimpleNamespace(chain=chain, gravity=(0.0, 0.0, -G),
                           mount=SimpleNamespace(train_axis=SimpleNamespace(
                               direction=np.asarray(train_axis, dtype=float))))


def straight(count, spacing, direction):
    """``count`` centres [m] ``spacing`` apart along ``direction``, from the origin."""
    return np.arange(count)[:, None] * spacing * np.asarray(direction, dtype=float)


N_LOWER, L_LOWER, N_UPPER, L_UPPER = 9, 0.3, 6, 0.25
LOWER = straight(N_LOWER, L_LOWER, (1.0, 0.0, 0.0))   # horizontal, ship frame
UPPER = straight(N_UPPER, L_UPPER, (0.0, 0.0, 1.0))   # straight up the turret's z


def expected_tension(train_deg):
    """Tension at the automat [N] by hand for LOWER then UPPER, train axis along ship x.

    Lower guide: no lift (horizontal), no bend; at each of its n-2 interior centres gravity
    across the belt gives |N| = rho l g, adding f rho l g. Upper guide: gravity in the
    turret frame is R_x(a)^T g = (0, -g sin a, -g cos a); each of its n-1 segments lifts
    rho l g cos a and each interior centre adds f rho l g |sin a|.
    """
    a = np.radians(train_deg)
    lower = F1 + (N_LOWER - 2) * FRICTION * RHO * L_LOWER * G
    return (lower + (N_UPPER - 1) * RHO * L_UPPER * G * np.cos(a)
            + (N_UPPER - 2) * FRICTION * RHO * L_UPPER * G * np.abs(np.sin(a)))


def test_capstan_on_straight_guides_matches_the_hand_march():
    # a map of train x elevation: the lower guide on (N, 1), the upper on (1, M); the
    # shapes do not change with the angles here, so every column has the same answer
    train = np.array([-150.0, -90.0, -30.0, 0.0, 45.0, 120.0])
    n, m = train.size, 3
    centres = {"lower": np.broadcast_to(LOWER, (n, 1) + LOWER.shape),
               "upper": np.broadcast_to(UPPER, (1, m) + UPPER.shape)}
    ok = {"lower": np.ones((n, 1), bool), "upper": np.ones((1, m), bool)}
    loads = mount_loads(config(), ("capstan",), train[:, None], ok, centres=centres)
    want = np.broadcast_to(expected_tension(train)[:, None], (n, m))
    # round-off of a march of a dozen additions of O(100) N: 1e-12 relative
    np.testing.assert_allclose(loads.tension_N, want, rtol=1e-12)
    np.testing.assert_array_equal(loads.total_load_N, loads.tension_N)  # the headline
    assert loads.ok.all() and not loads.slack.any()
    # the lower guide's exit is the upper guide's entry (the belt is one)
    np.testing.assert_array_equal(loads.guides["lower"]["exit_tension_N"],
                                  loads.guides["upper"]["entry_tension_N"])
    np.testing.assert_allclose(loads.guides["lower"]["entry_tension_N"], F1, rtol=1e-15)


def test_vertical_train_axis_leaves_gravity_alone():
    # turning about the gravity direction changes nothing in the turret frame
    train = np.linspace(-180.0, 180.0, 7)
    ok = {name: np.ones(train.size, bool) for name in GUIDES}
    centres = {"lower": np.broadcast_to(LOWER, (train.size,) + LOWER.shape),
               "upper": np.broadcast_to(UPPER, (train.size,) + UPPER.shape)}
    loads = mount_loads(config(train_axis=(0.0, 0.0, 1.0)), ("capstan",), train, ok,
                        centres=centres)
    np.testing.assert_allclose(loads.tension_N, expected_tension(0.0), rtol=1e-12)


def test_map_and_slew_shapes_agree():
    # the same cells as an (N, M) map and as a slew of N x M paired points: the vectorised
    # combination does not depend on how the cells are laid out
    rng = np.random.default_rng(7)
    train = np.array([-60.0, 10.0, 95.0])
    lower = LOWER + 0.02 * rng.standard_normal((train.size,) + LOWER.shape)
    upper = UPPER + 0.02 * rng.standard_normal((4,) + UPPER.shape)
    lower_load, upper_load = rng.uniform(200, 300, train.size), rng.uniform(90, 130, 4)
    grid = mount_loads(config(), ("paper", "capstan"), train[:, None],
                       {"lower": np.ones((3, 1), bool), "upper": np.ones((1, 4), bool)},
                       load_N={"lower": lower_load[:, None], "upper": upper_load[None, :]},
                       centres={"lower": lower[:, None], "upper": upper[None, :]})
    i, j = np.divmod(np.arange(12), 4)
    paired = mount_loads(config(), ("paper", "capstan"), train[i],
                         {name: np.ones(12, bool) for name in GUIDES},
                         load_N={"lower": lower_load[i], "upper": upper_load[j]},
                         centres={"lower": lower[i], "upper": upper[j]})
    np.testing.assert_allclose(paired.tension_N, grid.tension_N.ravel(), rtol=1e-14)
    # paper total = lower + upper (model section 5), the headline of ('paper', ...)
    np.testing.assert_array_equal(grid.paper_total_load_N,
                                  lower_load[:, None] + upper_load[None, :])
    np.testing.assert_array_equal(grid.total_load_N, grid.paper_total_load_N)


@pytest.mark.parametrize("models", [("paper",), ("capstan",), ("paper", "capstan")])
def test_a_failed_guide_fails_its_cells(models):
    train = np.array([-10.0, 0.0, 10.0])
    ok = {"lower": np.array([True, False, True])[:, None], "upper": np.array([[True, False]])}
    lower = np.broadcast_to(LOWER, (3, 1) + LOWER.shape).copy()
    lower[1] = np.nan  # what a failed guide has: no shape
    upper = np.broadcast_to(UPPER, (1, 2) + UPPER.shape).copy()
    upper[0, 1] = np.nan
    loads = mount_loads(
        config(), models, train[:, None], ok,
        load_N={"lower": np.array([250.0, np.nan, 251.0])[:, None],
                "upper": np.array([[110.0, np.nan]])},
        centres={"lower": lower, "upper": upper},
        messages={"lower": np.array(["", "no minimum", ""], dtype=object)[:, None],
                  "upper": np.array([["", "out of reach"]], dtype=object)})
    good = np.array([[True, False], [False, False], [True, False]])
    np.testing.assert_array_equal(loads.ok, good)
    assert np.isnan(loads.total_load_N[~good]).all()
    assert np.isfinite(loads.total_load_N[good]).all()
    if "capstan" in models:
        assert not loads.slack[~good].any()
        for name in GUIDES:
            for key in TENSION_FIELDS:
                if key != "slack":
                    assert np.isnan(loads.guides[name][key][~good]).all(), (name, key)
        np.testing.assert_allclose(loads.tension_N[good], expected_tension(train[[0, 2]]),
                                   rtol=1e-12)
    assert loads.message[0, 0] == ""
    assert loads.message[1, 0] == "lower: no minimum"
    assert loads.message[1, 1] == "lower: no minimum; upper: out of reach"
    assert loads.message[2, 1] == "upper: out of reach"


def test_every_guide_failed_gives_no_number():
    ok = {"lower": np.zeros((2, 1), bool), "upper": np.ones((1, 2), bool)}
    nowhere = np.full((2, 1, N_LOWER, 3), np.nan)
    loads = mount_loads(config(), ("capstan", "paper"), np.zeros((2, 1)), ok,
                        load_N={"lower": np.full((2, 1), np.nan), "upper": np.ones((1, 2))},
                        centres={"lower": nowhere,
                                 "upper": np.broadcast_to(UPPER, (1, 2) + UPPER.shape)})
    assert not loads.ok.any() and not loads.slack.any()
    assert np.isnan(loads.total_load_N).all() and np.isnan(loads.paper_total_load_N).all()
    assert loads.total_load_N.shape == (2, 2)
