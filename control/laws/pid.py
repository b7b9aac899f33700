"""The PID law (:mod:`prr_dyn.control.pid`) and the computed-torque law
(:mod:`prr_dyn.control.computed_torque`): their one definition, as sample laws."""
from __future__ import annotations

import casadi as ca

from .common import LawSpec, friction_blocks, friction_feedforward, friction_params

__all__ = ["PIDLaw", "ComputedTorqueLaw"]


class _IntegralState:
    """The controller state of a law whose only state is ∫e (m s | rad s)."""

    def load(self, ctrl, x, logs):
        ctrl.integral = x["integral"]


class PIDLaw(_IntegralState, LawSpec):
    """τ = K_p e + K_i ∫e + K_d ė̂, conditional anti-windup (:class:`~prr_dyn.control.pid.PID`)."""
    name = "pid"

    def blocks(self, ctrl):
        n = ctrl.n
        return ([("integral", n, "m s | rad s", "integral of e = q_d - y")],
                [("kp", n, "N/m | N m/rad", "proportional gain"),
                 ("ki", n, "N/(m s) | N m/(rad s)", "integral gain"),
                 ("kd", n, "N s/m | N m s/rad", "derivative gain")],
                [("e", n, "m | rad", "e = q_d - y"), ("de", n, "m/s | rad/s", "its rate estimate")])

    def sample(self, ctrl, x, y, dy, e, de, r, p, model):
        tau = p["kp"] * e + p["ki"] * x["integral"] + p["kd"] * de
        lim = p["force_limit"]
        hold = ca.logic_or(ca.logic_and(tau > lim, e > 0), ca.logic_and(tau < -lim, e < 0))
        e_int = ca.if_else(hold, 0.0, e)
        return tau, {"integral": x["integral"] + e_int * p["dt"]}, {"e": e, "de": de}

    def params(self, ctrl):
        return {"kp": ctrl.kp, "ki": ctrl.ki, "kd": ctrl.kd}


class ComputedTorqueLaw(_IntegralState, LawSpec):
    """τ = Ĥ(y)(q̈_d + K_d ė̂ + K_p e + K_i ∫e) + Ĉ v̂ + Ĝ
    (:class:`~prr_dyn.control.computed_torque.ComputedTorque`)."""
    name = "ct"

    def key(self, ctrl):
        return (ctrl.feedforward, bool(ctrl.ki.any()), ctrl.friction is not None)

    def blocks(self, ctrl):
        n = ctrl.n
        return ([("integral", n, "m s | rad s", "integral of e = q_d - y")],
                [("kp", n, "1/s^2", "proportional gain"), ("kd", n, "1/s", "derivative gain"),
                 ("ki", n, "1/s^3", "integral gain")] + friction_blocks(ctrl),
                [("e", n, "m | rad", "e = q_d - y"), ("de", n, "m/s | rad/s", "its rate estimate")])

    def sample(self, ctrl, x, y, dy, e, de, r, p, model):
        ff = r["ddq_hold"] if ctrl.feedforward == "hold" else r["ddq"]
        v = ff + p["kd"] * de + p["kp"] * e
        integral = x["integral"]
        if ctrl.ki.any():                     # structural: no integral state without K_i
            v = v + p["ki"] * integral
            integral = integral + e * p["dt"]
        tau = friction_feedforward(ctrl, model.inverse_dynamics(y, dy, v), dy, p)
        return tau, {"integral": integral}, {"e": e, "de": de}

    def params(self, ctrl):
        return {"kp": ctrl.kp, "kd": ctrl.kd, "ki": ctrl.ki} | friction_params(ctrl)

