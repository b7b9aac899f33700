"""Independent-joint PID control: the thesis's industrial baseline (ch. 4, 5).

Per actuated joint i, with e = q_d − y (encoder reading) and ė̂ the
filtered difference of e (:class:`~prr_dyn.control.base.VelocityEstimator`,
``error_velocity``; see :mod:`prr_dyn.control.base` for why e and not y):

    τ_i = K_p,i e_i + K_i,i ∫ e_i dt + K_d,i ė_i

No model, no feed-forward, no coupling between joints (Table 5.1, "PID
Control"). The gains are SI (docs/departures.md §7), placed by the
closed-loop bandwidth ω (rad/s) on the nominal joint mass m̂_i (the i-th
diagonal entry of the controller's H + armature at the reference's start,
kg | kg·m²), a triple pole of m̂ s² + K_d s + K_p + K_i/s at −ω:

    K_p = 3 m̂ ω²,   K_i = m̂ ω³,   K_d = 3 m̂ ω          (SI: N/m, N/(m s), N s/m)

Explicit ``kp``, ``ki``, ``kd`` override the rule. Without a bandwidth or
gains (from the experiment or the caller) ω is the mechanism's
(:mod:`prr_dyn.control.gain_rule`), with the count gain
K_c = diag(3 m̂ ω² + 3 m̂ ω g): one count δ moves τ_i by K_p δ and, through
the estimator's jump g δ (g = (1 − α)/Δt, 1/s), by K_d g δ (the integral's
K_i Δt δ per sample is left out: ωΔt/3 of the P term, ≤ 0.07 below the
rule's sampling limit at 1 kHz). Integration is
rectangular (forward Euler) at Δt with conditional anti-windup: the
integrator holds while the command is saturated and the error would drive
it further into saturation. The sample is defined once, as the compiled
law :class:`~prr_dyn.control.laws.pid.PIDLaw`. docs/controllers.md, "pid".
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from . import gain_rule
from .base import ControllerContext, VelocityEstimator, checked_bandwidth, gain_units, gain_vector
from .laws.controller import LawController
from .laws.pid import PIDLaw
from .options import ControllerOptions, option, parse

__all__ = ["PID", "PIDOptions", "make", "rule_bandwidth"]


@dataclass(frozen=True)
class PIDOptions(ControllerOptions):
    """Options of ``pid`` (:class:`~prr_dyn.control.pid.PID`).

    bandwidth : float or None
        ω of the gain rule (rad/s); None: the mechanism's rule.
    kp, ki, kd : float, list of n floats or None
        Explicit gains (N/m, N/(m·s), N·s/m; N·m/rad, N·m/(rad·s),
        N·m·s/rad for a revolute joint).
    """
    bandwidth: float | None = option(None, "number", "rad/s")
    kp: Any = option(None, "numbers", "N/m | N·m/rad")
    ki: Any = option(None, "numbers", "N/(m·s) | N·m/(rad·s)")
    kd: Any = option(None, "numbers", "N·s/m | N·m·s/rad")
    controller = "pid"


def nominal_masses(context: ControllerContext) -> np.ndarray:
    """diag(H + armature) (kg | kg m²) of the controller's model at the
    reference's first sample (:func:`prr_dyn.control.gain_rule.start_inertia`)."""
    return np.diag(gain_rule.start_inertia(context)).copy()


def rule_bandwidth(context: ControllerContext, estimator: VelocityEstimator) -> gain_rule.RuleChoice:
    """The gain rule's ω for the PID (:func:`prr_dyn.control.gain_rule.choose`)
    on the nominal masses m̂ (kg | kg·m²), with the error's velocity
    estimator (its gain g = (1 − α)/Δt, 1/s)."""
    m = nominal_masses(context)
    g = estimator.gain
    return gain_rule.choose(context, "pid",
                            count_gain=lambda w: np.diag(3 * m * w ** 2 + 3 * m * w * g),
                            pd_gains=lambda w: (np.diag(3 * m * w ** 2), np.diag(3 * m * w)),
                            crossover=3.0, estimator=estimator)


class PID(LawController):
    """Independent-joint PID (module docstring).

    Parameters
    ----------
    context : ControllerContext
        Mechanism, controller model, Δt (s), force limits, reference.
    bandwidth : float, optional
        ω of the gain rule (rad/s); without it and without ``kp``, the
        mechanism's (:func:`rule_bandwidth`).
    kp, ki, kd : float or array_like of n floats, optional
        Explicit gains, N/m, N/(m·s), N·s/m (N·m/rad, N·m/(rad·s),
        N·m·s/rad for revolute joints); finite and ≥ 0. Without a bandwidth
        an omitted ``ki`` or ``kd`` is 0.
    **kw
        ``velocity_cutoff_hz`` (Hz) of :class:`~prr_dyn.control.base.Controller`.

    Raises
    ------
    InputValueError
        A non-positive bandwidth, or a negative or non-finite gain.
    """
    name = "pid"
    law_spec = PIDLaw

    def __init__(self, context: ControllerContext, *, bandwidth=None, kp=None, ki=None, kd=None,
                 **kw):
        super().__init__(context, **kw)
        n = self.n
        if bandwidth is None and kp is None:
            self.rule = rule_bandwidth(context, self.error_velocity)
            bandwidth = self.rule.bandwidth
        if bandwidth is not None:
            w = checked_bandwidth(bandwidth, "pid")
            m = nominal_masses(context)
            kp0, ki0, kd0 = 3 * m * w ** 2, m * w ** 3, 3 * m * w
        else:
            kp0 = ki0 = kd0 = None
        self.kp = gain_vector(kp if kp is not None else kp0, n, "kp")
        self.ki = gain_vector(ki if ki is not None else (ki0 if ki0 is not None else 0.0), n, "ki")
        self.kd = gain_vector(kd if kd is not None else (kd0 if kd0 is not None else 0.0), n, "kd")
        self.bandwidth = bandwidth
        #: ∫e dt (m s | rad s) at the end of the last run
        self.integral = np.zeros(n)

    def gains(self) -> dict:
        f, c = gain_units(self.context.mech)
        return {f"kp_{f}_per_{c}": self.kp.tolist(), f"ki_{f}_per_{c}_s": self.ki.tolist(),
                f"kd_{f}_s_per_{c}": self.kd.tolist(), "bandwidth_rad_s": self.bandwidth}


def make(context: ControllerContext, **options: Any) -> PID:
    """Registry factory: the options as :class:`PIDOptions` (:func:`~prr_dyn.control.options.parse`:
    an unknown or ill-typed option is an InputValueError naming it), then
    :meth:`PID.from_options`."""
    return PID.from_options(context, parse(PIDOptions, options, "pid"))


make.options_class = PIDOptions  # type: ignore[attr-defined]  # read by registry.options
