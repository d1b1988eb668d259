"""The mount side of heavy guides (issue 29): each piece's weight in its guide's frame,
when the upper guide depends on train, each guide's weight against its Euler load, and
which config fields shape a guide (so that a study solves again exactly when it must).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import SMALL_MOUNT_CHANGES, invoke

from feedload.config import example_config_path, load_config, load_yaml, parse_config
from feedload.io.cache import branches_key
from feedload.mount import (
    euler_load_N,
    guide_weight_N,
    guide_weights,
    guides_shaped_by,
    piece_weight,
    problems,
    upper_depends_on_train,
)
from feedload.workflows.reach import weight_report
from feedload.workflows.sweep import guide_solves

G = 9.80665  # standard gravity [m/s^2]


def mount(changes=None, heel=None):
    """The example (its own grid) with dotted ``changes``, on a ship at ``heel`` [deg]."""
    config = load_config(example_config_path())
    if heel is not None:
        config = config.with_values({"ship.heel": heel})
    return config.with_values(changes or {})


# ----------------------------------------------------------------------------- piece weights


def test_a_lower_piece_carries_its_mass_and_the_belt_in_it():
    # the issue's example: 0.3 kg per piece plus 18 kg/m x 0.08 m = 1.44 kg of belt,
    # 1.74 kg times the ship's gravity (0, 0, -9.80665): (0, 0, -17.063571) N
    config = mount({"guides.lower.mass_per_piece": 0.3, "guides.lower.carries_belt_weight": True})
    np.testing.assert_allclose(piece_weight(config, "lower"), [0, 0, -1.74 * G], rtol=1e-15)
    # the problem holds it on the interior pieces only: the held ends' weight goes to the
    # fittings
    problem = problems(config)["lower"]
    assert problem.is_heavy
    np.testing.assert_array_equal(problem.weights[0], 0)
    np.testing.assert_array_equal(problem.weights[-1], 0)
    np.testing.assert_allclose(problem.weights[1:-1], np.tile([0, 0, -1.74 * G], (23, 1)),
                               rtol=1e-15)
    # the belt alone: 1.44 kg
    belt = mount({"guides.lower.carries_belt_weight": True})
    np.testing.assert_allclose(piece_weight(belt, "lower"), [0, 0, -1.44 * G], rtol=1e-15)


def test_a_massless_mount_gives_todays_problems():
    for problem in problems(mount()).values():
        assert not problem.is_heavy
        np.testing.assert_array_equal(problem.weights, 0)
    np.testing.assert_array_equal(piece_weight(mount(), "upper", 37.0), 0)


def test_the_upper_pieces_weight_turns_with_train():
    # heel 15: ship gravity g_s = (0, g sin 15, -g cos 15). The turret frame is the ship's
    # turned by train a about z, so gravity in it is Rz(a)^T g_s =
    # (g_y sin a, g_y cos a, g_z) with g_x = 0: at 90 deg (g sin 15, 0, -g cos 15)
    config = mount({"guides.upper.mass_per_piece": 0.2}, heel=15)
    s, c = math.sin(math.radians(15)), math.cos(math.radians(15))
    np.testing.assert_allclose(piece_weight(config, "upper", 0.0), 0.2 * G * np.array(
        [0, s, -c]), rtol=0, atol=1e-14)
    np.testing.assert_allclose(piece_weight(config, "upper", 90.0), 0.2 * G * np.array(
        [s, 0, -c]), rtol=0, atol=1e-14)
    np.testing.assert_allclose(piece_weight(config, "upper", -90.0), 0.2 * G * np.array(
        [-s, 0, -c]), rtol=0, atol=1e-14)
    # the problems follow: the upper guide's differs with train, the lower's does not
    at0, at90 = problems(config, 0.0), problems(config, 90.0)
    assert not np.array_equal(at0["upper"].weights, at90["upper"].weights)
    np.testing.assert_array_equal(at0["lower"].weights, at90["lower"].weights)
    # vertical gravity along the train axis: no turn
    level = mount({"guides.upper.mass_per_piece": 0.2})
    np.testing.assert_allclose(piece_weight(level, "upper", 90.0), [0, 0, -0.2 * G],
                               rtol=0, atol=1e-15)


@pytest.mark.parametrize("changes, heel, expected", [
    ({}, None, False),                                            # massless
    ({}, 15, False),                                              # massless, heeled
    ({"guides.upper.mass_per_piece": 0.2}, None, False),          # heavy, gravity along z
    ({"guides.lower.mass_per_piece": 0.3}, 15, False),            # heeled, massless upper
    ({"guides.upper.mass_per_piece": 0.2}, 15, True),             # heeled, heavy upper
    ({"guides.upper.carries_belt_weight": True}, 15, True),       # the belt is its weight
    ({"guides.upper.mass_per_piece": 0.2, "gravity": [0.0, 0.0, 0.0]}, None, False),
    # a train axis tilted off the vertical gravity turns it too
    ({"guides.upper.mass_per_piece": 0.2,
      "mount.train_axis.direction": [0.0, 0.1, 1.0]}, None, True),
])
def test_when_the_upper_guide_depends_on_train(changes, heel, expected):
    assert upper_depends_on_train(mount(changes, heel)) is expected


# ----------------------------------------------------------------------------- Euler load


def test_the_issues_lower_guide_weighs_fifteen_times_its_euler_load():
    # by hand (issue 29): 25 pieces of 0.08 m, 23 interior pieces of 0.3 kg + 18 kg/m x
    # 0.08 m = 1.74 kg: W = 23 x 1.74 x 9.80665 = 392.4621 N ("about 390 N"). Euler load
    # 4 pi^2 EI / L^2 with EI = min(80, 30) x 0.08 = 2.4 N m^2 and L = 24 x 0.08 = 1.92 m:
    # 39.4784 x 2.4 / 3.6864 = 25.7021 N ("26 N"); W / P = 15.27. Same arithmetic, so
    # round-off only: 1e-12
    config = mount({"guides.lower.mass_per_piece": 0.3, "guides.lower.carries_belt_weight": True})
    weight = 23 * 1.74 * G
    euler = 4 * math.pi**2 * 2.4 / 1.92**2
    assert guide_weight_N(config, "lower") == pytest.approx(weight, rel=1e-12)
    assert weight == pytest.approx(392.4621, abs=1e-4)
    assert euler_load_N(config, "lower") == pytest.approx(euler, rel=1e-12)
    assert euler == pytest.approx(25.7021, abs=1e-4)
    record = guide_weights(config)["lower"]
    assert record["weight_to_euler"] == pytest.approx(weight / euler, rel=1e-12)
    assert record["weight_to_euler"] == pytest.approx(15.27, abs=0.005)
    # the upper guide, massless: no weight; its Euler load with L = 11 x 0.08 = 0.88 m:
    # 39.4784 x 2.4 / 0.7744 = 122.35 N
    assert guide_weights(config)["upper"] == {"weight_N": 0.0, "euler_load_N": pytest.approx(
        4 * math.pi**2 * 2.4 / 0.88**2, rel=1e-12), "weight_to_euler": 0.0}


def test_the_weight_report_says_when_weight_dominates():
    assert weight_report(mount()) == {}  # massless: nothing, the summary is today's
    heavy = weight_report(mount({"guides.lower.mass_per_piece": 0.3,
                                 "guides.lower.carries_belt_weight": True,
                                 "guides.upper.mass_per_piece": 0.2}, heel=15))
    assert set(heavy) == {"weight", "upper_per_train"} and heavy["upper_per_train"] is True
    assert set(heavy["weight"]["guides"]) == {"lower", "upper"}
    # the upper guide: 10 x 0.2 x 9.80665 = 19.61 N against 122.35 N: it does not dominate
    (note,) = heavy["weight"]["notes"]
    assert note.startswith("lower guide: its weight (392.5 N) is 15.3 times its Euler load "
                           "(25.7 N)")
    light = weight_report(mount({"guides.upper.mass_per_piece": 0.2}))
    assert light["upper_per_train"] is False and light["weight"]["notes"] == []


def test_validate_prints_the_weights_of_a_heavy_mount(tmp_path):
    data = load_yaml(example_config_path().read_text(encoding="utf-8"))
    data["guides"]["lower"].update(mass_per_piece=0.3, carries_belt_weight=True)
    data["guides"]["upper"]["mass_per_piece"] = 0.2
    del data["gravity"]
    data["ship"] = {"heel": 15}
    import yaml
    path = tmp_path / "heavy.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    result = invoke("validate", path)
    assert result.exit_code == 0, result.output
    lines = result.output.splitlines()
    assert ("lower guide: weight 392.5 N, Euler load 4 pi^2 EI/L^2 25.7 N, weight/Euler 15.3"
            in lines)
    assert any(line.startswith("lower guide: its weight (392.5 N) is 15.3 times") for line in
               lines)
    assert any(line.startswith("upper guide: it has weight and gravity is not along the train "
                               "axis") and "361 x 96 shapes, not 361 + 96" in line
               for line in lines)
    # a massless mount's validate says nothing of weight
    plain = invoke("validate", example_config_path())
    assert "weight" not in plain.output and "Euler" not in plain.output


# ----------------------------------------------------------------------------- what shapes a guide


def _leaves(node, prefix=""):
    for key, value in node.items():
        path = f"{prefix}.{key}" if prefix else key
        if isinstance(value, dict):
            yield from _leaves(value, path)
        else:
            yield path, value


def _changed(path, value):
    """Another valid value of a config field (None: left alone)."""
    if isinstance(value, bool):
        return not value
    if path.startswith("grid."):  # a step wider: the axis gains an angle at either end
        return value - 11 if path.endswith(".start") else value + 11
    if isinstance(value, int):
        return value + 1
    if isinstance(value, float):
        return value * 1.01 + 0.01
    if isinstance(value, list) and len(value) == 3:
        return [v + d for v, d in zip(value, (0.011, 0.013, 0.017))]
    if isinstance(value, list) and len(value) == 2:
        return [1.1 * v for v in value]
    return {"train": "elevation", "elevation": "train", "paper": "capstan"}.get(value)


def _solves(config) -> dict:
    """The keys of the solves a sweep of ``config`` asks of each guide: one per guide, and
    for an upper guide that depends on train one per train angle (issue 29: solved per
    train angle)."""
    out = {}
    for name, (problem, angles, options) in guide_solves(config).items():
        if name == "upper" and upper_depends_on_train(config):
            out[name] = {branches_key(problems(config, t)["upper"], angles, **options)
                         for t in config.grid.train.values()}
        else:
            out[name] = {branches_key(problem, angles, **options)}
    return out


BASE = {**SMALL_MOUNT_CHANGES,
        "guides.upper.limits": {"bend_x": 25.0, "bend_y": 25.0, "twist": 15.0,
                                "axial": [-0.001, 0.001]},
        "guides.upper.min_bend_radius": 0.2}
MOUNTS = {
    "massless": (BASE, None),
    "heavy lower carrying the belt": ({**BASE, "guides.lower.mass_per_piece": 0.3,
                                       "guides.lower.carries_belt_weight": True}, None),
    "heeled, heavy upper carrying the belt": ({**BASE, "guides.upper.mass_per_piece": 0.2,
                                               "guides.upper.carries_belt_weight": True}, 15),
    "heavy upper, gravity along the train axis": ({**BASE,
                                                   "guides.upper.mass_per_piece": 0.2}, None),
}


@pytest.mark.parametrize("name", MOUNTS)
def test_guides_shaped_by_agrees_with_the_solve_cache_keys(name):
    """Every field of the config changed in turn: the guides whose solves (their cache keys,
    made of the guide's problem with its weights) change are the ones guides_shaped_by
    names, no more and no fewer."""
    changes, heel = MOUNTS[name]
    base = mount(changes, heel)
    before = _solves(base)
    checked = 0
    for path, value in _leaves(base.to_dict()):
        new = _changed(path, value)
        if new is None:
            continue
        config = base.with_values({path: new})
        after = _solves(config)
        moved = tuple(g for g in ("lower", "upper") if after[g] != before[g])
        assert moved == guides_shaped_by(base, path), path
        checked += 1
    assert checked >= 50  # every field of both guides, the chain, mount, grid, ...


def test_which_fields_need_a_new_solve():
    massless = mount()
    for path in ("chain.speed", "chain.friction", "chain.linear_density",
                 "chain.fixed_guide_force", "gravity", "gravity.2", "ship.heel", "load_model",
                 "assembly.train", "guides.upper.min_bend_radius"):
        assert guides_shaped_by(massless, path) == (), path
    assert guides_shaped_by(massless, "guides.lower.stiffness.bend_x") == ("lower",)
    assert guides_shaped_by(massless, "guides.upper.mass_per_piece") == ("upper",)
    assert guides_shaped_by(massless, "mount") == ("lower", "upper")
    assert guides_shaped_by(massless, "chain") == ()
    belt = mount({"guides.lower.carries_belt_weight": True})
    assert guides_shaped_by(belt, "chain.linear_density") == ("lower",)
    assert guides_shaped_by(belt, "chain") == ("lower",)
    assert guides_shaped_by(belt, "ship.heel") == ("lower",)
    assert guides_shaped_by(belt, "chain.speed") == ()
    assert guides_shaped_by(belt, "chain.friction") == ()
    heavy_upper = mount({"guides.upper.mass_per_piece": 0.2}, heel=15)
    assert guides_shaped_by(heavy_upper, "grid.train.step") == ("lower", "upper")
    assert guides_shaped_by(heavy_upper, "mount.train_axis.point") == ("lower",)
    assert guides_shaped_by(heavy_upper, "chain.linear_density") == ()


def test_a_studys_varied_fields_name_the_guides_they_shape():
    from feedload.workflows.study import plan_study, shaping_text
    base = parse_config(mount().canonical_text)
    chain = plan_study(base, ["chain.speed=3,4", "chain.linear_density=17,18"])
    assert chain.shaped_guides() == {"chain.speed": (), "chain.linear_density": ()}
    assert shaping_text(chain) == ("guide shapes: no varied field changes them, every "
                                   "variant shares both guides")
    # the heel shapes the lower guide only in the variants where it has mass
    heavy = plan_study(base, ["guides.lower.mass_per_piece=0,0.3", "ship.heel=0,10",
                              "chain.linear_density=17,18"])
    assert heavy.shaped_guides() == {"guides.lower.mass_per_piece": ("lower",),
                                     "ship.heel": ("lower",), "chain.linear_density": ()}
    assert shaping_text(heavy) == ("guide shapes: lower changes with "
                                   "guides.lower.mass_per_piece, ship.heel; upper is shared "
                                   "by every variant")
    belt = plan_study(base.with_values({"guides.lower.carries_belt_weight": True}),
                      ["chain.linear_density=17,18", "chain.speed=3,4"])
    assert belt.shaped_guides()["chain.linear_density"] == ("lower",)
    # and the variants' problems differ exactly so: two lower solves, one upper solve
    keys = {g: {k for v in belt.valid for k in _solves(v.config)[g]} for g in ("lower", "upper")}
    assert (len(keys["lower"]), len(keys["upper"])) == (2, 1)

