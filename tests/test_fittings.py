"""What the fittings and the links see (docs/model.md, "The reactions at both fittings" and
"The tightest bend"): the wrench on each fitting, the tightest three-point bend, their
extremes over the reachable branches, and the ``min_bend_radius`` check of ``report --limit``.

References are known without the code under test:

- the start fitting's moment is what joint 1's springs carry, k q = a . M_start (the
  section 4 spring law at the pivot r_0), and its force along B_1's axis is k_d dz_1: a
  check independent of the balance the code applies. Tolerance 1e-9 of the largest spring
  moment: the certificate holds the springs to the wrench to ~1e-14 relative
  (stationarity), and the joints are right to ~1e-12 rad;
- whole-guide balance about any point, with r_0 and r_e from the plain-numpy kinematics
  (feedload.testing), not the stored centres; 1e-9 as above;
- a straight guide whose end sits where the straight guide ends carries nothing; its joints
  are round-off (~1e-13 rad), so its wrench is ~1e-13 of k / l;
- the mirror y -> -y of the example's lower guide (start, end and train axis lie in the
  plane y = 0) maps train +t onto -t: a force is a vector (F_y flips), a moment a
  pseudovector (M_x and M_z flip); two independent Newton solves agree to ~1e-12, 1e-8 of
  the largest value leaves margin;
- three-point circles of points placed on a known circle, and of a kinked polyline, by
  elementary geometry; round-off 1e-12 relative;
- a guide prescribed as a circular arc (equal planar joint bends, as in
  tests/solver/test_physics.py) reports its radius (l + dz) / (2 sin(theta / 2)) to 1e-9
  (the joints are right to ~1e-12 rad), and a limit 1e-6 above or below it flips the
  verdict (1e-6 is far above that round-off and far below any real error);
- the envelope's largest |F|, |M| and tightest bend are recomputed here from the branch
  table's rows of the reachable branches (summary.json ``envelope``), by plain numpy; they
  are the same floats, so 1e-12 relative.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest
from conftest import (
    SMALL_MOUNT_CHANGES,
    config_text,
    invoke,
    make_config,
    no_nan_json,
    one_line_error,
    pose,
)

from feedload import mount
from feedload.config import parse_config
from feedload.fittings import fitting_reactions, tightest_bend
from feedload.io import guide_fields
from feedload.io.sweepdir import read_sweep
from feedload.reading import check_limit
from feedload.solver import equilibrium
from feedload.testing import kinematics
from feedload.workflows.point import solve_guides
from feedload.workflows.sweep import run_sweep

Z_AXIS, X_AXIS = np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0])
#: the mirror y -> -y
MIRROR = np.diag([1.0, -1.0, 1.0])
#: the small mount with both guides checked for bends (limits far from its radii: the
#: upper guide's reachable shapes bend to about 0.17 m, the lower's to about 0.62 m)
BENT_TEXT = config_text({**SMALL_MOUNT_CHANGES, "guides.lower.min_bend_radius": 0.5,
                         "guides.upper.min_bend_radius": 0.2})


def vector(record, key):
    return np.array(record[key], dtype=float)


def joint_one_axes(problem, joints):
    """World axes of joint 1's theta, psi, phi (model section 3) and B_1's axis t_1, by the
    plain-numpy kinematics."""
    frames, _ = kinematics.forward_kinematics(problem, joints)
    theta = joints[0, 0]
    axes = np.stack([frames[0][:, 1],                                     # theta: R_0 e_y
                     frames[0] @ kinematics.rot_y(theta)[:, 0],           # psi: R_0 Ry e_x
                     frames[1][:, 2]])                                    # phi: R_1 e_z
    return axes, frames[1][:, 2]


@pytest.fixture(scope="module")
def small_direction():
    """Both guides of the small mount at train 10, elevation 20 deg, every minimum there."""
    return solve_guides(parse_config(BENT_TEXT), 10.0, 20.0)


# ----------------------------------------------------------------------------- one shape


def test_start_wrench_is_what_joint_one_carries_and_the_guide_balances(small_direction):
    rng = np.random.default_rng(3)
    checked = 0
    for guide in small_direction.values():
        problem = guide.problem
        k_y, k_x, k_z, k_d = problem.stiffness
        for minimum in guide.branches.minima[guide.index]:
            record = guide_fields(minimum)
            start_F = vector(record, "start_reaction_force_N")
            start_M = vector(record, "start_reaction_moment_Nm")
            end_F = vector(record, "reaction_force_N")
            end_M = vector(record, "reaction_moment_Nm")
            q = minimum.joints
            axes, t_1 = joint_one_axes(problem, q)
            springs = np.array([k_y * q[0, 0], k_x * q[0, 1], k_z * q[0, 2]])
            scale = max(np.abs(springs).max(), 1e-3)
            # the start moment, projected on joint 1's axes, is what its springs carry
            np.testing.assert_allclose(axes @ start_M, springs, rtol=0, atol=1e-9 * scale)
            # and the start force along t_1 stretches joint 1's axial spring
            assert start_F @ t_1 == pytest.approx(k_d * q[0, 3],
                                                  abs=1e-9 * max(1.0, abs(k_d * q[0, 3])))
            # whole-guide balance: the fittings' wrenches on the guide are the negatives of
            # these; their forces and their moments about any point p sum to zero
            _, centres = kinematics.forward_kinematics(problem, q)
            r_0, r_e = centres[0], centres[-1]
            size = max(np.abs(end_F).max(), np.abs(end_M).max())
            np.testing.assert_allclose(start_F + end_F, 0.0, rtol=0, atol=1e-12 * size)
            for p in [r_0, r_e, np.zeros(3), *rng.normal(0.0, 2.0, (3, 3))]:
                total = (start_M + np.cross(r_0 - p, start_F)
                         + end_M + np.cross(r_e - p, end_F))
                np.testing.assert_allclose(total, 0.0, rtol=0,
                                           atol=1e-9 * size * (1 + np.linalg.norm(p)))
            checked += 1
    assert checked >= 4  # several minima of each guide, every branch


def test_point_json_carries_both_fittings_and_the_bend(tmp_path):
    path = tmp_path / "bent.yaml"
    path.write_text(BENT_TEXT, encoding="utf-8")
    result = invoke("point", path, "--train", "10", "--elev", "20", "--json", "--quiet")
    assert result.exit_code == 0, result.output
    document = no_nan_json(result.stdout)
    for name, limit in (("lower", 0.5), ("upper", 0.2)):
        record = document[name]
        for key in ("start_reaction_force_N", "start_reaction_moment_Nm",
                    "reaction_force_N", "reaction_moment_Nm"):
            assert len(record[key]) == 3
        # an interior piece: the middle of a three-point circle
        assert 1 <= record["min_bend_piece"] <= (12 if name == "upper" else 25) - 2
        assert record["min_bend_radius_limit_m"] == limit
        assert record["bend_too_tight"] == (record["reachable_min_bend_radius_m"] < limit)
        # the lowest minimum is reachable here, so the reachable tightest is no wider
        assert record["branches"][0]["reachable"]
        assert record["reachable_min_bend_radius_m"] <= record["min_bend_radius_m"]
    # the upper guide's reachable shape bends to ~0.17 m, under its 0.2 m limit
    assert document["upper"]["bend_too_tight"] is True
    assert document["lower"]["bend_too_tight"] is False
    assert "BENDS TIGHTER than min_bend_radius 0.2 m" in invoke(
        "point", path, "--train", "10", "--elev", "20", "--quiet").output


def test_straight_unloaded_guide_has_no_reactions():
    n, piece = 25, 0.08
    config = make_config({"guides.lower.start": pose([0, 0, 0], Z_AXIS, X_AXIS),
                          "guides.lower.end": pose([0, 0, (n - 1) * piece], Z_AXIS, X_AXIS),
                          "grid.train": {"start": 0.0, "stop": 0.0, "step": 1.0}})
    problem = mount.problems(config)["lower"]
    (solution,) = equilibrium.solve_guide(problem, [0.0], search_range_deg=(0.0, 0.0))
    assert solution.success, solution.message
    record = guide_fields(solution)
    # reference: E = 0 only for the straight shape, which meets this end pose with no load;
    # round-off joints (~1e-13 rad) leave ~1e-13 k / l of wrench, k / l ~ 1e3 N
    for key in ("start_reaction_force_N", "start_reaction_moment_Nm",
                "reaction_force_N", "reaction_moment_Nm"):
        np.testing.assert_allclose(vector(record, key), 0.0, rtol=0, atol=1e-8)
    # and no bend: exactly collinear centres have no circle; round-off ones a huge one
    assert record["min_bend_radius_m"] is None or record["min_bend_radius_m"] > 1e6


def test_mirror_images_have_mirrored_reactions():
    config = make_config(SMALL_MOUNT_CHANGES)
    problem = mount.problems(config)["lower"]
    # precondition: start, end and train axis are symmetric about y = 0
    assert problem.start_r[1] == problem.end_r[1] == 0.0
    np.testing.assert_array_equal(problem.axis_direction, Z_AXIS)
    angles = [-20.0, -10.0, 10.0, 20.0]
    found = equilibrium.solve_branches(problem, angles, search_range_deg=(-20.0, 20.0))
    records = {a: guide_fields(s) for a, s in zip(angles, found.solutions)}
    for t in (10.0, 20.0):
        plus, minus = records[t], records[-t]
        assert plus["energy_gap_J"] > 1e-6  # the lowest minimum is not one of a tie
        for key, kind in (("reaction_force_N", 1.0), ("start_reaction_force_N", 1.0),
                          ("reaction_moment_Nm", -1.0), ("start_reaction_moment_Nm", -1.0)):
            mirrored = kind * MIRROR @ vector(plus, key)
            scale = np.abs(vector(plus, key)).max()
            np.testing.assert_allclose(vector(minus, key), mirrored, rtol=0, atol=1e-8 * scale)


def test_three_point_radius_of_known_circles():
    rng = np.random.default_rng(11)
    radius = 0.37
    # points on a circle of radius R in a tilted plane, unevenly spaced
    phi = np.sort(rng.uniform(0.0, 1.5 * math.pi, 9))
    u, v = np.linalg.qr(rng.normal(size=(3, 2)))[0].T
    centre = np.array([0.4, -1.0, 2.0])
    points = centre + radius * (np.cos(phi)[:, None] * u + np.sin(phi)[:, None] * v)
    found, piece = tightest_bend(points)
    assert found == pytest.approx(radius, rel=1e-12)
    assert 1 <= piece <= 7
    # a straight line with its middle point lifted by h: the circle through (-d, 0),
    # (0, h), (d, 0) has R = (d^2 + h^2) / (2 h), tighter than its neighbours' circles
    d, h = 0.08, 0.005
    line = np.array([[x * d, 0.0, 0.0] for x in range(-3, 4)])
    line[3, 1] = h
    found, piece = tightest_bend(line)
    assert piece == 3
    assert found == pytest.approx((d * d + h * h) / (2 * h), rel=1e-12)
    # a batch keeps its leading shape
    radii, pieces = tightest_bend(np.stack([points[:7], line]))
    assert radii.shape == pieces.shape == (2,)
    # collinear: no circle
    assert np.isinf(tightest_bend(np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0.0]]))[0])


def test_fitting_reactions_move_the_moment_to_the_start():
    # a pure force F e_x on the end fitting of a guide whose end is 1 m above its start:
    # the start carries the force back and the moment of that force about itself
    F, M = np.array([2.0, 0.0, 0.0]), np.zeros(3)
    start_F, start_M, end_F, end_M = fitting_reactions(np.concatenate([F, M]), np.zeros(3),
                                                       [0.0, 0.0, 1.0])
    np.testing.assert_array_equal(end_F, -F)
    np.testing.assert_array_equal(start_F, F)
    # the guide pushes the end fitting along -x at 1 m height; the start fitting must be
    # twisted the other way: - (r_e - r_0) x F_end = - (e_z x -2 e_x) = 2 e_y
    np.testing.assert_allclose(start_M, [0.0, 2.0, 0.0])


# ----------------------------------------------------------------------------- a sweep


@pytest.fixture(scope="module")
def bent_sweep():
    """The small mount swept with both bend limits (a result, no files)."""
    return run_sweep(parse_config(BENT_TEXT), workers=1, with_attitudes=False)


def test_envelope_of_reactions_is_the_max_over_the_reachable_rows(bent_sweep):
    summary, table = bent_sweep.summary, bent_sweep.branches
    for name in ("lower", "upper"):
        reachable = summary["envelope"]["guides"][name]["reachable_branches"]
        rows = table[(table["guide"] == name) & table["branch_id"].isin(reachable)]
        assert len(rows) > 0
        record = summary["fitting_reactions"][name]
        assert record["over"].startswith("every minimum of the branches reachable")
        for fitting, prefix in (("start", "start_"), ("end", "")):
            for what, unit in (("force", "N"), ("moment", "Nm")):
                columns = [f"{prefix}reaction_{what}_{a}_{unit}" for a in "xyz"]
                size = np.linalg.norm(rows[columns].to_numpy(dtype=float), axis=1)
                top = record[fitting][f"max_{what}_{unit}"]
                assert top == pytest.approx(size.max(), rel=1e-12)
                # the named angle and branch hold that largest value
                at = rows[(rows["angle_deg"] == record[fitting][f"max_{what}_at_angle_deg"])
                          & (rows["branch_id"] == record[fitting][f"max_{what}_branch"])]
                there = np.linalg.norm(at[columns].to_numpy(dtype=float), axis=1)
                assert there.max() == pytest.approx(top, rel=1e-12)
        # the same rows give the tightest bend
        bend = summary["bend_radius"][name]
        assert bend["min_radius_m"] == pytest.approx(rows["min_bend_radius_m"].min(),
                                                     rel=1e-12)
    # the force at the two fittings is the same size (whole-guide balance)
    for name in ("lower", "upper"):
        fittings = summary["fitting_reactions"][name]
        assert fittings["start"]["max_force_N"] == pytest.approx(
            fittings["end"]["max_force_N"], rel=1e-12)


def test_bend_check_flags_every_reachable_branch(bent_sweep):
    upper, loadmap = bent_sweep.guides["upper"], bent_sweep.loadmap
    table = bent_sweep.branches
    reachable = bent_sweep.summary["envelope"]["guides"]["upper"]["reachable_branches"]
    # per angle: the smallest radius over the reachable rows, recomputed from the table
    for _, row in upper.iterrows():
        rows = table[(table["guide"] == "upper") & (table["angle_deg"] == row["angle_deg"])
                     & table["branch_id"].isin(reachable)]
        smallest = rows["min_bend_radius_m"].min()
        assert row["reachable_min_bend_radius_m"] == pytest.approx(smallest, rel=1e-12)
        assert bool(row["bend_too_tight"]) == (smallest < 0.2)
        assert row["reachable_min_bend_radius_m"] <= row["min_bend_radius_m"]
    bends = bent_sweep.summary["bend_radius"]
    assert bends["upper"]["angles_below_limit"] == int(upper["bend_too_tight"].sum())
    # a cell is flagged where either guide is, and the lower guide never is here
    assert not bent_sweep.guides["lower"]["bend_too_tight"].any()
    flagged = loadmap["elevation_deg"].isin(upper.loc[upper["bend_too_tight"].astype(bool),
                                                      "angle_deg"])
    assert (loadmap["bend_too_tight"].astype(bool) == flagged).all()
    assert bends["cells_below_limit"] == int(flagged.sum()) > 0


def test_a_sweep_without_limits_checks_no_bend():
    result = run_sweep(make_config(SMALL_MOUNT_CHANGES), workers=1, with_attitudes=False)
    assert result.loadmap["bend_too_tight"].isna().all()
    assert result.summary["bend_radius"]["cells_below_limit"] is None
    assert result.summary["bend_radius"]["upper"]["min_radius_m"] > 0


# ----------------------------------------------------------------------------- the arc


N_ARC, L_ARC, ALPHA_DEG = 12, 0.08, 60.0


def arc_text(limit):
    """The example with an upper guide prescribed as a circular arc at elevation 0 (equal
    joint bends theta about y, 60 deg in all) and a single-cell grid, upper
    ``min_bend_radius`` = ``limit``."""
    start = pose([0.10, 0.0, 1.80], Z_AXIS, X_AXIS)
    placeholder = mount.problems(make_config({"guides.upper.start": start}))["upper"]
    joints = np.zeros((N_ARC - 1, 4))
    joints[:, 0] = math.radians(ALPHA_DEG) / (N_ARC - 1)
    frames, centres = kinematics.forward_kinematics(placeholder, joints)
    return config_text({"guides.upper.start": start,
                        "guides.upper.end": pose(centres[-1], frames[-1][:, 2],
                                                 frames[-1][:, 0]),
                        "guides.upper.min_bend_radius": float(limit),
                        "grid.train": {"start": 0.0, "stop": 0.0, "step": 1.0},
                        "grid.elevation": {"start": 0.0, "stop": 0.0, "step": 1.0}})


#: reference: chords of length l (no axial force on a pure-moment arc, so dz = 0 to
#: ~1e-14 m) turning by theta each lie on a circle of radius l / (2 sin(theta / 2))
ARC_RADIUS = L_ARC / (2.0 * math.sin(math.radians(ALPHA_DEG) / (N_ARC - 1) / 2.0))


@pytest.mark.parametrize("factor, verdict", [(1 + 1e-6, "FAIL"), (1 - 1e-6, "PASS")])
def test_a_circular_arc_reports_its_radius_and_a_limit_beside_it_flips_the_verdict(
        tmp_path, factor, verdict):
    path = tmp_path / "arc.yaml"
    path.write_text(arc_text(factor * ARC_RADIUS), encoding="utf-8")
    out = tmp_path / "out"
    result = invoke("sweep", path, "-o", out, "--quiet", "--jobs", "1")
    assert result.exit_code == 0, result.output
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    upper = pd.read_parquet(out / "upper.parquet")
    assert upper["min_bend_radius_m"].iloc[0] == pytest.approx(ARC_RADIUS, rel=1e-9)
    assert 1 <= upper["min_bend_piece"].iloc[0] <= N_ARC - 2
    assert summary["bend_radius"]["upper"]["min_radius_m"] == pytest.approx(ARC_RADIUS,
                                                                           rel=1e-9)
    check = check_limit(read_sweep(out), 1e6)   # a load limit nothing reaches
    assert check.verdict == verdict
    assert check.bend_cells == (1 if verdict == "FAIL" else 0)
    if verdict == "FAIL":
        row = check.bends.iloc[0]
        assert (row["train_deg"], row["elevation_deg"], row["guide"]) == (0.0, 0.0, "upper")
        assert row["radius_m"] == pytest.approx(ARC_RADIUS, rel=1e-9)
        assert "bends tighter than its min_bend_radius" in check.text()
    else:
        assert "no reachable guide shape bends tighter" in check.text()
    # report --limit prints the verdict and exits 1 unless it is PASS
    report = invoke("report", out, "--limit", "1e6", "--quiet")
    assert report.exit_code == (1 if verdict == "FAIL" else 0), report.output
    assert any(line.startswith(f"{verdict}: ") for line in report.output.splitlines())
    if verdict == "FAIL":
        assert "upper guide bends to" in report.output
    html = (out / "report.html").read_text(encoding="utf-8")
    assert "Fittings and bends" in html


def test_min_bend_radius_must_be_positive(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text(config_text({"guides.upper.min_bend_radius": 0.0}), encoding="utf-8")
    one_line_error(invoke("validate", path), "guides.upper.min_bend_radius",
                   "must be a radius > 0 [m]", "got 0")
