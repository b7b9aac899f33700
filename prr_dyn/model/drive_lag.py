"""The drive's current-loop lag: a first-order lag between the commanded and
the applied force of every actuated joint.

A servo amplifier does not apply the commanded force instantly: its current
loop follows the command with, to first order, the time constant T_a (s;
0 = none, the ideal drive)

    T_a u̇ = c − u,

c the command (N | N m) the drive receives, u the applied force. With c
held constant over each sample interval [t_k, t_{k+1}) of length Δt (the
zero-order hold), the lag is discretized exactly: its output at the sample
instants, ℓ_k = u(t_k), follows

    ℓ_{k+1} = a ℓ_k + (1 − a) c_k,          a = exp(−Δt / T_a),

and within the interval u(t) = c_k + (ℓ_k − c_k) exp(−(t − t_k)/T_a). The
plant step holds one force per interval; it gets the interval's exact mean

    ū_k = c_k + β (ℓ_k − c_k),              β = (T_a / Δt)(1 − a),

so that the impulse the plant receives over every interval is the lag's.
At T_a = 0 both coefficients are exactly 0: ū_k = c_k and ℓ_{k+1} = c_k to
the last bit (the drive without lag). The lag's bandwidth is 1/(2π T_a) Hz.

Every function here takes numpy arrays or CasADi symbols alike (plain
arithmetic): the simulator's Python loop, the compiled loop and the A-S
prediction (:mod:`prr_dyn.control.adaptive`) use the same one.
"""
from __future__ import annotations

import math
import numbers

from prr_dyn.errors import InputValueError

__all__ = ["checked_lag", "lag_coefficients", "lag_step"]


def checked_lag(value, what: str = "drive lag") -> float:
    """``value`` (s) as a float if it is a finite real number ≥ 0, else an
    :class:`~prr_dyn.errors.InputValueError` naming ``what``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real) \
            or not math.isfinite(value) or value < 0:
        raise InputValueError(f"{what} must be a finite time constant >= 0 s, got {value!r}")
    return float(value)


def lag_coefficients(time_constant: float, dt: float) -> tuple:
    """(a, β) of the lag of time constant T_a (s) at the sample time Δt (s):
    a = exp(−Δt/T_a), β = (T_a/Δt)(1 − a); (0.0, 0.0) at T_a = 0."""
    T = checked_lag(time_constant)
    if T == 0.0:
        return 0.0, 0.0
    one_minus_a = -math.expm1(-dt / T)
    return 1.0 - one_minus_a, T / dt * one_minus_a


def lag_step(command, state, a, beta):
    """(ū_k, ℓ_{k+1}): the force applied over the interval (the lag's mean
    over it) and the lag's output at its end, for the command c_k held over
    it and the output ℓ_k at its start (N | N m; module docstring)."""
    return command + beta * (state - command), a * state + (1 - a) * command
