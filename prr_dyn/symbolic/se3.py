"""Rigid displacements as (R, p) pairs on casadi symbols (rotation, m):
composition, the constant placements of a ``pin.Model``, exp₃ of a rotation
vector (rad) and the right-multiplied placement error M · δM of the
geometric calibration errors (:mod:`prr_dyn.model.geometry`).
"""
from __future__ import annotations

import casadi as ca
import pinocchio as pin

__all__ = ["compose", "se3", "exp3", "perturb", "modelled"]


def compose(A, B):
    """(R_A, p_A) (R_B, p_B) = (R_A R_B, p_A + R_A p_B)."""
    return ca.mtimes(A[0], B[0]), A[1] + ca.mtimes(A[0], B[1])


def se3(M: pin.SE3):
    """A pin.SE3 as a (R, p) pair of casadi DM."""
    return ca.DM(M.rotation), ca.DM(M.translation)


def exp3(w):
    """exp₃ of a rotation vector w (rad): Rodrigues, I + a K + b K² with
    K = w^, θ = ‖w‖, a = sin θ/θ, b = (1 − cos θ)/θ² = 2 sin²(θ/2)/θ², which
    has no cancellation; θ = √(‖w‖² + 1e-300) keeps both finite at w = 0
    (a = 1, b = 1/2 there; the shift changes nothing above ‖w‖ ~ 1e-142).
    If two components are structural zeros (the in-plane errors of a planar
    mechanism), the rotation about the third axis (cos, sin)."""
    if isinstance(w, ca.SX):
        nz = [k for k in range(3) if not w[k].is_zero()]
        if len(nz) <= 1:
            R = [[1 if i == j else 0 for j in range(3)] for i in range(3)]
            if nz:
                k = nz[0]
                i, j = (k + 1) % 3, (k + 2) % 3
                c, s = ca.cos(w[k]), ca.sin(w[k])
                R[i][i], R[i][j], R[j][i], R[j][j] = c, -s, s, c
            return ca.vertcat(*[ca.horzcat(*row) for row in R])
    K = ca.vertcat(ca.horzcat(0, -w[2], w[1]), ca.horzcat(w[2], 0, -w[0]),
                   ca.horzcat(-w[1], w[0], 0))
    t2 = ca.dot(w, w) + 1e-300
    t = ca.sqrt(t2)
    h = ca.sin(0.5 * t)
    return ca.DM.eye(3) + ca.sin(t) / t * K + 2 * h * h / t2 * ca.mtimes(K, K)


def modelled(gamma, active):
    """γ with the entries the plant does not model (``active`` False) as
    structural zeros (casadi SX), so that they fold out of every expression."""
    return gamma * ca.DM(active.astype(float))


def perturb(M, d):
    """M · δM for a placement M = (R, p) and its error d = (δp, δθ), six
    entries (m, rad; casadi): (R exp₃(δθ), p + R δp). ``d`` None: M."""
    if d is None:
        return M
    return compose(M, (exp3(d[3:6]), d[0:3]))
