"""The solver's options (feedload.solver.options.SolverOptions): refused when unknown or out of
range, in the keys of the solve cache and of a sweep's checkpoint, and used by the solver.

References: the pure twist of a straight guide (docs/model.md section 4): turning the end
of a straight guide about its own axis by an angle a shares a equally among the n - 1
joints, E = k_z a^2 / (2 (n - 1)), the answer for any set of starts that finds the one
convex basin. Search support counts starts (records.SearchHit), so with the coarse
twins off it is at most the direct starts per anchor times the anchors.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from conftest import make_config

from feedload.errors import FeedloadError
from feedload.io import cache
from feedload.mount import problems
from feedload.solver import solve_branches, solve_guide
from feedload.solver.multistart import anchor_angles
from feedload.solver.options import DEFAULT_OPTIONS, SolverOptionError, SolverOptions
from feedload.workflows import sweep

STRAIGHT = {"mount.train_axis": {"point": [0.2, 0.0, 0.0], "direction": [0, 0, 1]},
            "guides.lower.end": {"position": [0.2, 0.0, 1.92], "direction": [0, 0, 1],
                                 "normal": [1, 0, 0]}}


def test_unknown_option_is_refused_naming_it_and_the_known_ones():
    with pytest.raises(SolverOptionError) as caught:
        SolverOptions.from_dict({"seeds": 12, "seedz": 3})
    message = str(caught.value)
    assert "'seedz'" in message and "seeds" in message and "anchor_spacing_deg" in message
    assert isinstance(caught.value, FeedloadError) and caught.value.exit_code == 2
    with pytest.raises(SolverOptionError, match="'walk_step'"):
        DEFAULT_OPTIONS.replace(walk_step=1.0)
    problem = problems(make_config())["upper"]
    with pytest.raises(SolverOptionError, match="'starts'"):
        solve_branches(problem, [0.0], starts=4)


@pytest.mark.parametrize("change", [{"seeds": 0}, {"seeds": 2.5}, {"seeds": True},
                                    {"coarse_seeds": -1}, {"anchor_spacing_deg": 0.0},
                                    {"max_joint_step_deg": "3"}, {"resolution_step": 1.0},
                                    {"coarse_joints": (6, 0)}, {"fold_rounds": -1}])
def test_out_of_range_values_are_refused_naming_the_option(change):
    (name,) = change
    with pytest.raises(SolverOptionError, match=f"solver option {name}:"):
        SolverOptions(**change)


def test_defaults_are_defined_once_and_plain():
    options = SolverOptions()
    assert options == DEFAULT_OPTIONS == SolverOptions.from_dict({})
    plain = options.as_dict()
    assert list(plain) == list(SolverOptions.names())
    assert SolverOptions.from_dict(plain) == options          # round trip through JSON
    assert dataclasses.replace(options, seeds=12) == options.replace(seeds=12)


def test_options_enter_the_cache_key_given_either_way():
    problem = problems(make_config())["upper"]
    default = cache.branches_key(problem, [30.0])
    assert cache.branches_key(problem, [30.0], options=SolverOptions()) == default
    assert cache.branches_key(problem, [30.0], options=DEFAULT_OPTIONS.as_dict()) == default
    fewer = cache.branches_key(problem, [30.0], options=SolverOptions(seeds=48))
    assert fewer != default
    assert cache.branches_key(problem, [30.0], seeds=48) == fewer
    assert cache.branches_key(problem, [30.0], options=SolverOptions(walk_halvings=8)) \
        != default
    with pytest.raises(SolverOptionError):
        cache.branches_key(problem, [30.0], seedz=48)


def test_options_enter_the_sweep_run_key():
    config = make_config()
    axes = {"train": np.array([0.0]), "elevation": np.array([0.0])}
    default = sweep.run_key(config, axes, ["paper"], True, True)
    assert default["solver_options"] == DEFAULT_OPTIONS.as_dict()
    assert sweep.run_key(config, axes, ["paper"], True, True, SolverOptions()) == default
    other = sweep.run_key(config, axes, ["paper"], True, True, SolverOptions(seeds=48))
    assert other != default and other["solver_options"]["seeds"] == 48


def test_the_solver_uses_the_options_it_is_given():
    problem = problems(make_config(STRAIGHT))["lower"]
    searched = (5.0, 35.0)
    options = SolverOptions(seeds=4, coarse_seeds=0, anchor_spacing_deg=15.0)
    solution = solve_guide(problem, [20.0], search_range_deg=searched, options=options)[0]
    assert solution.success, solution.message
    # the pure twist's known energy: 20 deg shared by 24 joints, k_z = 25 N m/rad; rel
    # 1e-9: the end pose is held to 1e-12 and the energy is quadratic in the joints
    assert solution.energy_J == pytest.approx(0.5 * 25.0 * np.radians(20.0) ** 2 / 24,
                                              rel=1e-9)
    # only the 4 direct starts at each anchor of a 15 deg lattice can count, no twin
    anchors = anchor_angles([20.0, *searched], 15.0)
    assert 1 <= solution.search_support <= 4 * anchors.size
    assert solution.search_agree is False     # the twins were searched with no starts


def test_thread_counts_follow_joblib_and_refuse_zero():
    """workers=n is n threads, -1 every core this process may use, -2 all but one (at least
    one); 0 threads is an error, not a silent default."""
    from feedload.solver.options import available_cores, thread_count
    cores = available_cores()
    assert thread_count(3) == 3
    assert thread_count(-1) == cores
    assert thread_count(-2) == max(1, cores - 1)
    assert thread_count(-10_000) == 1
    with pytest.raises(ValueError, match="workers"):
        thread_count(0)
