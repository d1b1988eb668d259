"""A fold only releases energy: the landing holds the end pose at the landing angle and no
more energy than the fold shape had; a walk that stalls without a snap says so.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import SWEEP_DEG, strip_guide

from feedload.config import example_config_path, parse_config
from feedload.mount import problems, search_range
from feedload.solver import FOLD_RESOLUTION_DEG, kernels, solve_branches

EXAMPLE = parse_config(example_config_path().read_text())


def _fold_mounts():
    strip = strip_guide()
    example = problems(EXAMPLE)
    return {
        "strip": (strip, SWEEP_DEG, None),
        # the case: the upper guide from 80 to 120 deg, searched from -10 deg
        "example-upper": (example["upper"], np.arange(80.0, 121.0, 10.0),
                          search_range(EXAMPLE, "upper")),
        "example-lower": (example["lower"], np.arange(-180.0, 181.0, 10.0), None),
    }


@pytest.mark.parametrize("mount", ["strip", "example-upper", "example-lower"])
def test_every_fold_releases_energy_at_one_angle(mount):
    # Reference: a snap is a descent in energy with the end held still, so the minimum
    # landed on holds no more energy than the fold shape had at that same angle. The
    # landing must hold the end pose at the landing angle (fold + FOLD_RESOLUTION_DEG in
    # the direction of motion) to 1e-9 m / rad (the model's (docs/model.md section 4) definition of a solution) and be
    # a minimum; its energy is recomputed here from its joints, 1/2 sum k q^2, to 1e-12
    # relative (round-off of a sum of ~100 terms). A walk that stalls without a snap is no
    # fold: it must say so and claim no landing and no release.
    problem, angles, searched = _fold_mounts()[mount]
    found = solve_branches(problem, angles, search_range_deg=searched, workers=2)
    real = [fold for fold in found.folds if not fold.stalled]
    if mount != "example-upper":
        assert real, "these mounts have folds (test_branches)"
    for fold in found.folds:
        if fold.stalled:
            assert fold.joints_after is None and fold.lands_on_branch_id is None
            assert "not a fold" in fold.message
            continue
        assert fold.joints_after is not None, fold.message
        landing = np.radians(fold.angle_deg + fold.direction * FOLD_RESOLUTION_DEG)
        target_R, target_r = problem.targets([landing])
        row = np.empty(kernels.CERT_SIZE)
        # the end-pose errors depend on the joints only (the wrench enters stationarity)
        kernels.certify_one(problem.arrays, fold.joints_after, np.zeros(6),
                            kernels.Target(target_R[0], target_r[0]), row)
        cert = kernels.Certificate.from_row(row)
        assert cert.holds_pose(1e-9), (fold, cert)
        energy = 0.5 * float(np.sum(problem.stiffness * fold.joints_after**2))
        assert fold.energy_after_J == pytest.approx(energy, rel=1e-12)
        assert fold.energy_after_J <= fold.energy_before_J, fold
        assert fold.energy_released_J >= 0.0
