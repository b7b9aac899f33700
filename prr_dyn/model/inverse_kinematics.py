"""Generic inverse kinematics of a closed chain: Newton on the closure with
the task coordinates fixed.

For a task pose x* (m, rad; the coordinates of
:mod:`prr_dyn.model.kinematics`) find the full configuration q (nv) with

    F(q) = [ Φ(q) ; x(q) − x* ] = 0                 (closure (2.6) and the task)

by Gauss-Newton on all coordinates at once, Δq = −[K ; ∂x/∂q]⁺ F, with
backtracking on max |F| (rows homogenized: angular rows times the
characteristic length L, so that metres and radians compare). The stacked
Jacobian is square and regular away from singularities for a non-redundant
mechanism (K's identically zero rows, e.g. the out-of-plane rows of a
planar one, are consistent and do not change the least-squares step).
Angle differences of planar angles are wrapped to (−π, π]. The actuated
coordinates are q_a = q[idx_a]; a final closure solve at q_a
(:func:`prr_dyn.model.closure.solve`) makes Φ(q) = 0 to its tolerance.

Nothing here is specific to a mechanism: the P-R-R's analytic IK (4.4)
stays in :mod:`prr_dyn.thesis.prr`, and the tests compare the two.
"""
from __future__ import annotations

import weakref

import numpy as np
import pinocchio as pin

from prr_dyn.errors import UnreachablePose
from prr_dyn.model import closure, kinematics
from prr_dyn.model.state import as_vector

__all__ = ["solve", "inverse_kinematics", "IK_TOLERANCE", "IK_ACCEPT", "IK_MAX_ITERATIONS"]

#: Newton stops when max |F| (m; rad × L) is below this times max(1, L):
#: a few ulps of a metre-sized pose.
IK_TOLERANCE = 1e-13
#: ... and accepts a solution where it stalls below this (m): the round-off
#: of a stacked Jacobian conditioned ~1e3 (1e3 · 1e-16 · 1 m ≈ 1e-13) with
#: a wide margin, 0.1 nm, four orders below an encoder count.
IK_ACCEPT = 1e-10
IK_MAX_ITERATIONS = 50


def _task_residual(mech, data, pose_target, R0):
    M = data.oMf[mech.task_frame]
    x = np.array([float(v) for v in kinematics.pose_coordinates(mech, M.rotation, M.translation, R0)])
    r = x - pose_target
    if not kinematics.spatial_orientation(mech):
        ang = np.array([c.startswith("r") for c in mech.task_coordinates])
        r[ang] = (r[ang] + np.pi) % (2 * np.pi) - np.pi
    return r


_DATA: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def solve(mech, pose, q_guess=None, *, tol: float = IK_TOLERANCE,
          max_iter: int = IK_MAX_ITERATIONS) -> np.ndarray:
    """Full closed configuration q (nv,) whose task pose is ``pose`` (m,),
    Newton from ``q_guess`` (default the neutral configuration; warm-start
    along a path). Raises :class:`~prr_dyn.errors.UnreachablePose` naming
    the pose and the residual if it does not converge (outside the
    workspace, or across a singularity)."""
    model = mech.model
    data = _DATA.get(mech)
    if data is None:
        data = _DATA[mech] = model.createData()
    m = len(mech.task_coordinates)
    target = as_vector(pose, m, "pose")
    q = (mech.neutral if q_guess is None else as_vector(q_guess, model.nq, "q_guess")).copy()
    R0 = kinematics.reference_rotation(mech) if kinematics.spatial_orientation(mech) else None
    L = mech.characteristic_length
    w_task = np.array([L if c.startswith("r") else 1.0 for c in mech.task_coordinates])
    w = np.concatenate([mech.row_scale, w_task])

    def F(qq):
        phi = closure.residual(mech, data, qq)          # also places the frames
        return np.concatenate([phi, _task_residual(mech, data, target, R0)]) * w

    f = F(q)
    norm = np.abs(f).max()
    for _ in range(max_iter):
        if norm <= tol * max(1.0, L):
            break
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        J = np.vstack([closure.jacobian(mech, data), kinematics.pose_jacobian(mech, data, R0)]) * w[:, None]
        dq = np.linalg.lstsq(J, f, rcond=None)[0]
        step = 1.0
        for _ in range(30):
            q_try = q - step * dq
            f_try = F(q_try)
            n_try = np.abs(f_try).max()
            if n_try < norm:
                break
            step *= 0.5
        else:
            break                                          # no descent: round-off or failure
        q, f, norm = q_try, f_try, n_try
    if not norm <= max(tol, IK_ACCEPT) * max(1.0, L):
        raise UnreachablePose(f"{mech.name}: inverse kinematics does not converge at the pose "
                              f"{np.array2string(target, precision=6)} "
                              f"({' '.join(mech.task_coordinates)}): residual {norm:.3g}")
    return closure.solve(mech, data, q[mech.idx_qa], q)


def inverse_kinematics(mech):
    """pose → q_a (n,) by :func:`solve`, warm-started from the previous
    solution (for :func:`prr_dyn.reference.trajectory.to_joint_space`)."""
    last = {"q": mech.neutral.copy()}

    def ik(pose):
        last["q"] = solve(mech, pose, last["q"])
        return last["q"][mech.idx_qa].copy()
    return ik
