"""Symbolic (CasADi) forward kinematics of a Pinocchio tree: world placements
of joints and frames as (R, p) pairs (rotation, m), and log₃ of a rotation
(rad), for the loop-closure residual (2.6) and the task pose.
"""
from __future__ import annotations

import casadi as ca
import pinocchio as pin

from . import tree

__all__ = ["joint_placements", "frame_placement", "log3"]



def _compose(A, B):
    """(R_A, p_A) (R_B, p_B) = (R_A R_B, p_A + R_A p_B)."""
    return ca.mtimes(A[0], B[0]), A[1] + ca.mtimes(A[0], B[1])


def _se3(M: pin.SE3):
    return ca.DM(M.rotation), ca.DM(M.translation)


def joint_placements(model: pin.Model, q) -> list:
    """World placements oMi = (R, p) of joints 0 .. njoints-1 at q (casadi),
    from ``model.parents``, ``model.jointPlacements`` and the joint axes
    (the same transcription as :func:`prr_dyn.symbolic.tree.rnea`)."""
    axes = tree.joint_axes(model)
    q = tree._column(q, model.nv, "q")
    oMi = [(ca.DM.eye(3), ca.DM.zeros(3))]
    for i in range(1, model.njoints):
        kind, axis = axes[i - 1]
        qi = q[model.joints[i].idx_v]
        XJ = (tree._rot(axis, qi), ca.DM.zeros(3)) if kind == "R" else (ca.DM.eye(3), qi * ca.DM(axis))
        oMi.append(_compose(_compose(oMi[model.parents[i]], _se3(model.jointPlacements[i])), XJ))
    return oMi


def frame_placement(model: pin.Model, oMi: list, frame_id: int):
    """World placement (R, p) of an operational frame: oMi[parent] · placement."""
    frame = model.frames[frame_id]
    return _compose(oMi[frame.parentJoint], _se3(frame.placement))


def log3(R):
    """log₃ of a rotation matrix (rad, axis-angle vector), as ``pin.log3``
    (|θ| < π; the closure residual lives near θ = 0).

    w = vee(R − Rᵀ)/2 = sin θ · axis, θ = atan2(‖w‖, (tr R − 1)/2),
    log₃ R = θ/sin θ · w. Below θ = 1e-4 the ratio is the series in
    s² = ‖w‖² = sin²θ, 1 + s²/6 + 3s⁴/40 (error < 1e-17), which has no square
    root: value and first and second derivatives are finite at R = I.
    """
    w = 0.5 * ca.vertcat(R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1])
    s2 = ca.dot(w, w)
    c = 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1)
    s = ca.sqrt(s2 + 1e-300)
    theta = ca.atan2(s, c)
    small = 1 + s2 / 6 + 3 * s2 * s2 / 40
    ratio = ca.if_else(theta < 1e-4, small, theta / s)
    return ratio * w
