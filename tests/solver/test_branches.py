"""Branches, folds and hysteresis: symmetric minima, folds checked by a second solver, paths.

The main test object is a planar clamped-clamped compressed strip (the lower guide of a
config otherwise copied from the example): 13 pieces of 0.08 m (L = 0.96 m) from
[0, 0, 0] to [0, 0, 0.9 L], both ends pointing along +z with normal +x, soft in-plane
bending (k_y = 30 N m/rad, rotations theta about y, in the x-z plane), stiff out-of-plane
bending and twist (300 N m/rad) and a stiff axial slide (5e5 N/m). The train axis passes
through the end point along +y, so the "train" angle turns the END's orientation in the
x-z plane without moving it. The strip is mirror-symmetric about x = 0: at angle 0 it has
two mirror-image bows (+x and -x); turning the end by +a maps to turning it by -a in the
mirror, so the bows' branches are mirror images of each other, and each ends at a fold
at +a_c or -a_c.

Reference values come from those symmetries, from an independent solver (scipy SLSQP,
:func:`feedload.testing.reference.slsqp_minimum`, which shares no code with the compiled Newton /
continuation kernels) and from the library's own branch sweep where a test is about how
other parts (paths, CLI) use it. Each test says which, and why its tolerance is what it is.
"""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner
from conftest import (
    STRIP_TEXT,
    SWEEP_DEG,
    make_config,
    strip_guide,
)

from feedload.cli.group import main
from feedload.config import parse_config
from feedload.mount import problems
from feedload.solver import FOLD_RESOLUTION_DEG, kernels, solve_branches
from feedload.testing.kinematics import forward_kinematics
from feedload.testing.reference import slsqp_minimum
from feedload.workflows.slew import run_path, slew

# x -> -x mirror of a joint row (theta, psi, phi, dz): Ry(theta) -> Ry(-theta),
# Rx(psi) -> Rx(psi), Rz(phi) -> Rz(-phi) under conjugation by diag(-1, 1, 1)
STRIP_MIRROR = np.array([-1.0, 1.0, -1.0, 1.0])
# y -> -y mirror (the example mount): Ry unchanged, Rx and Rz reversed; the wrench's force
# (a vector) goes to S F, its moment (a pseudo-vector) to -S M, S = diag(1, -1, 1)
EXAMPLE_MIRROR = np.array([1.0, -1.0, -1.0, 1.0])
EXAMPLE_WRENCH_MIRROR = np.array([1.0, -1.0, 1.0, -1.0, 1.0, -1.0])


@pytest.fixture(scope="module")
def strip_problem():
    return strip_guide()


@pytest.fixture(scope="module")
def strip_sweep(strip_problem):
    return solve_branches(strip_problem, SWEEP_DEG, folds=True)


@pytest.fixture(scope="module")
def strip_folds(strip_sweep):
    """(up, down): the one fold moving to larger angles, and the one moving to smaller."""
    up = [f for f in strip_sweep.folds if f.direction > 0]
    down = [f for f in strip_sweep.folds if f.direction < 0]
    assert len(up) == 1 and len(down) == 1, strip_sweep.folds
    return up[0], down[0]


@pytest.fixture(scope="module")
def strip_path():
    # out and back over both folds: -40 -> 40 -> -40 deg in 0.5 deg steps, elevation held
    return run_path(parse_config(STRIP_TEXT), slew([-40, 40, -40], [30], steps=161))


# ---------------------------------------------------------------------------------------
# 1. a known symmetric pair of minima
# ---------------------------------------------------------------------------------------

def test_strip_has_mirror_pair_of_bows_at_zero(strip_problem):
    # Reference: the x -> -x mirror symmetry of the strip at angle 0 (start, end and the
    # straight shape all lie in the plane x = 0), so every minimum bowing to +x has a
    # mirror twin bowing to -x with the same energy, centres (x, y, z) -> (-x, y, z) and
    # joints (theta, psi, phi, dz) -> (-theta, psi, -phi, dz). Tolerances 1e-9 (relative
    # energy, metres, radians): both minima are Newton solutions of the KKT equations held
    # to 1e-12 m / rad, and the strip is well conditioned (the mirror errors observed are
    # ~1e-15); 1e-9 leaves a wide margin while any real asymmetry would be >> 1e-6.
    found = solve_branches(strip_problem, [0.0], search_range_deg=(-30, 30))
    minima = found.minima[0]
    assert len(minima) >= 2, [m.energy_J for m in minima]
    a, b = minima[0], minima[1]
    assert a.success and b.success
    assert b.energy_J == pytest.approx(a.energy_J, rel=1e-9)
    _, ca = forward_kinematics(strip_problem, a.joints)
    _, cb = forward_kinematics(strip_problem, b.joints)
    # two different bows, not one minimum twice: the mid-span deflection is ~0.18 m
    assert np.abs(ca[:, 0]).max() > 0.1 and np.abs(ca[:, 0] - cb[:, 0]).max() > 0.2
    np.testing.assert_allclose(cb[:, 0], -ca[:, 0], rtol=0, atol=1e-9)
    np.testing.assert_allclose(cb[:, 2], ca[:, 2], rtol=0, atol=1e-9)
    np.testing.assert_allclose(ca[:, 1], 0.0, rtol=0, atol=1e-9)   # planar: no y bow
    np.testing.assert_allclose(b.joints, a.joints * STRIP_MIRROR, rtol=0, atol=1e-9)
    assert a.branch_id != b.branch_id
    assert a.n_minima == len(minima) and a.energy_gap_J == pytest.approx(0.0, abs=1e-8)


# ---------------------------------------------------------------------------------------
# 2. a fold, checked independently
# ---------------------------------------------------------------------------------------

def test_strip_folds_symmetric_and_located(strip_sweep, strip_folds):
    # Reference: the mirror symmetry again. Turning the end by +a is the mirror image of
    # turning it by -a, so the fold of one bow moving up at +a_c has a twin moving down at
    # -a_c. Tolerance 0.01 deg: each fold is located to FOLD_RESOLUTION_DEG = 0.005 deg, so
    # two independently located folds agree to twice that.
    up, down = strip_folds
    assert 0.0 < up.angle_deg < 40.0 and -40.0 < down.angle_deg < 0.0
    assert abs(up.angle_deg + down.angle_deg) <= 2 * FOLD_RESOLUTION_DEG
    for fold in (up, down):
        assert fold.branch_id is not None
        assert fold.lands_on_branch_id is not None, fold.message
        assert fold.lands_on_branch_id != fold.branch_id
        # snapping releases energy: a fold lands on a lower minimum (~8 J here)
        assert fold.energy_released_J > 0
        assert fold.joints_after is not None
    # the two bows swap: the bow that ends moving up lands on the other one, which in
    # turn ends moving down and lands back on the first
    assert up.lands_on_branch_id == down.branch_id
    assert down.lands_on_branch_id == up.branch_id
    # mirror twins: the same energies at the two folds (1e-6 relative: the shapes are taken
    # at angles that agree to 0.005 deg, not exactly mirror angles)
    assert down.energy_before_J == pytest.approx(up.energy_before_J, rel=1e-6)
    np.testing.assert_allclose(down.joints_before, up.joints_before * STRIP_MIRROR,
                               rtol=0, atol=1e-3)
    # bistable exactly between the folds, on the 1-deg grid
    assert strip_sweep.bistable_ranges() == [[float(np.ceil(down.angle_deg)),
                                              float(np.floor(up.angle_deg))]]


def _slsqp_fold(problem, start_deg, joints, fold_hint_deg):
    """SLSQP continuation from ``joints`` (a minimum at ``start_deg``) to larger angles.

    Returns (last angle still on the branch, first angle off it [deg], the minimum SLSQP
    lands on there). Steps are 0.1 deg up to ``fold_hint_deg - 0.15`` and 0.01 deg beyond
    (see the test). The step that leaves the branch may stop at SLSQP's iteration limit
    half-way down; it is then restarted from where it stopped until it converges.
    """
    first = slsqp_minimum(problem, np.radians(start_deg), x0=joints)
    assert first.success and np.abs(first.joints - joints).max() < 1e-6, first.message
    coarse = np.round(np.arange(start_deg + 0.1, fold_hint_deg - 0.15, 0.1), 10)
    fine_from = coarse[-1] if coarse.size else start_deg
    fine = np.round(fine_from + 0.01 * np.arange(1, 61), 10)   # at most 0.6 deg of 0.01 steps
    q, energy, last = first.joints, first.energy_J, start_deg
    for angle in np.concatenate([coarse, fine]):
        result = slsqp_minimum(problem, np.radians(angle), x0=q)
        if np.abs(result.joints - q).max() > 0.05 or result.energy_J < 0.97 * energy:
            for _ in range(5):
                if result.success:
                    return last, float(angle), result
                result = slsqp_minimum(problem, np.radians(angle), x0=result.joints)
            raise AssertionError(f"SLSQP left the branch at {angle} deg but did not "
                                 f"converge: {result.message}")
        q, energy, last = result.joints, result.energy_J, float(angle)
    raise AssertionError(f"SLSQP never left the branch up to {last} deg")


@pytest.mark.slow
def test_strip_fold_agrees_with_slsqp_continuation(strip_problem, strip_sweep, strip_folds):
    # Reference: scipy SLSQP (feedload.testing.reference, analytic derivatives, independent of the
    # compiled solver), continued along the ending branch from its minimum at the grid angle
    # nearest a_c - 1 deg, each step warm-started from the previous SLSQP solution. The
    # first angle where the solution leaves the branch (largest joint change > 0.05 rad
    # from one step to the next, or the energy drops > 3 %) is SLSQP's fold. On the branch
    # a 0.01-deg step changes joints by < 0.01 rad up to 0.001 deg before the fold; the step
    # just past it, where SLSQP creeps to its iteration limit, by 0.04 rad or a little more
    # (it depends on round-off in the start shape); the jump to the other bow by ~0.6 rad,
    # with the energy dropping from 13.4 to 5.5 J.
    # Steps: SLSQP from a warm start is not fast here (~60 iterations, ~0.2 s, per step;
    # 500 iterations near the fold), so the steps are 0.1 deg up to a_c - 0.15 deg and
    # 0.01 deg from there (about 20 calls). A fold earlier than that would show as a jump in
    # the coarse part and fail the comparison, so the check does not depend on a_c being
    # right. Tolerance 0.05 deg (the requirement): past the fold the energy landscape is
    # nearly flat, SLSQP creeps for a step or two before it falls off (observed, feedload
    # a_c = 29.6411: SLSQP converged on the branch at 29.64, off it at 29.65 or, where the
    # creeping step stayed under 0.05 rad, at 29.66), plus the 0.01-deg step.
    up, _ = strip_folds
    start = float(np.round(up.angle_deg - 1.0))
    index = int(np.flatnonzero(SWEEP_DEG == start)[0])
    on_branch = [m for m in strip_sweep.minima[index] if m.branch_id == up.branch_id]
    assert len(on_branch) == 1
    last_on, jump, landed = _slsqp_fold(strip_problem, start, on_branch[0].joints,
                                        up.angle_deg)
    print(f"fold moving up: feedload {up.angle_deg:.4f} deg; SLSQP on the branch at "
          f"{last_on:.2f} deg, off it at {jump:.2f} deg")
    assert abs(jump - up.angle_deg) <= 0.05
    assert last_on <= up.angle_deg + 0.05
    # and SLSQP, too, comes down past the fold: its landing holds less energy than the
    # branch had there. Which minimum a descent from the (degenerate) fold shape reaches
    # depends on the method's path: SLSQP from a round-off-different start has been seen to
    # land on the other in-plane bow (as feedload's descent does, to 4e-5 rad) and, once, on
    # an out-of-plane shape; the landing itself is checked along a path in the next test.
    assert landed.success
    assert landed.energy_J < up.energy_before_J


# ---------------------------------------------------------------------------------------
# 3. hysteresis along a path
# ---------------------------------------------------------------------------------------

def test_strip_path_hysteresis(strip_path, strip_folds):
    # Reference: the branch structure of the sweep (test above: two bows, folds at +-a_c).
    # Out from -40 deg (one minimum there) the guide stays on its bow past 0 up to the
    # fold at +a_c and snaps at the first path point beyond it (points are 0.5 deg apart,
    # hence "within 0.5 deg"); back it stays on the other bow down to -a_c and snaps again.
    up, down = strip_folds
    df = strip_path
    assert df["ok"].all(), df["message"][~df["ok"]].tolist()
    assert not df["upper_snap"].any()
    snaps = np.flatnonzero(df["lower_snap"].to_numpy())
    assert snaps.size == 2, df.loc[snaps, "train_deg"].tolist()
    out_snap, back_snap = snaps
    assert out_snap < 160 < back_snap                       # index 160 is the +40 turn
    assert 0.0 <= df["train_deg"][out_snap] - up.angle_deg <= 0.5
    assert 0.0 <= down.angle_deg - df["train_deg"][back_snap] <= 0.5
    assert df["snap"].equals(df["lower_snap"])

    train = np.round(df["train_deg"].to_numpy(), 9)   # slew angles carry float noise
    load = df["lower_load_N"].to_numpy()
    out = pd.Series(load[:161], index=train[:161])
    back = pd.Series(load[160:], index=train[160:])
    # start and end at -40 deg: one minimum there, so the same shape; 1e-9 relative (both
    # are continuation points polished to 1e-12 m / rad on the same minimum)
    assert load[-1] == pytest.approx(load[0], rel=1e-9)
    inside = [a for a in out.index if 0.0 < abs(a) < up.angle_deg]
    assert len(inside) > 100
    for angle in inside:
        # different bows between the folds: they load the mechanism differently (the
        # difference is 0.8 N at +-0.5 deg to 41 N near the folds; 1e-6 N is round-off) ...
        assert abs(out[angle] - back[angle]) > 1e-6, angle
        # ... and by the mirror symmetry, the way back at -a is the way out at +a
        assert back[-angle] == pytest.approx(out[angle], rel=1e-9), angle
    # at 0 the two bows are mirror images: equal loads (so 0 is excluded above)
    assert back[0.0] == pytest.approx(out[0.0], rel=1e-9)
    # outside the bistable range the way out and back meet again on one shape
    for angle in (-40.0, -35.0, 35.0, 40.0):
        assert back[angle] == pytest.approx(out[angle], rel=1e-9)
    # the guide's energy falls at each snap
    energy = df["lower_energy_J"].to_numpy()
    assert energy[out_snap] < energy[out_snap - 1] and energy[back_snap] < energy[back_snap - 1]

    # branch labels: one bow up to the first snap, the other from there to the second snap,
    # the first again after it
    labels = df["lower_branch"]
    first = set(labels[:out_snap].dropna())
    middle = set(labels[out_snap:back_snap].dropna())
    last = set(labels[back_snap:].dropna())
    assert len(first) == len(middle) == len(last) == 1
    assert first != middle and last == first
    assert first == {up.branch_id} and middle == {up.lands_on_branch_id}


def test_strip_path_labels_every_point(strip_path):
    # Reference: every ok path point lies on a branch of the sweep over the path's range
    # (the path follows the sweep's branches by continuation), so every one has a label.
    df = strip_path
    unlabelled = df.loc[df["ok"] & df["lower_branch"].isna(), "train_deg"].tolist()
    assert unlabelled == []


# ---------------------------------------------------------------------------------------
# 4. the example mount
# ---------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def example_problem():
    return problems(make_config())["lower"]


@pytest.fixture(scope="module")
def example_sweep(example_problem):
    return solve_branches(example_problem, np.arange(-180.0, 181.0, 5.0), folds=True)


def test_example_folds_release_energy(example_sweep):
    # Reference: a fold is where a minimum stops existing; the guide then descends in
    # energy (feedload.solver.descent) to another minimum, so the energy at the landing is lower.
    # Strict > 0: the descent accepts only decreasing steps.
    folds = example_sweep.folds
    assert folds
    for fold in folds:
        assert fold.joints_after is not None, fold.message
        assert fold.energy_released_J > 0, fold


def test_example_mirror_of_each_minimum_is_a_minimum(example_problem, example_sweep):
    # Reference: the example mount is mirror-symmetric about y = 0 (start (0.2, 0, 0), end
    # (0.1, 0, 1.8), normals +x, train axis z through the origin), so the y -> -y mirror of
    # a minimum at train +a is a minimum at -a: certified here by the library's certificate
    # computed afresh on the mirrored joints and wrench. Tolerance 1e-9 m / rad: the model's (docs/model.md section 4)
    # definition of a solution.
    grid = np.arange(-180.0, 181.0, 5.0)
    for angle in (65.0, 135.0):
        i = int(np.flatnonzero(grid == angle)[0])
        target_R, target_r = example_problem.targets([np.radians(-angle)])
        for m in example_sweep.minima[i]:
            row = np.empty(kernels.CERT_SIZE)
            kernels.certify_one(example_problem.arrays, m.joints * EXAMPLE_MIRROR,
                                m.wrench * EXAMPLE_WRENCH_MIRROR,
                                kernels.Target(target_R[0], target_r[0]), row)
            cert = kernels.Certificate.from_row(row)
            assert cert.holds_pose(1e-9)                          # the end pose holds
            assert cert.is_minimum                                # stable: a minimum
            assert cert.energy_J == pytest.approx(m.energy_J, rel=1e-12)


def test_example_folds_mirror_paired(example_sweep):
    # Reference: the y = 0 mirror symmetry (previous test): a fold at +a moving up is the
    # mirror of a fold at -a moving down. Tolerance 0.01 deg: two folds each located to
    # FOLD_RESOLUTION_DEG = 0.005 deg.
    folds = example_sweep.folds
    unpaired = [(round(f.angle_deg, 4), f.direction, f.branch_id) for f in folds
                if not any(g.direction == -f.direction
                           and abs(g.angle_deg + f.angle_deg) <= 2 * FOLD_RESOLUTION_DEG
                           for g in folds)]
    assert unpaired == []


# ---------------------------------------------------------------------------------------
# 5. the command line
# ---------------------------------------------------------------------------------------

def test_cli_sweep_writes_branches_and_folds(tmp_path, strip_sweep, strip_folds):
    # Reference: the library's solve_branches on the same guide and grid (strip_sweep): the
    # CLI must write what the library computes. Fold angles are written rounded to 4
    # decimals (sweep.fold_record), hence 1e-4 deg; loads: lower load = F1 + friction with
    # F1 = rho v^2 = 18 * 3.5^2 = 220.5 N exactly (example chain, no fixed-guide force).
    config = tmp_path / "strip.yaml"
    config.write_text(STRIP_TEXT, encoding="utf-8")
    out = tmp_path / "sweep"
    result = CliRunner().invoke(main, ["sweep", str(config), "-o", str(out), "-j", "1", "-q",
                                       "--train", "-40:40:1", "--elev", "30:30:1"])
    assert result.exit_code == 0, result.output
    table = pd.read_parquet(out / "branches.parquet")
    assert {"guide", "branch_id", "angle_deg", "energy_J", "friction_N", "load_N",
            "stable"} <= set(table.columns)
    lower = table[table["guide"] == "lower"]
    assert lower["stable"].all()
    np.testing.assert_allclose(lower["load_N"] - lower["friction_N"], 220.5, rtol=1e-12)
    counts = lower.groupby("angle_deg").size()
    expected = pd.Series([len(m) for m in strip_sweep.minima], index=SWEEP_DEG)
    assert counts.reindex(SWEEP_DEG).tolist() == expected.tolist()
    at_zero = lower[lower["angle_deg"] == 0.0].sort_values("branch_id")
    assert len(at_zero) == 2
    assert at_zero["energy_J"].iloc[1] == pytest.approx(at_zero["energy_J"].iloc[0], rel=1e-9)

    summary = json.loads((out / "summary.json").read_text())
    assert summary["bistable_ranges"]["lower"] == strip_sweep.bistable_ranges()
    lower_folds = sorted((f for f in summary["folds"] if f["guide"] == "lower"),
                         key=lambda f: f["angle_deg"])
    down, up = lower_folds
    assert (down["moving"], up["moving"]) == ("down", "up")
    assert up["angle_deg"] == pytest.approx(strip_folds[0].angle_deg, abs=1e-4)
    assert down["angle_deg"] == pytest.approx(strip_folds[1].angle_deg, abs=1e-4)
    for fold in lower_folds:
        assert fold["lands_on_branch_id"] is not None and fold["energy_released_J"] > 0


def test_cli_path_writes_snaps(tmp_path, strip_folds):
    # Reference: the strip's folds at +-a_c (library sweep). With 81 points per leg the
    # path points are 1 deg apart, so the snaps are at the first integer angle past each
    # fold: ceil(a_c) on the way out and floor(-a_c) on the way back.
    up, down = strip_folds
    config = tmp_path / "strip.yaml"
    config.write_text(STRIP_TEXT, encoding="utf-8")
    out = tmp_path / "out.parquet"
    result = CliRunner().invoke(main, ["path", "--config", str(config), "--train=-40:40:-40",
                                       "--elev", "30", "--steps", "81", "-o", str(out),
                                       "-j", "1"])
    assert result.exit_code == 0, result.output
    df = pd.read_parquet(out)
    assert len(df) == 161
    assert {"snap", "lower_snap", "upper_snap"} <= set(df.columns)
    snapped = df.loc[df["lower_snap"], "train_deg"].tolist()
    assert snapped == [float(np.ceil(up.angle_deg)), float(np.floor(down.angle_deg))]
    assert df["snap"].sum() == 2 and not df["upper_snap"].any()
    # the count is a count, and each snap names its row (from 1) and its angles in deg:
    # the way out starts at -40 deg (row 1), the way back at 40 deg (row 81)
    out_row = int(np.ceil(up.angle_deg)) + 40 + 1
    back_row = 81 + 40 - int(np.floor(down.angle_deg))
    assert "161 points; 2 snaps:\n" in result.output
    for row, train in ((out_row, np.ceil(up.angle_deg)), (back_row, np.floor(down.angle_deg))):
        assert (f"  lower guide snapped arriving at row {row} (train {train:g} deg, elevation "
                "30 deg): total load (paper) ") in result.output
    # the largest load along the slew, where, and the end
    top = df["total_load_N"].idxmax()
    assert (f"peak total load (paper) along the path: {df['total_load_N'].max():.6f} N at "
            f"row {top + 1} (train {df['train_deg'][top]:g} deg, elevation 30 deg)"
            ) in result.output
    assert "the path ends at row 161 (train -40 deg, elevation 30 deg)" in result.output


def test_train_minus_and_plus_180_give_one_set_of_minima():
    # train -180 and +180 turn the lower guide's end to one pose, so the minima there are
    # one set (issue 27: a new user's mount reported 8 and 9); the shapes must match to the
    # search's own same-minimum tolerance and the energies to round-off
    problem = problems(make_config())["lower"]
    branches = solve_branches(problem, np.arange(-180.0, 181.0, 15.0))
    first, last = branches.minima[0], branches.minima[-1]
    assert len(first) == len(last) >= 2
    for a in first:
        assert any(np.abs(a.joints - b.joints).max() < 1e-6
                   and a.energy_J == pytest.approx(b.energy_J, rel=1e-9) for b in last)
