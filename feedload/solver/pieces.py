"""Where a guide shape puts its pieces: frames, centres, the pose Jacobian, joint forces.

This is production's one kinematics (docs/model.md section 3): thin wrappers over the
compiled kernels of :mod:`feedload.solver.kernels`, which the search itself uses, so that every
output (loads, attitudes, reactions at the stops) is computed exactly as the solver saw the
shape. The plain-numpy :mod:`feedload.testing.kinematics` is kept apart as the tests' independent
check and is not used here.

The solver stores each certified minimum's frames and centres on its
:class:`~feedload.solver.GuideSolution` (and the solve cache keeps them), so that a run
answered from the cache needs no compiled code: :func:`solution_shapes` reads them back.
"""

from __future__ import annotations

import numpy as np

from feedload.geometry import curvature_sum
from feedload.solver import kernels


def piece_frames(problem, joints):
    """Frames and centres of the pieces of one or more guide shapes.

    Parameters
    ----------
    problem : GuideProblem
    joints : array_like (..., n-1, 4)
        theta, psi, phi [rad] and dz [m] per joint.

    Returns
    -------
    frames : ndarray (..., n, 3, 3)
        Piece frames (columns: normal, binormal, direction) [-]
    centres : ndarray (..., n, 3)
        Piece centres [m]
    """
    joints = np.asarray(joints, dtype=float)
    batch = joints.shape[:-2]
    flat = np.ascontiguousarray(joints.reshape(-1, problem.n_joints, 4))
    frames = np.empty((flat.shape[0], problem.n_pieces, 3, 3))
    centres = np.empty((flat.shape[0], problem.n_pieces, 3))
    chain = problem.arrays
    kernels.forward_kinematics_batch(flat, chain.start_R, chain.start_r, chain.piece_length,
                                     frames, centres)
    return (frames.reshape(*batch, problem.n_pieces, 3, 3),
            centres.reshape(*batch, problem.n_pieces, 3))


def chain_screws(problem, joints, target=None) -> kernels.Screws:
    """The kinematics the search differentiates of one shape (n-1, 4), a
    :class:`feedload.solver.kernels.Screws`: frames, centres, every coordinate's world axis
    and pivot, the end pose's Jacobian, and the end-pose residual against ``target``, a
    :class:`feedload.solver.kernels.Target` of R (3, 3), r (3,) [m] (None: the end pose at
    guide angle 0)."""
    q = np.ascontiguousarray(joints, dtype=float)
    screws = kernels.empty_screws(problem.n_joints)
    target_R, target_r = (problem.end_R, problem.end_r) if target is None else target
    target = kernels.Target(np.ascontiguousarray(target_R, dtype=float),
                            np.ascontiguousarray(target_r, dtype=float))
    kernels.shape_screws(problem.arrays, q, target, screws)
    return screws


def pose_jacobian(problem, joints) -> np.ndarray:
    """Jacobian (6, 4(n-1)) of the end pose over the joint coordinates (:func:`chain_screws`)."""
    return chain_screws(problem, joints).jacobian


def generalised_forces(problem, joints, wrench) -> np.ndarray:
    """J^T lambda (n-1, 4): what the end wrench, and a heavy guide's weights, do on each
    joint coordinate [N m] or [N]."""
    screws = chain_screws(problem, joints)
    forces = screws.jacobian.T @ np.asarray(wrench, dtype=float)
    forces = forces + weight_forces(problem, screws)
    return forces.reshape(problem.n_joints, 4)


def weight_forces(problem, screws) -> np.ndarray:
    """(4(n-1),) what the pieces' weights do on each joint coordinate [N m] or [N] at the
    shape of ``screws`` (:func:`chain_screws`): minus the gradient of gravity's potential.
    Zero for a massless guide. A coordinate's share is its twist against the weights
    beyond its joint, gathered as one wrench about the end centre."""
    N = 4 * problem.n_joints
    if not problem.is_heavy:
        return np.zeros(N)
    beyond = np.empty((problem.n_joints, 6))
    kernels.joint_wrenches(np.zeros(6), problem.weights, screws.centres, beyond)
    return np.einsum("ic,ci->c", screws.jacobian, np.repeat(beyond, 4, axis=0))


def lagrangian_hessian(problem, screws, wrench) -> np.ndarray:
    """(4(n-1), 4(n-1)) Hessian of the Lagrangian at the shape of ``screws`` with the end
    wrench ``wrench`` held: the springs, the wrench's geometric stiffness and, for a heavy
    guide, gravity's (:func:`feedload.solver.kernels.weight_hessian`)."""
    N = 4 * problem.n_joints
    hess = np.empty((N, N))
    kernels.lagrangian_hessian(screws.axes, screws.pivots, screws.is_rotation,
                               screws.centres[-1], np.asarray(wrench, dtype=float),
                               np.tile(problem.stiffness, problem.n_joints), hess)
    if problem.is_heavy:
        kernels.weight_hessian(screws.axes, screws.pivots, screws.is_rotation,
                               screws.centres, problem.weights, hess)
    return hess


def solution_shapes(problem, solutions):
    """Frames (A, n, 3, 3) and centres (A, n, 3) [m] of solved GuideSolutions, in order.

    Taken from the solutions where the solver (or the solve cache) stored them; computed
    with the compiled kernels for those without.
    """
    frames = np.empty((len(solutions), problem.n_pieces, 3, 3))
    centres = np.empty((len(solutions), problem.n_pieces, 3))
    missing = []
    for i, solution in enumerate(solutions):
        if solution.frames is None or solution.centres is None:
            missing.append(i)
        else:
            frames[i], centres[i] = solution.frames, solution.centres
    if missing:
        frames[missing], centres[missing] = piece_frames(
            problem, np.stack([solutions[i].joints for i in missing]))
    return frames, centres


def solution_centres(problem, solutions) -> np.ndarray:
    """Piece centres (A, n, 3) [m] of solved GuideSolutions (see :func:`solution_shapes`)."""
    if all(s.centres is not None for s in solutions):
        return np.stack([s.centres for s in solutions]) if solutions else \
            np.empty((0, problem.n_pieces, 3))
    return solution_shapes(problem, solutions)[1]


def curvature_sums(problem, solutions) -> np.ndarray:
    """Summed curvature sum_i 1/r_i [1/m] of each solved GuideSolution's centres
    (:func:`feedload.geometry.curvature_sum`), shape (A,).

    Kept on each solution (``curvature_sum``): a shape's paper load is this times belt
    constants (:func:`feedload.loads.curvature_friction`), so the variants of a study that
    share a guide, and every table of a sweep, compute it once per shape.
    """
    missing = [s for s in solutions if s.curvature_sum is None]
    if missing:
        sums = curvature_sum(solution_centres(problem, missing))
        for solution, value in zip(missing, sums.tolist()):
            solution.curvature_sum = value
    return np.array([s.curvature_sum for s in solutions], dtype=float)


def with_shapes(problem, branches):
    """``branches`` with the frames and centres of every shape filled in, in place.

    Every solution that has joints gets ``frames`` and ``centres``; every fold gets
    ``centres_before`` (and ``centres_after`` when it landed). Returns ``branches``.
    """
    todo, seen = [], set()
    for solution in [*branches.solutions, *(m for ms in branches.minima for m in ms)]:
        if solution.joints is not None and solution.frames is None and id(solution) not in seen:
            seen.add(id(solution))
            todo.append(solution)
    if todo:
        frames, centres = piece_frames(problem, np.stack([s.joints for s in todo]))
        for solution, f, c in zip(todo, frames, centres):
            solution.frames, solution.centres = f, c
    for fold in branches.folds:
        if fold.centres_before is None:
            fold.centres_before = piece_frames(problem, fold.joints_before)[1]
        if fold.joints_after is not None and fold.centres_after is None:
            fold.centres_after = piece_frames(problem, fold.joints_after)[1]
    return branches


def fold_centres(problem, fold):
    """Piece centres [m] of a fold's shape before and after (None when it did not land)."""
    before = fold.centres_before if fold.centres_before is not None \
        else piece_frames(problem, fold.joints_before)[1]
    after = None
    if fold.joints_after is not None:
        after = fold.centres_after if fold.centres_after is not None \
            else piece_frames(problem, fold.joints_after)[1]
    return before, after
