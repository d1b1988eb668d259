"""The config side of heavy guides (issue 29): each guide's ``mass_per_piece`` and
``carries_belt_weight``, and the ship's ``heel`` and ``trim``, which turn gravity.

The defaults are today's model to the byte: a config that leaves them out keeps the
canonical text (and so the run ids and stored configs) it had before they existed.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math

import numpy as np
import pytest
from conftest import (
    ISSUE_27_CHANGES,
    SMALL_MOUNT_TEXT,
    STRIP_TEXT,
    config_text,
    invoke,
    one_line_error,
)

from feedload.config import (
    Config,
    ConfigError,
    Ship,
    example_config_path,
    load_config,
    load_yaml,
    parse_config,
)

G = 9.80665  # standard gravity [m/s^2], the magnitude the ship turns

#: canonical-text digests of configs that use none of the new fields, computed on branch
#: heavy at 56996b1, before the fields existed: the defaults must keep them
DIGESTS_BEFORE = {
    "example": "75c8b33ee1838de2f7b5a6c462db9c48938ad36058dc2fe362cc4661d0956613",
    "small mount": "afa2b97213e7e4220f20fb028f6851e357308d0d55baf99e70384b6e02489baf",
    "issue 27": "dbaed3b2b1b348c06aae83b38500f249a3061b35c129aa3a70b1a6dfab5fe2f2",
    "strip": "62658b835e3a334c1cf2f6efa38e8aac4c22087bd992810162be9b243ea7408a",
}
#: the digest of a study variant's config.yaml (the example, chain.speed 4), same source
VARIANT_DIGEST_BEFORE = "44e97e46fc75f7d64a5d3899dad0ef2aee588518d4d53ede6d84a06d9c24d91b"


def example():
    return load_config(example_config_path())


def example_data() -> dict:
    """The example's data as the config reader reads it (5.0e5 a number)."""
    return load_yaml(example_config_path().read_text(encoding="utf-8"))


def heeled(heel=0.0, trim=0.0, **guide_fields):
    """The example on a ship at ``heel``, ``trim`` [deg], with fields of the lower guide."""
    data = example_data()
    del data["gravity"]
    data["ship"] = {"heel": heel, "trim": trim}
    data["guides"]["lower"].update(guide_fields)
    return Config.from_dict(data)


# ----------------------------------------------------------------------------- defaults


@pytest.mark.parametrize("name, text", [
    ("example", example_config_path().read_text(encoding="utf-8")),
    ("small mount", SMALL_MOUNT_TEXT), ("issue 27", config_text(ISSUE_27_CHANGES)),
    ("strip", STRIP_TEXT)])
def test_a_config_without_the_new_fields_keeps_its_canonical_text(name, text):
    config = parse_config(text)
    assert config.sha256 == DIGESTS_BEFORE[name]
    for word in ("mass_per_piece", "carries_belt_weight", "ship"):
        assert word not in config.canonical_text
    # the values are there all the same, at the defaults that give today's model
    for guide in config.guides.values():
        assert guide.mass_per_piece == 0.0 and guide.carries_belt_weight is False
    assert config.ship is None
    np.testing.assert_array_equal(config.gravity, [0.0, 0.0, -G])
    lower = config.to_dict()["guides"]["lower"]
    assert lower["mass_per_piece"] == 0.0 and lower["carries_belt_weight"] is False


def test_the_defaults_given_in_full_give_the_same_text():
    data = example_data()
    for guide in data["guides"].values():
        guide.update(mass_per_piece=0, carries_belt_weight=False)
    assert Config.from_dict(data).sha256 == DIGESTS_BEFORE["example"]


def test_a_massless_studys_variant_files_are_what_they_were():
    from feedload.workflows.study import plan_study
    plan = plan_study(example(), ["chain.speed=3,4"])
    text = plan.variants[1].text
    assert hashlib.sha256(text.encode()).hexdigest() == VARIANT_DIGEST_BEFORE


def test_a_mass_is_written_and_read_back():
    config = example().with_values({"guides.lower.mass_per_piece": 0.3,
                                    "guides.lower.carries_belt_weight": True})
    text = config.canonical_text
    assert "mass_per_piece: 0.3" in text and "carries_belt_weight: true" in text
    assert text.count("mass_per_piece") == 1  # the upper guide's 0 is left out
    again = parse_config(text)
    assert again.canonical_text == text and again.to_dict() == config.to_dict()
    assert again.guides["lower"].mass_per_piece == 0.3
    assert again.guides["lower"].carries_belt_weight is True


# ----------------------------------------------------------------------------- the ship


def test_heel_15_turns_gravity_about_the_ships_x_axis():
    # by hand: Rx(h) (0, 0, -g) = (0, g sin h, -g cos h) (docs/config.md, "The ship"), with
    # sin 15 = (sqrt 6 - sqrt 2) / 4 and cos 15 = (sqrt 6 + sqrt 2) / 4, exact surds, so
    # the expected numbers do not come from np.sin; a few roundings apart: 1e-14 m/s^2
    s6, s2 = math.sqrt(6.0), math.sqrt(2.0)
    expected = [0.0, G * (s6 - s2) / 4, -G * (s6 + s2) / 4]   # (0, 2.5381, -9.4725)
    config = heeled(heel=15)
    np.testing.assert_allclose(config.gravity, expected, rtol=0, atol=1e-14)
    assert config.gravity[1] > 0  # positive heel: the ship's +y side is the low one
    np.testing.assert_allclose(Ship(heel=15).gravity, expected, rtol=0, atol=1e-14)


def test_trim_then_turns_it_about_the_ships_y_axis():
    # by hand: trim 30 alone, Ry(t) (0, 0, -g) = (-g sin t, 0, -g cos t) = (-g/2, 0,
    # -g sqrt(3)/2): a positive trim lowers the ship's -x end
    np.testing.assert_allclose(heeled(trim=30).gravity, [-G / 2, 0, -G * math.sqrt(3) / 2],
                               rtol=0, atol=1e-14)
    # heel 30, then trim 45: Rx(30) gives (0, g/2, -g sqrt(3)/2); Ry(45) takes (x, y, z)
    # to ((x + z) / sqrt 2, y, (z - x) / sqrt 2) = (-g sqrt(6)/4, g/2, -g sqrt(6)/4)
    both = heeled(heel=30, trim=45).gravity
    np.testing.assert_allclose(both, [-G * math.sqrt(6) / 4, G / 2, -G * math.sqrt(6) / 4],
                               rtol=0, atol=1e-14)
    assert np.linalg.norm(both) == pytest.approx(G, rel=1e-15)  # a turn keeps |g|


def test_a_level_ship_gives_the_default_vector_to_the_bit():
    level = heeled()
    assert level.gravity.tolist() == [0.0, 0.0, -G]
    assert "ship:" in level.canonical_text and "gravity" not in level.canonical_text
    assert parse_config(level.canonical_text).canonical_text == level.canonical_text
    assert Config.from_dict(level.to_dict()).to_dict() == level.to_dict()


def test_ship_and_gravity_together_are_refused_naming_both(tmp_path):
    data = example_data()
    data["ship"] = {"heel": 5}
    with pytest.raises(ConfigError) as err:
        Config.from_dict(data)
    assert str(err.value).startswith("ship, gravity: give one of them, not both")
    path = tmp_path / "both.yaml"
    path.write_text(config_text({"ship": {"heel": 5}}), encoding="utf-8")
    one_line_error(invoke("validate", path), "ship, gravity: give one of them")
    # in code too, where dataclasses.replace passes the ship's own gravity on
    ship = heeled(heel=15)
    with pytest.raises(ConfigError, match="^ship, gravity: give one"):
        dataclasses.replace(ship, gravity=np.array([0.0, 0.0, -9.81]))


def test_replace_follows_the_ship_it_is_given():
    ship = heeled(heel=15)
    same = dataclasses.replace(ship, chain=dataclasses.replace(ship.chain, speed=4.0))
    assert same.gravity.tolist() == ship.gravity.tolist()
    trimmed = dataclasses.replace(ship, ship=Ship(heel=15, trim=30))
    np.testing.assert_allclose(trimmed.gravity, heeled(heel=15, trim=30).gravity, atol=0)
    level = dataclasses.replace(ship, ship=None)  # no ship: the standard vector again
    assert level.gravity.tolist() == [0.0, 0.0, -G]


@pytest.mark.parametrize("path, value, message", [
    ("guides.lower.mass_per_piece", -1, "guides.lower.mass_per_piece: must be a number >= 0, "
                                        "got -1"),
    ("guides.upper.mass_per_piece", "heavy", "guides.upper.mass_per_piece: must be a number "
                                             ">= 0, got 'heavy'"),
    ("guides.lower.mass_per_piece", float("nan"), "must be a number >= 0, got nan"),
    ("guides.lower.mass_per_piece", 3000, "guides.lower.mass_per_piece: must be <= 1000 [kg] "
                                          "(a tonne per piece), got 3000"),
    ("guides.lower.mass_per_piece", float("inf"), "must be <= 1000 [kg]"),
    ("guides.lower.carries_belt_weight", 1, "guides.lower.carries_belt_weight: must be true "
                                            "or false, got 1"),
    ("guides.lower.carries_belt_weight", "yes please", "must be true or false"),
    ("ship.heel", 91, "ship.heel: must be >= -90 and <= 90 [deg], got 91"),
    ("ship.trim", -120, "ship.trim: must be >= -90 and <= 90 [deg], got -120"),
    ("ship.trim", "level", "ship.trim: must be a number, got 'level'"),
])
def test_bad_values_are_refused_naming_the_field(tmp_path, path, value, message):
    with pytest.raises(ConfigError) as err:
        example().with_values({path: value})
    assert message in str(err.value)
    if isinstance(value, float):
        return  # YAML has no nan/inf literal the reader takes as these
    changes = {path: value}
    if path.startswith("ship."):
        changes = {"ship": {path.split(".")[1]: value}}
    data = example_data()
    for dotted, v in changes.items():
        *parents, last = dotted.split(".")
        node = data
        for key in parents:
            node = node[key]
        node[last] = v
    del data["gravity"]
    import yaml
    file = tmp_path / "bad.yaml"
    file.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    one_line_error(invoke("validate", file), message)


def test_a_misspelt_ship_field_is_an_unknown_key():
    with pytest.raises(ConfigError) as err:
        example().with_values({"ship.roll": 5})
    assert str(err.value) == "ship.roll: unknown key; allowed: heel, trim"
    data = example_data()
    del data["gravity"]
    data["ship"] = {"roll": 5}
    with pytest.raises(ConfigError, match=r"^ship.roll: unknown key; allowed: heel, trim$"):
        Config.from_dict(data)


# ----------------------------------------------------------------------------- changes by path


def test_with_values_on_the_new_fields():
    base = example()
    heavy = base.with_values({"guides.upper.mass_per_piece": 0.2,
                              "guides.upper.carries_belt_weight": True, "ship.heel": 15})
    assert heavy.guides["upper"].mass_per_piece == 0.2
    assert heavy.guides["upper"].carries_belt_weight is True
    assert heavy.ship == Ship(heel=15.0, trim=0.0)
    np.testing.assert_allclose(heavy.gravity, heeled(heel=15).gravity, atol=0)
    data = heavy.to_dict()
    assert "gravity" not in data and data["ship"] == {"heel": 15.0, "trim": 0.0}
    assert Config.from_dict(data).canonical_text == heavy.canonical_text
    # on a config with a ship the ship changes, and a level ship gives way to gravity
    assert heavy.with_values({"ship.trim": 2}).ship == Ship(heel=15.0, trim=2.0)
    back = heavy.with_values({"ship.heel": 0}).with_values({"gravity.2": -9.81})
    assert back.ship is None and back.gravity.tolist() == [0.0, 0.0, -9.81]
    assert base.ship is None and base.guides["upper"].mass_per_piece == 0.0  # unchanged


def test_with_values_refuses_to_give_both():
    stronger = example().with_values({"gravity.2": -9.81})
    with pytest.raises(ConfigError) as err:
        stronger.with_values({"ship.heel": 5})
    assert str(err.value) == ("ship, gravity: give one of them, not both: the config gives "
                              "gravity ([0, 0, -9.81]), so ship.heel cannot be set too")
    with pytest.raises(ConfigError, match=r"^ship, gravity: .* gives ship \(heel 15, trim 0\)"):
        heeled(heel=15).with_values({"gravity": [0.0, 0.0, -9.8]})


def test_a_study_varies_the_heel_of_the_example():
    from feedload.workflows.study import plan_study
    plan = plan_study(example(), ["ship.heel=0:20:5"])
    assert [v.reason for v in plan.variants] == [None] * 5
    for variant, heel in zip(plan.variants, (0, 5, 10, 15, 20)):
        assert variant.config.ship == Ship(heel=float(heel))
        assert variant.config.gravity[1] == pytest.approx(G * math.sin(math.radians(heel)),
                                                          abs=1e-14)
    # a config with a gravity of its own: the study is refused, naming both fields
    with pytest.raises(ConfigError, match="^ship, gravity: give one"):
        plan_study(example().with_values({"gravity.2": -9.81}), ["ship.heel=0:10:5"])
