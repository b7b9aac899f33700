"""Symbolic (CasADi) forward kinematics of a Pinocchio tree: world placements
of joints and frames as (R, p) pairs (rotation, m), and log₃ of a rotation
(rad), for the loop-closure residual (2.6) and the task pose.

Optionally with geometric calibration errors γ (:mod:`prr_dyn.model.geometry`):
a placement M becomes M · δM with δM = (exp₃(δθ^), δp) (:func:`perturb`),
so that the plant's kinematics and dynamics are functions of γ.
"""
from __future__ import annotations

import casadi as ca
import pinocchio as pin

from . import tree
from .se3 import compose as _compose
from .se3 import exp3, perturb
from .se3 import se3 as _se3

__all__ = ["joint_placements", "frame_placement", "perturb", "exp3", "log3"]


def joint_placements(model: pin.Model, q, geometry=None) -> list:
    """World placements oMi = (R, p) of joints 0 .. njoints-1 at q (casadi, nq;
    a ball joint's rotation from its quaternion),
    from ``model.parents``, ``model.jointPlacements`` and the joint axes
    (the same transcription as :func:`prr_dyn.symbolic.tree.rnea`).
    ``geometry``: None (nominal) or γ (casadi, at least 6 (njoints − 1)
    entries; joint i's error in entries 6(i−1) .. 6i−1,
    :mod:`prr_dyn.model.geometry`), each joint placement M_i → M_i · δM_i."""
    axes = tree.joint_axes(model)
    q = tree._column(q, model.nq, "q")
    oMi = [(ca.DM.eye(3), ca.DM.zeros(3))]
    for i in range(1, model.njoints):
        kq = model.joints[i].idx_q
        XJ, _ = tree.joint_motion(*axes[i - 1], q[kq:kq + model.nqs[i]])
        Mi = tree.joint_placement(model, i, geometry)
        oMi.append(_compose(_compose(oMi[model.parents[i]], Mi), XJ))
    return oMi


def frame_placement(model: pin.Model, oMi: list, frame_id: int, delta=None):
    """World placement (R, p) of an operational frame: oMi[parent] · placement
    (· δM of its six-entry error ``delta``, m and rad, if given)."""
    frame = model.frames[frame_id]
    return _compose(oMi[frame.parentJoint], perturb(_se3(frame.placement), delta))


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
