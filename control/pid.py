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

Explicit ``kp``, ``ki``, ``kd`` override the rule. Integration is
rectangular (forward Euler) at Δt with conditional anti-windup: the
integrator holds while the command is saturated and the error would drive
it further into saturation. The sample is defined once, as the compiled
law :class:`~prr_dyn.control.laws.pid.PIDLaw`. docs/controllers.md, "pid".
"""
from __future__ import annotations

import numpy as np

from .base import ControllerContext, checked_bandwidth, gain_units, gain_vector
from .laws.controller import LawController
from .laws.pid import PIDLaw

__all__ = ["PID", "make", "TUNED_BANDWIDTH"]

#: Closed-loop bandwidth ω (rad/s) chosen by ``prr-dyn tune prr-tuning``
#: (docs/controllers.md, "pid").
TUNED_BANDWIDTH = 247.1


def nominal_masses(context: ControllerContext) -> np.ndarray:
    """diag(H + armature) (kg | kg m²) of the controller's model at the
    reference's first sample (the neutral configuration without one)."""
    mech = context.mech
    ref = context.reference
    q_a = ref.q[0] if ref is not None else mech.neutral[mech.idx_qa]
    H, _, _ = context.model.hcg(q_a, np.zeros(mech.n))
    return np.diag(H).copy()


class PID(LawController):
    """Independent-joint PID (module docstring).

    Parameters
    ----------
    context : ControllerContext
        Mechanism, controller model, Δt (s), force limits, reference.
    bandwidth : float, optional
        ω of the gain rule (rad/s); default :data:`TUNED_BANDWIDTH` unless
        ``kp`` is given.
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
            bandwidth = TUNED_BANDWIDTH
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


def make(context: ControllerContext, **options) -> PID:
    """Registry factory: ``PID(context, **options)``."""
    return PID(context, **options)
