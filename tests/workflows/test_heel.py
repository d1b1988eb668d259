"""A heeled ship (issue 29, "Done means" 7): a heavy upper guide's shape depends on train,
a massless mount's paper results do not depend on heel, and what is not built yet (a sweep,
path or study of a heavy upper guide on a tilted gravity) is refused, not answered N + M.

Where the answers come from: the paper model (docs/model.md section 5) has no gravity in
it, and a massless guide's shape has none either (section 4), so turning gravity changes
no number of it: equality is exact (the same solves, the same arithmetic). With weight and
a heel, the upper guide's gravity in the turret frame turns with train (section 2), so two
train angles pose two different problems: its energy and end wrench must differ by far
more than round-off (they differ by several J and N here).
"""

from __future__ import annotations

import numpy as np
import pytest

import feedload
from feedload import mount
from tests.conftest import invoke, make_config, one_error

HEAVY_UPPER = {"guides.upper.mass_per_piece": 0.3, "guides.upper.carries_belt_weight": True}
COARSE = {"grid.train": {"start": -30, "stop": 30, "step": 30},
          "grid.elevation": {"start": 0, "stop": 40, "step": 20}}


def _heeled(changes=None, heel=15.0):
    data = {**COARSE, **(changes or {})}
    config = make_config(data)
    return config.with_values({"ship.heel": heel})


def test_heavy_upper_depends_on_train_at_a_point():
    config = _heeled(HEAVY_UPPER)
    assert mount.upper_depends_on_train(config)
    solved = {t: feedload.solve_point(config, t, 20.0, workers=1) for t in (0.0, 90.0)}
    upper = {t: result.guides["upper"].solution for t, result in solved.items()}
    assert all(u.success for u in upper.values())
    # gravity turned by 90 deg in the turret frame: a different hanging shape
    assert abs(upper[0.0].energy_J - upper[90.0].energy_J) > 1.0
    assert np.abs(upper[0.0].wrench - upper[90.0].wrench).max() > 1.0
    # the lower guide's problem is in the ship frame: the same at either train's own angle
    # (only its angle differs), so it is not part of this check


def test_massless_paper_results_do_not_depend_on_heel():
    level = make_config(COARSE)
    heeled = _heeled()
    assert not mount.upper_depends_on_train(heeled)
    a = feedload.run_sweep(level, workers=1)
    b = feedload.run_sweep(heeled, workers=1)
    assert a.loadmap["total_load_N"].tolist() == b.loadmap["total_load_N"].tolist()
    for name in ("lower", "upper"):
        assert a.guides[name]["energy_J"].tolist() == b.guides[name]["energy_J"].tolist()


@pytest.mark.parametrize("run", ["sweep", "path", "study"])
def test_heavy_upper_on_a_tilted_gravity_is_refused(run):
    config = _heeled(HEAVY_UPPER)
    with pytest.raises(feedload.ConfigError) as caught:
        if run == "sweep":
            feedload.run_sweep(config, workers=1)
        elif run == "path":
            import pandas as pd
            feedload.run_path(config, pd.DataFrame({"train_deg": [0.0, 10.0],
                                                    "elevation_deg": [20.0, 20.0]}))
        else:
            plan = feedload.plan_study(config, ["chain.speed=3:4:1"])
            raise feedload.ConfigError("", plan.variants[0].reason)
    text = str(caught.value)
    assert "per train angle" in text and "feedload point" in text


def test_cli_sweep_refuses_with_one_line(tmp_path):
    import yaml

    from tests.conftest import config_text
    data = yaml.safe_load(config_text({**COARSE, **HEAVY_UPPER}))
    data.pop("gravity", None)
    data["ship"] = {"heel": 15}
    path = tmp_path / "heeled.yaml"
    path.write_text(yaml.safe_dump(data))
    result = invoke("sweep", path, "-o", tmp_path / "out")
    one_error(result, 2, "ship, guides.upper.mass_per_piece", "per train angle")
    assert not (tmp_path / "out").exists()
