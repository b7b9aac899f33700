"""The convex synchronized (C-S) law (:class:`~prr_dyn.control.convex.controller.CSController`)
as a compiled sample law: the discrete K̄*_d (Tustin, 1 kHz) on (e, ė) and
the computed-torque outer loop (6.21), (6.86)."""
from __future__ import annotations

import casadi as ca

from .common import LawSpec, friction_blocks, friction_feedforward, friction_params

__all__ = ["ConvexLaw", "realization_function"]

_LINEAR = {}


def realization_function(nx: int, n: int) -> ca.Function:
    """(A, B, C, D, x_k, [e; ė]) -> (v_k, x_k+1) of the discrete K̄*_d (6.8)-(6.10)
    as one SX function (the dense products written out: straight-line code,
    no sparse matrix-product loops; the matrices stay parameters)."""
    if (nx, n) not in _LINEAR:
        A, B = ca.SX.sym("A", nx, nx), ca.SX.sym("B", nx, 2 * n)
        C, D = ca.SX.sym("C", n, nx), ca.SX.sym("D", n, 2 * n)
        x, u = ca.SX.sym("x", nx), ca.SX.sym("u", 2 * n)
        v = ca.mtimes(C, x) + ca.mtimes(D, u)
        xn = ca.mtimes(A, x) + ca.mtimes(B, u)
        _LINEAR[(nx, n)] = ca.Function("cs_realization", [A, B, C, D, x, u], [v, xn],
                                       ["A", "B", "C", "D", "x", "u"], ["v", "x_next"])
    return _LINEAR[(nx, n)]


class ConvexLaw(LawSpec):
    """v_k = C x_k + D [e; ė], x_{k+1} = A x_k + B [e; ė] (thesis sign),
    τ = Ĥ(y)(q̈_d,hold + v) + Ĉ(y, v̂) v̂ + Ĝ(y) (+ f̂(v̂), the fed-forward friction)."""
    name = "cs"

    def key(self, ctrl):
        return (int(ctrl.Kd.nx), ctrl.friction is not None)

    def blocks(self, ctrl):
        n, nx = ctrl.n, int(ctrl.Kd.nx)
        return ([("xk", nx, "controller state", "state of the discrete K_d")],
                [("A", (nx, nx), "1", "K_d state matrix"), ("B", (nx, 2 * n), "per m", "K_d input matrix"),
                 ("C", (n, nx), "1/s^2", "K_d output matrix"),
                 ("D", (n, 2 * n), "1/s^2 per m", "K_d feed-through")] + friction_blocks(ctrl),
                [("v", n, "m/s^2 | rad/s^2", "K_d output (acceleration correction)")])

    def sample(self, ctrl, x, y, dy, e, de, r, p, model):
        yy = ca.vertcat(y - r["q"], -de)
        v, xn = realization_function(int(ctrl.Kd.nx), ctrl.n)(p["A"], p["B"], p["C"], p["D"],
                                                                x["xk"], yy)
        tau = friction_feedforward(ctrl, model.h_c_g(y, dy, dy, r["ddq_hold"] + v), dy, p)
        return tau, {"xk": xn}, {"v": v}

    def params(self, ctrl):
        Kd = ctrl.Kd
        return {"A": Kd.A, "B": Kd.B, "C": Kd.C, "D": Kd.D} | friction_params(ctrl)

    def load(self, ctrl, x, logs):
        ctrl.x = x["xk"]
