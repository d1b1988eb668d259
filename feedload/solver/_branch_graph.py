"""The minima per grid point and the continuation links between them: a union-find whose
components are the branches (docs/solver.md, "Branches, folds and snaps").
"""

from __future__ import annotations

import math

import numpy as np

from feedload.solver import kernels
from feedload.solver.records import SAME_MINIMUM_TOL, Minimum


class BranchGraph:
    """Distinct minima per grid point and the continuation links between them.

    ``stiffness_sum``: the sum of every coordinate's stiffness, K. Two shapes within
    SAME_MINIMUM_TOL of each other have energies within 0.5 tol (S_a + S_b), S = sum k |q|
    <= sqrt(2 K E) (Cauchy-Schwarz): minima whose energies differ by more are told apart
    without comparing their joints.
    """

    def __init__(self, size, stiffness_sum):
        self.minima = [[] for _ in range(size)]   # Minimum per grid point
        self.energies = [[] for _ in range(size)]  # (E, sqrt(E)) of each, for the energy test
        self.parent = {}
        self.slack = 0.5 * SAME_MINIMUM_TOL * float(np.sqrt(2.0 * stiffness_sum))

    def node(self, index, minimum: Minimum):
        """The node (grid index, number) of ``minimum``, added when it is new there."""
        energy = minimum.energy_J
        root = math.sqrt(max(energy, 0.0))
        slack, joints = self.slack, minimum.joints
        minima = self.minima[index]
        for k, (other_energy, other_root) in enumerate(self.energies[index]):
            # energies too far apart for the joints to be within the tolerance (the 1e-12
            # relative is the energies' own round-off)
            if abs(energy - other_energy) > slack * (root + other_root) \
                    + 1e-12 * (abs(energy) + abs(other_energy)):
                continue
            if kernels.same_shape(joints, minima[k].joints, SAME_MINIMUM_TOL):
                return (index, k)
        self.energies[index].append((energy, root))
        minima.append(minimum)
        key = (index, len(minima) - 1)
        self.parent[key] = key
        return key

    def find(self, key):
        while self.parent[key] != key:
            self.parent[key] = self.parent[self.parent[key]]
            key = self.parent[key]
        return key

    def link(self, a, b):
        ra, rb = self.find(a), self.find(b)
        if ra != rb:
            self.parent[max(ra, rb)] = min(ra, rb)

    def branch_ids(self):
        """Branch id per node: components ordered by first grid index, then energy."""
        roots, first = {}, {}
        parent = self.parent
        for key in sorted(parent):
            # a node's parent never comes after it (link hangs the later root under the
            # earlier one), so in key order the parent's root is already known
            up = parent[key]
            root = roots[key] = key if up == key else roots[up]
            if root not in first:
                first[root] = (key[0], self.minima[key[0]][key[1]].energy_J)
        number = {root: i for i, root in enumerate(sorted(first, key=first.get))}
        return {key: number[roots[key]] for key in self.parent}
