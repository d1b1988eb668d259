"""The multi-start at the anchors, direct and on coarse twins (docs/solver.md, "Search",
item 1: "Multi-start at anchors").

:func:`wrench_seeds` gives the deterministic start wrenches, :func:`anchor_angles` the
anchor lattice, :func:`anchor_search` the distinct minima Newton reaches from all starts at
one angle, :func:`anchor_minima` its union with the coarse twins' minima carried to the
real piece count, and the stage :func:`multi_start` runs it at every anchor.
"""

from __future__ import annotations

import numpy as np

from feedload.solver import kernels, resolution
from feedload.solver._parallel import run_tasks
from feedload.solver.certify import batch_certificates, certified_minimum
from feedload.solver.problem import GuideProblem
from feedload.solver.records import SAME_MINIMUM_TOL, Minimum, Search, SearchHit

SEED = 20261213


def wrench_seeds(problem: GuideProblem, count: int) -> np.ndarray:
    """Deterministic start wrenches (count, 6), force [N] then moment [N m].

    Two families of scales, alternating, each spread over a factor of 3 either way:
    from the guide's bending rigidity EI = k l and length L (moments ~ 4 EI / L, forces ~
    20 EI / L^2, the order of the clamped buckling load; these stay put as the pieces are
    refined), and from the joints (moments that bend each joint by 0.1 rad, forces that
    give that moment over half the length). A heavy guide draws every third start from its
    weight instead. The first start is the zero wrench; row i is the same for any
    ``count``.
    """
    rng = np.random.default_rng(SEED)
    k_mean = float(np.mean(problem.stiffness[:3]))
    rigidity = k_mean * problem.piece_length
    scales = np.array([
        [20.0 * rigidity / problem.length**2, 4.0 * rigidity / problem.length],
        [0.2 * k_mean / problem.length, 0.1 * k_mean],
    ])
    rows = np.arange(count)
    family = scales[rows % 2]                                     # (count, 2)
    spread = np.array([1.0, 3.0, 1.0 / 3.0])[(rows // 2) % 3][:, None]
    draws = rng.normal(0.0, 1.0, (count, 6))
    seeds = draws * np.repeat(family, 3, axis=1) * spread
    if problem.is_heavy:
        # every third start from the weights' scale, about the end fitting carrying half
        # the weight: where a guide that weight dominates hangs
        weight = problem.weights.sum(axis=0)
        size = float(np.linalg.norm(weight))
        heavy = rows % 3 == 2
        seeds[heavy] = draws[heavy] * np.repeat([[0.2 * size, 0.02 * size * problem.length]],
                                                 3, axis=1) * spread[heavy]
        seeds[heavy, :3] -= 0.5 * weight
    seeds[:1] = 0.0
    return seeds


#: reflection of a wrench (force, moment) through the ship's xz-plane (y -> -y); the
#: moment is an axial vector
MIRROR_WRENCH = np.array([1.0, -1.0, 1.0, -1.0, 1.0, -1.0])


def mirrored_seeds(problem: GuideProblem, count: int) -> np.ndarray:
    """``count`` start wrenches closed under the reflection y -> -y: the first half of
    :func:`wrench_seeds` and their mirror images. Mounts are often symmetric about the
    ship's xz-plane (the example is); Newton from mirrored starts then finds the mirror
    image of every branch at the mirrored angle, so branches and folds pair up."""
    half = wrench_seeds(problem, (count + 1) // 2)
    return np.concatenate([half, half[1:] * MIRROR_WRENCH])[:count]


def anchor_angles(angles_deg, spacing_deg):
    """Anchor lattice [deg]: multiples of ``spacing_deg`` covering the range, plus both ends.

    The lattice reaches one multiple beyond each end, so that even a single angle is
    approached by continuation from both sides.
    """
    lo, hi = float(np.min(angles_deg)), float(np.max(angles_deg))
    first = np.floor(lo / spacing_deg - 1e-9)   # strictly below lo, even when lo is on it
    lattice = spacing_deg * np.arange(first, np.ceil(hi / spacing_deg + 1e-9) + 1)
    return np.unique(np.round(np.concatenate([[lo, hi], lattice]), 10))


def anchor_search(problem, angle, seeds, max_iterations) -> list[SearchHit]:
    """Distinct stable minima at one angle from all ``seeds``.

    Returns a SearchHit per minimum, lowest energy first, with how many of the starts
    converged to it (``direct_starts``; ``coarse_starts`` 0).
    """
    targets = problem.targets([angle])
    count = seeds.shape[0]
    lam = np.empty_like(seeds)
    q = np.empty((count, problem.n_joints, 4))
    status = np.empty(count, dtype=np.int64)
    iterations = np.empty(count, dtype=np.int64)
    index = np.zeros(count, dtype=np.int64)
    kernels.newton_batch(problem.arrays, seeds, index, targets, max_iterations, lam, q,
                         status, iterations)
    # certify each distinct equilibrium once: many starts reach the same one
    unique, hits = [], []
    for b in np.flatnonzero(status == kernels.CONVERGED):
        for k, u in enumerate(unique):
            if kernels.same_shape(q[b], q[u], SAME_MINIMUM_TOL):
                hits[k] += 1
                break
        else:
            unique.append(b)
            hits.append(1)
    unique = np.array(unique, dtype=np.int64)
    certificates, _, _ = batch_certificates(problem, q[unique], lam[unique], index[unique],
                                            targets)
    found = [SearchHit(minimum=Minimum(cert.energy_J, lam[b].copy(), q[b].copy(),
                                       int(iterations[b])),
                       direct_starts=hits[k], coarse_starts=0)
             for k, (b, cert) in enumerate(zip(unique, certificates)) if cert.is_minimum]
    found.sort(key=lambda hit: hit.minimum.energy_J)
    return found


def anchor_minima(problem, angle, seeds, options) -> list[SearchHit]:
    """Union of the direct multi-start and the coarse-twin searches at one anchor.

    Returns a SearchHit per distinct minimum, lowest energy first: how many direct starts
    reached it and how many coarse-twin starts reached a twin minimum that continuation in
    resolution carried to it.
    """
    found = anchor_search(problem, angle, seeds, options.anchor_iterations)
    minima = [hit.minimum for hit in found]
    direct = [hit.direct_starts for hit in found]
    coarse = [0] * len(found)

    def known(q, hits):
        for k, minimum in enumerate(minima):
            if kernels.same_shape(q, minimum.joints, SAME_MINIMUM_TOL):
                coarse[k] += hits
                return True
        return False

    for n_joints in resolution.twin_joint_counts(problem, options):
        twin = resolution.coarse_twin(problem, n_joints)
        for twin_hit in anchor_search(twin, angle, mirrored_seeds(twin, options.coarse_seeds),
                                      options.anchor_iterations):
            carried = resolution.carry(problem, n_joints, angle, twin_hit.minimum.wrench,
                                       options)
            if carried is None:
                continue
            if known(carried.joints, twin_hit.direct_starts):
                continue  # certified once: many twin minima carry onto the same one
            minimum = certified_minimum(problem, angle, carried.wrench, carried.joints,
                                        carried.iterations)
            if minimum is not None:
                minima.append(minimum)
                direct.append(0)
                coarse.append(twin_hit.direct_starts)
    if problem.is_heavy:
        for minimum in weighted_minima(problem, angle, seeds, options):
            for k, known_minimum in enumerate(minima):
                if kernels.same_shape(minimum.joints, known_minimum.joints, SAME_MINIMUM_TOL):
                    direct[k] += 1
                    break
            else:
                minima.append(minimum)
                direct.append(1)
                coarse.append(0)
    hits = [SearchHit(minimum=minimum, direct_starts=d, coarse_starts=c)
            for minimum, d, c in zip(minima, direct, coarse)]
    hits.sort(key=lambda hit: hit.minimum.energy_J)
    return hits


def weighted_minima(problem, angle, seeds, options) -> list[Minimum]:
    """Minima of a heavy guide at one angle reached by letting each minimum of the same
    guide without weight sag under the weights (:func:`feedload.solver.sagging.sag`:
    continuation in the weight, the descent where that folds), certified.

    Where weight dominates, the shooting's basin of the hanging shape is far smaller than
    the spread of any start wrench (its sensitivity grows like exp(L sqrt(T / EI))), so the
    massless minima, each carried along as the weight grows, are the starts. Only when
    every one of them folds on the way does the descent (O(n^3) a step) take their last
    shapes down under the full weight.
    """
    from feedload.solver.sagging import descended, sag

    out, stalled = [], []

    def add(minimum):
        if minimum is not None and not any(
                kernels.same_shape(minimum.joints, m.joints, SAME_MINIMUM_TOL) for m in out):
            out.append(minimum)

    for hit in anchor_search(problem.without_weight(), angle, seeds, options.anchor_iterations):
        minimum, last = sag(problem, angle, hit.minimum.wrench, hit.minimum.joints, options,
                            descend=False)
        add(minimum)
        if minimum is None:
            stalled.append(last)
    if not out:
        for last in stalled:
            add(descended(problem, angle, last, options))
    return out


def multi_start(search: Search, anchor_index) -> list[list[SearchHit]]:
    """Stage 1: the multi-start search (direct and coarse twins) at every anchor, one work
    item per anchor. Returns the SearchHits per anchor, lowest energy first.

    The end turns about the guide's axis, so anchors a whole turn apart (a range of 360 deg
    and more: -180 and 180, -210 and 150) have one end pose and one set of minima: the
    search runs at the first of them, and the others re-converge its minima at their own
    angle (:func:`turned_hits`).
    """
    grid, options, problem = search.grid, search.options, search.problem
    start_wrenches = wrench_seeds(problem, options.seeds)
    turn = np.round(np.mod(np.round(np.degrees(grid[anchor_index]), 6), 360.0), 6)
    first = {}
    for position, attitude in enumerate(turn):
        first.setdefault(attitude, position)
    searched = sorted(first.values())
    found = dict(zip(searched, run_tasks(
        [(lambda a=anchor_index[p]: anchor_minima(problem, grid[a], start_wrenches, options))
         for p in searched], search.workers, search.reporter("multi-start"))))
    out = []
    for position, a in enumerate(anchor_index):
        source = first[turn[position]]
        hits = found[source] if source == position else turned_hits(
            problem, grid[a], found[source], options)
        if hits is None:  # a minimum did not re-converge there: search this anchor too
            hits = anchor_minima(problem, grid[a], start_wrenches, options)
        out.append(hits)
    return out


def turned_hits(problem, angle, hits, options) -> list[SearchHit] | None:
    """The SearchHits of an anchor a whole turn from ``angle`` [rad], re-converged at
    ``angle`` by Newton from each minimum's wrench (the end pose is the same to
    round-off), with the same start counts; None when one does not re-converge to a
    certified minimum of the same shape."""
    target_R, target_r = problem.targets([angle])
    moved = []
    for hit in hits:
        status, _, lam, q = kernels.newton(problem.arrays, problem.n_joints, hit.minimum.wrench,
                                           kernels.Target(target_R[0], target_r[0]),
                                           options.anchor_iterations)
        minimum = None if status != kernels.CONVERGED else certified_minimum(
            problem, angle, lam, q, hit.minimum.iterations)
        if minimum is None or not kernels.same_shape(q, hit.minimum.joints,
                                                     SAME_MINIMUM_TOL):
            return None
        moved.append(hit._replace(minimum=minimum))
    return moved
