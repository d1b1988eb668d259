"""The search for the lowest minimum on refined, asymmetric and stopped guides (issue 13).

References, none taken from the solver under test:

- Refinement ladders: a guide of n pieces at fixed length L and rigidity EI = k l is a
  discretisation of one rod, so the lowest energy converges as n grows (each change
  smaller than the one before and in the same direction, towards the Richardson limit),
  the shapes converge, and the end reaction (a continuum quantity) keeps its sign.
- Joint stops: scipy SLSQP with bounds and analytic derivatives, started from several
  points made feasible by a bounded least squares on the end pose written with the plain
  numpy kinematics of :mod:`feedload.testing.reference` (not the compiled march).
- Unreachable: the same bounded least squares shows the end pose out of reach.
- Search support: a straight guide (one convex basin) against the example's lower guide
  searched with the coarse twins switched off, where few of the direct starts reach the
  lowest minimum (issue 13).
"""

from __future__ import annotations

import itertools
import re

import numpy as np
import pytest
from conftest import example_data, make_config
from scipy.optimize import least_squares, minimize

from feedload.mount import problems
from feedload.solver import (
    bounded,
    kernels,
    multistart,
    resolution,
    same_shape,
    solve_branches,
    solve_guide,
)
from feedload.solver.certify import WEAK_SUPPORT
from feedload.solver.options import SolverOptions
from feedload.testing.kinematics import forward_kinematics
from feedload.testing.reference import pose_constraint, pose_constraint_jacobian

EXAMPLE_STIFFNESS = {k: float(v) for k, v in example_data()["guides"]["lower"]["stiffness"]
                     .items()}


def _lowest(problem, angle_deg, **options):
    """The reported lowest minimum at one angle, searched over +-15 deg around it (three
    anchors: enough here, and cheap at 193 pieces)."""
    solution = solve_guide(problem, [angle_deg], search_range_deg=(angle_deg - 15.0,
                                                                   angle_deg + 15.0),
                           **options)[0]
    assert solution.success, solution.message
    return solution


def _refined(changes, guide, pieces, base_pieces=25, base_length=0.08):
    """The config's guide cut into ``pieces`` pieces: same L and EI, GJ, EA."""
    joints = pieces - 1
    factor = joints / (base_pieces - 1)
    stiffness = {k: v * factor for k, v in changes.get(f"guides.{guide}.stiffness",
                                                         EXAMPLE_STIFFNESS).items()}
    changes = dict(changes)
    changes.update({f"guides.{guide}.pieces": pieces,
                    f"guides.{guide}.piece_length": base_length / factor,
                    f"guides.{guide}.stiffness": stiffness})
    return problems(make_config(changes))[guide]


def _check_ladder(ladder):
    """Energies converge monotonically, shapes converge, the end moment keeps its sign."""
    energies = np.array([s.energy_J for _, s in ladder])
    changes = np.diff(energies)
    assert np.all(np.sign(changes) == np.sign(changes[0])), energies
    assert np.all(np.abs(changes[1:]) < np.abs(changes[:-1])), energies
    # Richardson limit from the last three rungs: the last rung lies between its
    # predecessor and the limit (monotone approach)
    ratio = changes[-1] / changes[-2]
    limit = energies[-1] + changes[-1] * ratio / (1.0 - ratio)
    assert min(energies[-2], limit) <= energies[-1] <= max(energies[-2], limit)
    moments = np.array([s.wrench[3:] for _, s in ladder])
    big = np.abs(moments[-1]) > 0.1 * np.abs(moments[-1]).max()
    assert np.all(np.sign(moments[:, big]) == np.sign(moments[-1, big])), moments
    # shapes: centres at the same arc length, coarse piece i is fine piece i * ratio
    gaps = []
    for (p0, s0), (p1, s1) in itertools.pairwise(ladder):
        _, c0 = forward_kinematics(p0, s0.joints)
        _, c1 = forward_kinematics(p1, s1.joints)
        step = p1.n_joints // p0.n_joints
        gaps.append(np.linalg.norm(c1[::step] - c0, axis=1).max())
    assert np.all(np.diff(gaps) < 0), gaps
    assert gaps[-1] < 0.01 * ladder[-1][0].length, gaps


def test_example_lower_guide_refinement_ladder():
    # issue 13: at 97 pieces the old search reported 3.5494 J with moment (0.38, -4.40,
    # -1.31) N m; the branch that the 25-piece guide reports (3.3718 J) continues to
    # about 3.389 J with moment (-1.54, 3.66, -1.09) N m. Ladder 25, 49, 97 (193 is in
    # the bench: it adds a minute and no new kind of check).
    ladder = []
    for pieces in (25, 49, 97):
        problem = _refined({}, "lower", pieces)
        ladder.append((problem, _lowest(problem, 45.0)))
    _check_ladder(ladder)
    assert ladder[2][1].energy_J < 3.45          # not the 3.5494 J branch


ASYMMETRIC = {
    "guides.lower.start": {"position": [0.25, 0.08, 0.0], "direction": [0.1, 0.0, 1.0],
                           "normal": [1.0, 0.0, -0.1]},
    "guides.lower.end": {"position": [0.02, -0.15, 1.75], "direction": [-0.15, 0.1, 1.0],
                         "normal": [0.6, 0.8, 0.0]},
    "guides.lower.stiffness": {"bend_x": 60.0, "bend_y": 20.0, "twist": 12.0,
                               "axial": 5.0e5},
}


def test_asymmetric_twisted_guide_refinement_ladder():
    # an asymmetric, twisted mount of our own (no mirror symmetry, end turned 53 deg
    # about its axis, bend_x / bend_y = 3): ladder 25, 49, 97 at train 70 deg
    ladder = []
    for pieces in (25, 49, 97):
        problem = _refined(ASYMMETRIC, "lower", pieces)
        ladder.append((problem, _lowest(problem, 70.0)))
    _check_ladder(ladder)


@pytest.mark.slow
def test_refined_upper_guide_finds_the_low_branch():
    # issue 13: the upper guide refined to 89 pieces (l = 0.01 m, stiffness x 8): the old
    # search reported 46.72 J where a 29.46 J minimum exists. The lowest minimum must
    # continue the 12-piece guide's (ladder 12, 23, 45, 89 converges onto it).
    ladder = []
    for pieces in (12, 23, 45, 89):
        problem = _refined({}, "upper", pieces, base_pieces=12)
        ladder.append((problem, _lowest(problem, 30.0)))
    _check_ladder(ladder)
    assert ladder[-1][1].energy_J < 35.0


# --- joint stops ---------------------------------------------------------------------

#: upper guide limits under which most joints sit on a stop at every elevation; beyond
#: 58 deg the end is out of reach. Before issue 13 the sweep refused 14 and 18 deg as
#: "unreachable within joint limits" (Newton stalled where the active set changes).
STOPS = {"guides.upper.limits": {"bend_x": 14.4, "bend_y": 13.2, "twist": 20.0,
                                 "axial": [-0.001, 0.001]}}
STOP_ANGLES = np.arange(-10.0, 59.0, 4.0)
#: the 10 angles compared with SLSQP, 14 and 18 deg among them
STOP_SAMPLE = (-10.0, -2.0, 6.0, 10.0, 14.0, 18.0, 26.0, 38.0, 50.0, 58.0)


def _feasible_starts(problem, angle_rad, count, seed, tries=8):
    """Up to ``count`` points inside the limits that hold the end pose (bounded least
    squares on the plain-numpy pose constraint), from the zero and random starts."""
    lo, hi = np.tile(problem.lower, problem.n_joints), np.tile(problem.upper, problem.n_joints)
    rng = np.random.default_rng(seed)
    starts = []
    for k in range(tries):
        if len(starts) == count:
            break
        x0 = np.clip(rng.normal(0.0, 0.15, lo.size) * (k > 0), lo, hi)
        x0[3::4] = 0.0
        fit = least_squares(lambda x: pose_constraint(problem, x, angle_rad), x0,
                            jac=lambda x: pose_constraint_jacobian(problem, x, angle_rad),
                            bounds=(lo, hi), xtol=1e-15, ftol=1e-15, gtol=1e-15,
                            max_nfev=300)
        if np.abs(fit.fun).max() < 1e-8:
            starts.append(fit.x)
    return starts


def _bounded_slsqp(problem, angle_rad, starts):
    """Lowest energy over SLSQP runs with bounds and analytic derivatives [J]."""
    target_R, target_r = problem.targets([angle_rad])
    k = np.tile(problem.stiffness, problem.n_joints)
    lo, hi = np.tile(problem.lower, problem.n_joints), np.tile(problem.upper, problem.n_joints)
    constraint = {"type": "eq",
                  "fun": lambda x: bounded._kinematics(problem, x, kernels.Target(target_R[0], target_r[0]))[0],
                  "jac": lambda x: bounded._kinematics(problem, x, kernels.Target(target_R[0], target_r[0]))[1]}
    best = np.inf
    for x0 in starts:
        result = minimize(lambda x: 0.5 * float(np.dot(k, x * x)), x0, jac=lambda x: k * x,
                          method="SLSQP", bounds=list(zip(lo, hi)), constraints=[constraint],
                          options={"maxiter": 500, "ftol": 1e-15})
        x = np.clip(result.x, lo, hi)
        # checked with the plain-numpy constraint, not the one SLSQP saw
        if np.abs(pose_constraint(problem, x, angle_rad)).max() <= 1e-9:
            best = min(best, 0.5 * float(np.dot(k, x * x)))
    return best


@pytest.fixture(scope="module")
def stopped():
    problem = problems(make_config(STOPS))["upper"]
    return problem, solve_guide(problem, STOP_ANGLES)


@pytest.mark.slow
def test_stops_every_angle_solved_and_lowest(stopped):
    problem, solutions = stopped
    assert all(s.success for s in solutions), [(s.angle_deg, s.message) for s in solutions]
    active = [frozenset((j, c) for j, c, _ in s.active_limits) for s in solutions]
    assert min(len(a) for a in active) >= 5                  # many joints on their stops
    sample = [int(np.flatnonzero(STOP_ANGLES == a)[0]) for a in STOP_SAMPLE]
    assert sum(active[i] != active[j] for i, j in itertools.pairwise(sample)) >= 5
    for i in sample:
        angle = np.radians(STOP_ANGLES[i])
        reference = _bounded_slsqp(problem, angle, _feasible_starts(problem, angle, 3, i))
        # 1e-6 relative: SLSQP's ftol 1e-15 and a pose held to 1e-9 leave far less
        assert solutions[i].energy_J <= reference * (1 + 1e-6), STOP_ANGLES[i]
        assert solutions[i].energy_J == pytest.approx(reference, rel=1e-6), STOP_ANGLES[i]


def test_truly_unreachable_stops_refused_with_smallest_error():
    # issue 13's limits on the example's 12-piece upper guide: a bounded least squares
    # from several starts cannot bring the end within 1 cm of its pose
    problem = problems(make_config({"guides.upper.limits": {
        "bend_x": 12.0, "bend_y": 11.0, "twist": 20.0, "axial": [-0.001, 0.001]}}))["upper"]
    solution = solve_guide(problem, [30.0], search_range_deg=(15.0, 45.0))[0]
    assert not solution.success
    match = re.search(r"unreachable within joint limits: the closest end pose inside the "
                      r"limits misses by ([0-9.e+-]+) m, ([0-9.e+-]+) rad", solution.message)
    assert match, solution.message
    reported = max(float(match.group(1)), float(match.group(2)))
    lo, hi = np.tile(problem.lower, problem.n_joints), np.tile(problem.upper, problem.n_joints)
    angle = np.radians(30.0)
    rng = np.random.default_rng(3)
    errors = []
    for k in range(4):
        x0 = np.clip(rng.normal(0.0, 0.15, lo.size) * (k > 0), lo, hi)
        x0[3::4] = 0.0
        fit = least_squares(lambda x: pose_constraint(problem, x, angle), x0,
                            jac=lambda x: pose_constraint_jacobian(problem, x, angle),
                            bounds=(lo, hi), max_nfev=200)
        errors.append(np.abs(fit.fun).max())
    assert min(errors) > 1e-3 and reported > 1e-3


# --- search support -------------------------------------------------------------------

def test_search_support_high_on_the_straight_guide():
    # a straight guide whose end turns about its own axis: one convex basin (pure twist),
    # every start reaches the same minimum
    straight = {"mount.train_axis": {"point": [0.2, 0.0, 0.0], "direction": [0, 0, 1]},
                "guides.lower.end": {"position": [0.2, 0.0, 1.92], "direction": [0, 0, 1],
                                     "normal": [1, 0, 0]}}
    problem = problems(make_config(straight))["lower"]
    solution = solve_guide(problem, [20.0], search_range_deg=(5.0, 35.0))[0]
    assert solution.success
    # the pure twist's known energy: 20 deg shared by 24 joints, k_z = 25 N m/rad
    assert solution.energy_J == pytest.approx(0.5 * 25.0 * np.radians(20.0) ** 2 / 24,
                                              rel=1e-9)
    assert solution.search_support >= 50 and solution.search_agree
    assert not solution.search_weak


def test_search_support_low_when_few_starts_reach_the_lowest():
    # issue 13: of the 96 direct starts at 25 pieces very few reach the lowest branch at
    # train 45 (3.3718 J); with the coarse twins off the support must say so
    problem = problems(make_config())["lower"]
    full = _lowest(problem, 45.0)
    direct_only = solve_branches(problem, [45.0], search_range_deg=(30.0, 60.0),
                                 coarse_seeds=0, folds=False).solutions[0]
    assert direct_only.energy_J == pytest.approx(full.energy_J, rel=1e-12)
    assert direct_only.search_support < WEAK_SUPPORT and direct_only.search_weak
    assert full.search_support >= WEAK_SUPPORT and full.search_agree


@pytest.mark.parametrize("mount", ["example", "asymmetric"])
def test_anchors_a_whole_turn_apart_share_one_search(monkeypatch, mount):
    # the end turns about the guide's axis, so -180 and 180 deg are one end pose with one
    # set of minima: the minima re-converged from the search at -180 deg must be those a
    # search of its own finds at 180 deg, reached by as many starts (the support is
    # unchanged), and a 360 deg range must search each attitude once; on the example and
    # on the asymmetric twisted mount
    problem = problems(make_config())["lower"] if mount == "example" else \
        _refined(ASYMMETRIC, "lower", 25)
    options = SolverOptions()
    seeds = multistart.wrench_seeds(problem, options.seeds)
    own = multistart.anchor_minima(problem, np.pi, seeds, options)
    shared = multistart.turned_hits(
        problem, np.pi, multistart.anchor_minima(problem, -np.pi, seeds, options), options)
    assert shared is not None and len(shared) == len(own) >= 2
    for hit in own:
        twin = [other for other in shared
                if same_shape(other.minimum.joints, hit.minimum.joints)]
        assert len(twin) == 1
        assert twin[0].minimum.energy_J == pytest.approx(hit.minimum.energy_J, rel=1e-12)
        assert (twin[0].direct_starts, twin[0].coarse_starts) == (hit.direct_starts,
                                                                  hit.coarse_starts)

    searched = []
    original = multistart.anchor_minima

    def counted(problem, angle, seeds, options):
        searched.append(round(float(np.degrees(angle)), 6))
        return original(problem, angle, seeds, options)

    monkeypatch.setattr(multistart, "anchor_minima", counted)
    upper = problems(make_config())["upper"]
    solve_branches(upper, [0.0], search_range_deg=(-180.0, 180.0), folds=False)
    # anchors -210, -180, ..., 210: 15 angles, 12 attitudes, each searched at the first
    # anchor that has it (150, 180 and 210 deg re-converge -210, -180 and -150 deg)
    assert sorted(searched) == [float(a) for a in range(-210, 121, 30)]


def test_rungs_reach_the_piece_count_in_bounded_steps():
    # continuation in resolution: each rung at most resolution_step times the one before
    step = SolverOptions().resolution_step
    for start, stop in ((6, 96), (12, 88), (24, 25), (6, 400)):
        counts = [start, *resolution.rungs(start, stop, step)]
        assert counts[-1] == stop
        assert all(b / a <= step + 1e-9 and b > a
                   for a, b in itertools.pairwise(counts))


def test_validate_warns_outside_the_tested_envelope(tmp_path, build_config_text):
    from click.testing import CliRunner

    from feedload.cli.group import main

    path = tmp_path / "fine.yaml"
    path.write_text(build_config_text({"guides.lower.pieces": 193,
                                       "guides.lower.piece_length": 0.01}), encoding="utf-8")
    result = CliRunner().invoke(main, ["validate", str(path)])
    assert result.exit_code == 0, result.output
    assert "warning: lower guide: 193 pieces: the search is tested on 12..97 pieces" \
        in result.output
    assert "warning: upper guide" not in result.output
