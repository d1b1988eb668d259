"""The certificate of every minimum found, and the lowest per requested angle (docs/solver.md,
"The certificate").

:func:`batch_certificates` and :func:`certificate_at` assemble the kernels' certificate
(:class:`feedload.solver.kernels.Certificate`) for a batch or one equilibrium,
:func:`certified_minimum` accepts an equilibrium as a :class:`Minimum` by its rule (stable,
dual-feasible, holding the pose), and the stage :func:`requested_solutions` makes the
:class:`GuideSolution` of every minimum at every requested angle, its search support, and
the lowest per angle.
"""

from __future__ import annotations

import numpy as np

from feedload.solver import kernels, pieces, resolution
from feedload.solver._parallel import run_tasks
from feedload.solver.problem import UNLIMITED_SLIDE_FRACTION, active_limits, no_minimum_message
from feedload.solver.records import CERTIFIED_POSE_TOL, Minimum, Search
from feedload.solver.results import GuideSolution


def batch_certificates(problem, q, lam, index, targets):
    """A Certificate per equilibrium of (B, n-1, 4), (B, 6) whose targets are the
    ``index``-th poses of ``targets`` (a batch :class:`feedload.solver.kernels.Target`), and
    the piece frames (B, n, 3, 3) and centres (B, n, 3) [m] computed on the way."""
    rows = np.empty((index.size, kernels.CERT_SIZE))
    frames = np.empty((index.size, problem.n_pieces, 3, 3))
    centres = np.empty((index.size, problem.n_pieces, 3))
    kernels.certify_batch(problem.arrays, q, lam, index, targets, rows, frames, centres)
    return kernels.Certificate.from_rows(rows), frames, centres


def certificate_at(problem, angle, lam, q):
    """The full certificate of one equilibrium at ``angle`` [rad] (a batch of one: a
    process then loads one certificate kernel, not two)."""
    one = np.ascontiguousarray  # the layout the kernel is compiled for
    certificates, _, _ = batch_certificates(
        problem, one(q, dtype=float)[None], one(lam, dtype=float)[None],
        np.zeros(1, dtype=np.int64), problem.targets([angle]))
    return certificates[0]


def certified_minimum(problem, angle, lam, q, iterations) -> Minimum | None:
    """The Minimum when (lam, q) is a certified minimum at ``angle``, else None."""
    cert = certificate_at(problem, angle, lam, q)
    if cert.is_minimum and cert.holds_pose(CERTIFIED_POSE_TOL):
        return Minimum(cert.energy_J, lam, q, int(iterations))
    return None


#: a lowest minimum reached by fewer independent starts than this (direct and coarse-twin
#: starts together) is reported as weakly supported (search_weak). That only one of the two
#: searches reached it is reported apart (search_agree): on a finely divided guide the
#: direct search is expected to miss branches that the coarse twins reach many times over.
WEAK_SUPPORT = 3


def _set_support(solution, counts, coarse_searched):
    """Fill in how well the search supports ``solution`` (see :data:`WEAK_SUPPORT`)."""
    direct, coarse = counts
    solution.search_support = int(direct + coarse)
    solution.search_agree = bool(direct > 0 and coarse > 0) if coarse_searched else None
    solution.search_weak = bool(solution.search_support < WEAK_SUPPORT)


def requested_solutions(search: Search, lookup, branch_of, support, refused, stop_messages):
    """Stage 4: the full certificate of every minimum at every requested angle (in
    ``certificate_chunks`` work items), its search support, and the lowest per angle.

    Returns (the lowest GuideSolution per requested angle, all minima per angle).
    """
    problem, nodes, requested = search.problem, search.nodes, search.requested
    branch_support = {}
    for key, (direct, coarse) in support.items():
        old_direct, old_coarse = branch_support.get(branch_of[key], (0, 0))
        branch_support[branch_of[key]] = (old_direct + direct, old_coarse + coarse)
    coarse_searched = bool(resolution.twin_joint_counts(problem, search.options))
    keyed = []
    for angle in requested:
        index = lookup[angle]
        energies = [energy for energy, _ in nodes.energies[index]]  # the minima's energy_J
        keyed.append([(index, k) for k in sorted(range(len(energies)),
                                                 key=energies.__getitem__)])
    chunks = np.array_split(np.arange(len(requested)),
                            max(1, min(len(requested), search.options.certificate_chunks)))
    certified = {}
    for chunk, result in zip(chunks, run_tasks([
            (lambda c=c: _chunk_solutions(problem, requested, c, keyed, nodes, branch_of))
            for c in chunks], search.workers, search.reporter("certificates"))):
        certified.update(zip(chunk, result))
    solutions, all_minima = [], []
    for position, angle in enumerate(requested):
        minima = _tie_break(problem, [m for m in certified[position] if m.success])
        _summarise_minima(minima)
        for m in minima:
            _set_support(m, branch_support.get(m.branch_id, (0, 0)), coarse_searched)
        all_minima.append(minima)
        if angle in refused:
            minima = []
            all_minima[-1] = minima
        solutions.append(minima[0] if minima else GuideSolution(
            angle_deg=float(angle), success=False,
            message=refused.get(angle) or no_minimum_message(
                problem, search.options.seeds, angle, stop_messages.get(angle))))
    return solutions, all_minima


def _chunk_solutions(problem, requested, chunk, keyed, nodes, branch_of):
    """The GuideSolutions of the minima ``keyed[a]`` at the requested angles ``a`` of
    ``chunk``: their certificates in one batch."""
    items = [(position, i, k) for position, a in enumerate(chunk) for i, k in keyed[a]]
    out = [[] for _ in chunk]
    if not items:
        return out
    targets = problem.targets(np.radians(requested[chunk]))
    minima = [nodes.minima[i][k] for _, i, k in items]
    joints = np.array([m.joints for m in minima])
    certificates, frames, centres = batch_certificates(
        problem, joints, np.array([m.wrench for m in minima]),
        np.array([position for position, _, _ in items]), targets)
    # an unlimited slide: pieces that stretch or shrink by more than 5 % are not guides
    unlimited = not np.isfinite(problem.upper[3]) or not np.isfinite(problem.lower[3])
    slides = (np.abs(joints[:, :, 3]).max(axis=1) if unlimited else np.zeros(len(items)))
    angles = requested[chunk].tolist()
    for (position, i, k), minimum, certificate, slide, f, c in zip(
            items, minima, certificates, slides.tolist(), frames, centres):
        solution = _solution_of(problem, angles[position], minimum, branch_of[(i, k)],
                                certificate, slide)
        solution.frames, solution.centres = f, c  # as pieces.piece_frames computes them
        out[position].append(solution)
    return out


def _solution_of(problem, angle_deg, minimum: Minimum, branch_id,
                 certificate: kernels.Certificate, largest_slide_m: float) -> GuideSolution:
    """A minimum with its full certificate, recomputed at ``angle_deg`` [deg] by
    :func:`_chunk_solutions` (continuation points carry only part of one);
    ``largest_slide_m``: its largest |dz| [m] where the slide is unlimited, else 0."""
    lam, q = minimum.wrench, minimum.joints
    pos_err, rot_err = certificate.position_error_m, certificate.rotation_error_rad
    stable = certificate.is_minimum
    holds = certificate.holds_pose(CERTIFIED_POSE_TOL)
    message = ""
    physical = True
    if largest_slide_m > UNLIMITED_SLIDE_FRACTION * problem.piece_length:
        worst = int(np.argmax(np.abs(q[:, 3])))
        physical = False
        message = (f"unphysical: joint {worst + 1} slides {q[worst, 3]:.4g} m, more than "
                   f"{UNLIMITED_SLIDE_FRACTION:.0%} of the piece length (no axial limit)")
    if not holds:
        message = f"end pose misses by {pos_err:.3g} m, {rot_err:.3g} rad"
    elif not stable:
        message = "not a minimum (reduced Hessian not positive definite)"
    return GuideSolution(
        angle_deg=angle_deg, success=holds and stable and physical, message=message,
        energy_J=certificate.energy_J, joints=q, wrench=lam, position_error_m=pos_err,
        rotation_error_rad=rot_err, stationarity_residual=certificate.stationarity,
        stable=stable, converged=True, iterations=minimum.iterations, branch_id=branch_id,
        active_limits=(active_limits(problem, q, lam)
                       if certificate.n_active_limits > 0 else []))


#: minima whose energies agree to this (relative) are equally low: a mirror-image pair
TIE_RTOL = 1e-9


def _tie_break(problem, minima):
    """Among equally low minima put first the most curved one (sum of centre-circle
    curvatures, which the paper model's friction is proportional to): of shapes a guide is
    equally likely to take, report the one that loads the mechanism most."""
    if len(minima) < 2 or minima[1].energy_J > minima[0].energy_J * (1 + TIE_RTOL) + 1e-300:
        return minima
    from feedload.geometry import circle_curvature
    tied = [m for m in minima if m.energy_J <= minima[0].energy_J * (1 + TIE_RTOL) + 1e-300]

    def curvature(m):
        return float(np.sum(circle_curvature(pieces.piece_frames(problem, m.joints)[1])))

    tied.sort(key=curvature, reverse=True)
    return tied + minima[len(tied):]


def _summarise_minima(minima):
    """Give every minimum at one angle the count, the energies and the gap to the next."""
    energies = [m.energy_J for m in minima]
    for i, m in enumerate(minima):
        m.n_minima = len(minima)
        m.minima_J = list(energies)
        m.energy_gap_J = energies[i + 1] - energies[i] if i + 1 < len(energies) else None
