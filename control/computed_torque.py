"""Computed-torque control (model-based PD, inverse dynamics), baseline.

With the controller's model (H including the armature, C, G; no damping,
no payload: :class:`~prr_dyn.control.base.ControllerModel`), evaluated at
the measured configuration y and velocity estimate v̂, the inverse-dynamics
form of (2.7):

    τ = Ĥ(y) (q̈_d + K_d ė̂ + K_p e + K_i ∫e dt) + Ĉ(y, v̂) v̂ + Ĝ(y),   e = q_d − y

with ė̂ the filtered difference of e (``error_velocity``, see
:mod:`prr_dyn.control.base`). With an exact model and exact measurements
the closed loop is ë + K_d ė + K_p e = 0 per joint (the
feedback-linearized loop of (6.23)); K_p = ω², K_d = 2ω places a double
pole at −ω (ω in rad/s). q̈_d is by default the desired acceleration's mean
over the hold interval (``feedforward="hold"``,
``ReferenceSample.ddq_hold``), else q̈_d(t_k) (``"sample"``). Without a
bandwidth or gains (from the experiment or the caller) ω is the
mechanism's (:mod:`prr_dyn.control.gain_rule`), with the count gain
K_c = Ĥ₀ (ω² + 2ω g) (Ĥ₀ the model's H + armature at the reference's start;
one count δ moves τ by Ĥ K_p δ and, through the estimator's jump g δ,
g = (1 − α)/Δt, by Ĥ K_d g δ) and the force gains Ĥ₀ K_p, Ĥ₀ K_d. The sample
is defined once, as the compiled law
:class:`~prr_dyn.control.laws.pid.ComputedTorqueLaw`. docs/controllers.md, "ct".
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from prr_dyn.errors import InputValueError

from . import gain_rule
from .base import ControllerContext, VelocityEstimator, checked_bandwidth, feedforward_friction, gain_vector
from .laws.controller import LawController
from .laws.pid import ComputedTorqueLaw
from .options import ControllerOptions, option, parse

__all__ = ["ComputedTorque", "ComputedTorqueOptions", "make", "rule_bandwidth"]


@dataclass(frozen=True)
class ComputedTorqueOptions(ControllerOptions):
    """Options of ``ct`` (:class:`~prr_dyn.control.computed_torque.ComputedTorque`).

    bandwidth : float or None
        ω (rad/s); None: the mechanism's rule.
    kp, kd, ki : float, list of n floats or None
        Explicit gains (s⁻², s⁻¹, s⁻³); ``ki`` default 0.
    feedforward : {"hold", "sample"}
        q̈_d as the held-interval mean or at t_k.
    friction_feedforward : bool or DriveFriction
        Feed a drive friction forward at the velocity estimate.
    """
    bandwidth: float | None = option(None, "number", "rad/s")
    kp: Any = option(None, "numbers", "1/s²")
    kd: Any = option(None, "numbers", "1/s")
    ki: Any = option(0.0, "numbers", "1/s³", none=False)
    feedforward: str = option("hold", "choice", choices=("hold", "sample"), none=False)
    friction_feedforward: Any = option(False, "any")
    controller = "ct"


def rule_bandwidth(context: ControllerContext, estimator: VelocityEstimator) -> gain_rule.RuleChoice:
    """The gain rule's ω for computed torque
    (:func:`prr_dyn.control.gain_rule.choose`, module docstring), with the
    error's velocity estimator (its gain g = (1 − α)/Δt, 1/s)."""
    H0 = gain_rule.start_inertia(context)
    g = estimator.gain
    return gain_rule.choose(context, "ct", count_gain=lambda w: H0 * (w ** 2 + 2 * w * g),
                            pd_gains=lambda w: (H0 * w ** 2, H0 * 2 * w), crossover=2.0,
                            estimator=estimator)


class ComputedTorque(LawController):
    """Computed torque (module docstring).

    Parameters
    ----------
    context : ControllerContext
        Mechanism, controller model, Δt (s), force limits, reference.
    bandwidth : float, optional
        ω of the gain rule (rad/s); without it and without ``kp``, the
        mechanism's (:func:`rule_bandwidth`).
    kp, kd, ki : float or array_like of n floats, optional
        Explicit gains (s⁻², s⁻¹, s⁻³), finite and ≥ 0; ``ki`` default 0.
    feedforward : {"hold", "sample"}, optional
        q̈_d as the held-interval mean (default) or at t_k.
    friction_feedforward : bool or DriveFriction, optional
        Add a drive friction f̂(v̂) at the velocity estimate
        (:func:`~prr_dyn.control.base.feedforward_friction`); default off.
    **kw
        ``velocity_cutoff_hz`` (Hz) of :class:`~prr_dyn.control.base.Controller`.

    Raises
    ------
    InputValueError
        An unknown ``feedforward``, a non-positive bandwidth, a negative or
        non-finite gain, or no friction to feed forward.
    """
    name = "ct"
    law_spec = ComputedTorqueLaw

    def __init__(self, context: ControllerContext, *, bandwidth=None, kp=None, kd=None, ki=0.0,
                 feedforward: str = "hold", friction_feedforward=False, **kw):
        super().__init__(context, **kw)
        #: the drive friction fed forward (a DriveFriction) or None
        self.friction = feedforward_friction(context, friction_feedforward)
        if feedforward not in ("hold", "sample"):
            raise InputValueError(f"ct feedforward must be 'hold' or 'sample', got {feedforward!r}")
        self.feedforward = feedforward
        n = self.n
        if bandwidth is None and kp is None:
            self.rule = rule_bandwidth(context, self.error_velocity)
            bandwidth = self.rule.bandwidth
        if bandwidth is not None:
            w = checked_bandwidth(bandwidth, "ct")
            kp0, kd0 = w ** 2, 2 * w
        else:
            kp0, kd0 = None, 0.0
        self.kp = gain_vector(kp if kp is not None else kp0, n, "kp")
        self.kd = gain_vector(kd if kd is not None else kd0, n, "kd")
        self.ki = gain_vector(ki, n, "ki")
        self.bandwidth = bandwidth
        #: ∫e dt (m s | rad s) at the end of the last run
        self.integral = np.zeros(n)

    def gains(self) -> dict:
        return {"kp_per_s2": self.kp.tolist(), "kd_per_s": self.kd.tolist(),
                "ki_per_s3": self.ki.tolist(), "bandwidth_rad_s": self.bandwidth}


def make(context: ControllerContext, **options: Any) -> ComputedTorque:
    """Registry factory: the options as :class:`ComputedTorqueOptions`
    (:func:`~prr_dyn.control.options.parse`), then :meth:`ComputedTorque.from_options`."""
    return ComputedTorque.from_options(context, parse(ComputedTorqueOptions, options, "ct"))


make.options_class = ComputedTorqueOptions  # type: ignore[attr-defined]  # read by registry.options
